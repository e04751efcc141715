"""The points a user can drag, where they are at each frame the page shows."""

from __future__ import annotations

import base64

import numpy as np

from spacetime.edit.edits import PARTICLE, point_names


def point_positions(character, q) -> np.ndarray:
    """(K, P, 3) world positions (m) of ``point_names(character)`` at configurations q (K, nq)."""
    q = np.atleast_2d(np.asarray(q, float))
    if not hasattr(character, "bodies"):  # a particle: its coordinates are its position
        xyz = np.zeros((q.shape[0], 1, 3))
        for i, c in enumerate(character.coord_names):
            xyz[:, 0, "xyz".index(c)] = q[:, i]
        return xyz
    from spacetime.dynamics import forward_kinematics

    names = point_names(character)
    if not names:
        return np.zeros((q.shape[0], 0, 3))
    pts = forward_kinematics(character, q)["point"]
    return np.stack([np.atleast_2d(pts[n]) for n in names], axis=1)


def point_tracks(motion) -> dict:
    """{"names", "position": base64 float32 (F, P, 3)} at the frames the viewer shows."""
    from spacetime.viz.viewer import display_frames

    ch = motion.task.character
    frames = display_frames(motion.t.size)
    xyz = point_positions(ch, motion.q[frames])
    return {
        "names": point_names(ch),
        "position": base64.b64encode(np.ascontiguousarray(xyz, np.float32).tobytes()).decode("ascii"),
        "planar": bool(ch.planar),
        "particle": not hasattr(ch, "bodies") and point_names(ch) == [PARTICLE],
    }
