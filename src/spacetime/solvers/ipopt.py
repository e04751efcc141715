"""IPOPT (with MUMPS), the default: an interior point method for any NLP."""

from __future__ import annotations

from spacetime.solvers.base import Solver, solver
from spacetime.solvers.nlpsol import run_nlpsol

_OUTCOMES = {
    "Solve_Succeeded": "solved",
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_Iterations_Exceeded": "iteration_limit",
    "Maximum_CpuTime_Exceeded": "iteration_limit",
    "Maximum_WallTime_Exceeded": "iteration_limit",
    "Diverging_Iterates": "diverged",
}


# MUMPS's fill-reducing ordering. Measured (IPOPT's search direction per iteration, one BLAS
# thread, METIS against AMF): luxo-jump Hermite–Simpson 200 / 400 / 600 steps 109 / 462 / 645 ms
# against 80 / 117 / 139, luxo-soup HS 200 181 / 70, luxo-long HS 240 141 / 84, luxo-jump-muscles
# HS 200 100 / 66, arm3-reach HS 400 46 / 41 — but on finite differences luxo-jump fd 500 77 / 54
# and fd 800, 1 000 102 / 149, 98 / 174, a periodic gait (its last sample tied to its first: a
# ring) biped5-walk fd 640 64 / 197 and HS 320 154 / 778, the humanoid (stages of 100+ variables)
# fd 30 97 / 269. So AMF on a Hermite–Simpson grid of small stages that is not periodic, METIS on
# the other large ones — from a solved start only: on a long path from a guess the pivots change
# the optimum as well as the time (luxo-soup's coarse HS 100 solved cold under AMF went to a start
# from which its 200 steps ended unresolved at J = 1 576, against METIS's J = 518)
METIS, AMF, AMD = 5, 2, 0


def amf_suits(problem) -> bool:
    """AMF's case among the measurements above: a nonlinear Hermite–Simpson problem of small
    stages and 5 000+ variables, not periodic, started from a solved motion (a refinement's
    coarser optimum, continuation's fine grid, a sweep's neighbour, a re-solve)."""
    nlp, tr, task = problem.nlp, getattr(problem, "tr", None), getattr(problem, "task", None)
    return (
        not nlp.is_qp
        and nlp.nz < 100
        and nlp.nw >= 5000
        and getattr(tr, "samples_per_step", 1) == 2
        and getattr(task, "periodic_map", None) is None
        and getattr(problem, "starts_from_optimum", False)
    )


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
        # IPOPT records its own iterations, so it gets the callback only when something displays
        # them (measured: a Python callback per iteration is 10–15 % of luxo-jump's solve at N = 100)
        return run_nlpsol(
            problem,
            self.name,
            "ipopt",
            self.options(problem, max_iterations, tolerance, solver_options),
            w0,
            lam_g0,
            lam_x0,
            printer,
            callback=printer is not None,
            outcome=outcome,
        )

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
        order = METIS if nlp.nz >= 100 or (not qp and nlp.nw >= 2000) else AMD
        if order == METIS and amf_suits(problem):
            order = AMF  # (the measurements above METIS, AMF and AMD)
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
