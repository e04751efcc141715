"""FATROP: a structure-exploiting interior point method for optimal control (a Riccati
recursion over the stages); it needs every constraint but the chain's links on one stage."""

from __future__ import annotations

from spacetime.solvers.base import Solver, solver
from spacetime.solvers.nlpsol import note_no_progress, run_nlpsol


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
        opts = {
            "structure_detection": "manual",
            "N": nlp.S - 1,
            "nx": [nx] * nlp.S,
            "nu": [nlp.nz - nx] * (nlp.S - 1) + [0],
            "ng": nlp.stage_path_rows(),
            "expand": True,
            "fatrop": {"print_level": 0, "max_iter": int(max_iterations), "tol": tolerance},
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
