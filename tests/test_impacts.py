"""Plastic impacts inside a motion: a contact that begins with ``impact`` stops its points under an
impulse. Judged by rigid-body mechanics worked by hand (momentum, angular momentum about the struck
edge) and by MuJoCo's mass matrix, Jacobians and integration (the replay)."""

import subprocess
import tomllib

import numpy as np
import pytest

import spacetime as st
from conftest import mujoco_at
from spacetime.core.errors import SpacetimeError
from spacetime.io.scene import parse_scene, task_to_toml
from spacetime.model import Body, Joint, Tree
from spacetime.results import Motion
from spacetime.results.check import mujoco_residuals
from spacetime.results.replay import replay
from test_cli import EXE

pytest.importorskip("mujoco")

A, B, C, MASS, G = 0.2, 0.15, 0.1, 2.0, 9.81  # the box's half sizes (m), mass (kg), gravity
INERTIA = (MASS / 3 * (B * B + C * C), MASS / 3 * (A * A + C * C), MASS / 3 * (A * A + B * B))  # solid box


def _box(points):
    inertia = tuple(tuple(INERTIA[i] if i == j else 0.0 for j in range(3)) for i in range(3))
    root = (Joint("root", "free", actuated=False),)
    return Tree.make("box", [Body("box", -1, (0, 0, 1), MASS, (0, 0, 0), inertia, joints=root, points=tuple(points))])


def _about_y(angle):
    return [np.cos(angle / 2), 0.0, np.sin(angle / 2), 0.0]


def _drop(points, tilt, t_strike, duration, steps, **solve):
    """The box let go at rest, tilted ``tilt`` rad about y, from the height at which the points
    reach the ground at ``t_strike`` in free fall; on the ground with an impact from then on."""
    box = _box(points)
    lowest = max(A * np.sin(tilt) + C * np.cos(tilt), C)
    task = st.Task(box, duration=duration, steps=steps)
    task.at(0.0).pose([0, 0, G * t_strike**2 / 2 + lowest, *_about_y(tilt)], velocity=0)
    task.during(t_strike, duration).contact(*[n for n, _ in points], impact=True)
    task.hint(t_strike).pose([0, 0, lowest, *_about_y(tilt)])
    task.minimize(st.acceleration())
    return task, task.solve(representation="hermite-simpson", **solve)


