"""P4: the five-link biped's periodic walk through the heel-strike map, checked with MuJoCo."""

import mujoco
import numpy as np
import pytest

import spacetime as st
from conftest import converged, mujoco_at, shipped
from spacetime.results.check import mujoco_residuals


@pytest.fixture(scope="module")
def walk():
    m = shipped("biped5-walk")
    assert converged(m), m.summary.get("reason")
    return m


def _mujoco_m_and_j(m, k, site):
    model, data, M = mujoco_at(m.model_xml, m.q[k])
    J = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, J, None, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site))
    return M, J[[0, 2]]


def test_walk_obeys_newton_and_the_ground(walk):
    m = walk
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    assert list(m.contact_name) == ["foot_left"]
    f = m.contact_force[:, 0]
    assert f[:, 2].min() >= -1e-9 and (np.abs(f[:, 0]) <= f[:, 2] + 1e-6).all()  # unilateral, μ = 1
    np.testing.assert_allclose(m.contact_point[:, 0, [0, 2]], 0.0, atol=1e-9)  # stance foot at the origin
    fk = st.forward_kinematics(st.characters.biped5(), m.q)["point"]["foot_right"]
    assert fk[1:-1, 2].min() >= -1e-9 and fk[40, 2] >= 0.05 - 1e-9  # the swing foot clears the ground
    np.testing.assert_allclose(fk[-1, [0, 2]], [0.5, 0.0], atol=1e-9)  # and lands one step ahead
    assert m.q[:, [4, 6]].min() >= -1e-9  # knees flex, never hyperextend
    # the last sample's ground force is of the order of the weight, not a one-sample kick
    assert f[-1, 2] < 2 * 40.0 * 9.81


def test_walk_is_periodic_through_the_heel_strike(walk):
    m = walk
    perm = [0, 1, 2, 5, 6, 3, 4]
    np.testing.assert_allclose(m.q[0], m.q[-1][perm] - np.array([0.5, 0, 0, 0, 0, 0, 0]), atol=1e-9)
    # the impact computed independently from MuJoCo's mass matrix and the foot's Jacobian
    M, J = _mujoco_m_and_j(m, -1, "foot_right")
    qd = m.qd[-1]
    A = J @ np.linalg.solve(M, J.T)
    impulse = -np.linalg.solve(A, J @ qd)
    qd_plus = qd + np.linalg.solve(M, J.T @ impulse)
    assert impulse[1] > 0 and abs(impulse[0]) <= impulse[1]  # pushes up, inside the friction cone
    np.testing.assert_allclose(m.qd[0], qd_plus[perm], atol=1e-7)
    # the foot that leaves the ground at t = 0 moves upward; the one that lands, downward
    _, J0 = _mujoco_m_and_j(m, 0, "foot_right")
    assert (J0 @ m.qd[0])[1] >= -1e-9 and (J @ qd)[1] <= 1e-9


def test_walk_energy_balance(walk):
    """Over the step the actuators' work replaces what the heel strike dissipates."""
    m = walk
    ke = []
    for k in (0, -1):
        M, _ = _mujoco_m_and_j(m, k, "foot_right")
        ke.append(0.5 * m.qd[k] @ M @ m.qd[k])
    P = np.einsum("kj,kj->k", m.tau, m.qd)
    h = m.t[1] - m.t[0]
    work = h * (P.sum() - (P[0] + P[-1]) / 2)
    lost = ke[1] - ke[0]  # the potential energy is the same at both ends (legs swapped)
    assert lost > 1.0
    assert work == pytest.approx(lost, rel=0.02)


def test_walk_scene_round_trips(walk, tmp_path):
    walk.save(tmp_path / "w")
    t = st.load_scene(tmp_path / "w" / "task.toml")
    assert t.periodic_map is not None and t.periodic_map.impact == "foot_right"
    assert len(t.point_velocities) == 2 and len(t.hint_points) == 3
    again = t.solve()
    assert converged(again) and again.summary["objective"] == pytest.approx(walk.summary["objective"], rel=1e-6)


@pytest.fixture(scope="module")
def ankle_walk():
    m = shipped("biped5-walk-ankle")
    assert converged(m), m.summary.get("reason")
    return m


def _angular_momentum_y(m, k, about):
    """The whole body's angular momentum about a world point (y component), from MuJoCo."""
    model = mujoco.MjModel.from_xml_string(m.model_xml)
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = m.q[k], m.qd[k]
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    mass = model.body_subtreemass[0]
    c, v, L = data.subtree_com[0], data.subtree_linvel[0], data.subtree_angmom[0]
    return float((L + np.cross(c - np.asarray(about), mass * v))[1])


def test_ankle_walk_pins_the_foot_and_repeats(ankle_walk, walk):
    m = ankle_walk
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    assert m.contact_name.size == 0  # a pinned foot, no contact force
    ch = st.characters.biped5_pinned()
    fk = st.forward_kinematics(ch, m.q)
    foot = fk["point"]["foot_swing"]
    np.testing.assert_allclose(foot[-1, [0, 2]], [0.5, 0.0], atol=1e-9)
    assert foot[1:-1, 2].min() >= -1e-9

    def angle(R):
        return np.arctan2(R[..., 0, 2], R[..., 0, 0])

    rot = fk["body_rotation"]
    for a, b in (("tibia_stance", "tibia_swing"), ("femur_stance", "femur_swing"), ("torso", "torso")):
        assert angle(rot[a][0]) == pytest.approx(angle(rot[b][-1]), abs=1e-9)  # the legs' roles swap
    # a plastic impact conserves the angular momentum about the point that strikes
    before = _angular_momentum_y(m, -1, foot[-1])
    after = _angular_momentum_y(m, 0, (0.0, 0.0, 0.0))
    assert after == pytest.approx(before, rel=1e-6)
    # an ankle torque can only help: the passive-ankle walk is one of its motions
    assert m.objective < walk.objective
