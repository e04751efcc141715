"""Task → problem → solver → Motion: continuation, the automatic solver choice, the status the
output contract defines."""

from spacetime.pipeline.choice import choose_solver, solver_choices
from spacetime.pipeline.solve import solve_task

__all__ = ["choose_solver", "solve_task", "solver_choices"]
