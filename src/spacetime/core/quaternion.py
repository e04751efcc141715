"""Unit quaternions (w, x, y, z), numerically: products, exp and log, rotation matrices.

The symbolic (CasADi) twins are in ``spacetime.dynamics.quaternion``; the two compute the same
operations in the same order, so a guess built here and a constraint written there agree to
the bit.
"""

from __future__ import annotations

import math

import numpy as np


def multiply(a, b):
    """a ⊗ b."""
    w1, x1, y1, z1 = (float(v) for v in a[:4])
    w2, x2, y2, z2 = (float(v) for v in b[:4])
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def conjugate(q):
    return np.array([q[0], -q[1], -q[2], -q[3]], dtype=float)


def exp(w):
    """exp of a rotation vector w (rad): (cos |w|/2, sin(|w|/2) w/|w|), smooth at w = 0."""
    w0, w1, w2 = (float(v) for v in w[:3])
    a2 = (w0 * w0 + w1 * w1 + w2 * w2) / 4
    a = math.sqrt(a2 + 1e-300)
    if a2 < 1e-12:
        sinc, cos = 1 - a2 / 6 + a2 * a2 / 120, 1 - a2 / 2 + a2 * a2 / 24
    else:
        sinc, cos = math.sin(a) / a, math.cos(a)
    return np.array([cos, sinc * w0 / 2, sinc * w1 / 2, sinc * w2 / 2])


def log(q):
    """The rotation vector (rad) of a quaternion: the inverse of ``exp``, the short way round."""
    q = q / np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    s = np.linalg.norm(q[1:])
    if s < 1e-12:
        return 2 * q[1:]
    return 2 * np.arctan2(s, q[0]) * q[1:] / s


def matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (…, 4) as (w, x, y, z) of rotation matrices (…, 3, 3), the sign kept
    continuous along the first axis (for interpolating players)."""
    R = np.asarray(R, float)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i, M in enumerate(flat):
        tr = M[0, 0] + M[1, 1] + M[2, 2]
        if tr > 0:
            s = 2.0 * np.sqrt(tr + 1.0)
            w, x, y, z = 0.25 * s, (M[2, 1] - M[1, 2]) / s, (M[0, 2] - M[2, 0]) / s, (M[1, 0] - M[0, 1]) / s
        elif M[0, 0] > M[1, 1] and M[0, 0] > M[2, 2]:
            s = 2.0 * np.sqrt(1.0 + M[0, 0] - M[1, 1] - M[2, 2])
            w, x, y, z = (M[2, 1] - M[1, 2]) / s, 0.25 * s, (M[0, 1] + M[1, 0]) / s, (M[0, 2] + M[2, 0]) / s
        elif M[1, 1] > M[2, 2]:
            s = 2.0 * np.sqrt(1.0 + M[1, 1] - M[0, 0] - M[2, 2])
            w, x, y, z = (M[0, 2] - M[2, 0]) / s, (M[0, 1] + M[1, 0]) / s, 0.25 * s, (M[1, 2] + M[2, 1]) / s
        else:
            s = 2.0 * np.sqrt(1.0 + M[2, 2] - M[0, 0] - M[1, 1])
            w, x, y, z = (M[1, 0] - M[0, 1]) / s, (M[0, 2] + M[2, 0]) / s, (M[1, 2] + M[2, 1]) / s, 0.25 * s
        out[i] = (w, x, y, z)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    for i in range(1, out.shape[0]):  # keep the sign continuous for interpolating players
        if np.dot(out[i], out[i - 1]) < 0:
            out[i] *= -1
    return out.reshape((*R.shape[:-2], 4))
