"""Scene files: a TOML mapping onto the Python API, validated field by field.

A scene is never a second implementation: every entry becomes one call on ``Task``, and every
error — of type (pydantic) or of meaning (the Task API) — comes back as one ``SceneError`` naming
the entry's path (``constraint[2].at``), the bad value and what is expected.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import tomllib
import typing
from pathlib import Path
from typing import Any, Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, StrictBool, ValidationError, field_validator
from pydantic_core import PydanticCustomError

from spacetime.core.errors import ModelError, SceneError, SpacetimeError, TaskError
from spacetime.model import Particle, load_character
from spacetime.model import characters as builtin_characters
from spacetime.pipeline import solver_choices
from spacetime.task import TERMS, Task, Track
from spacetime.transcription import REPRESENTATIONS

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _one_of(value: str, names) -> str:
    """A name checked against a registry when the scene is read (so a representation, solver or
    term registered after import is accepted too)."""
    if value not in names:
        raise PydanticCustomError("unknown_name", "should be one of {names}", {"names": ", ".join(names)})
    return value


def _wants_number(annotation) -> bool:
    """Whether a field's type is a number, or holds numbers (optional, a list, a mapping)."""
    if annotation in (int, float):
        return True
    return any(_wants_number(a) for a in typing.get_args(annotation) if a is not type(None))


def _bools_in(v) -> bool:
    if isinstance(v, bool):
        return True
    if isinstance(v, dict):
        return any(isinstance(x, bool) for x in v.values())
    if isinstance(v, list):
        return any(isinstance(x, bool) for x in v)
    return False


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=False)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_numbers(cls, v, info):
        # TOML's true/false is no number (pydantic would read `duration = true` as 1 s)
        field = cls.model_fields.get(info.field_name)
        if field is not None and _bools_in(v) and _wants_number(field.annotation) and field.annotation is not bool:
            raise PydanticCustomError("bool_number", "should be a number, not true or false")
        return v


class MuscleSpec(_Strict):
    stiffness: float = Field(50.0, gt=0, description="k_s, N·m/rad")
    damping: float = Field(0.5, ge=0, description="k_d, N·m·s/rad")
    joints: list[str] | None = None


class CharacterSpec(_Strict):
    builtin: Literal[tuple(builtin_characters.BUILTINS)] | None = Field(None, description="a built-in character")
    file: str | None = Field(None, description="an MJCF (.xml) or URDF (.urdf) file, relative to the scene")
    menagerie: str | None = Field(None, description="a MuJoCo Menagerie robot by name (e.g. unitree_go2)")
    entry: str | None = Field(None, description="menagerie: one of the robot's files (default: the robot alone)")
    passive: Literal["model", "ignore"] = Field("model", description="file: its armature, damping, springs")
    frictionloss: Literal["reserve", "ignore"] = Field("reserve", description="file: its joints' dry friction")
    actuators: Literal["limits", "unlimited"] = Field("limits", description="file: bound forces by its actuators")
    muscles: MuscleSpec | None = None
    mass: float = Field(1.0, gt=0, description="kg (particle: the point; arm3: each link)")
    dim: Literal[2, 3] = 2
    length: float = Field(0.5, gt=0, description="m (arm3: each link)")
    head_mass: float = Field(0.5, gt=0, description="kg (luxo: the shade)")
    mass_scale: dict[str, float] = Field(
        {}, description="{body = factor}: those bodies' mass and inertia times the factor (a limb made heavier)"
    )


class TimeSpec(_Strict):
    duration: float = Field(gt=0, description="s (the nominal duration when it is free)")
    steps: int = Field(ge=2)
    duration_min: float | None = Field(None, gt=0, description="s: the duration is an unknown from here ...")
    duration_max: float | None = Field(None, gt=0, description="... to here (free final time)")
    free_phases: list[float] = Field([], description="nominal times (s) between segments of unknown duration")
    phase_min_fraction: float = Field(0.2, gt=0, description="shortest segment, × its nominal duration")
    phase_max_fraction: float = Field(5.0, gt=0, description="longest segment, × its nominal duration")


