"""Scene files: a TOML mapping onto the Python API, validated field by field.

A scene is never a second implementation: every entry becomes one call on ``Task``, and every
error — of type (pydantic) or of meaning (the Task API) — comes back as one ``SceneError`` naming
the entry's path (``constraint[2].at``), the bad value and what is expected.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any, Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from spacetime.core.errors import ModelError, SceneError, SpacetimeError, TaskError
from spacetime.model import Particle, load_character
from spacetime.model import characters as builtin_characters
from spacetime.pipeline import SOLVER_CHOICES
from spacetime.task import TERMS, Task
from spacetime.transcription import REPRESENTATIONS

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=False)


class MuscleSpec(_Strict):
    stiffness: float = Field(50.0, gt=0, description="k_s, N·m/rad")
    damping: float = Field(0.5, ge=0, description="k_d, N·m·s/rad")
    joints: list[str] | None = None


class CharacterSpec(_Strict):
    builtin: Literal[tuple(builtin_characters.MAKERS)] | None = Field(None, description="a built-in character")
    file: str | None = Field(None, description="an MJCF (.xml) or URDF (.urdf) file, relative to the scene")
    muscles: MuscleSpec | None = None
    mass: float = Field(1.0, gt=0, description="kg (particle: the point; arm3: each link)")
    dim: Literal[2, 3] = 2
    length: float = Field(0.5, gt=0, description="m (arm3: each link)")
    head_mass: float = Field(0.5, gt=0, description="kg (luxo: the shade)")

    def params(self) -> dict:
        if self.builtin == "particle":
            return {"mass": self.mass, "dim": self.dim}
        if self.builtin == "luxo":
            return {"head_mass": self.head_mass}
        if self.builtin in ("biped5", "biped5-pinned", "humanoid"):
            return {}
        return {"mass": self.mass, "length": self.length}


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
    friction: float = Field(1.0, gt=0)


class ContactSpec(_Strict):
    start: float = Field(description="s")
    end: float = Field(description="s")
    points: list[str] = Field(min_length=1)
    ground: float = Field(0.0, description="height of the ground plane, m")
    friction: float = Field(1.0, gt=0)
    max_force: float | None = Field(None, gt=0, description="largest normal force per point, N")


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
    term: Literal[TERMS.names()]
    weight: float = Field(1.0, ge=0)
    name: str | None = None


class LevelSpec(_Strict):
    body: str
    tolerance: float = Field(gt=0, description="rad")
    pose: list[float] | None = Field(None, description="the reference pose (default: the character's rest pose)")


class SolverSpec(_Strict):
    # unset: the Python API runs IPOPT, `spacetime solve` runs "auto"
    name: Literal[SOLVER_CHOICES] | None = None
    representation: Literal[REPRESENTATIONS.names()] = "fd"
    max_iterations: int = Field(1000, ge=1)
    tolerance: float = Field(1e-9, gt=0)
    compile: bool = False  # the stage derivatives as compiled C, cached on disk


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
    ch_spec = scene.character
    if (ch_spec.builtin is None) == (ch_spec.file is None):
        raise SceneError('give exactly one of builtin = "..." or file = "model.xml"', "character")
    if ch_spec.file is not None:
        for k in sorted({"mass", "dim", "length", "head_mass"} & ch_spec.model_fields_set):
            raise SceneError(f"a character from a file has no parameter {k!r}; remove it", f"character.{k}")
        path = Path(ch_spec.file)
        if not path.is_absolute():
            path = Path(source).resolve().parent / path
        try:
            ch = load_character(path)
        except ModelError as e:
            raise SceneError(str(e), "character.file") from None
    else:
        fixed = {"biped5", "biped5-pinned", "humanoid"}
        unknown = {
            "particle": {"length", "muscles", "head_mass"},
            "arm3": {"dim", "head_mass"},
            "luxo": {"dim", "length", "mass"},
        }.get(ch_spec.builtin, {"dim", "length", "mass", "head_mass"})
        for k in sorted(unknown & ch_spec.model_fields_set):
            raise SceneError(f"{ch_spec.builtin} has no parameter {k!r}; remove it", f"character.{k}")
        ch = builtin_characters.by_name(ch_spec.builtin, **({} if ch_spec.builtin in fixed else ch_spec.params()))
    if ch_spec.muscles is not None:
        ms = ch_spec.muscles
        try:
            ch = ch.with_muscles(ms.stiffness, ms.damping, ms.joints)
        except SpacetimeError as e:
            raise SceneError(str(e), "character.muscles") from None
    name = scene.name or Path(source).stem
    try:
        task = Task(ch, duration=scene.time.duration, steps=scene.time.steps, name=name)
    except TaskError as e:
        raise SceneError(e.message, "time." + (e.field or "")) from None
    task.description = scene.description

    def call(field: str, fn, *args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except SpacetimeError as e:
            # the API may know the exact entry (constraint[0].velocity rather than .pose)
            inner = getattr(e, "field", None)
            where = inner if inner and inner.startswith(field.split(".")[0] + ".") else field
            raise SceneError(getattr(e, "message", str(e)), where) from None

    for i, c in enumerate(scene.constraint):
        at = call(f"constraint[{i}].at", task.at, c.at, f"constraint[{i}]")
        if c.pose is None and c.velocity is None and c.point is None:
            raise SceneError("prescribes nothing; give pose, velocity, or point and position", f"constraint[{i}]")
        pv = {"velocity": c.point_velocity, "lower": c.point_velocity_min, "upper": c.point_velocity_max}
        if any(v is not None for v in pv.values()):
            if c.point is None:
                raise SceneError("point_velocity needs a point", f"constraint[{i}]")
            args = {k: _axes(v, f"constraint[{i}].point_velocity") for k, v in pv.items() if v is not None}
            call(f"constraint[{i}].point_velocity", at.point_velocity, c.point, **args)
            if c.position is None and c.above is None and c.pose is None and c.velocity is None:
                continue
        if c.point is not None and c.above is not None:
            if c.position is not None:
                raise SceneError(
                    "give a point either a position or a height to stay above, not both", f"constraint[{i}]"
                )
            call(f"constraint[{i}].above", at.above, c.point, c.above)
            if c.pose is None and c.velocity is None:
                continue
        elif (c.point is None) != (c.position is None):
            raise SceneError("a point needs a position (or above = height) and a position a point", f"constraint[{i}]")
        elif c.point is not None:
            call(f"constraint[{i}].point", at.point, c.point, _axes(c.position, f"constraint[{i}].position"))
            if c.pose is None and c.velocity is None:
                continue
        fld = f"constraint[{i}]"
        vel = None if c.velocity is None else _values(c.velocity, fld + ".velocity")
        values = None if c.pose is None else _values(c.pose, fld + ".pose")
        if isinstance(values, dict):  # some coordinates by name
            call(fld + ".pose", at.pose, velocity=vel, **values)
        elif values is not None:
            call(fld + ".pose", at.pose, values, velocity=vel)
        else:
            call(fld + ".velocity", at.velocity, vel)
    for i, c in enumerate(scene.contact):
        during = call(f"contact[{i}]", task.during, c.start, c.end, f"contact[{i}]")
        call(
            f"contact[{i}].points",
            during.contact,
            *c.points,
            ground=c.ground,
            friction=c.friction,
            max_force=c.max_force,
        )
    for i, b in enumerate(scene.bound):
        if (b.coordinate is None) == (b.force is None):
            raise SceneError('give exactly one of coordinate = "..." or force = "..."', f"bound[{i}]")
        if b.lower is None and b.upper is None:
            raise SceneError("gives neither lower nor upper", f"bound[{i}]")
        if b.coordinate is not None:
            call(f"bound[{i}].coordinate", task.bound, b.coordinate, b.lower, b.upper)
        else:
            call(f"bound[{i}].force", task.bound_force, b.force, b.lower, b.upper)
    for i, fl in enumerate(scene.force_limit):
        call(f"force_limit[{i}].maximum", task.limit_force, fl.maximum)
    ts = scene.time
    if (ts.duration_min is None) != (ts.duration_max is None):
        raise SceneError("a free duration needs both duration_min and duration_max", "time")
    if ts.duration_min is not None:
        call("time.duration_min", task.free_duration, ts.duration_min, ts.duration_max)
    if ts.free_phases:
        call(
            "time.free_phases",
            task.free_phases,
            *ts.free_phases,
            min_fraction=ts.phase_min_fraction,
            max_fraction=ts.phase_max_fraction,
        )
    for i, lv in enumerate(scene.level):
        call(f"level[{i}]", task.keep_level, lv.body, lv.tolerance, lv.pose)
    for i, o in enumerate(scene.objective):
        call(f"objective[{i}]", task.minimize, _term(o, f"objective[{i}]"), o.weight, o.name)
    if scene.periodic is not None:
        per = scene.periodic
        call(
            "periodic",
            task.periodic,
            [tuple(p) for p in per.swap],
            per.shift,
            per.impact,
            per.friction,
            swap_bodies=[tuple(p) for p in per.swap_bodies],
        )
    for i, h in enumerate(scene.hint):
        at = call(f"hint[{i}].at", task.hint, h.at, f"hint[{i}]")
        if h.pose is None and h.point is None:
            raise SceneError("a hint gives a pose, or a point and its position", f"hint[{i}]")
        if h.pose is not None:
            call(f"hint[{i}].pose", at.pose, **h.pose)
        if (h.point is None) != (h.position is None):
            raise SceneError("a hint's point needs a position and a position a point", f"hint[{i}]")
        if h.point is not None:
            call(f"hint[{i}].point", at.point, h.point, _axes(h.position, f"hint[{i}].position"))
    task.solver_defaults = (
        ({} if scene.solver.name is None else {"solver": scene.solver.name})
        | {
            "representation": scene.solver.representation,
            "max_iterations": scene.solver.max_iterations,
            "tolerance": scene.solver.tolerance,
        }
        | ({"compile": True} if scene.solver.compile else {})
    )
    return task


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
    if p.suffix == ".toml" or p.exists():
        if not p.exists():
            raise SceneError(f"no such file {str(p)!r}", "scene")
        return p
    q = EXAMPLES / f"{name_or_path}.toml"
    if q.exists():
        return q
    names = ", ".join(sorted(f.stem for f in EXAMPLES.glob("*.toml")))
    raise SceneError(f"{str(name_or_path)!r} is neither a scene file nor a built-in example ({names})", "scene")


def load_scene(name_or_path: str | Path):
    """A ``Task`` from a TOML scene file or a built-in example name (``spacetime examples``)."""
    p = scene_path(name_or_path)
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"is not valid TOML: {e}", str(p)) from None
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
    if isinstance(ch, Particle):
        char = {"builtin": "particle", "mass": ch.mass, "dim": ch.nq}
    elif ch.name in ("arm3", "luxo", "biped5", "biped5-pinned", "humanoid"):
        char = {"builtin": ch.name}
        if ch.name == "arm3":
            char |= {"mass": ch.bodies[0].mass, "length": -ch.bodies[1].pos[2]}
        if ch.name == "luxo":
            char["head_mass"] = ch.bodies[-1].mass
        if ch.muscle_dofs:
            ks, kd = next(m for m in ch.muscles if m is not None)
            char["muscles"] = {"stiffness": ks, "damping": kd, "joints": list(ch.muscle_dofs)}
    elif getattr(ch, "source", None):
        char = {"file": ch.source}
    else:
        raise SceneError(f"cannot write a scene for the character {ch.name!r}", "character")
    names = ch.coord_names
    cons = []
    for c in task.poses:
        entry: dict = {"at": c.time}
        if c.coords:
            entry["pose"] = {names[j]: v for j, v in sorted(c.coords.items())}
        if c.velocity:
            if len(c.velocity) == ch.nv:
                entry["velocity"] = [c.velocity[j] for j in range(ch.nv)]
            else:
                raise SceneError("a partial velocity cannot be written to a scene", "velocity")
        cons.append(entry)
    for c in task.points:
        if c.above:
            cons.append({"at": c.time, "point": c.point, "above": c.position[2]})
        else:
            where = {a: v for a, v in zip("xyz", c.position) if v is not None}
            cons.append({"at": c.time, "point": c.point, "position": where})
    for c in task.point_velocities:
        e = {"at": c.time, "point": c.point}
        lo = {a: v for a, v in zip("xyz", c.lower) if v is not None}
        hi = {a: v for a, v in zip("xyz", c.upper) if v is not None}
        same = {a: v for a, v in lo.items() if hi.get(a) == v}
        if same:
            e["point_velocity"] = same
        if {a: v for a, v in lo.items() if a not in same}:
            e["point_velocity_min"] = {a: v for a, v in lo.items() if a not in same}
        if {a: v for a, v in hi.items() if a not in same}:
            e["point_velocity_max"] = {a: v for a, v in hi.items() if a not in same}
        cons.append(e)
    hints = [{"at": c.time, "pose": {names[j]: v for j, v in sorted(c.coords.items())}} for c in task.hint_poses]
    hints += [
        {"at": c.time, "point": c.point, "position": {a: v for a, v in zip("xyz", c.position) if v is not None}}
        for c in task.hint_points
    ]
    bounds = []
    for b in task.bounds:
        e = {"coordinate": names[b.index]} if b.kind == "coordinate" else {"force": ch.actuated_dofs[b.index]}
        if math.isfinite(b.lower):
            e["lower"] = b.lower
        if math.isfinite(b.upper):
            e["upper"] = b.upper
        bounds.append(e)
    scene = {
        "name": task.name,
        "description": task.description,
        "character": char,
        "time": {"duration": task.duration, "steps": task.steps} | _timing_entries(task),
        "constraint": cons,
        "bound": bounds,
        "force_limit": [{"maximum": f.maximum} for f in task.force_limits],
        "contact": [
            {"start": c.start, "end": c.end, "points": list(c.points), "ground": c.ground, "friction": c.friction}
            | ({} if c.max_force is None else {"max_force": c.max_force})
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
    sd = task.solver_defaults
    if sd:
        scene["solver"] = (
            ({"name": sd["solver"]} if "solver" in sd else {})
            | {
                "representation": sd.get("representation", "fd"),
                "max_iterations": sd.get("max_iterations", 1000),
                "tolerance": sd.get("tolerance", 1e-9),
            }
            | ({"compile": True} if sd.get("compile") else {})
        )
    return {k: v for k, v in scene.items() if v != []}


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
