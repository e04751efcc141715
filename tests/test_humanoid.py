"""P5: the 3D humanoid's jump (on a coarse grid to keep the suite quick), through the root-residual
continuation, checked with MuJoCo and on the task's own numbers."""

import numpy as np
import pytest

import spacetime as st
from spacetime.motion.check import mujoco_residuals

SCENE = "humanoid-jump"


@pytest.fixture(scope="module")
def jump():
    m = st.load_scene(SCENE).with_steps(15).solve()
    assert m.solved, m.summary.get("reason")
    return m


def test_humanoid_jump_obeys_newton_and_the_ground(jump):
    m = jump
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    assert [s["stage"] for s in m.summary["continuation"]] == ["root residuals"]
    assert np.all(m.tau[:, :6] == 0.0)  # the root is unactuated in the answer
    K = m.t.size
    stance = (np.arange(K) <= 5) | (np.arange(K) >= 10)  # t ≤ 0.4 and t ≥ 0.8 at h = 0.08
    f, p = m.contact_force, m.contact_point
    assert f[~stance].max() == 0.0 and f[~stance].min() == 0.0
    assert f[stance, :, 2].min() >= -1e-9 and f[stance, :, 2].max() <= 1373.4 + 1e-6
    horizontal = np.linalg.norm(f[..., :2], axis=-1)
    assert (horizontal <= np.sqrt(2) * f[..., 2] + 1e-6).all()  # inside the friction pyramid, μ = 1
    np.testing.assert_allclose(p[stance, :, 2], 0.0, atol=1e-6)  # the contract's tolerance
    np.testing.assert_allclose(p[:6, :, :2] - p[0, :, :2], 0.0, atol=1e-6)  # no sliding at take-off
    np.testing.assert_allclose(p[10:, :, :2] - p[-1, :, :2], 0.0, atol=1e-6)  # nor after landing
    np.testing.assert_allclose(p[-1, :, 0] - p[0, :, 0], 0.5, atol=1e-6)  # both feet land 0.5 m ahead
    assert p[~stance, :, 2].min() >= -1e-6  # in flight no corner goes below the floor …
    assert p[7, :, 2].min() > 0.0  # … and mid-flight all of them are clear of it
    assert m.q[7, 2] > m.q[0, 2]  # the pelvis rises above its standing height
