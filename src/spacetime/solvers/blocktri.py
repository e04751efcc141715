"""The Newton step of a stage NLP as a block-tridiagonal factorization (issue 18's first part).

A stage NLP's rows of stage k involve only z_k and z_{k+1} (``nlp.stage_nlp``), so its KKT
matrix, ordered stage by stage — block k holds stage k's free variables, then stage k's rows —
is block tridiagonal:

    [ A_0  B̂_0ᵀ             ]
    [ B̂_0  A_1   B̂_1ᵀ       ]      A_k: that stage's Hessian, Jacobian and diagonal terms
    [      B̂_1   A_2   ⋱    ]      B̂_k: block k+1's rows × block k's columns (the Hessian between
    [             ⋱    ⋱    ]           the two stages' variables, and stage k's rows on z_{k+1})

and K = L D Lᵀ with D_0 = A_0, D_{k+1} = A_{k+1} − B̂_k D_k⁻¹ B̂_kᵀ (each D_k factorized by
LAPACK's Bunch–Kaufman ``dsytrf``). By Sylvester's law of inertia the inertia of K is the sum of
the D_k's, which an interior point needs (n positive and m negative eigenvalues, or it
regularizes). Only a few of block k+1's variables meet block k (the chain's state: for fd,
c_{k+1} and v_{k+1}), so B̂_k is kept as its nonzero rows B_k (c × s) with their places
``idx``; the Schur update then costs c² s, the factorization of each block s³/3.

Compiled with numba; LAPACK is SciPy's (``scipy.linalg.cython_lapack``), bound by address so the
compiled functions are cached on disk (``cache=True``: a second process loads them, measured
0.7 s to 0.2 s for the first call). Measured on this machine: ``dsytrf`` of a 60 × 60 block, 30 µs.
"""

from __future__ import annotations

import llvmlite.binding as _llvm
import numpy as np
from numba import njit, types
from numba.extending import get_cython_function_address


def _lapack(name: str, nargs: int):
    symbol = "spacetime_" + name
    _llvm.add_symbol(symbol, get_cython_function_address("scipy.linalg.cython_lapack", name))
    return types.ExternalFunction(symbol, types.void(*([types.voidptr] * nargs)))


_dsytrf = _lapack("dsytrf", 8)  # uplo, n, a, lda, ipiv, work, lwork, info
_dsytrs = _lapack("dsytrs", 9)  # uplo, n, nrhs, a, lda, ipiv, b, ldb, info

_L = 76  # "L": LAPACK's lower triangle, column-major — our C-order blocks' upper one (they are symmetric)


@njit(cache=True)
def _factor_block(a, ipiv, work, ints):
    """Bunch–Kaufman of the symmetric (s, s) block a, in place; LAPACK's info (0: fine)."""
    ints[0] = _L
    ints[1] = a.shape[0]
    ints[2] = work.size
    ints[3] = 0
    _dsytrf(ints[0:1].ctypes, ints[1:2].ctypes, a.ctypes, ints[1:2].ctypes, ipiv.ctypes, work.ctypes,
            ints[2:3].ctypes, ints[3:4].ctypes)  # fmt: skip
    return ints[3]


