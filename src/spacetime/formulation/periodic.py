"""Periodic motions: the end state, mapped (legs swapped, shifted, through a heel strike's
plastic impact), is the start state — one block linking the last sample to the first."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np

from spacetime.dynamics import inverse_dynamics_expr
from spacetime.dynamics.tree import points_sx
from spacetime.formulation.contacts import cone_rows, pinning_rows
from spacetime.model import Tree
from spacetime.model.tree import Joint
from spacetime.nlp.stage_nlp import Block


def add_periodic(problem, per, s) -> None:
    """q_0 = Π q_N − shift, q̇_0 = Π q̇⁺ with q̇⁺ = q̇_N − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁻¹ J q̇_N (the plastic
    impact of the point ``per.impact``: J q̇⁺ = 0), and its impulse Λ = −(J M⁻¹ Jᵀ)⁻¹ J q̇_N
    unilateral and in the friction cone. One block linking the last sample to the first."""
    ch, tr, nlp, K = problem.character, problem.tr, problem.nlp, problem.K
    z, zn, nq, nv = s.z, s.zn, problem.nq, problem.nv
    pp = ca.SX.sym("pp", 4)  # α, β of sample N, then of sample 0
    qN, qdN, _ = tr.kinematics(z, pp[0:2])
    q0, qd0, _ = tr.kinematics(zn, pp[2:4])
    Pi = ca.DM(np.array(per.matrix))
    shift = ca.DM([per.shift.get(i, 0.0) for i in range(nq)])
    rows = [q0 - (Pi @ qN - shift)]
    lo, hi = [np.zeros(nq)], [np.zeros(nq)]
    qd_plus = qdN
    if per.impact is not None:
        # a root pinned to the world by a hinge is freed for the instant of the impact
        # (slides along x and z added), so that the old stance foot can leave the ground
        tree = freed_root(ch)
        nf = tree.nv - nv
        qe = ca.vertcat(ca.SX.zeros(nf), qN)
        qde = ca.vertcat(ca.SX.zeros(nf), qdN)
        a = ca.SX.sym("a", tree.nv)
        M = ca.jacobian(inverse_dynamics_expr(tree, qe, ca.SX.zeros(tree.nv), a), a)
        ((_, J3),) = points_sx(tree, qe, [per.impact])
        axes = [0, 2] if ch.planar else [0, 1, 2]
        J = J3[axes, :]
        MiJt = ca.solve(M, J.T)
        Lam = -ca.solve(J @ MiJt, J @ qde)
        qd_plus = (qde + MiJt @ Lam)[nf:]
        world = Lam if len(axes) == 3 else ca.vertcat(Lam[0], 0, Lam[1])
        cone = cone_rows(world, per.friction, ch.planar)
        rows.append(cone)
        lo.append(np.full(cone.shape[0], -np.inf))
        hi.append(np.zeros(cone.shape[0]))
    rows.insert(1, qd0 - Pi @ qd_plus)
    lo.insert(1, np.zeros(nv))
    hi.insert(1, np.zeros(nv))
    # just before the impact the points still in contact are at rest: the last sample's
    # central difference reaches past T (a ghost point), and without this the last sample's
    # ground force could kick the state (measured: 2 200 N on the walk's stance foot)
    stuck = [n for i, n in enumerate(problem.contact_points) if problem.in_contact[i, K - 1] and n != per.impact]
    if stuck:
        heights, horizontal = pinning_rows(ch, stuck)
        v = {n: J @ qdN for n, (_, J) in zip(stuck, points_sx(ch, qN, stuck))}
        vel = [v[n][2] for n in heights] + [v[n][a] for n, a in horizontal]
        rows.append(ca.vertcat(*vel))
        lo.append(np.zeros(len(vel)))
        hi.append(np.zeros(len(vel)))
    fn = ca.Function("periodic", [z, zn, pp], [ca.vertcat(*rows)])
    sp = problem.sample_params
    par = np.concatenate([sp[:, K - 1], sp[:, 0]])[:, None]
    nlp.add(Block("periodic", fn, [K - 1], par, np.concatenate(lo), np.concatenate(hi), partner=[0]))


def freed_root(ch):
    """The character with a root hinge fixed to the world given slides along x and z first (a
    planar pinned foot set free), or the character itself."""
    root = ch.bodies[0]
    if not (ch.planar and len(root.joints) == 1 and root.joints[0].type == "hinge"):
        return ch
    slides = (
        Joint("impact_x", "slide", (1.0, 0.0, 0.0), actuated=False),
        Joint("impact_z", "slide", (0.0, 0.0, 1.0), actuated=False),
    )
    bodies = (replace(root, joints=slides + root.joints), *ch.bodies[1:])
    return Tree.make(ch.name + "-freed", bodies, planar=True, rest=(0.0, 0.0, *ch.rest))
