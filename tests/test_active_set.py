"""The active-set Newton method (solvers/active_set.py) that re-solves from a nearby optimum:
against IPOPT's re-solve from the same start (another algorithm: an interior point through
MUMPS), MuJoCo's inverse dynamics on the motion, the landing read back; its hand-over to the
solver asked for when it does not converge; its refusal without a solved start."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

import spacetime as st
from spacetime.io.scene import parse_scene, scene_path
from spacetime.pipeline.resolve import RESOLVE_OPTIONS, Resolver
from spacetime.results.check import mujoco_residuals


@pytest.fixture(scope="module")
def luxo():
    """luxo-jump on its 100 finite-difference steps, solved cold by IPOPT, and its scene."""
    data = tomllib.loads(scene_path("luxo-jump").read_text())
    return data, parse_scene(data).solve(refinements=0)


def landing_at(data, x: float):
    d = copy.deepcopy(data)
    d["constraint"][1]["pose"][0] = x
    return parse_scene(d)


def test_a_moved_landing_is_resolved_by_newton_steps_to_ipopts_optimum(luxo):
    data, m0 = luxo
    task = landing_at(data, 0.55)  # the landing 5 cm further
    ours = task.solve(refinements=0, guess=m0)
    ipopt = task.solve(refinements=0, guess=m0, warm_newton=False, solver_options=RESOLVE_OPTIONS)
    assert ipopt.summary["solver"] == "ipopt"
    s = ours.summary
    assert s["solver"] == "active-set" and s["warm_newton"]["outcome"] == "solved", s["warm_newton"]
    assert s["iterations"] < ipopt.summary["iterations"] / 3
    assert ours.status == ipopt.status  # fd's 100 steps: the equations hold; the replay's verdict is the same
    assert ours.objective == pytest.approx(ipopt.objective, rel=1e-7)
    np.testing.assert_allclose(ours.q, ipopt.q, atol=1e-5)
    assert ours.q[-1, 0] == pytest.approx(0.55, abs=1e-9)
    assert mujoco_residuals(ours.model_xml, ours)["max_dynamics_residual"] < 1e-6
    # the contact forces keep their bounds exactly (an active bound is met, not approached)
    fz = ours.contact_force[..., 2]
    assert fz.min() >= 0.0 and fz.max() <= 41.202


def test_a_newton_method_that_does_not_converge_hands_over_to_the_solver(luxo):
    data, m0 = luxo
    task = landing_at(data, 0.40)  # 10 cm back: the start's active set is far from the new one's
    m = task.solve(refinements=0, guess=m0)
    plain = task.solve(refinements=0, guess=m0, warm_newton=False)
    tried = m.summary["warm_newton"]
    assert tried["outcome"] != "solved" and tried["message"]
    assert m.summary["solver"] == "ipopt" and "warm_newton" not in plain.summary
    # IPOPT from the same start as without the attempt: the same path and optimum; the attempt's
    # steps and seconds count in the solve's
    assert m.summary["iterations"] == plain.summary["iterations"] + tried["iterations"]
    assert m.objective == pytest.approx(plain.objective, rel=1e-12)
    assert m.summary["solve_seconds"] >= tried["seconds"]


def test_the_editor_resolves_with_newton_steps(luxo):
    data, m0 = luxo
    task = landing_at(data, 0.55)
    r = Resolver()
    m = r.solve(task, m0)
    assert m.summary["solver"] == "active-set" and m.status == "solved"
    assert r.built == 0  # IPOPT's function was not needed
    ipopt = Resolver(warm_newton=False).solve(task, m0)
    assert m.objective == pytest.approx(ipopt.objective, rel=1e-7)


def test_the_active_set_method_needs_a_solved_start():
    task = st.load_scene("particle")
    with pytest.raises(st.TaskError) as e:
        task.solve(solver="active-set")
    assert e.value.field == "solver" and "guess" in str(e.value)


def test_an_edit_taken_back_starts_from_the_motion_that_solved_it(luxo):
    data, m0 = luxo
    r = Resolver()
    there = r.solve(landing_at(data, 0.55), m0)
    assert there.summary["resolve"]["start"] == "the motion shown"
    back = r.solve(landing_at(data, 0.50), there)  # the drag taken back: m0 (IPOPT's) solved this task
    assert back.summary["resolve"]["start"].startswith("a motion solved before")
    assert back.summary["solver"] == "active-set" and back.summary["iterations"] <= 3
    assert back.objective == pytest.approx(m0.objective, rel=1e-9)
    np.testing.assert_allclose(back.q, m0.q, atol=1e-6)


def test_the_humanoid_is_left_to_ipopt():
    """Its stage blocks (~480 unknowns) make a Newton step dearer than IPOPT's iteration."""
    from spacetime.formulation import Problem
    from spacetime.solvers import run_solver

    task = st.load_scene("humanoid-jump").with_steps(10)
    problem = Problem(task, "hermite-simpson")
    w0 = problem.initial_guess()
    res = run_solver(problem, "active-set", w0, np.zeros(problem.nlp.ng), np.zeros(problem.nlp.nw))
    assert not res.success and res.iterations == 0 and "not tried" in res.message


def test_a_hermite_simpson_optimum_is_resolved_by_newton_steps():
    """luxo-jump on Hermite–Simpson's 40 steps, re-solved from IPOPT's own optimum: Newton steps
    confirm it. Its stage blocks, rows placed where they reach, had more rows than variables (37
    on 24), and the block recursion's rounding miscounted the step's inertia (2 778–2 781
    positive eigenvalues against the dense matrix's 2 781): the method refused the problem's
    own optimum. Rows are now placed where their block can pivot them (blocktri)."""
    task = st.load_scene("luxo-jump").with_steps(40)
    m0 = task.solve(representation="hermite-simpson", refinements=0)
    m = task.solve(representation="hermite-simpson", refinements=0, guess=m0)
    assert m.summary["solver"] == "active-set", m.summary.get("warm_newton")
    assert m.summary["warm_newton"]["outcome"] == "solved" and m.summary["iterations"] <= 3
    assert m.status == m0.status  # (40 steps are too coarse for this motion to replay: "unresolved")
    # (IPOPT stops at its tolerance, 1e-8; the Newton steps meet complementarity exactly)
    assert m.objective == pytest.approx(m0.objective, rel=1e-7)
    np.testing.assert_allclose(m.q, m0.q, atol=1e-6)
