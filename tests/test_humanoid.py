"""P5: the 3D humanoid's jump as the scene ships it, on its first grid (fd, 60 steps: refined from a
15-step solve with root residuals), checked with MuJoCo and on the task's own numbers. The scene's
refinement to Hermite–Simpson 120 steps, where it replays, takes about 7 minutes: `spacetime bench
--validity` measures it. (The 15-step motion itself is no longer a jump since touchdown and
lift-off are at rest: on steps of 80 ms its pelvis stays below standing height.)"""

import numpy as np
import pytest

import spacetime as st
from conftest import converged, shipped
from spacetime.results.check import mujoco_residuals

SCENE = "humanoid-jump"


@pytest.fixture(scope="module", params=[60], ids=["the scene, 60 steps"])
def jump(request):
    task = st.load_scene(SCENE)
    m = shipped(SCENE) if request.param == task.steps else task.with_steps(request.param).solve()
    assert converged(m), m.summary.get("reason")
    return m


def test_the_root_residual_stage_really_actuates_the_root():
    # the continuation's first task: every joint actuated, the root's six new actuators penalized
    from spacetime.pipeline.continuation import RESIDUAL_WEIGHT, residual_task

    task = st.load_scene(SCENE).with_steps(15)
    helped = residual_task(task)
    ch, full = task.character, helped.character
    assert ch.nu == ch.nv - 6 and full.nu == full.nv == 30
    assert full.actuated_dofs == full.dof_names  # the per-dof flags agree with the joints'
    root = tuple(d for d in full.dof_names if d not in ch.actuated_dofs)
    assert root == ("root_vx", "root_vy", "root_vz", "root_wx", "root_wy", "root_wz")
    terms = {o.name: o for o in helped.objectives}
    assert terms["root_residuals"].term.dofs == root and terms["root_residuals"].weight == RESIDUAL_WEIGHT
    assert terms["effort"].term.dofs == ch.actuated_dofs  # the task's own effort stays on its own joints


def test_humanoid_jump_obeys_newton_and_the_ground(jump):
    m = jump
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    K = m.t.size
    stages = [s["stage"] for s in m.summary["continuation"]]
    assert stages == (["root residuals"] if K == 16 else ["coarse grid, 15 steps"])
    assert np.all(m.tau[:, :6] == 0.0)  # the root is unactuated in the answer
    stance = (m.t <= 0.4 + 1e-9) | (m.t >= 0.8 - 1e-9)  # the contact phases
    first, last = np.flatnonzero(~stance)[[0, -1]]
    mid = int(np.argmin(np.abs(m.t - 0.6)))
    f, p = m.contact_force, m.contact_point
    assert f[~stance].max() == 0.0 and f[~stance].min() == 0.0
    assert f[stance, :, 2].min() >= -1e-9 and f[stance, :, 2].max() <= 1373.4 + 1e-6
    horizontal = np.linalg.norm(f[..., :2], axis=-1)
    assert (horizontal <= f[..., 2] + 1e-6).all()  # inside Coulomb's cone, μ = 1 (not only a pyramid around it)
    np.testing.assert_allclose(p[stance, :, 2], 0.0, atol=1e-6)  # the contract's tolerance
    np.testing.assert_allclose(p[:first, :, :2] - p[0, :, :2], 0.0, atol=1e-6)  # no sliding at take-off
    np.testing.assert_allclose(p[last + 1 :, :, :2] - p[-1, :, :2], 0.0, atol=1e-6)  # nor after landing
    np.testing.assert_allclose(p[-1, :, 0] - p[0, :, 0], 0.5, atol=1e-6)  # both feet land 0.5 m ahead
    assert p[~stance, :, 2].min() >= -1e-6  # in flight no corner goes below the floor …
    assert p[mid, :, 2].min() > 0.0  # … and mid-flight all of them are clear of it
    assert m.q[mid, 2] > m.q[0, 2]  # the pelvis rises above its standing height


def test_ball_joints_stay_in_their_mjcf_range_and_the_grid_resolves_every_turn(jump):
    # the ranges as MuJoCo itself reads them from the shipped MJCF (a ball joint's range is its
    # largest rotation angle), against the angles of the solved motion's quaternions
    import mujoco

    m = jump
    from pathlib import Path

    mjcf = Path(st.__file__).parent / "model" / "assets" / "humanoid.xml"
    model = mujoco.MjModel.from_xml_path(str(mjcf))
    h = m.t[1] - m.t[0]
    for j in range(model.njnt):
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_BALL:
            continue
        assert model.jnt_limited[j]
        qa, va = model.jnt_qposadr[j], model.jnt_dofadr[j]
        angle = 2 * np.arccos(np.clip(np.abs(m.q[:, qa]), 0, 1))
        assert angle.max() <= model.jnt_range[j][1] + 1e-6, model.joint(j).name
        # at most a quarter turn per step: |h ω_i| ≤ π / (2√3), so ‖h ω‖ ≤ π/2
        assert np.abs(m.qd[:, va : va + 3]).max() * h <= np.pi / (2 * np.sqrt(3)) + 1e-6


def test_the_arms_do_not_whip(jump):
    # effort alone bought the jump with the light arms at the grid's rate (elbows swinging between
    # their limits at 46 rad/s, the shoulders' twist at 45: docs/theory.md); with the scene's
    # smoothness term they stay within what a human arm does in a jump. The speeds are MuJoCo's
    # own: q̇ differentiated from the motion's q by mj_differentiatePos, not the solver's q̇
    import mujoco

    m = jump
    model = mujoco.MjModel.from_xml_string(m.model_xml)
    h = m.t[1] - m.t[0]
    v = np.zeros((m.t.size - 1, model.nv))
    for k in range(m.t.size - 1):
        mujoco.mj_differentiatePos(model, v[k], h, m.q[k], m.q[k + 1])
    arms = []
    for j in range(model.njnt):  # the arms' dofs as MuJoCo's joints name them
        if model.joint(j).name.startswith(("shoulder", "elbow")):
            a = model.jnt_dofadr[j]
            arms += range(a, a + (3 if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL else 1))
    assert len(arms) == 8
    assert np.abs(v[:, arms]).max() < 25.0  # rad/s (measured: 23.7; on effort alone 54.7)
