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
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from spacetime.mocap.bvh import ClipError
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
