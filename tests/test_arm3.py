"""P2: the three-link arm from hanging to upright, checked against MuJoCo."""

import numpy as np
import pytest

import spacetime as st
from conftest import converged
from spacetime.results.check import mujoco_residuals

pytest.importorskip("mujoco")


@pytest.mark.parametrize("rep", ["fd", "bspline"])
def test_arm3_reach_solves_and_passes_mujoco(rep):
    task = st.load_scene("arm3-reach")
    m = task.solve(representation=rep)
    assert converged(m), m.summary.get("reason")
    assert np.abs(m.q[0]).max() < 1e-9 and np.abs(m.qd[0]).max() < 1e-9
    np.testing.assert_allclose(m.q[-1], [np.pi, 0, 0], atol=1e-9)
    assert np.abs(m.qd[-1]).max() < 1e-9
    phys = mujoco_residuals(m.model_xml, m)
    assert phys["max_dynamics_residual"] < 1e-6 and phys["samples_checked"] == 101


@pytest.mark.parametrize("rep", ["fd", "bspline"])
def test_arm3_work_equals_potential_energy_gained(rep):
    # rest to rest, so the torques' work ∫ τ·q̇ dt is the potential energy gained: three 1 kg links
    # whose centres rise by 0.5, 1.5 and 2.5 m. At N = 100 the whip-like optimum (joint speeds near
    # 40 rad/s) is under-resolved and the balance is off by up to 8 %; at N = 200 within 2 %.
    m = st.load_scene("arm3-reach").with_steps(200).solve(representation=rep)
    assert converged(m)
    work = float(np.trapezoid((m.tau * m.qd).sum(axis=1), m.t))
    assert work == pytest.approx(9.81 * (0.5 + 1.5 + 2.5), rel=0.02)


def test_joint_range_and_torque_limit_of_the_model_are_respected():
    from dataclasses import replace

    arm = st.characters.arm3()
    # limit the elbow's range and the shoulder's torque, as a loaded MJCF/URDF would
    b1, b2, b3 = arm.bodies
    b1 = replace(b1, joints=(replace(b1.joints[0], torque_limit=12.0),))
    b2 = replace(b2, joints=(replace(b2.joints[0], limits=(-0.2, 0.2)),))
    limited = st.model.Tree.make("arm3", (b1, b2, b3), planar=True)
    task = st.Task(limited, duration=2.0, steps=60)
    task.at(0.0).pose([0, 0, 0], velocity=0)
    task.at(2.0).pose([np.pi, 0, 0], velocity=0)
    task.minimize(st.effort())
    m = task.solve()
    assert converged(m), m.summary.get("reason")
    assert m.q[:, 1].min() >= -0.2 - 1e-7 and m.q[:, 1].max() <= 0.2 + 1e-7
    assert np.abs(m.tau[:, 0]).max() <= 12.0 + 1e-7


@pytest.mark.parametrize("rep", ["fd", "bspline"])
def test_point_constraint_puts_the_tip_where_asked(rep):
    arm = st.characters.arm3()
    task = st.Task(arm, duration=1.0, steps=40)
    task.at(0.0).pose([0, 0, 0], velocity=0)
    task.at(0.5).point("tip3", (0.8, None, -0.6))
    task.at(1.0).rest([0.0, 0.0, 0.0])
    task.minimize(st.effort())
    m = task.solve(representation=rep)
    assert converged(m), m.summary.get("reason")
    tip = st.forward_kinematics(arm, m.q[20])["point"]["tip3"]
    np.testing.assert_allclose(tip[[0, 2]], [0.8, -0.6], atol=1e-8)
    with pytest.raises(st.TaskError, match="no named point 'hand'"):
        task.at(0.2).point("hand", (0, 0, 0))
