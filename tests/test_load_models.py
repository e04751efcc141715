"""MJCF and URDF files in the styles other projects write, loaded through MuJoCo, against MuJoCo."""

import casadi as ca
import numpy as np
import pytest

import spacetime as st
from spacetime.dynamics.tree import inverse_dynamics_tree

mujoco = pytest.importorskip("mujoco")

WALKER = """<mujoco model="walker2d">
  <option gravity="0 0 -9.81"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <body name="torso" pos="0 0 1.25">
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 -1.25"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 -1.25"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0"/>
      <geom type="capsule" fromto="0 0 0.2 0 0 -0.2" size="0.05"/>
      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" range="-150 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="leg" pos="0 0 -0.45">
          <joint name="leg_joint" type="hinge" axis="0 -1 0" pos="0 0 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.04"/>
          <site name="foot" pos="0 0 -0.5"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="thigh_joint" gear="100"/>
    <motor joint="leg_joint" gear="100"/>
  </actuator>
</mujoco>
"""

URDF = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"><inertial><mass value="2"/><origin xyz="0 0 0.05"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="upper"><inertial><mass value="1.2"/><origin xyz="0 0 0.2" rpy="0.1 0 0"/>
    <inertia ixx="0.02" iyy="0.021" izz="0.003" ixy="0.001" ixz="0" iyz="0"/></inertial></link>
  <link name="bracket"><inertial><mass value="0.3"/><origin xyz="0.02 0 0"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="lower"><inertial><mass value="0.8"/><origin xyz="0 0 0.15"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="10"/></joint>
  <joint name="fix" type="fixed"><parent link="upper"/><child link="bracket"/><origin xyz="0 0 0.4"/></joint>
  <joint name="elbow" type="revolute"><parent link="bracket"/><child link="lower"/>
    <origin xyz="0 0 0.05"/><axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="30" velocity="10"/></joint>
</robot>
"""


@pytest.mark.parametrize("text,suffix", [(WALKER, ".xml"), (URDF, ".urdf")])
def test_loaded_model_agrees_with_mujoco(tmp_path, text, suffix):
    path = tmp_path / f"model{suffix}"
    path.write_text(text)
    robot = st.load_character(path)
    model = mujoco.MjModel.from_xml_path(str(path))
    # joint limits are inequality constraints of a task, not forces of the model: compare the
    # smooth dynamics (MuJoCo would add limit forces at random states outside the range)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    data = mujoco.MjData(model)
    assert robot.nq == model.nq
    q, qd, qdd = (ca.SX.sym(n, robot.nq) for n in ("q", "qd", "qdd"))
    f = ca.Function("id", [q, qd, qdd], [inverse_dynamics_tree(robot, q, qd, qdd)])
    rng = np.random.default_rng(2)
    for _ in range(50):
        x, v, a = (rng.uniform(-1.5, 1.5, robot.nq) for _ in range(3))
        data.qpos[:], data.qvel[:], data.qacc[:] = x, v, a
        mujoco.mj_inverse(model, data)
        np.testing.assert_allclose(np.asarray(f(x, v, a)).ravel(), data.qfrc_inverse, atol=1e-9, rtol=0)
    # and our own export of it loads in MuJoCo with the same dynamics
    again = mujoco.MjModel.from_xml_string(st.model.to_mjcf(robot))
    again.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    d2 = mujoco.MjData(again)
    d2.qpos[:], d2.qvel[:], d2.qacc[:] = x, v, a
    mujoco.mj_inverse(again, d2)
    np.testing.assert_allclose(d2.qfrc_inverse, data.qfrc_inverse, atol=1e-9, rtol=0)


def test_walker_actuators_and_sites(tmp_path):
    path = tmp_path / "walker2d.xml"
    path.write_text(WALKER)
    w = st.load_character(path)
    assert w.coord_names == ("rootx", "rootz", "rooty", "thigh_joint", "leg_joint")
    assert w.actuated_dofs == ("thigh_joint", "leg_joint")
    assert w.point("foot")[0] == w.body_index("leg")
    assert w.planar


def test_urdf_fixed_joint_is_merged(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(URDF)
    arm = st.load_character(path)
    assert arm.coord_names == ("shoulder", "elbow")
    assert "bracket" not in [b.name for b in arm.bodies]  # fused into its parent by MuJoCo
    # the root link is welded to the world (merged into it); the bracket rides on the upper arm
    assert arm.total_mass == pytest.approx(1.2 + 0.3 + 0.8)


@pytest.mark.parametrize(
    "text,words",
    [
        (
            "<mujoco><worldbody><body><joint name='a' type='hinge'/><geom size='0.1'/><body><joint name='b'/>"
            "<geom size='0.1'/></body></body></worldbody><equality><joint joint1='a' joint2='b'/></equality></mujoco>",
            "equality constraint",
        ),
        (
            "<mujoco><worldbody><body><joint name='a' type='hinge'/><geom size='0.1'/></body></worldbody>"
            "<actuator><general joint='a' dyntype='integrator' ctrlrange='-1 1'/></actuator></mujoco>",
            'an actuator with a state of its own.*actuators="unlimited"',
        ),
        (
            "<mujoco><option density='1.2'/><worldbody><body><joint type='hinge'/><geom size='0.1'/></body>"
            "</worldbody></mujoco>",
            'fluid forces.*passive="ignore"',
        ),
        ("<mujoco><worldbody><bodi/></worldbody></mujoco>", "MuJoCo cannot load it"),
    ],
)
def test_unsupported_or_malformed_models_name_the_problem(tmp_path, text, words):
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(st.ModelError, match=words):
        st.load_character(path)
    with pytest.raises(st.ModelError, match="no such model file"):
        st.load_character(tmp_path / "missing.xml")
