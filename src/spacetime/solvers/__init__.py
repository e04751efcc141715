"""The solvers, by name, behind one interface (``base.Solver``): each file of this package is
one solver and registers itself in ``SOLVERS``."""

from __future__ import annotations

from spacetime.core.errors import SolverError
from spacetime.core.registry import import_modules
from spacetime.solvers.base import SOLVERS, Solver, SolverResult, solver
from spacetime.solvers.phase1 import least_violation
from spacetime.solvers.progress import stderr_printer

# blocktri (the block-tridiagonal factorization: numba and its LAPACK bindings, ~0.6 s a process)
# registers no solver: stage-ip and active-set import it when they run
import_modules(__name__, __path__, helpers=("blocktri",))


def get_solver(name: str) -> Solver:
    """The registered solver ``name``; a SolverError naming the choices if there is none."""
    if name not in SOLVERS:
        raise SolverError(f"unknown solver {name!r}; choose one of " + ", ".join(SOLVERS))
    return SOLVERS.get(name)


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
    """Solve the problem's NLP with the solver named ``solver`` from w0 (default: the solver's own
    start, the problem's initial guess for all but "direct"). ``progress``: True (a line per
    iteration on stderr) or a callable receiving each iteration's row."""
    s = get_solver(solver)
    why = s.accepts(problem.nlp)
    if why is not None:
        raise SolverError(why)
    if w0 is None:
        w0 = s.start(problem)
    printer = stderr_printer if progress is True else (progress if callable(progress) else None)
    return s.solve(problem, w0, lam_g0, lam_x0, max_iterations, tolerance, printer, solver_options)


__all__ = ["SOLVERS", "Solver", "SolverResult", "get_solver", "least_violation", "run_solver", "solver"]
