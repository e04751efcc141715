"""Equations of motion, symbolic (CasADi SX) and numeric. No time grids, no tasks."""

from spacetime.dynamics.equations import actuator_force_expr, generalized_force_expr, inverse_dynamics_expr
from spacetime.dynamics.tools import (
    IKResult,
    Simulation,
    actuator_controls,
    forward_dynamics,
    forward_kinematics,
    ground_forces,
    inverse_dynamics,
    inverse_kinematics,
    mass_matrix,
    motion_controls,
    nearest_pose,
    place_on_ground,
    point_jacobian,
    root_residual,
    simulate,
    tangent_derivatives,
)

__all__ = [
    "actuator_controls",
    "actuator_force_expr",
    "IKResult",
    "Simulation",
    "forward_dynamics",
    "forward_kinematics",
    "ground_forces",
    "generalized_force_expr",
    "inverse_dynamics",
    "inverse_dynamics_expr",
    "inverse_kinematics",
    "nearest_pose",
    "place_on_ground",
    "mass_matrix",
    "motion_controls",
    "point_jacobian",
    "root_residual",
    "simulate",
    "tangent_derivatives",
]
