"""P1 and P1b against their analytic answers (docs/problems.md), for every representation and solver."""

import dataclasses

import numpy as np
import pytest

import spacetime as st
from conftest import J_STAR, converged, p1_force, p1_position, p1_task, p1b_force, p1b_objective, p1b_task

SOLVERS = ["ipopt", "sqp", "fatrop", "direct", "stage-ip"]
NLP_SOLVERS = ["ipopt", "sqp", "fatrop", "stage-ip"]  # the ones that take inequalities
REPS = ["fd", "fd-one-sided", "bspline"]


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("rep", REPS)
def test_p1_solves_near_analytic(solver, rep):
    m = p1_task(100).solve(solver=solver, representation=rep)
    assert converged(m), m.summary.get("reason")
    assert m.summary["solver"] == solver
    assert m.summary["max_dynamics_residual"] < 1e-6
    err = np.abs(m.tau - p1_force(m.t)).max()
    # one-sided ends are first order: at N = 100 the force is off by about 0.18 N at the ends
    assert err < {"fd": 2e-3, "fd-one-sided": 0.3, "bspline": 1e-7}[rep]
    assert abs(m.objective - J_STAR) < {"fd": 1e-2, "fd-one-sided": 1.0, "bspline": 1e-6}[rep]
    assert m.summary["objective_terms"] == {"fuel": pytest.approx(m.objective)}


def _rate(errors, steps):
    e, n = np.array(errors), np.array(steps, float)
    return float(np.polyfit(np.log(n), np.log(e), 1)[0] * -1)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("rep,order", [("fd", 2), ("fd-one-sided", 1)])
def test_finite_difference_convergence_rate(solver, rep, order):
    # central ends are second order, the seed's one-sided ends first order (docs/problems.md)
    steps = [25, 50, 100, 200]
    errs, jerr = [], []
    for n in steps:
        m = p1_task(n).solve(solver=solver, representation=rep)
        assert converged(m)
        errs.append(np.abs(m.tau - p1_force(m.t)).max())
        jerr.append(abs(m.objective - J_STAR))
    assert order - 0.2 < _rate(errs, steps) < order + 0.2
    assert order - 0.2 < _rate(jerr, steps) < order + 0.2
    assert jerr[-1] < jerr[0] / (0.8 * 2 ** (3 * order))


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("steps", [3, 7, 40])
def test_bspline_reproduces_p1_at_any_grid(solver, steps):
    m = p1_task(steps).solve(solver=solver, representation="bspline")
    assert converged(m)
    assert np.abs(m.tau - p1_force(m.t)).max() < 1e-7
    assert np.abs(m.q - p1_position(m.t)).max() < 1e-9
    assert m.objective == pytest.approx(J_STAR, abs=1e-7)


def test_bspline_rate_on_p1b_without_knot_at_waypoint():
    # odd N: no knot at t = 0.5, where the exact force has a kink
    steps = [21, 41, 81, 161]
    jstar = p1b_objective()
    ferr, jerr = [], []
    for n in steps:
        m = p1b_task(n).solve(representation="bspline")
        assert converged(m)
        ferr.append(np.abs(m.tau - p1b_force(m.t)).max())
        jerr.append(abs(m.objective - jstar))
    # a kink inside a knot interval: the force is first order in max norm, the objective third
    assert 0.85 < _rate(ferr, steps) < 1.15
    assert 2.7 < _rate(jerr, steps) < 3.3


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("rep", REPS)
def test_p1b_passes_through_waypoint(solver, rep):
    m = p1b_task(100).solve(solver=solver, representation=rep)
    assert converged(m)
    k = 50
    assert m.t[k] == pytest.approx(0.5)
    assert np.abs(m.q[k] - [0.5, 0.5]).max() < 1e-8
    assert m.objective > J_STAR + 40  # the detour costs fuel


def test_p1b_fd_converges_to_exact():
    jstar = p1b_objective()
    errs = [abs(p1b_task(n).solve().objective - jstar) for n in (40, 80)]
    assert errs[1] < errs[0] / 3.5


def test_3d_particle_matches_planar():
    m3 = p1_task(50, dim=3).solve()
    m2 = p1_task(50).solve()
    assert converged(m3) and m3.q.shape == (51, 3)
    assert np.abs(m3.tau[:, [0, 2]] - m2.tau).max() < 1e-8
    assert np.abs(m3.tau[:, 1]).max() < 1e-8


@pytest.mark.parametrize("solver", NLP_SOLVERS)
def test_force_limit_that_makes_p1_infeasible(solver):
    task = p1_task(50)
    task.limit_force(5.0)  # hovering alone needs 9.81 N
    m = task.solve(solver=solver, max_iterations=300)
    assert m.status in ("infeasible", "not_converged", "iteration_limit", "diverged")
    assert m.status != "solved"
    assert m.summary["max_constraint_violation"] > 1e-3
    assert "reason" in m.summary


def test_ipopt_reports_infeasible_by_name():
    task = p1_task(50)
    task.limit_force(5.0)
    m = task.solve(max_iterations=500)
    assert m.status == "infeasible", m.summary["solver_status"]


def test_feasible_force_limit_is_respected():
    task = p1_task(100)
    task.limit_force(13.0)  # the unconstrained optimum peaks at |f| = sqrt(36 + 9.81²) ≈ 11.5 N
    m = task.solve()
    assert converged(m)
    task.limit_force(11.0)
    m2 = task.solve()
    assert converged(m2)
    assert np.linalg.norm(m2.tau, axis=1).max() <= 11.0 + 1e-6
    assert m2.objective > m.objective


