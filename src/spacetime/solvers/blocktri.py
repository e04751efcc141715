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
def _count(a, ipiv, zero_tol, out):
    """Add the inertia of a factorized block's D (its 1 × 1 and 2 × 2 pivots) to out (pos, neg, zero)."""
    s = a.shape[0]
    i = 0
    while i < s:
        if ipiv[i] > 0:
            d = a[i, i]
            if abs(d) <= zero_tol:
                out[2] += 1
            elif d > 0:
                out[0] += 1
            else:
                out[1] += 1
            i += 1
        else:  # a 2 × 2 pivot of rows i, i + 1: column-major (i + 1, i) is our (i, i + 1)
            d11, d21, d22 = a[i, i], a[i, i + 1], a[i + 1, i + 1]
            det = d11 * d22 - d21 * d21
            tr = d11 + d22
            if abs(det) <= zero_tol * (abs(d11) + abs(d22) + abs(d21) + zero_tol):
                out[2] += 1
                if tr > 0:
                    out[0] += 1
                elif tr < 0:
                    out[1] += 1
                else:
                    out[2] += 1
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
