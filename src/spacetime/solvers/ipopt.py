"""IPOPT (with MUMPS), the default: an interior point method for any NLP."""

from __future__ import annotations

import time

from spacetime.solvers.base import Solver, solver
from spacetime.solvers.nlpsol import call_nlpsol, make_nlpsol, run_nlpsol

_OUTCOMES = {
    "Solve_Succeeded": "solved",
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_Iterations_Exceeded": "iteration_limit",
    "Maximum_CpuTime_Exceeded": "iteration_limit",
    "Maximum_WallTime_Exceeded": "iteration_limit",
    "Diverging_Iterates": "diverged",
}


# MUMPS's fill-reducing ordering, chosen by a short trial where it matters. Measured (IPOPT's
# search direction per iteration, one BLAS thread, METIS against AMF): luxo-jump Hermite–Simpson
# 200 / 400 / 600 steps 109 / 462 / 645 ms against 80 / 117 / 139, luxo-soup HS 200 181 / 70,
# luxo-long HS 240 141 / 84, fd 500 77 / 54 — but fd 800 and 1 000 102 / 149 and 98 / 174, a
# periodic biped5-walk fd 640 64 / 197 and HS 320 154 / 778, the humanoid (stages of 100+
# variables) fd 30 97 / 269. No rule of size or representation separates them, so the two are
# tried for a few iterations from the solve's own start and the faster one solves
METIS, AMF, AMD = 5, 2, 0
TRIAL_ORDERS = (METIS, AMF)
TRIAL_ITERATIONS = 1
TRIAL_FROM = 5000  # variables: below, an iteration is a few ms and the trial would cost more than it saves
_ORDER_OF: dict = {}  # a problem's structure → the ordering its trial chose (a sweep's points, a re-solve)


def problem_kind(nlp) -> str:
    """ "qp" (linear constraints, constant Hessian), "coupled" (constraints other than the
    chain's links tie stages together) or "chain"."""
    if nlp.is_qp:
        return "qp"
    return "coupled" if nlp.coupling else "chain"