class ConstraintSpec(_Strict):
    at: float = Field(description="time in s, a sample time of the grid")
    pose: Any = None
    velocity: Any = None
    on_ground: StrictBool = Field(
        False,
        description="the pose's root is raised or lowered and tilted to put the points in contact then on the ground",
    )
    point: str | None = Field(None, description="a named point of the character")
    position: dict[str, float] | None = Field(None, description="world position of the point, m: { x =, y =, z = }")
    above: float | None = Field(None, description="the point is at least this high, m (an obstacle to clear)")
    point_velocity: dict[str, float] | None = Field(None, description="the point's world velocity, m/s: { z = }")
    point_velocity_min: dict[str, float] | None = Field(None, description="lower bounds on it, m/s")
    point_velocity_max: dict[str, float] | None = Field(None, description="upper bounds on it, m/s")


class HintSpec(_Strict):
    at: float = Field(description="time in s")
    pose: dict[str, float] | None = Field(None, description="coordinates by name (m or rad)")
    point: str | None = None
    position: dict[str, float] | None = Field(None, description="where the point roughly is, m: { x =, z = }")


class PeriodicSpec(_Strict):
    swap: list[list[str]] = Field([], description="pairs of coordinates exchanged (left and right legs)")
    swap_bodies: list[list[str]] = Field([], description="pairs of bodies whose angles are exchanged (planar)")
    shift: dict[str, float] = Field({}, description="subtracted from the end pose: { x = step length }")
    impact: str | None = Field(None, description="the point that strikes the ground at the end (heel strike)")
    friction: float = Field(1.0, ge=0, description="the friction coefficient μ (0: frictionless)")


class ContactSpec(_Strict):
    start: float = Field(description="s")
    end: float = Field(description="s")
    points: list[str] = Field([], description="named points (sites, or points on a file's collision geoms)")
    bodies: list[str] = Field([], description="every contact point on these bodies' collision geoms")
    ground: float = Field(0.0, description="height of the ground plane, m")
    friction: float = Field(1.0, ge=0, description="the friction coefficient μ (0: frictionless)")
    max_force: float | None = Field(None, gt=0, description="largest normal force per point, N")
    impact: StrictBool = Field(False, description="the points arrive with a plastic impact instead of at rest")
    slip: StrictBool = Field(False, description="the points slide on the ground under Coulomb's kinetic friction")


class BoundSpec(_Strict):
    coordinate: str | None = None
    force: str | None = None
    lower: float | None = None
    upper: float | None = None


class ForceLimitSpec(_Strict):
    maximum: float = Field(gt=0, description="N")


class ObjectiveSpec(_Strict):
    # the term's own parameters (body = "head", dofs = ["q1"]) are the entry's other keys
    model_config = ConfigDict(extra="allow", strict=False)
    term: str

    @field_validator("term")
    @classmethod
    def _registered(cls, v):
        return _one_of(v, TERMS.names())

    weight: float = Field(1.0, ge=0)
    name: str | None = None


class LevelSpec(_Strict):
    body: str
    tolerance: float = Field(gt=0, description="rad")
    pose: list[float] | None = Field(None, description="the reference pose (default: the character's rest pose)")


class SolverSpec(_Strict):
    # unset: the Python API runs IPOPT, `spacetime solve` runs "auto"
    name: str | None = None
    representation: str = "auto"

    @field_validator("name")
    @classmethod
    def _solver(cls, v):
        return v if v is None else _one_of(v, solver_choices())

    @field_validator("representation")
    @classmethod
    def _representation(cls, v):
        return _one_of(v, [*REPRESENTATIONS.names(), "auto"])

    max_iterations: int = Field(1000, ge=1)
    tolerance: float = Field(1e-9, gt=0)
    compile: bool = False  # the stage derivatives as compiled C, cached on disk
    # grid refinements after a solve that does not replay (each doubles the steps); unset: the default
    refinements: int | None = Field(None, ge=0)
    # s of wall time: the solve stops there with status "timeout" and saves the best motion so far
    time_limit: float | None = Field(None, gt=0)


class ClipSpec(_Strict):
    # a motion capture clip that a `track` objective follows (spacetime.mocap)
    file: str = Field(description="a BVH file, relative to the scene's folder")
    start: float | None = Field(None, ge=0, description="s from the clip's first frame")
    end: float | None = Field(None, gt=0, description="s from the clip's first frame")
    convention: str = Field("auto", description="the skeleton's joint names: auto, mixamo or cmu")
    map: dict[str, str] = Field({}, description='{marker = "ClipJoint"}: the character\'s bodies or sites')
    unit: float | None = Field(None, gt=0, description="m per file unit (default: from the skeleton's height)")
    weights: dict[str, float] = Field({}, description="{marker = weight} in the fit")
    stride: float = Field(1.0, gt=0, description="steps this many times as long, in the same time")
    footprints: list[dict] = Field(
        [], description='[{foot = "left", at = 0.4, move = [dx, dy]}]: one stance\'s footprint moved (m)'
    )
    speed: float = Field(1.0, gt=0, description="the clip played this many times as fast")


