"""Forward and inverse kinematics, forward and inverse dynamics, simulation."""

import numpy as np
import pytest

import spacetime as st
from conftest import converged

mujoco = pytest.importorskip("mujoco")


def test_forward_kinematics_matches_mujoco():
    lamp = st.characters.luxo()
    model = mujoco.MjModel.from_xml_string(st.model.to_mjcf(lamp))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    Q = rng.uniform(-1, 1, (20, lamp.nq))
    fk = st.forward_kinematics(lamp, Q)
    for k, q in enumerate(Q):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        for i, b in enumerate(lamp.bodies):
            np.testing.assert_allclose(fk["body_position"][b.name][k], data.xpos[i + 1], atol=1e-12)
            np.testing.assert_allclose(fk["body_rotation"][b.name][k], data.xmat[i + 1].reshape(3, 3), atol=1e-12)
        for name in ("heel", "toe", "head_tip"):
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
            np.testing.assert_allclose(fk["point"][name][k], data.site_xpos[sid], atol=1e-12)
    one = st.forward_kinematics(lamp, lamp.rest)
    assert one["point"]["toe"].shape == (3,)
    np.testing.assert_allclose(one["point"]["toe"], [0.1, 0, 0], atol=1e-12)


def test_forward_dynamics_inverts_inverse_dynamics():
    arm = st.characters.arm3()
    rng = np.random.default_rng(4)
    K = 30
    q, qd, qdd = (rng.uniform(-2, 2, (K, arm.nq)) for _ in range(3))
    forces = {"tip3": rng.normal(size=(K, 3)), "tip1": [0.0, 0.0, 5.0]}  # pushes on the arm
    tau = st.inverse_dynamics(arm, q, qd, qdd, forces=forces)
    np.testing.assert_allclose(st.forward_dynamics(arm, q, qd, tau, forces=forces), qdd, atol=1e-9)
    # the pushes supply Jᵀf, so the actuators need less by exactly that
    bare = st.inverse_dynamics(arm, q, qd, qdd)
    assert np.abs(bare - tau).max() > 1e-3


def test_forward_dynamics_of_an_underactuated_lamp_falls_freely():
    lamp = st.characters.luxo()
    qdd = st.forward_dynamics(lamp, lamp.rest, np.zeros(6), np.zeros(3))[0]
    # no ground, no torques: the whole lamp falls at g; the internal joints do not accelerate
    # relative to each other from rest (gravity acts on all bodies alike)
    assert qdd[1] == pytest.approx(-9.81, abs=1e-9)
    assert np.abs(qdd[[0, 2, 3, 4, 5]]).max() < 1e-9
    # with its weight supplied at the sole it stands: the accelerations vanish if the joints hold
    hold = st.inverse_dynamics(lamp, lamp.rest, np.zeros(6), np.zeros(6))[0]
    assert hold[1] == pytest.approx(lamp.total_mass * 9.81)


def test_inverse_kinematics_reaches_and_reports_unreachable():
    arm = st.characters.arm3()
    target = np.array([0.6, 0.0, -0.9])
    res = st.inverse_kinematics(arm, {"tip3": target}, q0=[0.3, 0.3, 0.3])
    assert res.reached and res.errors["tip3"] < 1e-6
    np.testing.assert_allclose(st.forward_kinematics(arm, res.q)["point"]["tip3"], target, atol=1e-6)
    far = st.inverse_kinematics(arm, {"tip3": [2.0, 0.0, 0.0]})
    assert not far.reached
    assert far.errors["tip3"] == pytest.approx(0.5, abs=1e-4)  # it stretches to 1.5 m and stops
    with pytest.raises(st.ModelError, match="unknown point"):
        st.inverse_kinematics(arm, {"elbow": [0, 0, 0]})


def test_inverse_kinematics_leaves_an_axis_given_as_none_free():
    """As task.point takes them: (x, None, z) puts the point at x and z, its y wherever it
    falls. The arm swings in the x–z plane of its hinges; a target it reaches only with y free
    (its tip 1.2 m out, 0.3 m down) is reached, and the same target with y = 0.5 is not."""
    arm = st.characters.arm3()
    res = st.inverse_kinematics(arm, {"tip3": (0.7, None, -0.6)}, q0=[0.3, 0.3, 0.3])
    assert res.reached and res.errors["tip3"] < 1e-6
    tip = st.forward_kinematics(arm, res.q)["point"]["tip3"]
    np.testing.assert_allclose(tip[[0, 2]], [0.7, -0.6], atol=1e-6)
    assert not st.inverse_kinematics(arm, {"tip3": (0.7, 0.5, -0.6)}).reached
    with pytest.raises(st.ModelError, match="must be a world position .x, y, z., None for an axis left free"):
        st.inverse_kinematics(arm, {"tip3": (None, None, None)})
    with pytest.raises(st.ModelError, match="must be a world position"):
        st.inverse_kinematics(arm, {"tip3": (0.1, 0.2)})


