"""Task → problem → solver → Motion: continuation, the automatic solver choice, the status the
output contract defines."""

from spacetime.pipeline.choice import SOLVER_CHOICES, choose_solver
from spacetime.pipeline.solve import solve_task

__all__ = ["SOLVER_CHOICES", "choose_solver", "solve_task"]
