"""active-set: a primal–dual active-set Newton method for re-solving from a nearby optimum.

An interior point starts every solve by pushing the iterate off its bounds and descending its
barrier again, even from the optimum of a neighbouring problem (luxo-jump's landing dragged
5 cm: IPOPT takes 36–76 iterations from the old optimum and its multipliers). A nearby optimum's
active set is mostly the new one's. This method keeps it: each iteration decides which bounds
and inequality rows hold with equality by the primal–dual active-set rule (Hintermüller, Ito &
Kunisch 2002: a semismooth Newton method on the complementarity conditions),

    lower bound active  ⇔  λ + c (x − lb) < 0,      upper bound active  ⇔  λ + c (x − ub) > 0

(CasADi's signs: a multiplier is negative on an active lower bound; x a variable or a row's
value), pins the active variables to their bounds, takes the active rows as equalities and the
inactive ones' multipliers as zero, and takes the Newton step of that equality-constrained
problem,

    [ H + δ_w I   J_Aᵀ   ] [Δw]     [ ∇f + J_Aᵀ λ_A ]       pinned and fixed variables:
    [ J_A        −δ_c I  ] [Δλ] = − [ g_A − b_A     ]       Δw = their target − w

on stage-ip's block-tridiagonal factorization (``blocktri.StageKKT``: a pinned variable's row
and column are set to the identity, an inactive row's to −1, so the structure never changes),
refined on the matrix as filled. δ_w is IPOPT's inertia correction (from 1e-8: two contact
points of one body share their tangential force in any split, directions of zero curvature) and
a trust region: it grows until no free variable moves by more than STEP_MAX (scaled), since a
longer step follows a weak curvature where the linearization is poor (measured on luxo-jump's
5 cm drags: 7 of 10 solved against 5 of 10 without).

Full steps, no line search (a line search on the KKT residual's norm rejected the first step of
every 5 cm drag measured): it is meant for starts near the optimum, and gives up — the caller
then runs an interior point from the same start — when the error grows twice in a row, the
step's matrix cannot be given the right inertia, or after MAX_ITERATIONS. When it stops
"solved", the point meets the KKT conditions to the tolerance with every complementarity
exact (an active bound is met exactly, an inactive one's multiplier is zero), and the last
step's matrix had the inertia of a minimum (n positive, m negative eigenvalues) at δ_w ≤ 1e-8.
It needs the start's multipliers (``lam_g0``, ``lam_x0``).
"""

from __future__ import annotations

import time

import numpy as np

from spacetime.core import interrupt
from spacetime.nlp.numeric import upper_times
from spacetime.solvers.base import Solver, SolverResult, constant_rows, gradient_scaling, solver, unscaled_result
from spacetime.solvers.progress import show

S_MAX = 100.0  # IPOPT's s_max: the dual infeasibility is judged relative to the multipliers' size
C_ACTIVE = 1.0  # the rule's c, in the scaled problem's units
DELTA_C = 1e-12  # on the active rows' diagonal: dependent rows (a friction cone's two rows at zero force)
DELTA_W_FIRST, KAPPA_W, DELTA_W_MAX = 1e-8, 10.0, 1e-2  # δ_w: from, by, up to (scaled units)
# the inertia: a few directions of no curvature are regularized (δ_w up to INERTIA_MAX); more,
# or more than INERTIA_DEFICIT eigenvalues of the wrong sign, and the active set is wrong (its
# reduced Hessian indefinite: the step would lead nowhere — measured, luxo-jump's drags that
# solved needed one direction regularized, those that failed 34–35; the humanoid's 20)
INERTIA_MAX, INERTIA_DEFICIT = 1e-4, 2
STEP_MAX = 10.0  # the trust region on a step's free variables (scaled units)
MAX_ITERATIONS = 15  # a start near the optimum converges in 4–12 (luxo-jump's 5 cm drags)
# the method is not tried where a stage's block (its variables and rows) is larger than this: the
# dense block factorizations cost more than IPOPT's sparse ones (the humanoid's window, blocks of
# ~480: 0.3 s a Newton step against IPOPT's 60 ms an iteration; luxo-jump's are 54, Hermite–Simpson 86)
MAX_BLOCK = 250
REFINE_STEPS, REFINE_TOL = 5, 1e-10  # iterative refinement of each step (IPOPT's residual_ratio_max)