@solver
class Ipopt(Solver):
    name = "ipopt"
    summary = "interior point with MUMPS, for any NLP (the Python API's default)"

    def auto_choice(self, nlp, steps: int) -> tuple[bool, str]:
        kind = problem_kind(nlp)
        if kind == "qp":
            return True, "a QP: IPOPT solves it in one iteration, and FATROP's setup alone costs more (measured on P1)"
        if kind == "coupled":
            return True, (
                f"constraints tie stages together ({', '.join(sorted(nlp.coupling))}): FATROP takes only one-stage "
                "constraints, and IPOPT was measured faster than FATROP and SQP on these tasks (luxo-jump, N = 100: "
                "0.8 s, J = 22.77 against FATROP's 2.9 s, J = 23.30)"
            )
        return True, (
            "a nonlinear chain: IPOPT was measured faster end to end than FATROP, and to a better optimum "
            "(luxo-jump, N = 100: 0.8 s, J = 22.77 against 2.9 s, J = 23.30)"
        )

    def adaptive_barrier_options(self) -> dict:
        return {"ipopt.mu_strategy": "adaptive"}

    def solve(self, problem, w0, lam_g0, lam_x0, max_iterations, tolerance, printer, solver_options):
        opts = self.options(problem, max_iterations, tolerance, solver_options)
        trial = self._order_trial(problem, opts, w0, lam_g0, lam_x0, max_iterations, solver_options)
        if trial is not None and (trial.success or trial.outcome == "interrupted"):
            return trial  # solved within the trial's iterations, or stopped there
        # IPOPT records its own iterations, so it gets the callback only when something displays
        # them (measured: a Python callback per iteration is 10–15 % of luxo-jump's solve at N = 100)
        result = run_nlpsol(
            problem,
            self.name,
            "ipopt",
            opts,
            w0,
            lam_g0,
            lam_x0,
            printer,
            callback=printer is not None,
            outcome=outcome,
        )
        if trial is not None:
            result.setup_seconds += trial.setup_seconds  # (the trials' time is the solve's)
        return result

    def _order_trial(self, problem, opts, w0, lam_g0, lam_x0, max_iterations, solver_options):
        """Where MUMPS's ordering matters (a nonlinear problem of small stages and TRIAL_FROM
        variables or more, the user naming none) and the start is a solved motion (a refinement's
        coarser optimum, a sweep's neighbour, a re-solve), each of TRIAL_ORDERS runs
        TRIAL_ITERATIONS iterations from it and the faster one is set in ``opts``; remembered for
        the problem's structure. A cold start keeps METIS: its long path is where the ordering's
        pivots also change the optimum (luxo-soup's coarse Hermite–Simpson 100 under AMF: 646
        iterations to a start from which HS 200 ends unresolved at J = 1 576, against 518). Returns the chosen ordering's trial (its result: a solve that ended
        within it is the answer), or None when nothing was tried."""
        nlp = problem.nlp
        small = nlp.is_qp or nlp.nz >= 100 or nlp.nw < TRIAL_FROM or max_iterations < 5 * TRIAL_ITERATIONS
        cold = not getattr(problem, "starts_from_optimum", False)
        # a periodic task ties its last sample to its first: a ring, where METIS always won
        ring = getattr(getattr(problem, "task", None), "periodic_map", None) is not None
        if small or cold or ring or "ipopt.mumps_pivot_order" in (solver_options or {}):
            return None
        key = (
            nlp.nw,
            nlp.ng,
            nlp.nz,
            nlp.S,
            nlp.jac_g_fn.sparsity_out(0).nnz(),
            nlp.hess_triu_fn.sparsity_out(0).nnz(),
        )
        if key in _ORDER_OF:
            opts["ipopt.mumps_pivot_order"] = _ORDER_OF[key]
            return None
        trials, spent = {}, 0.0
        for order in TRIAL_ORDERS:
            t0 = time.perf_counter()
            S = make_nlpsol(
                problem,
                self.name,
                "ipopt",
                {**opts, "ipopt.mumps_pivot_order": order, "ipopt.max_iter": TRIAL_ITERATIONS},
            )
            res = call_nlpsol(S, None, problem, w0, lam_g0, lam_x0, outcome)
            seconds = time.perf_counter() - t0
            spent += seconds
            trials[order] = (seconds, res)
            if res.outcome == "interrupted" or res.success:
                break
        best = min(trials, key=lambda o: trials[o][0])
        opts["ipopt.mumps_pivot_order"] = _ORDER_OF[key] = best
        res = trials[best][1]
        res.setup_seconds = spent
        return res

    def options(self, problem, max_iterations, tolerance, solver_options) -> dict:
        """IPOPT's options for the problem (the user's ``solver_options`` on top)."""
        nlp = problem.nlp
        qp = nlp.is_qp
        opts = {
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
        order = 5 if nlp.nz >= 100 or (not qp and nlp.nw >= 2000) else 0
        opts.update({"ipopt.mumps_pivot_order": order, "ipopt.mumps_scaling": 0, "ipopt.mumps_permuting_scaling": 0})
        if not qp:
            # a smaller first barrier parameter than IPOPT's 0.1 (measured on luxo-jump, N = 100:
            # 131 iterations to J = 23.30 at 0.1, 67 to a better optimum, J = 22.77, at 0.01)
            opts["ipopt.mu_init"] = 1e-2
        else:
            # a QP: the least-squares multiplier estimate (one more factorization) buys nothing;
            # on nonlinear problems it does (P2 lands in far poorer optima without it)
            opts["ipopt.constr_mult_init_max"] = 0.0
        if nlp.linear_constraints:
            opts["ipopt.jac_c_constant"] = "yes"
            opts["ipopt.jac_d_constant"] = "yes"
        if nlp.constant_hessian:
            opts["ipopt.hessian_constant"] = "yes"
        opts.update(solver_options or {})
        return opts


def outcome(status: str, success: bool) -> str:
    """The contract's word for IPOPT's return status."""
    return _OUTCOMES.get(status, "not_converged")
