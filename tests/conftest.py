import numpy as np
import pytest

import spacetime as st

G = 9.81
CONVERGED = ("solved", "unresolved")  # the equations hold at the samples (the replay may not)


def converged(m) -> bool:
    """The solve met its equations and constraints at the samples: "solved", or "unresolved" (the
    replay between the samples is tested on its own, tests/test_replay.py and test_refinement.py)."""
    return m.status in CONVERGED


@pytest.fixture(autouse=True, scope="session")
def _no_refinement():
    """Tests solve on the grids they name (module fixtures too): refinement runs only in tests
    marked ``refinement``."""
    from spacetime.pipeline import refinement

    mp = pytest.MonkeyPatch()
    mp.setattr(refinement, "REFINEMENTS", 0)
    yield
    mp.undo()


@pytest.fixture(autouse=True)
def _refinement_where_asked(request, monkeypatch):
    if request.node.get_closest_marker("refinement") is not None:
        from spacetime.pipeline import refinement

        monkeypatch.setattr(refinement, "REFINEMENTS", 3)


_SHIPPED = {}


def shipped(name: str):
    """A built-in scene solved as it ships, on its own grid (refinement off, as in every test not
    marked ``refinement``): solved once a session and shared by the tests that read it, so the
    humanoid's jump (~1.5 min) and luxo-soup (~1.5 min) are not solved twice. Read it; don't edit it."""
    if name not in _SHIPPED:
        _SHIPPED[name] = st.load_scene(name).solve()
    return _SHIPPED[name]


J_STAR = 12 + G**2  # P1's optimal objective for T = 1 (docs/problems.md)


def p1_task(steps=100, dim=2):
    p = st.characters.particle(mass=1.0, dim=dim)
    task = st.Task(p, duration=1.0, steps=steps)
    zero = [0.0] * dim
    goal = [1.0] + [0.0] * (dim - 1)
    task.at(0.0).pose(zero, velocity=0)
    task.at(1.0).pose(goal, velocity=0)
    task.minimize(st.effort(), name="fuel")
    return task


def p1b_task(steps=100):
    task = p1_task(steps)
    task.at(0.5).position(x=0.5, z=0.5)
    return task


def p1_force(t):
    """docs/problems.md: f(t) = m[(b − a)(6 − 12 s)/T² − g] with a = (0, 0), b = (1, 0), T = 1."""
    s = np.asarray(t)
    return np.stack([6 - 12 * s, np.full_like(s, G)], axis=1)


def p1_position(t):
    s = np.asarray(t)
    return np.stack([3 * s**2 - 2 * s**3, np.zeros_like(s)], axis=1)


def _p1b_cubics(w, b):
    """Coefficients of P1b's exact solution per coordinate: the C² piecewise cubic with a knot at
    t = 0.5 (the Euler–Lagrange equation q'''' = 0 on each half; the waypoint's multiplier only
    makes q''' jump), q(0) = 0, q'(0) = 0, q(0.5) = w, q(1) = b, q'(1) = 0."""
    A = np.zeros((8, 8))
    r = np.zeros(8)

    def P(t):
        return [1, t, t * t, t**3]

    def D(t):
        return [0, 1, 2 * t, 3 * t * t]

    def D2(t):
        return [0, 0, 2, 6 * t]

    A[0, :4], A[1, :4] = P(0), D(0)
    A[2, :4], r[2] = P(0.5), w
    A[3, 4:], r[3] = P(0.5), w
    A[4, :4], A[4, 4:] = D(0.5), -np.array(D(0.5))
    A[5, :4], A[5, 4:] = D2(0.5), -np.array(D2(0.5))
    A[6, 4:], r[6] = P(1), b
    A[7, 4:] = D(1)
    return np.linalg.solve(A, r)


def p1b_force(t):
    t = np.asarray(t)
    out = []
    for c, g in ((_p1b_cubics(0.5, 1.0), 0.0), (_p1b_cubics(0.5, 0.0), G)):
        right = t > 0.5
        a2 = np.where(right, c[6], c[2])
        a3 = np.where(right, c[7], c[3])
        out.append(2 * a2 + 6 * a3 * t + g)
    return np.stack(out, axis=1)


def p1b_objective():
    t = np.linspace(0, 1, 400001)
    f = p1b_force(t)
    return float(np.trapezoid((f**2).sum(1), t))


@pytest.fixture
def tmp_out(tmp_path):
    return tmp_path / "out"


def mujoco_at(model_xml: str, q):
    """(model, data, M): MuJoCo's model of ``model_xml`` posed at q (kinematics done) and its
    joint-space inertia matrix there (mj_fullM)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(model_xml)
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return model, data, M


def pose_motion(ch, t, q):
    """A Motion of poses q (K, nq) at times t, at rest between them as far as its arrays say (zero
    velocities and forces): for checks of geometry (exports, clips) where the dynamics play no part."""
    from spacetime.model import to_mjcf
    from spacetime.results import Motion

    z = np.zeros((len(t), ch.nv))
    summary = {"status": "solved", "character": ch.name, "objective": 0.0, "solver": "none", "iterations": 0}
    return Motion(
        t=np.asarray(t, float),
        q=np.asarray(q, float),
        qd=z,
        qdd=z,
        tau=z,
        coord_names=np.array(ch.coord_names),
        dof_names=np.array(ch.dof_names),
        summary=summary,
        model_xml=to_mjcf(ch),
    )
