"""Characters as immutable descriptions: coordinates, masses, actuators. No CasADi, no time."""

from spacetime.model.character import Character, Particle
from spacetime.model.mjcf import to_mjcf

__all__ = ["Character", "Particle", "to_mjcf"]