# the tables of a scene whose keys are the user's (a body's, a marker's name): a sweep may vary
# one of their entries where the scene has not written the table (sweeps.axes)
FREE_TABLES = ("character.mass_scale", "clip.weights")


class Scene(_Strict):
    name: str | None = None
    description: str = ""
    character: CharacterSpec
    time: TimeSpec
    constraint: list[ConstraintSpec] = []
    bound: list[BoundSpec] = []
    contact: list[ContactSpec] = []
    force_limit: list[ForceLimitSpec] = []
    objective: list[ObjectiveSpec] = Field(min_length=1)
    periodic: PeriodicSpec | None = None
    level: list[LevelSpec] = []
    hint: list[HintSpec] = []
    solver: SolverSpec = SolverSpec()
    clip: ClipSpec | None = None


def _path(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _describe(err: dict) -> str:
    kind, msg = err["type"], err["msg"]
    value = err.get("input")
    if kind == "missing":
        return "is missing; add it"
    if kind == "extra_forbidden":
        return f"is not a known field (value {value!r}); remove it or check its spelling"
    shown = repr(value) if not isinstance(value, dict) else "a table"
    return f"{msg[0].lower() + msg[1:]} (got {shown})"


def _scene_error(e: ValidationError) -> SceneError:
    err = e.errors()[0]
    loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and ("[" in p or p.startswith("function-"))))
    return SceneError(_describe(err), _path(loc))


def parse_scene(data: dict, source: str = "<scene>"):
    """A validated ``Task`` from the scene's TOML data (a dict)."""
    try:
        scene = Scene.model_validate(data)
    except ValidationError as e:
        raise _scene_error(e) from None
    ch = _character(scene.character, source)
    try:
        task = Task(ch, duration=scene.time.duration, steps=scene.time.steps, name=scene.name or Path(source).stem)
    except TaskError as e:
        raise SceneError(e.message, "time." + (e.field or "")) from None
    task.description = scene.description
    for i, c in enumerate(scene.contact):
        during = _call(f"contact[{i}]", task.during, c.start, c.end, f"contact[{i}]")
        _call(
            f"contact[{i}].points",
            during.contact,
            *_contact_points(task, c, f"contact[{i}]"),
            ground=c.ground,
            friction=c.friction,
            max_force=c.max_force,
            impact=c.impact,
            slip=c.slip,
        )
    for i, c in enumerate(scene.constraint):  # after the contacts: a pose may be put on their ground
        _constraint(task, c, f"constraint[{i}]")
    for i, b in enumerate(scene.bound):
        _bound(task, b, f"bound[{i}]")
    for i, fl in enumerate(scene.force_limit):
        _call(f"force_limit[{i}].maximum", task.limit_force, fl.maximum)
    _timing(task, scene.time)
    for i, lv in enumerate(scene.level):
        _call(f"level[{i}]", task.keep_level, lv.body, lv.tolerance, lv.pose)
    reference = _clip(ch, scene.clip, source) if scene.clip is not None else None
    for i, o in enumerate(scene.objective):
        term = _term(o, f"objective[{i}]")
        if isinstance(term, Track):
            term = dataclasses.replace(term, reference=reference)
        _call(f"objective[{i}]", task.minimize, term, o.weight, o.name)
    if scene.periodic is not None:
        per = scene.periodic
        swap, bodies = [tuple(p) for p in per.swap], [tuple(p) for p in per.swap_bodies]
        _call("periodic", task.periodic, swap, per.shift, per.impact, per.friction, swap_bodies=bodies)
    for i, h in enumerate(scene.hint):
        _hint(task, h, f"hint[{i}]")
    task.solver_defaults = _solver_defaults(scene.solver)
    return task


