"""The built-in characters."""

from __future__ import annotations

from spacetime.model.character import Character, Particle

BUILTINS = {"particle": "a point mass with a jet force, planar (x, z) or 3D"}


def particle(mass: float = 1.0, dim: int = 2) -> Particle:
    """A point of ``mass`` kg pushed by a jet force; planar (x, z) when dim = 2, else (x, y, z)."""
    return Particle.make(mass=mass, dim=dim)


def by_name(name: str, **params) -> Character:
    from spacetime.errors import ModelError

    if name == "particle":
        return particle(**params)
    raise ModelError(f"unknown character {name!r}; built-in characters: " + ", ".join(BUILTINS))
