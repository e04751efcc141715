"""From a clip to a scene: read, fit, detect contacts, and write what a solve needs.

``reference_of(character, spec, base)`` turns a scene's ``[clip]`` table into the ``Reference``
a ``track`` term follows (the scene reader calls it); ``import_clip`` makes a whole scene of a clip
(``spacetime import``): the character, the clip's time span on its own frames, the contact phases
read off the fit, and the objective (follow the clip, little effort).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spacetime.dynamics import root_residual, tangent_derivatives
from spacetime.mocap.bvh import ClipError, read_bvh
from spacetime.mocap.contacts import Phase, detect
from spacetime.mocap.fit import Fit, fit_clip, marker_frames
from spacetime.mocap.transform import move_footprints, retime, stretch_steps
from spacetime.task.objectives import Reference

# the objective a scene of a clip starts with: follow its markers and angles, at little effort
# (weights measured on the walk of the tests: the markers' term ~10× the effort's)
TRACK_MARKERS = 1e4  # 1/m²
TRACK_ANGLES = 1e2  # 1/rad²
TRACK_VELOCITIES = 1.0  # s²/rad², s²/m²
EFFORT = 1e-3
FRICTION = 1.0
SPEC_KEYS = ("file", "start", "end", "convention", "map", "unit", "weights", "stride", "footprints", "speed")


@dataclass(frozen=True, eq=False)
class Imported:
    """A clip made ready to solve: the fit, its contact phases and the reference to track."""

    fit: Fit
    phases: list
    reference: Reference
    spec: dict


def _spec(spec: dict, base: Path | None) -> dict:
    """A [clip] table checked and its file made absolute."""
    bad = sorted(set(spec) - set(SPEC_KEYS))
    if bad:
        raise ClipError("not a field of [clip]; its fields: " + ", ".join(SPEC_KEYS), bad[0])
    if "file" not in spec:
        raise ClipError('a [clip] table needs file = "clip.bvh"', "file")
    out = dict(spec)
    f = Path(str(spec["file"]))
    if not f.is_absolute() and base is not None:
        f = base / f
    out["file"] = str(f.resolve())
    for k in ("start", "end", "unit", "stride", "speed"):
        if k in out and (isinstance(out[k], bool) or not isinstance(out[k], (int, float))):
            raise ClipError(f"expected a number, got {out[k]!r}", k)
    if "map" in out and not isinstance(out["map"], dict):
        raise ClipError('expected a table {marker = "ClipJoint"}, got ' + repr(out["map"]), "map")
    return out


def fit_spec(character, spec: dict, base: Path | None = None) -> Imported:
    """Read and fit the clip a [clip] table names (and read its contacts off the fit)."""
    spec = _spec(spec, base)
    clip = read_bvh(spec["file"], unit=spec.get("unit")).window(spec.get("start"), spec.get("end"))
    fit = fit_clip(character, clip, spec.get("convention", "auto"), spec.get("map"), spec.get("weights"))
    phases = detect(character, fit.times, fit.q)
    ref = reference_from_fit(character, fit, phases, spec)
    if spec.get("stride", 1.0) != 1.0:
        free = bool(character.joints) and character.joints[0].type == "free"
        ref = stretch_steps(ref, spec["stride"], free_root=free)
    if spec.get("footprints"):
        ref = move_footprints(ref, spec["footprints"], phases)
    if spec.get("speed", 1.0) != 1.0:
        ref = retime(ref, spec["speed"])
    return Imported(fit, phases, ref, spec)


def reference_from_fit(character, fit: Fit, phases: list | None = None, spec: dict | None = None) -> Reference:
    """The Reference a track term follows, of a fit (and what the import measured: the raw
    clip's root force with the points of ``phases`` on the floor, none if not given). ``spec``
    is the [clip] table a scene writes for it; by default the fit's own (its file, window, unit
    and whole map), which fits the same way again."""
    if spec is None:
        c = fit.clip
        spec = {"file": str(Path(c.source).resolve()), "start": c.start, "end": c.start + c.duration}
        spec |= {"unit": c.unit, "map": dict(fit.map)}
    bodies = tuple(character.bodies[b].name for b, _ in marker_frames(character, fit.markers))
    offsets = np.array([fit.info["offsets"][n] for n in fit.markers])
    raw = root_residual(character, fit.times, fit.q, _active(fit, phases or []), friction=FRICTION)
    info = {
        "convention": fit.convention,
        "frames": int(fit.q.shape[0]),
        "frame_time": fit.clip.frame_time,
        "scale": fit.scale,
        "fit_seconds": fit.seconds,
        "fit_rms_marker_error": fit.rms_error,
        "clip_root_force": raw,
    }
    qd, _ = tangent_derivatives(character, fit.times, fit.q)
    return Reference(
        fit.times, fit.q, fit.markers, bodies, offsets, fit.targets, fit.weights, dict(spec or {}), info, qd
    )


def _active(fit: Fit, phases: list[Phase]) -> list[list[str]]:
    """The points on the floor at each frame."""
    out = [[] for _ in range(fit.q.shape[0])]
    for ph in phases:
        for k in range(ph.first, ph.last + 1):
            out[k].extend(ph.points)
    return out


def _s(x) -> float:
    """A time as a scene writes it: to the nanosecond (frame times are multiples of a 6-digit
    frame time; 0.23333310000000002 reads as 0.2333331)."""
    return round(float(x), 9)


def reference_of(character, spec: dict, base: Path | None = None) -> Reference:
    """The Reference a scene's [clip] table makes (its clip read and fitted)."""
    return fit_spec(character, spec, base).reference