def _clip(ch, spec: ClipSpec, source: str):
    """The Reference of the scene's [clip]: its clip read and fitted to the character."""
    defaults = {"convention": "auto", "stride": 1.0, "speed": 1.0}
    d = {k: v for k, v in spec.model_dump().items() if v not in (None, {}, []) and defaults.get(k, object()) != v}
    try:
        from spacetime.mocap import reference_of  # SciPy's spatial module, ~0.2 s, only for a clip's scene

        return reference_of(ch, d, Path(source).resolve().parent if source != "<scene>" else Path.cwd())
    except TaskError as e:
        raise SceneError(e.message, "clip" + (f".{e.field}" if e.field else "")) from None


def _call(field: str, fn, *args, **kwargs):
    """One call on the Task API, its errors as a SceneError naming the scene's entry."""
    try:
        return fn(*args, **kwargs)
    except SpacetimeError as e:
        # the API may know the exact entry (constraint[0].velocity rather than .pose)
        inner = getattr(e, "field", None)
        where = inner if inner and inner.startswith(field.split(".")[0] + ".") else field
        raise SceneError(getattr(e, "message", str(e)), where) from None


_CHARACTER_PARAMETERS = ("mass", "dim", "length", "head_mass")


def _character(spec: CharacterSpec, source: str):
    """The scene's character: a built-in made with the parameters its maker takes, or a file."""
    if sum(x is not None for x in (spec.builtin, spec.file, spec.menagerie)) != 1:
        raise SceneError(
            'give exactly one of builtin = "...", file = "model.xml" or menagerie = "unitree_go2"', "character"
        )
    given = set(_CHARACTER_PARAMETERS) & spec.model_fields_set
    loading = {"passive", "frictionloss", "actuators"} & spec.model_fields_set
    if spec.entry is not None and spec.menagerie is None:
        raise SceneError(
            'entry names a file of a Menagerie robot; give menagerie = "..." or remove it', "character.entry"
        )
    if spec.file is not None or spec.menagerie is not None:
        for k in sorted(given):
            raise SceneError(f"a character from a file has no parameter {k!r}; remove it", f"character.{k}")
        path = None
        if spec.file is not None:
            path = Path(spec.file)
            if not path.is_absolute():
                path = Path(source).resolve().parent / path
        options = {k: getattr(spec, k) for k in ("passive", "frictionloss", "actuators", "menagerie", "entry")}
        try:
            ch = load_character(path, **options)
        except ModelError as e:
            raise SceneError(str(e), "character.menagerie" if spec.menagerie else "character.file") from None
    else:
        for k in sorted(loading):
            raise SceneError(f"{k!r} is an option of a character loaded from a file; remove it", f"character.{k}")
        takes = set(inspect.signature(builtin_characters.BUILTINS[spec.builtin]).parameters)
        for k in sorted(given - takes):
            raise SceneError(f"{spec.builtin} has no parameter {k!r}; remove it", f"character.{k}")
        ch = builtin_characters.by_name(spec.builtin, **{k: getattr(spec, k) for k in sorted(given & takes)})
    if spec.mass_scale:
        ch = _mass_scaled(ch, spec.mass_scale)
    if spec.muscles is not None:
        if not hasattr(ch, "with_muscles"):
            raise SceneError(f"{spec.builtin or ch.name} has no parameter 'muscles'; remove it", "character.muscles")
        ms = spec.muscles
        try:
            ch = ch.with_muscles(ms.stiffness, ms.damping, ms.joints)
        except SpacetimeError as e:
            raise SceneError(str(e), "character.muscles") from None
    return ch


