"""Articulated dynamics against MuJoCo: inverse dynamics, mass matrix, point positions and Jacobians."""

import casadi as ca
import numpy as np
import pytest

import spacetime as st
from spacetime.dynamics import inverse_dynamics
from spacetime.dynamics.tree import inverse_dynamics_tree, point_position_tree
from spacetime.model import Body, Joint, Tree, to_mjcf

mujoco = pytest.importorskip("mujoco")


def _mixed_tree():
    """A 3D tree in the style other projects write: slide/hinge root, branches, off-axis anchors,
    tilted body frames, full inertia tensors."""
    I = ((0.02, 0.001, -0.002), (0.001, 0.03, 0.0005), (-0.002, 0.0005, 0.025))
    q = np.array([0.9, 0.1, -0.3, 0.2])
    q = tuple(q / np.linalg.norm(q))
    bodies = [
        Body(
            "root",
            -1,
            (0.1, 0.0, 1.0),
            3.0,
            (0.01, 0.02, -0.03),
            I,
            joints=(Joint("rx", "slide", (1, 0, 0)), Joint("rz", "slide", (0, 0, 1)), Joint("ry", "hinge", (0, 1, 0))),
        ),
        Body(
            "a",
            0,
            (0.2, 0.1, 0.0),
            1.5,
            (0.0, 0.0, -0.2),
            I,
            quat=q,
            joints=(Joint("a1", "hinge", (0.3, 0.5, 0.8), anchor=(0.01, 0.0, 0.02)),),
        ),
        Body(
            "b",
            1,
            (0.0, 0.0, -0.4),
            0.7,
            (0.05, 0.0, -0.1),
            I,
            joints=(Joint("b1", "hinge", (1, 0, 0)), Joint("b2", "slide", (0, 0.6, 0.8))),
            points=(("tip", (0.0, 0.1, -0.3)),),
        ),
        Body(
            "c",
            0,
            (-0.2, 0.0, 0.0),
            1.1,
            (0.0, 0.0, -0.15),
            I,
            quat=(0.0, 0.0, 0.0, 1.0),
            joints=(Joint("c1", "hinge", (0, 1, 0)),),
        ),
    ]
    return Tree.make("mixed", bodies)


TREES = {"arm3": st.characters.arm3, "luxo": st.characters.luxo, "biped5": st.characters.biped5, "mixed": _mixed_tree}


@pytest.fixture(params=list(TREES))
def tree_and_model(request, tmp_path):
    tree = TREES[request.param]()
    path = tmp_path / "m.xml"
    path.write_text(to_mjcf(tree))
    model = mujoco.MjModel.from_xml_path(str(path))
    return tree, model


def test_coordinates_match_mujoco(tree_and_model):
    tree, model = tree_and_model
    assert model.nq == tree.nq and model.nv == tree.nv
    assert [model.joint(i).name for i in range(model.njnt)] == list(tree.coord_names)


def test_inverse_dynamics_and_mass_matrix_equal_mujoco(tree_and_model):
    tree, model = tree_and_model
    data = mujoco.MjData(model)
    q, qd, qdd = (ca.SX.sym(n, tree.nq) for n in ("q", "qd", "qdd"))
    idf = ca.Function("id", [q, qd, qdd], [inverse_dynamics_tree(tree, q, qd, qdd)])
    Mf = ca.Function("M", [q], [ca.jacobian(inverse_dynamics_tree(tree, q, qd, qdd), qdd)])
    rng = np.random.default_rng(0)
    for _ in range(50):
        x, v, a = (rng.uniform(-2, 2, tree.nq) for _ in range(3))
        data.qpos[:], data.qvel[:], data.qacc[:] = x, v, a
        mujoco.mj_inverse(model, data)
        np.testing.assert_allclose(np.asarray(idf(x, v, a)).ravel(), data.qfrc_inverse, atol=1e-9, rtol=0)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        np.testing.assert_allclose(np.asarray(Mf(x)), M, atol=1e-9, rtol=0)