def import_clip(
    path: str | Path,
    character: str = "humanoid",
    start: float | None = None,
    end: float | None = None,
    convention: str = "auto",
    map: dict | None = None,
    unit: float | None = None,
    name: str | None = None,
    stride: float = 1.0,
    speed: float = 1.0,
) -> tuple[dict, Imported]:
    """A scene (a dict ready for TOML) that tracks a clip with a built-in character, and what
    the import measured. The scene names the clip by its path as given."""
    from spacetime.model.characters import by_name

    ch = by_name(character)
    spec = {"file": str(path)}
    spec |= {} if start is None else {"start": float(start)}
    spec |= {} if end is None else {"end": float(end)}
    spec |= {} if convention == "auto" else {"convention": convention}
    spec |= {} if not map else {"map": dict(map)}
    spec |= {} if unit is None else {"unit": float(unit)}
    spec |= {} if stride == 1.0 else {"stride": float(stride)}
    spec |= {} if speed == 1.0 else {"speed": float(speed)}
    imp = fit_spec(ch, spec, Path.cwd())
    fit = imp.fit
    t = imp.reference.times  # the clip's own, or sped up
    contacts = [
        {"start": _s(t[ph.first]), "end": _s(t[ph.last]), "points": list(ph.points), "friction": FRICTION}
        for ph in imp.phases
    ]
    if not contacts:
        raise ClipError(
            f"{path}: no foot is ever low and still in this clip, so nothing holds the character up; "
            "pick a window where it stands, walks or lands (--start, --end)"
        )
    stem = name or Path(path).stem
    window = f"{fit.clip.start:g}–{fit.clip.start + fit.clip.duration:g} s"
    window += f", steps {stride:g}× as long" if stride != 1.0 else ""
    window += f", {speed:g}× as fast" if speed != 1.0 else ""
    scene = {
        "name": stem,
        "description": f"{Path(path).name} ({window}; skeleton: {fit.convention}) on the {character}: "
        "the physically valid motion nearest to the clip",
        "character": {"builtin": character},
        "time": {"duration": _s(t[-1]), "steps": int(len(t) - 1)},
        "clip": {k: v for k, v in spec.items()},
        "contact": contacts,
        "objective": [
            {"term": "track", "markers": TRACK_MARKERS, "angles": TRACK_ANGLES, "velocities": TRACK_VELOCITIES},
            {"term": "effort", "weight": EFFORT},
        ],
    }
    return scene, imp
