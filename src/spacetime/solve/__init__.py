"""Assembling and solving: stage-wise NLPs, solvers by name, initial guesses."""

from spacetime.solve.problem import DerivativeCheck, JacobianPattern, Problem, build_problem, constraint_residuals
from spacetime.solve.run import SOLVER_CHOICES, choose_solver, solve_task
from spacetime.solve.solvers import SOLVERS

__all__ = [
    "constraint_residuals",
    "DerivativeCheck",
    "JacobianPattern",
    "Problem",
    "SOLVERS",
    "SOLVER_CHOICES",
    "choose_solver",
    "build_problem",
    "solve_task",
]
