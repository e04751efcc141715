"""A representation or a solver is one class registered by name: once registered (as a file in
its package does on import), the Python API, scene files and ``auto`` find it with no other edit.
Checked with one of each defined here, against P1's analytic answer."""

import tomllib

import pytest

import spacetime as st
from conftest import J_STAR, converged
from spacetime.io.scene import parse_scene, task_to_toml
from spacetime.pipeline import choose_solver
from spacetime.solvers import SOLVERS
from spacetime.solvers.ipopt import Ipopt
from spacetime.transcription import REPRESENTATIONS
from spacetime.transcription.fd import FiniteDifferences


@pytest.fixture
def registered():
    """Register classes for one test, then restore the registries as they were."""
    saved = {r: dict(r._items) for r in (SOLVERS, REPRESENTATIONS)}

    def add(registry, name, item):
        registry.add(name, item)

    yield add
    for r, items in saved.items():
        r._items = items


def p1(steps: int = 200):
    task = st.Task(st.characters.particle(), duration=1.0, steps=steps)
    task.at(0.0).pose([0, 0], velocity=0)
    task.at(1.0).pose([1, 0], velocity=0)
    task.minimize(st.effort())
    return task


def test_a_new_representation_is_found_by_name(registered):
    class Copy(FiniteDifferences):  # fd under another name: one class, nothing else edited
        name = "test-copy"

    registered(REPRESENTATIONS, Copy.name, Copy)
    m = p1().solve(representation="test-copy")
    assert converged(m) and m.summary["representation"] == "test-copy"
    assert m.objective == pytest.approx(J_STAR, rel=1e-4)  # fd's O(h²) at N = 200
    assert m.objective == pytest.approx(p1().solve(representation="fd").objective, rel=1e-12)
    # and a scene naming it loads and round-trips
    task = p1()
    task.solver_defaults = {"representation": "test-copy"}
    back = parse_scene(tomllib.loads(task_to_toml(task)))
    assert back.solver_defaults["representation"] == "test-copy"


def test_a_new_solver_is_found_by_name_and_auto_reads_its_choice(registered):
    class Chosen(Ipopt):
        name = "test-chosen"

        def auto_choice(self, nlp, steps):
            return (True, "picked for the test") if nlp.constant_hessian else None

    registered(SOLVERS, Chosen.name, Chosen())
    m = p1().solve(solver="test-chosen")
    assert converged(m) and m.summary["solver"] == "test-chosen"
    assert m.objective == pytest.approx(J_STAR, rel=1e-3)
    # auto asks the registry in order: the built-in "direct" declines below 5 000 steps, and the
    # new solver (registered after ipopt) is never reached because ipopt picks itself first
    from spacetime.formulation import build_problem

    name, why = choose_solver(build_problem(p1()).nlp, 200)
    assert name == "ipopt" and "fewer than 5000 steps" in why
    SOLVERS._items = {"test-chosen": SOLVERS._items.pop("test-chosen"), **SOLVERS._items}
    assert choose_solver(build_problem(p1()).nlp, 200)[0] == "test-chosen"
