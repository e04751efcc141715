"""P3: Luxo's jump with contacts — take-off, flight, landing — checked on the numbers and by MuJoCo."""

import numpy as np
import pytest

import spacetime as st
from conftest import converged, shipped
from spacetime.results.check import mujoco_residuals

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def jump():
    m = shipped("luxo-jump")
    assert converged(m), m.summary.get("reason")
    return m


def _com(lamp, q):
    """(K, 3) the lamp's centre of mass from forward kinematics of q."""
    fk = st.forward_kinematics(lamp, q)
    c = 0.0
    for b in lamp.bodies:
        R, p = fk["body_rotation"][b.name], fk["body_position"][b.name]
        c = c + b.mass * (p + R @ np.asarray(b.com))
    return c / lamp.total_mass


def _com_height(lamp, q):
    return _com(lamp, q)[:, 2]


def test_luxo_jump_obeys_newton_and_the_ground(jump):
    m = jump
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    assert list(m.contact_name) == ["heel", "toe"] and list(m.contact_body) == ["base", "base"]
    K = m.t.size
    stance = (np.arange(K) <= 35) | (np.arange(K) >= 65)
    f = m.contact_force
    assert f[~stance].max() == 0.0 and f[~stance].min() == 0.0  # no force in flight
    assert f[stance, :, 2].min() >= -1e-9 and f[stance, :, 2].max() <= 41.202 + 1e-6  # unilateral, bounded
    assert (np.abs(f[..., 0]) <= f[..., 2] + 1e-6).all()  # friction cone, μ = 1
    p = m.contact_point
    np.testing.assert_allclose(p[stance, :, 2], 0.0, atol=1e-9)  # on the floor…
    np.testing.assert_allclose(p[:36, :, 0] - p[0, :, 0], 0.0, atol=1e-9)  # …without sliding
    np.testing.assert_allclose(p[65:, :, 0] - p[65, :, 0], 0.0, atol=1e-9)
    assert p[~stance, :, 2].min() >= -1e-9  # above the floor in flight


def test_luxo_jump_has_the_classic_features(jump):
    m = jump
    lamp = st.characters.luxo()
    com = _com_height(lamp, m.q)
    rest = com[0]
    assert com[:36].min() < rest - 0.02  # anticipation: it crouches before take-off
    assert m.q[50, 1] > 0.05  # mid-flight the sole is well above the floor
    assert com[65:].min() < rest - 0.01  # it absorbs the landing…
    np.testing.assert_allclose(m.q[-1], [0.5, 0, 0, 0.4, -0.9, 0.6], atol=1e-9)  # …and settles at rest
    assert np.abs(m.qd[-1]).max() < 1e-9


def test_luxo_jump_with_muscles(jump):
    m = shipped("luxo-jump-muscles")  # the built-in muscle scene
    assert converged(m), m.summary.get("reason")
    assert m.muscle_rest.shape == (101, 3) and list(m.muscle_name) == ["theta1", "theta2", "theta3"]
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    # the muscle law at every sample: τ = k_s (θ̄ − θ) − k_d θ̇ (docs/problems.md: 50 N·m/rad, 0.5 N·m·s/rad)
    j = [3, 4, 5]
    np.testing.assert_allclose(m.tau[:, j], 50.0 * (m.muscle_rest - m.q[:, j]) - 0.5 * m.qd[:, j], rtol=1e-9, atol=1e-9)
    # with free rest angles any torque is reachable, so the least ∫Στ² is the torque jump's own — up
    # to the local optimum each solve lands in: since touchdown and lift-off are at rest they land
    # in two (J = 34.63 and 34.93, torques up to 18 N·m apart near t = 0.59 s; equal to 1e-6 before)
    assert m.objective == pytest.approx(jump.objective, rel=0.02)


def test_contact_phase_errors_name_the_field():
    task = st.Task(st.characters.luxo(), 1.0, 10)
    with pytest.raises(st.TaskError, match="no named point 'foot'"):
        task.during(0, 0.3).contact("foot")
    with pytest.raises(st.TaskError, match="ends"):
        task.during(0.5, 0.3)


@pytest.mark.parametrize(
    "name", [pytest.param("luxo-long", marks=pytest.mark.refinement), "luxo-ski", "luxo-no-tilt", "luxo-heavy-head"]
)
def test_luxo_variants_meet_their_tasks(name, jump):
    m = st.load_scene(name).solve()
    assert converged(m), m.summary.get("reason")
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    if name == "luxo-long":
        np.testing.assert_allclose(m.q[-1, :2], [1.0, 0.0], atol=1e-9)
        assert m.solved, m.summary.get("reason")  # refined until it replays
        # in its 0.4 s flight the centre of mass (forward kinematics of q) falls freely: on a parabola
        # of curvature −g, at constant horizontal speed (least squares over the flight's samples;
        # on finite differences' 120 steps, which do not replay, its second differences reach −105 m/s²)
        lamp = st.characters.luxo()
        flight = (m.t > 0.4 + 1e-9) & (m.t < 0.8 - 1e-9)
        t = m.t[flight]
        com = _com(lamp, m.q)[flight]
        z, x = com[:, 2], com[:, 0]
        cz, cx = np.polyfit(t, z, 2), np.polyfit(t, x, 2)
        assert 2 * cz[0] == pytest.approx(-9.81, rel=1e-3) and abs(2 * cx[0]) < 1e-2
        assert np.abs(np.polyval(cz, t) - z).max() < 1e-4 and np.abs(np.polyval(cx, t) - x).max() < 1e-4
    if name == "luxo-ski":
        np.testing.assert_allclose(m.q[-1, :2], [0.5, -0.2], atol=1e-9)
        np.testing.assert_allclose(m.contact_point[65:, :, 2], -0.2, atol=1e-9)  # it lands on the lower floor
    if name == "luxo-heavy-head":
        assert m.contact_force[..., 2].max() <= 70.632 + 1e-6
        assert m.objective > jump.objective  # a heavier head costs more
    if name == "luxo-no-tilt":
        assert np.abs(jump.q[:, 2]).max() > 0.3 + 1e-3  # the plain jump tilts more …
        assert np.abs(m.q[:, 2]).max() <= 0.3 + 1e-7  # … this one does not
        assert m.objective > jump.objective


