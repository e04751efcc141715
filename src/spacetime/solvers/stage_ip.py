"""stage-ip: our interior point, IPOPT's algorithm (Wächter & Biegler 2006), whose Newton step is
the block-tridiagonal LDLᵀ over the stages (``blocktri``) instead of a general sparse solver.

The NLP  min f(w)  s.t.  lbg ≤ g(w) ≤ ubg,  lbx ≤ w ≤ ubx  is solved as IPOPT does: fixed variables
leave the problem, an inequality row gets a slack s (g(w) − s = 0, lbg ≤ s ≤ ubg), the bounds
enter a log barrier μ, and each iteration solves the primal-dual system reduced to

    [ W + Σ_w + δ_w I      Jᵀ              ] [Δw]     [ ∇φ_μ(w) + Jᵀλ ]
    [ J            −(Σ_s⁻¹ + δ_c) or −δ_c  ] [Δλ] = − [ c(w, s)        ]

(Σ = Z / distance to the bound; Σ_s⁻¹ on inequality rows, δ_c on equalities), with the inertia
corrected by δ_w (and δ_c where rows are dependent) until the matrix has n positive and m
negative eigenvalues; then the fraction-to-the-boundary rule, a filter line search (θ = ‖c‖₁
against the barrier objective φ, the switching condition with Armijo's rule) with second-order
corrections, Fiacco–McCormick's monotone μ, gradient-based scaling of the objective and the rows,
and least-squares first multipliers. Where the line search fails, a restoration phase takes
Gauss–Newton steps toward feasibility (the least-norm step in the barrier's metric, J Δw = −c,
on the same factorization), until a point the filter accepts; IPOPT's restoration solves a
penalty problem by its own interior point instead. IPOPT's watchdog lets full steps through
after ten shortened ones. Not yet: the loop runs in Python around the compiled factorization.
"""

from __future__ import annotations

import time

import numpy as np

from spacetime.core import interrupt
from spacetime.nlp.numeric import upper_times
from spacetime.solvers.base import Solver, SolverResult, constant_rows, gradient_scaling, solver, unscaled_result
from spacetime.solvers.progress import show

# IPOPT's constants (its options of the same names)
BOUND_PUSH = BOUND_FRAC = 1e-2
S_MAX = 100.0
KAPPA_EPS, KAPPA_MU, THETA_MU = 10.0, 0.2, 1.5
TAU_MIN = 0.99
GAMMA_THETA, GAMMA_PHI, ETA_PHI = 1e-5, 1e-8, 1e-4
DELTA, S_THETA, S_PHI = 1.0, 1.1, 2.3
GAMMA_ALPHA = 0.05
KAPPA_SIGMA = 1e10
DELTA_W_FIRST, DELTA_W_MIN, DELTA_W_MAX = 1e-4, 1e-20, 1e40
KAPPA_W_MINUS, KAPPA_W_PLUS, KAPPA_W_PLUS_FIRST = 1 / 3, 8.0, 100.0
DELTA_C_BAR, KAPPA_C = 1e-8, 0.25
MULT_INIT_MAX = 1e3
MAX_SOC, KAPPA_SOC = 4, 0.99
SLACK_MOVE = (
    np.finfo(float).eps ** 0.75
)  # IPOPT's slack_move: a bound the iterate has reached moves out by this, relative
REFINE_STEPS = 3  # iterative refinement of each Newton step (IPOPT: min 1, max 10)
REFINE_TOL = 1e-10  # IPOPT's residual_ratio_max
GMRES_RESTART, GMRES_CYCLES = 20, 3
# the residual ratio above which a refined step goes to GMRES: IPOPT's residual_ratio_singular
# (it accepts a step between this and residual_ratio_max). Measured, luxo-no-tilt HS 200 from the
# HS 100 optimum: from 1e-10, 44 GMRES calls and 826 solves in 71 iterations, 24.6 s; from 1e-5,
# 10 and 485 in 77, 16.0 s; luxo-jump HS 200 cold: solved in 84 iterations (J = 74.994, IPOPT's)
GMRES_FROM = 1e-5
KAPPA_RESTO, RESTO_MAX = 0.9, 100
WATCHDOG_TRIGGER, WATCHDOG_TRIALS = 10, 3  # IPOPT's watchdog_shortened_iter_trigger, watchdog_trial_iter_max