def test_point_positions_and_jacobians_equal_mujoco(tree_and_model):
    tree, model = tree_and_model
    data = mujoco.MjData(model)
    names = [n for b in tree.bodies for n, _ in b.points]
    q = ca.SX.sym("q", tree.nq)
    rng = np.random.default_rng(1)
    for name in names:
        bi, local = tree.point(name)
        pos = point_position_tree(tree, q, bi, local)
        f = ca.Function("p", [q], [pos, ca.jacobian(pos, q)])
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
        for _ in range(50):
            x = rng.uniform(-2, 2, tree.nq)
            data.qpos[:] = x
            mujoco.mj_forward(model, data)
            jp = np.zeros((3, model.nv))
            mujoco.mj_jacSite(model, data, jp, None, sid)
            p, J = f(x)
            np.testing.assert_allclose(np.asarray(p).ravel(), data.site_xpos[sid], atol=1e-9, rtol=0)
            np.testing.assert_allclose(np.asarray(J), jp, atol=1e-9, rtol=0)


def test_numeric_inverse_dynamics_uses_the_same_equations():
    arm = st.characters.arm3()
    # hanging at rest needs no torque; held horizontal, the shoulder carries the whole arm
    assert np.abs(inverse_dynamics(arm, np.zeros(3), np.zeros(3), np.zeros(3))).max() < 1e-12
    # q1 = π/2 turns the hanging arm to −x; gravity then pulls it about −y, so holding it takes
    # +Σ m g |x_com| at the shoulder and +m g l/2 at the wrist
    tau = inverse_dynamics(arm, [np.pi / 2, 0, 0], np.zeros(3), np.zeros(3))[0]
    g, m, l = 9.81, 1.0, 0.5
    assert tau[0] == pytest.approx(g * m * (l / 2 + 3 * l / 2 + 5 * l / 2), rel=1e-12)
    assert tau[1] == pytest.approx(g * m * (l / 2 + 3 * l / 2), rel=1e-12)
    assert tau[2] == pytest.approx(g * m * l / 2, rel=1e-12)


def test_luxo_parameters_and_rest_pose():
    lamp = st.characters.luxo()
    assert lamp.coord_names == ("x", "z", "phi", "theta1", "theta2", "theta3")
    assert lamp.actuated_dofs == ("theta1", "theta2", "theta3")
    assert lamp.total_mass == pytest.approx(2.1)
    np.testing.assert_array_equal(lamp.rest, [0, 0, 0, 0.4, -0.9, 0.6])
    # standing still in the rest pose the joints hold the arms, the root needs the floor: the
    # vertical generalized force is the whole weight
    tau = inverse_dynamics(lamp, lamp.rest, np.zeros(6), np.zeros(6))[0]
    assert tau[1] == pytest.approx(2.1 * 9.81, rel=1e-12)
    assert tau[0] == pytest.approx(0.0, abs=1e-12)


def test_biped5_parameters():
    b = st.characters.biped5()
    assert b.total_mass == pytest.approx(20 + 2 * (6.8 + 3.2))
    assert b.actuated_dofs == ("hip_left", "knee_left", "hip_right", "knee_right")
    fk = st.forward_kinematics(b, b.rest)
    np.testing.assert_allclose(fk["point"]["foot_left"], [0, 0, 0], atol=1e-12)  # straight legs, hip at 0.8 m


def _floating_tree():
    """A free root with a ball-jointed limb and a hinge below it (quaternions in qpos)."""
    I = ((0.05, 0.002, 0.0), (0.002, 0.04, -0.001), (0.0, -0.001, 0.03))
    bodies = [
        Body("pelvis", -1, (0.0, 0.0, 1.0), 10.0, (0.0, 0.01, 0.02), I, joints=(Joint("root", "free"),)),
        Body(
            "thigh",
            0,
            (0.1, 0.0, -0.1),
            5.0,
            (0.0, 0.0, -0.2),
            I,
            quat=(0.98, 0.0, 0.2, 0.0),
            joints=(Joint("hip", "ball", anchor=(0.0, 0.01, 0.0)),),
        ),
        Body(
            "shin",
            1,
            (0.0, 0.0, -0.4),
            3.0,
            (0.0, 0.0, -0.2),
            I,
            joints=(Joint("knee", "hinge", (0, 1, 0)),),
            points=(("foot", (0.0, 0.0, -0.4)),),
        ),
    ]
    return Tree.make("floating", bodies)


