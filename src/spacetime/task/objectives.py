"""Objective terms: integrands over the motion, each with a name so its value can be read back."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class ObjectiveTerm:
    """∫ integrand(q, q̇, q̈, τ) dt over the whole motion.

    ``kind`` picks the integrand: "effort" is Σ τ_j² over the actuated degrees of freedom
    (N²·s or (N·m)²·s; for the particle ∫|f|² dt, the seed's fuel); "acceleration" is Σ q̈_j²
    over the coordinates.
    """

    kind: str
    default_name: str

    def integrand(self, q, qd, qdd, tau):
        if self.kind == "effort":
            return ca.sumsqr(tau)
        if self.kind == "acceleration":
            return ca.sumsqr(qdd)
        raise ValueError(self.kind)


TERMS = {"effort": "∫ Σ τ² dt (muscle effort; a particle's fuel ∫|f|² dt)", "acceleration": "∫ Σ q̈² dt (smoothness)"}


def effort() -> ObjectiveTerm:
    """∫ Σ τ_j² dt over the actuated degrees of freedom (for the particle, ∫ |f|² dt)."""
    return ObjectiveTerm("effort", "effort")


def acceleration() -> ObjectiveTerm:
    """∫ Σ q̈_j² dt over all coordinates: penalizes jerky motion."""
    return ObjectiveTerm("acceleration", "acceleration")
