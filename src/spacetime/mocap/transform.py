"""Transformations of a tracked clip (Popović & Witkin 1999), as what the track term follows.

Each changes the ``Reference`` (the markers' places, the fitted start), not the clip: the solve
then finds the physically valid motion nearest to the changed clip, with the clip's joint angles
(its style) kept as they were. A scene asks for them in its ``[clip]`` table:

* ``stride = 1.2``: steps 20 % longer in the same time. The pelvis's horizontal path from its
  start is stretched by the factor, and so is each foot's (its footprints move apart, its swings
  lengthen); the knees move halfway between their hip's shift and their foot's; every other
  marker moves with the pelvis.
* ``speed = 1.25``: the clip played 25 % faster (its times divided by the factor; the scene's
  duration and contact times with them).
* ``footprints = [{ foot = "left", at = 0.4, move = [0.05, 0.1] }]``: one footprint moved (m, in
  the scene's x and y): the foot's markers during the stance that holds ``at`` (s on the clip's
  time) move by ``move``, and during the swings on either side of it by a share that runs
  linearly from the foot's last stance before (or the clip's start) and back to its next stance
  (none: the rest of the clip follows the moved foot); its knee moves by half as much, every
  other marker stays. Several may be given.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from spacetime.mocap.bvh import ClipError
from spacetime.mocap.contacts import runs
from spacetime.task.objectives import Reference


def _factor(v, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or not 0.2 <= v <= 5.0:
        raise ClipError(f"expected a factor between 0.2 and 5, got {v!r}", name)
    return float(v)


def stretch_steps(ref: Reference, factor: float, free_root: bool = True) -> Reference:
    """Steps ``factor`` times as long, in the same time (see the module)."""
    factor = _factor(factor, "stride")
    if "pelvis" not in ref.markers:
        raise ClipError("stretching steps needs the pelvis marker", "stride")
    T = ref.targets.copy()
    pelvis = T[:, ref.markers.index("pelvis"), :2]
    shift_pelvis = (factor - 1.0) * (pelvis - pelvis[0])  # (F, 2)
    side_of = {}
    for i, b in enumerate(ref.bodies):
        for side in ("left", "right"):
            if b == f"foot_{side}":
                side_of[i] = side
    foot_shift = {}
    for side in ("left", "right"):
        on_foot = [i for i, s in side_of.items() if s == side]
        if on_foot:
            p = T[:, on_foot, :2].mean(axis=1)
            foot_shift[side] = (factor - 1.0) * (p - p[0])
    for i, b in enumerate(ref.bodies):
        if i in side_of:
            T[:, i, :2] += foot_shift[side_of[i]]
        elif b.startswith("shank_") and b.split("_")[-1] in foot_shift:
            T[:, i, :2] += 0.5 * (shift_pelvis + foot_shift[b.split("_")[-1]])
        else:
            T[:, i, :2] += shift_pelvis
    q = ref.q.copy()
    qd = None if ref.qd is None else ref.qd.copy()
    if free_root:  # the fitted start's root travels as far, as fast
        q[:, :2] = q[0, :2] + factor * (q[:, :2] - q[0, :2])
        if qd is not None:
            qd[:, :2] *= factor
    return replace(ref, targets=T, q=q, qd=qd, info={**ref.info, "stride": factor})


def retime(ref: Reference, speed: float) -> Reference:
    """The clip played ``speed`` times as fast."""
    speed = _factor(speed, "speed")
    qd = None if ref.qd is None else ref.qd * speed
    return replace(ref, times=ref.times / speed, qd=qd, info={**ref.info, "speed": speed})


def move_footprints(ref: Reference, moves, phases) -> Reference:
    """Footprints moved (see the module); ``phases`` the clip's contact phases (``mocap.contacts``),
    which tell each foot's stances."""
    if not isinstance(moves, (list, tuple)):
        raise ClipError(
            f'expected a list of {{foot = "left", at = 0.4, move = [0.05, 0.1]}}, got {moves!r}', "footprints"
        )
    T = ref.targets.copy()
    F = T.shape[0]
    for i, mv in enumerate(moves):
        side, at, d = _footprint(mv, i, ref.times)
        down = np.zeros(F, dtype=bool)
        for ph in phases:
            if any(p.endswith("_" + side) for p in ph.points):
                down[ph.first : ph.last + 1] = True
        stances = runs(down)
        k = int(np.argmin(np.abs(ref.times - at)))
        which = [j for j, (a, b) in enumerate(stances) if a <= k <= b]
        if not which:
            said = ", ".join(f"{ref.times[a]:.3g}–{ref.times[b]:.3g} s" for a, b in stances) or "none"
            raise ClipError(
                f"the {side} foot is not on the ground at t = {at:g} s; its stances: {said}", f"footprints[{i}].at"
            )
        j = which[0]
        first, last = stances[j]
        share = np.zeros(F)
        share[first : last + 1] = 1.0
        start = stances[j - 1][1] if j > 0 else 0  # the swing into it: from the last stance (or the start)
        if first > start:
            share[start : first + 1] = np.maximum(share[start : first + 1], np.linspace(0.0, 1.0, first - start + 1))
        if j + 1 < len(stances):  # the swing out of it, back to the next stance
            end = stances[j + 1][0]
            share[last : end + 1] = np.maximum(share[last : end + 1], np.linspace(1.0, 0.0, end - last + 1))
        else:
            share[last:] = 1.0
        for m, b in enumerate(ref.bodies):
            if b == f"foot_{side}":
                T[:, m, :2] += share[:, None] * d
            elif b == f"shank_{side}":
                T[:, m, :2] += 0.5 * share[:, None] * d
    return replace(ref, targets=T, info={**ref.info, "footprints": [dict(m) for m in moves]})


def _footprint(mv, i: int, times) -> tuple[str, float, np.ndarray]:
    where = f"footprints[{i}]"
    if not isinstance(mv, dict) or set(mv) != {"foot", "at", "move"}:
        raise ClipError(f'expected {{foot = "left", at = 0.4, move = [0.05, 0.1]}}, got {mv!r}', where)
    if mv["foot"] not in ("left", "right"):
        raise ClipError(f'foot is "left" or "right", got {mv["foot"]!r}', f"{where}.foot")
    at = mv["at"]
    if isinstance(at, bool) or not isinstance(at, (int, float)) or not times[0] <= at <= times[-1]:
        raise ClipError(f"expected a time within the clip (0 to {times[-1]:g} s), got {at!r}", f"{where}.at")
    d = mv["move"]
    ok = isinstance(d, (list, tuple)) and len(d) == 2
    if not ok or not all(not isinstance(x, bool) and isinstance(x, (int, float)) and np.isfinite(x) for x in d):
        raise ClipError(f"expected [dx, dy] in m, got {d!r}", f"{where}.move")
    return mv["foot"], float(at), np.asarray(d, float)
