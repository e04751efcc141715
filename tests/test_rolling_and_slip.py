"""Spheres on the floor against the analytic answers. Held (stuck), a sphere's lowest point
rolls: a ball set rolling keeps rolling, x = v₀ t, under no friction at all. Sliding (slip =
true) under Coulomb's kinetic friction: a ball launched sliding decelerates at μg while friction
spins it up at 5μg / (2r) (a solid sphere, I = 2/5 m r²), until it rolls at t* = 2 v₀ / (7 μ g)."""

import numpy as np
import pytest

import spacetime as st
from spacetime.pipeline.verify import check_motion

BALL = """<mujoco model="ball">
  <worldbody>
    <body name="ball" pos="0 0 0.1">
      <freejoint name="root"/>
      <geom name="ball" type="sphere" size="0.1" mass="1"/>
    </body>
  </worldbody>
</mujoco>
"""
G = 9.81


def _slide(tmp_path, representation, mu=0.2, v0=1.0, T=0.12, steps=24, spin=0.0, slip=True):
    path = tmp_path / "ball.xml"
    path.write_text(BALL)
    scene = tmp_path / "slide.toml"
    scene.write_text(
        f"""name = "slide"
[character]
file = "ball.xml"
[time]
duration = {T}
steps = {steps}
[[constraint]]
at = 0.0
pose = [0, 0, 0.1, 1, 0, 0, 0]
velocity = [{v0}, 0, 0, 0, {spin}, 0]
[[contact]]
start = 0.0
end = {T}
points = ["ball"]
friction = {mu}
slip = {str(slip).lower()}
[[objective]]
term = "acceleration"
"""
    )
    task = st.load_scene(scene)
    motion = task.solve(representation=representation, refinements=0)
    return task, motion


@pytest.mark.parametrize("representation", ["fd", "hermite-simpson"])
def test_a_sliding_ball_decelerates_and_spins_up_as_coulomb_says(tmp_path, representation):
    mu, v0, T, r = 0.2, 1.0, 0.12, 0.1
    task, motion = _slide(tmp_path, representation, mu, v0, T)
    assert motion.summary["constraint_violation_by_kind"]["contact_slide:ball"] < 1e-8
    t = motion.t
    # MuJoCo's free joint: linear velocity in the world, angular in the body's frame (about y here)
    x, vx, wy = motion.q[:, 0], motion.qd[:, 0], motion.qd[:, 4]
    # (finite differences: the velocities at the two end samples are their ghost points' O(h))
    inner = slice(1, -1) if representation == "fd" else slice(None)
    tol = 1e-3 if representation == "fd" else 1e-4  # Hermite–Simpson: the smoothing's ε²/2v² alone
    np.testing.assert_allclose(x, v0 * t - 0.5 * mu * G * t**2, atol=tol * v0 * T)
    np.testing.assert_allclose(vx[inner], (v0 - mu * G * t)[inner], atol=tol * v0)
    np.testing.assert_allclose(wy[inner], (2.5 * mu * G * t / r)[inner], atol=tol * v0 / r)
    # on 1 kg: the normal force its weight, friction μ times it (to the smoothing's ε²/2v² ≈ 2e-5)
    np.testing.assert_allclose(motion.contact_force[inner, 0, 0], -mu * G, atol=1e-4 * G)
    np.testing.assert_allclose(motion.contact_force[inner, 0, 2], G, atol=1e-4 * G)
    assert T < 2 * v0 / (7 * mu * G)  # still sliding at the end
    # and MuJoCo agrees: its inverse dynamics on the file, and the replay of every interval
    report = check_motion(task, motion)
    assert report["passed"], (report["rows"], report["replay"]["max_relative_defect"])


def test_slip_is_refused_with_an_impact_and_round_trips(tmp_path):
    task, _ = _slide(tmp_path, "fd", steps=6)
    from spacetime.io.scene import task_to_toml

    assert "slip = true" in task_to_toml(task)
    with pytest.raises(st.TaskError, match="sliding contact that begins with an impact"):
        st.Task(task.character, duration=1.0, steps=10).during(0.2, 0.5).contact("ball", slip=True, impact=True)


@pytest.mark.parametrize("representation", ["fd", "hermite-simpson"])
def test_a_held_ball_rolls_without_slipping(tmp_path, representation):
    """Held on the ground, the ball's contact is its lowest point, which rolls: set rolling
    (ω = v₀ / r), it rolls on at v₀ with no friction force (finite differences had pinned the
    point, so a ball could not move at all; Menagerie's Go2 on fd then slid its feet 0.1 m/s
    while held, 19 % of their top speed, and 0.4 % rolling)."""
    v0, r, T = 1.0, 0.1, 0.2
    task, motion = _slide(tmp_path, representation, mu=0.5, v0=v0, T=T, steps=20, spin=v0 / r, slip=False)
    assert motion.status == "solved", motion.summary.get("reason")
    # finite differences roll by the chord (r sin ωh a step: O(h²) in all), Hermite–Simpson by
    # the contact's velocity at every sample
    tol = 1e-3 if representation == "fd" else 1e-6
    np.testing.assert_allclose(motion.q[:, 0], v0 * motion.t, atol=tol * v0 * T)
    np.testing.assert_allclose(motion.qd[:, 0], v0, atol=tol * v0)
    np.testing.assert_allclose(motion.qd[:, 4], v0 / r, atol=tol * v0 / r)
    np.testing.assert_allclose(motion.contact_force[:, 0], [[0, 0, G]] * motion.t.size, atol=1e-5 * G)
    assert check_motion(task, motion)["passed"]
