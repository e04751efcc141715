"""Articulated characters: a kinematic tree of rigid bodies joined by hinge and slide joints.

The conventions are MuJoCo's, so that a tree exports to MJCF with exactly the same generalized
coordinates: bodies are listed parents first; a body's frame sits at ``pos`` with orientation
``quat`` (w, x, y, z) in its parent's frame when its joints are at zero; each of its joints moves
the body relative to that frame — a hinge rotates it by q (rad) about ``axis`` through ``anchor``,
a slide translates it by q (m) along ``axis`` — in the order the joints are listed. Coordinates
are the joints in body order (MuJoCo's qpos order).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from spacetime.core.errors import ModelError
from spacetime.model.character import GRAVITY, Character

JOINT_TYPES = ("hinge", "slide", "ball", "free")


def coordinate_names(j) -> tuple[str, ...]:
    """qpos entries of a joint (MuJoCo's order): free: position then quaternion (w, x, y, z)."""
    if j.type == "free":
        return tuple(f"{j.name}_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz"))
    if j.type == "ball":
        return tuple(f"{j.name}_{c}" for c in ("qw", "qx", "qy", "qz"))
    return (j.name,)


def dof_names(j) -> tuple[str, ...]:
    """qvel entries of a joint: free: world linear velocity, then body-frame angular velocity;
    ball: body-frame angular velocity (MuJoCo's conventions)."""
    if j.type == "free":
        return tuple(f"{j.name}_{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz"))
    if j.type == "ball":
        return tuple(f"{j.name}_{c}" for c in ("wx", "wy", "wz"))
    return (j.name,)


@dataclass(frozen=True)
class Joint:
    """A joint: "hinge" (rad) or "slide" (m) about/along ``axis`` (body frame) through ``anchor``;
    "ball" (a unit quaternion, three angular velocities) about ``anchor``; "free" (the root's
    world position and quaternion, six velocities; the body's own pos and quat then only place it
    at rest, as in MuJoCo)."""

    name: str
    type: str
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    anchor: tuple[float, float, float] = (0.0, 0.0, 0.0)
    limits: tuple[float, float] | None = None  # rad or m; a ball joint's (0, largest rotation angle)
    actuated: bool = True
    torque_limit: float | None = None  # N·m or N
    # a muscle instead of a plain torque: the angular spring τ = k_s (θ̄ − θ) − k_d θ̇ whose rest
    # angle θ̄(t) the optimizer controls; (k_s N·m/rad, k_d N·m·s/rad)
    muscle: tuple[float, float] | None = None
    # MuJoCo's joint attributes, as a loaded file gives them (all zero for the built-ins):
    # ``ref`` the coordinate at which the body sits at its placed pose (the body turns or slides
    # by q − ref; qpos0), the passive forces −stiffness (q − springref) − damping q̇ on the
    # joint's degrees of freedom, and ``armature`` (rotor inertia, kg·m² or kg) added to the
    # joint-space inertia on them
    ref: float = 0.0
    armature: float = 0.0
    damping: float = 0.0  # N·m·s/rad or N·s/m
    stiffness: float = 0.0  # N·m/rad or N/m
    springref: float = 0.0
    # the generalized force (lower, upper) the joint's actuators can give (N·m or N): a file's
    # gear × ctrlrange and gear × forcerange, summed over the actuators that drive it
    force_range: tuple[float, float] | None = None
    frictionloss: float = 0.0  # N·m or N: dry friction the actuators keep in reserve (see load)
    # a position or velocity servo's reach: lower ≤ τ + a q + b q̇ ≤ upper, (a, b, lower, upper)
    servo: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class Geom:
    """A visual shape attached to a body (MuJoCo's conventions): ``type`` one of sphere, capsule,
    ellipsoid, cylinder, box, mesh; ``size`` MuJoCo's three sizes (radius / half-lengths, m); pose
    in the body frame; ``rgba``; a mesh's ``vertices`` (V, 3 flattened, m, geom frame) and
    triangle ``faces`` (F, 3 flattened). Geoms are for display and export only: mass properties
    come from the body."""

    type: str
    size: tuple[float, float, float]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.75, 1.0)
    vertices: tuple[float, ...] = ()
    faces: tuple[int, ...] = ()


@dataclass(frozen=True)
class Body:
    """A rigid body: mass (kg), centre of mass (m, body frame), inertia about the centre of mass
    (kg·m², body frame, 3×3 as a tuple of rows), named points (m, body frame)."""

    name: str
    parent: int  # index of the parent body, −1 for the world
    pos: tuple[float, float, float]
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]
    joints: tuple[Joint, ...] = ()
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    points: tuple[tuple[str, tuple[float, float, float]], ...] = ()
    shape: tuple[str, tuple[float, ...]] | None = None  # ("capsule", (radius, x0, y0, z0, x1, y1, z1)) …
    geoms: tuple[Geom, ...] = ()  # visual shapes read from an MJCF/URDF file (display and export)
    gravcomp: float = 0.0  # MuJoCo's gravity compensation: this fraction of its weight is held up


