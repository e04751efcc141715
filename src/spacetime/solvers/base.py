"""What every solver is: a class that says whether it accepts a problem's NLP, and solves it.

A solver is one file in this package: a ``Solver`` subclass decorated with ``@solver``. The
registry ``SOLVERS`` is what the command line, the scene schema and ``solver="auto"`` read.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from spacetime.core.registry import Registry

SOLVERS: Registry = Registry("solver")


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


class Solver(ABC):
    """One solver. Subclasses set ``name`` and implement ``solve``; the rest has defaults.

    * ``stage_local``: the solver needs every constraint but the chain's links written on one
      stage's variables (``Problem(stage_local=True)``: contact sticking through the chain link).
    * ``diagnose``: a failed solve that ends infeasible runs the phase-1 check.
    """

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""  # one line for `spacetime solvers`
    stage_local: ClassVar[bool] = False
    diagnose: ClassVar[bool] = True

    def accepts(self, nlp) -> str | None:
        """Why this solver cannot take the NLP, or None when it can."""
        return None

    def auto_choice(self, nlp, steps: int) -> tuple[bool, str] | None:
        """What ``solver="auto"`` should know of this solver for the NLP: (True, why) to pick it,
        (False, why) when it could take the NLP but is measured slower here, None when it has
        nothing to say. Asked only of solvers that accept the NLP; the first one (in registry
        order) that says True is picked."""
        return None

    def start(self, problem) -> np.ndarray:
        """The start of a solve without a guess motion."""
        return problem.initial_guess()

    def adaptive_barrier_options(self) -> dict:
        """The solver's options for an adaptive barrier, where that was measured faster: refining a
        free-floating 3D character's motion from a coarse grid, every solve of a motion-capture task
        (``pipeline.solve._start``), the editor's first attempt on large blocks (``pipeline.resolve``)."""
        return {}

    @abstractmethod
    def solve(
        self, problem, w0, lam_g0, lam_x0, max_iterations: int, tolerance: float, printer, solver_options: dict
    ) -> SolverResult:
        """Solve the problem's NLP from w0 (and multipliers, where given)."""


def solver(cls: type[Solver]) -> type[Solver]:
    """Register a solver class (one instance) under its ``name``."""
    SOLVERS.add(cls.name, cls())
    return cls


def unscaled_result(ip, w, lam_x_scaled, success: bool, outcome: str, message: str, iterations: int, log):
    """The SolverResult of a solve on the scaled problem (``ip``: its ``lam``, ``dg``, ``df``, the
    last ``grad`` and ``J``, ``fixed``, ``t0``, ``fn_seconds``): the multipliers unscaled, a fixed
    variable's closing its stationarity row."""
    lam_g = ip.lam * ip.dg / ip.df
    lam_x = lam_x_scaled / ip.df
    full = ip.grad + ip.J.T @ lam_g
    lam_x[ip.fixed] = -full[ip.fixed]
    return SolverResult(
        w=w,
        lam_g=lam_g,
        lam_x=lam_x,
        success=success,
        outcome=outcome,
        message=message,
        iterations=iterations,
        log=log,
        solve_seconds=time.perf_counter() - ip.t0,
        function_seconds=ip.fn_seconds,
    )


# IPOPT's nlp_scaling_max_gradient: the scaled objective's and rows' largest first derivative at
# the start
SCALING_MAX_GRADIENT = 100.0


def gradient_scaling(grad, J, free, m: int) -> tuple[float, np.ndarray]:
    """IPOPT's gradient-based scaling (its nlp_scaling_method) at the start: (df, dg) scaling the
    objective and each of the m rows so that their largest first derivative on the free
    variables is at most SCALING_MAX_GRADIENT (J: the rows' Jacobian, COO)."""
    df = min(1.0, SCALING_MAX_GRADIENT / max(np.abs(grad[free]).max(initial=0.0), 1e-300))
    row_max = np.zeros(m)
    np.maximum.at(row_max, J.row, np.abs(J.data))
    return df, np.minimum(1.0, SCALING_MAX_GRADIENT / np.maximum(row_max, 1e-300))


def constant_rows(J, free, m: int) -> np.ndarray:
    """The rows no free variable enters (a friction cone where the forces are held at zero)."""
    return np.bincount(J.row[free[J.col]], minlength=m) == 0