@solver
class ActiveSet(Solver):
    name = "active-set"
    summary = "a primal–dual active-set Newton method from a nearby optimum and its multipliers (re-solves)"
    diagnose = False

    def solve(self, problem, w0, lam_g0, lam_x0, max_iterations, tolerance, printer, solver_options):
        nlp = problem.nlp
        if lam_g0 is None or lam_x0 is None:
            return _refused(w0, nlp, "needs a start's multipliers: a motion solved on the same grid as guess")
        if not fits(nlp):
            return _refused(
                w0,
                nlp,
                f"not tried: its Newton step's blocks have about {block_size(nlp):.0f} unknowns (at most {MAX_BLOCK})",
            )
        # numba and its LAPACK bindings (~0.6 s a process) only where this solver runs
        from spacetime.solvers.blocktri import one_blas_thread

        with one_blas_thread(), interrupt.deferred():
            return Newton(nlp, w0, lam_g0, lam_x0).run(
                min(int(max_iterations), MAX_ITERATIONS), float(tolerance), printer
            )


def block_size(nlp) -> float:
    """The unknowns of one stage's block of the Newton step: its variables and its rows."""
    return nlp.nz + nlp.ng / max(nlp.S, 1)


def fits(nlp) -> bool:
    """Whether the method is tried on the NLP: its blocks at most MAX_BLOCK unknowns."""
    return block_size(nlp) <= MAX_BLOCK


def _refused(w0, nlp, why: str) -> SolverResult:
    return SolverResult(
        w=np.asarray(w0, float),
        lam_g=np.zeros(nlp.ng),
        lam_x=np.zeros(nlp.nw),
        success=False,
        outcome="not_converged",
        message=why,
        iterations=0,
    )


