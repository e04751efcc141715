"""The Newton step of a stage NLP as a block-tridiagonal factorization (issue 18).

A stage NLP's rows of stage k involve only z_k and z_{k+1} (``nlp.stage_nlp``), so its KKT
matrix, ordered stage by stage — each block one stage's free variables and the rows placed with
them (``StageKKT``: the blocks run from the last stage to the first) — is block tridiagonal:

    [ A_0  B̂_0ᵀ             ]
    [ B̂_0  A_1   B̂_1ᵀ       ]      A_k: that block's Hessian, Jacobian and diagonal terms
    [      B̂_1   A_2   ⋱    ]      B̂_k: block k+1's rows × block k's columns (the Hessian between
    [             ⋱    ⋱    ]           the two stages' variables, and the rows across them)

and K = L D Lᵀ with D_0 = A_0, D_{k+1} = A_{k+1} − B̂_k D_k⁻¹ B̂_kᵀ (each D_k factorized by
LAPACK's Bunch–Kaufman ``dsytrf``, converted once by ``dsyconv`` and applied by ``dtrsm``). By
Sylvester's law of inertia the inertia of K is the sum of the D_k's, which an interior point
needs (n positive and m negative eigenvalues, or it regularizes). Only a few of block k+1's
entries meet block k, so B̂_k is kept as its nonzero rows B_k (c × s) with their places ``idx``;
the Schur update then costs c s² + c² s, the factorization of each block s³/3 (on its used part).

That recursion assumes each block's rows can be pivoted on its own variables. Placed by where
they reach, Hermite–Simpson's cannot: a luxo-jump block held 37 rows on 24 free variables (its
collocation rows and the stage's dynamics, contact and friction rows), so D_k had pivots of
−δ_c and D_k⁻¹ put 1/δ_c into the previous block's Schur complement; with the active-set
method's δ_c = 1e-12 the rounding of that miscounted the inertia — at the problem's own
optimum on 40 steps by up to 3 eigenvalues (against the dense matrix's), from a neighbour's on
200 steps by 30 — and the method refused those starts.
Two remedies, after FATROP's generalized Riccati recursion (Vanroye et al. 2023), which pushes
a stage's surplus constraints back to the stage before:

- ``StageKKT`` places each row where its block can pivot it (``StageKKT._place``, once, on the
  Jacobian's pattern with random values): a row its block's variables cannot pivot, and that
  reaches the next block, goes there. luxo-jump's Hermite–Simpson 200 steps: 2 151 rows moved,
  blocks of at most 100 unknowns (89 before) with 26 coupled rows (21), a Newton step's
  factorization and solve 31 ms against 23 (fd 200: 8.5 against 5.6), and stage-ip's solves of
  luxo-no-tilt in 145 iterations (185) and half the time.
- Where values make a row unpivotable that the pattern does not (the active-set method's pinned
  variables, a force at zero), the generalized recursion (``factor`` with ``nvars``) combines a
  block's rows so that those its variables cannot pivot stand apart (pivoted Cholesky of J Jᵀ,
  LAPACK's ``dpstrf``), eliminates the ones that meet nothing further, and carries the rest —
  at most c — into the next block with their Schur complement. A congruence: the inertia is
  K's. ``StageKKT(generalized=True)`` (the active-set method) runs it when the plain count is
  not a minimum's; it costs about twice the plain recursion where it carries rows.
"""

from __future__ import annotations

import llvmlite.binding as _llvm
import numpy as np
from numba import njit, types
from numba.extending import get_cython_function_address
from threadpoolctl import threadpool_limits


def _lapack(name: str, nargs: int, module: str = "lapack"):
    symbol = "spacetime_" + name
    _llvm.add_symbol(symbol, get_cython_function_address("scipy.linalg.cython_" + module, name))
    return types.ExternalFunction(symbol, types.void(*([types.voidptr] * nargs)))


_dsytrf = _lapack("dsytrf", 8)  # uplo, n, a, lda, ipiv, work, lwork, info
# the factors converted once (dsyconv: L unit triangular, D's off-diagonals apart) and applied by
# two dtrsm, as LAPACK's dsytrs2 does but without converting and reverting at every solve; dsytrs
# applies them a column at a time, a BLAS call each (measured: 10 ms for one solve of
# luxo-jump's 402 Hermite–Simpson blocks)
_dsyconv = _lapack("dsyconv", 8)  # uplo, way, n, a, lda, ipiv, e, info
_dtrsm = _lapack("dtrsm", 11, "blas")  # side, uplo, transa, diag, m, n, alpha, a, lda, b, ldb
_dpstrf = _lapack("dpstrf", 9)  # uplo, n, a, lda, piv, rank, tol, work, info
_C, _N, _T, _U = 67, 78, 84, 85  # "C" (convert), "N", "T", "U"

# symmetric equilibration before each factorization (MUMPS, under IPOPT, scales its matrices too):
# at μ = 1e-10 the barrier's diagonal spans 1e-10 to 1e+10, and unscaled Bunch–Kaufman steps came
# back with refined residuals up to 0.26 (luxo-hard-landing)
EQUILIBRATE_PASSES, EQUILIBRATE_TOL = 10, 0.1
# a block's rows count as independent on its variables down to this relative singular value; the
# rest are carried to the next block (``factor``)
ROW_RANK_TOL = 1e-6

_L = 76  # "L": LAPACK's lower triangle, column-major — our C-order blocks' upper one (they are symmetric)


@njit(cache=True)
def _factor_block(a, n, ipiv, work, ints):
    """Bunch–Kaufman of the leading (n, n) part of the symmetric (s, s) block a, in place;
    LAPACK's info (0: fine)."""
    ints[0] = _L
    ints[1] = n
    ints[2] = work.size
    ints[3] = 0
    ints[4] = a.shape[0]
    _dsytrf(ints[0:1].ctypes, ints[1:2].ctypes, a.ctypes, ints[4:5].ctypes, ipiv.ctypes, work.ctypes,
            ints[2:3].ctypes, ints[3:4].ctypes)  # fmt: skip
    return ints[3]


