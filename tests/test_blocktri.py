"""The block-tridiagonal Newton step (solvers/blocktri.py) against dense linear algebra: the
solution against numpy's LU of the whole matrix, the inertia against its eigenvalues."""

import numpy as np
import pytest

from spacetime.solvers.blocktri import BlockTridiagonal


def _random(N, s, c, rng, spd=False):
    bt = BlockTridiagonal(N, s, c)
    for k in range(N):
        M = rng.standard_normal((s, s))
        bt.A[k] = M @ M.T + s * np.eye(s) if spd else M + M.T
    for k in range(N - 1):
        rows = rng.choice(s, size=c, replace=False)
        bt.idx[k] = rows
        bt.B[k] = rng.standard_normal((c, s))
    return bt


@pytest.mark.parametrize("N,s,c", [(1, 5, 2), (2, 4, 4), (7, 6, 3), (30, 12, 5)])
def test_solution_and_inertia_match_dense_linear_algebra(N, s, c):
    rng = np.random.default_rng(N * 100 + s)
    bt = _random(N, s, c, rng)
    K = bt.dense()
    r = rng.standard_normal((N, s))
    ev = np.linalg.eigvalsh(K)
    inertia = bt.factorize()
    x = bt.solve(r)
    assert inertia == (int((ev > 0).sum()), int((ev < 0).sum()), 0)
    np.testing.assert_allclose(x.ravel(), np.linalg.solve(K, r.ravel()), rtol=1e-8, atol=1e-9)


def test_a_kkt_matrix_has_n_positive_and_m_negative_eigenvalues():
    # [H Jᵀ; J −δ] stage by stage, H positive definite, J full rank: inertia (n, m, 0)
    rng = np.random.default_rng(3)
    N, n, m = 12, 5, 3
    bt = BlockTridiagonal(N, n + m, n)
    for k in range(N):
        M = rng.standard_normal((n, n))
        J = rng.standard_normal((m, n))
        bt.A[k, :n, :n] = M @ M.T + np.eye(n)
        bt.A[k, n:, :n], bt.A[k, :n, n:] = J, J.T
        bt.A[k, n:, n:] = -1e-8 * np.eye(m)
    for k in range(N - 1):  # stage k's rows on stage k + 1's variables: −I on its first m
        bt.idx[k] = np.arange(n)
        bt.B[k, :m, n:] = -np.eye(m)
    K = bt.dense()
    ev = np.linalg.eigvalsh(K)
    assert bt.factorize() == (N * n, N * m, 0) == (int((ev > 0).sum()), int((ev < 0).sum()), 0)


def test_padding_is_not_counted():
    rng = np.random.default_rng(5)
    bt = _random(4, 6, 2, rng, spd=True)
    for k in range(4):  # the last row and column of every block unused, and garbage there
        bt.A[k, -1, :] = bt.A[k, :, -1] = -1e3
        bt.B[k - 1 if k else 0, :, -1] = 0.0
    bt.idx[bt.idx == 5] = -1
    bt.sizes[:] = 5
    K = bt.dense()
    r = rng.standard_normal((4, 6))
    r[:, -1] = 0.0
    assert bt.factorize() == (20, 0, 0)
    np.testing.assert_allclose(bt.solve(r)[:, :5].ravel(), np.linalg.solve(K, r[:, :5].ravel()), rtol=1e-10)