def _constraint(task, c: ConstraintSpec, fld: str) -> None:
    """One [[constraint]] entry: a point's velocity, a point's position or height, a pose and
    velocity — any of them at one time."""
    at = _call(f"{fld}.at", task.at, c.at, fld)
    if c.pose is None and c.velocity is None and c.point is None:
        raise SceneError("prescribes nothing; give pose, velocity, or point and position", fld)
    pv = {"velocity": c.point_velocity, "lower": c.point_velocity_min, "upper": c.point_velocity_max}
    has_pose = c.pose is not None or c.velocity is not None
    if any(v is not None for v in pv.values()):
        if c.point is None:
            raise SceneError("point_velocity needs a point", fld)
        args = {k: _axes(v, f"{fld}.point_velocity") for k, v in pv.items() if v is not None}
        _call(f"{fld}.point_velocity", at.point_velocity, c.point, **args)
        if c.position is None and c.above is None and not has_pose:
            return
    if c.point is not None and c.above is not None:
        if c.position is not None:
            raise SceneError("give a point either a position or a height to stay above, not both", fld)
        _call(f"{fld}.above", at.above, c.point, c.above)
    elif (c.point is None) != (c.position is None):
        raise SceneError("a point needs a position (or above = height) and a position a point", fld)
    elif c.point is not None:
        _call(f"{fld}.point", at.point, c.point, _axes(c.position, f"{fld}.position"))
    if not has_pose:
        return
    vel = None if c.velocity is None else _values(c.velocity, fld + ".velocity")
    values = None if c.pose is None else _values(c.pose, fld + ".pose")
    if c.on_ground:
        values = _on_ground(task, c, values, fld)
    if isinstance(values, dict):  # some coordinates by name
        _call(fld + ".pose", at.pose, velocity=vel, **values)
    elif values is not None:
        _call(fld + ".pose", at.pose, values, velocity=vel)
    else:
        _call(fld + ".velocity", at.velocity, vel)


def _contact_points(task, c: ContactSpec, fld: str) -> list[str]:
    """A contact's points: those it names, then every point on the collision geoms of the bodies
    it names (a foot's sphere, a sole's four corners)."""
    if not c.points and not c.bodies:
        raise SceneError('name its points = ["..."] or bodies = ["..."]', fld)
    ch = task.character
    on_geoms = dict(getattr(ch, "geom_points", ()))
    out = list(c.points)
    for b in c.bodies:
        try:
            ch.body_index(b)
        except (SpacetimeError, AttributeError):
            names = ", ".join(x.name for x in getattr(ch, "bodies", ()))
            raise SceneError(f"{ch.name} has no body {b!r}; its bodies: {names}", fld + ".bodies") from None
        found = [p for p, body in on_geoms.items() if body == b]
        if not found:
            raise SceneError(f"body {b!r} has no collision geom to stand on; name its points instead", fld + ".bodies")
        out += [p for p in found if p not in out]
    return out


def _on_ground(task, c: ConstraintSpec, values, fld: str) -> list:
    """The pose with its root's height and tilt solved so that the points of the contact phases
    holding at its time touch their ground (``place_on_ground``)."""
    from spacetime.dynamics import place_on_ground

    ch = task.character
    if values is None:
        raise SceneError("on_ground places a pose; give the pose too", fld + ".on_ground")
    if isinstance(values, dict):
        missing = [n for n in ch.coord_names if n not in values]
        if missing:
            raise SceneError(
                f"on_ground needs every coordinate of the pose; it does not give {', '.join(missing[:4])}"
                + (" …" if len(missing) > 4 else ""),
                fld + ".pose",
            )
        unknown = sorted(set(values) - set(ch.coord_names))
        if unknown:
            _call(fld + ".pose", ch.pose_vector, values, "pose")
        q = [values[n] for n in ch.coord_names]
    else:
        q = list(values)
        if len(q) != ch.nq:
            _call(fld + ".pose", ch.pose_vector, q, "pose")
    phases = [ph for ph in task.contacts if ph.start - 1e-9 <= c.at <= ph.end + 1e-9]
    if not phases:
        raise SceneError(f"no contact phase holds points at t = {c.at:g} s to put on the ground", fld + ".on_ground")
    grounds = {ph.ground for ph in phases}
    if len(grounds) > 1:
        raise SceneError(f"the contact phases at t = {c.at:g} s have grounds at {sorted(grounds)}", fld + ".on_ground")
    points = list(dict.fromkeys(p for ph in phases for p in ph.points))
    try:
        return [float(v) for v in place_on_ground(ch, q, points, grounds.pop())]
    except ModelError as e:
        raise SceneError(str(e), fld + ".on_ground") from None


def _bound(task, b: BoundSpec, fld: str) -> None:
    if (b.coordinate is None) == (b.force is None):
        raise SceneError('give exactly one of coordinate = "..." or force = "..."', fld)
    if b.lower is None and b.upper is None:
        raise SceneError("gives neither lower nor upper", fld)
    if b.coordinate is not None:
        _call(f"{fld}.coordinate", task.bound, b.coordinate, b.lower, b.upper)
    else:
        _call(f"{fld}.force", task.bound_force, b.force, b.lower, b.upper)


