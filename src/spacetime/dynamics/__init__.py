"""Equations of motion, symbolic (CasADi SX) and numeric. No time grids, no tasks."""

from spacetime.dynamics.equations import (
    generalized_force_expr,
    inverse_dynamics,
    inverse_dynamics_expr,
)

__all__ = ["generalized_force_expr", "inverse_dynamics", "inverse_dynamics_expr"]
