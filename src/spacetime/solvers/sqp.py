"""SQP: CasADi's sqpmethod with its dense active-set QP solver (qrqp); for small problems, and
the one solver that starts from the previous multipliers too."""

from __future__ import annotations

from spacetime.solvers.base import Solver, solver
from spacetime.solvers.nlpsol import run_nlpsol


@solver
class Sqp(Solver):
    name = "sqp"
    summary = "sequential QP (CasADi's sqpmethod, qrqp); small problems, warm starts with multipliers"

    def solve(self, problem, w0, lam_g0, lam_x0, max_iterations, tolerance, printer, solver_options):
        nlp = problem.nlp
        opts = {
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
            **(solver_options or {}),
        }
        return run_nlpsol(problem, self.name, "sqpmethod", opts, w0, lam_g0, lam_x0, printer, callback=True)
