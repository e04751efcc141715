"""IPOPT's MUMPS ordering (solvers/ipopt.py): AMF where it was measured faster (a Hermite–Simpson
grid of small stages, not periodic, solved from a solved motion), METIS elsewhere. The ordering
changes how fast the solve gets there, never what it is: the optimum is the one METIS reaches,
and an ordering the user names is the one used. The speed itself is measured by `spacetime bench`."""

import pytest

import spacetime as st
from conftest import converged
from spacetime.solvers import ipopt


@pytest.fixture
def orders(monkeypatch):
    """The ordering of every IPOPT solve, in order."""
    seen = []
    run = ipopt.run_nlpsol

    def spy(problem, name, plugin, options, *a, **k):
        seen.append(options["ipopt.mumps_pivot_order"])
        return run(problem, name, plugin, options, *a, **k)

    monkeypatch.setattr(ipopt, "run_nlpsol", spy)
    return seen


def test_amf_on_the_fine_hermite_simpson_grid_reaches_metiss_optimum(orders):
    task = st.load_scene("luxo-jump")  # Hermite–Simpson 200: first solved cold on 100 steps
    m = task.with_steps(200).solve("ipopt", "hermite-simpson", progress=False)
    assert converged(m)
    assert orders == [ipopt.METIS, ipopt.AMF]  # the cold coarse grid, then the fine one from its optimum
    orders.clear()
    named = {"ipopt.mumps_pivot_order": ipopt.METIS}
    old = task.with_steps(200).solve("ipopt", "hermite-simpson", progress=False, solver_options=named)
    assert converged(old) and orders == [ipopt.METIS, ipopt.METIS]
    assert m.objective == pytest.approx(old.objective, rel=1e-6)


def test_finite_differences_and_periodic_gaits_keep_metis(orders):
    assert converged(st.load_scene("luxo-jump").with_steps(250).solve("ipopt", "fd", progress=False))
    assert orders == [ipopt.METIS, ipopt.METIS]  # fd 100 cold, then fd 250 from it
    orders.clear()
    walk = st.load_scene("biped5-walk").with_steps(140)  # periodic, Hermite–Simpson, from a coarse optimum
    assert converged(walk.solve("ipopt", "hermite-simpson", progress=False, refine=True))
    assert orders and set(orders) == {ipopt.METIS}
