"""Inverse dynamics: the generalized force that makes (q, q̇, q̈) happen."""

from __future__ import annotations

import casadi as ca

from spacetime.core.errors import ModelError
from spacetime.dynamics.tree import inverse_dynamics_tree
from spacetime.model import Character, Particle, Tree


def inverse_dynamics_expr(character: Character, q, qd, qdd):
    """Symbolic inverse dynamics ID(q, q̇, q̈) = M(q) q̈ + C(q, q̇) − G(q): (nv,) N or N·m."""
    if isinstance(character, Particle):
        return character.mass * (qdd - ca.DM(character.gravity))
    if isinstance(character, Tree):
        return inverse_dynamics_tree(character, q, qd, qdd)
    raise ModelError(f"no dynamics for characters of kind {type(character).__name__}")


def generalized_force_expr(character: Character, tau):
    """Generalized force of the actuators, (nv,), from the actuated components tau (nu,)."""
    if character.nu == character.nv:
        return tau
    rows = []
    k = 0
    for a in character.actuated:
        if a:
            rows.append(tau[k])
            k += 1
        else:
            rows.append(ca.SX(0))
    return ca.vertcat(*rows)


def actuator_force_expr(character: Character, u, q, qd):
    """Actuator forces (nu,) SX from the controls u (nu,): a plain torque is its control; a muscle's
    control is its rest angle θ̄ and its torque k_s (θ̄ − θ) − k_d θ̇ (N·m)."""
    muscles = character.muscles
    if all(m is None for m in muscles):
        return u
    index = [i for i, a in enumerate(character.actuated) if a]
    out = []
    for k, m in enumerate(muscles):
        if m is None:
            out.append(u[k])
        else:
            ks, kd = m
            out.append(ks * (u[k] - q[index[k]]) - kd * qd[index[k]])
    return ca.vertcat(*out)