class Newton:
    """One re-solve: the scaled problem (IPOPT's gradient-based scaling at the start), the iterate
    (w, λ_g, λ_x) and the active sets."""

    def __init__(self, nlp, w0, lam_g0, lam_x0):
        self.t0 = time.perf_counter()
        self.nlp, self.num = nlp, nlp.numeric
        self.fn_seconds = 0.0
        self.lo, self.hi = nlp.flat(nlp.lbx), nlp.flat(nlp.ubx)
        self.fixed = self.lo == self.hi
        self.free = ~self.fixed
        self.has_l, self.has_u = np.isfinite(self.lo) & self.free, np.isfinite(self.hi) & self.free
        self.lbg, self.ubg = np.asarray(nlp.lbg, float), np.asarray(nlp.ubg, float)
        self.eq = self.lbg == self.ubg
        self.row_l = np.isfinite(self.lbg) & ~self.eq
        self.row_u = np.isfinite(self.ubg) & ~self.eq
        self.w = np.asarray(w0, float).copy()
        self._evaluate()
        J = self.J
        # rows no free variable enters are constants (a friction cone where the forces are held
        # at zero): their multiplier is zero, their value checked as it is
        self.dead = constant_rows(J, self.free, nlp.ng)
        self.df, self.dg = gradient_scaling(self.grad, J, self.free, nlp.ng)  # IPOPT's, as stage-ip
        # the scaled multipliers: the scaled problem's Lagrangian df f + (dg g)ᵀ λ̃ + wᵀ λ̃_x
        self.lam = np.asarray(lam_g0, float) * self.df / self.dg
        self.lam_x = np.asarray(lam_x0, float) * self.df
        self.h_rows, self.h_cols = self.num.hess_pattern()
        from spacetime.solvers.blocktri import StageKKT

        # generalized: the count decides whether a step is taken, and with δ_c = 1e-12 the plain
        # recursion's rounding miscounted it on Hermite–Simpson grids (``StageKKT.factorize``)
        self.kkt = StageKKT(nlp, self.free, (self.h_rows, self.h_cols), (J.row, J.col), generalized=True)
        self.pin_l = self.pin_u = np.zeros(nlp.nw, dtype=bool)
        self.act_l = self.act_u = np.zeros(nlp.ng, dtype=bool)
        self.delta_w = self.inertia_delta_w = 0.0

    def _evaluate(self) -> None:
        t = time.perf_counter()
        self.f, self.g, _ = self.num.fg(self.w)
        self.grad = self.num.grad(self.w)
        self.J = self.num.jac_coo(self.w)
        self.fn_seconds += time.perf_counter() - t

    # ------------------------------------------------------------------ the active sets
    def choose(self) -> None:
        """The primal–dual active-set rule on the bounds and the inequality rows."""
        w, lx, dg = self.w, self.lam_x, self.dg
        with np.errstate(invalid="ignore"):  # infinite bounds: never active
            self.pin_l = self.has_l & (lx + C_ACTIVE * (w - self.lo) < 0)
            self.pin_u = self.has_u & (lx + C_ACTIVE * (w - self.hi) > 0) & ~self.pin_l
            gs, lam = self.g * dg, self.lam
            self.act_l = self.row_l & ~self.dead & (lam + C_ACTIVE * (gs - self.lbg * dg) < 0)
            self.act_u = self.row_u & ~self.dead & (lam + C_ACTIVE * (gs - self.ubg * dg) > 0) & ~self.act_l

    # ------------------------------------------------------------------ the step
    def step(self) -> str | None:
        """One Newton step of the equality-constrained problem of the current active sets; None,
        or why it cannot be taken."""
        nlp, dg = self.nlp, self.dg
        pinned = self.pin_l | self.pin_u
        held = pinned | self.fixed
        active = (self.eq | self.act_l | self.act_u) & ~self.dead
        lam = np.where(active, self.lam, 0.0)  # an inactive row's multiplier is zero
        t = time.perf_counter()
        H = self.num.hess(self.w, self.df, lam * dg)  # upper triangle, CSC (the pattern's order)
        self.fn_seconds += time.perf_counter() - t
        J = self.J
        j_s = J.data * dg[J.row]
        # the pinned and fixed variables' steps (to their bounds), and what they do to the rest
        target = np.zeros(nlp.nw)
        target[self.pin_l] = self.lo[self.pin_l] - self.w[self.pin_l]
        target[self.pin_u] = self.hi[self.pin_u] - self.w[self.pin_u]
        target[self.fixed] = self.lo[self.fixed] - self.w[self.fixed]
        r_x = -(self.df * self.grad + J.T @ (dg * lam)) - upper_times(H, target)
        r_x[pinned] = target[pinned]
        bound = np.where(self.act_u, self.ubg, self.lbg)
        j_target = np.bincount(J.row, weights=j_s * target[J.col], minlength=nlp.ng)
        r_c = np.where(active, dg * (bound - self.g) - j_target, 0.0)
        h_vals = np.where(pinned[self.h_rows] | pinned[self.h_cols], 0.0, H.data)
        j_vals = np.where(pinned[J.col] | ~active[J.row], 0.0, j_s)
        d_x = pinned.astype(float)
        d_c = np.where(active, DELTA_C, 1.0)
        n_free = int(self.free.sum())
        # δ_w from DELTA_W_FIRST, not 0: on contact tasks the zero-curvature directions make the
        # first trial at 0 fail every time (measured: one factorization in four of the step's)
        delta_w = DELTA_W_FIRST
        self.kkt.fill(h_vals, j_vals, d_x + np.where(pinned, 0.0, delta_w), d_c)
        while True:
            pos, neg, zero = self.kkt.factorize()
            if (pos, neg, zero) == (n_free, nlp.ng, 0):
                break
            delta_w *= KAPPA_W
            if delta_w > INERTIA_MAX or abs(n_free - pos) > INERTIA_DEFICIT:
                return (
                    f"the step's matrix has inertia ({pos}, {neg}, {zero}), not ({n_free}, {nlp.ng}, 0) (δ_w = "
                    f"{delta_w / KAPPA_W:g}): the active set's reduced Hessian is not positive definite"
                )
            self.kkt.refill(d_x + np.where(pinned, 0.0, delta_w), d_c)
        self.inertia_delta_w = delta_w
        while True:  # the trust region
            dw, dlam = self._refined(H, h_vals, j_vals, d_x + np.where(pinned, 0.0, delta_w), d_c, r_x, r_c)
            longest = np.abs(np.where(held, 0.0, dw)).max(initial=0.0)
            if longest <= STEP_MAX or delta_w >= DELTA_W_MAX:
                break
            # a weak curvature's step shrinks about as 1 / δ_w
            delta_w = min(DELTA_W_MAX, delta_w * max(KAPPA_W, longest / STEP_MAX))
            self.kkt.refill(d_x + np.where(pinned, 0.0, delta_w), d_c)
            self.kkt.factorize()  # a larger δ_w keeps the inertia right
        self.delta_w = delta_w
        dw[held] = target[held]
        if not (np.all(np.isfinite(dw)) and np.all(np.isfinite(dlam))):
            return "the step is not finite"
        lam_new = np.where(active, lam + dlam, 0.0)
        # the pinned variables' multipliers from their stationarity rows (linearized)
        full = self.df * self.grad + upper_times(H, dw) + J.T @ (dg * lam_new)
        self.lam_x = np.where(pinned, -full, 0.0)
        self.lam = lam_new
        self.w = self.w + dw
        # exactly on their targets (no rounding off them)
        self.w[self.pin_l] = self.lo[self.pin_l]
        self.w[self.pin_u] = self.hi[self.pin_u]
        self.w[self.fixed] = self.lo[self.fixed]
        self._evaluate()
        return None

    def _refined(self, H, h_vals, j_vals, d_x, d_c, r_x, r_c):
        """The factorized system's solution, iteratively refined on the matrix as filled (with
        dependent active rows — a friction cone's two rows and its normal force's bound, all
        active at zero force — the factorization alone left relative residuals of 7 %)."""
        import scipy.sparse as sps

        Hm = sps.csc_matrix((h_vals, H.indices, H.indptr), shape=H.shape)
        Jm = sps.csr_matrix(sps.coo_matrix((j_vals, (self.J.row, self.J.col)), shape=self.J.shape))
        free = self.free
        bx, bc = np.where(free, r_x, 0.0), r_c
        scale = max(np.abs(bx).max(initial=0.0), np.abs(bc).max(initial=0.0), 1e-300)
        dw, dl = self.kkt.unpack(self.kkt.solve(self.kkt.rhs(bx, bc)))
        for _ in range(REFINE_STEPS):
            ex = bx - np.where(free, upper_times(Hm, dw) + d_x * dw + Jm.T @ dl, 0.0)
            ec = bc - (Jm @ dw - d_c * dl)
            if max(np.abs(ex).max(initial=0.0), np.abs(ec).max(initial=0.0)) <= REFINE_TOL * scale:
                break
            cx, cl = self.kkt.unpack(self.kkt.solve(self.kkt.rhs(ex, ec)))
            dw, dl = dw + cx, dl + cl
        return dw, dl

    # ------------------------------------------------------------------ optimality
    def errors(self, tol: float) -> tuple[float, float, float, bool]:
        """(E_0 as IPOPT's, primal infeasibility unscaled, dual infeasibility unscaled, the signs
        hold) at the iterate, the pinned variables' multipliers closing their stationarity rows
        (kept as ``lam_x_closed``)."""
        dg = self.dg
        pinned = self.pin_l | self.pin_u
        stat = self.df * self.grad + self.J.T @ (dg * self.lam)
        lam_x = np.where(pinned, -stat, 0.0)
        dual = np.where(self.free & ~pinned, stat, 0.0)
        viol_rows = np.maximum(self.lbg - self.g, 0) + np.maximum(self.g - self.ubg, 0)
        viol_w = np.maximum(self.lo - self.w, 0) + np.maximum(self.w - self.hi, 0)
        inf_pr = float(max(viol_rows.max(initial=0.0), viol_w.max(initial=0.0)))
        scaled_c = float(max((viol_rows * dg).max(initial=0.0), viol_w.max(initial=0.0)))
        m, n = self.nlp.ng, int(self.free.sum())
        s_d = max(S_MAX, (np.abs(self.lam).sum() + np.abs(lam_x).sum()) / max(m + n, 1)) / S_MAX
        inf_du = float(np.abs(dual).max(initial=0.0))
        sign_tol = tol * s_d
        signs = (
            np.all(lam_x[self.pin_l] <= sign_tol)
            and np.all(lam_x[self.pin_u] >= -sign_tol)
            and np.all(self.lam[self.act_l] <= sign_tol)
            and np.all(self.lam[self.act_u] >= -sign_tol)
        )
        self.lam_x_closed = lam_x
        return max(inf_du / s_d, scaled_c), inf_pr, inf_du / self.df, bool(signs)

    # ------------------------------------------------------------------ the loop
    def run(self, max_iterations: int, tol: float, printer) -> SolverResult:
        log, it = [], 0
        outcome, message, success = "iteration_limit", "Maximum_Iterations_Exceeded", False
        errors: list[float] = []
        while True:
            e0, inf_pr, inf_du, signs = self.errors(tol)
            errors.append(e0)
            row = {"iteration": it, "objective": float(self.f), "inf_pr": inf_pr, "inf_du": inf_du}
            row["elapsed"] = time.perf_counter() - self.t0
            row["regularization"] = self.delta_w
            row["active"] = int(self.pin_l.sum() + self.pin_u.sum() + self.act_l.sum() + self.act_u.sum())
            log.append(row)
            printer = show(printer, row)
            if it > 0 and e0 <= tol and inf_pr <= tol and signs and self.inertia_delta_w <= DELTA_W_FIRST:
                outcome, message, success = "solved", "Solve_Succeeded", True
                break
            # (the first steps may raise the error: the start's active set is not quite the new one's)
            if not np.isfinite(e0) or (it >= 3 and errors[-1] > errors[-2] > errors[-3]):
                outcome, message = "diverged", "the error grew in two Newton steps in a row"
                break
            if it >= max_iterations:
                break
            if interrupt.requested():
                outcome, message = "interrupted", f"Interrupted ({interrupt.name()})"
                break
            self.choose()
            why = self.step()
            if why is not None:
                outcome, message = "not_converged", why
                break
            it += 1
        return unscaled_result(self, self.w.copy(), self.lam_x_closed, success, outcome, message, it, log)
