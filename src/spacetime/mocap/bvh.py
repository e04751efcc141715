"""BVH motion capture files in: a clip's skeleton and its joints' world positions over time.

The text is parsed by bvhio (pinned: its channel orders, Euler angles and end sites); this file
turns bvhio's per-joint local poses into world positions in spacetime's axes. BVH files are y-up
by convention, as ``export.write_bvh`` writes them: (x, y, z)_file → (x, −z, y) here, z up, the
inverse of the exporter's rotation, so a motion written and read back lands where it was.

Lengths stay in the file's unit (BVH has none; most clips are in centimetres): ``Clip.unit`` is a
guess from the skeleton's height that a reader can override, and a fit to a character scales by
its limb lengths anyway (``mocap.fit``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from spacetime.core.errors import TaskError

# file axes (y up) → spacetime's (z up): the inverse of export.C
TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
END = "/end"  # an end site's name: its joint's name and this


class ClipError(TaskError):
    """A motion capture file that cannot be read or used, or a [clip] table's bad entry; the
    message names the file (or ``field`` the entry) and the fix."""


@dataclass(frozen=True, eq=False)
class Clip:
    """A motion capture clip: joints (end sites included, named ``<joint>/end``), their parents
    (−1 for the root), and every joint's world position in every frame, (F, J, 3) in the file's
    unit, z up. ``unit`` is metres per file unit; ``start`` the time of the first frame in the
    file (a window keeps it). ``root_rotation`` (F, 3, 3): the root joint's world rotation from
    the skeleton's rest pose (BVH's zero channels); ``rest`` (J, 3): every joint's place in that
    rest pose, root at the origin, in the file's unit; both z up, None when not known."""

    source: str
    names: tuple[str, ...]
    parents: tuple[int, ...]
    frame_time: float
    positions: np.ndarray
    unit: float
    start: float = 0.0
    root_rotation: np.ndarray | None = None
    rest: np.ndarray | None = None

    @property
    def frames(self) -> int:
        return self.positions.shape[0]

    @property
    def duration(self) -> float:
        return (self.frames - 1) * self.frame_time

    @property
    def times(self) -> np.ndarray:
        """Each frame's time from the clip's first frame (s)."""
        return np.arange(self.frames) * self.frame_time

    def index(self, name: str) -> int:
        if name not in self.names:
            raise ClipError(f"{self.source}: the clip has no joint {name!r}; its joints: " + ", ".join(self.names))
        return self.names.index(name)

    def position(self, name: str) -> np.ndarray:
        """(F, 3) world positions of a joint, in metres."""
        return self.positions[:, self.index(name)] * self.unit

    def window(self, start: float | None = None, end: float | None = None) -> Clip:
        """The frames with start ≤ t ≤ end (s, from the first frame), as a clip of its own."""
        t = self.times
        lo = 0.0 if start is None else float(start)
        hi = t[-1] if end is None else float(end)
        if not (0.0 <= lo < hi) or lo > t[-1] + 1e-9:
            raise ClipError(
                f"{self.source}: start {lo:g} s and end {hi:g} s do not select a window of the clip "
                f"(0 to {t[-1]:g} s); give 0 ≤ start < end"
            )
        tol = 0.01 * self.frame_time  # a frame time written to 6 digits (0.033333) drifts
        keep = np.flatnonzero((t >= lo - tol) & (t <= hi + tol))
        if keep.size < 2:
            raise ClipError(f"{self.source}: the window {lo:g}–{hi:g} s holds fewer than two frames; widen it")
        return Clip(
            self.source,
            self.names,
            self.parents,
            self.frame_time,
            self.positions[keep].copy(),
            self.unit,
            float(self.start + keep[0] * self.frame_time),
            None if self.root_rotation is None else self.root_rotation[keep].copy(),
            self.rest,
        )


def guess_unit(positions: np.ndarray) -> float:
    """Metres per file unit from the skeleton's height in its first frame: a person-sized clip
    more than 10 units tall is in centimetres, more than 3 in inches, else metres."""
    height = float(np.ptp(positions[0, :, 2]))
    if height > 10.0:
        return 0.01
    if height > 3.0:
        return 0.0254
    return 1.0


