"""The direct step: an equality-constrained convex QP (P1: the particle with poses, points and
prescribed velocities) solved exactly by one factorization of its KKT system, without building
the NLP's CasADi graph."""

from __future__ import annotations

import time

import numpy as np

from spacetime.core.errors import SolverError
from spacetime.nlp.numeric import upper_times
from spacetime.solvers.base import Solver, SolverResult, solver
from spacetime.solvers.progress import show

# from this many steps "auto" takes an equality-constrained QP to the direct KKT step (measured end
# to end on P1, best of six interleaved runs: direct 1.45 / 1.43 / 1.47 s at N = 3 000 / 5 000 /
# 10 000, IPOPT 1.13 / 1.34 / 1.89 s; below, SciPy's import is most of the direct step's time)
DIRECT_FROM = 5000


@solver
class Direct(Solver):
    name = "direct"
    summary = "one exact KKT step of an equality-constrained convex QP (P1); never builds the NLP graph"
    diagnose = False  # its one step fails only on a singular KKT matrix, which its message names

    def accepts(self, nlp) -> str | None:
        why = direct_refusal(nlp)
        if why is None:
            return None
        return f'solver "direct" solves equality-constrained QPs; this task\'s NLP is not one ({why}): use "ipopt"'

    def auto_choice(self, nlp, steps: int) -> tuple[bool, str]:
        if steps >= DIRECT_FROM:
            return True, (
                "an equality-constrained QP (the particle with quadratic objectives and no inequalities): "
                "one factorization of its KKT system, without building the NLP's graph (P1, N = 100 000: "
                "3.6 s end to end against 14 s with IPOPT; N = 10 000: 1.5 against 1.9 s)"
            )
        return False, (
            f"an equality-constrained QP of fewer than {DIRECT_FROM} steps: IPOPT solves it in one "
            "iteration, and the direct step's SciPy import costs more than it saves (end to end, P1: "
            "0.9 against 1.2 s at N = 100, 1.1 against 1.5 s at N = 3 000)"
        )

    def start(self, problem) -> np.ndarray:
        return np.zeros(problem.nlp.nw)  # one exact step of a QP: the start is immaterial

    def solve(self, problem, w0, lam_g0, lam_x0, max_iterations, tolerance, printer, solver_options):
        res = _solve(problem, w0)
        for row in res.log:  # its one step, shown as the iterative solvers show theirs
            printer = show(printer, {**row, "elapsed": res.solve_seconds * row["iteration"]})
        return res


def direct_refusal(nlp) -> str | None:
    """Why the "direct" solver cannot take this NLP (None: it can): it needs linear constraints,
    all of them equalities, a constant Hessian, and variable bounds that are absent or fix the
    variable."""
    if not nlp.linear_constraints:
        return "its constraints are nonlinear"
    if not nlp.constant_hessian:
        return "its objective is not quadratic"
    ineq = np.flatnonzero(nlp.lbg != nlp.ubg)
    if ineq.size:
        row = int(ineq[0])
        name = next((b.name for b in nlp.cons if np.isin(row, b.rows)), "?")
        return f"it has {ineq.size} inequality rows (the first in {name})"
    lo, hi = nlp.flat(nlp.lbx), nlp.flat(nlp.ubx)
    if np.any((lo != hi) & (np.isfinite(lo) | np.isfinite(hi))):
        return "some variables have bounds"
    return None


