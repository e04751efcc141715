"""Free roots: quaternion orientations stepped on the rotation manifold (no gimbal lock)."""

import numpy as np
import pytest

import spacetime as st
from conftest import converged
from spacetime.model import Body, Joint, Tree
from spacetime.results.check import mujoco_residuals

mujoco = pytest.importorskip("mujoco")


def _box():
    I = ((0.03, 0.0, 0.0), (0.0, 0.05, 0.0), (0.0, 0.0, 0.07))  # principal axes along x, y, z
    return Tree.make(
        "box",
        [Body("box", -1, (0.0, 0.0, 1.0), 2.0, (0.0, 0.0, 0.0), I, joints=(Joint("root", "free", actuated=False),))],
    )


def _quat(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return [np.cos(angle / 2), *(np.sin(angle / 2) * axis)]


@pytest.mark.parametrize("axis,index", [((1, 0, 0), 3), ((0, 0, 1), 5)])
def test_a_tossed_box_turns_a_full_circle_about_a_principal_axis(axis, index):
    # free flight from a given state (nothing to optimize: the motion is the simulation): the
    # centre follows the parabola, the spin about a principal axis stays constant; a whole turn
    # about x passes through every pitch angle that breaks an Euler-angle set
    box = _box()
    T, spin = 1.0, 2 * np.pi
    v0 = [0.5, 0.0, 9.81 * T / 2]
    w = np.zeros(6)
    w[:3], w[index] = v0, spin
    task = st.Task(box, duration=T, steps=100)
    task.at(0.0).pose([0, 0, 1, 1, 0, 0, 0], velocity=w)
    task.minimize(st.acceleration())
    m = task.solve()
    assert converged(m), m.summary.get("reason")
    np.testing.assert_allclose(np.linalg.norm(m.q[:, 3:7], axis=1), 1.0, atol=1e-12)
    for k in (25, 50, 100):  # a quarter turn at a quarter of the time, …, back round at the end
        assert abs(abs(np.dot(m.q[k, 3:7], _quat(axis, spin * m.t[k]))) - 1) < 1e-9
    np.testing.assert_allclose(m.qd[:, index], spin, atol=1e-8)
    np.testing.assert_allclose(m.q[:, 2], 1.0 + v0[2] * m.t - 9.81 / 2 * m.t**2, atol=1e-9)
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6


@pytest.mark.parametrize("axis", [(0, 1, 0), (1, 1, 0)])
def test_a_driven_box_turns_through_gimbal_lock(axis):
    # an actuated root (a box with jets and reaction wheels) from rest to rest, turned by π/2 about
    # y — where ZYX Euler angles lose a degree of freedom — or about a skew axis; least effort
    I = ((0.03, 0.0, 0.0), (0.0, 0.05, 0.0), (0.0, 0.0, 0.07))
    box = Tree.make("box", [Body("box", -1, (0.0, 0.0, 1.0), 2.0, (0.0, 0.0, 0.0), I, joints=(Joint("root", "free"),))])
    goal = _quat(axis, np.pi / 2)
    task = st.Task(box, duration=1.0, steps=50)
    task.at(0.0).pose([0, 0, 1, 1, 0, 0, 0], velocity=0)
    task.at(1.0).pose([0.3, 0.0, 1.2, *goal], velocity=0)
    task.minimize(st.effort())
    m = task.solve()
    assert converged(m), m.summary.get("reason")
    assert abs(abs(np.dot(m.q[-1, 3:7], goal)) - 1) < 1e-9
    np.testing.assert_allclose(m.q[-1, :3], [0.3, 0.0, 1.2], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(m.q[:, 3:7], axis=1), 1.0, atol=1e-12)
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    # about a principal axis the optimal turn stays on it (by symmetry), the short way; about a
    # skew axis the anisotropic inertia bends the path a little
    k = 25
    a = np.asarray(axis) / np.linalg.norm(axis)
    cos = np.dot(m.q[k, 4:7] / np.linalg.norm(m.q[k, 4:7]), a)
    assert cos > (1 - 1e-6 if np.count_nonzero(axis) == 1 else 0.99)


def test_partial_quaternion_in_a_pose_is_refused():
    task = st.Task(_box(), duration=1.0, steps=10)
    task.at(0.0).pose(root_qw=1.0)
    task.minimize(st.acceleration())
    with pytest.raises(st.TaskError, match="part of a quaternion"):
        task.solve()


def test_bspline_on_rotations_is_refused_clearly():
    task = st.Task(_box(), duration=1.0, steps=10)
    task.minimize(st.acceleration())
    with pytest.raises(st.TaskError, match="B-splines on rotations"):
        task.solve(representation="bspline")


def test_humanoid_in_free_flight_needs_no_torque():
    # tossed straight up from its standing pose, it lands back at the same height T later; holding
    # the pose in free fall costs nothing (every body falls alike), so the optimum is τ = 0
    h = st.characters.humanoid()
    T = 0.4
    v = np.zeros(h.nv)
    v[2] = 9.81 * T / 2
    task = st.Task(h, duration=T, steps=10)
    task.at(0.0).pose(h.rest, velocity=v)
    task.minimize(st.effort())
    m = task.solve()
    assert converged(m), m.summary.get("reason")
    assert np.abs(m.tau).max() < 1e-3
    np.testing.assert_allclose(m.q[:, 2], h.rest[2] + v[2] * m.t - 9.81 / 2 * m.t**2, atol=1e-6)
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6


def test_resampling_a_turning_motion_keeps_its_chain_and_dynamics():
    # a box spinning at a constant rate about a principal axis in free flight, given as a motion
    # on 20 steps whose quaternions are saved with alternating signs (q and −q are one rotation):
    # resampled onto 40 steps, the guess has the analytic poses, rates and no chain gap
    from types import SimpleNamespace

    from spacetime.formulation.problem import Problem

    box, T, spin = _box(), 1.0, 3.0
    task = st.Task(box, duration=T, steps=40)
    task.at(0.0).pose([0, 0, 1, 1, 0, 0, 0])
    task.minimize(st.acceleration())
    tc = np.linspace(0, T, 21)
    q = np.array([[0.4 * t, 0, 1 + t**2, *_quat((0, 0, 1), spin * t)] for t in tc])
    q[1::2, 3:7] *= -1
    qd = np.array([[0.4, 0, 2 * t, 0, 0, spin] for t in tc])
    zeros = np.zeros((21, 6))
    qdd = zeros.copy()
    qdd[:, 2] = 2.0  # z = 1 + t²
    coarse = SimpleNamespace(q=q, qd=qd, qdd=qdd, t=tc, tau=zeros, contact_name=[], muscle_rest=np.zeros((21, 0)))
    p = Problem(task, "fd")
    w = p.guess_from_motion(coarse)
    Z = np.zeros(p.nz * p.nlp.S)
    Z[: w.size] = w
    kin = p.kinematics(Z.reshape(p.nlp.S, p.nz).T)
    tf = np.linspace(0, T, 41)
    for k in (0, 7, 40):  # the cubic through (q, q̇) is exact for the parabola and the spin
        assert abs(abs(np.dot(kin["q"][k, 3:7], _quat((0, 0, 1), spin * tf[k]))) - 1) < 1e-9
        np.testing.assert_allclose(kin["q"][k, :3], [0.4 * tf[k], 0, 1 + tf[k] ** 2], atol=1e-12)
    np.testing.assert_allclose(kin["qd"][:, 5], spin, atol=1e-9)  # at the ends too (central ghosts)
    np.testing.assert_allclose(kin["qd"][:, 0], 0.4, atol=1e-12)
    assert p.residuals(w)["constraint_violation_by_kind"]["chain"] < 1e-12


def _tumble(n):
    box = _box()
    w = np.array([0.0, 0.0, 0.0, 0.3, 4.0, 0.3])
    task = st.Task(box, duration=3.0, steps=n)
    task.at(0.0).pose([0, 0, 1, 1, 0, 0, 0], velocity=w)
    task.minimize(st.acceleration())
    return task.solve(representation="hermite-simpson", refinements=0)


def _off_mujoco(m) -> float:
    """The orientation's largest distance (rad) from MuJoCo's own RK4 integration of the flight."""
    model = mujoco.MjModel.from_xml_string(m.model_xml)
    model.opt.integrator, model.opt.timestep = int(mujoco.mjtIntegrator.mjINT_RK4), 1e-4
    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:] = m.q[0], m.qd[0]
    worst = 0.0
    for k in range(1, m.t.size):
        while d.time < m.t[k] - 1e-9:
            mujoco.mj_step(model, d)
        err = np.zeros(6)
        mujoco.mj_differentiatePos(model, err, 1.0, m.q[k], d.qpos)
        worst = max(worst, float(np.abs(err[3:]).max()))
    return worst


def test_hermite_simpson_tumbles_as_mujoco_does():
    """The box spun about its intermediate axis (y) with a small wobble flips over (Dzhanibekov's
    effect): torque-free flight, nothing to optimize. Hermite–Simpson steps the orientation along
    the rotation manifold with the angular velocities' Lie bracket; MuJoCo's own integration of the
    whole flight from the same start ends at the same orientation, to fourth order in the step
    (halving it divides the error by about 16; without the bracket by 4), and the replay holds."""
    m = _tumble(60)
    assert m.solved, m.summary.get("reason")
    assert m.q.shape == (121, 7)
    np.testing.assert_allclose(np.linalg.norm(m.q[:, 3:7], axis=1), 1.0, atol=1e-12)
    off60 = _off_mujoco(m)
    assert off60 < 2e-5  # rad, after 3 s of an unstable spin (measured 4.2e-6; 2.4e-3 without the bracket)
    assert np.abs(m.qd[:, 4]).min() < 1.0  # the spin about y passes through a flip
    assert m.summary["replay"]["max_relative_defect"] < 1e-4
    assert _off_mujoco(_tumble(30)) / off60 > 10  # fourth order: 16 (second order: 4)