@njit(cache=True)
def _solve_block(a, ipiv, rhs, ints):
    """rhs (r, s), each row a right-hand side, overwritten by D⁻¹ rhs (a from _factor_block)."""
    ints[0] = _L
    ints[1] = a.shape[0]
    ints[2] = rhs.shape[0]
    ints[3] = 0
    _dsytrs(ints[0:1].ctypes, ints[1:2].ctypes, ints[2:3].ctypes, a.ctypes, ints[1:2].ctypes, ipiv.ctypes,
            rhs.ctypes, ints[1:2].ctypes, ints[3:4].ctypes)  # fmt: skip
    return ints[3]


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
def _count(a, ipiv, zero_tol, out):
    """Add the inertia of a factorized block's D (its 1 × 1 and 2 × 2 pivots) to out (pos, neg, zero)."""
    s = a.shape[0]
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
def factor(A, B, idx, ipiv, Wt, zero_tol):
    """Factorize K in place: A (N, s, s) becomes the D_k's factors, ipiv (N, s) their pivots,
    Wt (N − 1, c, s) the rows of D_k⁻¹ B_kᵀ. B (N − 1, c, s): row i of B_k is block k + 1's row
    idx[k, i] (−1: an unused row, all zero). Returns (info, inertia (pos, neg, zero)); info ≠ 0
    is LAPACK's for the first block that failed."""
    N, s = A.shape[0], A.shape[1]
    c = B.shape[1]
    work = np.empty(64 * s)
    ints = np.empty(4, dtype=np.int32)
    inertia = np.zeros(3, dtype=np.int64)
    for k in range(N):
        info = _factor_block(A[k], ipiv[k], work, ints)
        if info < 0:
            return info, inertia
        _count(A[k], ipiv[k], zero_tol, inertia)
        if k == N - 1:
            break
        Wk = Wt[k]
        Wk[:, :] = B[k]
        _solve_block(A[k], ipiv[k], Wk, ints)
        S = B[k] @ Wk.T  # (c, c): B_k D_k⁻¹ B_kᵀ on the coupled rows of block k + 1
        nxt = A[k + 1]
        for i in range(c):
            ii = idx[k, i]
            if ii < 0:
                continue
            for j in range(c):
                jj = idx[k, j]
                if jj >= 0:
                    nxt[ii, jj] -= S[i, j]
    return 0, inertia


@njit(cache=True)
def solve(A, B, idx, ipiv, Wt, r):
    """K x = r with K factorized by ``factor``; r (N, s) is overwritten by x."""
    N = A.shape[0]
    c = B.shape[1]
    ints = np.empty(4, dtype=np.int32)
    v = np.empty((1, A.shape[1]))
    for k in range(N):  # forward: u_{k+1} = r_{k+1} − B̂_k D_k⁻¹ u_k; r_k becomes v_k = D_k⁻¹ u_k
        v[0, :] = r[k]
        _solve_block(A[k], ipiv[k], v, ints)
        r[k, :] = v[0]
        if k < N - 1:
            for i in range(c):
                ii = idx[k, i]
                if ii >= 0:
                    r[k + 1, ii] -= np.dot(B[k, i], v[0])
    for k in range(N - 2, -1, -1):  # backward: x_k = v_k − D_k⁻¹ B̂_kᵀ x_{k+1}
        for i in range(c):
            ii = idx[k, i]
            if ii >= 0:
                r[k, :] -= Wt[k, i] * r[k + 1, ii]


class BlockTridiagonal:
    """A block-tridiagonal symmetric matrix (blocks of size ``s``, ``c`` coupled rows each), its
    factorization and solves. Fill ``A``, ``B`` and ``idx`` (unused entries of a block: 1 on the
    diagonal and ``pad`` counts them, so the inertia reported is the matrix's own)."""

    def __init__(self, N: int, s: int, c: int):
        self.N, self.s, self.c = N, s, c
        self.A = np.zeros((N, s, s))
        self.B = np.zeros((max(N - 1, 0), c, s))
        self.idx = np.full((max(N - 1, 0), c), -1, dtype=np.int64)
        self.ipiv = np.zeros((N, s), dtype=np.int32)
        self.Wt = np.zeros((max(N - 1, 0), c, s))
        self.pad = 0

    def factorize(self, zero_tol: float = 0.0) -> tuple[int, int, int]:
        """(positive, negative, zero) eigenvalues of the matrix (its padding removed); the blocks
        are overwritten by the factors. Raises ValueError on an illegal LAPACK argument."""
        info, inertia = factor(self.A, self.B, self.idx, self.ipiv, self.Wt, zero_tol)
        if info < 0:
            raise ValueError(f"dsytrf: argument {-info} is illegal")
        return int(inertia[0]) - self.pad, int(inertia[1]), int(inertia[2])

    def solve(self, r: np.ndarray) -> np.ndarray:
        """x with K x = r, r (N, s) (padding rows zero), after ``factorize``."""
        x = np.array(r, dtype=float, copy=True)
        solve(self.A, self.B, self.idx, self.ipiv, self.Wt, x)
        return x

    def dense(self) -> np.ndarray:
        """The whole matrix (before factorizing), for tests."""
        N, s = self.N, self.s
        K = np.zeros((N * s, N * s))
        for k in range(N):
            K[k * s : (k + 1) * s, k * s : (k + 1) * s] = self.A[k]
        for k in range(N - 1):
            for i in range(self.c):
                ii = self.idx[k, i]
                if ii >= 0:
                    K[(k + 1) * s + ii, k * s : (k + 1) * s] += self.B[k, i]
                    K[k * s : (k + 1) * s, (k + 1) * s + ii] += self.B[k, i]
        return K


