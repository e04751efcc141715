"""Objective terms: what the user asks to be small, each a frozen dataclass with a name so its
value can be read back. What a term *is* lives here; how it is integrated or summed over the
motion lives in ``spacetime.formulation.objectives``, keyed by the term's class.

A new term is a dataclass here (decorated with ``@term``: the scene files, the schema and the
registry find it by its ``kind``) and its evaluator in ``formulation/objectives.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np

from spacetime.core.errors import TaskError
from spacetime.core.registry import Registry

TERMS: Registry = Registry("objective term")


@dataclass(frozen=True)
class ObjectiveTerm:
    """One term of the objective. ``kind`` names it in scene files (``term = "effort"``);
    ``integral`` says whether it is ∫ L(q, q̇, q̈, τ) dt (summed by the representation's
    quadrature) or a sum of events (touchdowns, the duration); ``description`` is its help."""

    kind: ClassVar[str] = ""
    integral: ClassVar[bool] = False
    description: ClassVar[str] = ""

    @property
    def is_integral(self) -> bool:
        return self.integral

    @property
    def default_name(self) -> str:
        return self.kind

    def check(self, task) -> None:
        """Raise a TaskError when the term does not fit the task's character (an unknown body …)."""

    def parameters(self) -> dict:
        """The term's parameters as a scene file writes them (None and empty left out)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is not None:
                out[f.name] = list(v) if isinstance(v, tuple) else v
        return out


def term(cls: type[ObjectiveTerm]) -> type[ObjectiveTerm]:
    """Register an objective term class under its ``kind``."""
    TERMS.add(cls.kind, cls)
    return cls


@term
@dataclass(frozen=True)
class Effort(ObjectiveTerm):
    """∫ Σ τ_j² dt over the actuated degrees of freedom (N²·s or (N·m)²·s; for the particle
    ∫|f|² dt, the seed's fuel); ``dofs`` restricts the sum to some of them (names)."""

    kind: ClassVar[str] = "effort"
    integral: ClassVar[bool] = True
    description: ClassVar[str] = "∫ Σ τ² dt (muscle effort; a particle's fuel ∫|f|² dt)"
    dofs: tuple | None = None

    def __post_init__(self):
        if self.dofs is not None:
            object.__setattr__(self, "dofs", tuple(str(d) for d in self.dofs))

    @property
    def default_name(self) -> str:
        return "effort" if self.dofs is None else "effort:" + "+".join(self.dofs)

    def check(self, task) -> None:
        ch = task.character
        bad = [d for d in self.dofs or () if d not in ch.actuated_dofs]
        if bad:
            raise TaskError(
                f"{bad[0]!r} carries no actuator; actuated degrees of freedom of {ch.name}: "
                + ", ".join(ch.actuated_dofs),
                "minimize",
            )


@term
@dataclass(frozen=True)
class Acceleration(ObjectiveTerm):
    """∫ Σ q̈_j² dt over the coordinates: penalizes jerky motion."""

    kind: ClassVar[str] = "acceleration"
    integral: ClassVar[bool] = True
    description: ClassVar[str] = "∫ Σ q̈² dt (smoothness)"


@term
@dataclass(frozen=True)
class BodyAcceleration(ObjectiveTerm):
    """∫ (|a|² + |α|²) dt of the named body: its centre of mass's linear acceleration (m/s²) and
    its angular acceleration (rad/s²), world frame."""

    kind: ClassVar[str] = "body_acceleration"
    integral: ClassVar[bool] = True
    description: ClassVar[str] = "∫ |a|² + |α|² dt of one body (its centre of mass and its turn): carry soup"
    body: str

    @property
    def default_name(self) -> str:
        return f"body_acceleration:{self.body}"

    def check(self, task) -> None:
        task._check_body(self.body, "minimize")


@term
@dataclass(frozen=True)
class Duration(ObjectiveTerm):
    """The motion's total duration T (s); needs ``Task.free_duration``."""

    kind: ClassVar[str] = "duration"
    description: ClassVar[str] = "T, the total duration (s; needs free_duration): hurry"


@term
@dataclass(frozen=True)
class ContactTime(ObjectiveTerm):
    """The summed durations (s) of the contact phases; needs ``Task.free_phases``."""

    kind: ClassVar[str] = "contact_time"
    description: ClassVar[str] = "the summed durations of the contact phases (s; needs free_phases): light, quick steps"


@term
@dataclass(frozen=True)
class ForceRate(ObjectiveTerm):
    """∫ Σ |dλ/dt|² dt over the contact points' ground forces (N²/s), sample to sample."""

    kind: ClassVar[str] = "force_rate"
    description: ClassVar[str] = "∫ Σ |dλ/dt|² dt of the ground forces (N²/s): gentle loading, walking on eggs"


@term
@dataclass(frozen=True)
class TouchdownSpeed(ObjectiveTerm):
    """Σ |v|² (m²/s²) of every contact point at the sample before it touches down."""

    kind: ClassVar[str] = "touchdown_speed"
    description: ClassVar[str] = "Σ |v|² of contact points as they touch down (m²/s²): soft landings"


@dataclass(frozen=True, eq=False)
class Reference:
    """What a tracking term follows: a clip fitted to the character (``spacetime.mocap``).

    ``times`` (F,) s; ``q`` (F, nq) the fitted coordinates; ``markers`` their names, each a
    body's point (``bodies`` names the body, ``offsets`` (M, 3) m in its frame); ``targets``
    (F, M, 3) m where the clip puts them; ``weights`` (M,) each marker's share; ``qd`` (F, nv)
    the fitted velocities (central differences on the configuration space). ``source`` is the
    scene's ``[clip]`` table that made it (file, window, convention, map), so a scene that tracks a
    clip is written back as it was read; ``info`` what the fit measured (its RMS marker error,
    the raw clip's root force)."""

    times: np.ndarray
    q: np.ndarray
    markers: tuple
    bodies: tuple
    offsets: np.ndarray
    targets: np.ndarray
    weights: np.ndarray
    source: dict
    info: dict
    qd: np.ndarray | None = None  # (F, nv) the fitted velocities (central differences of q)

    def qd_at(self, times) -> np.ndarray:
        """The fitted velocities at ``times`` (zero where the reference has none)."""
        if self.qd is None:
            raise TaskError("this reference has no velocities; make it with spacetime.mocap", "track.velocities")
        return self._interp(times, self.qd)

    def _interp(self, times, a):
        t = np.clip(np.asarray(times, float), self.times[0], self.times[-1])
        flat = a.reshape(a.shape[0], -1)
        return np.stack([np.interp(t, self.times, flat[:, j]) for j in range(flat.shape[1])], axis=-1).reshape(
            t.shape + a.shape[1:]
        )

    def q_at(self, times, quaternion_slices=()) -> np.ndarray:
        """The fitted coordinates at ``times`` (linear between frames, quaternions renormalized:
        between frames 1/30 s apart the difference from a slerp is below 1e-4 rad)."""
        q = self._interp(times, self.q)
        for sl in quaternion_slices:
            q[..., sl] /= np.linalg.norm(q[..., sl], axis=-1, keepdims=True)
        return q

    def targets_at(self, times) -> np.ndarray:
        """(…, M, 3) the markers' places at ``times``."""
        return self._interp(times, self.targets)


@term
@dataclass(frozen=True, eq=False)
class Track(ObjectiveTerm):
    """Σ over the samples of the squared distance to a clip: ``angles`` × (Σ (q_j − q̂_j)² over
    hinge and slide coordinates, 4 (1 − (q̂ · q)²) — the rotation angle's square, near it — over
    each ball joint and the root's orientation), plus ``markers`` × Σ w_m |p_m(q) − p̂_m|² (m²),
    plus ``velocities`` × Σ (q̇_j − q̂̇_j)² over every degree of freedom ((m/s)², (rad/s)²),
    weighed by the grid's quadrature (s). The velocities hold where nothing else does: a task
    without velocities at its ends would otherwise leave finite differences' end samples free. The clip is the scene's ``[clip]`` table, fitted when the
    scene is read (``spacetime.mocap``), or a ``Reference`` given in Python."""

    kind: ClassVar[str] = "track"
    integral: ClassVar[bool] = False
    description: ClassVar[str] = (
        "Σ |q − q̂|² and |p − p̂|² to a motion capture clip's fitted angles and markers: follow the clip"
    )
    angles: float = 1.0
    markers: float = 1.0
    velocities: float = 1.0
    reference: Reference | None = None

    def __post_init__(self):
        for name in ("angles", "markers", "velocities"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise TaskError(f"the weight {name} must be a finite number ≥ 0, got {v!r}", f"track.{name}")
            object.__setattr__(self, name, float(v))

    def parameters(self) -> dict:
        return {"angles": self.angles, "markers": self.markers, "velocities": self.velocities}

    def check(self, task) -> None:
        ref = self.reference
        if ref is None:
            raise TaskError(
                "the objective 'track' needs a clip: a scene's [clip] table, or track(reference) from spacetime.mocap",
                "minimize",
            )
        if ref.q.shape[1] != task.character.nq:
            raise TaskError(
                f"the clip was fitted to a character of {ref.q.shape[1]} coordinates, this task's has "
                f"{task.character.nq}; fit it to {task.character.name!r}",
                "minimize",
            )
        bodies = [b.name for b in task.character.bodies]
        bad = [b for b in ref.bodies if b not in bodies]
        if bad:
            raise TaskError(f"the clip's marker body {bad[0]!r} is not a body of {task.character.name!r}", "minimize")


def effort(dofs=None) -> Effort:
    """∫ Σ τ_j² dt over the actuated degrees of freedom (for the particle, ∫ |f|² dt); ``dofs``
    (names) restricts the sum to some of them."""
    return Effort(None if dofs is None else tuple(dofs))


def acceleration() -> Acceleration:
    """∫ Σ q̈_j² dt over all coordinates: penalizes jerky motion."""
    return Acceleration()


def duration() -> Duration:
    """The motion's total duration T (s); with ``Task.free_duration`` it hurries the motion
    (the style "pursued by a bear")."""
    return Duration()


def contact_time() -> ContactTime:
    """The summed durations (s) of the task's contact phases; with ``Task.free_phases`` it makes
    contacts brief (the style "walking on hot coals")."""
    return ContactTime()


def force_rate() -> ForceRate:
    """∫ Σ |dλ/dt|² dt over the contact points' ground forces (N²/s), from sample to sample: the
    ground is loaded and unloaded gently (the style "walking on eggs", with a bounded peak force:
    ``contact(..., max_force=)``)."""
    return ForceRate()


def touchdown_speed() -> TouchdownSpeed:
    """Σ |v|² (m²/s²) of every contact point at the sample before it touches down (the start of
    each contact phase after t = 0, and a periodic task's impact point at T): soft landings."""
    return TouchdownSpeed()


def body_acceleration(body: str) -> BodyAcceleration:
    """∫ (|a|² + |α|²) dt of the named body: its centre of mass's linear acceleration (m/s²) and
    its angular acceleration (rad/s²), world frame — carrying a bowl of hot soup (with
    ``Task.keep_level``)."""
    return BodyAcceleration(body)


def track(reference: Reference, angles: float = 1.0, markers: float = 1.0, velocities: float = 1.0) -> Track:
    """Follow a motion capture clip fitted to the character (``spacetime.mocap.fit_clip`` and
    ``reference_from_fit``): ``angles`` weighs the squared joint-angle differences (1/rad²),
    ``markers`` the squared marker distances (1/m²), ``velocities`` the squared velocity
    differences (s²/m², s²/rad²), each summed over the samples by the grid's quadrature."""
    return Track(angles, markers, velocities, reference)