@njit(cache=True)
def _convert(a, n, ipiv, e, ints):
    """dsyconv: a factorized block's L made unit lower triangular (its interchanges applied), the
    2 × 2 pivots' off-diagonals moved to e."""
    ints[0] = _L
    ints[1] = _C
    ints[2] = n
    ints[3] = 0
    ints[4] = a.shape[0]
    _dsyconv(ints[0:1].ctypes, ints[1:2].ctypes, ints[2:3].ctypes, a.ctypes, ints[4:5].ctypes, ipiv.ctypes,
             e.ctypes, ints[3:4].ctypes)  # fmt: skip


@njit(cache=True)
def _swap(rhs, i, j):
    for r in range(rhs.shape[0]):
        t = rhs[r, i]
        rhs[r, i] = rhs[r, j]
        rhs[r, j] = t


@njit(cache=True)
def _solve_block(a, n, ipiv, e, rhs, ints, one):
    """rhs (r, s), each row a right-hand side, its first n entries overwritten by A⁻¹ rhs, A =
    P L D Lᵀ Pᵀ factorized and converted (_factor_block, _convert)."""
    nrhs = rhs.shape[0]
    k = 0
    while k < n:  # Pᵀ: the interchanges in order (ipiv is 1-based)
        if ipiv[k] > 0:
            if ipiv[k] - 1 != k:
                _swap(rhs, k, ipiv[k] - 1)
            k += 1
        else:
            if ipiv[k + 1] == ipiv[k]:
                _swap(rhs, k + 1, -ipiv[k] - 1)
            k += 2
    ints[0] = _L  # side "L" and uplo "L" are the same letter
    ints[1] = _N
    ints[2] = _U
    ints[3] = n
    ints[4] = nrhs
    ints[5] = a.shape[0]
    ints[6] = _T
    _dtrsm(ints[0:1].ctypes, ints[0:1].ctypes, ints[1:2].ctypes, ints[2:3].ctypes, ints[3:4].ctypes,
           ints[4:5].ctypes, one.ctypes, a.ctypes, ints[5:6].ctypes, rhs.ctypes, ints[5:6].ctypes)  # fmt: skip
    i = 0
    while i < n:  # D⁻¹: 1 × 1 and 2 × 2 pivots
        if ipiv[i] > 0:
            f = 1.0 / a[i, i]
            for r in range(nrhs):
                rhs[r, i] *= f
            i += 1
        else:
            off = e[i]
            d1, d2 = a[i, i] / off, a[i + 1, i + 1] / off
            den = d1 * d2 - 1.0
            for r in range(nrhs):
                b1, b2 = rhs[r, i] / off, rhs[r, i + 1] / off
                rhs[r, i] = (d2 * b1 - b2) / den
                rhs[r, i + 1] = (d1 * b2 - b1) / den
            i += 2
    _dtrsm(ints[0:1].ctypes, ints[0:1].ctypes, ints[6:7].ctypes, ints[2:3].ctypes, ints[3:4].ctypes,
           ints[4:5].ctypes, one.ctypes, a.ctypes, ints[5:6].ctypes, rhs.ctypes, ints[5:6].ctypes)  # fmt: skip
    k = n - 1
    while k >= 0:  # P: the interchanges in reverse
        if ipiv[k] > 0:
            if ipiv[k] - 1 != k:
                _swap(rhs, k, ipiv[k] - 1)
            k -= 1
        else:
            if k > 0 and ipiv[k - 1] == ipiv[k]:
                _swap(rhs, k, -ipiv[k] - 1)
            k -= 2


@njit(cache=True)
def _add_sign(x, zero_tol, out):
    """Count x in out (pos, neg, zero): zero within zero_tol."""
    if abs(x) <= zero_tol:
        out[2] += 1
    elif x > 0:
        out[0] += 1
    else:
        out[1] += 1


@njit(cache=True)
def _count(a, s, ipiv, zero_tol, out):
    """Add the inertia of a factorized block's D (its 1 × 1 and 2 × 2 pivots; the leading s) to
    out (pos, neg, zero)."""
    i = 0
    while i < s:
        if ipiv[i] > 0:
            _add_sign(a[i, i], zero_tol, out)
            i += 1
        else:  # a 2 × 2 pivot of rows i, i + 1: column-major (i + 1, i) is our (i, i + 1)
            d11, d21, d22 = a[i, i], a[i, i + 1], a[i + 1, i + 1]
            det = d11 * d22 - d21 * d21
            tr = d11 + d22
            if abs(det) <= zero_tol * (abs(d11) + abs(d22) + abs(d21) + zero_tol):
                out[2] += 1  # singular: one eigenvalue zero, the other the trace
                _add_sign(tr, 0.0, out)
            elif det < 0:
                out[0] += 1
                out[1] += 1
            elif tr > 0:
                out[0] += 2
            else:
                out[1] += 2
            i += 2


@njit(cache=True)
def _independent(X, tau, ints, dtol):
    """(order, rank, T) of the rows of X (k × p): order a permutation of range(k) whose first
    rank rows are independent and T ((k − rank) × rank) with X[order[rank:]] ≈ T X[order[:rank]]
    — by the pivoted Cholesky factorization of X Xᵀ (LAPACK's dpstrf: P L Lᵀ Pᵀ), which stops
    where a row's part outside the rows before it is below tau × the longest row."""
    k = X.shape[0]
    Gm = np.ascontiguousarray(X @ X.T)
    big = 0.0
    for i in range(k):
        big = max(big, Gm[i, i])
    if big == 0.0:
        return np.arange(k), 0, np.zeros((k, 0))
    piv = np.empty(k, dtype=np.int32)
    work = np.empty(2 * k)
    ints[0] = _U  # LAPACK's upper triangle, column-major: L in our row-major lower one
    ints[1] = k
    ints[2] = k
    ints[3] = 0
    ints[4] = 0
    dtol[0] = tau * tau * big
    _dpstrf(ints[0:1].ctypes, ints[1:2].ctypes, Gm.ctypes, ints[2:3].ctypes, piv.ctypes, ints[3:4].ctypes,
            dtol.ctypes, work.ctypes, ints[4:5].ctypes)  # fmt: skip
    rank = ints[3]
    order = piv.astype(np.int64) - 1
    L11 = np.zeros((rank, rank))
    for i in range(rank):
        for j in range(i + 1):
            L11[i, j] = Gm[i, j]
    L21 = np.ascontiguousarray(Gm[rank:k, :rank])
    T = np.linalg.solve(np.ascontiguousarray(L11.T), np.ascontiguousarray(L21.T)).T if rank else np.zeros((k - rank, 0))
    return order, rank, np.ascontiguousarray(T)