class StageKKT:
    """The KKT matrix [H + D_x, Jᵀ; J, −D_c] of a stage NLP as a BlockTridiagonal: block k holds
    stage k's free variables (``free``: a mask of the decision vector; fixed ones leave the
    system) and then stage k's rows. Built once per NLP (the index arithmetic); ``fill`` places
    the values of an iteration."""

    def __init__(self, nlp, free: np.ndarray, hess_rc: tuple, jac_rc: tuple):
        nz, nw = nlp.nz, nlp.nw
        free = np.asarray(free, dtype=bool)
        self.nlp, self.free = nlp, free
        var_stage = np.arange(nw) // nz
        row_stage = nlp.row_stage()
        S = nlp.S
        nfree = np.bincount(var_stage[free], minlength=S)
        nrows = np.bincount(row_stage, minlength=S)
        # local positions: a free variable's place in its block, a row's after its stage's variables
        var_pos = np.full(nw, -1, dtype=np.int64)
        order = np.flatnonzero(free)
        var_pos[order] = np.arange(order.size) - np.concatenate([[0], np.cumsum(nfree)[:-1]])[var_stage[order]]
        row_pos = np.arange(nlp.ng) - np.concatenate([[0], np.cumsum(nrows)[:-1]])[row_stage] + nfree[row_stage]
        self.var_stage, self.var_pos, self.row_stage, self.row_pos = var_stage, var_pos, row_stage, row_pos
        s = int((nfree + nrows).max())
        self.sizes = nfree + nrows
        # the coupled variables of each stage k + 1 (those stage k's rows or Hessian entries reach)
        hr, hc = (np.asarray(a, dtype=np.int64) for a in hess_rc)
        jr, jc = (np.asarray(a, dtype=np.int64) for a in jac_rc)
        hk = free[hr] & free[hc]
        jk = free[jc]
        self.h_keep, self.j_keep = hk, jk
        hr, hc, jr, jc = hr[hk], hc[hk], jr[jk], jc[jk]
        lo, hi = np.minimum(hr, hc), np.maximum(hr, hc)
        cross_h = var_stage[hi] == var_stage[lo] + 1
        cross_j = var_stage[jc] == row_stage[jr] + 1
        if np.any(var_stage[hi] > var_stage[lo] + 1) or np.any(
            (var_stage[jc] != row_stage[jr]) & (var_stage[jc] != row_stage[jr] + 1)
        ):
            raise ValueError("the NLP couples stages that are not neighbours (periodicity): not block tridiagonal")
        coupled = np.concatenate([hi[cross_h], jc[cross_j]])
        # each stage's coupled variables, sorted, and their rank among them (vectorized: a loop over
        # 100 000 stages took seconds)
        key = np.unique(var_stage[coupled] * s + var_pos[coupled])
        kst, pos = key // s, key % s
        first = np.searchsorted(kst, kst, side="left")
        rank = np.arange(key.size) - first
        c = int(rank.max()) + 1 if key.size else 1
        self.bt = BlockTridiagonal(S, s, c)
        self.bt.pad = int((s - self.sizes).sum())
        slot = np.full((S, s), -1, dtype=np.int64)  # slot[k + 1, local] = its row in B_k
        self.bt.idx[kst - 1, rank] = pos
        slot[kst, pos] = rank
        # destinations in A.ravel() and B.ravel() of every entry (both triangles of A)
        A_at = lambda k, i, j: (k * s + i) * s + j  # noqa: E731
        B_at = lambda k, i, j: (k * c + i) * s + j  # noqa: E731
        same = ~cross_h
        kk, i, j = var_stage[lo[same]], var_pos[lo[same]], var_pos[hi[same]]
        self.h_A = (np.flatnonzero(same), A_at(kk, i, j), A_at(kk, j, i), i != j)
        kk, a, b = var_stage[lo[cross_h]], var_pos[lo[cross_h]], var_pos[hi[cross_h]]
        self.h_B = (np.flatnonzero(cross_h), B_at(kk, slot[kk + 1, b], a))
        kk, rp, vp = row_stage[jr[~cross_j]], row_pos[jr[~cross_j]], var_pos[jc[~cross_j]]
        self.j_A = (np.flatnonzero(~cross_j), A_at(kk, rp, vp), A_at(kk, vp, rp))
        kk, rp, vp = row_stage[jr[cross_j]], row_pos[jr[cross_j]], var_pos[jc[cross_j]]
        self.j_B = (np.flatnonzero(cross_j), B_at(kk, slot[kk + 1, vp], rp))
        fv = np.flatnonzero(free)
        self.dx_at = A_at(var_stage[fv], var_pos[fv], var_pos[fv])
        self.dc_at = A_at(row_stage, row_pos, row_pos)
        kk, ii = np.nonzero(np.arange(s)[None, :] >= self.sizes[:, None])
        self.pad_at = A_at(kk, ii, ii).astype(np.int64)
        self.x_at = (var_stage[fv] * s + var_pos[fv], row_stage * s + row_pos)

    def fill(self, h_vals, j_vals, d_x, d_c) -> None:
        """The matrix's values: Hessian entries and Jacobian entries in the orders given at
        construction, the diagonal d_x (on the free variables) and d_c (on the rows, subtracted)."""
        bt = self.bt
        A, B = bt.A.reshape(-1), bt.B.reshape(-1)
        A[:] = 0.0
        B[:] = 0.0
        hv = np.asarray(h_vals, float)[self.h_keep]
        jv = np.asarray(j_vals, float)[self.j_keep]
        sel, up, low, off = self.h_A
        np.add.at(A, up, hv[sel])
        np.add.at(A, low[off], hv[sel][off])
        sel, at = self.h_B
        np.add.at(B, at, hv[sel])
        sel, up, low = self.j_A
        np.add.at(A, up, jv[sel])
        np.add.at(A, low, jv[sel])
        sel, at = self.j_B
        np.add.at(B, at, jv[sel])
        A[self.dx_at] += np.asarray(d_x, float)[self.free]
        A[self.dc_at] -= np.asarray(d_c, float)
        A[self.pad_at] = 1.0

    def rhs(self, r_x: np.ndarray, r_c: np.ndarray) -> np.ndarray:
        """(N, s) right-hand side from a variables' part (nw,) and a rows' part (ng,)."""
        out = np.zeros(self.bt.N * self.bt.s)
        out[self.x_at[0]] = np.asarray(r_x, float)[self.free]
        out[self.x_at[1]] = r_c
        return out.reshape(self.bt.N, self.bt.s)

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Δw (nw,), Δλ (ng,)) from a solution (N, s); fixed variables' steps are zero."""
        flat = x.reshape(-1)
        dw = np.zeros(self.nlp.nw)
        dw[self.free] = flat[self.x_at[0]]
        return dw, flat[self.x_at[1]]
