"""``fd`` — the seed's finite differences, q̈ ≈ (q_{k+1} − 2 q_k + q_{k−1}) / h², with central
differences at the ends too: c_{−1} and c_{N+1} are ghost points, the dynamics hold at all
K = N + 1 samples, the objective is the trapezoidal rule. Error O(h²)."""

from __future__ import annotations

from spacetime.transcription.base import Representation, representation


@representation
class FiniteDifferences(Representation):
    name = "fd"
    summary = "finite differences, central at the ends too: dynamics at every sample, O(h²) (default)"
