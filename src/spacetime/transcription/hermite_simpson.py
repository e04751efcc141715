"""``hermite-simpson`` — Hermite–Simpson collocation (Hargraves & Paris 1987; Betts 2010, §4.6) in
its separated form, for the second-order system (q, q̇) with q̈ from the dynamics.

Each of the N steps [t_k, t_k+1] has a knot at each end and a midpoint m, and every knot and
midpoint is a sample (K = 2 N + 1) with its own q, q̇, q̈, controls and contact forces: the
dynamics hold at all of them. The motion in a step is the cubic Hermite curve of its knots' q and
q̇, the velocity the cubic of their q̇ and q̈, so that

    q_m = (q_k + q_k+1) / 2 + h/8 (q̇_k − q̇_k+1),     q_k+1 = q_k + h/6 (q̇_k + 4 q̇_m + q̇_k+1)
    q̇_m = (q̇_k + q̇_k+1) / 2 + h/8 (q̈_k − q̈_k+1),    q̇_k+1 = q̇_k + h/6 (q̈_k + 4 q̈_m + q̈_k+1)

(Simpson's rule on both): local error O(h⁵), against O(h³) for central differences. Integrals
are Simpson's rule over the samples. Velocities are unknowns at every sample, so the odd-even
mode of central differences (a coordinate alternating ± on every sample with zero velocity)
cannot occur.

The links leave one mode free: accelerations 2ε at the knots and −ε at the midpoints change no
sample's q or q̇ (Simpson's rule weighs them 1, 4, 1), yet between the samples the body would move
differently. Two things close it. The controls are linear over each step (the midpoint's are the
mean of its knots'), so in flight the dynamics tie every acceleration to the states; and a point
held on the ground is held at the acceleration level at every sample (formulation/contacts.py),
which fixes the mode where contact forces could carry it. Measured without them: luxo-jump's base
90 % off in the replay; with free midpoint controls the optimum rang on that mode at a contact's
edges (torques 6 → 27 → −3 N·m on three samples at luxo-hurdle's take-off, replayed 3.6 % off at
200 steps; linear controls: 0.26 %). The replay applies the forces as Simpson's rule integrates
them: the parabola through each step's three samples ("quadratic"; for the controls, a line).

The equations tie three samples; the stages are the samples, so the midpoint's stage also
carries a copy (Q, Q̇, Q̈, U) of the next knot's values and controls, and each equation is written
between two neighbouring stages: knot → midpoint (the four equations and the controls' mean,
with the copy) and midpoint → knot (the copy is the knot). A knot's copy is unused (fixed to
zero). On rotations (free and ball joints) both position equations step from the knot along the
manifold, q ⊗ exp(·), so quaternions stay unit ones, with the angular velocities' Lie bracket
(Magnus) added to Simpson's ∫ω so that the step stays fourth order where a rotation's axis turns. The links are not of the form
x_k+1 = F(x_k, u_k), so FATROP does not take this representation.

At a plastic impact's knot (``impacts``) the copy is the knot's left limit: only the position and
the controls carry over into the knot, its velocity and acceleration are the ones after the impact
(formulation/impacts.py writes the impact map between the two)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from spacetime.core.errors import TaskError
from spacetime.transcription.base import Representation, representation


@representation
class HermiteSimpson(Representation):
    name = "hermite-simpson"
    summary = "Hermite–Simpson collocation: knots and midpoints, velocities as unknowns, O(h⁴)"
    samples_per_step = 2
    velocity_unknowns = True
    forces_between = "quadratic"  # Simpson's rule integrates the parabola through knot, midpoint, knot
    takes_impacts = True  # the midpoint's copy of the next knot is that knot's state just before it

    @classmethod
    def refuse(cls, manifold, time_index) -> str | None:
        if time_index is not None:
            return 'free timing (an unknown duration or phase durations) needs representation "fd" or "fd-one-sided"'
        return None

    @classmethod
    def chain_size_for(cls, nq: int, nv: int, nu: int = 0) -> int:
        return 2 * (nq + 2 * nv) + nu  # (q, q̇, q̈), then the midpoint's copy of the next knot's and its controls

    @property
    def _copy(self) -> slice:
        n = self.nq + 2 * self.nv
        return slice(n, 2 * n)

    @property
    def _copy_u(self) -> slice:
        n = 2 * (self.nq + 2 * self.nv)
        return slice(n, n + self.nu)

    @property
    def _u(self) -> slice:
        """The stage's own controls (right after the chain)."""
        n = self.chain_size
        return slice(n, n + self.nu)

    def steps_of(self, z):
        return self.dt, self.dt  # between neighbouring samples

    def kinematics(self, z, params):
        return z[self.coords], z[self.velocities], z[self.accelerations]

    def _between(self, s: float, time: float, field: str) -> tuple[int, float]:
        raise TaskError(
            f"time {time!r} s is neither a knot nor a midpoint of a grid with {self.steps} steps of {self.h:.6g} s; "
            f"choose a number of steps that puts a knot or a midpoint at {time!r} s",
            field,
        )

    def next_stage_local(self, z):
        return None

    def impact_sample(self, time: float) -> int:
        """The knot of an impact at ``time`` s (an impact's velocity jump sits between two steps)."""
        k, _ = self.where(time, "contact.impact")
        if k % 2 or not 0 < k < self.K - 1:
            raise TaskError(
                f"an impact at t = {time:g} s falls on a midpoint of the Hermite–Simpson grid ({self.steps} steps of "
                f"{self.h:.6g} s); choose a number of steps with a knot there",
                "contact.impact",
            )
        return k

    def before(self, z):
        """The midpoint stage's copy of the next knot: at an impact, that knot's left limits
        (q, q̇⁻, q̈⁻, controls), which the step's collocation ends on."""
        nq, nv = self.nq, self.nv
        cp = z[self._copy]
        return cp[0:nq], cp[nq : nq + nv], cp[nq + nv :], z[self._copy_u]

    def link_blocks(self, z, zn) -> list:
        h, nq, nv, K = self.h, self.nq, self.nv, self.K
        q0, v0, a0 = z[self.coords], z[self.velocities], z[self.accelerations]
        qm, vm, am = zn[self.coords], zn[self.velocities], zn[self.accelerations]
        cp = zn[self._copy]
        Q, V, A = cp[0:nq], cp[nq : nq + nv], cp[nq + nv :]
        m = self._m
        if m.flat:
            q_mid, q_next = (q0 + Q) / 2 + h / 8 * (v0 - V), q0 + h / 6 * (v0 + 4 * vm + V)
        else:
            # on rotations, both steps from the knot along the manifold: the midpoint's rule with
            # (Q − q0) / 2 replaced by its Simpson value h/12 (v0 + 4 vm + V) (the same equations
            # where q is flat), so each is q0 ⊗ exp(·) on a quaternion and stays a unit one
            # and the Lie bracket of the angular velocities (Magnus' second term for q̇ = q ⊗ ω,
            # exact for ω quadratic in t: + h²/12 ω_k × ω_k+1 over the step, + h²/48 ω_k × ω_m over its
            # first half); without it the step is only second order on a turning rotation
            # (measured: Dzhanibekov's box at 30/60/120 steps, 9.5e-3/2.4e-3/5.9e-4 rad off MuJoCo's
            # flight; with it 6.8e-5/4.2e-6/2.7e-7)
            q_mid = m.integrate(q0, h * (5 / 24 * v0 + vm / 3 - V / 24) + h * h / 48 * m.commutator(v0, vm))
            q_next = m.integrate(q0, h / 6 * (v0 + 4 * vm + V) + h * h / 12 * m.commutator(v0, V))
        step = ca.vertcat(
            qm - q_mid,
            vm - ((v0 + V) / 2 + h / 8 * (a0 - A)),
            Q - q_next,
            V - (v0 + h / 6 * (a0 + 4 * am + A)),
            zn[self._u] - (z[self._u] + zn[self._copy_u]) / 2,  # the controls linear over the step
        )
        knot = ca.vertcat(zn[0 : nq + 2 * nv] - z[self._copy], zn[self._u] - z[self._copy_u])
        end = zn[0 : nq + nv] - z[0 : nq + nv]  # the last stage holds x only
        jumps = np.array([k - 1 for k in self.impacts], dtype=int)
        blocks = [
            ("chain", step, np.arange(0, K - 1, 2), False),
            ("chain_knot", knot, np.setdiff1d(np.arange(1, K - 1, 2), jumps), False),
            ("chain_end", end, np.array([K - 1]), False),
        ]
        if jumps.size:
            # into an impact's knot only the position and the controls carry over; its velocity
            # and acceleration are the impact's (formulation/impacts.py)
            into = ca.vertcat(zn[0:nq] - z[self._copy][0:nq], zn[self._u] - z[self._copy_u])
            blocks.append(("chain_impact", into, jumps, False))
        return blocks

    def link_defect(self, z, zn):
        raise TaskError("Hermite–Simpson's links are three blocks (link_blocks), not one chain", "representation")

    def unused(self) -> list:
        return [(slice(self._copy.start, self._copy_u.stop), np.arange(0, self.K, 2))]

    def complete(self, Z: np.ndarray) -> None:
        Z[self._copy_u, 1 : self.K - 1 : 2] = Z[self._u, 2 : self.K : 2]

    def set_before(self, Z: np.ndarray, k: int, qd_before: np.ndarray) -> None:
        """In a stage matrix, impact knot k's velocity just before it (the copy in stage k − 1),
        and its acceleration just before it as the step's Simpson rule for q̇ then requires."""
        nq, nv, h = self.nq, self.nv, self.h
        cp = Z[self._copy, k - 1]
        cp[nq : nq + nv] = qd_before
        v0, a0, am = Z[self.velocities, k - 2], Z[self.accelerations, k - 2], Z[self.accelerations, k - 1]
        cp[nq + nv :] = 6 / h * (qd_before - v0) - a0 - 4 * am

    def sample_weights(self) -> np.ndarray:
        """Simpson's rule: h/6 at each step's knots, 4 h/6 at its midpoint."""
        w = np.full(self.K, self.h / 3)
        w[1::2] = 2 * self.h / 3
        w[0] = w[-1] = self.h / 6
        return w

    def chain_of_samples(self, q, qd, qdd, t) -> np.ndarray:
        K, nq, nv = self.K, self.nq, self.nv
        q = self._m.aligned_np(q)  # the links step q ⊗ exp(·): q and −q, one rotation, are not theirs
        x = np.hstack([np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float)]).T  # (nq + 2nv, K)
        out = np.zeros((self.chain_size, K + 1))
        out[0 : nq + 2 * nv, :K] = x
        out[self._copy, 1 : K - 1 : 2] = x[:, 2:K:2]
        out[0 : nq + nv, K] = x[0 : nq + nv, K - 1]
        return out

    def chain_from_samples(self, q: np.ndarray, qd0: np.ndarray, qdN: np.ndarray, central: bool = False) -> np.ndarray:
        """Stage variables whose samples are q, with velocities and accelerations the second-order
        differences of q (qd0 and qdN at the ends): a start, whose links hold to O(h²)."""
        m = self._m
        q = m.aligned_np(np.asarray(q, float))
        t, K = self.times, len(q)
        qd = np.zeros((K, self.nv))
        for k in range(1, K - 1):  # central differences, along the rotation on a quaternion
            qd[k] = m.difference_np(q[k + 1], q[k - 1]) / (t[k + 1] - t[k - 1])
        qd[0], qd[-1] = qd0, qdN
        qdd = np.gradient(qd, t, axis=0, edge_order=2) if K > 2 else np.zeros_like(qd)
        return self.chain_of_samples(q, qd, qdd, t)