def read_bvh(path: str | Path, unit: float | None = None) -> Clip:
    """A BVH file's clip: every joint's (and end site's) world position in every frame."""
    with warnings.catch_warnings():  # bvhio imports PyGLM by its older name, which warns
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        import bvhio  # a kept parser, imported only when a clip is read

    p = Path(path)
    if not p.is_file():
        raise ClipError(f"no such file {str(p)!r}; give the path of a .bvh file")
    try:
        bvh = bvhio.readAsBvh(str(p))
    except (SyntaxError, ValueError, IndexError, AttributeError, UnicodeDecodeError) as e:
        where = getattr(e, "lineno", None)
        raise ClipError(
            f"{p}: not a BVH file bvhio can read ({e}{'' if where is None else f', line {where}'})"
        ) from None
    if not bvh.FrameCount or bvh.FrameTime is None or not bvh.FrameTime > 0:
        raise ClipError(f"{p}: the file has no frames (Frames: {bvh.FrameCount}, Frame Time: {bvh.FrameTime})")
    joints = [j for j, _, _ in bvh.Root.layout()]
    F = len(joints[0].Keyframes)
    if F != bvh.FrameCount or any(len(j.Keyframes) != F for j in joints):
        raise ClipError(f"{p}: its header says {bvh.FrameCount} frames but {F} were read; the file is cut short")
    names, parents, local_p, local_q = [], [], [], []
    index = {id(j): i for i, j in enumerate(joints)}
    for j in joints:
        names.append(j.Name)
        parents.append(-1)
        local_p.append([[k.Position.x, k.Position.y, k.Position.z] for k in j.Keyframes])
        local_q.append([[k.Rotation.w, k.Rotation.x, k.Rotation.y, k.Rotation.z] for k in j.Keyframes])
    for j in joints:
        for c in j.Children:
            parents[index[id(c)]] = index[id(j)]
    P = np.asarray(local_p, float).transpose(1, 0, 2)  # (F, J, 3) in the parent's frame
    Q = np.asarray(local_q, float).transpose(1, 0, 2)  # (F, J, 4) w, x, y, z
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(Q))):
        raise ClipError(f"{p}: the motion holds numbers that are not finite (nan or inf)")
    R = Rotation.from_quat(Q.reshape(-1, 4), scalar_first=True).as_matrix().reshape(*Q.shape[:2], 3, 3)
    world_p = np.zeros_like(P)
    world_R = np.zeros_like(R)
    for i, par in enumerate(parents):  # parents come before children in bvhio's layout
        if par < 0:
            world_p[:, i], world_R[:, i] = P[:, i], R[:, i]
        else:
            world_p[:, i] = world_p[:, par] + np.einsum("fij,fj->fi", world_R[:, par], P[:, i])
            world_R[:, i] = world_R[:, par] @ R[:, i]
    # the rest pose: every rotation zero, the offsets (the first frame's, where a joint has
    # position channels of its own) from a root at the origin
    rest = np.zeros((len(joints), 3))
    for i, par in enumerate(parents):
        if par >= 0:
            rest[i] = rest[par] + P[0, i]
    # end sites: a leaf's tip, fixed in its frame
    ends, rest_ends = [], []
    for i, j in enumerate(joints):
        if not j.Children:
            tip = np.array([j.EndSite.x, j.EndSite.y, j.EndSite.z], float)
            names.append(j.Name + END)
            parents.append(i)
            ends.append(world_p[:, i] + world_R[:, i] @ tip)
            rest_ends.append(rest[i] + tip)
    if ends:
        world_p = np.concatenate([world_p, np.stack(ends, axis=1)], axis=1)
        rest = np.concatenate([rest, np.asarray(rest_ends)], axis=0)
    pos = world_p @ TO_WORLD.T
    root_rotation = TO_WORLD @ world_R[:, 0] @ TO_WORLD.T
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ClipError(f"{p}: joint names repeat ({', '.join(dup)}); a clip's joints need distinct names")
    return Clip(
        str(p),
        tuple(names),
        tuple(parents),
        float(bvh.FrameTime),
        pos,
        guess_unit(pos) if unit is None else unit,
        root_rotation=root_rotation,
        rest=rest @ TO_WORLD.T,
    )
