"""Unit quaternions (w, x, y, z) in CasADi SX: products, exp, rotation matrices and the
orientation error, the symbolic twins of ``spacetime.core.quaternion``."""

from __future__ import annotations

import casadi as ca
import numpy as np

from spacetime.core import quaternion as quat_np


def multiply(a, b):
    """a ⊗ b."""
    w1, x1, y1, z1 = a[0], a[1], a[2], a[3]
    w2, x2, y2, z2 = b[0], b[1], b[2], b[3]
    return ca.vertcat(
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def exp(w):
    """exp of a rotation vector w (rad): (cos |w|/2, sin(|w|/2) w/|w|), smooth at w = 0."""
    a2 = ca.dot(w, w) / 4  # (|w|/2)²
    a = ca.sqrt(a2 + 1e-300)
    small = a2 < 1e-12
    sinc = ca.if_else(small, 1 - a2 / 6 + a2 * a2 / 120, ca.sin(a) / a)
    cos = ca.if_else(small, 1 - a2 / 2 + a2 * a2 / 24, ca.cos(a))
    return ca.vertcat(cos, sinc * w / 2)


def rotation(qv):
    """Rotation matrix (SX) of a quaternion (w, x, y, z), normalized (so off the unit sphere it
    still is a rotation)."""
    w, x, y, z = qv[0], qv[1], qv[2], qv[3]
    n2 = w * w + x * x + y * y + z * z
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z) / n2, 2 * (x * y - w * z) / n2, 2 * (x * z + w * y) / n2),
        ca.horzcat(2 * (x * y + w * z) / n2, 1 - 2 * (x * x + z * z) / n2, 2 * (y * z - w * x) / n2),
        ca.horzcat(2 * (x * z - w * y) / n2, 2 * (y * z + w * x) / n2, 1 - 2 * (x * x + y * y) / n2),
    )


def error(q, target) -> ca.SX:
    """Vector part of conj(target) ⊗ q: three equations that vanish when q is target's rotation."""
    t = np.asarray(target, dtype=float)
    t = t / np.linalg.norm(t)
    r = multiply(ca.DM(quat_np.conjugate(t)), q)
    return ca.vertcat(r[1], r[2], r[3])