@njit(cache=True)
def _rotate_rows(Ak, Bk, v, n, tau, G):
    """The rows of a block (its unknowns v … n − 1: its own rows and those carried into it)
    combined by an invertible M (a congruence: diag(I, M) … diag(I, Mᵀ) on Ak, M on Bk's
    columns; G's leading (n − v) square holds Mᵀ for the solves), returned with the number
    carried on, r. M's first rows are independent on the block's variables (J = Ak[v:n, :v]),
    then combinations that meet neither the variables nor the next block (eliminated here: no
    Schur complement to pass on), and last the r that meet only the next block's variables
    (carried there: at most its coupled rows). Both splits by ``_independent``."""
    m = n - v
    ints = np.empty(5, dtype=np.int32)
    dtol = np.empty(1)
    if v > 0:
        o1, rho, T1 = _independent(np.ascontiguousarray(Ak[v:n, :v]), tau, ints, dtol)
    else:
        o1, rho, T1 = np.arange(m), 0, np.zeros((m, 0))
    I1, D1 = o1[:rho], o1[rho:]
    M = np.zeros((m, m))
    for i in range(rho):
        M[i, I1[i]] = 1.0
    r = 0
    k = m - rho
    if k:
        Nm = np.zeros((k, m))  # the null rows: e_D − T1 e_I
        for j in range(k):
            Nm[j, D1[j]] = 1.0
            for i in range(rho):
                Nm[j, I1[i]] -= T1[j, i]
        Y = np.ascontiguousarray(Nm @ np.ascontiguousarray(Bk[:, v:n].T))  # (k, c): their coupling onward
        o2, r, T2 = _independent(Y, tau, ints, dtol)
        I2, D2 = o2[:r], o2[r:]
        for j in range(k - r):  # uncoupled: N_D2 − T2 N_I2
            M[rho + j] = Nm[D2[j]]
            for i in range(r):
                M[rho + j] -= T2[j, i] * Nm[I2[i]]
        for i in range(r):
            M[m - r + i] = Nm[I2[i]]
    G[:m, :m] = M.T
    rows = np.ascontiguousarray(Ak[v:n, :n])
    Ak[v:n, :n] = M @ rows
    cols = np.ascontiguousarray(Ak[:n, v:n])
    Ak[:n, v:n] = cols @ np.ascontiguousarray(M.T)
    Bc = np.ascontiguousarray(Bk[:, v:n])
    Bk[:, v:n] = Bc @ np.ascontiguousarray(M.T)
    return r


@njit(cache=True)
def _place_rows(row_block, nfree, r_ptr, e_block, e_pos, e_val, tau) -> None:
    """Each row moved, where its block's variables cannot pivot it (it depends there on the rows
    before it, by ``_independent`` on the block's Jacobian with the values e_val) and it has
    entries in the next block's variables, into the next block: blocks in elimination order,
    a moved row examined again there. Rows by r_ptr (CSR): entry e in block e_block[e] at
    variable e_pos[e]."""
    S = nfree.size
    ng = row_block.size
    ints = np.empty(5, dtype=np.int32)
    dtol = np.empty(1)
    # the rows of each block (a CSR of rows by block), and the ones moved into it
    count = np.zeros(S + 1, dtype=np.int64)
    for r in range(ng):
        if row_block[r] >= 0:
            count[row_block[r] + 1] += 1
    start = np.cumsum(count)
    members = np.empty(start[-1], dtype=np.int64)
    fill = start[:-1].copy()
    for r in range(ng):
        b = row_block[r]
        if b >= 0:
            members[fill[b]] = r
            fill[b] += 1
    moved_in = np.empty(0, dtype=np.int64)
    for k in range(S - 1):
        rows = np.concatenate((members[start[k] : start[k + 1]], moved_in))
        moved_in = np.empty(0, dtype=np.int64)
        m, v = rows.size, nfree[k]
        if m == 0:
            continue
        J = np.zeros((m, max(v, 1)))
        for i in range(m):
            r = rows[i]
            for e in range(r_ptr[r], r_ptr[r + 1]):
                if e_block[e] == k:
                    J[i, e_pos[e]] += e_val[e]
        order, rank, _ = _independent(J, tau, ints, dtol)
        out = np.empty(m - rank, dtype=np.int64)
        n_out = 0
        for i in range(rank, m):
            r = rows[order[i]]
            onward = False
            for e in range(r_ptr[r], r_ptr[r + 1]):
                if e_block[e] == k + 1:
                    onward = True
            if onward:
                row_block[r] = k + 1
                out[n_out] = r
                n_out += 1
        moved_in = out[:n_out].copy()


