"""The built-in characters."""

from __future__ import annotations

from pathlib import Path

from spacetime.core.errors import ModelError
from spacetime.model.character import Character, Particle
from spacetime.model.load import load_character
from spacetime.model.tree import Body, Joint, Tree, rod_inertia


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


def _diag(a: float, b: float, c: float) -> tuple:
    return ((a, 0.0, 0.0), (0.0, b, 0.0), (0.0, 0.0, c))


def _planar_root(pitch: str) -> tuple[Joint, ...]:
    """An unactuated planar root: slide along x, slide along z, hinge about y (named ``pitch``)."""
    return (
        Joint("x", "slide", (1.0, 0.0, 0.0), actuated=False),
        Joint("z", "slide", (0.0, 0.0, 1.0), actuated=False),
        Joint(pitch, "hinge", (0.0, 1.0, 0.0), actuated=False),
    )


def luxo(head_mass: float = 0.5) -> Tree:
    """P3's lamp (docs/problems.md, exact parameters). Coordinates q = (x, z, phi, theta1, theta2,
    theta3): the sole centre's position (m) and the base's pitch (rad), then the three relative
    joint angles (rad; 0 continues the parent's axis, the lower arm's axis at 0 is the base's +z).
    Only the three joints are actuated, within the ranges the bodies allow (|θ1| ≤ 1.42, |θ2| ≤ 3.07,
    |θ3| ≤ 1.88 rad: docs/problems.md). Named points: ``heel`` and ``toe`` on the sole (±0.1 m)."""
    arm = 0.4
    rod = rod_inertia(0.3, arm, axis=2, radius=0.01)
    planar_root = _planar_root("phi")
    hinge = (0.0, 1.0, 0.0)
    bodies = [
        Body(
            "base",
            -1,
            (0.0, 0.0, 0.0),
            1.0,
            (0.0, 0.0, 0.025),
            _diag(0.0035, 0.0035, 0.0035),
            joints=planar_root,
            points=(("heel", (-0.1, 0.0, 0.0)), ("toe", (0.1, 0.0, 0.0))),
            shape=("box", (0.1, 0.04, 0.025, 0.0, 0.0, 0.025)),
        ),
        Body(
            "lower_arm",
            0,
            (0.0, 0.0, 0.05),
            0.3,
            (0.0, 0.0, arm / 2),
            rod,
            joints=(Joint("theta1", "hinge", hinge, limits=(-1.42, 1.42)),),
            shape=("capsule", (0.015, 0, 0, 0, 0, 0, arm)),
        ),
        Body(
            "upper_arm",
            1,
            (0.0, 0.0, arm),
            0.3,
            (0.0, 0.0, arm / 2),
            rod,
            joints=(Joint("theta2", "hinge", hinge, limits=(-3.07, 3.07)),),
            shape=("capsule", (0.015, 0, 0, 0, 0, 0, arm)),
        ),
        Body(
            "head",
            2,
            (0.0, 0.0, arm),
            head_mass,
            (0.0, 0.0, 0.1),
            _diag(0.005, 0.005, 0.005),
            joints=(Joint("theta3", "hinge", hinge, limits=(-1.88, 1.88)),),
            points=(("head_tip", (0.0, 0.0, 0.2)),),
            shape=("sphere", (0.08, 0.0, 0.0, 0.1)),
        ),
    ]
    return Tree.make("luxo", bodies, planar=True, rest=(0.0, 0.0, 0.0, 0.4, -0.9, 0.6))


def biped5() -> Tree:
    """P4's five-link planar biped (Kelly 2017's parameters, docs/problems.md). Coordinates
    q = (x, z, pitch, hip_left, knee_left, hip_right, knee_right): the hip's position (m) and the
    torso's pitch (rad; 0 upright), then the relative joint angles (rad; 0 is a straight leg hanging
    down; positive about +y). Hips and knees are actuated; the feet are the points ``foot_left`` and
    ``foot_right`` (point feet: no ankle). Knees range over [0, 2.6] rad (flexion only)."""
    root = _planar_root("pitch")
    hinge = (0.0, 1.0, 0.0)
    bodies = [
        Body(
            "torso",
            -1,
            (0.0, 0.0, 0.0),
            20.0,
            (0.0, 0.0, 0.2),
            _diag(2.22, 2.22, 2.22),
            joints=root,
            shape=("capsule", (0.06, 0, 0, 0, 0, 0, 0.625)),
        )
    ]
    for side in ("left", "right"):
        femur = len(bodies)
        bodies.append(
            Body(
                f"femur_{side}",
                0,
                (0.0, 0.0, 0.0),
                6.8,
                (0.0, 0.0, -0.163),
                _diag(1.08, 1.08, 1.08),
                joints=(Joint(f"hip_{side}", "hinge", hinge),),
                shape=("capsule", (0.05, 0, 0, 0, 0, 0, -0.4)),
            )
        )
        bodies.append(
            Body(
                f"tibia_{side}",
                femur,
                (0.0, 0.0, -0.4),
                3.2,
                (0.0, 0.0, -0.128),
                _diag(0.93, 0.93, 0.93),
                # a human knee: it flexes (the foot goes back, positive about +y) and does not
                # hyperextend; without the range the optimum walks on backward-bent knees
                joints=(Joint(f"knee_{side}", "hinge", hinge, limits=(0.0, 2.6)),),
                points=((f"foot_{side}", (0.0, 0.0, -0.4)),),
                shape=("capsule", (0.04, 0, 0, 0, 0, 0, -0.4)),
            )
        )
    return Tree.make("biped5", bodies, planar=True, rest=(0.0, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0))