@solver
class StageIP(Solver):
    name = "stage-ip"
    summary = (
        "our interior point (IPOPT's filter line search) whose Newton step is a block-tridiagonal LDLᵀ over the stages"
    )

    def accepts(self, nlp) -> str | None:
        # rows between stages far apart (a periodic gait's) are the Newton step's border
        # (blocktri.StageKKT); their Hessian must stay within the stages
        far = set()
        for g in nlp.groups:
            if g.n and np.any(np.abs(g.partner - g.stages) > 1):
                keep = g.places["h_keep"]
                row_stage, col_stage = g.places["h_rows"][keep] // nlp.nz, g.places["h_cols"][keep] // nlp.nz
                if np.any(np.abs(row_stage - col_stage) > 1):
                    far |= {b.name.split("@")[0] for b in g.blocks}
        if far:
            return (
                'solver "stage-ip" takes constraints between stages far apart only when they are linear in '
                "one of the two; " + ", ".join(sorted(far)) + ' are not: use solver "ipopt"'
            )
        return None

    def solve(self, problem, w0, lam_g0, lam_x0, max_iterations, tolerance, printer, solver_options):
        # numba and its LAPACK bindings (~0.6 s a process) only where this solver runs
        from spacetime.solvers.blocktri import one_blas_thread

        with one_blas_thread():
            ip = InteriorPoint(problem.nlp, w0, lam_g0, dict(solver_options or {}))
            with interrupt.deferred():  # a signal stops the loop between iterations (it polls)
                return ip.run(int(max_iterations), float(tolerance), printer)


def _push(w, lo, hi, has_l, has_u):
    """IPOPT's start: w moved into the bounds' interior (bound_push, bound_frac)."""
    both = has_l & has_u
    lo0, hi0 = np.where(has_l, lo, 0.0), np.where(has_u, hi, 0.0)
    pl = np.where(has_l, BOUND_PUSH * np.maximum(1.0, np.abs(lo0)), 0.0)
    pu = np.where(has_u, BOUND_PUSH * np.maximum(1.0, np.abs(hi0)), 0.0)
    width = np.where(both, hi0 - lo0, np.inf)
    pl = np.where(both, np.minimum(pl, BOUND_FRAC * width), pl)
    pu = np.where(both, np.minimum(pu, BOUND_FRAC * width), pu)
    w = np.where(has_l, np.maximum(w, lo0 + pl), w)
    return np.where(has_u, np.minimum(w, hi0 - pu), w)


def _to_boundary(dist, step, tau) -> float:
    """The largest α ≤ 1 with dist + α step ≥ (1 − τ) dist (dist > 0)."""
    neg = step < 0
    if not neg.any():
        return 1.0
    return float(min(1.0, np.min(-tau * dist[neg] / step[neg])))


