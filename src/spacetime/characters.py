"""The built-in characters."""

from __future__ import annotations

from spacetime.model.character import Character, Particle
from spacetime.model.tree import Body, Joint, Tree, rod_inertia

BUILTINS = {
    "particle": "a point mass with a jet force, planar (x, z) or 3D",
    "arm3": "P2: a three-link planar arm on a fixed base, rods of 0.5 m and 1 kg, three torques",
}


def particle(mass: float = 1.0, dim: int = 2) -> Particle:
    """A point of ``mass`` kg pushed by a jet force; planar (x, z) when dim = 2, else (x, y, z)."""
    return Particle.make(mass=mass, dim=dim)


def arm3(length: float = 0.5, mass: float = 1.0) -> Tree:
    """P2's arm: a fixed base at the origin, three revolute joints about +y, uniform rods of
    ``length`` m and ``mass`` kg (inertia m l²/12 about the centre of mass). Joint angles are
    relative; q = 0 hangs straight down; positive angles turn right-handed about +y (+z toward
    +x, as a MuJoCo hinge with axis 0 1 0)."""
    bodies = []
    for i in range(3):
        bodies.append(
            Body(
                name=f"link{i + 1}",
                parent=i - 1,
                pos=(0.0, 0.0, 0.0) if i == 0 else (0.0, 0.0, -length),
                mass=mass,
                com=(0.0, 0.0, -length / 2),
                inertia=rod_inertia(mass, length, axis=2, radius=0.02),
                joints=(Joint(f"q{i + 1}", "hinge", axis=(0.0, 1.0, 0.0)),),
                points=((f"tip{i + 1}", (0.0, 0.0, -length)),),
                shape=("capsule", (0.02, 0.0, 0.0, 0.0, 0.0, 0.0, -length)),
            )
        )
    return Tree.make("arm3", bodies, planar=True)


def by_name(name: str, **params) -> Character:
    from spacetime.errors import ModelError

    if name == "particle":
        return particle(**params)
    if name == "arm3":
        return arm3(**params)
    raise ModelError(f"unknown character {name!r}; built-in characters: " + ", ".join(BUILTINS))
