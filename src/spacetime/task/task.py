"""The task: a character, a time span, what must happen and how."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from spacetime.core.errors import ModelError, TaskError
from spacetime.core.hooks import implementation
from spacetime.model import Character
from spacetime.task.constraints import (
    Bound,
    ContactPhase,
    ForceLimit,
    Level,
    Objective,
    Periodic,
    PointConstraint,
    PointVelocity,
    PoseConstraint,
    Timing,
    _number,
)
from spacetime.task.objectives import ObjectiveTerm


class During:
    """What holds over a time interval; returned by ``Task.during(t0, t1)``."""

    def __init__(self, task: Task, start: float, end: float, field: str):
        self._task, self.start, self.end, self._field = task, start, end, field

    def contact(
        self,
        *points: str,
        ground: float = 0.0,
        friction: float = 1.0,
        max_force: float | None = None,
        impact: bool = False,
        slip: bool = False,
    ):
        """The named points stick to the ground z = ``ground`` (m) over the interval, each pushed by
        a ground force (N) that is unilateral, at most ``max_force`` along the normal and inside
        the friction cone |f_t| ≤ ``friction`` f_n (0: a frictionless floor, no tangential force,
        so the motion itself must keep the held points from sliding). Outside its phases a point's force is zero and
        it stays above the ground. They arrive at rest, or with ``impact=True`` at any speed: a
        plastic impact at the phase's start stops them under an impulse (N·s), unilateral and in
        the cone, and the rest of the body's velocity jumps with it (representation
        "hermite-simpson", whose velocities can jump; see docs/theory.md). With ``slip=True`` they
        stay on the ground but slide, each under Coulomb's kinetic friction: the tangential force
        is −``friction`` · f_n along the point's sliding velocity (smoothed below 1 mm/s, where a
        point at rest feels almost none)."""
        fld = self._field + ".contact"
        if not points:
            raise TaskError('name at least one point, e.g. contact("heel", "toe")', fld)
        for p in points:
            self._task._check_point(p, fld)
        mu = _number(friction, fld + ".friction", "friction coefficient", nonnegative=True)
        fmax = None if max_force is None else _number(max_force, fld + ".max_force", "max_force (N)", positive=True)
        g = _number(ground, fld + ".ground", "ground height (m)")
        if not isinstance(impact, bool):
            raise TaskError(f"impact must be true or false, got {impact!r}", fld + ".impact")
        if not isinstance(slip, bool):
            raise TaskError(f"slip must be true or false, got {slip!r}", fld + ".slip")
        if slip and impact:
            raise TaskError(
                "a sliding contact that begins with an impact is not modelled (the impact stops the points); "
                "remove impact or slip",
                fld + ".slip",
            )
        if impact and self.start <= 0.0:
            raise TaskError(
                "a contact held from the motion's start cannot begin with an impact: the points are on the ground "
                "already; remove impact, or start the phase after t = 0",
                fld + ".impact",
            )
        if impact and self.start >= self._task.duration:
            raise TaskError(
                f"an impact at the motion's end (t = {self.start:g} s) has no motion after it; start the phase "
                "earlier or remove impact",
                fld + ".impact",
            )
        phase = ContactPhase(self.start, self.end, tuple(points), g, mu, fmax, fld, impact=impact, slip=slip)
        self._task.contacts.append(phase)
        return self


QUATERNION_SLACK = 1e-3  # a pose's quaternion this close to unit length is normalized (typed digits)


def _unit_quaternions(ch, cdict: dict, field: str) -> None:
    """A pose's quaternions (free roots, ball joints) must have unit length: within
    QUATERNION_SLACK they are normalized in place, otherwise refused (a zero quaternion is no
    rotation: the solve would end in NaN)."""
    slices = ch.quaternion_slices() if callable(getattr(ch, "quaternion_slices", None)) else []
    for sl in slices:
        idx = list(range(sl.start, sl.stop))
        names = ", ".join(ch.coord_names[i] for i in idx)
        given = [i for i in idx if i in cdict]
        if len(given) == 4:
            v = np.array([cdict[i] for i in idx])
            n = float(np.linalg.norm(v))
            if abs(n - 1.0) > QUATERNION_SLACK:
                raise TaskError(
                    f"the quaternion ({names}) = {v.tolist()} has length {n:.6g}; a rotation needs length 1 "
                    "(e.g. 1, 0, 0, 0 for none)",
                    field,
                )
            if abs(n - 1.0) > 1e-6:  # (closer, it is unit to the solve's tolerance and kept exactly as given)
                for i, x in zip(idx, v / n):
                    cdict[i] = float(x)
        else:
            for i in given:
                if abs(cdict[i]) > 1.0:
                    raise TaskError(
                        f"{ch.coord_names[i]} = {cdict[i]:g} is a quaternion component, which lies in [-1, 1]", field
                    )


class At:
    """What must hold at one time; returned by ``Task.at(t)``. Methods chain."""

    def __init__(self, task: Task, time: float, field: str, hint: bool = False):
        self._task, self.time, self._field = task, time, field
        self._hint = hint  # a keyframe for the initial guess only (Task.hint)

    def _add_pose(self, c: PoseConstraint) -> None:
        if self._hint:
            self._task.hint_poses.append(c)
        else:
            self._task._add_pose(c)

    @property
    def _points(self) -> list:
        return self._task.hint_points if self._hint else self._task.points

    def pose(self, values=None, velocity=None, **coords) -> At:
        """Prescribe coordinates (m or rad) and optionally velocities (m/s or rad/s).

        ``values``: all nq coordinates (a sequence, or a mapping name -> value), or None with
        ``**coords`` naming some of them (``pose(x=0.5)``). ``velocity``: a scalar (the same for
        every coordinate; ``0`` means at rest), a sequence of nq values, or a mapping.
        """
        ch = self._task.character
        fld = self._field
        if values is not None and coords:
            raise TaskError("give either all coordinates or some by name, not both", fld + ".pose")
        try:
            if values is not None:
                vec = ch.pose_vector(values, "pose")
                cdict = {i: float(v) for i, v in enumerate(vec)}
            else:
                cdict = {ch.coordinate_index(k): _number(v, f"{fld}.pose.{k}", k) for k, v in coords.items()}
            vdict = {}
            if velocity is not None:
                vvec = ch.velocity_vector(velocity, "velocity")
                vdict = {i: float(v) for i, v in enumerate(vvec)}
        except ModelError as e:
            raise TaskError(str(e), fld + (".velocity" if "velocity" in str(e) else ".pose")) from None
        _unit_quaternions(ch, cdict, fld + ".pose")
        self._add_pose(PoseConstraint(self.time, cdict, vdict, fld))
        return self

    def position(self, **coords) -> At:
        """Prescribe some coordinates by name, e.g. ``at(0.5).position(x=0.5, z=0.5)``."""
        return self.pose(**coords)

    def velocity(self, value=0.0) -> At:
        """Prescribe the velocity (0: at rest)."""
        ch = self._task.character
        try:
            vvec = ch.velocity_vector(value, "velocity")
        except ModelError as e:
            raise TaskError(str(e), self._field + ".velocity") from None
        self._add_pose(PoseConstraint(self.time, {}, {i: float(v) for i, v in enumerate(vvec)}, self._field))
        return self

    def point(self, name: str, position) -> At:
        """Put the named point (a contact site, an end effector) at a world position (3,) m;
        an entry None leaves that axis free (``point("toe", (0.5, None, 0.0))``)."""
        fld = f"{self._field}.point({name!r})"
        self._task._check_point(name, fld)
        pos = tuple(position)
        if len(pos) != 3 or all(v is None for v in pos):
            raise TaskError(f"position must be three numbers (m) or None per axis, got {position!r}", fld)
        pos = tuple(None if v is None else _number(v, fld, "position") for v in pos)
        self._points.append(PointConstraint(self.time, name, pos, fld))
        return self

    def point_velocity(self, name: str, velocity=None, lower=None, upper=None) -> At:
        """The named point's world velocity (3,) m/s: ``velocity`` prescribes it, ``lower`` and
        ``upper`` bound it; an entry None leaves that axis free. A swing foot leaving the ground:
        ``point_velocity("foot_right", lower=(None, None, 0.0))``."""
        fld = f"{self._field}.point_velocity({name!r})"
        self._task._check_point(name, fld)

        def axes(v, what):
            if v is None:
                return (None, None, None)
            t = tuple(v)
            if len(t) != 3:
                raise TaskError(f"{what} must be three numbers (m/s) or None per axis, got {v!r}", fld)
            return tuple(None if x is None else _number(x, fld, what) for x in t)

        vel, lo, hi = axes(velocity, "velocity"), axes(lower, "lower"), axes(upper, "upper")
        lo = tuple(v if v is not None else a for v, a in zip(vel, lo))
        hi = tuple(v if v is not None else a for v, a in zip(vel, hi))
        if all(a is None for a in lo + hi):
            raise TaskError("give velocity, lower or upper for at least one axis", fld)
        for a, b in zip(lo, hi):
            if a is not None and b is not None and a > b:
                raise TaskError(f"lower {a} is above upper {b}", fld)
        self._task.point_velocities.append(PointVelocity(self.time, name, lo, hi, fld))
        return self

    def above(self, name: str, height: float) -> At:
        """Keep the named point at least ``height`` m high at this time (a hurdle to clear)."""
        self.point(name, (None, None, height))
        last = self._points.pop()
        self._points.append(PointConstraint(last.time, last.point, last.position, last.field, above=True))
        return self

    def rest(self, pose=None) -> At:
        """At rest (zero velocity), in ``pose`` if given."""
        return self.pose(pose, velocity=0.0) if pose is not None else self.velocity(0.0)


def _body_swap_matrix(ch, pairs, fld) -> np.ndarray:
    """Π = A⁻¹ P A: A's rows are the slides' coordinates and every body's world angle about y
    (a planar chain of hinges), P exchanges the paired bodies' rows."""
    joints = [j for b in getattr(ch, "bodies", ()) for j in b.joints]
    if not getattr(ch, "planar", False) or any(j.type not in ("hinge", "slide") for j in joints):
        raise TaskError("swap_bodies needs a planar character of hinges and slides", fld)
    names = [b.name for b in ch.bodies]
    nq = ch.nq
    rows, body_row = [], {}
    iq = 0
    angle = {}
    for bi, b in enumerate(ch.bodies):
        a = angle[b.parent].copy() if b.parent >= 0 else np.zeros(nq)
        for j in b.joints:
            if j.type == "slide":
                r = np.zeros(nq)
                r[iq] = 1.0
                rows.append(r)
            else:
                ax = np.asarray(j.axis, float) / np.linalg.norm(j.axis)
                if abs(abs(ax[1]) - 1.0) > 1e-12:
                    raise TaskError(f"swap_bodies needs hinges about y; {j.name!r} turns about {j.axis}", fld)
                a[iq] = ax[1]
            iq += 1
        angle[bi] = a
        body_row[b.name] = len(rows)
        rows.append(a)
    A = np.array(rows)
    if A.shape != (nq, nq) or abs(np.linalg.det(A)) < 1e-9:
        raise TaskError(f"the bodies' angles and the slides ({A.shape[0]}) do not determine the {nq} coordinates", fld)
    perm = list(range(nq))
    for pair in pairs:
        if len(pair) != 2 or any(n not in names for n in pair):
            raise TaskError(f"swap_bodies entries are pairs of body names ({', '.join(names)}), got {pair!r}", fld)
        i, j = body_row[pair[0]], body_row[pair[1]]
        perm[i], perm[j] = j, i
    return np.linalg.solve(A, A[perm])


