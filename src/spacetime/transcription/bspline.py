"""``bspline`` — q(t) is a uniform cubic B-spline with the N + 3 coefficients c_{−1} … c_{N+1}
(Cohen 1992) on knots t_k = k h, so q(t_k) = (c_{k−1} + 4 c_k + c_{k+1}) / 6 etc.; the forces
are linear B-splines on the same knots (the degree of q̈: a cubic q has a piecewise-linear q̈, so
m q̈ = f can hold exactly only for a piecewise-linear f). Dynamics hold at the knots; integrals
are exact Simpson sums over each knot interval; the motion is defined at every time, so
constraints may fall between the knots. P1's exact solution lies in this space and is
reproduced at any grid."""

from __future__ import annotations

import numpy as np

from spacetime.transcription.base import Representation, representation


@representation
class BSpline(Representation):
    name = "bspline"
    summary = "uniform cubic B-splines (Cohen): defined at every time, Simpson integrals"

    @classmethod
    def refuse(cls, manifold, time_index) -> str | None:
        if manifold is not None and not manifold.flat:
            return (
                "B-splines on rotations (free or ball joints) are not supported yet; use representation "
                '"fd", whose finite differences step along the rotation manifold'
            )
        if time_index is not None:
            return (
                'free timing (an unknown duration or phase durations) needs representation "fd" or '
                '"fd-one-sided": a uniform B-spline has fixed knots'
            )
        return None

    def edge_offset(self, side: str) -> int:
        return 0  # a C² spline's velocity is continuous: its own q̇ at the edge sample

    def edge_velocity(self, z, side: str):
        q, qd, _ = self.kinematics(z, (0.5, self.h / 6.0))
        return q, qd

    def sample_params(self) -> np.ndarray:
        p = super().sample_params()
        p[1, :] = self.h / 6.0  # q_k = c_k + h/6 ā_k = (c_{k−1} + 4 c_k + c_{k+1}) / 6
        return p

    def _between(self, s: float, time: float, field: str) -> tuple[int, float]:
        k = min(int(np.floor(s)), self.steps - 1)
        return k, float(s - k)

    def next_stage_local(self, z):
        return None  # the next knot's q = c + β ā also needs the next stage's controls

    def kinematics_between(self, z, zn, u):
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

    def sample_weights(self):
        return None

    def interval_rule(self):
        """Simpson's rule on each knot interval: exact for the cubic's integrands of effort."""
        return self.h / 6, ((0.0, 1.0), (0.5, 4.0), (1.0, 1.0))