@pytest.mark.parametrize(
    "scene,rep,steps",
    [
        ("luxo-jump", "fd", 12),
        ("luxo-jump", "hermite-simpson", 6),
        ("arm3-reach", "hermite-simpson", 5),
        ("biped5-walk", "fd", 10),
    ],
)
def test_a_stage_nlps_kkt_step_matches_a_sparse_solve(scene, rep, steps):
    """The KKT matrix of a real NLP (the luxo jump's contacts, Hermite–Simpson's copies) at its
    start, assembled block by block: the step against SciPy's sparse LU of the same matrix built
    from the NLP's own sparse Hessian and Jacobian, the inertia against its eigenvalues."""
    import scipy.sparse as sps
    import scipy.sparse.linalg as spl

    import spacetime as st
    from spacetime.formulation.problem import build_problem
    from spacetime.solvers.blocktri import StageKKT

    p = build_problem(st.load_scene(scene).with_steps(steps), rep)
    nlp, num = p.nlp, p.nlp.numeric
    w = p.initial_guess()
    rng = np.random.default_rng(0)
    lam = rng.standard_normal(nlp.ng)
    H = num.hess(w, 1.0, lam).tocoo()
    J = num.jac_coo(w)
    lo, hi = nlp.flat(nlp.lbx), nlp.flat(nlp.ubx)
    free = lo != hi
    d_x = np.full(nlp.nw, 1e-2)
    d_c = np.where(nlp.lbg == nlp.ubg, 1e-8, 1.0)
    kkt = StageKKT(nlp, free, (H.row, H.col), (J.row, J.col))
    kkt.fill(H.data, J.data, d_x, d_c)
    r_x, r_c = rng.standard_normal(nlp.nw), rng.standard_normal(nlp.ng)
    dense = kkt.dense()
    inertia = kkt.factorize()
    dw, dl = kkt.unpack(kkt.solve(kkt.rhs(r_x, r_c)))
    # the same system from the sparse matrices, fixed variables removed
    f = np.flatnonzero(free)
    Hf = (H + sps.triu(H, 1).T).tocsc()[f][:, f] + sps.diags(d_x[f])
    Jf = J.tocsc()[:, f]
    K = sps.bmat([[Hf, Jf.T], [Jf, -sps.diags(d_c)]]).tocsc()
    ref = spl.spsolve(K, np.concatenate([r_x[f], r_c]))
    np.testing.assert_allclose(np.concatenate([dw[f], dl]), ref, rtol=1e-6, atol=1e-8 * np.abs(ref).max())
    assert np.all(dw[~free] == 0)
    ev = np.linalg.eigvalsh(K.toarray())
    assert inertia == (int((ev > 0).sum()), int((ev < 0).sum()), 0)
    assert dense.shape[0] == K.shape[0]


def test_an_exactly_singular_block_reports_a_zero_eigenvalue_not_an_error():
    """A block with a zero pivot (a variable no term or row touches, before any regularization)
    stops the factorization with a zero in the inertia: the interior point then regularizes
    (it raised ZeroDivisionError inside the compiled solve before)."""
    from spacetime.solvers.blocktri import BlockTridiagonal

    bt = BlockTridiagonal(3, 2, 1)
    bt.A[:] = np.eye(2)
    bt.A[0] = np.diag([1.0, 0.0])  # exactly singular
    bt.B[:, 0, :] = [0.5, 0.0]
    bt.idx[:, 0] = 0
    K = bt.dense()
    assert np.linalg.matrix_rank(K) == 5
    assert bt.factorize()[2] >= 1


def test_rows_a_block_cannot_pivot_are_carried_to_the_next_one():
    """Blocks with more rows than variables (a stage's constraints that only the previous
    stage's variables can satisfy, as luxo-jump's Hermite–Simpson blocks have: 37 rows on 24
    variables) and δ_c = 1e-12: the generalized recursion carries the surplus rows on, and its
    inertia is the dense eigenvalues' — (n, m, 0) for H positive definite — with a backward
    stable solve. (On these random blocks the plain recursion counts right too; the matrix
    where it does not is luxo-jump's, test_active_set.)"""
    rng = np.random.default_rng(11)
    N, nv, nr = 20, 4, 7
    n = nv + nr
    bt = BlockTridiagonal(N, n + nv, nv, nvars=np.full(N, nv))
    bt.sizes[:] = n
    for k in range(N):
        M = rng.standard_normal((nv, nv))
        J = rng.standard_normal((nr, nv))
        bt.A[k, :nv, :nv] = M @ M.T + np.eye(nv)
        bt.A[k, nv:n, :nv], bt.A[k, :nv, nv:n] = J, J.T
        bt.A[k, nv:n, nv:n] = -1e-12 * np.eye(nr)
    for k in range(N - 1):  # block k's rows and variables meet block k + 1's variables
        bt.idx[k] = np.arange(nv)
        bt.B[k, :, :n] = rng.standard_normal((nv, n))
    K = bt.dense()
    ev = np.linalg.eigvalsh(K)
    assert (int((ev > 0).sum()), int((ev < 0).sum())) == (N * nv, N * nr)
    r = np.zeros((N, bt.s))
    r[:, :n] = rng.standard_normal((N, n))
    assert bt.factorize() == (N * nv, N * nr, 0)
    assert bt.carried[: N - 1].max() > 0  # (rows were carried)
    x = bt.solve(r)
    assert np.all(x[:, n:] == 0)
    xf = x[:, :n].ravel()
    residual = np.abs(K @ xf - r[:, :n].ravel()).max()
    assert residual <= 1e-9 * np.abs(K).max() * np.abs(xf).max()