def _solve(problem, w0) -> SolverResult:
    """An equality-constrained QP, min ½ wᵀHw + cᵀw s.t. Jw = b, in one step: the KKT system
    [H Jᵀ; J 0] [Δw; λ] = [−∇f(w0); b − g(w0)] with rows and columns ordered stage by stage (each
    stage's variables, then its constraint rows: a banded matrix whose LU keeps to the band),
    factorized once by SuperLU, plus one step of iterative refinement; the step's KKT residual is
    checked. The objective's Hessian must be positive semidefinite (checked on each stage block),
    so the solution is the global minimum."""
    nlp = problem.nlp
    t0 = time.perf_counter()
    num = nlp.numeric
    t1 = time.perf_counter()
    lo = nlp.flat(nlp.lbx)
    fixed = np.isfinite(lo)
    w0 = np.asarray(w0, dtype=float).copy()
    w0[fixed] = lo[fixed]
    f0, g0, _ = num.fg(w0)
    grad0 = num.grad(w0)
    J = num.jac_coo(w0)
    Hu = num.hess(w0, 1.0, np.zeros(nlp.ng))
    t_fn = time.perf_counter() - t1
    _require_convex(nlp)
    resid = g0 - nlp.lbg
    dw, lam_g, lam_x = _superlu_step(nlp, Hu, J, grad0, resid, fixed)
    # the KKT residual of the step, unscaled: H Δw + ∇f + Jᵀλ + λ_x (a QP's ∇f(w0 + Δw) + Jᵀλ + λ_x)
    # and J Δw + g − b
    r1 = upper_times(Hu, dw) + grad0 + J.T @ lam_g + lam_x
    r2 = J @ dw + resid
    residual = max(float(np.abs(r1).max(initial=0.0)), float(np.abs(r2).max(initial=0.0)))
    scale = 1.0 + max(float(np.abs(grad0).max(initial=0.0)), float(np.abs(resid).max(initial=0.0)))
    ok = bool(np.all(np.isfinite(dw))) and residual <= 1e-8 * scale
    w = w0 + dw if ok else w0
    message = "Solve_Succeeded" if ok else f"KKT residual {residual:.1e} after refinement"
    if not ok and not np.all(np.isfinite(dw)):
        message = "singular KKT system: redundant or contradictory constraints"
    t2 = time.perf_counter()
    f1, g1, _ = num.fg(w)
    inf0 = float(np.abs(g0 - nlp.lbg).max()) if nlp.ng else 0.0
    inf1 = float(np.abs(g1 - nlp.lbg).max()) if nlp.ng else 0.0
    du0 = float(np.abs(grad0[~fixed]).max(initial=0.0))
    du1 = float(np.abs(r1).max(initial=0.0)) if ok else du0  # r1 is ∇f + Jᵀλ + λ_x at w
    log = [
        {"iteration": 0, "objective": f0, "inf_pr": inf0, "inf_du": du0},
        {"iteration": 1, "objective": f1, "inf_pr": inf1, "inf_du": du1},
    ]
    return SolverResult(
        w=w,
        lam_g=lam_g,
        lam_x=lam_x,
        success=ok,
        outcome="solved" if ok else "not_converged",
        message=message,
        iterations=1,
        log=log,
        setup_seconds=t1 - t0,
        solve_seconds=t2 - t1,
        function_seconds=t_fn,
    )


