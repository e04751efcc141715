"""FATROP: a structure-exploiting interior point method for optimal control (a Riccati
recursion over the stages); it needs every constraint but the chain's links on one stage."""

from __future__ import annotations

from spacetime.solvers.base import Solver, solver
from spacetime.solvers.nlpsol import note_no_progress, run_nlpsol

# FATROP's stopping test is unscaled (IPOPT's, which `tolerance` is meant for, divides the dual
# infeasibility by the multipliers' size). Measured on luxo-jump, fd, N = 100: FATROP's iterate
# reaches IPOPT's optimum (J = 85.1597 against 85.1596) by iteration 79, then its dual
# infeasibility stays at 3e-6 (1e-8 of the gradient) with full steps, so a tolerance of 1e-9
# ran to the iteration limit (400: "not converged"; this was the 220–460 iterations noted
# before). Below 1e-6 it is never asked for less; every solve's residuals are checked to 1e-6
# unscaled afterwards in any case. A QP keeps the tolerance asked for: its Newton steps are exact
# and FATROP reaches 1e-9 on P1 (with the floor, the B-spline's force was 8e-5 N off the analytic
# optimum instead of 1e-7).
TOLERANCE_FLOOR = 1e-6


@solver
class Fatrop(Solver):
    name = "fatrop"
    summary = "a structure-exploiting interior point (Riccati over the stages); one-stage constraints only"
    stage_local = True

    def accepts(self, nlp) -> str | None:
        if nlp.coupling:
            return (
                "FATROP needs every constraint but the chain's links to involve one stage; this task's "
                + ", ".join(sorted(nlp.coupling))
                + ' constraints tie stages together (contact sticking, periodicity, free timing): use solver "ipopt"'
            )
        return None

    def solve(self, problem, w0, lam_g0, lam_x0, max_iterations, tolerance, printer, solver_options):
        nlp = problem.nlp
        nx = problem.tr.nx
        tol = tolerance if nlp.is_qp else max(tolerance, TOLERANCE_FLOOR)
        opts = {
            "structure_detection": "manual",
            "N": nlp.S - 1,
            "nx": [nx] * nlp.S,
            "nu": [nlp.nz - nx] * (nlp.S - 1) + [0],
            "ng": nlp.stage_path_rows(),
            "expand": True,
            "fatrop": {"print_level": 0, "max_iter": int(max_iterations), "tol": tol},
            **(solver_options or {}),
        }
        # FATROP's CasADi interface calls no iteration callback: no live progress, no log
        note_no_progress("FATROP", printer)
        return run_nlpsol(
            problem,
            self.name,
            "fatrop",
            opts,
            w0,
            lam_g0,
            lam_x0,
            printer,
            callback=False,
            status_key="unified_return_status",
        )
