"""Edits of a scene, as the editor's protocol names them: each one a pure function from a scene
(the TOML's data, a dict) and the edit's fields to the new scene, checked by parsing it.

A bad edit raises ``SceneError`` naming the edit's field, the value and the fix; the scene the
caller holds is never changed (each edit works on a copy). Times are snapped to the grid's
samples (a constraint holds at a sample time).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from spacetime.core.errors import SceneError

# an edit's "op" → the function that makes it (see docs/design.md, "The editor's protocol")
EDITS: dict = {}


def edit(op: str):
    def register(fn):
        EDITS[op] = fn
        return fn

    return register


def apply_edit(scene: dict, message: dict, character=None, motion=None) -> dict:
    """The scene after the edit ``message`` ({"op": …, fields}). ``character``: the scene's
    character (the names of its points and coordinates); ``motion``: (t, q) of the motion on
    screen, for edits that start from it (a pose from the current frame, a dragged pose)."""
    op = message.get("op")
    if op not in EDITS:
        raise SceneError(f"unknown edit {op!r}; one of " + ", ".join(sorted(EDITS)), "op")
    return EDITS[op](copy.deepcopy(scene), message, character, motion)


# ------------------------------------------------------------------ fields


def _number(message: dict, key: str, lower: float | None = None, upper: float | None = None) -> float:
    v = message.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise SceneError(f"must be a number, got {v!r}", key)
    if lower is not None and v < lower:
        raise SceneError(f"must be at least {lower:g}, got {v:g}", key)
    if upper is not None and v > upper:
        raise SceneError(f"must be at most {upper:g}, got {v:g}", key)
    return float(v)


def _index(message: dict, key: str, items: list, what: str) -> int:
    i = message.get(key)
    if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < len(items):
        raise SceneError(f"no {what} {i!r}; the scene has {len(items)} (0 … {len(items) - 1})", key)
    return i


def sample_time(scene: dict, t: float, key: str = "time") -> float:
    """``t`` on the grid: the nearest sample time k·T/N, within the duration."""
    T, N = float(scene["time"]["duration"]), int(scene["time"]["steps"])
    if not -1e-9 <= t <= T + 1e-9:
        raise SceneError(f"{t:g} s is outside the motion (0 … {T:g} s)", key)
    k = int(round(t / T * N))
    return _clean(k * T / N)


def _clean(t: float) -> float:
    """A time as a scene says it (0.35, not 0.35000000000000003)."""
    return float(f"{t:.12g}")


def _value(v: float) -> float:
    """A coordinate or position as a scene says it: 12 digits, nothing below 1e-12 (a float32
    handle's 8e-17 is 0)."""
    return float(f"{round(float(v), 12):.12g}") + 0.0


def _time(scene, message, key="time") -> float:
    return sample_time(scene, _number(message, key), key)


def _same(a: float, b: float) -> bool:
    return abs(a - b) < 1e-9


def _axes_of(character, position, key: str) -> dict:
    """{x, y, z} of a dragged point (a planar character's y is not set: it moves in x-z)."""
    if not isinstance(position, list | tuple) or len(position) != 3:
        raise SceneError(f"must be [x, y, z] in m, got {position!r}", key)
    for v in position:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise SceneError(f"must be [x, y, z] of finite numbers (m), got {position!r}", key)
    names = ("x", "z") if character is not None and character.planar else ("x", "y", "z")
    return {a: _value(position["xyz".index(a)]) for a in names}


PARTICLE = "particle"  # a particle's one point: the particle itself (its coordinates are its position)


def point_names(character) -> list[str]:
    """The points a user can drag: a tree's named points (contacts, sites), a particle itself."""
    if not hasattr(character, "bodies"):
        return [PARTICLE]
    return [n for b in character.bodies for n, _ in b.points]


def _point_name(character, message) -> str:
    name = message.get("point")
    known = point_names(character) if character is not None else None
    if not isinstance(name, str) or (known is not None and name not in known):
        raise SceneError(f"unknown point {name!r}; the character's points: " + ", ".join(known or []), "point")
    return name


def _frame(motion, t: float) -> np.ndarray:
    """The configuration of the motion on screen at time t (its nearest sample)."""
    times, q = motion
    return np.asarray(q[int(np.argmin(np.abs(np.asarray(times) - t)))], float)


# ------------------------------------------------------------------ edits


@edit("point")
def point(scene, message, character, motion):
    """Drag a named point to a position at a time. Where a pose keyframe holds at that time the
    whole pose moves (inverse kinematics from the keyframe's pose, the dragged point onto the
    position: ``mode`` "pose"); elsewhere the point's constraint at that time is set or moved
    (``mode`` "point"). ``mode`` "auto" (default) picks by what the time holds."""
    t = _time(scene, message)
    name = _point_name(character, message)
    target = _axes_of(character, message.get("position"), "position")
    mode = message.get("mode", "auto")
    if mode not in ("auto", "point", "pose"):
        raise SceneError(f"must be auto, point or pose, got {mode!r}", "mode")
    cons = scene.setdefault("constraint", [])
    keyframe = next((c for c in cons if _same(c["at"], t) and c.get("pose") is not None), None)
    if name == PARTICLE and not hasattr(character, "bodies"):  # its position is its pose
        entry = keyframe or {"at": t}
        if keyframe is None:
            cons.append(entry)
        if isinstance(entry.get("pose"), list):
            entry["pose"] = [target[c] for c in character.coord_names]
        else:
            entry["pose"] = {**(entry.get("pose") or {}), **{c: target[c] for c in character.coord_names}}
        return scene
    if mode == "pose" or (mode == "auto" and keyframe is not None):
        return _drag_pose(scene, t, name, target, keyframe, character, motion)
    for c in cons:
        if _same(c["at"], t) and c.get("point") == name and c.get("position") is not None:
            c["position"] = target
            return scene
    cons.append({"at": t, "point": name, "position": target})
    return scene


def _drag_pose(scene, t, name, target, keyframe, character, motion):
    """The keyframe's pose moved the least (``nearest_pose``) to put the dragged point at the
    target. Points in contact at that time stay where they are — except those on the dragged
    point's own body, which move with it (drag a foot on the ground and the foot slides whole)."""
    from spacetime.dynamics import forward_kinematics, nearest_pose

    if character is None:
        raise SceneError("a pose is dragged with the scene's character", "point")
    if keyframe is not None and isinstance(keyframe["pose"], list) and len(keyframe["pose"]) == character.nq:
        q0 = np.asarray(keyframe["pose"], float)
    elif motion is not None:
        q0 = _frame(motion, t)
    else:
        q0 = character.rest
    xyz = [target.get(a) for a in "xyz"]
    given = [v is not None for v in xyz]  # (a planar character's y is free for every point)
    now = forward_kinematics(character, q0)["point"]
    moved = [xyz[a] - now[name][a] if given[a] else 0.0 for a in range(3)]
    body = character.point(name)[0]
    targets = {name: xyz}
    for p in _in_contact(scene, t):
        if p == name or p not in now:
            continue
        shift = moved if character.point(p)[0] == body else [0.0, 0.0, 0.0]
        targets[p] = [float(now[p][a] + shift[a]) if given[a] else None for a in range(3)]
    ik = nearest_pose(character, targets, q0=q0)
    if not ik.reached:
        worst = max(ik.errors, key=ik.errors.get)
        raise SceneError(
            f"no pose puts {name} at {_fmt(xyz)} with the points in contact held (off by "
            f"{ik.errors[worst]:.3g} m at {worst}); drag it within reach",
            "position",
        )
    pose = [_value(v) for v in ik.q]
    if keyframe is None:
        keyframe = {"at": t}
        scene["constraint"].append(keyframe)
    keyframe["pose"] = pose
    return scene


def _in_contact(scene, t: float) -> list[str]:
    """The named points of the contact phases that hold at time t."""
    out = []
    for ph in scene.get("contact", []):
        if ph["start"] - 1e-9 <= t <= ph["end"] + 1e-9:
            out += [p for p in ph.get("points", []) if p not in out]
    return out


def _fmt(xyz) -> str:
    return "(" + ", ".join("free" if v is None else f"{v:.3g}" for v in xyz) + ")"


@edit("pose")
def pose(scene, message, character, motion):
    """Add a pose keyframe at a time (or replace the one there): ``pose`` the coordinates, or
    absent for the motion's pose at that time; ``velocity`` optional (0: at rest)."""
    t = _time(scene, message)
    values = message.get("pose")
    if values is None:
        if motion is None:
            raise SceneError("give the pose's coordinates (no motion to take it from yet)", "pose")
        values = [_value(v) for v in _frame(motion, t)]
    elif not isinstance(values, list) or (character is not None and len(values) != character.nq):
        n = character.nq if character is not None else "nq"
        raise SceneError(f"must be a list of the {n} coordinates, got {values!r}", "pose")
    cons = scene.setdefault("constraint", [])
    entry = next((c for c in cons if _same(c["at"], t) and c.get("pose") is not None), None)
    if entry is None:
        entry = {"at": t}
        cons.append(entry)
    entry["pose"] = list(values)
    if "velocity" in message:
        entry["velocity"] = message["velocity"]
    return scene


@edit("move")
def move(scene, message, character, motion):
    """Move constraint ``index`` (a keyframe, a point's target) to another time."""
    cons = scene.get("constraint", [])
    i = _index(message, "index", cons, "constraint")
    cons[i]["at"] = _time(scene, message)
    return scene


@edit("delete")
def delete(scene, message, character, motion):
    """Delete constraint ``index``."""
    cons = scene.get("constraint", [])
    del cons[_index(message, "index", cons, "constraint")]
    return scene


def _phase_times(scene, message, entry=None) -> tuple[float, float]:
    start = _time(scene, message, "start") if "start" in message or entry is None else entry["start"]
    end = _time(scene, message, "end") if "end" in message or entry is None else entry["end"]
    if not end > start:
        raise SceneError(f"a contact phase ends after it starts; got {start:g} … {end:g} s", "end")
    return start, end


@edit("contact")
def contact(scene, message, character, motion):
    """Add a contact phase (no ``index``) or change phase ``index``: ``start``, ``end`` (s),
    ``points`` (named points; default: a new phase takes the points of the scene's first phase)."""
    phases = scene.setdefault("contact", [])
    if message.get("index") is None:
        points = message.get("points") or (phases[0].get("points") if phases else None)
        if not points:
            raise SceneError("name the points in contact (the scene has no phase to copy them from)", "points")
        start, end = _phase_times(scene, message)
        entry = {"start": start, "end": end, "points": list(points)}
        for key in ("friction", "max_force", "ground"):
            if phases and key in phases[0]:
                entry[key] = phases[0][key]
        phases.append(entry)
        phases.sort(key=lambda p: p["start"])
        return scene
    entry = phases[_index(message, "index", phases, "contact phase")]
    entry["start"], entry["end"] = _phase_times(scene, message, entry)
    if message.get("points"):
        entry["points"] = list(message["points"])
    return scene


@edit("delete_contact")
def delete_contact(scene, message, character, motion):
    """Delete contact phase ``index``."""
    phases = scene.get("contact", [])
    del phases[_index(message, "index", phases, "contact phase")]
    return scene


@edit("duration")
def duration(scene, message, character, motion):
    """Change the duration to ``value`` s: every time (keyframes, contact phases, hints, free
    phases) scales with it, so the motion keeps its beats; the steps stay."""
    new = _number(message, "value", lower=1e-3)
    old = float(scene["time"]["duration"])
    s = new / old
    scene["time"]["duration"] = _clean(new)
    for key in ("duration_min", "duration_max"):
        if key in scene["time"]:
            scene["time"][key] = _clean(scene["time"][key] * s)
    if "free_phases" in scene["time"]:
        scene["time"]["free_phases"] = [_clean(x * s) for x in scene["time"]["free_phases"]]
    N = int(scene["time"]["steps"])
    snap = lambda t: _clean(round(t * s / new * N) * new / N)  # noqa: E731
    for c in scene.get("constraint", []) + scene.get("hint", []):
        c["at"] = snap(c["at"])
    for p in scene.get("contact", []):
        p["start"], p["end"] = snap(p["start"]), snap(p["end"])
    return scene


@edit("objective")
def objective(scene, message, character, motion):
    """Set objective ``index``'s ``weight`` (≥ 0), or any of its own parameters (``set``: {name:
    value})."""
    objs = scene.get("objective", [])
    entry = objs[_index(message, "index", objs, "objective")]
    if "weight" in message:
        entry["weight"] = _number(message, "weight", lower=0.0)
    for k, v in (message.get("set") or {}).items():
        if k in ("term", "name"):
            raise SceneError(f"{k} is not a parameter; add or remove a term instead", "set")
        entry[k] = v
    return scene


@edit("add_objective")
def add_objective(scene, message, character, motion):
    """Add an objective term (a style: ``term`` by its registered name, ``weight``, its own
    parameters in ``params``)."""
    term = message.get("term")
    if not isinstance(term, str):
        raise SceneError(f"must be a term's name, got {term!r}", "term")
    entry = {"term": term, **(message.get("params") or {})}
    if "weight" in message:
        entry["weight"] = _number(message, "weight", lower=0.0)
    scene.setdefault("objective", []).append(entry)
    return scene


@edit("remove_objective")
def remove_objective(scene, message, character, motion):
    """Remove objective ``index`` (a scene keeps at least one)."""
    objs = scene.get("objective", [])
    i = _index(message, "index", objs, "objective")
    if len(objs) == 1:
        raise SceneError("a scene needs at least one objective; add another before removing this one", "index")
    del objs[i]
    return scene


@edit("scene")
def whole(scene, message, character, motion):
    """Replace the whole scene (``scene``: the TOML's data)."""
    new = message.get("scene")
    if not isinstance(new, dict):
        raise SceneError("must be a scene's data (a table)", "scene")
    return copy.deepcopy(new)
