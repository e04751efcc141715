"""P3: Luxo's jump with contacts — take-off, flight, landing — checked on the numbers and by MuJoCo."""

import numpy as np
import pytest

import spacetime as st
from spacetime.motion.check import mujoco_residuals

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def jump():
    m = st.load_scene("luxo-jump").solve()
    assert m.solved, m.summary.get("reason")
    return m


def _com_height(lamp, q):
    fk = st.forward_kinematics(lamp, q)
    z = 0.0
    for b in lamp.bodies:
        R, p = fk["body_rotation"][b.name], fk["body_position"][b.name]
        z += b.mass * (p[:, 2] + (R @ np.asarray(b.com))[:, 2])
    return z / lamp.total_mass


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


def test_luxo_jump_with_muscles():
    task = st.load_scene("luxo-jump")
    task.character = task.character.with_muscles(stiffness=50.0, damping=0.5)
    m = task.solve()
    assert m.solved, m.summary.get("reason")
    assert m.muscle_rest.shape == (101, 3)
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6


def test_contact_phase_errors_name_the_field():
    task = st.Task(st.characters.luxo(), 1.0, 10)
    with pytest.raises(st.TaskError, match="no named point 'foot'"):
        task.during(0, 0.3).contact("foot")
    with pytest.raises(st.TaskError, match="ends"):
        task.during(0.5, 0.3)


@pytest.mark.parametrize("name", ["luxo-long", "luxo-ski", "luxo-no-tilt", "luxo-heavy-head"])
def test_luxo_variants_meet_their_tasks(name, jump):
    m = st.load_scene(name).solve()
    assert m.solved, m.summary.get("reason")
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    if name == "luxo-long":
        np.testing.assert_allclose(m.q[-1, :2], [1.0, 0.0], atol=1e-9)
        assert m.objective > jump.objective  # twice as far costs more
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
    assert jump.contact_point[50, :, 2].min() < 0.15  # the plain jump would hit it …
    m = st.load_scene("luxo-hurdle").solve()
    assert m.solved, m.summary.get("reason")
    assert m.contact_point[50, :, 2].min() >= 0.15 - 1e-7  # … this one clears it
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    assert m.objective > jump.objective
