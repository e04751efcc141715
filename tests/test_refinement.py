"""A solved motion must replay in MuJoCo: the "unresolved" status, mesh refinement, and the
Hermite–Simpson representation, judged by MuJoCo's integration (results/replay.py) and by P1's
analytic answer, never by our own equations."""

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import spacetime as st
from conftest import J_STAR, converged, p1_task
from spacetime.io.scene import EXAMPLES, parse_scene
from spacetime.results.check import mujoco_residuals
from spacetime.results.replay import replay


def far_jump():
    """Luxo asked to land 10 m away in its 0.3 s flight (issue 17's example)."""
    text = (EXAMPLES / "luxo-jump.toml").read_text()
    assert "pose = [0.5, 0.0, 0.0, 0.4, -0.9, 0.6]" in text
    return parse_scene(tomllib.loads(text.replace("pose = [0.5, 0.0, 0.0", "pose = [10.0, 0.0, 0.0")))


def test_the_far_jump_is_never_solved():
    m = far_jump().with_steps(40).solve(max_iterations=300, refinements=0)
    assert m.status != "solved", m.summary.get("replay")
    if m.status == "unresolved":  # the equations hold, MuJoCo's integration does not
        r = replay(m.model_xml, m)
        assert r["max_relative_defect"] > 0.01
        assert f"{r['time']:.4g}" in m.summary["reason"] and "--steps 80" in m.summary["reason"]


def test_unresolved_exits_1_and_check_agrees(tmp_path):
    """arm3-reach on 40 steps, refinement off: the replay's verdict, written and exited on."""
    out = tmp_path / "arm"
    cmd = [sys.executable, "-m", "spacetime.cli.main"]
    r = subprocess.run(
        [*cmd, "solve", "arm3-reach", "--steps", "40", "--refinements", "0", "-o", str(out), "--no-viewer", "-q"],
        capture_output=True,
        text=True,
    )
    s = json.loads((out / "summary.json").read_text())
    assert r.returncode == 1 and s["status"] == "unresolved", r.stderr
    assert "refinements" in s and [g["steps"] for g in s["refinements"]] == [40]
    motion = st.Motion.load(out)
    ours = replay(motion.model_xml, motion)  # the file alone, replayed again
    assert s["replay"]["max_relative_defect"] == pytest.approx(ours["max_relative_defect"])
    assert ours["max_relative_defect"] > 0.01
    assert "too coarse" in r.stderr and "--steps 80" in r.stderr
    c = subprocess.run([*cmd, "check", str(out)], capture_output=True, text=True)
    assert c.returncode == 1 and "BAD replay" in c.stdout and "passed" in c.stdout  # the equations hold


@pytest.mark.refinement
def test_refinement_doubles_the_grid_until_the_motion_replays():
    m = st.load_scene("arm3-reach").with_steps(40).solve(representation="hermite-simpson")
    grids = m.summary["refinements"]
    assert [g["steps"] for g in grids] == [40 * 2**i for i in range(len(grids))]
    assert all(g["status"] == "unresolved" for g in grids[:-1]) and grids[-1]["status"] == "solved"
    assert m.solved and m.summary["steps"] == grids[-1]["steps"] and m.q.shape[0] == 2 * m.summary["steps"] + 1
    r = replay(m.model_xml, m)  # MuJoCo, from the arrays as they are
    assert r["max_relative_defect"] <= 0.01
    np.testing.assert_allclose(m.q[-1], [np.pi, 0, 0], atol=1e-9)
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    assert m.summary["iterations"] == sum(g["iterations"] for g in grids)


@pytest.mark.refinement
def test_a_time_limit_is_refinements_budget(monkeypatch):
    """Without a time limit the budget is a multiple of the first grid's time (shrunk here so that
    it stops at once); with one, the limit is the budget and refinement goes on to a motion that
    MuJoCo replays."""
    from spacetime.pipeline import refinement

    monkeypatch.setattr(refinement, "MIN_BUDGET", 0.0)
    monkeypatch.setattr(refinement, "BUDGET", 1.0)
    task = st.load_scene("arm3-reach").with_steps(40)
    stopped = task.solve()
    assert stopped.status == "unresolved" and [g["steps"] for g in stopped.summary["refinements"]] == [40]
    reason = stopped.summary["reason"]
    assert "refinement stopped after 0 of 3" in reason and "--time-limit" in reason
    m = task.solve(time_limit=600)
    assert m.solved and len(m.summary["refinements"]) > 1
    assert replay(m.model_xml, m)["max_relative_defect"] <= 0.01


def test_hermite_simpson_is_exact_on_p1_at_any_grid():
    for n in (4, 20):
        m = p1_task(n).solve(representation="hermite-simpson")
        assert m.solved and m.q.shape == (2 * n + 1, 2)
        assert m.objective == pytest.approx(J_STAR, rel=1e-12)
        t = m.t
        np.testing.assert_allclose(m.q[:, 0], 3 * t**2 - 2 * t**3, atol=1e-10)
        np.testing.assert_allclose(m.tau[:, 0], 6 - 12 * t, atol=1e-8)
        # the replay's only error is its substeps' midpoint rule on the linear force, b·dt²·h/12
        # (b = 12 N/s, h = 1/(2n) between samples, dt = h/20): 4.9e-6 m at n = 4
        h = 1 / (2 * n)
        assert replay(m.model_xml, m)["max_defect"] < 1.01 * 12 * (h / 20) ** 2 * h / 12