@njit(cache=True)
def factor(A, B, idx, sizes, nvars, ipiv, E, Wt, G, carried, zero_tol, tau):
    """Factorize K in place: A (N, s, s) becomes the D_k's factors, ipiv (N, s) their pivots,
    Wt (N − 1, 2c, s) the rows of D_k⁻¹ [B_kᵀ, the carried rows' coupling]. B (N − 1, c, s):
    row i of B_k is block k + 1's row idx[k, i] (−1: an unused row, all zero). Block k is its
    leading sizes[k] rows and columns, of which the first nvars[k] are variables and the rest
    rows (constraints); with rows, a block's rows are first turned (``_rotate_rows``, G[k]) and
    those that meet no variable of the block but the next block's are carried into it —
    carried[k] of them, appended after its sizes[k + 1] — with their Schur complement: the
    generalized Riccati recursion's pushing of a stage's surplus constraints back to the
    previous stage (FATROP's, Vanroye et al. 2023). Without it the block's pivot there is the
    rows' regularization (−δ_c, 1e-12) and its inverse (1e12) enters the previous block's Schur
    complement, whose rounding miscounted the inertia (luxo-jump, Hermite–Simpson: up to 3
    eigenvalues at its own optimum on 40 steps, 30 from a neighbour's on 200). Returns (info,
    inertia (pos, neg, zero)); info ≠ 0 is LAPACK's for the first block that failed: < 0 an illegal argument, > 0 a zero
    pivot (the factorization stops there, the inertia so far has a zero: K is singular)."""
    N, s = A.shape[0], A.shape[1]
    c = B.shape[1]
    work = np.empty(64 * s)
    ints = np.empty(7, dtype=np.int32)
    one = np.ones(1)
    inertia = np.zeros(3, dtype=np.int64)
    carried[:] = 0
    for k in range(N):
        n = sizes[k] + (carried[k - 1] if k > 0 else 0)
        v = nvars[k]
        r = 0
        if k < N - 1 and v < n:
            r = _rotate_rows(A[k], B[k], v, n, tau, G[k])
        carried[k] = r
        nE = n - r
        info = _factor_block(A[k], nE, ipiv[k], work, ints)
        if info < 0:
            return info, inertia
        _count(A[k], nE, ipiv[k], zero_tol, inertia)
        if info > 0:  # an exactly singular D_k: nothing to eliminate with (the caller regularizes)
            inertia[2] = max(inertia[2], 1)
            return info, inertia
        _convert(A[k], nE, ipiv[k], E[k], ints)
        if k == N - 1:
            break
        Wk = Wt[k]
        Wk[:c, :nE] = B[k][:, :nE]
        Wk[c : c + r, :nE] = A[k][nE:n, :nE]
        _solve_block(A[k], nE, ipiv[k], E[k], Wk[: c + r], ints, one)
        BE = np.ascontiguousarray(B[k][:, :nE])
        S = BE @ np.ascontiguousarray(Wk[:c, :nE]).T  # (c, c): B_k D_k⁻¹ B_kᵀ on the coupled rows of block k + 1
        nxt = A[k + 1]
        n1 = sizes[k + 1]
        for i in range(c):
            ii = idx[k, i]
            if ii < 0:
                continue
            for j in range(c):
                jj = idx[k, j]
                if jj >= 0:
                    nxt[ii, jj] -= S[i, j]
        if r:
            nxt[n1 : n1 + r, :] = 0.0  # (the carried rows' place: what a previous factorization left there)
            nxt[:, n1 : n1 + r] = 0.0
            XR = np.ascontiguousarray(Wk[c : c + r, :nE])  # (D_EE⁻¹ D_ER)ᵀ
            SR = np.ascontiguousarray(A[k][nE:n, nE:n]) - np.ascontiguousarray(A[k][nE:n, :nE]) @ XR.T
            CR = np.ascontiguousarray(B[k][:, nE:n]) - BE @ XR.T  # (c, r): onto block k + 1's coupled rows
            nxt[n1 : n1 + r, n1 : n1 + r] = SR
            for i in range(c):
                ii = idx[k, i]
                if ii >= 0:
                    nxt[ii, n1 : n1 + r] = CR[i]
                    nxt[n1 : n1 + r, ii] = CR[i]
    return 0, inertia


@njit(cache=True)
def equilibrate(na, nb, vals, dn, dvals, d, passes, tol):
    """Ruiz's symmetric equilibration (Ruiz 2001) of a matrix given by its upper triangle's
    entries (vals between nodes na, nb) and diagonal terms (dvals on nodes dn, summed in
    magnitude): d such that every row of D K D has its largest entry within ``tol`` of 1, after
    at most ``passes`` sweeps (each scaling every row and column by 1/√ its largest entry).
    On the entries rather than the dense blocks: a sweep costs the nonzeros, not N s². A
    congruence: D K D has K's inertia, and K x = r is x = D (D K D)⁻¹ D r. Returns the sweeps."""
    d[:] = 1.0
    r = np.zeros(d.size)
    for sweep in range(passes):
        r[:] = 0.0
        for e in range(vals.size):
            v = abs(vals[e]) * d[na[e]] * d[nb[e]]
            if v > r[na[e]]:
                r[na[e]] = v
            if v > r[nb[e]]:
                r[nb[e]] = v
        for e in range(dvals.size):
            v = abs(dvals[e]) * d[dn[e]] * d[dn[e]]
            if v > r[dn[e]]:
                r[dn[e]] = v
        worst = 0.0
        for i in range(d.size):
            if r[i] > 0.0:  # an empty row (a padding node, or singular anyway): left alone
                worst = max(worst, abs(1.0 - r[i]))
                d[i] /= np.sqrt(r[i])
        if worst <= tol:
            return sweep
    return passes