def biped5_pinned() -> Tree:
    """P4's biped as the optimal-control tutorial writes it: the stance foot is a pinned root
    joint at the origin with an ankle torque. The chain runs up the stance leg and down the
    swing leg: q = (ankle, knee_stance, hip_stance, hip_swing, knee_swing), relative angles
    about +y (0: standing straight). ``ankle`` turns the stance tibia, ``knee_stance`` the femur
    on it (flexion is negative here, the tibia being the parent), ``hip_stance`` the torso on that
    femur, ``hip_swing`` the swing femur on the torso, ``knee_swing`` its tibia (flexion
    positive). The swing foot is the point ``foot_swing``. All five joints are actuated."""
    hinge = (0.0, 1.0, 0.0)
    b = [
        Body(
            "tibia_stance",
            -1,
            (0.0, 0.0, 0.0),
            3.2,
            (0.0, 0.0, 0.4 - 0.128),
            _diag(0.93, 0.93, 0.93),
            joints=(Joint("ankle", "hinge", hinge),),
            points=(("foot_stance", (0.0, 0.0, 0.0)),),
            shape=("capsule", (0.04, 0, 0, 0, 0, 0, 0.4)),
        ),
        Body(
            "femur_stance",
            0,
            (0.0, 0.0, 0.4),
            6.8,
            (0.0, 0.0, 0.4 - 0.163),
            _diag(1.08, 1.08, 1.08),
            joints=(Joint("knee_stance", "hinge", hinge, limits=(-2.6, 0.0)),),
            shape=("capsule", (0.05, 0, 0, 0, 0, 0, 0.4)),
        ),
        Body(
            "torso",
            1,
            (0.0, 0.0, 0.4),
            20.0,
            (0.0, 0.0, 0.2),
            _diag(2.22, 2.22, 2.22),
            joints=(Joint("hip_stance", "hinge", hinge),),
            shape=("capsule", (0.06, 0, 0, 0, 0, 0, 0.625)),
        ),
        Body(
            "femur_swing",
            2,
            (0.0, 0.0, 0.0),
            6.8,
            (0.0, 0.0, -0.163),
            _diag(1.08, 1.08, 1.08),
            joints=(Joint("hip_swing", "hinge", hinge),),
            shape=("capsule", (0.05, 0, 0, 0, 0, 0, -0.4)),
        ),
        Body(
            "tibia_swing",
            3,
            (0.0, 0.0, -0.4),
            3.2,
            (0.0, 0.0, -0.128),
            _diag(0.93, 0.93, 0.93),
            joints=(Joint("knee_swing", "hinge", hinge, limits=(0.0, 2.6)),),
            points=(("foot_swing", (0.0, 0.0, -0.4)),),
            shape=("capsule", (0.04, 0, 0, 0, 0, 0, -0.4)),
        ),
    ]
    return Tree.make("biped5-pinned", b, planar=True, rest=(0.0, 0.0, 0.0, 0.0, 0.0))


def humanoid() -> Tree:
    """P5's humanoid, shipped as MJCF (``spacetime/model/assets/humanoid.xml``): 70 kg, 1.75 m,
    Winter's segment parameters; a free root at the pelvis, ball lumbar, shoulders and hips, hinge
    neck, elbows and knees, two-hinge ankles (nq = 36, nv = 30); four contact sites per foot."""
    return load_character(Path(__file__).resolve().parent / "assets" / "humanoid.xml", name="humanoid")


# the built-in characters by name: the scene schema and `builtin = "..."` read it
BUILTINS = {
    "particle": particle,
    "arm3": arm3,
    "luxo": luxo,
    "biped5": biped5,
    "biped5-pinned": biped5_pinned,
    "humanoid": humanoid,
}


def by_name(name: str, **params) -> Character:
    """The built-in character ``name`` (one of BUILTINS), made with ``params``."""
    if name not in BUILTINS:
        raise ModelError(f"unknown character {name!r}; built-in characters: " + ", ".join(BUILTINS))
    return BUILTINS[name](**params)
