"""What a task holds, as plain frozen data: each constraint, bound, contact phase and timing,
the objective's entries. ``Task`` (task.py) makes them; the formulation turns each kind into
blocks of the NLP (``spacetime.formulation.constraints``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spacetime.core.errors import TaskError
from spacetime.task.objectives import ObjectiveTerm


@dataclass(frozen=True)
class PoseConstraint:
    """Coordinates and/or velocities prescribed at one time: {coordinate index: value}."""

    time: float
    coords: dict
    velocity: dict
    field: str


@dataclass(frozen=True)
class PointConstraint:
    """A named point of the character at a world position (m) at one time; None leaves an axis free."""

    time: float
    point: str
    position: tuple
    field: str
    above: bool = False  # the point's height is at least position[2] (an obstacle to clear)


@dataclass(frozen=True)
class Bound:
    """lower ≤ value ≤ upper for a coordinate (m or rad) or an actuator force (N or N·m),
    over the whole motion."""

    kind: str  # "coordinate" | "force" | "rotation" (a ball joint's angle: lower ≤ w² of its quaternion at index)
    index: int
    lower: float
    upper: float
    field: str
    # "servo": lower ≤ τ + a q + b q̇ ≤ upper for the actuated force at index, (coordinate index,
    # velocity index, a, b) — a position or velocity servo's reach within its ctrlrange
    servo: tuple[int, int, float, float] | None = None


@dataclass(frozen=True)
class ForceLimit:
    """|τ| ≤ maximum (Euclidean norm over the actuated degrees of freedom), at every sample."""

    maximum: float
    field: str


@dataclass(frozen=True)
class PointVelocity:
    """Bounds (m/s, world frame) on a named point's velocity at one time; None leaves an axis free."""

    time: float
    point: str
    lower: tuple
    upper: tuple
    field: str


@dataclass(frozen=True)
class Periodic:
    """The motion repeats: q(0) = Π q(T) − shift and q̇(0) = Π q̇⁺(T), where Π swaps the named
    coordinate pairs (a gait's left and right legs) and q̇⁺ is the velocity just after a plastic
    impact of the point ``impact`` at T (M (q̇⁺ − q̇⁻) = Jᵀ Λ, J q̇⁺ = 0; None: no impact, q̇⁺ = q̇(T)).
    The impulse Λ is unilateral and inside the friction cone of coefficient ``friction``."""

    swap: tuple  # ((i, j), …) coordinate index pairs
    shift: dict  # {coordinate index: value}
    impact: str | None
    friction: float
    field: str
    swap_bodies: tuple = ()  # ((body, body), …) whose absolute angles are exchanged (planar)
    matrix: tuple = ()  # Π as nq × nq rows: q(0) = Π q(T) − shift


@dataclass(frozen=True)
class Level:
    """A body's orientation stays within ``tolerance`` rad of a reference one, over the whole
    motion: planar characters, the pitch angle; 3D ones, the tilt of the body's vertical axis
    (turning about the vertical is free)."""

    body: int
    tolerance: float
    pose: tuple | None  # the reference pose as given (None: the character's rest pose)
    field: str


@dataclass(frozen=True)
class Timing:
    """Unknown durations. The samples keep their indices (constraints and contact phases still
    say which samples they hold at, by their nominal times k·duration/steps), but the time
    between samples is solved for: constant inside each segment between the nominal ``breaks``,
    each segment's duration within [min_fraction, max_fraction] × its nominal duration; the total
    duration within [lower, upper] s (equal: fixed)."""

    breaks: tuple  # nominal break times (s), strictly inside (0, duration)
    lower: float
    upper: float
    min_fraction: float
    max_fraction: float


@dataclass(frozen=True)
class Objective:
    name: str
    term: ObjectiveTerm
    weight: float


def _number(value, field: str, what: str, positive: bool = False, nonnegative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TaskError(f"{what} must be a number, got {value!r}", field)
    v = float(value)
    if not math.isfinite(v):
        raise TaskError(f"{what} must be finite, got {value!r}", field)
    if positive and v <= 0:
        raise TaskError(f"{what} must be positive, got {value!r}", field)
    if nonnegative and v < 0:
        raise TaskError(f"{what} must be 0 or more, got {value!r}", field)
    return v


@dataclass(frozen=True)
class ContactPhase:
    """Named points stuck to the ground (no sliding) from ``start`` to ``end`` s (samples chosen by
    index: k·h within the interval, to 1e-6 of a step). The ground is the plane z = ``ground`` m;
    each point's force is unilateral, at most ``max_force`` N along the normal (None: unbounded),
    and inside the friction cone of coefficient ``friction``. With ``impact`` the points arrive
    with a plastic impact (their velocity jumps to zero under an impulse, unilateral and in the
    cone) instead of at rest. With ``slip`` they slide on the ground instead of sticking, under
    Coulomb's kinetic friction (see formulation/contacts.py)."""

    start: float
    end: float
    points: tuple[str, ...]
    ground: float
    friction: float
    max_force: float | None
    field: str
    impact: bool = False
    slip: bool = False