class Task:
    """A spacetime-constraints problem: a character over ``duration`` seconds on ``steps``
    time steps (K = steps + 1 samples, h = duration / steps).

    >>> p = characters.particle()
    >>> task = Task(p, duration=1.0, steps=100)
    >>> task.at(0.0).pose([0, 0], velocity=0)
    >>> task.at(1.0).pose([1, 0], velocity=0)
    >>> task.minimize(effort())
    >>> motion = task.solve()
    """

    def __init__(self, character: Character, duration: float, steps: int, name: str | None = None):
        if not isinstance(character, Character):
            raise TaskError(
                f"expected a character (e.g. spacetime.model.characters.particle()), got {character!r}", "character"
            )
        self.character = character
        self.duration = _number(duration, "duration", "duration (s)", positive=True)
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 2:
            raise TaskError(f"steps must be an integer of at least 2, got {steps!r}", "steps")
        self.steps = int(steps)
        self.name = name or character.name
        self.description = ""
        self.poses: list[PoseConstraint] = []
        self.points: list[PointConstraint] = []
        self.bounds: list[Bound] = []
        self.force_limits: list[ForceLimit] = []
        self.contacts: list[ContactPhase] = []
        self.objectives: list[Objective] = []
        self.point_velocities: list[PointVelocity] = []
        self.periodic_map: Periodic | None = None
        self.timing: Timing | None = None
        self.levels: list[Level] = []
        self.hint_poses: list[PoseConstraint] = []
        self.hint_points: list[PointConstraint] = []
        self.solver_defaults: dict = {}

    # ---------------------------------------------------------------- grid
    @property
    def h(self) -> float:
        return self.duration / self.steps

    def check_time(self, t: float, field: str = "at") -> float:
        """t (s) as a float within [0, duration]. Whether it must also be a sample time depends
        on the representation (finite differences: yes; B-splines: any time)."""
        t = _number(t, field, "time (s)")
        if t < -1e-12 or t > self.duration * (1 + 1e-12):
            raise TaskError(f"time {t!r} s lies outside the task's duration [0, {self.duration}] s", field)
        return min(max(t, 0.0), self.duration)

    def with_steps(self, steps: int) -> Task:
        """The same task on another grid (its times must still be sample times)."""
        t = Task(self.character, self.duration, steps, self.name)
        t.description = self.description
        t.bounds, t.force_limits, t.objectives = list(self.bounds), list(self.force_limits), list(self.objectives)
        t.contacts = list(self.contacts)
        t.solver_defaults = dict(self.solver_defaults)
        for p in self.poses:
            t._add_pose(p)
        t.points = list(self.points)
        t.point_velocities = list(self.point_velocities)
        t.periodic_map = self.periodic_map
        t.hint_poses, t.hint_points = list(self.hint_poses), list(self.hint_points)
        t.timing = self.timing
        t.levels = list(self.levels)
        return t

    def keep_level(self, body: str, tolerance: float, pose=None) -> Task:
        """Keep the named body's orientation within ``tolerance`` rad of the one it has in
        ``pose`` (default: the character's rest pose) for the whole motion — a bowl of hot soup
        carried on it. Planar characters: its pitch; 3D: the tilt of its vertical axis."""
        fld = f"keep_level({body!r})"
        ch = self.character
        bi = self._check_body(body, fld)
        tol = _number(tolerance, fld + ".tolerance", "tolerance (rad)", positive=True)
        try:
            q = ch.rest if pose is None else ch.pose_vector(pose, "pose")
        except ModelError as e:
            raise TaskError(str(e), fld + ".pose") from None
        self.levels.append(Level(bi, tol, None if pose is None else tuple(float(x) for x in q), fld))
        return self

    # ---------------------------------------------------------------- timing
    def free_duration(self, lower: float, upper: float) -> Task:
        """The total duration becomes an unknown within [lower, upper] s (free final time); the
        task's ``duration`` is then the nominal one that the times of its constraints refer to
        (a constraint at t holds at sample round(t / (duration / steps)), wherever that lands).
        Penalize it with ``minimize(spacetime.duration(), weight)`` to hurry the motion."""
        fld = "free_duration"
        lo = _number(lower, fld + ".lower", "shortest duration (s)", positive=True)
        hi = _number(upper, fld + ".upper", "longest duration (s)", positive=True)
        if lo > hi:
            raise TaskError(f"lower {lo} s is above upper {hi} s", fld)
        if not lo <= self.duration <= hi:
            raise TaskError(
                f"the task's nominal duration {self.duration} s (the start of the search) must lie within "
                f"[{lo}, {hi}] s",
                fld,
            )
        t = self.timing
        self.timing = Timing(t.breaks if t else (), lo, hi, t.min_fraction if t else 0.2, t.max_fraction if t else 5.0)
        return self

    def free_phases(self, *breaks: float, min_fraction: float = 0.2, max_fraction: float = 5.0) -> Task:
        """The segments of time between the nominal ``breaks`` (s) get unknown durations, each
        within [min_fraction, max_fraction] × its nominal duration, the total staying at
        ``duration`` (unless ``free_duration`` frees it too). Contact phases that start or end at
        a break then start or end when the optimizer decides: stance and flight times become
        unknowns (``minimize(spacetime.contact_time(), w)`` shortens the time on the ground)."""
        fld = "free_phases"
        if not breaks:
            raise TaskError("name at least one break time, e.g. free_phases(0.6)", fld)
        h = self.h
        bs = []
        for b in breaks:
            b = self.check_time(b, fld)
            k = round(b / h)
            if abs(b / h - k) > 1e-6 or not 0 < k < self.steps:
                raise TaskError(f"break {b!r} s must be a sample time strictly inside the motion (k·{h:g} s)", fld)
            bs.append(b)
        if len(set(bs)) != len(bs):
            raise TaskError("the breaks must differ", fld)
        lo = _number(min_fraction, fld + ".min_fraction", "min_fraction", positive=True)
        hi = _number(max_fraction, fld + ".max_fraction", "max_fraction", positive=True)
        if not lo <= 1.0 <= hi:
            raise TaskError(f"min_fraction ≤ 1 ≤ max_fraction is needed, got {lo} and {hi}", fld)
        t = self.timing
        total = (t.lower, t.upper) if t else (self.duration, self.duration)
        self.timing = Timing(tuple(sorted(bs)), total[0], total[1], lo, hi)
        return self

    def _check_point(self, name: str, fld: str) -> None:
        ch = self.character
        try:
            ch.point(name)
        except (ModelError, AttributeError):
            known = [n for b in getattr(ch, "bodies", ()) for n, _ in b.points]
            raise TaskError(
                f"{ch.name} has no named point {name!r}; its points: " + (", ".join(known) or "none"), fld
            ) from None

    def _check_body(self, name: str, fld: str) -> int:
        ch = self.character
        try:
            return ch.body_index(name)
        except (ModelError, AttributeError):
            names = [b.name for b in getattr(ch, "bodies", ())]
            raise TaskError(
                f"{ch.name} has no body {name!r}; its bodies: " + (", ".join(names) or "none"), fld
            ) from None

    def periodic(self, swap=(), shift=None, impact: str | None = None, friction: float = 1.0, swap_bodies=()) -> Task:
        """The motion is one period of a cycle: the end state, mapped, is the start state.

        ``swap``: pairs of coordinate names exchanged by the map (``[("hip_left", "hip_right"),
        ("knee_left", "knee_right")]`` for a step of a gait); ``shift``: {coordinate: value}
        subtracted (a step length along x); ``impact``: a named point that strikes the ground at
        the end (a heel strike: plastic, the point stops; Kelly 2017, appendix F), with its impulse
        unilateral and inside the friction cone ``friction``. Then q(0) = Π q(T) − shift and
        q̇(0) = Π q̇⁺(T).

        ``swap_bodies`` (planar characters of hinges about y, and slides): pairs of bodies whose
        world angles are exchanged instead — for a tree whose legs are not symmetric in it, such
        as a stance foot pinned as the root (``biped5-pinned``: [("tibia_stance",
        "tibia_swing"), ("femur_stance", "femur_swing")]); Π = A⁻¹ P A with A the bodies' angles
        (and the slides) as linear functions of q. With a pinned root the impact is computed as
        if the root were free for an instant (the old stance foot lifts off)."""
        ch, fld = self.character, "periodic"
        if self.periodic_map is not None:
            raise TaskError("the task is periodic already; call periodic() once", fld)
        pairs = []
        for pair in swap:
            if len(pair) != 2:
                raise TaskError(f"swap entries are pairs of coordinate names, got {pair!r}", fld + ".swap")
            idx = []
            for n in pair:
                if n not in ch.coord_names:
                    raise TaskError(
                        f"unknown coordinate {n!r}; {ch.name} has " + ", ".join(ch.coord_names), fld + ".swap"
                    )
                idx.append(ch.coord_names.index(n))
            pairs.append(tuple(idx))
        used = [i for p in pairs for i in p]
        if len(set(used)) != len(used):
            raise TaskError("a coordinate appears in more than one swap pair", fld + ".swap")
        sh = {}
        for n, v in (shift or {}).items():
            if n not in ch.coord_names:
                raise TaskError(f"unknown coordinate {n!r}; {ch.name} has " + ", ".join(ch.coord_names), fld + ".shift")
            sh[ch.coord_names.index(n)] = _number(v, f"{fld}.shift.{n}", "shift")
        if callable(getattr(ch, "quaternion_slices", None)) and ch.quaternion_slices():
            raise TaskError(
                f"{ch.name} has a free or ball joint; periodic motions are supported for characters "
                "without quaternion coordinates (planar ones such as biped5)",
                fld,
            )
        if impact is not None:
            self._check_point(impact, fld + ".impact")
        mu = _number(friction, fld + ".friction", "friction coefficient", nonnegative=True)
        nq = ch.nq
        P = np.eye(nq)
        for i, j in pairs:
            P[[i, j]] = P[[j, i]]
        body_pairs = tuple(tuple(p) for p in swap_bodies)
        if body_pairs:
            if pairs:
                raise TaskError("give swap (coordinates) or swap_bodies, not both", fld)
            P = _body_swap_matrix(ch, body_pairs, fld + ".swap_bodies")
        matrix = tuple(tuple(float(x) for x in row) for row in P)
        self.periodic_map = Periodic(tuple(pairs), sh, impact, mu, fld, body_pairs, matrix)
        return self

    # ----------------------------------------------------------- constraints
    def during(self, start: float, end: float, field: str | None = None) -> During:
        """What holds from ``start`` to ``end`` s: ``task.during(0.0, 0.35).contact("heel", "toe")``."""
        fld = field or f"during({start!r}, {end!r})"
        a = self.check_time(start, fld + ".start" if field else fld)
        b = self.check_time(end, fld + ".end" if field else fld)
        if b < a:
            raise TaskError(f"the interval ends ({b} s) before it starts ({a} s)", fld)
        return During(self, a, b, fld)

    def contact_samples(self, phase: ContactPhase) -> range:
        """The samples of a contact phase, by index: k with start ≤ k·h ≤ end (to 1e-6 of a step)."""
        h = self.h
        return range(int(np.ceil(phase.start / h - 1e-6)), int(np.floor(phase.end / h + 1e-6)) + 1)

    def at(self, t: float, field: str | None = None) -> At:
        """What must hold at time t (s): ``task.at(1.0).pose([1, 0], velocity=0)``.
        ``field`` names the constraint in error messages (a scene's ``constraint[2]``)."""
        fld = field or f"at({t!r})"
        return At(self, self.check_time(t, fld + ".at" if field else fld), fld)

    def hint(self, t: float, field: str | None = None) -> At:
        """A rough keyframe that shapes only the initial guess, never the solution:
        ``task.hint(0.4).point("foot_right", (0.0, None, 0.1))``, ``task.hint(0.0).pose(x=-0.25)``.
        The guess interpolates the task's poses and hints in time and places points by inverse
        kinematics; a far start is the usual reason a nonlinear solve fails."""
        fld = field or f"hint({t!r})"
        return At(self, self.check_time(t, fld + ".at" if field else fld), fld, hint=True)

    def _add_pose(self, c: PoseConstraint) -> None:
        """Add a pose; what an earlier pose at the same time already prescribes, with the same
        value, is dropped (a repeated constraint makes the rows dependent: IPOPT stops with
        Not_Enough_Degrees_Of_Freedom), and a different value there is refused."""
        coords, vel = dict(c.coords), dict(c.velocity)
        for e in self.poses:
            if abs(e.time - c.time) > 1e-12:
                continue
            for mine, theirs, what, names in (
                (coords, e.coords, "coordinate", self.character.coord_names),
                (vel, e.velocity, "velocity of", self.character.dof_names),
            ):
                for i in [i for i in mine if i in theirs]:
                    if mine[i] != theirs[i]:
                        raise TaskError(
                            f"the {what} {names[i]} at t = {c.time:g} s is prescribed twice, as {theirs[i]:g} "
                            f"({e.field}) and as {mine[i]:g}; give it once",
                            c.field,
                        )
                    del mine[i]
        if coords or vel or not (c.coords or c.velocity):
            self.poses.append(dataclasses.replace(c, coords=coords, velocity=vel))

    def bound(self, coordinate: str, lower: float | None = None, upper: float | None = None) -> Task:
        """Keep a coordinate within [lower, upper] (m or rad) over the whole motion."""
        return self._bound("coordinate", coordinate, lower, upper, f"bound({coordinate!r})")

    def bound_force(self, dof: str, lower: float | None = None, upper: float | None = None) -> Task:
        """Keep an actuator's force (N) or torque (N·m) on ``dof`` within [lower, upper]."""
        return self._bound("force", dof, lower, upper, f"bound_force({dof!r})")

    def _bound(self, kind, name, lower, upper, fld):
        ch = self.character
        if kind == "coordinate":
            if name not in ch.coord_names:
                raise TaskError(f"unknown coordinate {name!r}; {ch.name} has " + ", ".join(ch.coord_names), fld)
            index = ch.coord_names.index(name)
        else:
            if name not in ch.actuated_dofs:
                raise TaskError(
                    f"{name!r} carries no actuator; actuated degrees of freedom of {ch.name}: "
                    + ", ".join(ch.actuated_dofs),
                    fld,
                )
            index = ch.actuated_dofs.index(name)
        lo = -math.inf if lower is None else _number(lower, fld + ".lower", "lower")
        hi = math.inf if upper is None else _number(upper, fld + ".upper", "upper")
        if lo > hi:
            raise TaskError(f"lower {lo} is above upper {hi}", fld)
        self.bounds.append(Bound(kind, index, lo, hi, fld))
        return self

    def limit_force(self, maximum: float) -> Task:
        """|τ| ≤ maximum (N) at every sample: the Euclidean norm over the actuated degrees of
        freedom (for the particle, the jet's thrust)."""
        m = _number(maximum, "limit_force", "maximum force (N)", positive=True)
        self.force_limits.append(ForceLimit(m, "limit_force"))
        return self

    # ------------------------------------------------------------- objective
    def minimize(self, term: ObjectiveTerm, weight: float = 1.0, name: str | None = None) -> Task:
        """Add ``weight · term`` to the objective; its value is reported under ``name``."""
        if not isinstance(term, ObjectiveTerm):
            raise TaskError(f"expected an objective term such as spacetime.effort(), got {term!r}", "minimize")
        w = _number(weight, "minimize.weight", "weight")
        if w < 0:
            raise TaskError(
                f"weight must be ≥ 0 (a negative weight rewards the term), got {weight!r}", "minimize.weight"
            )
        term.check(self)
        nm = name or term.default_name
        if any(o.name == nm for o in self.objectives):
            raise TaskError(
                f"an objective term named {nm!r} exists already; give this one another name", "minimize.name"
            )
        self.objectives.append(Objective(nm, term, w))
        return self

    # ------------------------------------------------------------------ solve
    def solve(self, solver: str | None = None, representation: str | None = None, **options):
        """Solve the task; returns a ``Motion`` (check ``motion.status``: "solved" or why not).

        solver: "ipopt" (default), "sqp", "fatrop", "direct" (an equality-constrained QP in one
        KKT solve) or "auto" (the one measured fastest for the task's kind; summary["solver"] says
        which ran, summary["solver_choice"] why). representation: "auto" (default: finite
        differences first, Hermite–Simpson where their motion does not replay; see
        pipeline/refinement.py), "fd", "fd-one-sided", "bspline" or "hermite-simpson". refinements:
        how many times a motion that does not replay is re-solved on a finer grid (default 3; 0: off). options: max_iterations, tolerance, guess (a Motion of the same
        task to start from: on the same grid its decision vector is the start — and its
        multipliers for SQP; IPOPT's own multiplier warm start was measured worse (luxo-jump, the
        landing 2 cm further: 39–1 000 iterations for the pushes and first barriers tried, against
        30 from the motion alone and 128 cold), so IPOPT starts its multipliers afresh; on another
        grid the motion is resampled), refine (solve on a coarse grid first and start from that; default:
        on for contact tasks of 200 steps or more), progress (True: a line per iteration on stderr;
        or a callable that receives {"iteration", "objective", "inf_pr", "elapsed"} each
        iteration), solver_options (passed to CasADi's nlpsol as they are), compile (True:
        the small stage kernels of the derivatives become C built by the system compiler and
        cached on disk, so a second solve of the same character and task compiles nothing; off
        by default: luxo-jump's first compile costs ~1 s for ~15 % less solve time).
        """
        opts = {**self.solver_defaults, **options}
        return implementation("solve")(
            self,
            solver=solver or opts.pop("solver", "ipopt"),
            representation=representation or opts.pop("representation", "auto"),
            **{k: v for k, v in opts.items() if k not in ("solver", "representation")},
        )

    def jacobian_sparsity(self, representation: str = "fd"):
        """The constraint Jacobian's sparsity pattern: a ``JacobianPattern`` with ``rows``,
        ``cols``, ``shape`` and ``stage_of_row``/``stage_of_col``; ``.plot()`` draws it."""
        return implementation("jacobian_sparsity")(self, representation)

    def check_derivatives(self, representation: str = "fd", points: int = 3, seed: int = 0):
        """Compare the exact Jacobian and Hessian with central finite differences at random
        points; returns a ``DerivativeCheck`` with the largest relative errors."""
        return implementation("check_derivatives")(self, representation, points=points, seed=seed)
