"""Compiled stage kernels: the same derivatives as the interpreted ones, the same solve, and a
cache that makes the second build compile nothing."""

import shutil

import numpy as np
import pytest

import spacetime as st
from conftest import converged
from spacetime.formulation.problem import Problem
from spacetime.nlp.compiled import Compiler

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")


def test_compiled_kernels_give_the_same_derivatives_and_are_cached(tmp_path):
    task = st.load_scene("luxo-jump")
    plain = Problem(task, "fd")
    first = Compiler(tmp_path)
    comp = Problem(task, "fd", compile_kernels=first)
    assert first.compiled > 0 and first.reused == 0
    rng = np.random.default_rng(0)
    w = plain.initial_guess() + 0.01 * rng.normal(size=plain.nlp.nw)
    lam = rng.normal(size=plain.nlp.ng)
    a, b = plain.nlp, comp.nlp
    np.testing.assert_allclose(
        b.hess_triu_fn(w, [], 0.7, lam).toarray(), a.hess_triu_fn(w, [], 0.7, lam).toarray(), rtol=1e-12, atol=1e-10
    )
    np.testing.assert_allclose(b.jac_g_fn(w, [])[1].toarray(), a.jac_g_fn(w, [])[1].toarray(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.grad_f_fn(w, [])[1].toarray(), a.grad_f_fn(w, [])[1].toarray(), rtol=1e-12, atol=1e-12)
    second = Compiler(tmp_path)
    Problem(task, "fd", compile_kernels=second)
    assert second.compiled == 0 and second.reused == first.compiled  # nothing compiled the second time
    # another grid: only the kernels with the step h inside are new, the rest come from the cache
    third = Compiler(tmp_path)
    Problem(task.with_steps(60), "fd", compile_kernels=third)
    assert 0 < third.compiled < first.compiled and third.reused > 0


def test_compiled_solve_equals_the_interpreted_one(tmp_path, monkeypatch):
    monkeypatch.setenv("SPACETIME_CACHE", str(tmp_path))
    task = st.load_scene("luxo-jump")
    m0 = task.solve()
    m1 = task.solve(compile=True)
    assert converged(m1) and m1.summary["compiled_kernels"]["compiled"] > 0
    assert m1.summary["iterations"] == m0.summary["iterations"]
    assert m1.objective == pytest.approx(m0.objective, rel=1e-9)
    np.testing.assert_allclose(m1.q, m0.q, atol=1e-7)
    m2 = task.solve(compile=True)
    assert m2.summary["compiled_kernels"]["compiled"] == 0 and m2.summary["compiled_kernels"]["reused"] > 0


def test_large_kernels_stay_interpreted(tmp_path):
    c = Compiler(tmp_path, max_instructions=1000)
    Problem(st.load_scene("luxo-jump"), "fd", compile_kernels=c)
    assert c.interpreted > 0 and c.compiled > 0
