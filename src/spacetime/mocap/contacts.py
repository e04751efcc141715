"""Contacts read off a fitted clip: where a foot's heel or toe is low and still, it is on the floor.

Each foot is two parts, its heel (its two rear sole points) and its toe (its two front ones), so
a walk's heel strike, flat foot and push-off come out as overlapping phases. A part is down from
the frame where it is within ``height`` of its floor (its 10th-percentile height over the clip)
and slower than ``speed``, until it rises above ``height_off`` or moves faster than
``speed_off`` (hysteresis: a noisy clip does not flicker); phases shorter than ``min_frames``
are dropped and gaps shorter than ``min_gap`` closed. A foot that turns more than ``pivot``
(rad, about the vertical) while a part is down pivots on it: that phase holds the part's middle
point only (``heel_left``, a site of the humanoid), about which a point contact lets it turn,
instead of its two corners, which would hold the foot's heading fixed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacetime.dynamics import forward_kinematics


@dataclass(frozen=True)
class Phase:
    """Points on the floor from frame ``first`` to frame ``last`` (inclusive)."""

    points: tuple[str, ...]
    first: int
    last: int


def foot_parts(character) -> dict:
    """{part: (its sole points)}: heel and toe of each foot, from the character's point names."""
    out = {}
    names = [n for b in character.bodies for n, _ in b.points]
    for side in ("left", "right"):
        for part in ("heel", "toe"):
            pts = tuple(n for n in names if n.startswith(part + "_") and n.endswith("_" + side) and n.count("_") == 2)
            if pts:
                out[f"{part}_{side}"] = pts
    return out


def detect(
    character,
    times: np.ndarray,
    q: np.ndarray,
    height: float = 0.03,
    height_off: float = 0.05,
    speed: float = 0.3,
    speed_off: float = 0.6,
    min_frames: int = 3,
    min_gap: int = 2,
    pivot: float = 0.35,
) -> list[Phase]:
    """The contact phases of a fitted clip (``times`` (F,), ``q`` (F, nq)); see the module."""
    parts = foot_parts(character)
    fk_all = forward_kinematics(character, q)
    fk = fk_all["point"]
    names = {n for b in character.bodies for n, _ in b.points}
    out = []
    for part, pts in parts.items():
        side = part.split("_")[-1]
        R = fk_all["body_rotation"].get(f"foot_{side}")
        yaw = np.unwrap(np.arctan2(R[:, 1, 0], R[:, 0, 0])) if R is not None else np.zeros(len(times))
        p = np.mean([fk[n] for n in pts], axis=0)  # (F, 3): the part's middle
        z = np.min([fk[n][:, 2] for n in pts], axis=0)
        rel = z - np.percentile(z, 10)  # above its usual floor (a toe that digs in once is no floor)
        v = np.linalg.norm(np.gradient(p, times, axis=0), axis=1)
        down = np.zeros(len(times), bool)
        state = False
        for k in range(len(times)):
            if state:
                state = rel[k] <= height_off and v[k] <= speed_off
            else:
                state = rel[k] <= height and v[k] <= speed
            down[k] = state
        for a, b in runs(down, min_gap):
            if b - a + 1 < min_frames:
                continue
            if np.ptp(yaw[a : b + 1]) > pivot and part in names:  # the foot turns on it: one point
                out.append(Phase((part,), a, b))
            else:
                out.append(Phase(pts, a, b))
    return sorted(out, key=lambda ph: (ph.first, ph.points))


def runs(down: np.ndarray, min_gap: int = 0) -> list[tuple[int, int]]:
    """(first, last) of each run of True, gaps shorter than min_gap closed."""
    out = []
    k = 0
    while k < len(down):
        if down[k]:
            a = k
            while k < len(down) and down[k]:
                k += 1
            if out and a - out[-1][1] - 1 < min_gap:
                out[-1] = (out[-1][0], k - 1)
            else:
                out.append((a, k - 1))
        else:
            k += 1
    return out
