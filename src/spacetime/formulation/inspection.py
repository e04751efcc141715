"""What a user inspects of a problem: the Jacobian's sparsity pattern, and exact derivatives
checked against finite differences."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from spacetime.core.hooks import implementation


@dataclass
class JacobianPattern:
    """The constraint Jacobian's sparsity: row and column of every structural nonzero."""

    rows: np.ndarray
    cols: np.ndarray
    shape: tuple[int, int]
    stage_of_row: np.ndarray  # (ng,) stage that owns each constraint row
    stage_of_col: np.ndarray  # (nw,) stage of each decision variable
    row_kind: np.ndarray  # (ng,) block name of each row

    @property
    def nnz(self) -> int:
        return int(self.rows.size)

    def bandwidth_in_stages(self) -> int:
        """Largest |stage of column − stage of row| over the nonzeros (1 for a chain)."""
        return int(np.max(np.abs(self.stage_of_col[self.cols] - self.stage_of_row[self.rows]))) if self.nnz else 0

    def plot(self, ax=None, **kwargs):
        """Draw the pattern with matplotlib (see spacetime.viz.plot_jacobian_sparsity)."""
        return implementation("plot_sparsity")(self, ax=ax, **kwargs)


@dataclass
class DerivativeCheck:
    """Largest relative differences between exact derivatives and central differences."""

    jacobian_error: float
    hessian_error: float
    gradient_error: float
    points: int

    @property
    def ok(self) -> bool:
        return max(self.jacobian_error, self.hessian_error, self.gradient_error) < 1e-5

    def __str__(self) -> str:
        return (
            f"derivative check at {self.points} points: Jacobian {self.jacobian_error:.2e}, "
            f"Hessian {self.hessian_error:.2e}, gradient {self.gradient_error:.2e} "
            f"(relative; {'ok' if self.ok else 'MISMATCH'})"
        )


def jacobian_pattern(problem) -> JacobianPattern:
    """The constraint Jacobian's pattern, each row with its stage and block name."""
    pattern = problem.nlp.jacobian_sparsity
    r, c = pattern.get_triplet()
    stage_of_row = problem.nlp.row_stage()
    kind = np.empty(problem.nlp.ng, dtype=object)
    for b in problem.nlp.cons:
        kind[b.rows] = b.name
    return JacobianPattern(
        np.asarray(r, np.int64),
        np.asarray(c, np.int64),
        (pattern.size1(), pattern.size2()),
        stage_of_row,
        np.repeat(np.arange(problem.S), problem.nz)[: problem.nlp.nw],
        kind,
    )


def check_derivatives(problem, points: int = 3, seed: int = 0, eps: float = 1e-6) -> DerivativeCheck:
    """Exact Jacobian, gradient and Hessian-vector products against central differences,
    at random points near the initial guess."""
    rng = np.random.default_rng(seed)
    nlp = problem.nlp
    w0 = problem.initial_guess()

    def g_of(x):
        return np.asarray(nlp.fg_fn(x)[1]).ravel()

    def f_of(x):
        return float(nlp.fg_fn(x)[0])

    def grad_lagrangian(x, lam):
        _, gx = nlp.grad_f_fn(x, [])
        _, Jx = nlp.jac_g_fn(x, [])
        return np.asarray(gx).ravel() + np.asarray(ca.mtimes(Jx.T, ca.DM(lam))).ravel()

    worst_j = worst_h = worst_g = 0.0
    lb, ub = nlp.flat(nlp.lbx), nlp.flat(nlp.ubx)
    width = ub - lb
    scale = np.where(np.isfinite(width), np.minimum(0.1, 0.1 * width), 0.1)  # time steps stay positive
    for _ in range(points):
        w = np.clip(w0 + scale * rng.standard_normal(w0.size), lb, ub)
        lam = rng.standard_normal(nlp.ng)
        d = rng.standard_normal(w0.size)
        _, J = nlp.jac_g_fn(w, [])
        _, gr = nlp.grad_f_fn(w, [])
        H = nlp.hess_full_fn(w, [], 1.0, lam)
        Jd = np.asarray(ca.mtimes(J, ca.DM(d))).ravel()
        worst_j = max(worst_j, _rel(Jd, (g_of(w + eps * d) - g_of(w - eps * d)) / (2 * eps)))
        gd = np.array([float(np.dot(np.asarray(gr).ravel(), d))])
        worst_g = max(worst_g, _rel(gd, np.array([(f_of(w + eps * d) - f_of(w - eps * d)) / (2 * eps)])))
        Hd = np.asarray(ca.mtimes(H, ca.DM(d))).ravel()
        fdh = (grad_lagrangian(w + eps * d, lam) - grad_lagrangian(w - eps * d, lam)) / (2 * eps)
        worst_h = max(worst_h, _rel(Hd, fdh))
    return DerivativeCheck(worst_j, worst_h, worst_g, points)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))