def _random_state(tree, rng):
    q = rng.uniform(-1, 1, tree.nq)
    i = 0
    for j in tree.joints:  # unit quaternions where the joint has one
        if j.type == "free":
            q[i + 3 : i + 7] /= np.linalg.norm(q[i + 3 : i + 7])
            i += 7
        elif j.type == "ball":
            q[i : i + 4] /= np.linalg.norm(q[i : i + 4])
            i += 4
        else:
            i += 1
    return q, rng.uniform(-2, 2, tree.nv), rng.uniform(-2, 2, tree.nv)


def test_free_and_ball_joints_equal_mujoco(tmp_path):
    tree = _floating_tree()
    assert (tree.nq, tree.nv) == (7 + 4 + 1, 6 + 3 + 1)
    model = mujoco.MjModel.from_xml_string(to_mjcf(tree))
    assert (model.nq, model.nv) == (tree.nq, tree.nv)
    data = mujoco.MjData(model)
    q, qd, qdd = ca.SX.sym("q", tree.nq), ca.SX.sym("qd", tree.nv), ca.SX.sym("qdd", tree.nv)
    expr = inverse_dynamics_tree(tree, q, qd, qdd)
    f = ca.Function("id", [q, qd, qdd], [expr, ca.jacobian(expr, qdd)])
    bi, local = tree.point("foot")
    pos = point_position_tree(tree, q, bi, local)
    fp = ca.Function("p", [q], [pos])
    rng = np.random.default_rng(7)
    for _ in range(50):
        x, v, a = _random_state(tree, rng)
        data.qpos[:], data.qvel[:], data.qacc[:] = x, v, a
        mujoco.mj_inverse(model, data)
        tau, M = f(x, v, a)
        np.testing.assert_allclose(np.asarray(tau).ravel(), data.qfrc_inverse, atol=1e-9, rtol=0)
        Mm = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, Mm)
        np.testing.assert_allclose(np.asarray(M), Mm, atol=1e-9, rtol=0)
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(np.asarray(fp(x)).ravel(), data.site_xpos[0], atol=1e-9, rtol=0)
    # and the loader reads the same joints back
    path = tmp_path / "f.xml"
    path.write_text(to_mjcf(tree))
    back = st.load_character(path)
    assert back.coord_names == tree.coord_names and back.dof_names == tree.dof_names


def test_humanoid_equals_mujoco():
    h = st.characters.humanoid()
    assert (h.nq, h.nv) == (36, 30)
    assert h.total_mass == pytest.approx(70.0)
    assert not any(h.actuated[:6]) and all(h.actuated[6:])  # every joint but the root
    points = [n for b in h.bodies for n, _ in b.points]
    corners = [n for n in points if n.count("_") == 2]  # heel_in_left …: four corners a sole
    assert len(corners) == 8 and len(points) == 17  # and 9 motion capture markers (wrists, balls, …)
    from spacetime.model.load import load_character  # noqa: F401  (the builtin is the shipped file)

    model = mujoco.MjModel.from_xml_string(to_mjcf(h))  # the shipped file itself, limits included
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    data = mujoco.MjData(model)
    q, qd, qdd = ca.SX.sym("q", h.nq), ca.SX.sym("qd", h.nv), ca.SX.sym("qdd", h.nv)
    e = inverse_dynamics_tree(h, q, qd, qdd)
    f = ca.Function("id", [q, qd, qdd], [e, ca.jacobian(e, qdd)])
    rng = np.random.default_rng(8)
    for _ in range(50):
        x, v, a = _random_state(h, rng)
        data.qpos[:], data.qvel[:], data.qacc[:] = x, v, a
        mujoco.mj_inverse(model, data)
        tau, M = f(x, v, a)
        np.testing.assert_allclose(np.asarray(tau).ravel(), data.qfrc_inverse, atol=1e-9, rtol=0)
        Mm = np.zeros((h.nv, h.nv))
        mujoco.mj_fullM(model, data, Mm)
        np.testing.assert_allclose(np.asarray(M), Mm, atol=1e-9, rtol=0)
    # standing in the rest pose, the soles are on the floor
    fk = st.forward_kinematics(h, h.rest)
    soles = corners + [f"{part}_{side}" for part in ("heel", "toe") for side in ("left", "right")]
    assert max(abs(fk["point"][n][2]) for n in soles) < 1e-12