def test_a_box_dropped_flat_stops_dead_under_its_momentum():
    corners = [(f"corner_{i}{j}", (i * A, j * B, -C)) for i in (1, -1) for j in (1, -1)]
    t_strike = 0.15
    _, m = _drop(corners, 0.0, t_strike, 0.25, 25, refinements=0)
    assert m.solved, m.summary.get("reason")
    k = int(np.argmin(np.abs(m.t - t_strike)))
    np.testing.assert_allclose(m.qd_before[k], [0, 0, -G * t_strike, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(m.qd[k:], 0.0, atol=1e-9)  # at rest from the impact on
    total = m.contact_impulse[k].sum(axis=0)
    np.testing.assert_allclose(total, [0, 0, MASS * G * t_strike], atol=1e-7)  # N·s: the momentum it had
    assert np.all(m.contact_impulse[:k] == 0) and np.all(m.contact_impulse[k + 1 :] == 0)
    # after the impact the ground carries the weight at once (no ramp from zero)
    np.testing.assert_allclose(m.contact_force[k:, :, 2].sum(axis=1), MASS * G, rtol=1e-7)
    (impact,) = m.summary["impacts"]
    assert impact["sample"] == k and impact["time"] == pytest.approx(t_strike)


def test_a_tilted_box_strikes_one_edge_and_pivots_as_angular_momentum_says():
    """Falling at u without turning, it strikes the edge P (x = +A, z = −C in the box): the impulse
    passes through P, so the angular momentum about P is kept, m (c − P) × v⁻ = I_P ω⁺, and after the
    impact the box turns about the edge, v⁺ = ω⁺ × (c − P)."""
    tilt, t_strike = 0.3, 0.15
    edge = [("edge_front", (A, B, -C)), ("edge_back", (A, -B, -C))]
    task, m = _drop(edge, tilt, t_strike, 0.2, 20, refinements=0)
    assert m.solved, m.summary.get("reason")
    k = int(np.argmin(np.abs(m.t - t_strike)))
    u = G * t_strike
    R = np.array([[np.cos(tilt), 0, np.sin(tilt)], [0, 1, 0], [-np.sin(tilt), 0, np.cos(tilt)]])
    d = -R @ np.array([A, 0.0, -C])  # from the edge to the centre, world frame
    I_P = INERTIA[1] + MASS * (d[0] ** 2 + d[2] ** 2)
    w = MASS * np.cross(d, [0, 0, -u])[1] / I_P
    v = np.cross([0, w, 0], d)
    np.testing.assert_allclose(m.qd_before[k], [0, 0, -u, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(m.qd[k], [v[0], 0, v[2], 0, w, 0], atol=1e-8)  # (free joint: ω in the body frame)
    np.testing.assert_allclose(m.contact_impulse[k].sum(axis=0), MASS * (v - [0, 0, -u]), atol=1e-8)
    assert np.all(m.contact_impulse[k, :, 2] > 0)
    # MuJoCo's mass matrix and Jacobians agree with the impact; its integration with the replay
    r = m.summary["replay"]
    (imp,) = r["impacts"]
    assert imp["relative_residual"] < 1e-8 and imp["speed_after"] < 1e-8
    assert imp["speed_before"] == pytest.approx(u, rel=1e-9)
    # (measured 1.6e-5; 1.03 % when the interval before the impact was given the force after it)
    assert r["max_relative_defect"] < 1e-3
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6


def test_an_impact_survives_the_files_and_the_check(tmp_path):
    edge = [("edge_front", (A, B, -C)), ("edge_back", (A, -B, -C))]
    _, m = _drop(edge, 0.3, 0.15, 0.2, 20, refinements=0)
    m.write_data(tmp_path / "box")
    back = Motion.load(tmp_path / "box")
    np.testing.assert_array_equal(back.contact_impulse, m.contact_impulse)
    np.testing.assert_array_equal(back.qd_before, m.qd_before)

    again = replay(back.model_xml, back)
    assert again["impacts"][0]["relative_residual"] < 1e-8
    # a motion whose impulse is halved no longer satisfies MuJoCo's impact map
    back.contact_impulse = back.contact_impulse / 2
    assert replay(back.model_xml, back)["impacts"][0]["relative_residual"] > 0.1


def test_auto_takes_hermite_simpson_where_a_contact_begins_with_an_impact():
    corners = [(f"corner_{i}{j}", (i * A, j * B, -C)) for i in (1, -1) for j in (1, -1)]
    box = _box(corners)
    task = st.Task(box, duration=0.25, steps=25)
    task.at(0.0).pose([0, 0, G * 0.15**2 / 2 + C, 1, 0, 0, 0], velocity=0)
    task.during(0.15, 0.25).contact(*[n for n, _ in corners], impact=True)
    task.minimize(st.acceleration())
    m = task.solve(refinements=0)
    assert m.solved and m.summary["representation"] == "hermite-simpson"
    assert "impact" in m.summary["representation_choice"]["reason"]
    with pytest.raises(SpacetimeError, match='representation "hermite-simpson"'):
        task.solve(representation="fd")


def test_impacts_that_cannot_be_are_refused_by_name():
    corners = [(f"corner_{i}{j}", (i * A, j * B, -C)) for i in (1, -1) for j in (1, -1)]
    names = [n for n, _ in corners]
    task = st.Task(_box(corners), duration=0.3, steps=15)
    with pytest.raises(SpacetimeError, match="from the motion's start") as e:
        task.during(0.0, 0.1).contact(*names, impact=True)
    assert "impact" in str(e.value.field)
    task.at(0.0).pose([0, 0, 0.5, 1, 0, 0, 0], velocity=0)
    task.during(0.15, 0.3).contact(*names, impact=True)
    task.minimize(st.acceleration())
    with pytest.raises(SpacetimeError, match="midpoint"):  # 0.15 s is 7.5 steps of 20 ms: a midpoint
        task.with_steps(15).solve(representation="hermite-simpson")
    held = st.Task(_box(corners), duration=0.3, steps=30)
    held.at(0.0).pose([0, 0, 0.5, 1, 0, 0, 0], velocity=0)
    held.during(0.05, 0.3).contact(names[0])
    held.during(0.15, 0.3).contact(*names[1:], impact=True)
    held.minimize(st.acceleration())
    with pytest.raises(SpacetimeError, match="through the impact"):
        held.solve(representation="hermite-simpson")


def test_a_scene_says_impact_per_contact_and_rejects_a_wrong_value():
    base = {
        "character": {"builtin": "biped5"},
        "time": {"duration": 1.0, "steps": 20},
        "contact": [{"start": 0.5, "end": 1.0, "points": ["foot_left"], "impact": True}],
        "objective": [{"term": "effort"}],
    }
    task = parse_scene(base)
    assert task.contacts[0].impact is True
    assert "impact = true" in task_to_toml(task)
    assert parse_scene(tomllib.loads(task_to_toml(task))).contacts[0].impact is True
    bad = {**base, "contact": [{**base["contact"][0], "impact": "yes"}]}
    with pytest.raises(SpacetimeError) as e:
        parse_scene(bad)
    assert "contact[0].impact" in str(e.value)


def test_luxo_lands_hard_and_the_impact_dissipates_what_carnot_says(tmp_path):
    """luxo-hard-landing: the jump with a plastic impact at touchdown. By Carnot's theorem a plastic
    impact (J q̇⁺ = 0, M Δq̇ = Jᵀ Λ) loses exactly the kinetic energy of the velocity it removes,
    ½ q̇⁻ᵀ M q̇⁻ − ½ q̇⁺ᵀ M q̇⁺ = ½ Δq̇ᵀ M Δq̇ — evaluated with MuJoCo's mass matrix. The free energy
    sink lets the least-effort lamp strike fast and spend far less than arriving at rest."""
    m = st.load_scene("luxo-hard-landing").solve(refinements=0)
    assert m.solved, m.summary.get("reason")
    (impact,) = m.summary["replay"]["impacts"]
    assert impact["relative_residual"] < 1e-9 and impact["speed_after"] < 1e-9
    assert impact["speed_before"] > 1.0  # m/s: it strikes, it does not arrive at rest
    k = impact["sample"]
    _, _, M = mujoco_at(m.model_xml, m.q[k])
    before, after = m.qd_before[k], m.qd[k]
    lost = 0.5 * before @ M @ before - 0.5 * after @ M @ after
    assert lost > 1.0  # J
    assert lost == pytest.approx(0.5 * (before - after) @ M @ (before - after), rel=1e-8)
    assert m.summary["replay"]["max_relative_defect"] < 0.01
    assert m.objective < 0.6 * 75.48  # luxo-jump arriving at rest on the same grid: 75.48 (measured)
    # `spacetime check` re-checks the saved motion, the impact by MuJoCo's mass matrix among the rest
    m.save(tmp_path / "hard", viewer=False)
    r = subprocess.run([*EXE, "check", str(tmp_path / "hard")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    (line,) = [ln for ln in r.stdout.splitlines() if "impact at 0.65 s" in ln]
    assert line.startswith("ok ")


@pytest.mark.refinement
def test_a_coarse_hard_landing_is_refined_with_its_impact():
    """Refinement warm-starts each finer grid from the coarser motion, impact included: at 40
    steps luxo-hard-landing does not replay (measured 9.3 %); doubled until it does (160 steps,
    0.22 %), the impact still exact against MuJoCo."""
    m = st.load_scene("luxo-hard-landing").with_steps(40).solve()
    assert m.solved, m.summary.get("reason")
    grids = m.summary["refinements"]
    assert grids[0]["steps"] == 40 and grids[0]["status"] == "unresolved"
    assert m.summary["steps"] > 40
    r = m.summary["replay"]
    assert r["max_relative_defect"] <= 0.01
    (impact,) = r["impacts"]
    assert impact["relative_residual"] < 1e-9 and impact["speed_after"] < 1e-9


def test_a_pose_at_rest_at_the_impact_is_its_anchor():
    """The flat drop again with the pose after the impact prescribed (at rest on the ground at
    t_strike): the same impulse, the motion's momentum, and no row stated twice."""
    corners = [(f"corner_{i}{j}", (i * A, j * B, -C)) for i in (1, -1) for j in (1, -1)]
    t_strike = 0.15
    task = st.Task(_box(corners), duration=0.25, steps=25)
    task.at(0.0).pose([0, 0, G * t_strike**2 / 2 + C, 1, 0, 0, 0], velocity=0)
    task.at(t_strike).pose([0, 0, C, 1, 0, 0, 0], velocity=0)
    task.during(t_strike, 0.25).contact(*[n for n, _ in corners], impact=True)
    task.minimize(st.acceleration())
    m = task.solve(representation="hermite-simpson", refinements=0)
    assert m.solved, m.summary.get("reason")
    k = int(np.argmin(np.abs(m.t - t_strike)))
    np.testing.assert_allclose(m.contact_impulse[k].sum(axis=0), [0, 0, MASS * G * t_strike], atol=1e-7)
