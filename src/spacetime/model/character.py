"""Characters: what moves, in which coordinates, and what can push it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from spacetime.core.errors import ModelError

GRAVITY = 9.81  # m/s², along -z


@dataclass(frozen=True)
class Character:
    """An immutable character.

    ``coord_names`` name the generalized coordinates q (nq,), in MuJoCo's qpos order;
    ``dof_names`` name the velocity coordinates (nv,), in qvel order; ``actuated`` marks which
    degrees of freedom carry an actuator force or torque (the columns of ``tau``).
    """

    name: str
    coord_names: tuple[str, ...]
    dof_names: tuple[str, ...]
    actuated: tuple[bool, ...]
    actuator: str = "torque"
    planar: bool = False

    @property
    def nq(self) -> int:
        return len(self.coord_names)

    @property
    def nv(self) -> int:
        return len(self.dof_names)

    @property
    def nu(self) -> int:
        return int(sum(self.actuated))

    @property
    def muscles(self) -> tuple[tuple[float, float] | None, ...]:
        """Per actuated degree of freedom: (k_s, k_d) of its muscle, or None for a plain torque."""
        return (None,) * self.nu

    @property
    def muscle_dofs(self) -> tuple[str, ...]:
        return tuple(n for n, m in zip(self.actuated_dofs, self.muscles) if m is not None)

    @property
    def actuated_dofs(self) -> tuple[str, ...]:
        return tuple(n for n, a in zip(self.dof_names, self.actuated) if a)

    def coordinate_index(self, name: str) -> int:
        try:
            return self.coord_names.index(name)
        except ValueError:
            raise ModelError(
                f"unknown coordinate {name!r} of {self.name}; its coordinates are " + ", ".join(self.coord_names)
            ) from None

    def velocity_vector(self, value, what: str = "velocity") -> np.ndarray:
        """A velocity as an (nv,) array (in ``dof_names`` order), like ``pose_vector``."""
        return self.pose_vector(value, what, names=self.dof_names)

    def pose_vector(self, value, what: str = "pose", names=None) -> np.ndarray:
        """A pose as an (nq,) array, from a sequence, a scalar, or a mapping name -> value."""
        names = self.coord_names if names is None else names
        n = len(names)
        values = value.values() if isinstance(value, dict) else value if isinstance(value, (list, tuple)) else [value]
        if any(isinstance(v, (bool, np.bool_)) for v in values):
            raise ModelError(f"{what} holds true or false where a number belongs: {value!r}")
        if isinstance(value, dict):
            unknown = [k for k in value if k not in names]
            if unknown:
                raise ModelError(f"{what} names unknown coordinate {unknown[0]!r}; {self.name} has " + ", ".join(names))
            missing = [k for k in names if k not in value]
            if missing:
                raise ModelError(f"{what} lacks coordinate {missing[0]!r}; give all of " + ", ".join(names))
            return np.array([float(value[k]) for k in names])
        a = np.asarray(value, dtype=float)
        if a.ndim == 0:
            return np.full(n, float(a))
        if a.shape != (n,):
            raise ModelError(f"{what} has {a.size} values, {self.name} has {n} coordinates (" + ", ".join(names) + ")")
        if not np.all(np.isfinite(a)):
            raise ModelError(f"{what} contains a value that is not finite: {a.tolist()}")
        return a


@dataclass(frozen=True)
class Particle(Character):
    """A point mass pushed by a jet force f, the seed's first example.

    Coordinates are world positions (m): (x, z) when planar, (x, y, z) in 3D. Every coordinate is
    actuated: tau = f (N). Equation of motion: m q̈ − f − m g⃗ = 0 with g⃗ = (0, −9.81) or
    (0, 0, −9.81).
    """

    mass: float = 1.0
    gravity: tuple[float, ...] = field(default=(0.0, -GRAVITY))

    @classmethod
    def make(cls, mass: float = 1.0, dim: int = 2, name: str = "particle") -> Particle:
        if not (isinstance(mass, (int, float)) and np.isfinite(mass) and mass > 0):
            raise ModelError(f"particle mass must be a positive number of kg, got {mass!r}")
        if dim not in (2, 3):
            raise ModelError(f"particle dim must be 2 (planar x, z) or 3 (x, y, z), got {dim!r}")
        coords = ("x", "z") if dim == 2 else ("x", "y", "z")
        g = (0.0, -GRAVITY) if dim == 2 else (0.0, 0.0, -GRAVITY)
        return cls(
            name=name,
            coord_names=coords,
            dof_names=coords,
            actuated=(True,) * dim,
            actuator="jet",
            planar=dim == 2,
            mass=float(mass),
            gravity=g,
        )

    @property
    def rest(self) -> np.ndarray:
        return np.zeros(self.nq)

    @property
    def total_mass(self) -> float:
        return self.mass
