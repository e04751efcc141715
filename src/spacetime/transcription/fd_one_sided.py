"""``fd-one-sided`` — as the seed writes the ends: q̇_0 = (q_1 − q_0)/h, q̇_N = (q_N − q_{N−1})/h,
the ghost points closed by ā_0 = ā_N = 0, the dynamics only at the interior samples 1 … N−1,
the objective h Σ_{k=1}^{N−1}. At the two ends the motion reports the one-sided q̈ and the
force that inverse dynamics gives for it. Error O(h)."""

from __future__ import annotations

import numpy as np

from spacetime.transcription.base import Representation, representation


@representation
class OneSidedFiniteDifferences(Representation):
    name = "fd-one-sided"
    summary = "the seed's finite differences, one-sided at the ends: O(h)"

    def sample_params(self) -> np.ndarray:
        p = super().sample_params()
        p[0, 0], p[0, -1] = 1.0, 0.0  # q̇_0 = v_0 + ā_0 and q̇_N = v_N: the one-sided differences
        return p

    def dynamics_samples(self) -> np.ndarray:
        return np.arange(1, self.K - 1)

    def free_end_samples(self) -> list[int]:
        """The ends, where ā_0 = ā_N = 0 closes the ghost points (c_{−1} = 2 c_0 − c_1), so v_0 = v_1
        is the forward difference and v_N the backward one. Each condition involves one stage
        only, as a structure-exploiting solver requires."""
        return [0, self.K - 1]

    def reported_accelerations(self, qdd: np.ndarray) -> np.ndarray:
        qdd = qdd.copy()
        qdd[0], qdd[-1] = qdd[1], qdd[-2]
        return qdd

    def step_weights(self) -> np.ndarray:
        ab = super().step_weights()
        ab[:, 0] = ab[:, -1] = 0.0
        return ab

    def sample_weights(self) -> np.ndarray:
        w = np.full(self.K, self.h)
        w[0] = w[-1] = 0.0
        return w