def test_hermite_simpson_replays_where_finite_differences_do_not():
    """arm3-reach at 100 steps: MuJoCo's inverse dynamics agree at all 201 samples, and the
    replay holds where fd's misses by more than 10 %."""
    task = st.load_scene("arm3-reach")
    hs = task.solve(representation="hermite-simpson")
    fd = task.solve(representation="fd")
    assert hs.solved, hs.summary.get("reason")
    phys = mujoco_residuals(hs.model_xml, hs)
    assert phys["max_dynamics_residual"] < 1e-6 and phys["samples_checked"] == 201
    assert fd.status == "unresolved" and fd.summary["replay"]["max_relative_defect"] > 0.1
    assert hs.summary["replay"]["max_relative_defect"] < 0.01


def test_hermite_simpson_holds_contact_points_between_the_samples():
    """A lamp that moves its arms with its sole on the ground: MuJoCo's integration of the motion's
    own forces keeps the sole in place (the base's x, z, φ) within 10 µm over every interval."""
    task = st.Task(st.characters.luxo(), duration=1.0, steps=40)
    task.at(0.0).pose([0.0, 0.0, 0.0, 0.4, -0.9, 0.6], velocity=0)
    task.at(1.0).pose([0.0, 0.0, 0.0, 0.2, -0.5, 0.6], velocity=0)
    task.during(0.0, 1.0).contact("heel", "toe", friction=1.0)
    task.minimize(st.effort())
    m = task.solve(representation="hermite-simpson")
    assert converged(m), m.summary.get("reason")  # (the arm may not replay yet)
    r = replay(m.model_xml, m)
    assert max(r["per_dof"][d] for d in ("x", "z", "phi")) < 1e-5
    assert np.abs(m.qd[:, :3]).max() < 1e-9  # the sole at rest at every knot and midpoint


def test_hermite_simpson_says_what_it_cannot_take():
    task = st.load_scene("luxo-jump").with_steps(50)  # 0.35 s is a midpoint of 50 steps of 0.02 s
    with pytest.raises(st.SpacetimeError, match="midpoint"):
        task.solve(representation="hermite-simpson")
    with pytest.raises(st.SpacetimeError, match="free timing"):
        st.load_scene("biped5-bear").solve(representation="hermite-simpson")


def test_luxo_hurdle_replays_on_hermite_simpson_within_its_joint_ranges():
    """luxo-hurdle on Hermite–Simpson at 200 steps, refinement off: MuJoCo's integration of its
    own torques and contact forces lands every interval within 1 % (with free midpoint controls the
    take-off interval was 3.6 % off), MuJoCo's inverse dynamics agree at all 401 samples, and the
    joints stay inside the ranges the lamp's bodies allow (docs/problems.md: the lower arm meets the
    base at 1.42 rad, the arms fold to 3.07, the head meets the upper arm at π − asin(0.095/0.1))."""
    m = st.load_scene("luxo-hurdle").with_steps(200).solve(representation="hermite-simpson", refinements=0)
    assert m.solved, m.summary.get("reason")
    r = replay(m.model_xml, m)
    assert r["max_relative_defect"] < 0.01, r
    phys = mujoco_residuals(m.model_xml, m)
    assert phys["max_dynamics_residual"] < 1e-6 and phys["samples_checked"] == 401
    ranges = np.array([1.42, 3.07, np.pi - np.arcsin(0.095 / 0.1)])
    assert np.all(np.abs(m.q[:, 3:]) <= np.round(ranges, 2) + 1e-7)
    k = int(np.argmin(np.abs(m.t - 0.5)))
    assert m.contact_point[k, :, 2].min() >= 0.3 - 1e-7


def test_auto_tries_hermite_simpson_once_when_finite_differences_do_not_converge():
    """Under auto, a first fd grid that ended without converging is tried on Hermite–Simpson on
    the same steps (measured: luxo-soup at 100 steps, fd stops at 1 000 iterations, Hermite–Simpson
    converges); an infeasible one is not (phase 1 showed no motion meets the constraints), nor is
    a named representation's, nor with refinement off."""
    from types import SimpleNamespace

    from spacetime.pipeline.refinement import next_grids

    def motion(status, rep="fd"):
        return SimpleNamespace(status=status, summary={"representation": rep, "steps": 100})

    assert next_grids(motion("iteration_limit"), "auto", 3, 0) == [("hermite-simpson", 100)]
    assert next_grids(motion("not_converged"), "auto", 3, 0) == [("hermite-simpson", 100)]
    assert next_grids(motion("infeasible"), "auto", 3, 0) == []
    assert next_grids(motion("iteration_limit"), "fd", 3, 0) == []
    assert next_grids(motion("iteration_limit"), "auto", 0, 0) == []
    assert next_grids(motion("iteration_limit", "hermite-simpson"), "auto", 3, 1) == []
