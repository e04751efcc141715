"""Style through the objective (P4's styles) and free timing, each against the plain solve."""

import numpy as np
import pytest

import spacetime as st
from conftest import converged, shipped
from spacetime.core.errors import SolverError, TaskError
from spacetime.formulation.problem import constraint_residuals
from spacetime.results.check import mujoco_residuals


@pytest.fixture(scope="module")
def plain():
    m = shipped("biped5-walk")
    assert converged(m), m.summary.get("reason")
    return m


def _solved(name):
    task = st.load_scene(name)
    m = shipped(name)
    assert converged(m), m.summary.get("reason")
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    # the task's own constraints, re-evaluated from the written arrays (what `spacetime check` does)
    res = constraint_residuals(task, m, "fd")
    assert res["max_constraint_violation"] < 1e-6 and res["max_dynamics_residual"] < 1e-6
    return task, m


def _touchdown_speed(m):
    J = st.point_jacobian(st.characters.biped5(), m.q[-1], "foot_right")
    return float(np.linalg.norm(J @ m.qd[-1]))


def test_bear_hurries(plain):
    _, m = _solved("biped5-bear")
    assert m.summary["duration"] == pytest.approx(m.t[-1])
    assert m.t[-1] < 0.8 - 0.1  # the plain walk takes its 0.8 s
    np.testing.assert_allclose(np.diff(m.t), m.t[-1] / 80, rtol=1e-9)  # one unknown step, uniform
    assert m.summary["objective_terms"]["effort"] > plain.summary["objective"]  # hurrying costs effort
    x = st.forward_kinematics(st.characters.biped5(), m.q[-1])["point"]["foot_right"]
    assert x[0] == pytest.approx(0.5, abs=1e-9)  # the same step length


def test_eggs_is_gentle(plain):
    _, m = _solved("biped5-eggs")

    def peak_rate(mm):
        f = mm.contact_force[:, 0, 2]
        return np.max(np.abs(np.diff(f)) / np.diff(mm.t))

    assert peak_rate(m) < 0.7 * peak_rate(plain)
    assert _touchdown_speed(m) < 0.7 * _touchdown_speed(plain)
    assert m.contact_force[:, 0, 2].max() <= 420.0 + 1e-6  # the bounded peak force


@pytest.mark.xfail(
    strict=True,
    reason="the old short stance was an impulsive push-off (7 400 N at one sample), which touchdown and lift-off "
    "at rest with a force continuous in time now forbid; the honest hot-coals walk stays on the ground 0.75 s "
    "(docs/theory.md) — the style needs its own look",
)
def test_hot_coals_spends_less_time_on_the_ground(plain):
    _, m = _solved("biped5-hot-coals")
    stance = m.t[60]  # the stance phase holds samples 0 … 60; its end moves with the optimizer
    assert m.t[-1] == pytest.approx(0.8, abs=1e-9)  # the step time stays
    assert stance < 0.5 * 0.8  # the plain walk is on the ground all of its 0.8 s
    assert np.all(m.contact_force[61:] == 0.0)  # then it flies
    steps = np.diff(m.t)
    np.testing.assert_allclose(steps[:60], steps[0], rtol=1e-9)  # uniform inside each phase
    np.testing.assert_allclose(steps[60:], steps[-1], rtol=1e-9)
    assert m.summary["objective_terms"]["contact_time"] == pytest.approx(100.0 * stance, rel=1e-9)


def test_spacetime_check_reads_free_phases_on_the_solvers_samples():
    """Under free timing a phase is written on the nominal grid (hot coals: stance on samples
    0 … 60 of 0–0.6 s) while its real end moves (0.75 s). `spacetime check` must judge each ground
    force on the samples the phase holds, not by the phase's nominal times: read by time, the
    stance's last 15 samples looked like force off the ground (337 N)."""
    from spacetime.pipeline.verify import check_motion

    task, m = _solved("biped5-hot-coals")
    assert m.t[60] > 0.6 + 0.05  # the stance's real end is well past its nominal one
    assert np.any(m.contact_force[50:61, 0, 2] > 100.0)  # and those late stance samples carry weight
    report = check_motion(task, m)
    rows = dict((name, v) for name, v, _ in report["rows"])
    assert rows["ground force off its phases"] == 0.0
    assert rows["friction cone (Coulomb's law)"] <= 1e-6 and rows["ground pulls (f_n < 0)"] <= 1e-6
    assert report["residuals_ok"], report["rows"]  # (its replay is refinement's job: not on in tests)


def test_free_final_time_matches_the_analytic_optimum():
    """P1's particle moved 2 m rest to rest, ∫|f|² dt + w T: effort 12 m²d²/T³ + m²g²T, so
    T* = (36 m² d² / (m² g² + w))^(1/4)."""
    p = st.characters.particle()
    task = st.Task(p, 1.0, 200)
    task.at(0).pose([0, 0], velocity=0)
    task.at(1.0).pose([2.0, 0], velocity=0)
    task.free_duration(0.2, 5.0)
    task.minimize(st.effort()).minimize(st.duration(), 50.0)
    m = task.solve()
    assert converged(m)
    T = (36 * 4.0 / (9.81**2 + 50.0)) ** 0.25
    assert m.t[-1] == pytest.approx(T, rel=1e-4)
    assert task.check_derivatives().ok


def test_timing_errors():
    task = st.load_scene("biped5-walk")
    with pytest.raises(TaskError, match="free_duration"):
        st.load_scene("biped5-walk").minimize(st.duration()).solve()
    with pytest.raises(TaskError, match="must lie within"):
        task.free_duration(1.0, 2.0)
    with pytest.raises(TaskError, match="sample time strictly inside"):
        task.free_phases(0.405)
    task.free_duration(0.5, 1.0)
    with pytest.raises(TaskError, match="B-spline"):
        task.solve(representation="bspline")
    with pytest.raises(SolverError, match="ipopt"):
        task.solve(solver="fatrop")


@pytest.mark.parametrize("name", ["biped5-bear", "biped5-eggs", "biped5-hot-coals", "luxo-soup"])
def test_style_scenes_round_trip(name, tmp_path):
    from spacetime.io.scene import task_to_toml

    task = st.load_scene(name)
    p = tmp_path / "t.toml"
    p.write_text(task_to_toml(task))
    again = st.load_scene(p)
    assert again.timing == task.timing and again.levels == task.levels
    assert [(o.name, o.term, o.weight) for o in again.objectives] == [
        (o.name, o.term, o.weight) for o in task.objectives
    ]
    assert [(c.start, c.end, c.max_force) for c in again.contacts] == [
        (c.start, c.end, c.max_force) for c in task.contacts
    ]


@pytest.mark.parametrize("name", ["biped5-hot-coals", "biped5-eggs", "biped5-bear", "luxo-soup", "biped5-walk-ankle"])
def test_style_derivatives_are_exact(name):
    """Free phases, force rates, touchdown speeds, level bodies, periodic maps with impacts:
    exact Jacobians and Hessians against central differences."""
    task = st.load_scene(name)
    task = task.with_steps(20)
    assert task.check_derivatives(points=2).ok