@njit(cache=True)
def solve_many(A, B, idx, sizes, nvars, ipiv, E, Wt, G, carried, R):
    """K X = R for m right-hand sides, K factorized by ``factor``: R (m, N, s) is overwritten by
    X (one dtrsm and one gemm a block for all of them: a border's T⁻¹ E). The carried rows'
    places (after sizes[k]) are work space, zero on return."""
    m, N = R.shape[0], A.shape[0]
    c = B.shape[1]
    ints = np.empty(7, dtype=np.int32)
    one = np.ones(1)
    x = np.zeros((m, c))
    for k in range(N):  # forward: the rows turned, v_E = D_EE⁻¹ u_E, then passed on
        r0 = carried[k - 1] if k > 0 else 0
        n = sizes[k] + r0
        v = nvars[k]
        r = carried[k]
        nE = n - r
        if k < N - 1 and v < n:
            Gk = np.ascontiguousarray(G[k][: n - v, : n - v])
            for j in range(m):
                R[j, k, v:n] = np.ascontiguousarray(R[j, k, v:n]) @ Gk
        V = np.ascontiguousarray(R[:, k, :])
        _solve_block(A[k], nE, ipiv[k], E[k], V, ints, one)
        R[:, k, :nE] = V[:, :nE]
        if k < N - 1:
            vE = np.ascontiguousarray(V[:, :nE])
            bv = vE @ np.ascontiguousarray(B[k][:, :nE]).T  # (m, c)
            for i in range(c):
                ii = idx[k, i]
                if ii >= 0:
                    for j in range(m):
                        R[j, k + 1, ii] -= bv[j, i]
            if r:
                n1 = sizes[k + 1]
                R[:, k + 1, n1 : n1 + r] = R[:, k, nE:n] - vE @ np.ascontiguousarray(A[k][nE:n, :nE]).T
    for k in range(N - 2, -1, -1):  # backward: x_E = v_E − D_EE⁻¹ (B_Eᵀ x_{k+1} + D_ER x_R)
        r0 = carried[k - 1] if k > 0 else 0
        n = sizes[k] + r0
        v = nvars[k]
        r = carried[k]
        nE = n - r
        n1 = sizes[k + 1]
        for i in range(c):
            ii = idx[k, i]
            for j in range(m):
                x[j, i] = R[j, k + 1, ii] if ii >= 0 else 0.0
        upd = x @ np.ascontiguousarray(Wt[k][:c, :nE])  # (m, nE)
        if r:
            xR = np.ascontiguousarray(R[:, k + 1, n1 : n1 + r])
            upd += xR @ np.ascontiguousarray(Wt[k][c : c + r, :nE])
            R[:, k, nE:n] = xR
        R[:, k, :nE] -= upd
        if v < n:
            GkT = np.ascontiguousarray(G[k][: n - v, : n - v].T)
            for j in range(m):
                R[j, k, v:n] = np.ascontiguousarray(R[j, k, v:n]) @ GkT
    for k in range(N):
        R[:, k, sizes[k] :] = 0.0


@njit(cache=True)
def _scatter(A, B, sizes, vals, a_src, a_dst, b_src, b_dst, diag, diag_at):
    """The blocks' values from a matrix's entries: each block's used part and B zeroed, then
    vals[a_src] added at a_dst of A (flat), vals[b_src] at b_dst of B, diag at diag_at of A (in
    place: a new array per iteration, as np.bincount makes, costs more than the factorization's
    blocks are worth filling — 25 MB on luxo-jump's Hermite–Simpson 200 steps)."""
    for k in range(A.shape[0]):
        n = sizes[k]
        A[k, :n, :n] = 0.0
    B[:] = 0.0
    Af = A.reshape(-1)
    Bf = B.reshape(-1)
    for e in range(a_dst.size):
        Af[a_dst[e]] += vals[a_src[e]]
    for e in range(b_dst.size):
        Bf[b_dst[e]] += vals[b_src[e]]
    for e in range(diag_at.size):
        Af[diag_at[e]] += diag[e]


def one_blas_thread():
    """A context in which OpenBLAS runs on one thread (threadpoolctl), for the factorizations and
    solves: their blocks are small, and OpenBLAS's threads spin while another thread or process
    holds the other core (measured on luxo-no-tilt, HS 200, beside a second solve: factorizations
    of one pattern from 28 ms to 6.5 s with OpenBLAS's two threads, 28–65 ms with one)."""
    return threadpool_limits(limits=1, user_api="blas")


class BlockTridiagonal:
    """A block-tridiagonal symmetric matrix (blocks of at most ``s`` rows, ``c`` coupled rows
    each), its factorization and solves. Fill ``A``, ``B``, ``idx`` and ``sizes`` (block k is the
    leading sizes[k] rows and columns of A[k]; the rest, padding, is not part of the matrix)."""

    def __init__(self, N: int, s: int, c: int, nvars: np.ndarray | None = None):
        self.N, self.s, self.c = N, s, c
        self.A = np.zeros((N, s, s))
        self.B = np.zeros((max(N - 1, 0), c, s))
        self.idx = np.full((max(N - 1, 0), c), -1, dtype=np.int64)
        self.ipiv = np.zeros((N, s), dtype=np.int32)
        self.E = np.zeros((N, s))  # the 2 × 2 pivots' off-diagonals (dsyconv)
        self.Wt = np.zeros((max(N - 1, 0), 2 * c, s))
        self.d = np.ones((N, s))  # the blocks hold D K D, D = diag(d)
        self.sizes = np.full(N, s, dtype=np.int64)
        # each block's variables (its first nvars[k] unknowns; the rest are rows, see ``factor``);
        # None: all of them variables (nothing is carried: the blocks need no room for it)
        self.nvars = None if nvars is None else np.asarray(nvars, dtype=np.int64)
        self.G = np.zeros((N, s, s) if nvars is not None else (N, 1, 1))  # the rows' turns
        self.carried = np.zeros(N, dtype=np.int64)
        self._nvars = self.sizes  # the last factorization's

    def factorize(self, zero_tol: float = 0.0, generalized: bool = True) -> tuple[int, int, int]:
        """(positive, negative, zero) eigenvalues of the matrix; the blocks are overwritten by
        the factors. ``generalized`` (with ``nvars``): a block's rows that its variables cannot
        pivot are carried to the next block (``factor``); otherwise every block is factorized
        whole, the plain recursion. The blocks hold D K D where ``d`` is not 1 (a scaling
        chosen by whoever filled them); ``solve`` solves with K. Raises ValueError on an illegal
        LAPACK argument."""
        nvars = self.nvars if generalized and self.nvars is not None else self.sizes
        self._nvars = nvars
        info, inertia = factor(self.A, self.B, self.idx, self.sizes, nvars, self.ipiv, self.E, self.Wt, self.G,
                               self.carried, zero_tol, ROW_RANK_TOL)  # fmt: skip
        if info < 0:
            raise ValueError(f"dsytrf: argument {-info} is illegal")
        return int(inertia[0]), int(inertia[1]), int(inertia[2])

    def solve_many(self, R: np.ndarray) -> None:
        """R (m, N, s) overwritten by K⁻¹ R (in the blocks' scaled unknowns: no ``d``)."""
        solve_many(self.A, self.B, self.idx, self.sizes, self._nvars, self.ipiv, self.E, self.Wt, self.G, self.carried,
                   R)  # fmt: skip

    def solve(self, r: np.ndarray) -> np.ndarray:
        """x with K x = r, r (N, s) (padding rows zero), after ``factorize``."""
        x = np.array(r, dtype=float, copy=True).reshape(1, self.N, self.s) * self.d
        self.solve_many(x)
        return x[0] * self.d

    def dense(self) -> np.ndarray:
        """The whole matrix without its padding (before factorizing), for tests."""
        at = np.concatenate([[0], np.cumsum(self.sizes)])
        K = np.zeros((at[-1], at[-1]))
        for k in range(self.N):
            n = self.sizes[k]
            K[at[k] : at[k] + n, at[k] : at[k] + n] = self.A[k, :n, :n]
        for k in range(self.N - 1):
            n = self.sizes[k]
            for i in range(self.c):
                ii = self.idx[k, i]
                if ii >= 0:
                    K[at[k + 1] + ii, at[k] : at[k] + n] += self.B[k, i, :n]
                    K[at[k] : at[k] + n, at[k + 1] + ii] += self.B[k, i, :n]
        return K