class InteriorPoint:
    """One solve: the scaled problem, the iterate (w, s, λ, z) and the algorithm's state."""

    def __init__(self, nlp, w0, lam_g0, opts: dict):
        self.t0 = time.perf_counter()
        self.nlp, self.num = nlp, nlp.numeric
        self.fn_seconds = 0.0
        lo, hi = nlp.flat(nlp.lbx), nlp.flat(nlp.ubx)
        self.fixed = lo == hi
        self.free = ~self.fixed
        self.lo, self.hi = lo.copy(), hi.copy()
        self.has_l, self.has_u = np.isfinite(lo) & self.free, np.isfinite(hi) & self.free
        self.n, self.m = int(self.free.sum()), nlp.ng
        self.qp = nlp.is_qp
        w = np.asarray(w0, dtype=float).copy()
        w[self.fixed] = lo[self.fixed]
        self.w = _push(w, lo, hi, self.has_l, self.has_u)
        self._evaluate()
        J = self.J
        # rows that no free variable enters (a friction cone where the forces are fixed to zero) are
        # constants: checked once, then left out (their slack would sit on its bound with nothing
        # to move it: measured, luxo-jump's last digits stalled on them)
        self.dead = constant_rows(J, self.free, self.m)
        self.dead_violation = float(
            np.max(np.maximum(nlp.lbg - self.g, 0) + np.maximum(self.g - nlp.ubg, 0), where=self.dead, initial=0.0)
        )
        self.eq = (nlp.lbg == nlp.ubg) | self.dead
        self.ineq = ~self.eq
        # gradient-based scaling (IPOPT's nlp_scaling_method): the objective and each row so that
        # their largest first derivative at the start is at most 100
        self.df, self.dg = gradient_scaling(self.grad, J, self.free, self.m)
        self.lbg, self.ubg = nlp.lbg * self.dg, nlp.ubg * self.dg
        self.sl, self.su = self.lbg[self.ineq].copy(), self.ubg[self.ineq].copy()
        self.s_has_l, self.s_has_u = np.isfinite(self.sl), np.isfinite(self.su)
        h_pattern = self.num.hess_pattern()
        from spacetime.solvers.blocktri import StageKKT

        self.kkt = StageKKT(nlp, self.free, h_pattern, (J.row, J.col))
        self.h_zero = np.zeros(h_pattern[0].size)
        self.s = _push((self.g * self.dg)[self.ineq], self.sl, self.su, self.s_has_l, self.s_has_u)
        self.z_l, self.z_u = self.has_l.astype(float), self.has_u.astype(float)
        self.v_l, self.v_u = self.s_has_l.astype(float), self.s_has_u.astype(float)
        self.mu = float(opts.get("mu_init", 0.1 if self.qp else 1e-2))
        self.lam = np.asarray(lam_g0, float) * self.df / self.dg if lam_g0 is not None else self._least_squares()
        self.filter: list[tuple[float, float]] = []
        self.delta_w_last = 0.0
        self.shortened = 0  # consecutive iterations whose step the line search shortened
        self.watchdog: dict | None = None
        self.note: dict = {}  # what the last iteration did, for the progress rows (as IPOPT prints)
        theta0 = self.theta(self.constraint(self.g, self.s))
        self.theta_max, self.theta_min = 1e4 * max(1.0, theta0), 1e-4 * max(1.0, theta0)

    # ------------------------------------------------------------------ the problem
    def _evaluate(self, derivatives: bool = True):
        t = time.perf_counter()
        self.f, self.g, _ = self.num.fg(self.w)
        if derivatives:
            self.grad = self.num.grad(self.w)
            self.J = self.num.jac_coo(self.w)
        self.fn_seconds += time.perf_counter() - t

    def _values(self, w):
        t = time.perf_counter()
        f, g, _ = self.num.fg(w)
        self.fn_seconds += time.perf_counter() - t
        return f, g

    def _hessian(self, lam):
        t = time.perf_counter()
        H = self.num.hess(self.w, self.df, lam * self.dg)
        self.fn_seconds += time.perf_counter() - t
        return H

    def constraint(self, g, s) -> np.ndarray:
        """The scaled residuals c(w, s): equality rows against their value, inequalities against s."""
        gs = g * self.dg
        c = np.empty(self.m)
        c[self.eq] = gs[self.eq] - self.lbg[self.eq]
        c[self.ineq] = gs[self.ineq] - s
        c[self.dead] = 0.0
        return c

    @staticmethod
    def theta(c) -> float:
        return float(np.abs(c).sum())

    def distances(self, w, s):
        """Distances to the four kinds of bound (1 where there is none)."""
        return (
            np.where(self.has_l, w - np.where(self.has_l, self.lo, 0.0), 1.0),
            np.where(self.has_u, np.where(self.has_u, self.hi, 0.0) - w, 1.0),
            np.where(self.s_has_l, s - np.where(self.s_has_l, self.sl, 0.0), 1.0),
            np.where(self.s_has_u, np.where(self.s_has_u, self.su, 0.0) - s, 1.0),
        )

    def barrier(self, f, w, s) -> float:
        a, b, c, d = self.distances(w, s)
        logs = np.log(a[self.has_l]).sum() + np.log(b[self.has_u]).sum()
        logs += np.log(c[self.s_has_l]).sum() + np.log(d[self.s_has_u]).sum()
        return float(self.df * f - self.mu * logs)

    def _least_squares(self) -> np.ndarray:
        """The first multipliers: min ‖∇f − z + Jᵀλ‖ with the slacks' rows, [I Jᵀ; J −D] with
        D = 0 on equalities and 1 on inequalities; zero when they come out larger than 1000."""
        J = self.J
        self.kkt.fill(self.h_zero, J.data * self.dg[J.row], np.ones(self.nlp.nw), np.where(self.eq, 1e-12, 1.0))
        self.kkt.factorize()
        r_c = np.zeros(self.m)
        r_c[self.ineq] = self.v_l - self.v_u
        r_x = -(self.df * self.grad - self.z_l + self.z_u)
        _, lam = self.kkt.unpack(self.kkt.solve(self.kkt.rhs(r_x, r_c)))
        if not np.all(np.isfinite(lam)) or np.abs(lam).max(initial=0.0) > MULT_INIT_MAX:
            return np.zeros(self.m)
        return lam

    # ------------------------------------------------------------------ optimality
    def errors(self):
        """(E_0, E_μ, primal infeasibility (unscaled), dual infeasibility) of the iterate."""
        a, b, cl, cu = self.distances(self.w, self.s)
        jt_lam = self.J.T @ (self.dg * self.lam)
        dual_w = self.df * self.grad + jt_lam - self.z_l + self.z_u
        dual_w[self.fixed] = 0.0
        dual_s = -self.lam[self.ineq] - self.v_l + self.v_u
        c = self.constraint(self.g, self.s)
        nb = self.n + int(self.ineq.sum())
        zs = np.abs(self.z_l).sum() + np.abs(self.z_u).sum() + np.abs(self.v_l).sum() + np.abs(self.v_u).sum()
        s_d = max(S_MAX, (np.abs(self.lam).sum() + zs) / max(self.m + nb, 1)) / S_MAX
        s_c = max(S_MAX, zs / max(nb, 1)) / S_MAX
        products = [
            (a * self.z_l)[self.has_l],
            (b * self.z_u)[self.has_u],
            (cl * self.v_l)[self.s_has_l],
            (cu * self.v_u)[self.s_has_u],
        ]
        inf_du = max(np.abs(dual_w).max(initial=0.0), np.abs(dual_s).max(initial=0.0))
        inf_c = np.abs(c).max(initial=0.0)

        def e(mu):
            comp = max((np.abs(p - mu).max(initial=0.0) for p in products), default=0.0)
            return max(inf_du / s_d, inf_c, comp / s_c)

        # the primal infeasibility as IPOPT measures it: the rows' residuals (an inequality's against
        # its slack, which keeps within its bounds), unscaled
        return e(0.0), e(self.mu), float(np.abs(c / self.dg).max(initial=0.0)), inf_du / self.df

    # ------------------------------------------------------------------ the Newton step
    def _sigmas(self):
        a, b, cl, cu = self.distances(self.w, self.s)
        sig_w = np.where(self.has_l, self.z_l / a, 0.0) + np.where(self.has_u, self.z_u / b, 0.0)
        sig_s = np.where(self.s_has_l, self.v_l / cl, 0.0) + np.where(self.s_has_u, self.v_u / cu, 0.0)
        return sig_w, np.maximum(sig_s, 1e-300)

    def factorize(self, H, d_x, d_c_base) -> bool:
        """The KKT matrix factorized with the inertia corrected (δ_w, δ_c); False when no δ_w
        up to DELTA_W_MAX gives it. H: the Hessian's upper triangle (CSC) or None (zero)."""
        j_s = self.J.data * self.dg[self.J.row]
        h_vals = self.h_zero if H is None else H.data
        d_c_base = np.where(self.dead, 1.0, d_c_base)  # a constant row: Δλ = 0
        # δ_c on every row from the start (IPOPT's perturb_always_cd): degenerate active sets (a
        # friction cone's two rows and the normal force's bound, all active at zero force) make
        # the rows dependent at the solution without an exactly singular pivot (measured:
        # luxo-jump's last digits stalled, its steps 240 long)
        delta_w, delta_c = 0.0, DELTA_C_BAR * self.mu**KAPPA_C
        self.kkt.fill(h_vals, j_s, d_x, d_c_base + delta_c)
        while True:
            pos, neg, zero = self.kkt.factorize()
            if pos == self.n and neg == self.m and zero == 0:
                break
            if (zero or neg > self.m) and delta_c == 0.0:
                # singular, or more negative eigenvalues than rows: dependent rows (IPOPT's δ_c)
                delta_c = DELTA_C_BAR * self.mu**KAPPA_C
            if delta_w == 0.0:
                last = self.delta_w_last
                delta_w = DELTA_W_FIRST if last == 0.0 else max(DELTA_W_MIN, KAPPA_W_MINUS * last)
            else:
                delta_w *= KAPPA_W_PLUS_FIRST if self.delta_w_last == 0.0 else KAPPA_W_PLUS
            if delta_w > DELTA_W_MAX:
                return False
            self.kkt.refill(d_x + delta_w, d_c_base + delta_c)  # the entries and their scaling kept
        if delta_w > 0.0:
            self.delta_w_last = delta_w
        self.note.setdefault("regularization", delta_w)
        self.matrix = (H, d_x + delta_w, d_c_base + delta_c)
        return True

    def _times(self, dw, dlam) -> tuple[np.ndarray, np.ndarray]:
        """The factorized matrix times (Δw, Δλ) (for iterative refinement)."""
        H, d_x, d_c = self.matrix
        hx = np.zeros(self.nlp.nw) if H is None else upper_times(H, dw)
        top = hx + d_x * dw + self.J.T @ (self.dg * dlam)
        bottom = self.dg * (self.J @ dw) - d_c * dlam
        top[self.fixed] = 0.0
        return top, bottom

    def direction(self, r_x, r_c, r_s, sig_s):
        """(Δw, Δλ, Δs) from the factorized matrix; r_c's inequality rows are c's (the slacks are
        eliminated here). Refined on the residual of the whole system: iterative refinement, and
        where that stalls above GMRES_FROM (the factorization of an ill-conditioned matrix —
        degenerate active sets at small μ — is not accurate enough for it to contract), GMRES
        preconditioned by the factorization (measured on luxo-jump, Hermite–Simpson, 200 steps:
        with refinement alone the iterate stalled at μ = 1e-10; SuperLU's exact steps converged)."""
        rc = r_c.copy()
        rc[self.ineq] = r_c[self.ineq] - r_s / sig_s
        rx = np.where(self.free, r_x, 0.0)
        b = np.concatenate([rx, rc])
        b_max = np.abs(b).max(initial=0.0)

        def bound(x, ratio=REFINE_TOL):  # IPOPT's residual ratio: relative to ‖x‖ + ‖b‖
            return ratio * (min(np.abs(x).max(initial=0.0), 1e6 * b_max) + b_max)

        x = self._solve(b)
        best, best_err = x, np.inf
        for i in range(REFINE_STEPS + 1):
            e = b - self._apply(x)
            err = np.abs(e).max(initial=0.0)
            if err < best_err:
                best, best_err = x, err
            if err <= bound(x) or i == REFINE_STEPS:
                break
            x = x + self._solve(e)
        if best_err > bound(best, GMRES_FROM):
            best = self._gmres(b, best, best_err, bound(best))
        nw = self.nlp.nw
        dw, dlam = best[:nw], best[nw:]
        return dw, dlam, (dlam[self.ineq] - r_s) / sig_s

    def _solve(self, b):
        """The factorization's solution of the packed system [Δw; Δλ] (fixed variables: identity)."""
        nw = self.nlp.nw
        dw, dlam = self.kkt.unpack(self.kkt.solve(self.kkt.rhs(b[:nw], b[nw:])))
        dw[self.fixed] = b[:nw][self.fixed]
        return np.concatenate([dw, dlam])

    def _apply(self, x):
        nw = self.nlp.nw
        top, bottom = self._times(np.where(self.free, x[:nw], 0.0), x[nw:])
        top[self.fixed] = x[:nw][self.fixed]
        return np.concatenate([top, bottom])

    def _gmres(self, b, x0, err0, atol):
        """GMRES (SciPy's) on the packed system, preconditioned by the factorization; the better of
        its answer and x0 (whose largest residual entry is err0)."""
        from scipy.sparse.linalg import LinearOperator, gmres

        n = b.size
        A = LinearOperator((n, n), matvec=self._apply, dtype=float)
        M = LinearOperator((n, n), matvec=self._solve, dtype=float)
        x, _ = gmres(A, b, x0=x0, M=M, rtol=0.0, atol=atol, restart=GMRES_RESTART, maxiter=GMRES_CYCLES)
        err = np.abs(b - self._apply(x)).max(initial=0.0)
        return x if err < err0 else x0

    def longest(self, dw, ds, tau) -> float:
        a, b, cl, cu = self.distances(self.w, self.s)
        return min(
            _to_boundary(a[self.has_l], dw[self.has_l], tau),
            _to_boundary(b[self.has_u], -dw[self.has_u], tau),
            _to_boundary(cl[self.s_has_l], ds[self.s_has_l], tau),
            _to_boundary(cu[self.s_has_u], -ds[self.s_has_u], tau),
        )

    # ------------------------------------------------------------------ an iteration
    def iterate(self) -> str | None:
        """One iteration; None, or why the solve cannot go on."""
        mu, tau = self.mu, max(TAU_MIN, 1 - self.mu)
        a, b, cl, cu = self.distances(self.w, self.s)
        sig_w, sig_s = self._sigmas()
        grad_phi = self.df * self.grad - np.where(self.has_l, mu / a, 0.0) + np.where(self.has_u, mu / b, 0.0)
        grad_phi_s = -np.where(self.s_has_l, mu / cl, 0.0) + np.where(self.s_has_u, mu / cu, 0.0)
        r_s = grad_phi_s - self.lam[self.ineq]
        r_x = -(grad_phi + self.J.T @ (self.dg * self.lam))
        c = self.constraint(self.g, self.s)
        d_c = np.zeros(self.m)
        d_c[self.ineq] = 1.0 / sig_s
        if not self.factorize(self._hessian(self.lam), sig_w, d_c):
            return "the Newton step's matrix could not be made positive on the constraints' null space"
        dw, dlam, ds = self.direction(r_x, -c, r_s, sig_s)
        if self.watchdog is None and self.shortened >= WATCHDOG_TRIGGER:
            self._start_watchdog(c, dw, dlam, ds, grad_phi, grad_phi_s, tau)
        if self.watchdog is not None:
            return self._watchdog_step(dw, dlam, ds, tau)
        step = self.line_search(
            c, dw, dlam, ds, grad_phi, grad_phi_s, tau, lambda r: self.direction(r_x, r, r_s, sig_s)
        )
        if step is None:
            return self.restore(c)
        alpha, dw, dlam, ds, shortened = step
        self.shortened = self.shortened + 1 if shortened else 0
        self.accept(alpha, dw, dlam, ds, tau)
        return None

    # IPOPT's watchdog (Chamberlain et al. 1982; IPOPT's watchdog_shortened_iter_trigger and
    # watchdog_trial_iter_max): after WATCHDOG_TRIGGER shortened steps in a row, full steps are
    # taken without the line search for up to WATCHDOG_TRIALS iterations; if one of them is
    # acceptable against the point where this began, the solve goes on from there, else it goes
    # back to that point and searches along its direction. Measured: arm3-reach, Hermite–Simpson,
    # 200 steps from the 100-step optimum, both interior points crawl for dozens of iterations at
    # ‖c‖ ≈ 1 with steps of 1e-3; IPOPT's third watchdog gets out
    def _merit(self, c, dw, ds, grad_phi, grad_phi_s) -> tuple[float, float, float]:
        """(θ, φ, the barrier objective's slope along the step) at the iterate."""
        slope = float(grad_phi[self.free] @ dw[self.free]) + float(grad_phi_s @ ds)
        return self.theta(c), self.barrier(self.f, self.w, self.s), slope

    def _start_watchdog(self, c, dw, dlam, ds, grad_phi, grad_phi_s, tau) -> None:
        theta, phi, slope = self._merit(c, dw, ds, grad_phi, grad_phi_s)
        self.watchdog = {
            "iterate": (self.w, self.s, self.lam, self.z_l, self.z_u, self.v_l, self.v_u),
            "evaluation": (self.f, self.g, self.grad, self.J),
            "mu": self.mu,
            "filter": list(self.filter),
            "search": (c, dw, dlam, ds, grad_phi, grad_phi_s, tau),
            "reference": (theta, phi, slope, self.longest(dw, ds, tau)),
            "trials": 0,
        }

    def _watchdog_step(self, dw, dlam, ds, tau) -> str | None:
        wd = self.watchdog
        self.note["step"] = "watchdog"
        theta, phi, slope, alpha_test = wd["reference"]
        alpha = self.longest(dw, ds, tau)
        verdict, _, theta_t = self.judge(self.w + alpha * dw, self.s + alpha * ds, alpha_test, theta, phi, slope)
        if verdict:  # progress against the watchdog's reference point: on from here
            self._accepted(verdict, theta, phi, None)
            self.watchdog, self.shortened = None, 0
            self.accept(alpha, dw, dlam, ds, tau)
            return None
        wd["trials"] += 1
        if wd["trials"] <= WATCHDOG_TRIALS and np.isfinite(theta_t):
            self.accept(alpha, dw, dlam, ds, tau)  # tentatively
            return None
        # back to the reference point, and a line search along its direction from half its step
        self.w, self.s, self.lam, self.z_l, self.z_u, self.v_l, self.v_u = wd["iterate"]
        self.f, self.g, self.grad, self.J = wd["evaluation"]
        self.mu, self.filter = wd["mu"], wd["filter"]
        self.watchdog, self.shortened = None, 0
        c, dw, dlam, ds, grad_phi, grad_phi_s, tau = wd["search"]
        step = self.line_search(c, dw, dlam, ds, grad_phi, grad_phi_s, tau, None, skip_first=True)
        if step is None:
            return self.restore(c)
        self.accept(*step[:4], tau)
        return None

    def line_search(self, c, dw, dlam, ds, grad_phi, grad_phi_s, tau, resolve, skip_first=False):
        """(α, Δw, Δλ, Δs, shortened) of the accepted step (a second-order correction may replace
        the direction; ``resolve`` None: none), or None. ``skip_first``: from half the longest step."""
        theta, phi, slope = self._merit(c, dw, ds, grad_phi, grad_phi_s)
        if slope < 0 and theta <= self.theta_min:
            alpha_min = GAMMA_ALPHA * min(
                GAMMA_THETA, GAMMA_PHI * theta / -slope, DELTA * theta**S_THETA / (-slope) ** S_PHI
            )
        elif slope < 0:
            alpha_min = GAMMA_ALPHA * min(GAMMA_THETA, GAMMA_PHI * theta / -slope)
        else:
            alpha_min = GAMMA_ALPHA * GAMMA_THETA
        alpha_max = self.longest(dw, ds, tau)
        alpha, first = (alpha_max / 2, False) if skip_first else (alpha_max, True)
        while alpha >= max(alpha_min, 1e-16):
            verdict, c_t, theta_t = self.judge(self.w + alpha * dw, self.s + alpha * ds, alpha, theta, phi, slope)
            if verdict:
                return (*self._accepted(verdict, theta, phi, (alpha, dw, dlam, ds)), alpha < alpha_max)
            if first and resolve is not None and c_t is not None and theta_t >= theta:
                # second-order corrections: the step again with the trial point's constraint
                # values folded into the right-hand side (IPOPT's, at most MAX_SOC)
                c_soc, theta_old = alpha * c + c_t, theta
                for _ in range(MAX_SOC):
                    dw_c, dl_c, ds_c = resolve(-c_soc)
                    a_c = self.longest(dw_c, ds_c, tau)
                    verdict, c_c, theta_c = self.judge(
                        self.w + a_c * dw_c, self.s + a_c * ds_c, alpha, theta, phi, slope
                    )
                    if verdict:
                        self.note["step"] = "soc"
                        return (*self._accepted(verdict, theta, phi, (a_c, dw_c, dl_c, ds_c)), False)
                    if c_c is None or theta_c > KAPPA_SOC * theta_old:
                        break
                    c_soc, theta_old = a_c * c_soc + c_c, theta_c
            first = False
            alpha /= 2
        return None

    def _accepted(self, verdict, theta, phi, step):
        if verdict == "h":  # not an Armijo step on φ: the filter grows
            self.filter.append(((1 - GAMMA_THETA) * theta, phi - GAMMA_PHI * theta))
        return step

    def judge(self, w_t, s_t, alpha, theta, phi, slope):
        """(verdict, c, θ) of a trial point: "f" (Armijo on φ), "h" (sufficient decrease, the
        filter grows), None (rejected)."""
        f_t, g_t = self._values(w_t)
        if not np.isfinite(f_t) or not np.all(np.isfinite(g_t)):
            return None, None, np.inf
        c_t = self.constraint(g_t, s_t)
        with np.errstate(divide="ignore"):
            theta_t, phi_t = self.theta(c_t), self.barrier(f_t, w_t, s_t)
        if not np.isfinite(phi_t):  # a distance to a bound rounded to zero
            return None, c_t, theta_t
        if theta_t > self.theta_max or any(theta_t >= tj and phi_t >= pj for tj, pj in self.filter):
            return None, c_t, theta_t
        switching = slope < 0 and alpha * (-slope) ** S_PHI > DELTA * theta**S_THETA
        if theta <= self.theta_min and switching:
            return ("f" if phi_t <= phi + ETA_PHI * alpha * slope else None), c_t, theta_t
        if theta_t <= (1 - GAMMA_THETA) * theta or phi_t <= phi - GAMMA_PHI * theta:
            return "h", c_t, theta_t
        return None, c_t, theta_t

    def accept(self, alpha, dw, dlam, ds, tau) -> None:
        """Take the step: the primal one, λ with it, the bound multipliers by their own
        fraction to the boundary, kept within κ_Σ of μ / distance (IPOPT's safeguard)."""
        mu = self.mu
        self.note["alpha_pr"] = float(alpha)
        a, b, cl, cu = self.distances(self.w, self.s)
        steps = [
            (self.z_l, self.has_l, mu / a - self.z_l - self.z_l / a * dw),
            (self.z_u, self.has_u, mu / b - self.z_u + self.z_u / b * dw),
            (self.v_l, self.s_has_l, mu / cl - self.v_l - self.v_l / cl * ds),
            (self.v_u, self.s_has_u, mu / cu - self.v_u + self.v_u / cu * ds),
        ]
        alpha_z = min(_to_boundary(z[h], dz[h], tau) for z, h, dz in steps)
        self.note["alpha_du"] = float(alpha_z)
        self.w = self.w + alpha * dw
        self.s = self.s + alpha * ds
        self.lam = self.lam + alpha * dlam
        new = [np.where(h, z + alpha_z * dz, 0.0) for z, h, dz in steps]
        self._slack_move()
        self._set_bound_multipliers(*new)
        self._evaluate()

    def _slack_move(self) -> None:
        """A distance to a bound that rounding has made (nearly) zero: that bound moves out by
        SLACK_MOVE · max(1, |bound|) (IPOPT's slack move; at a bound of size 1000 the distance
        rounds to zero after a few dozen fraction-to-the-boundary steps)."""
        tiny = np.finfo(float).eps
        for bound, has, dist, side in (
            (self.lo, self.has_l, lambda: self.w - self.lo, -1.0),
            (self.hi, self.has_u, lambda: self.hi - self.w, 1.0),
            (self.sl, self.s_has_l, lambda: self.s - self.sl, -1.0),
            (self.su, self.s_has_u, lambda: self.su - self.s, 1.0),
        ):
            with np.errstate(invalid="ignore"):
                near = has & (dist() <= tiny * np.maximum(1.0, np.abs(np.where(has, bound, 0.0))))
            if near.any():
                bound[near] += side * SLACK_MOVE * np.maximum(1.0, np.abs(bound[near]))

    def _set_bound_multipliers(self, z_l, z_u, v_l, v_u) -> None:
        mu = self.mu
        a, b, cl, cu = self.distances(self.w, self.s)

        def clip(z, h, d):
            return np.where(h, np.clip(z, mu / (KAPPA_SIGMA * d), KAPPA_SIGMA * mu / d), 0.0)

        self.z_l, self.z_u = clip(z_l, self.has_l, a), clip(z_u, self.has_u, b)
        self.v_l, self.v_u = clip(v_l, self.s_has_l, cl), clip(v_u, self.s_has_u, cu)

    def restore(self, c) -> str | None:
        """Where the line search fails: Gauss–Newton steps toward feasibility — the least-norm step
        in the barrier's metric (√μ I + Σ) with J Δw = −c, on the same structure — until a point
        the filter accepts and θ ≤ κ θ_start; None, or why not."""
        self.note["step"] = "restoration"
        theta_start, phi_start = self.theta(c), self.barrier(self.f, self.w, self.s)
        self.filter.append(((1 - GAMMA_THETA) * theta_start, phi_start - GAMMA_PHI * theta_start))
        tau = max(TAU_MIN, 1 - self.mu)
        for _ in range(RESTO_MAX):
            sig_w, sig_s = self._sigmas()
            d_c = np.zeros(self.m)
            d_c[self.ineq] = 1.0 / sig_s
            if not self.factorize(None, sig_w + np.sqrt(self.mu), d_c):
                return "the restoration phase's step matrix is singular"
            r_s = np.zeros(int(self.ineq.sum()))
            dw, _, ds = self.direction(np.zeros(self.nlp.nw), -c, r_s, sig_s)
            alpha, theta = self.longest(dw, ds, tau), self.theta(c)
            while alpha > 1e-12:
                f_t, g_t = self._values(self.w + alpha * dw)
                c_t = self.constraint(g_t, self.s + alpha * ds)
                if np.isfinite(f_t) and self.theta(c_t) < theta:
                    break
                alpha /= 2
            else:
                return "converged to a point of local infeasibility (the restoration phase cannot reduce ‖c‖)"
            self.w, self.s = self.w + alpha * dw, self.s + alpha * ds
            self._set_bound_multipliers(self.z_l, self.z_u, self.v_l, self.v_u)
            self._evaluate()
            c = self.constraint(self.g, self.s)
            theta_t, phi_t = self.theta(c), self.barrier(self.f, self.w, self.s)
            in_filter = any(theta_t >= tj and phi_t >= pj for tj, pj in self.filter)
            if theta_t <= KAPPA_RESTO * theta_start and not in_filter:
                self.lam = self._least_squares()
                return None
        return "the restoration phase did not reach a point the filter accepts"

    # ------------------------------------------------------------------ the loop
    def run(self, max_iterations: int, tol: float, printer) -> SolverResult:
        log, it = [], 0
        outcome, message, success = "iteration_limit", "Maximum_Iterations_Exceeded", False
        if self.dead_violation > tol:
            outcome, message = "infeasible", f"a constant row is violated by {self.dead_violation:.3g}"
            max_iterations = 0
        while True:
            e0, e_mu, inf_pr, inf_du = self.errors()
            row = {"iteration": it, "objective": float(self.f), "inf_pr": inf_pr, "inf_du": float(inf_du)}
            row["elapsed"] = time.perf_counter() - self.t0
            row.update(mu=self.mu, **self.note)
            self.note = {}
            log.append(row)
            printer = show(printer, row)
            if e0 <= tol and inf_pr <= tol:
                outcome, message, success = "solved", "Solve_Succeeded", True
                break
            if it >= max_iterations:
                break
            if interrupt.requested():
                outcome, message = "interrupted", f"Interrupted ({interrupt.name()})"
                break
            # the barrier parameter: decreased while the barrier problem is solved to κ_ε μ
            while self.mu > tol / 10 and e_mu <= KAPPA_EPS * self.mu:
                self.mu = max(tol / 10, min(KAPPA_MU * self.mu, self.mu**THETA_MU))
                self.filter = []
                e_mu = self.errors()[1]
            why = self.iterate()
            if why is not None:
                outcome = "infeasible" if "infeasib" in why else "not_converged"
                message = why
                break
            it += 1
        w = self.w.copy()  # the original bounds honoured (IPOPT's honor_original_bounds)
        w[self.free] = np.clip(
            w[self.free], self.nlp.flat(self.nlp.lbx)[self.free], self.nlp.flat(self.nlp.ubx)[self.free]
        )
        return unscaled_result(self, w, self.z_u - self.z_l, success, outcome, message, it, log)
