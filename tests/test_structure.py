"""The NLP's structure: a banded Jacobian, exact derivatives, and the plot of the pattern."""

import numpy as np
import pytest

import spacetime as st
from conftest import p1b_task


@pytest.mark.parametrize("rep", ["fd", "fd-one-sided", "bspline"])
def test_jacobian_is_banded_by_stage(rep):
    task = p1b_task(30)
    pat = task.jacobian_sparsity(rep)
    # every row touches only its own stage and the next one (the chain's link)
    d = pat.stage_of_col[pat.cols] - pat.stage_of_row[pat.rows]
    assert d.min() >= 0 and d.max() <= 1
    assert pat.bandwidth_in_stages() == 1
    # dynamics rows touch only their own stage
    dyn = pat.row_kind[pat.rows] == "dynamics"
    assert dyn.any()
    assert np.all(pat.stage_of_col[pat.cols[dyn]] == pat.stage_of_row[pat.rows[dyn]])
    # constraint rows are ordered by stage
    assert np.all(np.diff(pat.stage_of_row) >= 0)


def test_jacobian_pattern_matches_dense_finite_differences():
    from spacetime.formulation import build_problem

    task = p1b_task(8)
    prob = build_problem(task, "bspline")
    nlp = prob.nlp
    w = prob.initial_guess() + 0.01 * np.random.default_rng(1).standard_normal(nlp.nw)
    g0 = np.asarray(nlp.fg_fn(w)[1]).ravel()
    nz = np.zeros((nlp.ng, nlp.nw), dtype=bool)
    for j in range(nlp.nw):
        e = np.zeros(nlp.nw)
        e[j] = 1e-6
        nz[:, j] = np.abs(np.asarray(nlp.fg_fn(w + e)[1]).ravel() - g0) > 1e-12
    pat = task.jacobian_sparsity("bspline")
    structural = np.zeros_like(nz)
    structural[pat.rows, pat.cols] = True
    assert not (nz & ~structural).any()  # nothing the pattern misses
    assert structural.sum() == pat.nnz


@pytest.mark.parametrize("rep", ["fd", "fd-one-sided", "bspline"])
def test_check_derivatives(rep):
    task = p1b_task(20)
    task.limit_force(30.0)  # a nonlinear constraint, so the Hessian is not constant
    chk = task.check_derivatives(rep)
    assert chk.ok, str(chk)
    assert chk.jacobian_error < 1e-6 and chk.hessian_error < 1e-6


def test_check_derivatives_catches_a_wrong_hessian(monkeypatch):
    from spacetime.formulation import build_problem

    prob = build_problem(p1b_task(10), "fd")
    good = prob.nlp.hess_full_fn
    monkeypatch.setattr(prob.nlp, "hess_full_fn", lambda w, p, lf, lg: 2 * good(w, p, lf, lg))
    assert not prob.check_derivatives().ok


def test_sparsity_plot_draws_the_pattern(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    task = p1b_task(12)
    pat = task.jacobian_sparsity()
    fig, ax = plt.subplots()
    out = pat.plot(ax=ax)
    assert out is fig
    pts = np.vstack([c.get_offsets() for c in ax.collections])
    drawn = {(int(x), int(y)) for x, y in pts}
    assert drawn == set(zip(pat.cols.tolist(), pat.rows.tolist()))
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    assert {"chain", "dynamics", "pose"} <= labels
    fig.savefig(tmp_path / "jac.png")
    assert (tmp_path / "jac.png").stat().st_size > 1000


def test_problem_sizes_grow_linearly():
    from spacetime.formulation import build_problem

    a = build_problem(p1b_task(100)).nlp
    b = build_problem(p1b_task(200)).nlp
    assert b.nw - a.nw == 100 * a.nz
    assert st  # the public package is importable alongside


def test_auto_solver_classifies_tasks_by_their_structure():
    from spacetime.formulation import build_problem
    from spacetime.io.scene import load_scene
    from spacetime.solvers.ipopt import problem_kind

    def kind(name):
        return problem_kind(build_problem(load_scene(name)).nlp)

    # the particle's dynamics are linear; the arm's are a chain of one-stage constraints; luxo's
    # contacts stick from one sample to the next, a periodic gait ties the last stage to the
    # first, free duration ties every step together
    assert [kind(n) for n in ("particle", "arm3-reach", "luxo-jump", "biped5-walk", "biped5-bear")] == [
        "qp",
        "chain",
        "coupled",
        "coupled",
        "coupled",
    ]


@pytest.mark.parametrize(
    "name,rep",
    [("luxo-jump", "fd"), ("particle", "bspline"), ("biped5-walk", "fd"), ("biped5-hot-coals", "fd")],
)
def test_numeric_evaluation_equals_the_nlp_graph(name, rep):
    # NumericNLP evaluates the stage kernels over the grid without CasADi's NLP graph: every value
    # and derivative must equal the graph's (a periodic gait's end-to-start link and free timing
    # included), at a point off the initial guess with random multipliers
    import scipy.sparse as sps

    from spacetime.formulation import build_problem
    from spacetime.io.scene import load_scene

    def csc(M):
        sp = M.sparsity()
        return sps.csc_matrix((np.asarray(M.nonzeros()), np.asarray(sp.row()), np.asarray(sp.colind())), M.shape)

    t = load_scene(name)
    prob = build_problem(t[0] if isinstance(t, tuple) else t, rep)
    nlp, num = prob.nlp, prob.nlp.numeric
    rng = np.random.default_rng(3)
    w = prob.initial_guess() + 0.01 * rng.standard_normal(nlp.nw)
    lam = rng.standard_normal(nlp.ng)
    f, g, terms = num.fg(w)
    f_ref, g_ref = nlp.fg_fn(w)
    assert f == pytest.approx(float(f_ref), rel=1e-12)
    assert sum(terms.values()) == pytest.approx(f, rel=1e-12) and list(terms) == list(nlp.f_by_name)
    np.testing.assert_allclose(g, np.asarray(g_ref).ravel(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(num.grad(w), np.asarray(nlp.grad_f_fn(w, [])[1]).ravel(), rtol=1e-12, atol=1e-12)
    assert abs(num.jac_coo(w).tocsc() - num.jac(w)).max() == 0.0
    for mine, ref in ((num.jac(w), nlp.jac_g_fn(w, [])[1]), (num.hess(w, 0.7, lam), nlp.hess_triu_fn(w, [], 0.7, lam))):
        ref = csc(ref)
        assert mine.shape == ref.shape and mine.nnz == ref.nnz
        assert abs(mine - ref).max() <= 1e-12 * max(1.0, abs(ref).max())
