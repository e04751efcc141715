"""Configuration spaces with rotations: where q holds unit quaternions, q̇ is not dq/dt.

A free or ball joint's orientation is a unit quaternion (4 entries of q) and its velocity an angular
velocity in the body frame (3 entries of v), as in MuJoCo. Positions advance by q ⊕ Δv: plain
addition on every other coordinate, q ⊗ exp(Δω) on a quaternion — exactly a rotation, so a unit
quaternion stays one and no angle set ever meets gimbal lock.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from spacetime.core import quaternion as quat_np
from spacetime.dynamics import quaternion as quat_sx
from spacetime.model import Character, Tree
from spacetime.model.tree import coordinate_names


@dataclass(frozen=True)
class Manifold:
    nq: int
    nv: int
    linear: tuple[tuple[int, int], ...]  # (index in q, index in v) of plain coordinates
    quats: tuple[tuple[int, int], ...]  # (start in q of a quaternion, start in v of its ω)

    @property
    def flat(self) -> bool:
        return not self.quats

    # ---------------------------------------------------------------- symbolic
    def integrate(self, q, dv):
        """q ⊕ dv (SX or MX): dv (nv,) is a velocity times a time."""
        if self.flat:
            return q + dv
        out = [None] * self.nq
        for iq, iv in self.linear:
            out[iq] = q[iq] + dv[iv]
        for iq, iv in self.quats:
            r = quat_sx.multiply(q[iq : iq + 4], quat_sx.exp(dv[iv : iv + 3]))
            for k in range(4):
                out[iq + k] = r[k]
        return ca.vertcat(*out)

    def commutator(self, a, b):
        """(nv,) SX: ω_a × ω_b on each rotation's components of the velocities a and b, zero on the
        plain coordinates (the Lie bracket that a rotation's step needs beyond ∫ω, see
        transcription/hermite_simpson.py)."""
        out = ca.SX.zeros(self.nv)
        for _, iv in self.quats:
            out[iv : iv + 3] = ca.cross(a[iv : iv + 3], b[iv : iv + 3])
        return out

    # ----------------------------------------------------------------- numeric
    def integrate_np(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        out = np.array(q, dtype=float)
        for iq, iv in self.linear:
            out[iq] = q[iq] + dv[iv]
        for iq, iv in self.quats:
            out[iq : iq + 4] = quat_np.multiply(q[iq : iq + 4], quat_np.exp(dv[iv : iv + 3]))
        return out

    def difference_np(self, q1: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """dv with q0 ⊕ dv = q1 (the shorter way round for rotations)."""
        dv = np.zeros(self.nv)
        for iq, iv in self.linear:
            dv[iv] = q1[iq] - q0[iq]
        for iq, iv in self.quats:
            rel = quat_np.multiply(quat_np.conjugate(q0[iq : iq + 4]), q1[iq : iq + 4])
            dv[iv : iv + 3] = quat_np.log(rel)
        return dv

    def aligned_np(self, poses: np.ndarray) -> np.ndarray:
        """Poses (K, nq) with each quaternion's sign flipped where needed so that consecutive
        ones are on the same side (q and −q are one rotation; a motion's saved poses may keep
        w ≥ 0, but a chain q_{k+1} = q_k ⊗ exp(hω) is continuous)."""
        P = np.array(poses, dtype=float)
        for iq, _ in self.quats:
            for k in range(1, len(P)):
                if np.dot(P[k, iq : iq + 4], P[k - 1, iq : iq + 4]) < 0:
                    P[k, iq : iq + 4] *= -1
        return P

    def interpolate_np(self, t: np.ndarray, times, poses) -> np.ndarray:
        """Poses (K, nq) at times t through keyframes: linear on plain coordinates, normalized
        linear on quaternions (each keyframe's sign aligned with the previous one)."""
        times = np.asarray(times, dtype=float)
        P = self.aligned_np(poses)
        out = np.stack([np.interp(t, times, P[:, j]) for j in range(self.nq)], axis=1)
        for iq, _ in self.quats:
            out[:, iq : iq + 4] /= np.linalg.norm(out[:, iq : iq + 4], axis=1, keepdims=True)
        return out

    def quintic_np(self, t: np.ndarray, times, poses, velocities, accelerations) -> np.ndarray:
        """Poses (K, nq) at times t on the quintic Hermite curve through poses, velocities and
        accelerations given at ``times``: C², so the second difference on a finer grid keeps the
        motion's own accelerations (the cubic one's jump at every node: arm3-reach's 160 → 320-step
        refinement started 13 N·m off its dynamics); local, so a stuck point stays stuck."""
        times = np.asarray(times, dtype=float)
        P = self.aligned_np(poses)
        V, A = np.asarray(velocities, dtype=float), np.asarray(accelerations, dtype=float)
        t = np.clip(np.asarray(t, dtype=float), times[0], times[-1])
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        dt = (times[i + 1] - times[i])[:, None]
        x = ((t - times[i]) / dt[:, 0])[:, None]
        x3, x4, x5 = x**3, x**4, x**5
        h1 = x - 6 * x3 + 8 * x4 - 3 * x5
        h2 = (x**2 - 3 * x3 + 3 * x4 - x5) / 2
        h3 = (x3 - 2 * x4 + x5) / 2
        h4 = -4 * x3 + 7 * x4 - 3 * x5
        h5 = 10 * x3 - 15 * x4 + 6 * x5
        slope = h1 * dt * V[i] + h2 * dt**2 * A[i] + h3 * dt**2 * A[i + 1] + h4 * dt * V[i + 1]
        if self.flat:
            return P[i] + slope + h5 * (P[i + 1] - P[i])
        D = np.stack([self.difference_np(P[k + 1], P[k]) for k in range(len(P) - 1)])
        delta = slope + h5 * D[i]
        return np.stack([self.integrate_np(P[ik], dk) for ik, dk in zip(i, delta)])


def manifold_of(ch: Character) -> Manifold:
    if not isinstance(ch, Tree) or ch.nq == ch.nv:
        return Manifold(ch.nq, ch.nv, tuple((i, i) for i in range(ch.nq)), ())
    lin, quats = [], []
    iq = iv = 0
    for j in ch.joints:
        if j.type == "free":
            lin += [(iq + k, iv + k) for k in range(3)]
            quats.append((iq + 3, iv + 3))
        elif j.type == "ball":
            quats.append((iq, iv))
        else:
            lin.append((iq, iv))
        iq += len(coordinate_names(j))
        iv += 6 if j.type == "free" else 3 if j.type == "ball" else 1
    return Manifold(ch.nq, ch.nv, tuple(lin), tuple(quats))


def quaternion_rate(m: Manifold, q, v):
    """dq/dt (nq,) SX from the velocity v (nv,): v on plain coordinates, ½ q ⊗ (0, ω) on a
    quaternion (ω in the body frame)."""
    if m.flat:
        return v
    out = [None] * m.nq
    for iq, iv in m.linear:
        out[iq] = v[iv]
    for iq, iv in m.quats:
        r = quat_sx.multiply(q[iq : iq + 4], ca.vertcat(0, v[iv : iv + 3]))
        for k in range(4):
            out[iq + k] = 0.5 * r[k]
    return ca.vertcat(*out)