def test_inverse_kinematics_with_fixed_coordinates():
    lamp = st.characters.luxo()
    rest_tip = st.forward_kinematics(lamp, lamp.rest)["point"]["head_tip"]
    goal = rest_tip + np.array([0.05, 0.0, -0.05])
    res = st.inverse_kinematics(lamp, {"head_tip": goal, "heel": [-0.1, 0, 0], "toe": [0.1, 0, 0]}, q0=lamp.rest)
    assert res.reached
    assert abs(res.q[0]) < 1e-6 and abs(res.q[1]) < 1e-6 and abs(res.q[2]) < 1e-6  # the sole stays put


@pytest.mark.parametrize("rep", ["fd", "bspline"])
def test_simulate_reproduces_a_solved_motion_over_a_short_horizon(rep):
    # re-integrating a solved motion's own torques (interpolated linearly) must follow it; at
    # N = 100 P2 is under-resolved (docs/problems.md), at N = 800 the drift over 0.25 s is < 1e-3 rad
    task = st.load_scene("arm3-reach").with_steps(800)
    m = task.solve(representation=rep)
    assert converged(m)
    arm = task.character
    T = 0.25
    sim = st.simulate(arm, m.q[0], m.qd[0], (m.t, m.tau), duration=T, dt=m.t[1] / 10)
    k = int(round(T / m.t[1]))
    err = np.abs(sim.q[-1] - m.q[k]).max()
    assert err < 1e-3, err


def test_free_fall_matches_mujoco_rk4():
    arm = st.characters.arm3()
    model = mujoco.MjModel.from_xml_string(st.model.to_mjcf(arm))
    model.opt.timestep = 1e-4
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    data = mujoco.MjData(model)
    data.qpos[:] = [0.5, -0.3, 0.2]
    for _ in range(2000):
        mujoco.mj_step(model, data)
    ours = st.simulate(arm, [0.5, -0.3, 0.2], np.zeros(3), lambda t: np.zeros(3), duration=0.2, dt=1e-4)
    np.testing.assert_allclose(ours.q[-1], data.qpos, atol=1e-8)


def test_point_jacobians_and_mass_matrix_of_the_humanoid_equal_mujoco():
    from test_tree_dynamics import _random_state

    h = st.characters.humanoid()
    model = mujoco.MjModel.from_xml_string(st.model.to_mjcf(h))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(11)
    for _ in range(50):
        q, _, _ = _random_state(h, rng)
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        for name in ("toe_out_left", "heel_in_right"):
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
            jp = np.zeros((3, model.nv))
            mujoco.mj_jacSite(model, data, jp, None, sid)
            np.testing.assert_allclose(st.point_jacobian(h, q, name), jp, atol=1e-9, rtol=0)
        M = np.zeros((h.nv, h.nv))
        mujoco.mj_fullM(model, data, M)
        np.testing.assert_allclose(st.mass_matrix(h, q), M, atol=1e-9, rtol=0)


def test_simulate_a_free_root_on_the_rotation_manifold():
    # the humanoid tossed with a spin, no torques: MuJoCo's RK4 and ours agree, the quaternions
    # stay unit, and the centre of mass follows the parabola
    h = st.characters.humanoid()
    model = mujoco.MjModel.from_xml_string(st.model.to_mjcf(h))
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT  # the shipped file's limits
    model.opt.timestep = 1e-3
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    data = mujoco.MjData(model)
    v0 = np.zeros(h.nv)
    v0[[2, 3, 5]] = [2.0, 1.5, -0.7]
    data.qpos[:], data.qvel[:] = h.rest, v0
    for _ in range(200):
        mujoco.mj_step(model, data)
    sim = st.simulate(h, h.rest, v0, lambda t: np.zeros(h.nu), duration=0.2, dt=1e-3)
    np.testing.assert_allclose(np.linalg.norm(sim.q[:, 3:7], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(sim.q[-1], data.qpos, atol=1e-6)
    np.testing.assert_allclose(sim.qd[-1], data.qvel, atol=1e-5)


def test_point_forces_on_a_free_root_use_the_velocity_jacobian():
    # Jᵀ f must use ∂(point velocity)/∂v; ∂p/∂q would be wrong where q holds a quaternion
    from test_tree_dynamics import _random_state

    h = st.characters.humanoid()
    model = mujoco.MjModel.from_xml_string(st.model.to_mjcf(h))
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT  # the shipped file's limits
    data = mujoco.MjData(model)
    rng = np.random.default_rng(12)
    q, v, a = _random_state(h, rng)
    f = np.array([10.0, -5.0, 300.0])
    data.qpos[:], data.qvel[:], data.qacc[:] = q, v, a
    mujoco.mj_inverse(model, data)
    jp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, None, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "toe_out_left"))
    tau = st.inverse_dynamics(h, q, v, a, forces={"toe_out_left": f})[0]
    np.testing.assert_allclose(tau, data.qfrc_inverse - jp.T @ f, atol=1e-8, rtol=0)
