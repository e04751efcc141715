"""Kinematics and recursive Newton–Euler inverse dynamics of a kinematic tree, in CasADi SX.

Everything is propagated in world coordinates from the root outwards: each body's orientation R,
origin p, angular velocity ω, origin velocity v and their time derivatives; every joint's world
axis u and anchor c. The backward pass sums each subtree's wrench (force F, moment about the world
origin M); a hinge's generalized force is u · (M − c × F), a slide's is u · F.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from spacetime.core import quaternion as quat_np
from spacetime.dynamics import quaternion as quat_sx
from spacetime.model.tree import Tree, coordinate_names, dof_names


def _const(a) -> ca.DM:
    """A constant matrix with its zeros structural, so that SX products skip them."""
    a = np.asarray(a, dtype=float)
    return ca.sparsify(ca.DM(a.reshape(a.shape[0], -1)))


def _local_rotation(axis: np.ndarray, angle) -> ca.SX:
    """Rodrigues about a constant unit axis a of the joint's own frame, cos θ I + sin θ K +
    (1 − cos θ) a aᵀ, written entry by entry with its zeros structural (an axis along x, y or z:
    one entry 1 and four of sin or cos), so that the world rotation P.R @ this costs a fraction of
    a product of two symbolic rotations."""
    a = np.asarray(axis, dtype=float)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    A = np.outer(a, a)
    cs, sn = ca.cos(angle), ca.sin(angle)
    R = ca.SX(3, 3)
    for i in range(3):
        for j in range(3):
            parts = ((A[i, j], 1.0), ((1.0 if i == j else 0.0) - A[i, j], cs), (K[i, j], sn))
            terms = [c * x for c, x in parts if abs(c) > 1e-15]
            if terms:
                R[i, j] = sum(terms[1:], terms[0])
    return R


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
        fixed = np.asarray(quat_np.matrix(b.quat), dtype=float)
        R = P.R if np.array_equal(fixed, np.eye(3)) else P.R @ _const(fixed)
        r = P.R @ _const(b.pos)
        s = BodyState(
            R, P.p + r, P.w, P.v + ca.cross(P.w, r), P.dw, P.a + ca.cross(P.dw, r) + ca.cross(P.w, ca.cross(P.w, r))
        )
        for j in b.joints:
            if j.type == "free":  # the root's world position and orientation, as in MuJoCo
                Rn = quat_sx.rotation(q[iq + 3 : iq + 7])
                w_new = Rn @ qd[iv + 3 : iv + 6]
                s = BodyState(Rn, q[iq : iq + 3], w_new, qd[iv : iv + 3], Rn @ qdd[iv + 3 : iv + 6], qdd[iv : iv + 3])
                joints.append(("free", s.R, s.p))
                iq, iv = iq + 7, iv + 6
                continue
            anchor = np.asarray(j.anchor, dtype=float)
            rc = s.R @ _const(anchor)  # from the body's origin to the joint's anchor c
            c = s.p + rc
            vc = s.v + ca.cross(s.w, rc)
            ac = s.a + ca.cross(s.dw, rc) + ca.cross(s.w, ca.cross(s.w, rc))
            if j.type != "ball":  # hinge or slide: its axis, in the body's frame and in the world
                axis = np.asarray(j.axis, float) / np.linalg.norm(j.axis)
                u = s.R @ _const(axis)
            if j.type in ("ball", "hinge"):
                if j.type == "ball":
                    Rn = s.R @ quat_sx.rotation(q[iq : iq + 4])
                    w_loc, dw_loc = qd[iv : iv + 3], qdd[iv : iv + 3]
                    w_new = s.w + Rn @ w_loc
                    dw_new = s.dw + Rn @ dw_loc + ca.cross(s.w, Rn @ w_loc)
                    joints.append(("ball", Rn, c))
                    iq, iv = iq + 4, iv + 3
                else:  # the body turns by q − ref (MuJoCo's qpos0 is ref)
                    Rn = s.R @ _local_rotation(axis, q[iq] - j.ref if j.ref else q[iq])
                    w_new = s.w + u * qd[iv]
                    dw_new = s.dw + u * qdd[iv] + ca.cross(s.w, u) * qd[iv]
                    joints.append(("hinge", u, c))
                    iq, iv = iq + 1, iv + 1
                # the body turns about c: its origin, −anchor from c in the joint's frame, follows
                d = -(Rn @ _const(anchor))
                s = BodyState(
                    Rn,
                    c + d,
                    w_new,
                    vc + ca.cross(w_new, d),
                    dw_new,
                    ac + ca.cross(dw_new, d) + ca.cross(w_new, ca.cross(w_new, d)),
                )
                continue
            x, xd, xdd = (q[iq] - j.ref if j.ref else q[iq]), qd[iv], qdd[iv]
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


# The expressions below are built once per character as CasADi functions and called on the
# caller's SX (which inlines the same operations): a problem's blocks, its continuation stages
# and every later problem of the character reuse them instead of rebuilding the kinematics in
# Python (measured, a problem and its initial guess, best of three processes, the first problem
# of a process / a second one: biped5-walk 0.52 / 0.47 → 0.40 / 0.29 s, humanoid-jump 1.56 /
# 1.56 → 1.18 / 1.12 s, luxo-jump 0.14 / 0.11 → 0.13 / 0.06 s; the same values and derivatives to
# the bit)


def _symbols(tree: Tree):
    return ca.SX.sym("q", tree.nq), ca.SX.sym("qd", tree.nv), ca.SX.sym("qdd", tree.nv)


def _sx_args(*args):
    return [a if isinstance(a, (ca.SX, ca.MX)) else ca.SX(ca.DM(a)) for a in args]


@lru_cache(maxsize=64)
def _tree_id_function(tree: Tree) -> ca.Function:
    q, qd, qdd = _symbols(tree)
    return ca.Function("inverse_dynamics", [q, qd, qdd], [_inverse_dynamics_tree(tree, q, qd, qdd)])


def inverse_dynamics_tree(tree: Tree, q, qd, qdd):
    """ID(q, q̇, q̈) = M(q) q̈ + C(q, q̇) − G(q), (nv,) SX, N·m or N."""
    return _tree_id_function(tree)(*_sx_args(q, qd, qdd))


def _inverse_dynamics_tree(tree: Tree, q, qd, qdd):
    tau = _rigid_inverse_dynamics(tree, q, qd, qdd)
    if tree.tendons or any(j.armature or j.damping or j.stiffness for j in tree.joints):
        tau = tau + _passive(tree, q, qd, qdd)
    return tau


def _passive(tree: Tree, q, qd, qdd):
    """What the joints' and fixed tendons' own mechanics ask of the actuators, as MuJoCo defines
    them: armature (rotor inertia) × q̈, damping × q̇ and stiffness × (q − springref) per degree of
    freedom, and a tendon's k (L − springlength) + b L̇ + armature L̈ along its coefficients
    (L = Σ c q). Zero, structurally, for a character without them."""
    out = [ca.SX(0)] * tree.nv
    iq = iv = 0
    for j in tree.joints:
        n = len(dof_names(j))
        for k in range(n):
            e = out[iv + k]
            if j.armature:
                e = e + j.armature * qdd[iv + k]
            if j.damping:
                e = e + j.damping * qd[iv + k]
            if j.stiffness and n == 1:
                e = e + j.stiffness * (q[iq] - j.springref)
            out[iv + k] = e
        iq += len(coordinate_names(j))
        iv += n
    for _name, terms, stiffness, (lo, hi), damping, armature in tree.tendons:
        L = sum((c * q[i] for i, _, c in terms), ca.SX(0))
        Ld = sum((c * qd[v] for _, v, c in terms), ca.SX(0))
        Ldd = sum((c * qdd[v] for _, v, c in terms), ca.SX(0))
        # a spring with a dead band: no force between the lower and the upper rest length
        force = damping * Ld + armature * Ldd
        if stiffness:
            force = force + stiffness * (ca.fmin(L - lo, 0) + ca.fmax(L - hi, 0) if lo != hi else L - lo)
        for _, v, c in terms:
            out[v] = out[v] + c * force
    return ca.vertcat(*out)


def _rigid_inverse_dynamics(tree: Tree, q, qd, qdd):
    states, joints = forward_kinematics_sx(tree, q, qd, qdd)
    g = ca.DM(tree.gravity)
    F = [None] * len(tree.bodies)
    M = [None] * len(tree.bodies)
    for i, (b, s) in enumerate(zip(tree.bodies, states)):
        rc = s.R @ _const(b.com)
        c = s.p + rc
        acom = s.a + ca.cross(s.dw, rc) + ca.cross(s.w, ca.cross(s.w, rc))
        # gravity compensation holds up that fraction of the body's weight (MuJoCo's gravcomp)
        f = b.mass * (acom - g * (1.0 - b.gravcomp)) if b.gravcomp else b.mass * (acom - g)
        # the rate of angular momentum about the centre of mass, in the body's frame (I constant
        # there) and turned to the world: R (I ω̇_b + ω_b × I ω_b), ω_b = Rᵀ ω
        inertia = _const(np.asarray(b.inertia, float))
        if s.R.nnz() > 5:
            wb, dwb = s.R.T @ s.w, s.R.T @ s.dw
            n = s.R @ (inertia @ dwb + ca.cross(wb, inertia @ wb))
        else:  # a rotation about one fixed axis (a planar chain): its world inertia is cheaper
            Iw = s.R @ inertia @ s.R.T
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
    out = points_function(tree, tuple(names))(*_sx_args(q))
    return [(out[2 * i], out[2 * i + 1]) for i in range(len(names))]


@lru_cache(maxsize=128)
def points_function(tree: Tree, names: tuple) -> ca.Function:
    """q -> (position, J) of each named point: made once per character and point set."""
    q = ca.SX.sym("q", tree.nq)
    outs = [e for pair in _points_sx(tree, q, names) for e in pair]
    return ca.Function("points", [q], outs)


def _points_sx(tree: Tree, q, names):
    v = ca.SX.sym("v", tree.nv)
    states, _ = forward_kinematics_sx(tree, q, v)
    out = []
    for name in names:
        s, r = point_offset(tree, states, name)
        out.append((s.p + r, ca.jacobian(s.v + ca.cross(s.w, r), v)))
    return out


def point_offset(tree: Tree, states, name: str):
    """(the body's state, the world vector from its origin to the named point) as SX: the point
    fixed in the body, or for a rolling point (a sphere's centre) the bottom of its sphere, where
    it touches the ground."""
    bi, local = tree.point(name)
    s = states[bi]
    r = s.R @ _const(np.asarray(local, float))
    radius = tree.radius(name)
    return s, (r - ca.DM([0.0, 0.0, radius]) if radius else r)


def rolling_step(tree: Tree, q0, q1, name: str) -> ca.SX:
    """(3,) SX: how far the body's material point at a rolling point's contact moves over a step
    from q0 to q1 — the mean of the two material points that touch at its ends (each carried with
    the body to the other end), their turn scaled from its chord to its arc (θ / sin θ), so that
    rolling without slipping, the sphere's centre moving r θ as it turns θ, is a zero here to
    O(θ⁵) a step."""
    return _rolling_step_function(tree, name)(*_sx_args(q0, q1))


@lru_cache(maxsize=128)
def _rolling_step_function(tree: Tree, name: str) -> ca.Function:
    qa, qb = ca.SX.sym("qa", tree.nq), ca.SX.sym("qb", tree.nq)
    sa, ra = point_offset(tree, forward_kinematics_sx(tree, qa)[0], name)
    sb, rb = point_offset(tree, forward_kinematics_sx(tree, qb)[0], name)
    Q = sb.R @ sa.R.T  # the body's turn over the step, in the world
    w = 0.5 * ca.vertcat(Q[2, 1] - Q[1, 2], Q[0, 2] - Q[2, 0], Q[1, 0] - Q[0, 1])  # sin θ · its axis
    s2 = ca.dot(w, w)
    arc = 1 + s2 / 6 + 3 * s2**2 / 40  # θ / sin θ to O(θ⁶): the arc rolled, not its chord
    carried_a = arc * ((Q - ca.SX.eye(3)) @ ra)  # the point touching at a, carried to b, less at a
    carried_b = arc * ((ca.SX.eye(3) - Q.T) @ rb)  # the point touching at b, likewise
    return ca.Function("rolling_step", [qa, qb], [sb.p - sa.p + 0.5 * (carried_a + carried_b)])


def named_point_position(tree: Tree, q, name: str) -> ca.SX:
    """World position (m) of a named point, (3,) SX (a rolling point's: its sphere's lowest)."""
    return _named_point_function(tree, name)(*_sx_args(q))


@lru_cache(maxsize=128)
def _named_point_function(tree: Tree, name: str) -> ca.Function:
    q = ca.SX.sym("q", tree.nq)
    s, r = point_offset(tree, forward_kinematics_sx(tree, q)[0], name)
    return ca.Function("point_position", [q], [s.p + r])


def point_position_tree(tree: Tree, q, body: int, local) -> ca.SX:
    """World position (m) of a point fixed in a body, (3,) SX."""
    return _point_position_function(tree, body, tuple(float(x) for x in local))(*_sx_args(q))


@lru_cache(maxsize=128)
def _point_position_function(tree: Tree, body: int, local: tuple) -> ca.Function:
    q = ca.SX.sym("q", tree.nq)
    s = forward_kinematics_sx(tree, q)[0][body]
    return ca.Function("point_position", [q], [s.p + s.R @ _const(np.asarray(local, float))])
