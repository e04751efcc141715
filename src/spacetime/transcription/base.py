"""What every representation is: one stage-wise chain, read differently.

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

and, in each one's own file, where the dynamics hold, how integrals are summed and whether the
motion is defined between the samples. A representation is one file of this package: a
``Representation`` subclass decorated with ``@representation`` (see docs/theory.md for the
layouts of fd, fd-one-sided and bspline).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np

from spacetime.core.errors import TaskError
from spacetime.core.registry import Registry
from spacetime.dynamics.manifold import Manifold

REPRESENTATIONS: Registry = Registry("representation")


def representation(cls):
    """Register a representation class under its ``name``."""
    REPRESENTATIONS.add(cls.name, cls)
    return cls


@dataclass(frozen=True)
class Representation:
    """The stage-wise chain for one representation, grid and coordinate count."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""  # one line for `spacetime solvers`
    samples_per_step: ClassVar[int] = 1  # samples a step adds (Hermite–Simpson: its knot and midpoint)
    velocity_unknowns: ClassVar[bool] = False  # q̇ is a variable at every sample (not a difference)
    # how forces and torques run between the samples (the replay applies them so): "linear" between
    # neighbouring samples, or "quadratic" through each step's samples 2j, 2j + 1, 2j + 2
    forces_between: ClassVar[str] = "linear"
    # velocities may jump at a knot (a plastic impact): the state just before it is a variable of its own
    takes_impacts: ClassVar[bool] = False
    nq: int
    steps: int
    duration: float
    manifold: Manifold | None = None  # where q holds quaternions (None: q̇ = dq/dt everywhere)
    # free timing: stage variables (t_k, h_{k−1}, h_k) at z[time_index : time_index + 3] (see
    # ``kinematics``); None: the steps are all duration / steps
    time_index: int | None = None
    nu: int = 0  # the controls that follow the chain in a stage's variables (z[chain_size : chain_size + nu])
    impacts: tuple[int, ...] = ()  # samples where the velocity jumps (plastic impacts; ``takes_impacts``)

    @classmethod
    def refuse(cls, manifold: Manifold | None, time_index: int | None) -> str | None:
        """Why this representation cannot take a character with this manifold, or free timing
        (None: it can)."""
        return None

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

    # the chain's part of a stage's variables: coordinates c, velocities v, scaled accelerations ā
    @property
    def coords(self) -> slice:
        return slice(0, self.nq)

    @property
    def velocities(self) -> slice:
        return slice(self.nq, self.nq + self.nv)

    @property
    def accelerations(self) -> slice:
        return slice(self.nq + self.nv, self.nq + 2 * self.nv)

    @classmethod
    def chain_size_for(cls, nq: int, nv: int, nu: int = 0) -> int:
        """How many of a stage's variables the chain takes (the problem's nu controls, then its
        forces, follow)."""
        return nq + 2 * nv

    @property
    def chain_size(self) -> int:
        return self.chain_size_for(self.nq, self.nv, self.nu)

    def complete(self, Z: np.ndarray) -> None:
        """Fill, in a stage matrix (nz, S) whose chain and controls are set, the variables that
        copy other stages' (none here)."""

    def before(self, z):
        """(q, q̇, q̈, controls) just before the sample that follows stage z, where that sample is
        an impact (``impacts``): the left limits, which differ from the sample's own."""
        raise TaskError(f"representation {self.name!r} has no velocity jumps", "representation")

    def _split(self, z):
        return z[self.coords], z[self.velocities], z[self.accelerations]

    @property
    def h(self) -> float:
        return self.duration / self.steps

    @property
    def K(self) -> int:
        """Number of samples where the dynamics hold (N + 1; 2 N + 1 with midpoints)."""
        return self.steps * self.samples_per_step + 1

    @property
    def dt(self) -> float:
        """The time between two samples (the step h, or its half with midpoints)."""
        return self.h / self.samples_per_step

    @property
    def nx(self) -> int:
        return self.nq + self.nv

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.K) * self.dt

    def samples_in(self, start: float, end: float) -> range:
        """The samples k with start ≤ t_k ≤ end (to 1e-6 of a sample spacing), by index."""
        dt = self.dt
        return range(int(np.ceil(start / dt - 1e-6)), int(np.floor(end / dt + 1e-6)) + 1)

    # ----------------------------------------------------------- per-sample reading
    def sample_params(self) -> np.ndarray:
        """(2, K) rows α_k, β_k of the module docstring (central differences: α = ½, β = 0)."""
        return np.vstack([np.full(self.K, 0.5), np.zeros(self.K)])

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

    def where(self, time: float, field: str) -> tuple[int, float]:
        """(k, u): a constraint at ``time`` acts at sample k (u = 0) or, where the representation
        is defined between samples, at t = (k + u) h inside interval k."""
        s = time / self.dt
        k = int(round(s))
        if abs(s - k) <= 1e-6:
            return k, 0.0
        return self._between(s, time, field)

    def _between(self, s: float, time: float, field: str) -> tuple[int, float]:
        raise TaskError(
            f"time {time!r} s is not a sample time of a grid with {self.steps} steps of {self.h:.6g} s; finite "
            f"differences know the motion only at samples: choose a number of steps that puts a sample "
            f'at {time!r} s, or use representation "bspline", which is defined at every time',
            field,
        )

    def kinematics_between(self, z, zn, u):
        """SX (q, q̇, q̈) at t = (k + u) h from stages k and k + 1, for representations defined
        between samples (``where`` never returns u ≠ 0 for the others)."""
        raise TaskError(f"representation {self.name!r} knows the motion only at its samples", "representation")

    def next_stage_local(self, z):
        """Stage variables whose coordinates c are the next stage's, c_{k+1} = c_k ⊕ h (v_k + ā_k),
        written with stage k's own variables (the rest copied from z), or None when the next
        sample's q also needs the next stage's controls. A constraint on the next sample's
        position written through it involves one stage only, as FATROP needs (the chain link
        makes it the same constraint)."""
        nq = self.nq
        h = self.steps_of(z)[1]
        c, v, ab = self._split(z)
        return ca.vertcat(self._m.integrate(c, h * (v + ab)), z[nq:])

    def link_blocks(self, z, zn) -> list:
        """The chain's links as blocks: (name, SX defect of (z, zn), stages, chain) — one block over
        every stage, x_{k+1} = F(x_k, u_k), for FATROP's structure (``chain`` True)."""
        return [("chain", self.link_defect(z, zn), np.arange(self.K), True)]

    def unused(self) -> list:
        """(slice of the chain's part, stages) of variables a stage does not use (fixed to zero)."""
        return []

    def link_defect(self, z, zn):
        """SX residual x_{k+1} − F(x_k, u_k) of the chain link from stage k to k + 1 (2 nq,),
        written in the sign and form that FATROP's structure detection expects."""
        nq, nv = self.nq, self.nv
        h = self.steps_of(z)[1]
        c, v, ab = self._split(z)
        return ca.vertcat(zn[0:nq] - self._m.integrate(c, h * (v + ab)), zn[nq : nq + nv] - (v + ab))

    # a contact's edges: the motion there is one-sided (see formulation/contacts.py)
    def edge_offset(self, side: str) -> int:
        """Which stage, relative to the sample where a contact begins ("arrival") or ends
        ("departure"), writes that sample's one-sided velocity (``edge_velocity``)."""
        return -1 if side == "arrival" else 1

    def edge_velocity(self, z, side: str):
        """SX (q, q̇) at a contact's edge sample from the stage ``edge_offset`` away: q̇ the
        second-order one-sided difference from the side off the ground — backward at an arrival
        (stage j = k − 1: q̇⁻_{j+1} = v_{j+1} + b/(a + b) ā_j), forward at a departure (stage
        j = k + 1: q̇⁺_{j−1} = v_j − a/(a + b) ā_j), with a = h_{j−1}, b = h_j. A central
        difference there would average the flight's velocity with the stance's."""
        a, b = self.steps_of(z)
        c, v, ab = self._split(z)
        if side == "arrival":
            return self._m.integrate(c, b * (v + ab)), v + ab + b / (a + b) * ab
        return self._m.integrate(c, -a * v), v - a / (a + b) * ab

    def dynamics_samples(self) -> np.ndarray:
        """Indices of the samples where the equations of motion are enforced."""
        return np.arange(self.K)

    def free_end_samples(self) -> list[int]:
        """Samples whose acceleration and forces are not unknowns (fixed to zero)."""
        return []

    def reported_accelerations(self, qdd: np.ndarray) -> np.ndarray:
        """q̈ (K, nq) as reported (at an end without dynamics, the one-sided second difference)."""
        return qdd

    # ----------------------------------------------------------------- integrals
    def step_weights(self) -> np.ndarray:
        """(2, K) rows (a_k, b_k): sample k's quadrature weight is a_k h_{k−1} + b_k h_k (the
        trapezoidal rule on an uneven grid; used under free timing)."""
        ab = np.full((2, self.K), 0.5)
        ab[0, 0] = ab[1, -1] = 0.0
        return ab

    def sample_weights(self) -> np.ndarray | None:
        """(K,) quadrature weights of ∫ L dt over the samples (the trapezoidal rule), or None when
        the representation integrates interval by interval (``interval_rule``)."""
        w = np.full(self.K, self.h)
        w[0] = w[-1] = self.h / 2
        return w

    def interval_rule(self):
        """(factor, ((u, weight), …)): ∫ over interval k is factor · Σ weight · L(t_k + u h), the
        representation's own rule when ``sample_weights`` is None."""
        return None

    # ----------------------------------------------------------------- pack and unpack
    def chain_of_samples(self, q, qd, qdd, t) -> np.ndarray:
        """The chain's stage variables (chain_size, K + 1) whose readings at the samples are the
        given q (K, nq), q̇ and q̈ (K, nv) at the times t (K,): the inverse of ``kinematics``, which
        puts a motion's arrays back into the representation (to evaluate its residuals). Where the
        representation fixes ā (ends without dynamics) the reported one-sided q̈ is not used."""
        K, h = self.K, self.h
        p = self.sample_params()
        t = np.asarray(t, float)
        hp = np.append(np.diff(t), t[-1] - t[-2])  # h_k; the last sample's step is its segment's
        hm = np.insert(hp[:-1], 0, hp[0])  # h_{k−1}; before sample 0, the first step
        if self.time_index is not None:
            ab = np.asarray(qdd, float).T * (hm + hp) / 2
            p = np.vstack([hm / (hm + hp), p[1]])  # q̇ = v + h₋/(h₋ + h₊) ā
            h = hp[-1]
        else:
            ab = np.asarray(qdd, float).T * h
        for k in self.free_end_samples():
            ab[:, k] = 0.0
        out = np.zeros((self.chain_size, K + 1))
        out[self.coords, :K] = np.asarray(q, float).T - (p[1] * ab if self._m.flat else 0.0)
        out[self.velocities, :K] = np.asarray(qd, float).T - p[0] * ab
        out[self.accelerations, :K] = ab
        v_last = out[self.velocities, K - 1] + ab[:, K - 1]
        out[self.coords, K] = self._m.integrate_np(out[self.coords, K - 1], h * v_last)
        out[self.velocities, K] = v_last
        return out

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
