"""From a task to a stage NLP: the representation's chain, the dynamics at every sample, each
constraint and objective term as blocks; the initial guess and the residuals of a motion."""

from spacetime.formulation.inspection import DerivativeCheck, JacobianPattern
from spacetime.formulation.problem import Problem, build_problem, constraint_residuals

__all__ = ["DerivativeCheck", "JacobianPattern", "Problem", "build_problem", "constraint_residuals"]