@dataclass(frozen=True)
class Tree(Character):
    """A character made of bodies in a tree (see the module docstring for the conventions)."""

    bodies: tuple[Body, ...] = field(default=())
    gravity: tuple[float, float, float] = (0.0, 0.0, -GRAVITY)  # world, m/s²
    rest_pose: tuple[float, ...] = ()
    source: str | None = None  # the MJCF/URDF file it was loaded from
    # how it was loaded (load_character's keyword arguments), so a scene can say it again
    load_options: tuple[tuple[str, str], ...] = ()
    # fixed tendons with passive forces: (name, ((dof index, coefficient), …), stiffness,
    # springlength (lower, upper), damping, armature); the length is Σ coefficient · q
    tendons: tuple = ()
    # named points with a radius (a sphere's centre, from a file's geoms): the point that touches
    # the ground is that far below it, and rolls (see model.load)
    point_radii: tuple[tuple[str, float], ...] = ()
    # the points made on a file's collision geoms, with their bodies: ((point, body name), …)
    geom_points: tuple[tuple[str, str], ...] = ()
    # bodies made heavier or lighter than built or loaded: ((body name, factor), …), which
    # model.xml applies to a file's own model too (``with_mass_scale``)
    mass_scales: tuple[tuple[str, float], ...] = ()

    @classmethod
    def make(cls, name: str, bodies, planar: bool = False, rest=None) -> Tree:
        bodies = tuple(bodies)
        names = [b.name for b in bodies]
        if len(set(names)) != len(names):
            raise ModelError(f"{name}: two bodies share a name ({names})")
        joints = []
        for i, b in enumerate(bodies):
            if not -1 <= b.parent < i:
                raise ModelError(f"{name}: body {b.name!r} has parent {b.parent}; parents come before their children")
            I = np.asarray(b.inertia, float)
            if b.mass == 0 and not b.joints and I.shape == (3, 3) and not I.any():
                continue  # a massless frame fixed to its parent (a file's static body): it carries nothing
            if not b.mass > 0:
                raise ModelError(
                    f"{name}: body {b.name!r} has mass {b.mass!r}; every body with a joint needs a positive mass "
                    "(a massless one must have no joint and no inertia)"
                )
            if I.shape != (3, 3) or not np.allclose(I, I.T) or np.linalg.eigvalsh(I).min() <= 0:
                raise ModelError(
                    f"{name}: body {b.name!r} needs a symmetric positive-definite inertia, got {I.tolist()}"
                )
            e = np.sort(np.linalg.eigvalsh(I))
            if e[0] + e[1] < e[2] * (1 - 1e-9):
                raise ModelError(
                    f"{name}: body {b.name!r} has principal moments {e.tolist()}; a rigid body's satisfy "
                    "A + B ≥ C (MuJoCo refuses others)"
                )
            for j in b.joints:
                if j.type not in JOINT_TYPES:
                    raise ModelError(
                        f"{name}: joint {j.name!r} has type {j.type!r}; supported: " + ", ".join(JOINT_TYPES)
                    )
                if j.type in ("hinge", "slide") and np.linalg.norm(j.axis) == 0:
                    raise ModelError(f"{name}: joint {j.name!r} has a zero axis")
                if j.type == "free" and (b.parent != -1 or len(b.joints) != 1):
                    raise ModelError(f"{name}: the free joint {j.name!r} must be the only joint of a root body")
                joints.append(j)
        names = [j.name for j in joints]
        if len(set(names)) != len(names):
            raise ModelError(f"{name}: two joints share a name ({names})")
        coords = tuple(c for j in joints for c in coordinate_names(j))
        dofs = tuple(d for j in joints for d in dof_names(j))
        if rest is None:  # MuJoCo's qpos0: a free root where its body is placed
            rest = []
            for b in bodies:
                for j in b.joints:
                    rest += [*b.pos, *b.quat] if j.type == "free" else [1, 0, 0, 0] if j.type == "ball" else [j.ref]
        rest = tuple(float(v) for v in rest)
        return cls(
            name=name,
            coord_names=coords,
            dof_names=dofs,
            actuated=tuple(j.actuated for j in joints for _ in dof_names(j)),
            actuator="torque",
            planar=planar,
            bodies=bodies,
            rest_pose=rest,
        )

    @property
    def joints(self) -> tuple[Joint, ...]:
        return tuple(j for b in self.bodies for j in b.joints)

    @property
    def muscles(self) -> tuple[tuple[float, float] | None, ...]:
        return tuple(j.muscle for j in self.joints if j.actuated for _ in dof_names(j))

    def with_muscles(self, stiffness: float = 50.0, damping: float = 0.5, joints=None) -> Tree:
        """The same character with muscles (τ = k_s (θ̄ − θ) − k_d θ̇; k_s = ``stiffness`` N·m/rad,
        k_d = ``damping`` N·m·s/rad) on the named actuated joints (all of them by default)."""
        from dataclasses import replace

        if not (stiffness > 0 and damping >= 0):
            raise ModelError(f"a muscle needs stiffness > 0 and damping ≥ 0, got {stiffness}, {damping}")
        names = set(self.actuated_dofs if joints is None else joints)
        unknown = names - set(self.actuated_dofs)
        if unknown:
            raise ModelError(f"no actuated joint {sorted(unknown)[0]!r}; actuated: " + ", ".join(self.actuated_dofs))
        bodies = tuple(
            replace(
                b,
                joints=tuple(
                    replace(j, muscle=(float(stiffness), float(damping))) if j.name in names else j for j in b.joints
                ),
            )
            for b in self.bodies
        )
        return replace(self, bodies=bodies, actuator="muscle")

    def with_mass_scale(self, scales: dict) -> Tree:
        """The same character with the named bodies' mass and inertia times their factors (their
        centres of mass where they were): a limb made heavier, a payload. Factors compose with
        any given before."""
        import difflib
        from dataclasses import replace

        names = [b.name for b in self.bodies]
        for name, f in scales.items():
            if name not in names:
                near = difflib.get_close_matches(name, names, n=1)
                hint = f"; did you mean {near[0]!r}?" if near else "; its bodies: " + ", ".join(names)
                raise ModelError(f"{self.name} has no body {name!r}{hint}")
            if isinstance(f, bool) or not isinstance(f, (int, float)) or not (np.isfinite(f) and f > 0):
                raise ModelError(
                    f"body {name!r}: a mass factor must be a positive number (2 makes the body twice as heavy), got {f!r}"
                )
        bodies = tuple(
            replace(
                b,
                mass=b.mass * float(scales[b.name]),
                inertia=tuple(tuple(float(x) * float(scales[b.name]) for x in row) for row in b.inertia),
            )
            if b.name in scales
            else b
            for b in self.bodies
        )
        total = dict(self.mass_scales)
        for name, f in scales.items():
            total[name] = total.get(name, 1.0) * float(f)
        return replace(self, bodies=bodies, mass_scales=tuple((n, total[n]) for n in names if n in total))

    def mass_scale_of(self, name: str) -> float:
        """The factor ``with_mass_scale`` gave the body (1 where none)."""
        return dict(self.mass_scales).get(name, 1.0)

    def with_all_actuated(self) -> Tree:
        """The same character with every joint actuated, the root's included: "residual" forces
        and torques on the root, the usual help for a first, easier solve (a continuation)."""
        from dataclasses import replace

        bodies = tuple(replace(b, joints=tuple(replace(j, actuated=True) for j in b.joints)) for b in self.bodies)
        # the per-dof flags are a field of their own: replacing the joints alone left the root unactuated
        return replace(self, bodies=bodies, actuated=(True,) * self.nv)

    @property
    def rest(self) -> np.ndarray:
        return np.array(self.rest_pose)

    def quaternion_slices(self) -> list[slice]:
        """Where q holds unit quaternions (free and ball joints)."""
        out, i = [], 0
        for j in self.joints:
            n = len(coordinate_names(j))
            if j.type == "free":
                out.append(slice(i + 3, i + 7))
            elif j.type == "ball":
                out.append(slice(i, i + 4))
            i += n
        return out

    def normalized(self, q) -> np.ndarray:
        """q (…, nq) with its quaternions scaled to unit length."""
        q = np.array(q, dtype=float)
        for sl in self.quaternion_slices():
            q[..., sl] /= np.linalg.norm(q[..., sl], axis=-1, keepdims=True)
        return q

    @property
    def total_mass(self) -> float:
        return float(sum(b.mass for b in self.bodies))

    def body_index(self, name: str) -> int:
        for i, b in enumerate(self.bodies):
            if b.name == name:
                return i
        raise ModelError(f"unknown body {name!r} of {self.name}; bodies: " + ", ".join(b.name for b in self.bodies))

    def radius(self, name: str) -> float:
        """The radius of a rolling point (m; 0 for a point fixed in its body): its world
        position is its centre's less the radius along z (the lowest point of a sphere)."""
        for n, r in self.point_radii:
            if n == name:
                return r
        return 0.0

    def point(self, name: str) -> tuple[int, np.ndarray]:
        """(body index, position in the body frame) of a named point."""
        for i, b in enumerate(self.bodies):
            for n, p in b.points:
                if n == name:
                    return i, np.asarray(p, float)
        known = [n for b in self.bodies for n, _ in b.points]
        raise ModelError(f"unknown point {name!r} of {self.name}; named points: " + (", ".join(known) or "none"))


def rod_inertia(mass: float, length: float, axis: int = 2, radius: float = 0.0) -> tuple:
    """Inertia about the centre of a uniform rod along ``axis`` (m l²/12 across it); a tiny
    ``radius`` term along the rod keeps the tensor positive definite, as MuJoCo requires."""
    across = mass * length**2 / 12
    along = max(0.5 * mass * radius**2, 1e-6 * across)
    d = [across, across, across]
    d[axis] = along
    return tuple(tuple(d[i] if i == j else 0.0 for j in range(3)) for i in range(3))
