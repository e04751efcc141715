"""IPOPT's MUMPS ordering is chosen by a short trial (solvers/ipopt.py): the trial is part of the
solve (what it finds is kept, the user's own ordering is left alone) and never changes what the
solve is, only how fast it gets there. The speed itself is measured by `spacetime bench`."""

import numpy as np
import pytest

import spacetime as st
from conftest import converged
from spacetime.solvers import ipopt


@pytest.fixture
def fresh(monkeypatch):
    monkeypatch.setattr(ipopt, "_ORDER_OF", {})
    return ipopt._ORDER_OF


def _task():
    return st.load_scene("luxo-jump").with_steps(250)  # fd: ~6 500 variables, over TRIAL_FROM


def test_the_trial_chooses_once_per_structure_and_the_optimum_is_the_one_either_ordering_finds(fresh):
    m = _task().solve("ipopt", "fd", progress=False)
    assert converged(m)
    (order,) = fresh.values()  # one structure, one trial
    assert order in ipopt.TRIAL_ORDERS
    # the same problem with each ordering named by the user: no trial, and the trial's optimum
    for named in ipopt.TRIAL_ORDERS:
        fresh.clear()
        other = _task().solve("ipopt", "fd", progress=False, solver_options={"ipopt.mumps_pivot_order": named})
        assert converged(other) and fresh == {}
        assert other.objective == pytest.approx(m.objective, rel=1e-6)


def test_a_solve_that_ends_within_the_trial_is_its_answer(fresh, monkeypatch):
    m = _task().solve("ipopt", "fd", progress=False)
    fresh.clear()
    monkeypatch.setattr(ipopt, "TRIAL_ITERATIONS", 60)  # (IPOPT's warm start from the optimum: ~30)
    full = []
    monkeypatch.setattr(ipopt, "run_nlpsol", lambda *a, **k: full.append(1) or run(*a, **k))
    # re-solved from its own optimum: IPOPT ends within the first trial, which is the answer
    again = _task().solve("ipopt", "fd", progress=False, guess=m, warm_newton=False)
    assert converged(again) and len(fresh) == 1 and full == []
    assert again.objective == pytest.approx(m.objective, rel=1e-9)
    np.testing.assert_allclose(again.q, m.q, atol=1e-7)


run = ipopt.run_nlpsol