def _superlu_step(nlp, Hu, J, grad0, resid, fixed):
    """(Δw, λ_g, λ_x) from SuperLU on the KKT system ordered stage by stage; NaNs when singular."""
    import scipy.sparse as sps
    import scipy.sparse.linalg as spl

    free = np.flatnonzero(~fixed)
    nf = free.size
    # stage by stage: variable j of stage j // nz, then the rows that stage owns
    key = np.concatenate([2 * (free // nlp.nz), 2 * nlp.row_stage() + 1])
    order = np.argsort(key, kind="stable")
    where = np.empty(order.size, dtype=np.int32)  # the KKT position of each free variable, then of each row
    where[order] = np.arange(order.size, dtype=np.int32)
    col_at = np.full(nlp.nw, -1, dtype=np.int32)
    col_at[free] = where[:nf]
    Hc, Jc = Hu.tocoo(), J.tocoo()
    if fixed.any():  # their columns leave the system (their values are in g0 and grad0)
        hk = (col_at[Hc.row] >= 0) & (col_at[Hc.col] >= 0)
        jk = col_at[Jc.col] >= 0
        Hc = sps.coo_matrix((Hc.data[hk], (Hc.row[hk], Hc.col[hk])), shape=Hc.shape)
        Jc = sps.coo_matrix((Jc.data[jk], (Jc.row[jk], Jc.col[jk])), shape=Jc.shape)
    jr, jc = where[nf + Jc.row], col_at[Jc.col]
    hr, hc = col_at[Hc.row], col_at[Hc.col]
    off = np.flatnonzero(hr != hc)
    # the symmetric matrix's triplets written once into int32 arrays (P1 at N = 100 000: 3.8
    # million; with int64 concatenations this step, factorization included, took 0.78 s, now 0.50)
    nh, no, nj = hr.size, off.size, jr.size
    rows = np.empty(nh + no + 2 * nj, dtype=np.int32)
    cols = np.empty_like(rows)
    data = np.empty(rows.size)
    for a, (r, c, v) in zip(
        np.cumsum([0, nh, no, nj]),
        ((hr, hc, Hc.data), (hc[off], hr[off], Hc.data[off]), (jr, jc, Jc.data), (jc, jr, Jc.data)),
    ):
        rows[a : a + r.size], cols[a : a + r.size], data[a : a + r.size] = r, c, v
    n_kkt = order.size
    K = sps.csc_matrix((data, (rows, cols)), shape=(n_kkt, n_kkt))
    rhs = np.concatenate([-grad0[free], -resid])[order]
    dw = np.zeros(nlp.nw)
    lam_x = np.zeros(nlp.nw)
    try:
        lu = spl.splu(K, permc_spec="NATURAL", relax=1, panel_size=1)  # fastest measured on the band
    except RuntimeError:  # singular: redundant constraints, or no unique minimum
        dw[:] = np.nan
        return dw, np.zeros(nlp.ng), lam_x
    x = lu.solve(rhs)
    x += lu.solve(rhs - K @ x)
    sol = np.empty_like(x)
    sol[order] = x
    dw[free] = sol[:nf]
    lam_g = sol[nf:]
    if fixed.any():  # a fixed variable's multiplier closes its row of ∇f + Jᵀλ + λ_x = 0
        g = grad0 + upper_times(Hu, dw) + J.T @ lam_g
        lam_x[fixed] = -g[fixed]
    return dw, lam_g, lam_x


def _require_convex(nlp) -> None:
    """Raise unless every stage block of the objective's Hessian is positive semidefinite (their
    sum, the Hessian, then is too). A QP's blocks depend only on the stage's parameters (its
    quadrature weight …): one block per distinct parameter vector is checked."""
    nz = nlp.nz
    for grp in nlp.groups:
        if not grp.places["h_rows"].size or not grp.objs:
            continue
        params = np.ascontiguousarray(grp.params.T)
        reps = _distinct_rows(params) if params.shape[1] else np.zeros((1, 0))
        n = reps.shape[0]
        vals = grp.hess(np.zeros((nz, n)), np.zeros((nz, n)), reps.T, np.zeros((grp.m, n)), np.ones((1, n)))
        r, c = grp.places["h_local"]
        for v in np.asarray(vals).reshape(-1, n).T:
            M = np.zeros((2 * nz, 2 * nz))
            M[r, c] = v
            M = M + M.T - np.diag(np.diag(M))
            ev = np.linalg.eigvalsh(M)
            if ev.size and ev[0] < -1e-9 * max(1.0, float(np.abs(ev).max())):
                name = ", ".join(b.name for b in grp.objs)
                raise SolverError(
                    f'solver "direct" needs a convex objective; the Hessian of {name} has a negative '
                    f'eigenvalue ({ev[0]:.3g}): use "ipopt"'
                )


def _distinct_rows(a: np.ndarray) -> np.ndarray:
    """The distinct rows of a (n, k) array (np.unique(a, axis=0) is 30× slower at n = 100 000):
    rows grouped by a random projection, each group's first row, checked to stand for all of it."""
    key = a @ np.random.default_rng(0).standard_normal(a.shape[1])
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    if np.array_equal(a, a[first][inverse.ravel()]):
        return a[first]
    return np.unique(a, axis=0)
