"""The solvers, by name: IPOPT, SQP (CasADi's sqpmethod), FATROP, and "direct" (an equality-
constrained convex QP solved by one factorization of its KKT system), with one interface."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from spacetime.errors import SolverError

SOLVERS = ("ipopt", "sqp", "fatrop", "direct")


@dataclass
class SolverResult:
    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    success: bool  # the solver itself reports success (not "acceptable")
    outcome: str  # solved | infeasible | iteration_limit | diverged | not_converged (solver's word)
    message: str  # the solver's own return status
    iterations: int
    log: list = field(default_factory=list)
    setup_seconds: float = 0.0
    solve_seconds: float = 0.0
    # of solve_seconds: evaluating the NLP's functions (f, g and their derivatives, from the
    # solver's own timers) — the rest is the solver's linear algebra and bookkeeping
    function_seconds: float | None = None


class _Progress(ca.Callback):
    """Called by the solver after every iteration: records objective and primal infeasibility,
    and, when a printer is attached, the dual infeasibility ‖∇f + Jᵀλ_g + λ_x‖∞ (unscaled: one
    gradient and one Jacobian evaluation more per iteration) and hands the row to the printer."""

    def __init__(self, nlp, printer):
        ca.Callback.__init__(self)
        self.nlp = nlp
        self.nw, self.ng = nlp.nw, nlp.ng
        self.lbg, self.ubg = nlp.lbg, nlp.ubg
        self.printer = printer
        self.rows: list[dict] = []
        self.t0 = time.perf_counter()
        self.construct("progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nw)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        f = float(arg[1])
        g = np.asarray(arg[2]).ravel()
        inf_pr = float(np.max(np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0), initial=0.0))
        row = {"iteration": len(self.rows), "objective": f, "inf_pr": inf_pr, "elapsed": time.perf_counter() - self.t0}
        if self.printer is not None:
            x = np.asarray(arg[0]).ravel()
            grad = np.asarray(self.nlp.grad_f_fn(x, [])[1]).ravel()
            jac = self.nlp.jac_g_fn(x, [])[1]
            lam_g = np.asarray(arg[4]).ravel()
            lam_x = np.asarray(arg[3]).ravel()
            r = grad + np.asarray(ca.mtimes(jac.T, ca.DM(lam_g))).ravel() + lam_x
            row["inf_du"] = float(np.max(np.abs(r), initial=0.0))
        self.rows.append(row)
        self.printer = _show(self.printer, row)
        return [0]


def _show(printer, row: dict):
    """Hand the row to the printer; the printer, or None once its output has gone away (stderr
    piped into a program that stopped reading: the solve goes on without the display, where the
    error would have stopped the solver)."""
    if printer is None:
        return None
    try:
        printer(row)
    except OSError:
        return None
    return printer


def stderr_printer(row: dict) -> None:
    """One plain line per iteration on stderr (the display when stderr is not a terminal)."""
    if row["iteration"] == 0:
        print(f"{'iter':>5} {'objective':>14} {'inf_pr':>10} {'inf_du':>10} {'time s':>8}", file=sys.stderr)
    du = row.get("inf_du")
    print(
        f"{row['iteration']:5d} {row['objective']:14.7g} {row['inf_pr']:10.2e} "
        f"{du if du is not None else float('nan'):10.2e} {row['elapsed']:8.3f}",
        file=sys.stderr,
        flush=True,
    )


def _outcome_ipopt(status: str) -> str:
    return {
        "Solve_Succeeded": "solved",
        "Infeasible_Problem_Detected": "infeasible",
        "Maximum_Iterations_Exceeded": "iteration_limit",
        "Maximum_CpuTime_Exceeded": "iteration_limit",
        "Maximum_WallTime_Exceeded": "iteration_limit",
        "Diverging_Iterates": "diverged",
    }.get(status, "not_converged")


def _outcome_generic(status: str, success: bool) -> str:
    s = status.lower()
    if success:
        return "solved"
    if "infeasib" in s:
        return "infeasible"
    if "max" in s and "iter" in s:
        return "iteration_limit"
    if "diverg" in s:
        return "diverged"
    return "not_converged"


def run_solver(
    problem,
    solver: str = "ipopt",
    w0=None,
    lam_g0=None,
    lam_x0=None,
    max_iterations: int = 1000,
    tolerance: float = 1e-9,
    progress=None,
    solver_options: dict | None = None,
) -> SolverResult:
    """Solve the problem's NLP from w0 (default: the problem's initial guess)."""
    if solver not in SOLVERS:
        raise SolverError(f"unknown solver {solver!r}; choose one of " + ", ".join(SOLVERS))
    nlp = problem.nlp
    if solver == "fatrop" and nlp.coupling:
        raise SolverError(
            "FATROP needs every constraint but the chain's links to involve one stage; this task's "
            + ", ".join(sorted(nlp.coupling))
            + ' constraints tie stages together (contact sticking, periodicity, free timing): use solver "ipopt"'
        )
    if w0 is None:
        w0 = problem.initial_guess()
    printer = stderr_printer if progress is True else (progress if callable(progress) else None)
    if solver == "direct":
        res = solve_direct(problem, w0)
        for row in res.log:  # its one step, shown as the iterative solvers show theirs
            printer = _show(printer, {**row, "elapsed": res.solve_seconds * row["iteration"]})
        return res
    # FATROP's CasADi interface calls no iteration callback: no live progress, no log. IPOPT
    # records its own iterations, so it gets the callback only when something displays them
    # (measured: a Python callback per iteration is 10–15 % of luxo-jump's solve at N = 100)
    wants_cb = solver == "sqp" or (solver == "ipopt" and printer is not None)
    cb = _Progress(nlp, printer) if wants_cb else None
    if solver == "fatrop" and printer is not None:
        print("(FATROP reports no per-iteration progress; the result follows when it is done)", file=sys.stderr)
    # no multipliers for parameters (there are none) and no clipping pass afterwards: each cost
    # a derivative of the whole mapped graph at setup (0.9 s of 1.4 s at N = 100 000)
    base = {"print_time": False, "calc_lam_p": False, "bound_consistency": False}
    if cb is not None:
        base["iteration_callback"] = cb
    t0 = time.perf_counter()
    if solver == "ipopt":
        opts = {
            **base,
            "grad_f": nlp.grad_f_fn,
            "jac_g": nlp.jac_g_fn,
            "hess_lag": nlp.hess_triu_fn,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": tolerance,
            "ipopt.constr_viol_tol": tolerance,
            "ipopt.max_iter": int(max_iterations),
            "ipopt.mumps_mem_percent": 5,
        }
        # measured: MUMPS's default ordering and scaling cost 0.7 s of a 1-iteration P1 solve at
        # N = 10 000 and 8 s at 100 000; AMD without scaling takes 0.2 s and 3 s, and leaves the
        # iterates of P2 (arm3-reach, N = 100 … 400) as they were. Stages of 100+ variables
        # (the humanoid: 170) have dense blocks, where METIS halves MUMPS's time (measured). So does
        # every nonlinear contact task of a few thousand unknowns: solve seconds with METIS vs AMD,
        # same iterations — luxo-jump N = 1 000 5.3 vs 10.4, luxo-soup 7.2 vs 12.7, luxo-long 2.2
        # vs 4.4, luxo-ski 1.0 vs 1.5, biped5-bear 0.37 vs 0.75; arm3-reach (900 unknowns) 0.13
        # vs 0.11, and P1's QP at N = 100 000 stays fastest with AMD
        qp = nlp.linear_constraints and nlp.constant_hessian
        order = 5 if nlp.nz >= 100 or (not qp and nlp.nw >= 2000) else 0
        opts.update({"ipopt.mumps_pivot_order": order, "ipopt.mumps_scaling": 0, "ipopt.mumps_permuting_scaling": 0})
        if not (nlp.linear_constraints and nlp.constant_hessian):
            # a smaller first barrier parameter than IPOPT's 0.1 (measured on luxo-jump, N = 100:
            # 131 iterations to J = 23.30 at 0.1, 67 to a better optimum, J = 22.77, at 0.01)
            opts["ipopt.mu_init"] = 1e-2
        if nlp.linear_constraints and nlp.constant_hessian:
            # a QP: the least-squares multiplier estimate (one more factorization) buys nothing;
            # on nonlinear problems it does (P2 lands in far poorer optima without it)
            opts["ipopt.constr_mult_init_max"] = 0.0
        if nlp.linear_constraints:
            opts["ipopt.jac_c_constant"] = "yes"
            opts["ipopt.jac_d_constant"] = "yes"
        if nlp.constant_hessian:
            opts["ipopt.hessian_constant"] = "yes"
    elif solver == "sqp":
        opts = {
            **base,
            "jac_fg": nlp.jac_fg_fn,
            "hess_lag": nlp.hess_full_fn,
            "qpsol": "qrqp",
            "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False},
            "max_iter": int(max_iterations),
            "tol_pr": tolerance,
            "tol_du": tolerance,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "error_on_fail": False,
        }
    else:
        opts = {
            **base,
            "structure_detection": "manual",
            "N": nlp.S - 1,
            "nx": [problem.tr.nx] * nlp.S,
            "nu": [nlp.nz - problem.tr.nx] * (nlp.S - 1) + [0],
            "ng": nlp.stage_path_rows(),
            "expand": True,
            "fatrop": {"print_level": 0, "max_iter": int(max_iterations), "tol": tolerance},
        }
    opts.update(solver_options or {})
    try:
        plugin = {"sqp": "sqpmethod"}.get(solver, solver)
        S = ca.nlpsol("spacetime", plugin, {"x": nlp.w, "f": nlp.f, "g": nlp.g}, opts)
    except RuntimeError as e:
        raise SolverError(f"could not start {solver}: {_first_error_line(str(e))}") from e
    t1 = time.perf_counter()
    args = {"x0": w0, "lbg": nlp.lbg, "ubg": nlp.ubg, "lbx": nlp.flat(nlp.lbx), "ubx": nlp.flat(nlp.ubx)}
    if lam_g0 is not None:
        args["lam_g0"] = lam_g0
    if lam_x0 is not None:
        args["lam_x0"] = lam_x0
    r = S(**args)
    t2 = time.perf_counter()
    st = S.stats()
    status = str(st.get("return_status", "unknown"))
    if solver == "fatrop":  # its return_status is a number; the unified one is a word
        status = str(st.get("unified_return_status", status))
    success = bool(st.get("success", False)) and status not in ("Solved_To_Acceptable_Level",)
    outcome = _outcome_ipopt(status) if solver == "ipopt" else _outcome_generic(status, success)
    log = []
    its = st.get("iterations")
    if isinstance(its, dict) and "obj" in its:
        n = len(its["obj"])
        for i in range(n):
            log.append(
                {
                    "iteration": i,
                    "objective": float(its["obj"][i]),
                    "inf_pr": float(its["inf_pr"][i]) if "inf_pr" in its else None,
                    "inf_du": float(its["inf_du"][i]) if "inf_du" in its else None,
                }
            )
    elif cb is not None:
        log = [{k: r_[k] for k in ("iteration", "objective", "inf_pr")} | {"inf_du": None} for r_ in cb.rows]
    iterations = int(st.get("iter_count", max(len(log) - 1, 0)))
    fn_keys = [k for k in st if k.startswith("t_wall_nlp_")]
    function_seconds = float(sum(st[k] for k in fn_keys)) if fn_keys else None
    return SolverResult(
        w=np.asarray(r["x"]).ravel(),
        lam_g=np.asarray(r["lam_g"]).ravel(),
        lam_x=np.asarray(r["lam_x"]).ravel(),
        success=success and outcome == "solved",
        outcome=outcome,
        message=status,
        iterations=iterations,
        log=log,
        setup_seconds=t1 - t0,
        solve_seconds=t2 - t1,
        function_seconds=function_seconds,
    )


def _first_error_line(text: str) -> str:
    lines = [ln for ln in text.splitlines() if ln.strip() and "Error in Function" not in ln]
    return lines[0].split(": ", 1)[-1] if lines else text


def least_violation(
    problem, w0, max_iterations: int = 500, max_seconds: float = 30.0
) -> tuple[float, np.ndarray] | None:
    """Phase-1 check: how close can any decision vector come to meeting every constraint?
    Solves min ½‖e‖² + ½ ρ‖w − w0‖² subject to lbg ≤ g(w) + e ≤ ubg and the variable bounds (a
    tiny ρ keeps directions that no constraint sees well-posed). A positive optimum proves
    (locally) that the task is infeasible. Returns (max |e|, |e| per row), or None when this
    check itself does not converge (within max_iterations and max_seconds)."""
    nlp = problem.nlp
    nw, ng = nlp.nw, nlp.ng
    # the proximity term's price shows up as violation, growing with the grid: measured on P1 with a
    # constraint stated twice (feasible) from a zero start, ρ = 1e-8 left 6.9e-6 / 6.5e-5 / 1.9e-4
    # at N = 50 / 500 / 2 000 (the last two above the 10 × TOLERANCE that says "infeasible"),
    # ρ = 1e-12 leaves 6.9e-10 / 6.7e-9 / 2.7e-8; a contradictory pair (x = 0.5 and 0.6) still 0.05
    rho = 1e-12
    x = ca.MX.sym("x", nw + ng)
    w, e = x[:nw], x[nw:]
    p = ca.MX.sym("p", 0)
    g_w, J_w = nlp.jac_g_fn(w, p)
    g = g_w + e
    f = 0.5 * ca.sumsqr(e) + 0.5 * rho * ca.sumsqr(w - w0)
    J = ca.horzcat(J_w, ca.MX(ca.DM.eye(ng)))
    grad = ca.vertcat(rho * (w - w0), e)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    H = nlp.hess_triu_fn(w, p, 0, lam_g)
    H = ca.diagcat(H + lam_f * rho * ca.MX(ca.DM.eye(nw)), lam_f * ca.MX(ca.DM.eye(ng)))
    opts = {
        "print_time": False,
        "grad_f": ca.Function("g", [x, p], [f, grad], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("j", [x, p], [g, J], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(
            "h", [x, p, lam_f, lam_g], [ca.triu(H)], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
        ),
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": max_iterations,
        "ipopt.max_wall_time": float(max_seconds),
        "ipopt.tol": 1e-10,
        "ipopt.mumps_mem_percent": 5,
    }
    S = ca.nlpsol("phase1", "ipopt", {"x": x, "f": f, "g": g}, opts)
    g0 = np.asarray(nlp.fg_fn(w0)[1]).ravel()
    e0 = np.clip(g0, nlp.lbg, nlp.ubg) - g0
    lbx = np.concatenate([nlp.flat(nlp.lbx), np.full(ng, -np.inf)])
    ubx = np.concatenate([nlp.flat(nlp.ubx), np.full(ng, np.inf)])
    r = S(x0=np.concatenate([np.clip(w0, lbx[:nw], ubx[:nw]), e0]), lbg=nlp.lbg, ubg=nlp.ubg, lbx=lbx, ubx=ubx)
    if not S.stats().get("success", False):
        return None
    e_opt = np.abs(np.asarray(r["x"]).ravel()[nw:])
    return float(e_opt.max(initial=0.0)), e_opt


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


def solve_direct(problem, w0) -> SolverResult:
    """An equality-constrained QP, min ½ wᵀHw + cᵀw s.t. Jw = b, in one step: the KKT system
    [H Jᵀ; J 0] [Δw; λ] = [−∇f(w0); b − g(w0)] with rows and columns ordered stage by stage (each
    stage's variables, then its constraint rows: a banded matrix whose LU keeps to the band),
    factorized once by SuperLU, plus one step of iterative refinement; the step's KKT residual is
    checked. The objective's Hessian must be positive semidefinite (checked on each stage block),
    so the solution is the global minimum."""
    nlp = problem.nlp
    why = direct_refusal(nlp)
    if why is not None:
        raise SolverError(
            f'solver "direct" solves equality-constrained QPs; this task\'s NLP is not one ({why}): use "ipopt"'
        )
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
    _require_convex(num)
    resid = g0 - nlp.lbg
    dw, lam_g, lam_x = _superlu_step(nlp, Hu, J, grad0, resid, fixed)
    # the KKT residual of the step, unscaled: H Δw + ∇f + Jᵀλ + λ_x (a QP's ∇f(w0 + Δw) + Jᵀλ + λ_x)
    # and J Δw + g − b
    r1 = _sym_times(Hu, dw) + grad0 + J.T @ lam_g + lam_x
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
        g = grad0 + _sym_times(Hu, dw) + J.T @ lam_g
        lam_x[fixed] = -g[fixed]
    return dw, lam_g, lam_x


def _sym_times(Hu, x: np.ndarray) -> np.ndarray:
    """H x for the symmetric H whose upper triangle is Hu."""
    return Hu @ x + Hu.T @ x - Hu.diagonal() * x


def _require_convex(num) -> None:
    """Raise unless every stage block of the objective's Hessian is positive semidefinite (their
    sum, the Hessian, then is too). A QP's blocks depend only on the stage's parameters (its
    quadrature weight …): one block per distinct parameter vector is checked."""
    nz = num.nlp.nz
    for grp, kernels in zip(num.groups, num.nlp._kernels):
        if not grp["has"]["hess"] or not grp["env"]["objs"]:
            continue
        env = grp["env"]
        params = grp["params"]
        reps = _distinct_rows(params) if params.shape[1] else np.zeros((1, 0))
        n = reps.shape[0]
        vals = kernels[3](np.zeros((nz, n)), np.zeros((nz, n)), reps.T, np.zeros((grp["m"], n)), np.ones((1, n)))
        r, c = env["places"]["h_local"]
        for v in np.asarray(vals).reshape(-1, n).T:
            M = np.zeros((2 * nz, 2 * nz))
            M[r, c] = v
            M = M + M.T - np.diag(np.diag(M))
            ev = np.linalg.eigvalsh(M)
            if ev.size and ev[0] < -1e-9 * max(1.0, float(np.abs(ev).max())):
                name = ", ".join(b.name for b in env["objs"])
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