def _timing(task, ts: TimeSpec) -> None:
    """A free duration and free phases, from the [time] table."""
    if (ts.duration_min is None) != (ts.duration_max is None):
        raise SceneError("a free duration needs both duration_min and duration_max", "time")
    if ts.duration_min is not None:
        _call("time.duration_min", task.free_duration, ts.duration_min, ts.duration_max)
    if ts.free_phases:
        fractions = {"min_fraction": ts.phase_min_fraction, "max_fraction": ts.phase_max_fraction}
        _call("time.free_phases", task.free_phases, *ts.free_phases, **fractions)


def _hint(task, h: HintSpec, fld: str) -> None:
    at = _call(f"{fld}.at", task.hint, h.at, fld)
    if h.pose is None and h.point is None:
        raise SceneError("a hint gives a pose, or a point and its position", fld)
    if h.pose is not None:
        _call(f"{fld}.pose", at.pose, **h.pose)
    if (h.point is None) != (h.position is None):
        raise SceneError("a hint's point needs a position and a position a point", fld)
    if h.point is not None:
        _call(f"{fld}.point", at.point, h.point, _axes(h.position, f"{fld}.position"))


def _solver_defaults(spec: SolverSpec) -> dict:
    """The [solver] table as ``Task.solve``'s defaults (no name: the API's IPOPT, the CLI's auto)."""
    out = {} if spec.name is None else {"solver": spec.name}
    out |= {"representation": spec.representation, "max_iterations": spec.max_iterations, "tolerance": spec.tolerance}
    out |= {} if spec.refinements is None else {"refinements": spec.refinements}
    out |= {} if spec.time_limit is None else {"time_limit": spec.time_limit}
    return out | ({"compile": True} if spec.compile else {})


def _term(spec: ObjectiveSpec, field: str):
    """The objective term of a scene's entry: its class by name, its parameters from the entry's
    other keys (``body = "head"``, ``dofs = ["q1"]``)."""
    cls = TERMS.get(spec.term, field + ".term")
    params = dict(spec.model_extra or {})
    known = {f.name: f for f in dataclasses.fields(cls)}
    for k in params:
        if k not in known:
            has = ", ".join(known) or "none"
            raise SceneError(f"term {spec.term!r} has no parameter {k!r} (its parameters: {has})", f"{field}.{k}")
    for k, f in known.items():
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if required and k not in params:
            raise SceneError(f"term {spec.term!r} needs {k} = ...; add it", f"{field}.{k}")
    try:
        return cls(**params)
    except (TypeError, ValueError) as e:
        raise SceneError(f"bad parameters for term {spec.term!r}: {e}", field) from None


def _axes(d: dict, field: str) -> tuple:
    """(x, y, z) from a TOML table naming some axes; None for the others."""
    bad = sorted(set(d) - {"x", "y", "z"})
    if bad:
        raise SceneError(f"axis {bad[0]!r}; use x, y and z", field)
    return tuple(d.get(a) for a in ("x", "y", "z"))


def _values(v, field: str):
    """A TOML number, array or table of numbers, checked to be finite numbers."""

    def num(x, f):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise SceneError(f"expected a finite number, got {x!r}", f)
        return float(x)

    if isinstance(v, dict):
        return {k: num(x, f"{field}.{k}") for k, x in v.items()}
    if isinstance(v, list):
        return [num(x, f"{field}[{j}]") for j, x in enumerate(v)]
    return num(v, field)