class StageKKT:
    """The KKT matrix [H + D_x, Jᵀ; J, −D_c] of a stage NLP as a BlockTridiagonal: each block
    holds one stage's free variables (``free``: a mask of the decision vector; fixed ones leave
    the system) and then the rows placed there. A row of stage k that reaches stage k + 1's free
    variables (a chain link, a collocation equation) goes with them, and the blocks are
    eliminated from the last stage back: a Riccati recursion's order, where the
    dynamics' multiplier is eliminated with the x_k+1 it defines and the Schur complement lands
    on (x_k, u_k) as the cost-to-go's Hessian. Built once per NLP (the index arithmetic);
    ``fill`` places the values of an iteration, ``factorize`` and ``solve`` work on them.

    Rows that tie stages far apart (a periodic gait's end to its start) are the matrix's border:

        K = [ T   E ]     T: the block-tridiagonal rest, E: the border rows' Jacobian (its
            [ Eᵀ  C ]        transpose), C = −D_c on them

    factorized as T, then the border's Schur complement S = C − Eᵀ T⁻¹ E (dense, m_b × m_b), and
    inertia(K) = inertia(T) + inertia(S) (Haynsworth). A border of m_b rows costs m_b solves
    with T per factorization; lifting the start state into every stage instead (the textbook
    way to make periodicity stage-local) would grow every block by the state and its link rows
    (biped5-walk: 2 × 14 on blocks of ~60, the blocks' factorization ×2.5), for the same answer.
    The border's Hessian must stay within stages (its rows linear in one of the two ends, as
    the periodic map is in the start state): construction raises ValueError otherwise
    (``StageIP.accepts`` refuses such a task by its rows' names first)."""

    def __init__(self, nlp, free: np.ndarray, hess_rc: tuple, jac_rc: tuple, generalized: bool = False):
        nz, nw = nlp.nz, nlp.nw
        free = np.asarray(free, dtype=bool)
        self.nlp, self.free = nlp, free
        self.n_free = int(free.sum())
        self.generalized = generalized
        S = nlp.S
        stage = np.arange(nw) // nz
        hr, hc = (np.asarray(a, dtype=np.int64) for a in hess_rc)
        jr, jc = (np.asarray(a, dtype=np.int64) for a in jac_rc)
        hk = free[hr] & free[hc]
        jk = free[jc]
        self.h_keep, self.j_keep = hk, jk
        hr, hc, jr, jc = hr[hk], hc[hk], jr[jk], jc[jk]
        row_stage = nlp.row_stage().copy()
        far = np.zeros(nlp.ng, dtype=bool)
        if jr.size:  # a row that reaches the next stage's variables goes with them
            reach = np.zeros(nlp.ng, dtype=np.int64)
            np.maximum.at(reach, jr, stage[jc])
            first = np.full(nlp.ng, S, dtype=np.int64)
            np.minimum.at(first, jr, stage[jc])
            far = (reach - np.minimum(first, reach)) > 1  # the border: rows across stages far apart
            row_stage = np.where(reach > row_stage, row_stage + 1, row_stage)
        self.border = np.flatnonzero(far)
        mb = self.border.size
        row_stage[far] = 0  # (not placed: counted nowhere below)
        # and the blocks are eliminated from the last stage back: block index (S − 1) − stage
        var_stage, row_block = (S - 1) - stage, (S - 1) - row_stage
        nfree = np.bincount(var_stage[free], minlength=S)
        # local positions: a free variable's place in its block, a row's after its block's variables
        var_pos = np.full(nw, -1, dtype=np.int64)
        order = np.flatnonzero(free)
        order = order[np.argsort(var_stage[order], kind="stable")]
        var_pos[order] = np.arange(order.size) - np.concatenate([[0], np.cumsum(nfree)[:-1]])[var_stage[order]]
        if jr.size:
            self._place(row_block, far, nfree, var_stage, var_pos, jr, jc)
        nrows = np.bincount(row_block[~far], minlength=S)
        rank = np.zeros(nlp.ng, dtype=np.int64)
        inner = np.flatnonzero(~far)
        by_block = inner[np.argsort(row_block[inner], kind="stable")]
        rank[by_block] = np.arange(inner.size) - np.concatenate([[0], np.cumsum(nrows)[:-1]])[row_block[by_block]]
        row_pos = rank + nfree[row_block]
        self.sizes = nfree + nrows
        s = int(self.sizes.max())
        # the border's Jacobian entries leave the blocks: (value index, border row, variable node)
        jfar = far[jr]
        self._e_src = hr.size + np.flatnonzero(jfar)
        e_row = np.searchsorted(self.border, jr[jfar])
        e_blk, e_pos = var_stage[jc[jfar]], var_pos[jc[jfar]]
        jr, jc = jr[~jfar], jc[~jfar]
        j_inner = hr.size + np.flatnonzero(~jfar)
        # every entry of the upper triangle as a pair of nodes (block, position): the Hessian's
        # (variable, variable), the Jacobian's (row, variable)
        lo, hi = np.minimum(hr, hc), np.maximum(hr, hc)
        nb_a = np.concatenate([var_stage[lo], row_block[jr]])
        np_a = np.concatenate([var_pos[lo], row_pos[jr]])
        nb_b = np.concatenate([var_stage[hi], var_stage[jc]])
        np_b = np.concatenate([var_pos[hi], var_pos[jc]])
        # the blocks' entries: position in the values [Hessian kept, Jacobian kept]
        src = np.concatenate([np.arange(hr.size), j_inner])
        if np.any(np.abs(nb_a - nb_b) > 1):
            raise ValueError(
                "the Lagrangian's Hessian couples stages that are not neighbours: not block tridiagonal with a border"
            )
        cross = nb_a != nb_b
        # of a crossing entry, the node in the later block (a row of B) and the one in the earlier (a column)
        up = nb_b > nb_a
        kb = np.where(up, nb_b, nb_a)[cross]  # block k + 1
        kp = np.where(up, np_b, np_a)[cross]
        cp = np.where(up, np_a, np_b)[cross]
        # each block's coupled nodes, sorted, and their rank among them (vectorized: a loop over
        # 100 000 stages took seconds)
        key = np.unique(kb * s + kp)
        kst, pos = key // s, key % s
        first = np.searchsorted(kst, kst, side="left")
        crank = np.arange(key.size) - first
        c = int(crank.max()) + 1 if key.size else 1
        # room after each block for the rows the next one carries into it (at most c: ``factor``)
        s += c if generalized else 0
        self.bt = BlockTridiagonal(S, s, c, nvars=nfree if generalized else None)
        self.bt.sizes[:] = self.sizes
        slot = np.full((S, s), -1, dtype=np.int64)  # slot[k + 1, local] = its row in B_k
        self.bt.idx[kst - 1, crank] = pos
        slot[kst, pos] = crank
        # destinations in A.ravel() (both triangles) and B.ravel() of every entry; the values are
        # [Hessian kept, Jacobian kept] in this order
        same = ~cross
        kk, i, j = nb_a[same], np_a[same], np_b[same]
        a_up = (kk * s + i) * s + j
        a_low = (kk * s + j) * s + i
        off = i != j
        self._a_src = src[np.concatenate([np.flatnonzero(same), np.flatnonzero(same)[off]])]
        self._a_dst = np.concatenate([a_up, a_low[off]])
        self._b_src = src[np.flatnonzero(cross)]
        self._b_dst = ((kb - 1) * c + slot[kb, kp]) * s + cp
        fv = np.flatnonzero(free)
        # nodes: block × s + position, then the border's rows (N s + their rank)
        Ns = S * s
        row_node = np.where(far, Ns + np.cumsum(far) - 1, row_block * s + row_pos)
        self.x_at = (var_stage[fv] * s + var_pos[fv], row_node)
        self._diag_at = np.concatenate([self.x_at[0] * s + var_pos[fv], (row_block * s + row_pos) * s + row_pos])
        self._diag_in = np.concatenate([np.ones(fv.size, dtype=bool), ~far])  # diagonal terms inside the blocks
        self._diag_at = self._diag_at[self._diag_in]
        # every value's two nodes and the diagonals' nodes, for ``equilibrate``
        self._na = np.empty(hr.size + jfar.size, dtype=np.int64)
        self._nb = np.empty_like(self._na)
        self._na[src], self._nb[src] = nb_a * s + np_a, nb_b * s + np_b
        self._na[self._e_src], self._nb[self._e_src] = Ns + e_row, e_blk * s + e_pos
        self._dn = np.concatenate(self.x_at)
        self.d = np.ones(Ns + mb)  # the scaling of every node; the blocks' part is bt.d
        self.bt.d = self.d[:Ns].reshape(S, s)
        self._e_dst = e_row * Ns + e_blk * s + e_pos
        self.E = np.zeros((mb, S, s))  # the border's columns, each in the blocks' layout
        self._c_diag = np.zeros(mb)
        self.S_inv = np.zeros((mb, mb))
        self.X = np.zeros((mb, S, s))  # T⁻¹ E

    @staticmethod
    def _place(row_block, far, nfree, var_stage, var_pos, jr, jc) -> None:
        """Rows that their block's variables cannot pivot moved into the next block (in place on
        row_block; ``_place_rows``), judged on the Jacobian's pattern with random values (its
        generic rank). Hermite–Simpson's blocks have more rows than variables (luxo-jump: 37
        rows on 24 variables), and a row left where it cannot be pivoted has the pivot −δ_c,
        whose inverse enters the previous block's Schur complement: luxo-jump's plain
        recursion miscounted the inertia by up to 3 eigenvalues at its own optimum on 40
        steps, by 30 from a neighbour's on 200. The row moved is pivoted by the stage before,
        the one its other end is in."""
        keep = ~far[jr]
        r, c = jr[keep], jc[keep]
        o = np.argsort(r, kind="stable")
        r, c = r[o], c[o]
        r_ptr = np.concatenate([[0], np.cumsum(np.bincount(r, minlength=row_block.size))])
        rb = np.where(far, -1, row_block)
        vals = np.random.default_rng(0).standard_normal(r.size)
        _place_rows(rb, nfree, r_ptr, var_stage[c], var_pos[c], vals, ROW_RANK_TOL)
        row_block[~far] = rb[~far]

    def fill(self, h_vals, j_vals, d_x, d_c, equilibrate_passes: int = EQUILIBRATE_PASSES) -> None:
        """The matrix's values: Hessian entries and Jacobian entries in the orders given at
        construction, the diagonal d_x (on the free variables) and d_c (on the rows, subtracted);
        equilibrated (``equilibrate``, 0 passes: as they are)."""
        vals = np.concatenate([np.asarray(h_vals, float)[self.h_keep], np.asarray(j_vals, float)[self.j_keep]])
        dx = np.asarray(d_x, float)[self.free]
        dc = -np.asarray(d_c, float)
        d = self.d
        if equilibrate_passes:
            equilibrate(self._na, self._nb, vals, self._dn, np.concatenate([dx, dc]), d, equilibrate_passes,
                        EQUILIBRATE_TOL)  # fmt: skip
            vals = vals * d[self._na] * d[self._nb]
        else:
            d[:] = 1.0
        self._scaled = vals
        self._scatter(d_x, d_c)

    def refill(self, d_x, d_c) -> None:
        """The matrix of the last ``fill`` with other diagonals d_x and d_c, the entries and
        their scaling kept (an inertia correction's next trial: the equilibration and the
        entries' gathering were 40 % of such a trial on luxo-jump)."""
        self._scatter(d_x, d_c)

    def _scatter(self, d_x, d_c) -> None:
        bt = self.bt
        self._diagonals = (d_x, d_c)
        diag = np.concatenate([np.asarray(d_x, float)[self.free], -np.asarray(d_c, float)]) * self.d[self._dn] ** 2
        _scatter(bt.A, bt.B, bt.sizes, self._scaled, self._a_src, self._a_dst, self._b_src, self._b_dst,
                 diag[self._diag_in], self._diag_at)  # fmt: skip
        if self.border.size:
            E = self.E.reshape(-1)
            E[:] = 0.0
            E[self._e_dst] = self._scaled[self._e_src]
            self._c_diag = diag[~self._diag_in]

    def factorize(self) -> tuple[int, int, int]:
        """(positive, negative, zero) eigenvalues of the filled matrix, factorized (the blocks, and
        the border's Schur complement; see the class). Built ``generalized``: when the plain
        recursion's count is not a minimum's (n positive, m negative), the matrix is filled
        again and factorized by the generalized one (``factor``), whose count is right where the
        plain one's rounding is not. Only then: where it carries rows it costs about twice as
        much (luxo-jump, fd 200 steps, a start's matrix: 25 ms against 11), and an interior
        point's inertia corrections meet many matrices whose count is rightly not a minimum's
        (stage-ip runs the plain one)."""
        inertia = self._factorize(False)
        if self.generalized and inertia != (self.n_free, self.nlp.ng, 0):
            self._scatter(*self._diagonals)
            inertia = self._factorize(True)
        return inertia

    def _factorize(self, generalized: bool) -> tuple[int, int, int]:
        inertia = self.bt.factorize(generalized=generalized)
        mb = self.border.size
        if not mb or inertia[2]:
            return inertia
        bt = self.bt
        X = self.X
        X[:] = self.E
        bt.solve_many(X)
        Sc = np.diag(self._c_diag) - self.E.reshape(mb, -1) @ X.reshape(mb, -1).T
        ev, V = np.linalg.eigh(0.5 * (Sc + Sc.T))
        zero = np.abs(ev) <= mb * np.finfo(float).eps * np.abs(ev).max(initial=0.0)
        pos, neg = int(((ev > 0) & ~zero).sum()), int(((ev < 0) & ~zero).sum())
        if not zero.any():
            self.S_inv = (V / ev) @ V.T
        return inertia[0] + pos, inertia[1] + neg, int(zero.sum())

    def solve(self, r: np.ndarray) -> np.ndarray:
        """x with K x = r (both as ``rhs`` lays them out), after ``factorize``."""
        bt = self.bt
        Ns = bt.N * bt.s
        r = np.asarray(r, dtype=float).reshape(-1) * self.d
        y = r[:Ns].reshape(1, bt.N, bt.s).copy()
        bt.solve_many(y)
        y = y[0]
        mb = self.border.size
        if not mb:
            return y.reshape(-1) * self.d
        yf = y.reshape(-1)
        x_c = self.S_inv @ (r[Ns:] - self.E.reshape(mb, -1) @ yf)
        x = np.concatenate([yf - self.X.reshape(mb, -1).T @ x_c, x_c])
        return x * self.d

    def dense(self) -> np.ndarray:
        """The whole matrix in the nodes' order without the blocks' padding (before
        factorizing), for tests."""
        bt = self.bt
        T = bt.dense()
        mb = self.border.size
        if not mb:
            return T
        used = np.concatenate([k * bt.s + np.arange(bt.sizes[k]) for k in range(bt.N)])
        E = self.E.reshape(mb, -1)[:, used]
        return np.block([[T, E.T], [E, np.diag(self._c_diag)]])

    def rhs(self, r_x: np.ndarray, r_c: np.ndarray) -> np.ndarray:
        """The right-hand side in the nodes' layout (N s + border,) from a variables' part (nw,)
        and a rows' part (ng,)."""
        out = np.zeros(self.d.size)
        out[self.x_at[0]] = np.asarray(r_x, float)[self.free]
        out[self.x_at[1]] = r_c
        return out

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Δw (nw,), Δλ (ng,)) from a solution (``rhs``'s layout); fixed variables' steps are zero."""
        flat = x.reshape(-1)
        dw = np.zeros(self.nlp.nw)
        dw[self.free] = flat[self.x_at[0]]
        return dw, flat[self.x_at[1]]