def test_bounds_on_coordinate_and_force():
    task = p1_task(100)
    task.bound("z", lower=-0.05)
    task.bound_force("x", lower=-5.0, upper=5.0)
    m = task.solve()
    assert converged(m)
    assert m.q[:, 1].min() >= -0.05 - 1e-7
    assert np.abs(m.tau[:, 0]).max() <= 5.0 + 1e-7
    assert m.objective > J_STAR


def test_weight_scales_objective_terms():
    task = st.Task(st.characters.particle(), 1.0, 50)
    task.at(0).pose([0, 0], velocity=0)
    task.at(1).pose([1, 0], velocity=0)
    task.minimize(st.effort(), weight=2.0, name="fuel")
    task.minimize(st.acceleration(), weight=0.0, name="smooth")
    m = task.solve()
    assert converged(m)
    assert m.summary["objective_terms"]["fuel"] == pytest.approx(2 * p1_task(50).solve().objective, rel=1e-8)
    assert m.summary["objective_terms"]["smooth"] == 0.0


def test_warm_start_from_previous_motion_takes_no_more_iterations():
    task = p1b_task(100)
    cold = task.solve()
    warm = task.solve(guess=cold)
    assert converged(warm)
    assert warm.summary["iterations"] <= cold.summary["iterations"]
    assert warm.objective == pytest.approx(cold.objective, rel=1e-9)


def test_off_grid_time_for_fd_names_the_field():
    task = p1_task(100)
    task.at(0.503).position(x=0.5)
    with pytest.raises(st.TaskError, match=r"at\(0.503\).*not a sample time.*bspline"):
        task.solve()


def test_direct_solver_is_one_exact_kkt_step_and_refuses_inequalities():
    # the same motion and multipliers as IPOPT, in one factorization
    a = p1b_task(60).solve(solver="direct")
    b = p1b_task(60).solve(solver="ipopt")
    assert converged(a) and a.summary["iterations"] == 1 and a.summary["solver"] == "direct"
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-7)
    np.testing.assert_allclose(a.solution["lam_g"], b.solution["lam_g"], rtol=1e-6, atol=1e-6)
    assert [r["iteration"] for r in a.summary["log"]] == [0, 1] and a.summary["log"][1]["inf_du"] < 1e-8
    # inequalities are not its kind of problem: a clear error naming why, not a wrong answer
    task = p1_task(50)
    task.limit_force(13.0)
    with pytest.raises(st.SolverError, match="constraints are nonlinear.*ipopt"):  # |f|² ≤ F²
        task.solve(solver="direct")
    task = p1_task(50)
    task.bound("z", lower=-0.05)
    with pytest.raises(st.SolverError, match="inequality rows.*bound:z"):
        task.solve(solver="direct")
    # and auto leaves such a task to IPOPT
    m = task.solve(solver="auto")
    assert converged(m) and m.summary["solver"] == "ipopt"


def test_auto_falls_back_to_ipopt_when_the_direct_step_fails():
    # a constraint stated twice makes the KKT matrix singular: one exact step cannot be taken, IPOPT
    # (which regularizes) solves the task, and the summary says so and counts the failed attempt
    task = p1_task(5000)  # auto takes QPs from 5 000 steps to the direct step
    task.at(0.5).position(x=0.5)
    # (Task merges a repeated pose; appended by hand, the row is there twice, as from a loaded model's
    # own dependent rows)
    task.poses.append(task.poses[-1])
    direct = task.solve(solver="direct")
    assert direct.status == "not_converged" and "singular KKT" in direct.summary["reason"]
    m = task.solve(solver="auto")
    assert converged(m) and m.summary["solver"] == "ipopt"
    choice = m.summary["solver_choice"]
    assert choice["chosen"] == "direct" and choice["fallback"]["solver"] == "ipopt"
    assert "singular KKT" in choice["fallback"]["because"]
    first = m.summary["continuation"][0]
    assert first["stage"].startswith("direct") and first["status"] == "not_converged"
    ipopt = task.solve(solver="ipopt")
    assert m.summary["iterations"] == ipopt.summary["iterations"] + 1
    # x(0.5) = 0.5 holds at P1's optimum by symmetry: the analytic fuel still
    assert m.objective == pytest.approx(ipopt.objective, rel=1e-9)
    assert abs(m.objective - J_STAR) < 1e-3
    # below 5 000 steps auto runs IPOPT from the start
    small = p1_task(100).solve(solver="auto")
    assert small.summary["solver"] == "ipopt" and "fallback" not in small.summary["solver_choice"]


def test_phase1_check_tells_redundant_from_contradictory_on_a_fine_grid():
    # the least-violation check behind "infeasible": a constraint stated twice is feasible (the
    # check's violation stays far below 10 × the contract's tolerance at N = 2 000), two that
    # disagree by 0.1 m are not — the least violation splits the difference, 0.05 each
    from spacetime.formulation.problem import Problem
    from spacetime.solvers import least_violation

    for second, expect in ((0.5, 0.0), (0.6, 0.05)):
        task = p1_task(2000)
        task.at(0.5).position(x=0.5)
        # (Task merges a repeated pose and refuses a conflicting one: appended by hand, both rows stay)
        task.poses.append(dataclasses.replace(task.poses[-1], coords={0: second}))
        problem = Problem(task, "fd")
        total, _ = least_violation(problem, np.zeros(problem.nlp.nw), max_seconds=60)
        assert total == pytest.approx(expect, abs=1e-6)