def scene_path(name_or_path: str | Path) -> Path:
    """The file of a scene given by path, or by the name of a built-in example."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    if p.suffix == ".toml":
        raise SceneError(f"no such file {str(p)!r}", "scene")
    q = EXAMPLES / f"{name_or_path}.toml"
    if q.exists():  # a built-in name, even where a folder of that name is here (a solve's output)
        return q
    if p.is_dir():
        raise SceneError(f"{str(p)!r} is a folder, not a scene file; give a .toml file or a built-in example", "scene")
    names = ", ".join(sorted(f.stem for f in EXAMPLES.glob("*.toml")))
    raise SceneError(f"{str(name_or_path)!r} is neither a scene file nor a built-in example ({names})", "scene")


def load_scene(name_or_path: str | Path):
    """A ``Task`` from a TOML scene file or a built-in example name (``spacetime examples``)."""
    p = scene_path(name_or_path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"is not valid TOML: {e}", str(p)) from None
    except UnicodeDecodeError as e:
        raise SceneError(
            f"is not UTF-8 text (byte {e.object[e.start]:#04x} at offset {e.start}); a scene is a TOML file", str(p)
        ) from None
    except OSError as e:
        raise SceneError(f"cannot be read ({e.strerror or e})", str(p)) from None
    return parse_scene(data, str(p))


def examples() -> list[tuple[str, str]]:
    """(name, description) of every built-in scene."""
    out = []
    for f in sorted(EXAMPLES.glob("*.toml")):
        data = tomllib.loads(f.read_text())
        out.append((f.stem, data.get("description", "")))
    return out


def task_to_scene(task) -> dict:
    """The scene (a dict ready for TOML) that ``parse_scene`` turns back into this task."""
    ch = task.character
    names = ch.coord_names
    hints = [{"at": c.time, "pose": {names[j]: v for j, v in sorted(c.coords.items())}} for c in task.hint_poses]
    hints += [{"at": c.time, "point": c.point, "position": _axes_table(c.position)} for c in task.hint_points]
    scene = {
        "name": task.name,
        "description": task.description,
        "character": _character_entry(ch),
        "time": {"duration": task.duration, "steps": task.steps} | _timing_entries(task),
        "constraint": _constraint_entries(task),
        "bound": [_bound_entry(ch, b) for b in task.bounds],
        "force_limit": [{"maximum": f.maximum} for f in task.force_limits],
        "contact": [
            {"start": c.start, "end": c.end, "points": list(c.points), "ground": c.ground, "friction": c.friction}
            | ({} if c.max_force is None else {"max_force": c.max_force})
            | ({"impact": True} if c.impact else {})
            | ({"slip": True} if c.slip else {})
            for c in task.contacts
        ],
        "objective": [
            {"term": o.term.kind, "weight": o.weight, "name": o.name} | o.term.parameters() for o in task.objectives
        ],
        "level": [
            {"body": ch.bodies[lv.body].name, "tolerance": lv.tolerance} | ({"pose": list(lv.pose)} if lv.pose else {})
            for lv in task.levels
        ],
        "hint": hints,
    }
    per = task.periodic_map
    if per is not None:
        scene["periodic"] = {
            "swap": [[names[i], names[j]] for i, j in per.swap],
            "swap_bodies": [list(p) for p in per.swap_bodies],
            "shift": {names[i]: v for i, v in per.shift.items()},
            "friction": per.friction,
        } | ({} if per.impact is None else {"impact": per.impact})
    if task.solver_defaults:
        scene["solver"] = _solver_entry(task.solver_defaults)
    tracked = [o.term.reference for o in task.objectives if isinstance(o.term, Track)]
    if tracked:
        scene["clip"] = _clip_entry(tracked[0])
    return {k: v for k, v in scene.items() if v != []}


def _clip_entry(ref) -> dict:
    """The [clip] table that made a Reference (its file's absolute path)."""
    if not ref.source or "file" not in ref.source:
        raise SceneError(
            "a track term's reference made in Python has no clip file to name; save its clip as BVH", "clip"
        )
    return {k: v for k, v in ref.source.items() if v not in (None, {})}


def _axes_table(v) -> dict:
    """{x =, y =, z =} of the axes that are given (None: free)."""
    return {a: x for a, x in zip("xyz", v) if x is not None}


def _mass_scaled(ch, scales: dict):
    """The character with ``[character] mass_scale``'s bodies made heavier or lighter
    (``Tree.with_mass_scale``, entry by entry, so that an error names its entry)."""
    if not hasattr(ch, "with_mass_scale"):
        raise SceneError(f"{ch.name} has no bodies to scale (give its mass); remove mass_scale", "character.mass_scale")
    for name, f in scales.items():
        try:
            ch = ch.with_mass_scale({name: f})
        except ModelError as e:
            raise SceneError(str(e), f"character.mass_scale.{name}") from None
    return ch


def _character_entry(ch) -> dict:
    """The [character] table: a built-in's name and parameters, or the file it was loaded from."""
    if isinstance(ch, Particle):
        return {"builtin": "particle", "mass": ch.mass, "dim": ch.nq}
    if ch.name in builtin_characters.BUILTINS:
        char = {"builtin": ch.name}
        # the maker's own parameters, before any mass_scale (written beside them)
        if ch.name == "arm3":
            char |= {"mass": ch.bodies[0].mass / ch.mass_scale_of(ch.bodies[0].name), "length": -ch.bodies[1].pos[2]}
        if ch.name == "luxo":
            char["head_mass"] = ch.bodies[-1].mass / ch.mass_scale_of(ch.bodies[-1].name)
        if ch.muscle_dofs:
            ks, kd = next(m for m in ch.muscles if m is not None)
            char["muscles"] = {"stiffness": ks, "damping": kd, "joints": list(ch.muscle_dofs)}
        return char | _mass_scale_entry(ch)
    if getattr(ch, "source", None):
        options = dict(getattr(ch, "load_options", ()))
        entry = {"menagerie": options.pop("menagerie")} if "menagerie" in options else {"file": ch.source}
        return entry | options | _mass_scale_entry(ch)
    raise SceneError(f"cannot write a scene for the character {ch.name!r}", "character")


def _mass_scale_entry(ch) -> dict:
    return {"mass_scale": dict(ch.mass_scales)} if getattr(ch, "mass_scales", ()) else {}


def _constraint_entries(task) -> list[dict]:
    """[[constraint]] entries: poses (with velocities), points, points' velocities."""
    ch, names = task.character, task.character.coord_names
    cons = []
    for c in task.poses:
        entry: dict = {"at": c.time}
        if c.coords:
            entry["pose"] = {names[j]: v for j, v in sorted(c.coords.items())}
        if c.velocity:
            if len(c.velocity) != ch.nv:
                raise SceneError("a partial velocity cannot be written to a scene", "velocity")
            entry["velocity"] = [c.velocity[j] for j in range(ch.nv)]
        cons.append(entry)
    for c in task.points:
        if c.above:
            cons.append({"at": c.time, "point": c.point, "above": c.position[2]})
        else:
            cons.append({"at": c.time, "point": c.point, "position": _axes_table(c.position)})
    for c in task.point_velocities:
        e = {"at": c.time, "point": c.point}
        lo, hi = _axes_table(c.lower), _axes_table(c.upper)
        same = {a: v for a, v in lo.items() if hi.get(a) == v}
        for key, table in (("point_velocity", same), ("point_velocity_min", lo), ("point_velocity_max", hi)):
            rest = table if key == "point_velocity" else {a: v for a, v in table.items() if a not in same}
            if rest:
                e[key] = rest
        cons.append(e)
    return cons


def _bound_entry(ch, b) -> dict:
    e = {"coordinate": ch.coord_names[b.index]} if b.kind == "coordinate" else {"force": ch.actuated_dofs[b.index]}
    if math.isfinite(b.lower):
        e["lower"] = b.lower
    if math.isfinite(b.upper):
        e["upper"] = b.upper
    return e


def _solver_entry(sd: dict) -> dict:
    """The [solver] table of ``Task.solver_defaults`` (the inverse of ``_solver_defaults``)."""
    d = SolverSpec()
    out = {"name": sd["solver"]} if "solver" in sd else {}
    out |= {
        "representation": sd.get("representation", d.representation),
        "max_iterations": sd.get("max_iterations", d.max_iterations),
        "tolerance": sd.get("tolerance", d.tolerance),
    }
    out |= {"refinements": sd["refinements"]} if sd.get("refinements") is not None else {}
    out |= {"time_limit": sd["time_limit"]} if sd.get("time_limit") is not None else {}
    return out | ({"compile": True} if sd.get("compile") else {})


def _timing_entries(task) -> dict:
    tm = task.timing
    if tm is None:
        return {}
    out = {}
    if not (tm.lower == tm.upper == task.duration):
        out |= {"duration_min": tm.lower, "duration_max": tm.upper}
    if tm.breaks:
        out |= {"free_phases": list(tm.breaks), "phase_min_fraction": tm.min_fraction}
        out["phase_max_fraction"] = tm.max_fraction
    return out


def task_to_toml(task) -> str:
    return tomli_w.dumps(task_to_scene(task))


def write_scene(scene: dict, path: Path) -> None:
    """A scene (a dict ready for TOML) written to ``path``, checked to read back first."""
    text = tomli_w.dumps(scene)
    parse_scene(tomllib.loads(text), str(Path(path).resolve()))
    Path(path).write_text(text)
