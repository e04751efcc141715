"""Finite differences and cubic B-splines, written as one stage-wise chain.

Every representation shares the same stage variables, so every solver sees the same chain
(this is what lets a structure-exploiting solver such as FATROP work on any of them):

    stage k = 0 … N:   x_k = (c_k, v_k)   (nq + nv)   u_k = (ā_k, …)   (nv, then the task's forces)
    stage N + 1:       x_{N+1}            (its controls are fixed to zero)
    gap:               c_{k+1} = c_k ⊕ h (v_k + ā_k),   v_{k+1} = v_k + ā_k
                       (⊕ is + except on a quaternion, where it is c ⊗ exp(h ω): see dynamics.manifold)

so v_k = (c_k − c_{k−1}) / h is the backward difference and ā_k = h² · (second difference) / h,
the acceleration scaled by h. What differs between representations is how the coordinates at
sample k are read off the stage variables:

    q_k   = c_k + β ā_k           (β = 0 for finite differences, h/6 for the B-spline)
    q̇_k   = v_k + α_k ā_k         (α = 1/2: central difference; 1 and 0: one-sided at the ends)
    q̈_k   = ā_k / h

* ``fd`` — the seed's finite differences, q̈ ≈ (q_{k+1} − 2 q_k + q_{k−1}) / h², with central
  differences at the ends too: c_{−1} and c_{N+1} are ghost points, the dynamics hold at all
  K = N + 1 samples, the objective is the trapezoidal rule. Error O(h²).
* ``fd-one-sided`` — as the seed writes the ends: q̇_0 = (q_1 − q_0)/h, q̇_N = (q_N − q_{N−1})/h,
  the ghost points closed by ā_0 = ā_N = 0, the dynamics only at the interior samples 1 … N−1,
  the objective h Σ_{k=1}^{N−1}. At the two ends the motion reports the one-sided q̈ and the
  force that inverse dynamics gives for it. Error O(h).
* ``bspline`` — q(t) is a uniform cubic B-spline with the N + 3 coefficients c_{−1} … c_{N+1}
  (Cohen 1992) on knots t_k = k h, so q(t_k) = (c_{k−1} + 4 c_k + c_{k+1}) / 6 etc.; the forces
  are linear B-splines on the same knots (the degree of q̈: a cubic q has a piecewise-linear q̈, so
  m q̈ = f can hold exactly only for a piecewise-linear f). Dynamics hold at the knots; integrals
  are exact Simpson sums over each knot interval. P1's exact solution lies in this space and is
  reproduced at any grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from spacetime.dynamics.manifold import Manifold
from spacetime.errors import TaskError

REPRESENTATIONS = ("fd", "fd-one-sided", "bspline")


@dataclass(frozen=True)
class Transcription:
    """The stage-wise chain for one representation, grid and coordinate count."""

    name: str
    nq: int
    steps: int
    duration: float
    manifold: Manifold | None = None  # where q holds quaternions (None: q̇ = dq/dt everywhere)
    # free timing: stage variables (t_k, h_{k−1}, h_k) at z[time_index : time_index + 3] (see
    # ``kinematics``); None: the steps are all duration / steps
    time_index: int | None = None

    @property
    def nv(self) -> int:
        return self.manifold.nv if self.manifold is not None else self.nq

    @property
    def _m(self) -> Manifold:
        return (
            self.manifold
            if self.manifold is not None
            else Manifold(self.nq, self.nq, tuple((i, i) for i in range(self.nq)), ())
        )

    def _split(self, z):
        nq, nv = self.nq, self.nv
        return z[0:nq], z[nq : nq + nv], z[nq + nv : nq + 2 * nv]

    @property
    def h(self) -> float:
        return self.duration / self.steps

    @property
    def K(self) -> int:
        """Number of samples where the dynamics hold (N + 1)."""
        return self.steps + 1

    @property
    def nx(self) -> int:
        return self.nq + self.nv

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.K) * self.h

    # ----------------------------------------------------------- per-sample reading
    def sample_params(self) -> np.ndarray:
        """(2, K) rows α_k, β_k of the module docstring."""
        K = self.K
        alpha = np.full(K, 0.5)
        beta = np.zeros(K)
        if self.name == "fd-one-sided":
            alpha[0], alpha[-1] = 1.0, 0.0
        if self.name == "bspline":
            beta[:] = self.h / 6.0
        return np.vstack([alpha, beta])

    def steps_of(self, z):
        """(h_{k−1}, h_k) of stage z: symbols under free timing, else the grid's constant step."""
        if self.time_index is None:
            return self.h, self.h
        return z[self.time_index + 1], z[self.time_index + 2]

    def kinematics(self, z, params):
        """SX (q, q̇, q̈) of a sample from its stage variables z and its (α, β).

        Under free timing the steps around a sample may differ (where two phases of unknown
        durations meet), and the second-order differences on an uneven grid are used:
        q̇ = v + h₋/(h₋ + h₊) ā and q̈ = 2 ā / (h₋ + h₊), which are the central ones when h₋ = h₊."""
        c, v, ab = self._split(z)
        alpha, beta = params[0], params[1]
        # β ≠ 0 only for the B-spline, which is not offered on quaternions
        q = c + beta * ab if self._m.flat else c
        if self.time_index is not None:
            hm, hp = self.steps_of(z)
            return q, v + hm / (hm + hp) * ab, 2 * ab / (hm + hp)
        return q, v + alpha * ab, ab / self.h

    def next_stage_local(self, z):
        """Stage variables whose coordinates c are the next stage's, c_{k+1} = c_k ⊕ h (v_k + ā_k),
        written with stage k's own variables (the rest copied from z), or None when the next
        sample's q also needs the next stage's controls (the B-spline: q = c + β ā). A constraint
        on the next sample's position written through it involves one stage only, as FATROP needs
        (the chain link makes it the same constraint)."""
        if self.name == "bspline":
            return None
        nq = self.nq
        h = self.steps_of(z)[1]
        c, v, ab = self._split(z)
        return ca.vertcat(self._m.integrate(c, h * (v + ab)), z[nq:])

    def gap(self, z, zn):
        """SX residual x_{k+1} − F(x_k, u_k) of the chain link from stage k to k + 1 (2 nq,),
        written in the sign and form that FATROP's structure detection expects."""
        nq, nv = self.nq, self.nv
        h = self.steps_of(z)[1]
        c, v, ab = self._split(z)
        return ca.vertcat(zn[0:nq] - self._m.integrate(c, h * (v + ab)), zn[nq : nq + nv] - (v + ab))

    def dynamics_samples(self) -> np.ndarray:
        """Indices of the samples where the equations of motion are enforced."""
        if self.name == "fd-one-sided":
            return np.arange(1, self.K - 1)
        return np.arange(self.K)

    def free_end_samples(self) -> list[int]:
        """Samples whose acceleration and forces are not unknowns (fixed to zero): the ends of
        the one-sided scheme, where ā_0 = ā_N = 0 closes the ghost points (c_{−1} = 2 c_0 − c_1),
        so v_0 = v_1 is the forward difference and v_N the backward one. Each condition involves
        one stage only, as a structure-exploiting solver requires."""
        return [0, self.K - 1] if self.name == "fd-one-sided" else []

    def reported_accelerations(self, qdd: np.ndarray) -> np.ndarray:
        """q̈ (K, nq) as reported: at an end without dynamics, the one-sided second difference."""
        if self.name == "fd-one-sided":
            qdd = qdd.copy()
            qdd[0], qdd[-1] = qdd[1], qdd[-2]
        return qdd

    # ----------------------------------------------------------------- integrals
    def step_weights(self) -> np.ndarray:
        """(2, K) rows (a_k, b_k): sample k's quadrature weight is a_k h_{k−1} + b_k h_k (the
        trapezoidal rule on an uneven grid; used under free timing)."""
        K = self.K
        ab = np.full((2, K), 0.5)
        ab[0, 0] = ab[1, -1] = 0.0
        if self.name == "fd-one-sided":
            ab[:, 0] = ab[:, -1] = 0.0
        return ab

    def quadrature(self):
        """How ∫ L dt is summed: ("samples", weights (K,)) or ("simpson", None)."""
        K, h = self.K, self.h
        if self.name == "bspline":
            return "simpson", None
        w = np.full(K, h)
        if self.name == "fd":
            w[0] = w[-1] = h / 2
        else:
            w[0] = w[-1] = 0.0
        return "samples", w

    def spline_kinematics(self, z, zn, u):
        """SX (q, q̇, q̈) of the B-spline at t = (k + u) h, 0 ≤ u ≤ 1, from stages k and k + 1
        (the four coefficients c_{k−1} … c_{k+2} that are nonzero there)."""
        h = self.h
        c0, v0, _ = self._split(z)
        c1, v1, ab1 = self._split(zn)
        c = (c0 - h * v0, c0, c1, c1 + h * (v1 + ab1))  # c_{k−1}, c_k, c_{k+1}, c_{k+2}
        b = ((1 - u) ** 3 / 6, (3 * u**3 - 6 * u**2 + 4) / 6, (-3 * u**3 + 3 * u**2 + 3 * u + 1) / 6, u**3 / 6)
        d1 = (-((1 - u) ** 2) / 2, (3 * u**2 - 4 * u) / 2, (-3 * u**2 + 2 * u + 1) / 2, u**2 / 2)
        d2 = (1 - u, 3 * u - 2, 1 - 3 * u, u)
        q = sum(bi * ci for bi, ci in zip(b, c))
        qd = sum(di * ci for di, ci in zip(d1, c)) / h
        qdd = sum(di * ci for di, ci in zip(d2, c)) / (h * h)
        return q, qd, qdd

    # ----------------------------------------------------------------- guess
    def chain_from_samples(self, q: np.ndarray, qd0: np.ndarray, qdN: np.ndarray, central: bool = False) -> np.ndarray:
        """Stage variables (nq + 2 nv, K + 1) whose chain links hold exactly, with c_k = q_k and
        end velocities qd0, qdN (nv,) — the start of an initial guess. The ghost points
        c_{−1} = q_0 ⊕ (−h qd0), c_{N+1} = q_N ⊕ h qdN make the one-sided differences at the ends
        qd0 and qdN; with ``central`` they are c_{−1} = q_1 ⊕ (−2h qd0), c_{N+1} = q_{N−1} ⊕ 2h qdN,
        so that the central differences are (exact on plain coordinates): a solved motion rebuilt
        on its own grid is then exactly itself. (The keyframe guess keeps the one-sided ends:
        with the central ones, measured, luxo-hurdle lands in a 20 % poorer optimum and
        biped5-walk takes 38 iterations instead of 24.)"""
        h, m, nq, nv = self.h, self._m, self.nq, self.nv
        q = m.aligned_np(q)  # the chain steps q ⊗ exp(hω): q and −q, the same rotation, are not its
        if central and len(q) > 1:
            first, last = m.integrate_np(q[1], -2 * h * qd0), m.integrate_np(q[-2], 2 * h * qdN)
        else:
            first, last = m.integrate_np(q[0], -h * qd0), m.integrate_np(q[-1], h * qdN)
        c = [first, *q, last]  # c_{-1} … c_{N+1}
        v = np.array([m.difference_np(c[k + 1], c[k]) / h for k in range(len(c) - 1)]).T  # v_0 … v_{N+1}
        ab = np.diff(v, axis=1)  # ā_0 … ā_N
        out = np.zeros((nq + 2 * nv, self.K + 1))
        out[0:nq] = np.array(c[1:]).T
        out[nq : nq + nv] = v
        out[nq + nv :, : self.K] = ab
        return out


def make_transcription(
    representation: str,
    nq: int,
    steps: int,
    duration: float,
    manifold: Manifold | None = None,
    time_index: int | None = None,
) -> Transcription:
    if representation not in REPRESENTATIONS:
        raise TaskError(
            f"unknown representation {representation!r}; choose one of " + ", ".join(REPRESENTATIONS),
            "representation",
        )
    if representation == "bspline" and manifold is not None and not manifold.flat:
        raise TaskError(
            "B-splines on rotations (free or ball joints) are not supported yet; use representation "
            '"fd", whose finite differences step along the rotation manifold',
            "representation",
        )
    if representation == "bspline" and time_index is not None:
        raise TaskError(
            'free timing (an unknown duration or phase durations) needs representation "fd" or '
            '"fd-one-sided": a uniform B-spline has fixed knots',
            "representation",
        )
    return Transcription(representation, nq, steps, duration, manifold, time_index)