def test_luxo_hurdle_clears_it(jump):
    m = shipped("luxo-hurdle")
    assert converged(m), m.summary.get("reason")
    assert m.contact_point[50, :, 2].min() >= 0.3 - 1e-7  # it clears the hurdle
    assert jump.contact_point[50, :, 2].min() < 0.3 - 1e-3  # which the plain jump would not
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    assert m.objective > jump.objective


def _head_motion(m):
    """The head's absolute angle and the second differences of its centre of mass and angle,
    from the written q through forward kinematics (independent of the objective's expression)."""
    lamp = st.characters.luxo()
    fk = st.forward_kinematics(lamp, m.q)
    R, p = fk["body_rotation"]["head"], fk["body_position"]["head"]
    com = p + R @ np.asarray(lamp.bodies[-1].com)
    angle = np.arctan2(R[:, 0, 2], R[:, 0, 0])
    h = m.t[1] - m.t[0]
    acc = np.diff(com, 2, axis=0) / h**2
    alpha = np.diff(angle, 2) / h**2
    return angle, h * (np.sum(acc**2) + np.sum(alpha**2))


def test_luxo_soup_keeps_the_head_level(jump):
    m = shipped("luxo-soup")
    assert converged(m), m.summary.get("reason")
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    angle, sloshing = _head_motion(m)
    angle0, sloshing0 = _head_motion(jump)
    rest = 0.4 - 0.9 + 0.6  # the head's absolute angle in the rest pose
    assert np.abs(angle - rest).max() <= 0.05 + 1e-7
    assert np.abs(angle0 - rest).max() > 0.2  # the plain jump swings its head far more
    assert sloshing < 0.5 * sloshing0
    k = int(np.argmin(np.abs(m.t - 0.5)))  # (the scene is Hermite–Simpson's: knots and midpoints)
    assert m.contact_point[k, :, 2].min() > 0.0 and m.q[k, 1] > 0.05  # and it still jumps


def test_body_acceleration_term_is_the_second_derivative_of_forward_kinematics():
    """The integrand |a|² + |α|² along a smooth path q(t), against central differences of the
    head's centre of mass and angle from forward kinematics."""
    import casadi as ca

    from spacetime.formulation.objectives import INTEGRANDS
    from spacetime.task.objectives import BodyAcceleration

    lamp = st.characters.luxo()
    rng = np.random.default_rng(3)
    a, b, c = rng.normal(size=(3, 6))

    def q_of(t):
        return a + b * t + c * t**2 + 0.3 * np.sin(3 * t)

    q, qd, qdd = (ca.SX.sym(n, 6) for n in ("q", "qd", "qdd"))
    f = ca.Function(
        "f", [q, qd, qdd], [INTEGRANDS[BodyAcceleration](st.body_acceleration("head"), q, qd, qdd, None, lamp)]
    )
    t0, e = 0.4, 1e-4
    exact = float(f(q_of(t0), b + 2 * c * t0 + 0.9 * np.cos(3 * t0), 2 * c - 2.7 * np.sin(3 * t0)))
    fk = st.forward_kinematics(lamp, np.array([q_of(t0 - e), q_of(t0), q_of(t0 + e)]))
    R, p = fk["body_rotation"]["head"], fk["body_position"]["head"]
    com = p + R @ np.asarray(lamp.bodies[-1].com)
    angle = np.unwrap(np.arctan2(R[:, 0, 2], R[:, 0, 0]))
    fd = np.sum(((com[2] - 2 * com[1] + com[0]) / e**2) ** 2) + ((angle[2] - 2 * angle[1] + angle[0]) / e**2) ** 2
    assert exact == pytest.approx(fd, rel=1e-4)


def test_fatrop_reaches_ipopts_optimum_on_luxo():
    """FATROP (a Riccati interior point) and IPOPT (MUMPS on the whole KKT matrix) are different
    algorithms: on luxo-jump's finite-difference NLP, N = 100, FATROP must stop as solved at
    IPOPT's optimum. Its unscaled stopping test ran to the iteration limit at 1e-9 (TOLERANCE_FLOOR)."""
    task = st.load_scene("luxo-jump").with_steps(100)
    common = dict(representation="fd", refinements=0, refine=False, residuals=False)
    ip = task.solve(solver="ipopt", **common)
    fa = task.solve(solver="fatrop", **common)
    for m in (ip, fa):  # 100 finite-difference steps do not replay: the equations hold, the grid is coarse
        assert m.status == "unresolved", m.summary.get("reason")
    assert abs(fa.objective - ip.objective) <= 5e-3 * ip.objective
    assert fa.summary["iterations"] < 150
