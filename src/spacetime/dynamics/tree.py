"""Kinematics and recursive Newton–Euler inverse dynamics of a kinematic tree, in CasADi SX.

Everything is propagated in world coordinates from the root outwards: each body's orientation R,
origin p, angular velocity ω, origin velocity v and their time derivatives; every joint's world
axis u and anchor c. The backward pass sums each subtree's wrench (force F, moment about the world
origin M); a hinge's generalized force is u · (M − c × F), a slide's is u · F.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from spacetime.model.tree import Tree, quat_matrix


def _axis_rotation(u, angle):
    """Rodrigues: rotation by ``angle`` about the unit vector u (SX 3-vector)."""
    K = ca.vertcat(
        ca.horzcat(0, -u[2], u[1]),
        ca.horzcat(u[2], 0, -u[0]),
        ca.horzcat(-u[1], u[0], 0),
    )
    return ca.SX.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


@dataclass
class BodyState:
    R: ca.SX
    p: ca.SX
    w: ca.SX  # angular velocity (world)
    v: ca.SX  # velocity of the origin (world)
    dw: ca.SX
    a: ca.SX


def forward_kinematics_sx(tree: Tree, q, qd=None, qdd=None):
    """World states of every body, and (axis, anchor, type) of every joint, as SX."""
    zero = ca.SX.zeros(3, 1)
    qd = qd if qd is not None else ca.SX.zeros(tree.nv, 1)
    qdd = qdd if qdd is not None else ca.SX.zeros(tree.nv, 1)
    states: list[BodyState] = []
    joints = []
    iq = iv = 0  # next qpos and qvel index
    for b in tree.bodies:
        if b.parent < 0:
            P = BodyState(ca.SX.eye(3), zero, zero, zero, zero, zero)
        else:
            P = states[b.parent]
        R = P.R @ ca.DM(quat_matrix(b.quat))
        r = P.R @ ca.DM(b.pos)
        s = BodyState(
            R, P.p + r, P.w, P.v + ca.cross(P.w, r), P.dw, P.a + ca.cross(P.dw, r) + ca.cross(P.w, ca.cross(P.w, r))
        )
        for j in b.joints:
            if j.type == "free":  # the root's world position and orientation, as in MuJoCo
                Rn = quat_rotation(q[iq + 3 : iq + 7])
                w_new = Rn @ qd[iv + 3 : iv + 6]
                s = BodyState(Rn, q[iq : iq + 3], w_new, qd[iv : iv + 3], Rn @ qdd[iv + 3 : iv + 6], qdd[iv : iv + 3])
                joints.append(("free", s.R, s.p))
                iq, iv = iq + 7, iv + 6
                continue
            c = s.p + s.R @ ca.DM(j.anchor)
            rc = c - s.p
            vc = s.v + ca.cross(s.w, rc)
            ac = s.a + ca.cross(s.dw, rc) + ca.cross(s.w, ca.cross(s.w, rc))
            if j.type == "ball":
                Rn = s.R @ quat_rotation(q[iq : iq + 4])
                w_loc, dw_loc = qd[iv : iv + 3], qdd[iv : iv + 3]
                w_new = s.w + Rn @ w_loc
                dw_new = s.dw + Rn @ dw_loc + ca.cross(s.w, Rn @ w_loc)
                p_new = c + Rn @ s.R.T @ (s.p - c)
                d = p_new - c
                s = BodyState(
                    Rn,
                    p_new,
                    w_new,
                    vc + ca.cross(w_new, d),
                    dw_new,
                    ac + ca.cross(dw_new, d) + ca.cross(w_new, ca.cross(w_new, d)),
                )
                joints.append(("ball", s.R, c))
                iq, iv = iq + 4, iv + 3
                continue
            axis = np.asarray(j.axis, float) / np.linalg.norm(j.axis)
            u = s.R @ ca.DM(axis)
            x, xd, xdd = q[iq], qd[iv], qdd[iv]
            if j.type == "hinge":
                Rot = _axis_rotation(u, x)
                p_new = c + Rot @ (s.p - c)
                w_new = s.w + u * xd
                dw_new = s.dw + u * xdd + ca.cross(s.w, u) * xd
                d = p_new - c
                s = BodyState(
                    Rot @ s.R,
                    p_new,
                    w_new,
                    vc + ca.cross(w_new, d),
                    dw_new,
                    ac + ca.cross(dw_new, d) + ca.cross(w_new, ca.cross(w_new, d)),
                )
                joints.append(("hinge", u, c))
            else:
                d = u * x
                s = BodyState(
                    s.R,
                    s.p + d,
                    s.w,
                    s.v + ca.cross(s.w, d) + u * xd,
                    s.dw,
                    s.a + ca.cross(s.dw, d) + ca.cross(s.w, ca.cross(s.w, d)) + 2 * ca.cross(s.w, u) * xd + u * xdd,
                )
                joints.append(("slide", u, s.p))
            iq, iv = iq + 1, iv + 1
        states.append(s)
    return states, joints


def quat_rotation(qv):
    """Rotation matrix (SX) of a quaternion (w, x, y, z), normalized (so off the unit sphere it
    still is a rotation)."""
    w, x, y, z = qv[0], qv[1], qv[2], qv[3]
    n2 = w * w + x * x + y * y + z * z
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z) / n2, 2 * (x * y - w * z) / n2, 2 * (x * z + w * y) / n2),
        ca.horzcat(2 * (x * y + w * z) / n2, 1 - 2 * (x * x + z * z) / n2, 2 * (y * z - w * x) / n2),
        ca.horzcat(2 * (x * z - w * y) / n2, 2 * (y * z + w * x) / n2, 1 - 2 * (x * x + y * y) / n2),
    )


def inverse_dynamics_tree(tree: Tree, q, qd, qdd):
    """ID(q, q̇, q̈) = M(q) q̈ + C(q, q̇) − G(q), (nv,) SX, N·m or N."""
    states, joints = forward_kinematics_sx(tree, q, qd, qdd)
    g = ca.DM(tree.gravity_vector)
    F = [None] * len(tree.bodies)
    M = [None] * len(tree.bodies)
    for i, (b, s) in enumerate(zip(tree.bodies, states)):
        rc = s.R @ ca.DM(b.com)
        c = s.p + rc
        acom = s.a + ca.cross(s.dw, rc) + ca.cross(s.w, ca.cross(s.w, rc))
        Iw = s.R @ ca.DM(np.asarray(b.inertia, float)) @ s.R.T
        f = b.mass * (acom - g)
        n = Iw @ s.dw + ca.cross(s.w, Iw @ s.w)
        F[i], M[i] = f, n + ca.cross(c, f)
    for i in range(len(tree.bodies) - 1, -1, -1):  # subtree sums, children first
        p = tree.bodies[i].parent
        if p >= 0:
            F[p] = F[p] + F[i]
            M[p] = M[p] + M[i]
    tau = []
    k = 0
    for i, b in enumerate(tree.bodies):
        for _ in b.joints:
            kind, u, c = joints[k]
            if kind == "hinge":
                tau.append(ca.dot(u, M[i] - ca.cross(c, F[i])))
            elif kind == "slide":
                tau.append(ca.dot(u, F[i]))
            elif kind == "ball":  # moment about the ball's centre, in the child's frame
                tau.append(u.T @ (M[i] - ca.cross(c, F[i])))
            else:  # free: the world force, then the moment about the origin in the body frame
                tau.append(F[i])
                tau.append(u.T @ (M[i] - ca.cross(c, F[i])))
            k += 1
    return ca.vertcat(*tau)


def points_sx(tree: Tree, q, names) -> list[tuple[ca.SX, ca.SX]]:
    """(world position (3,), velocity Jacobian J (3, nv)) of named points at q, as SX. J maps the
    velocity v (MuJoCo's qvel) to the point's world velocity — not ∂p/∂q, which differs where q
    holds quaternions — so Jᵀ f is the generalized force of a world force f at the point."""
    v = ca.SX.sym("v", tree.nv)
    states, _ = forward_kinematics_sx(tree, q, v)
    out = []
    for name in names:
        bi, local = tree.point(name)
        s = states[bi]
        r = s.R @ ca.DM(np.asarray(local, float))
        out.append((s.p + r, ca.jacobian(s.v + ca.cross(s.w, r), v)))
    return out


def point_position_tree(tree: Tree, q, body: int, local) -> ca.SX:
    """World position (m) of a point fixed in a body, (3,) SX."""
    states, _ = forward_kinematics_sx(tree, q)
    s = states[body]
    return s.p + s.R @ ca.DM(np.asarray(local, float))
