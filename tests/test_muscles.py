"""Muscles: angular springs whose rest angle the optimizer controls (the seed's muscle model)."""

import numpy as np
import pytest

import spacetime as st
from conftest import converged
from spacetime.results.check import mujoco_residuals


def _reach(character, steps=60):
    # a gentle swing with a single optimum (P2's full swing up has many: each formulation may
    # land in another)
    task = st.Task(character, duration=1.0, steps=steps)
    task.at(0.0).pose([0, 0, 0], velocity=0)
    task.at(1.0).pose([0.6, -0.3, 0.2], velocity=0)
    task.minimize(st.effort())
    return task


@pytest.mark.parametrize("rep", ["fd", "fd-one-sided"])
def test_muscles_without_damping_reach_the_torque_motion(rep):
    # with k_d = 0, τ = k_s (θ̄ − θ) is one-to-one at every sample: the same NLP in other variables
    torque = _reach(st.characters.arm3()).solve(representation=rep)
    muscle = _reach(st.characters.arm3().with_muscles(stiffness=50.0, damping=0.0)).solve(representation=rep)
    assert converged(torque) and converged(muscle)
    np.testing.assert_allclose(muscle.q, torque.q, atol=1e-5)
    np.testing.assert_allclose(muscle.tau, torque.tau, atol=1e-4)
    assert muscle.objective == pytest.approx(torque.objective, rel=1e-6)
    # the reported rest angles are the ones whose springs give the torques
    np.testing.assert_allclose(50.0 * (muscle.muscle_rest - muscle.q), muscle.tau, atol=1e-6)
    assert list(muscle.muscle_name) == ["q1", "q2", "q3"]


def test_damped_muscles_pass_the_mujoco_check():
    arm = st.characters.arm3().with_muscles(stiffness=50.0, damping=0.5)
    m = _reach(arm).solve()
    assert converged(m)
    assert m.muscle_rest.shape == (61, 3)
    np.testing.assert_allclose(50.0 * (m.muscle_rest - m.q) - 0.5 * m.qd, m.tau, atol=1e-6)
    pytest.importorskip("mujoco")
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6


def test_with_muscles_rejects_bad_input():
    arm = st.characters.arm3()
    with pytest.raises(st.ModelError, match="stiffness > 0"):
        arm.with_muscles(stiffness=0.0)
    with pytest.raises(st.ModelError, match="no actuated joint 'elbow'"):
        arm.with_muscles(joints=["elbow"])
    part = arm.with_muscles(joints=["q2"])
    assert part.muscle_dofs == ("q2",)
