"""Characters as immutable descriptions: coordinates, masses, actuators. No CasADi, no time."""

from spacetime.model.character import Character, Particle
from spacetime.model.load import load_character
from spacetime.model.mjcf import to_mjcf
from spacetime.model.tree import Body, Joint, Tree

__all__ = ["Body", "Character", "Joint", "Particle", "Tree", "load_character", "to_mjcf"]
