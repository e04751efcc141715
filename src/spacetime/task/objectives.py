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
    body: str | None = None  # body_acceleration: the body
    dofs: tuple | None = None  # effort: only these actuated degrees of freedom (names); None: all

    @property
    def is_integral(self) -> bool:
        return self.kind in ("effort", "acceleration", "body_acceleration")

    def integrand(self, q, qd, qdd, tau, character=None):
        if self.kind == "effort":
            if self.dofs is None:
                return ca.sumsqr(tau)
            act = list(character.actuated_dofs)
            return ca.sumsqr(ca.vertcat(*[tau[act.index(d)] for d in self.dofs]))
        if self.kind == "acceleration":
            return ca.sumsqr(qdd)
        if self.kind == "body_acceleration":
            from spacetime.dynamics.tree import forward_kinematics_sx

            bi = character.body_index(self.body)
            s = forward_kinematics_sx(character, q, qd, qdd)[0][bi]
            r = s.R @ ca.DM(character.bodies[bi].com)
            a_com = s.a + ca.cross(s.dw, r) + ca.cross(s.w, ca.cross(s.w, r))
            return ca.sumsqr(a_com) + ca.sumsqr(s.dw)
        raise ValueError(self.kind)


TERMS = {
    "effort": "∫ Σ τ² dt (muscle effort; a particle's fuel ∫|f|² dt)",
    "acceleration": "∫ Σ q̈² dt (smoothness)",
    "duration": "T, the total duration (s; needs free_duration): hurry",
    "contact_time": "the summed durations of the contact phases (s; needs free_phases): light, quick steps",
    "force_rate": "∫ Σ |dλ/dt|² dt of the ground forces (N²/s): gentle loading, walking on eggs",
    "touchdown_speed": "Σ |v|² of contact points as they touch down (m²/s²): soft landings",
    "body_acceleration": "∫ |a|² + |α|² dt of one body (its centre of mass and its turn): carry soup",
}


def effort(dofs=None) -> ObjectiveTerm:
    """∫ Σ τ_j² dt over the actuated degrees of freedom (for the particle, ∫ |f|² dt); ``dofs``
    (names) restricts the sum to some of them."""
    if dofs is None:
        return ObjectiveTerm("effort", "effort")
    dofs = tuple(dofs)
    return ObjectiveTerm("effort", "effort:" + "+".join(dofs), dofs=dofs)


def acceleration() -> ObjectiveTerm:
    """∫ Σ q̈_j² dt over all coordinates: penalizes jerky motion."""
    return ObjectiveTerm("acceleration", "acceleration")


def duration() -> ObjectiveTerm:
    """The motion's total duration T (s); with ``Task.free_duration`` it hurries the motion
    (the style "pursued by a bear")."""
    return ObjectiveTerm("duration", "duration")


def contact_time() -> ObjectiveTerm:
    """The summed durations (s) of the task's contact phases; with ``Task.free_phases`` it makes
    contacts brief (the style "walking on hot coals")."""
    return ObjectiveTerm("contact_time", "contact_time")


def force_rate() -> ObjectiveTerm:
    """∫ Σ |dλ/dt|² dt over the contact points' ground forces (N²/s), from sample to sample: the
    ground is loaded and unloaded gently (the style "walking on eggs", with a bounded peak force:
    ``contact(..., max_force=)``)."""
    return ObjectiveTerm("force_rate", "force_rate")


def touchdown_speed() -> ObjectiveTerm:
    """Σ |v|² (m²/s²) of every contact point at the sample before it touches down (the start of
    each contact phase after t = 0, and a periodic task's impact point at T): soft landings."""
    return ObjectiveTerm("touchdown_speed", "touchdown_speed")


def body_acceleration(body: str) -> ObjectiveTerm:
    """∫ (|a|² + |α|²) dt of the named body: its centre of mass's linear acceleration (m/s²) and
    its angular acceleration (rad/s²), world frame — carrying a bowl of hot soup (with
    ``Task.keep_level``)."""
    return ObjectiveTerm("body_acceleration", f"body_acceleration:{body}", body)
