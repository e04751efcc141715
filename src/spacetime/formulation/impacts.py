"""Plastic impacts: a contact phase with ``impact`` begins with its points' velocities jumping to
zero under impulses, instead of the points arriving at rest.

The representation keeps the state just before the impact's knot k as variables of their own
(Hermite–Simpson: the copy of the knot in the midpoint stage before it, on which that step's
collocation ends): the position and the controls carry over into the knot, the velocity and the
acceleration do not. With q̇⁻, q̈⁻, τ⁻ the left limits and q̇_k, q̈_k the knot's own (after):

    M(q_k) (q̇_k − q̇⁻) = Σ_i J_i(q_k)ᵀ Λ_i      the impact map, impulses Λ_i (N·s, world frame)
    J q̇_k = 0                                   the points stop (the phase's anchor, contacts.py)
    ID(q_k, q̇⁻, q̈⁻) = B τ⁻                       the dynamics just before, in flight (the knot's
                                                own forces λ_k are the ones after the impact)
    Λ_i,z ≥ 0, |Λ_i,t| ≤ μ Λ_i,z                    unilateral, in the friction cone (cone_rows)

(M x = ID(q, 0, x) − ID(q, 0, 0)). A contact that holds through an impact's knot, or ends there
(a stance foot while the other strikes), is refused: its points would need the impact's velocity
rows too, and its forces a left limit of their own."""

from __future__ import annotations

import casadi as ca
import numpy as np

from spacetime.core.errors import TaskError
from spacetime.dynamics import actuator_force_expr, generalized_force_expr, inverse_dynamics_expr
from spacetime.dynamics.tree import points_sx
from spacetime.formulation.contacts import cone_rows
from spacetime.nlp.stage_nlp import Block


def impact_phases(problem) -> dict:
    """{impact knot: [the contact phases that begin there with an impact]}."""
    out: dict = {k: [] for k in problem.tr.impacts}
    for ph in problem.task.contacts:
        if ph.impact:
            out[problem.tr.impact_sample(ph.start)].append(ph)
    return out


def add_impacts(problem, s) -> None:
    """The impact map, the dynamics just before, and the impulses' bounds and cones at every
    impact's knot."""
    tr = problem.tr
    if not tr.impacts:
        return
    ch, nlp, sp = problem.character, problem.nlp, problem.sample_params
    idx = {n: i for i, n in enumerate(problem.contact_points)}
    phases = impact_phases(problem)
    _refuse_held_through(problem)
    nlp.lbx[problem.impulse_slice, :] = 0.0
    nlp.ubx[problem.impulse_slice, :] = 0.0
    start = problem.impulse_slice.start
    for k, arriving in phases.items():
        for ph in arriving:
            for n in ph.points:
                i = start + 3 * idx[n]
                nlp.lbx[i + 2, k], nlp.ubx[i + 2, k] = 0.0, np.inf
                for a in (0,) if ch.planar else (0, 1):
                    nlp.lbx[i + a, k], nlp.ubx[i + a, k] = -np.inf, np.inf
                _cone(problem, s, n, i, k, ph.friction)
    Q, V, A, U = tr.before(s.z)
    qk, vk = s.zn[tr.coords], s.zn[tr.velocities]
    impulse, names = s.zn[problem.impulse_slice], problem.contact_points
    # no point is on the ground just before an impact (contacts held through one are refused)
    before = inverse_dynamics_expr(ch, Q, V, A) - generalized_force_expr(ch, actuator_force_expr(ch, U, Q, V))
    zero = ca.SX.zeros(problem.nv)
    jump = inverse_dynamics_expr(ch, qk, zero, vk - V) - inverse_dynamics_expr(ch, qk, zero, zero)
    for i, (_, J) in enumerate(points_sx(ch, qk, names)):
        jump -= J.T @ impulse[3 * i : 3 * i + 3]
    stages = np.array([k - 1 for k in phases])
    nlp.add(Block("dynamics_before_impact", s.function("before", before), stages, sp[:, stages], 0.0, 0.0))
    nlp.add(Block("impact", s.function("impact", jump), stages, sp[:, stages], 0.0, 0.0))


def _refuse_held_through(problem) -> None:
    for ph in problem.task.contacts:
        ks = [k for k in problem.tr.samples_in(ph.start, ph.end) if 0 <= k < problem.K]
        for k in problem.tr.impacts:
            if ks and ks[0] < k <= ks[-1]:
                raise TaskError(
                    f"the contact phase {ph.start:g}–{ph.end:g} s holds its points on the ground through the impact at "
                    f"t = {problem.tr.times[k]:g} s; a contact held through an impact is not supported yet: end "
                    "the phase before the impact, or remove impact",
                    ph.field,
                )


def _cone(problem, s, name: str, i: int, k: int, mu: float) -> None:
    """The impulse at z[i : i + 3] of stage k inside the friction cone (contacts.cone_rows)."""
    fn = s.function("impulse_cone", cone_rows(s.z[i : i + 3], mu, problem.character.planar))
    problem.nlp.add(Block(f"impulse_cone:{name}", fn, [k], problem.sample_params[:, [k]], -np.inf, 0.0))
