"""The five tools of the field, numeric and public: forward and inverse kinematics, forward and
inverse dynamics, and forward simulation (optimal control is ``Task.solve``)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from spacetime.core.errors import ModelError
from spacetime.dynamics.equations import generalized_force_expr, inverse_dynamics_expr
from spacetime.dynamics.manifold import manifold_of, quaternion_rate
from spacetime.dynamics.tree import forward_kinematics_sx, point_offset, points_function, points_sx
from spacetime.model import Character, Tree
from spacetime.model.tree import coordinate_names


def _tree(robot: Character) -> Tree:
    if not isinstance(robot, Tree):
        raise ModelError(f"{robot.name} is not an articulated character (a kinematic tree)")
    return robot


@lru_cache(maxsize=32)
def _fk_fn(robot: Tree) -> ca.Function:
    q = ca.SX.sym("q", robot.nq)
    states, _ = forward_kinematics_sx(robot, q)
    pts = []
    for b in robot.bodies:
        for name, _ in b.points:
            s, r = point_offset(robot, states, name)
            pts.append(s.p + r)
    pos = ca.horzcat(*[s.p for s in states])
    rot = ca.horzcat(*[ca.vec(s.R) for s in states])
    return ca.Function("fk", [q], [pos, rot, ca.horzcat(*pts) if pts else ca.SX(3, 0)])


def forward_kinematics(robot: Character, q) -> dict:
    """World poses at configuration q (nq,) or at K configurations (K, nq).

    Returns {"body_position": {body: (3,) or (K, 3) m}, "body_rotation": {body: (3, 3) or
    (K, 3, 3)}, "point": {name: (3,) or (K, 3) m}}: the body frames' origins and orientations and
    the named points (contact sites, end effectors)."""
    t = _tree(robot)
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    Q = np.atleast_2d(q)
    if Q.shape[1] != t.nq:
        raise ModelError(f"q has {Q.shape[1]} columns, {t.name} has {t.nq} coordinates")
    fn = _fk_fn(t).map(Q.shape[0])
    pos, rot, pts = (np.asarray(a) for a in fn(Q.T))
    K, nb = Q.shape[0], len(t.bodies)
    pos = pos.reshape(3, nb, K, order="F").transpose(2, 1, 0)
    rot = rot.reshape(9, nb, K, order="F").transpose(2, 1, 0).reshape(K, nb, 3, 3).transpose(0, 1, 3, 2)
    names = [n for b in t.bodies for n, _ in b.points]
    pts = pts.reshape(3, len(names), K, order="F").transpose(2, 1, 0) if names else np.zeros((K, 0, 3))

    def pick(a, i):
        return a[0, i] if single else a[:, i]

    return {
        "body_position": {b.name: pick(pos, i) for i, b in enumerate(t.bodies)},
        "body_rotation": {b.name: pick(rot, i) for i, b in enumerate(t.bodies)},
        "point": {n: pick(pts, i) for i, n in enumerate(names)},
    }


def point_jacobian(robot: Character, q, name: str) -> np.ndarray:
    """The named point's velocity Jacobian J (3, nv) at q: its world velocity is J q̇ (m/s), and a
    world force f on it contributes Jᵀ f to the generalized forces (MuJoCo's mj_jacSite)."""
    t = _tree(robot)
    return np.asarray(points_function(t, (name,))(np.asarray(q, float))[1])


def mass_matrix(robot: Character, q) -> np.ndarray:
    """The joint-space inertia matrix M(q) (nv, nv), kg or kg·m² (MuJoCo's mj_fullM)."""
    t = _tree(robot)
    sq, sv, sa = ca.SX.sym("q", t.nq), ca.SX.sym("v", t.nv), ca.SX.sym("a", t.nv)
    M = ca.jacobian(inverse_dynamics_expr(t, sq, sv, sa), sa)
    return np.asarray(ca.Function("M", [sq], [M])(np.asarray(q, float)))


@dataclass
class IKResult:
    """q (nq,) rad or m; ``reached`` when every target is met within ``tolerance`` (m);
    ``errors`` the distance to each target (m)."""

    q: np.ndarray
    reached: bool
    errors: dict
    tolerance: float

    def __bool__(self) -> bool:
        return self.reached


@lru_cache(maxsize=64)
def _point_residuals(robot: Tree, names: tuple) -> tuple:
    """Symbols q, targets, axes (1 where a target gives the axis, 0 where it is free), q0, and
    the residuals (p(q) − target) · axes of the named points, (3 × points,) SX."""
    q = ca.SX.sym("q", robot.nq)
    targets = ca.SX.sym("targets", 3 * len(names))
    axes = ca.SX.sym("axes", 3 * len(names))
    q0 = ca.SX.sym("q0", robot.nq)
    states, _ = forward_kinematics_sx(robot, q)
    resid = []
    for i, name in enumerate(names):
        s, r = point_offset(robot, states, name)
        resid.append(s.p + r - targets[3 * i : 3 * i + 3])
    return q, targets, axes, q0, ca.vertcat(*resid) * axes


def _ik_functions(robot: Tree, names: tuple) -> tuple:
    """IPOPT on Σ |p(q) − target|² + pull |q − q0|² for these points, and the residual p(q) − target,
    both with the targets, q0 and the pull as parameters: made once per character and point set
    (an initial guess solves IK at every keyframe; building the solver each time cost more than
    solving)."""
    q, targets, axes, q0, r = _point_residuals(robot, names)
    pull = ca.SX.sym("pull")
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-14, "ipopt.max_iter": 500}
    p = ca.vertcat(targets, axes, q0, pull)
    solver = ca.nlpsol("ik", "ipopt", {"x": q, "p": p, "f": ca.sumsqr(r) + pull * ca.sumsqr(q - q0)}, opts)
    return solver, ca.Function("ik_residual", [q, targets, axes], [r])


def inverse_kinematics(robot: Character, targets: dict, q0=None, tolerance: float = 1e-6, fixed=None) -> IKResult:
    """A configuration that puts named points at world positions: ``targets`` {point: (x, y, z)
    m}, an axis given as None left free (as ``task.point`` takes them: ``(0.4, None, 0.0)``).

    Minimizes Σ |p(q) − target|² (plus 1e-6 |q − q0|², which picks the solution nearest q0 when
    there are many), within the joints' limits; coordinates named in ``fixed`` {name: value} are
    held. An unreachable target is reported (``reached`` False, ``errors`` how far), not raised."""
    t = _tree(robot)
    q0 = t.rest if q0 is None else np.asarray(q0, dtype=float)
    goal, given = [], []
    for name, target in targets.items():
        t.point(name)  # an unknown point is named here
        axes = list(target) if np.ndim(target) == 1 else None
        if axes is None or len(axes) != 3 or all(v is None for v in axes):
            raise ModelError(
                f"target of {name!r} must be a world position (x, y, z), None for an axis left free, got {target!r}"
            )
        goal.append([0.0 if v is None else float(v) for v in axes])
        given.append([0.0 if v is None else 1.0 for v in axes])
    goal = np.concatenate(goal) if goal else np.zeros(0)
    given = np.concatenate(given) if given else np.zeros(0)
    lbx = np.full(t.nq, -np.inf)
    ubx = np.full(t.nq, np.inf)
    hinges, iq = [], 0
    for j in t.joints:  # coordinate offsets: a free or ball joint has several coordinates
        if j.limits is not None:
            lbx[iq], ubx[iq] = j.limits
        elif j.type == "hinge":
            hinges.append(iq)
        iq += len(coordinate_names(j))
    for name, v in (fixed or {}).items():
        i = t.coordinate_index(name)
        lbx[i] = ubx[i] = float(v)
    solver, residual = _ik_functions(t, tuple(targets))
    # first near q0 (the small pull picks among many solutions), then polished without the pull
    qs = np.clip(q0, lbx, ubx)
    for pull in (1e-6, 0.0):
        p = np.concatenate([goal, given, q0, [pull]])
        qs = np.asarray(solver(x0=qs, p=p, lbx=lbx, ubx=ubx)["x"]).ravel()
    # an unlimited hinge's angle is taken within π of q0 (the same pose, no spurious turns)
    qs[hinges] = q0[hinges] + (qs[hinges] - q0[hinges] + np.pi) % (2 * np.pi) - np.pi
    qs = t.normalized(qs)  # rotations are read off normalized quaternions anyway
    rv = np.asarray(residual(qs, goal, given)).ravel().reshape(-1, 3)
    errors = {n: float(np.linalg.norm(e)) for n, e in zip(targets, rv)}
    return IKResult(qs, max(errors.values(), default=0.0) <= tolerance, errors, tolerance)


def nearest_pose(robot: Character, targets: dict, q0, tolerance: float = 1e-9) -> IKResult:
    """The configuration nearest q0 (least Σ (q − q0)², within the joints' limits) that puts the
    named points exactly at their targets ({point: (x, y, z) m, None for a free axis}): a
    dragged point moves the pose it belongs to and nothing else (``inverse_kinematics`` instead
    minimizes the distance to the targets, and may change what does not need to)."""
    t = _tree(robot)
    q0 = np.asarray(q0, dtype=float)
    solver, residual, names = _nearest_functions(t, tuple(targets))
    goal = np.concatenate([[0.0 if v is None else float(v) for v in targets[n]] for n in names])
    given = np.concatenate([[0.0 if v is None else 1.0 for v in targets[n]] for n in names])
    lbx, ubx = np.full(t.nq, -np.inf), np.full(t.nq, np.inf)
    iq = 0
    for j in t.joints:
        if j.limits is not None:
            lbx[iq], ubx[iq] = j.limits
        iq += len(coordinate_names(j))
    nquat = len(t.quaternion_slices())
    x0 = np.clip(q0, lbx, ubx)
    r = solver(x0=x0, p=np.concatenate([goal, given, q0]), lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
    qs = t.normalized(np.asarray(r["x"]).ravel()) if nquat else np.asarray(r["x"]).ravel()
    rv = np.asarray(residual(qs, goal, given)).ravel().reshape(-1, 3)
    errors = {n: float(np.linalg.norm(e)) for n, e in zip(names, rv)}
    return IKResult(qs, max(errors.values(), default=0.0) <= tolerance, errors, tolerance)


@lru_cache(maxsize=32)
def _nearest_functions(robot: Tree, names: tuple) -> tuple:
    """IPOPT on min |q − q0|² s.t. p(q) = targets (given axes) and unit quaternions."""
    q, targets, axes, q0, r = _point_residuals(robot, names)
    unit = [ca.sumsqr(q[sl]) - 1 for sl in robot.quaternion_slices()]
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-12, "ipopt.max_iter": 200}
    p = ca.vertcat(targets, axes, q0)
    nlp = {"x": q, "p": p, "f": ca.sumsqr(q - q0), "g": ca.vertcat(r, *unit)}
    return ca.nlpsol("nearest_pose", "ipopt", nlp, opts), ca.Function("residual", [q, targets, axes], [r]), names


def _point_forces_expr(robot: Tree, q, forces: dict | None):
    """Σ Jᵀ f of world forces f (N) applied at named points, as SX (nv,), and their SX symbols."""
    if not forces:
        return ca.SX.zeros(robot.nv, 1), []
    total = ca.SX.zeros(robot.nv, 1)
    syms = []
    for name, (_, J) in zip(forces, points_sx(robot, q, list(forces))):
        f = ca.SX.sym(f"f_{name}", 3)
        syms.append(f)
        total += J.T @ f
    return total, syms


def _stack_forces(forces, K):
    return [np.broadcast_to(np.asarray(v, float), (K, 3)) for v in forces.values()]


def inverse_dynamics(robot: Character, q, qd, qdd, forces: dict | None = None) -> np.ndarray:
    """Generalized forces τ (K, nv) N·m or N that produce q̈ at (q, q̇), K states (or one).

    ``forces`` {point: (3,) or (K, 3) N}: world forces on the character at named points (ground
    reactions); what they supply, Σ Jᵀ f, is not needed from the actuators."""
    q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
    K = q.shape[0]
    fn = _forces_id_function(robot, tuple(forces or ()))
    args = [q.T, qd.T, qdd.T] + [f.T for f in _stack_forces(forces or {}, K)]
    return np.asarray(fn.map(K)(*args)).T.reshape(K, robot.nv)


def actuator_controls(robot: Character, q, qd, tau_act) -> np.ndarray:
    """Controls (K, nu) whose actuators give the actuated forces tau_act (K, nu) at (q, q̇): a
    torque's control is the torque; a muscle's is the rest angle θ̄ = θ + (τ + k_d θ̇) / k_s of its
    spring τ = k_s (θ̄ − θ) − k_d θ̇ (rad)."""
    q, qd = np.atleast_2d(np.asarray(q, float)), np.atleast_2d(np.asarray(qd, float))
    u = np.array(np.atleast_2d(tau_act), dtype=float)
    joint = np.flatnonzero(robot.actuated)
    for k, m in enumerate(robot.muscles):
        if m is not None:
            ks, kd = m
            u[:, k] = q[:, joint[k]] + (u[:, k] + kd * qd[:, joint[k]]) / ks
    return u


def motion_controls(robot: Character, tau, muscle_rest) -> np.ndarray:
    """Controls (K, nu) read off a motion's arrays: the generalized forces tau (K, nv) on the
    actuated degrees of freedom, the muscles' rest angles muscle_rest (K, n_muscles) on theirs."""
    u = np.array(np.asarray(tau, float)[:, np.array(robot.actuated, dtype=bool)], dtype=float)
    cols = [k for k, m in enumerate(robot.muscles) if m is not None]
    if cols:
        u[:, cols] = np.asarray(muscle_rest, float)
    return u


@lru_cache(maxsize=64)
def _forces_id_function(robot: Character, names: tuple) -> ca.Function:
    """τ(q, q̇, q̈, forces at the named points), made once per character and point set (every solve
    asks for it twice: the initial guess's holding forces and the motion's end samples)."""
    sq, sv, sa = ca.SX.sym("q", robot.nq), ca.SX.sym("qd", robot.nv), ca.SX.sym("qdd", robot.nv)
    expr = inverse_dynamics_expr(robot, sq, sv, sa)
    ext, syms = _point_forces_expr(robot, sq, dict.fromkeys(names)) if names else (0, [])
    return ca.Function("id", [sq, sv, sa, *syms], [expr - ext])


@lru_cache(maxsize=64)
def _fd_function(robot: Character, n_forces: int = 0, names=()) -> ca.Function:
    sq, sv = ca.SX.sym("q", robot.nq), ca.SX.sym("qd", robot.nv)
    tau = ca.SX.sym("tau", robot.nu)
    zero = ca.SX.zeros(robot.nv, 1)
    a = ca.SX.sym("a", robot.nv)
    idx = inverse_dynamics_expr(robot, sq, sv, a)
    M = ca.jacobian(idx, a)
    bias = ca.substitute(idx, a, zero)
    ext, syms = _point_forces_expr(robot, sq, dict.fromkeys(names)) if names else (0, [])
    rhs = generalized_force_expr(robot, tau) + ext - bias
    return ca.Function("fd", [sq, sv, tau, *syms], [ca.solve(M, rhs)])


def forward_dynamics(robot: Character, q, qd, tau, forces: dict | None = None) -> np.ndarray:
    """Accelerations q̈ (K, nv) from (q, q̇) and actuator forces τ (K, nu) on the actuated degrees
    of freedom (N·m or N), with optional world forces at named points (see inverse_dynamics)."""
    q, qd, tau = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, tau))
    K = q.shape[0]
    if tau.shape[1] != robot.nu:
        raise ModelError(
            f"tau has {tau.shape[1]} columns; {robot.name} has {robot.nu} actuators ({', '.join(robot.actuated_dofs)})"
        )
    fn = _fd_function(robot, names=tuple(forces or ()))
    args = [q.T, qd.T, tau.T] + [f.T for f in _stack_forces(forces or {}, K)]
    return np.asarray(fn.map(K)(*args)).T.reshape(K, robot.nv)


@dataclass
class Simulation:
    t: np.ndarray  # (K,) s
    q: np.ndarray  # (K, nq)
    qd: np.ndarray  # (K, nv)
    tau: np.ndarray  # (K, nu)


def simulate(robot: Character, q0, qd0, tau, duration: float, dt: float = 1e-3) -> Simulation:
    """Integrate the equations of motion forward (classical Runge–Kutta, step ``dt`` s).

    ``tau``: a function t -> (nu,) actuator forces, or a pair (times (M,), values (M, nu)) that is
    interpolated linearly (a solved motion's ``(motion.t, motion.tau[:, actuated])``)."""
    if callable(tau):
        u_of_t = tau
    else:
        ts, us = (np.asarray(a, dtype=float) for a in tau)

        def u_of_t(t):
            return np.array([np.interp(t, ts, us[:, j]) for j in range(us.shape[1])])

    mf = manifold_of(robot)
    f = _fd_function(robot)
    steps = int(np.ceil(duration / dt - 1e-9))
    h = duration / steps
    nq, nv = robot.nq, robot.nv
    x = ca.SX.sym("x", nq + nv)
    u0, u1, u2 = (ca.SX.sym(n, robot.nu) for n in ("u0", "u1", "u2"))

    def rhs(xx, uu):
        # dq/dt from v: v itself on plain coordinates, ½ q ⊗ (0, ω) on a quaternion
        return ca.vertcat(quaternion_rate(mf, xx[:nq], xx[nq:]), f(xx[:nq], xx[nq:], uu))

    k1 = rhs(x, u0)
    k2 = rhs(x + h / 2 * k1, u1)
    k3 = rhs(x + h / 2 * k2, u1)
    k4 = rhs(x + h * k3, u2)
    step = ca.Function("rk4", [x, u0, u1, u2], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    T = np.arange(steps + 1) * h
    X = np.zeros((steps + 1, nq + nv))
    X[0] = np.concatenate([np.asarray(q0, float), np.asarray(qd0, float)])
    U = np.array([u_of_t(t) for t in T])
    Um = np.array([u_of_t(t + h / 2) for t in T[:-1]])
    for k in range(steps):
        X[k + 1] = np.asarray(step(X[k], U[k], Um[k], U[k + 1])).ravel()
        if mf.quats:  # back onto the unit sphere after each step
            X[k + 1, :nq] = robot.normalized(X[k + 1, :nq])
    return Simulation(T, X[:, :nq], X[:, nq:], U)


def place_on_ground(robot: Character, q, points, ground: float = 0.0, tolerance: float = 1e-9) -> np.ndarray:
    """The pose q (nq,) with its root lowered or raised and tilted so that the named points touch
    the ground z = ``ground`` (m): only the root's height and tilt change — its vertical slide or
    the height of a free root, and its hinges about horizontal axes or a free root's roll and
    pitch — never its horizontal place, its heading or any other joint. Least squares: with fewer
    points than those coordinates the smallest change does it; a pose no such change can put on
    the ground (a foot held above the other by its joints) is refused, saying how far off it is."""
    from scipy.optimize import least_squares

    from spacetime.core import quaternion

    t = _tree(robot)
    q = np.asarray(q, dtype=float).copy()
    names = list(points)
    if not names:
        raise ModelError("name the points to put on the ground")
    for n in names:
        t.point(n)
    root = t.bodies[0]
    iq, cols, free = 0, [], None
    for j in root.joints:
        axis = np.asarray(j.axis, float) / max(np.linalg.norm(j.axis), 1e-300)
        if j.type == "slide" and abs(axis[2]) > 1e-9:
            cols.append(("slide", iq, axis[2]))
        elif j.type == "hinge" and abs(axis[2]) < 1 - 1e-9:
            cols.append(("hinge", iq, 0.0))
        elif j.type == "free":
            free = iq
        iq += len(coordinate_names(j))
    n_free = 3 if free is not None else 0
    if not cols and not n_free:
        raise ModelError(f"{t.name}'s root has no vertical slide, tilting hinge or free joint to place it with")

    def pose(x):
        out = q.copy()
        for (kind, i, az), dx in zip(cols, x):
            out[i] += dx / az if kind == "slide" else dx
        if n_free:
            dz, rx, ry = x[len(cols) :]
            out[free + 2] += dz
            tilt = quaternion.exp(np.array([rx, ry, 0.0]))  # about world axes: premultiplied
            out[free + 3 : free + 7] = quaternion.multiply(tilt, out[free + 3 : free + 7])
        return out

    def heights(x):
        fk = forward_kinematics(t, pose(x))["point"]
        return np.array([fk[n][2] - ground for n in names])

    def residual(x):
        return np.concatenate([heights(x), 1e-6 * x])

    sol = least_squares(residual, np.zeros(len(cols) + n_free), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    off = np.abs(heights(sol.x))
    if off.max() > tolerance:
        worst = names[int(np.argmax(off))]
        raise ModelError(
            f"no height and tilt of the root puts {', '.join(names)} on the ground z = {ground:g} m: "
            f"{worst!r} stays {off.max():.3g} m off; change the pose's joints"
        )
    return t.normalized(pose(sol.x))


def tangent_derivatives(robot: Character, t, q) -> tuple[np.ndarray, np.ndarray]:
    """q̇ and q̈ (F, nv) of poses q (F, nq) at times t (F,) by central differences on the
    configuration space (one-sided at the ends): a clip's velocities and accelerations."""
    m = manifold_of(_tree(robot))
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    h = np.diff(t)
    d = np.stack([m.difference_np(q[k + 1], q[k]) / h[k] for k in range(len(h))])  # (F−1, nv) at the midpoints
    qd = np.empty((len(t), d.shape[1]))
    qd[1:-1] = 0.5 * (d[1:] + d[:-1])
    qd[0], qd[-1] = d[0], d[-1]
    qdd = np.zeros_like(qd)
    if len(h) > 1:
        qdd[1:-1] = (d[1:] - d[:-1]) / (0.5 * (h[1:] + h[:-1]))[:, None]
        qdd[0], qdd[-1] = qdd[1], qdd[-2]
    return qd, qdd


def ground_forces(robot: Character, q, qd, qdd, active, friction: float = 1.0, edges: int = 16):
    """The ground forces that best supply a motion's root: at each sample, the active points'
    forces (non-negative combinations of ``edges`` rays on each point's friction cone, an
    inscribed pyramid) that leave the least root residual of the inverse dynamics (scipy's NNLS).
    Returns ({point: (K, 3) N}, the residual root rows (K, 6): force N, then torque N·m)."""
    from scipy.optimize import nnls

    tree = _tree(robot)
    if not tree.joints or tree.joints[0].type != "free":
        raise ModelError(f"{tree.name} has no free root: there is no root force to measure")
    tau = inverse_dynamics(robot, q, qd, qdd)[:, :6]
    ang = 2 * np.pi * np.arange(edges) / edges
    rays = np.stack([friction * np.cos(ang), friction * np.sin(ang), np.ones(edges)], axis=0)
    rays /= np.linalg.norm(rays, axis=0)
    K = len(q)
    names = sorted({n for pts in active for n in pts})
    forces = {n: np.zeros((K, 3)) for n in names}
    out = np.zeros((K, 6))
    for k in range(K):
        pts = list(dict.fromkeys(active[k]))
        if not pts:
            out[k] = tau[k]
            continue
        out_k = points_function(tree, tuple(pts))(np.asarray(q[k], float))  # (position, J) of each point
        A = np.hstack([np.asarray(out_k[2 * i + 1])[:, :6].T @ rays for i in range(len(pts))])
        c, _ = nnls(A, tau[k], maxiter=50 * A.shape[1])
        out[k] = tau[k] - A @ c
        for i, n in enumerate(pts):
            forces[n][k] = rays @ c[i * edges : (i + 1) * edges]
    return forces, out


def root_residual(robot: Character, t, q, active, friction: float = 1.0, qd=None, qdd=None, edges: int = 16) -> dict:
    """The force (N) and torque (N·m) on a free root that a motion needs beyond what its points on
    the floor can give (``ground_forces``' residual). A physical motion needs none; a motion
    capture clip needs a "hand of God". ``active`` lists each frame's points on the floor; q̇ and q̈
    default to central differences of q. Returns peaks and RMS over the frames, and when the peak
    force is needed."""
    if qd is None or qdd is None:
        qd, qdd = tangent_derivatives(robot, t, q)
    _, out = ground_forces(robot, q, qd, qdd, active, friction, edges)
    tree = _tree(robot)
    f = np.linalg.norm(out[:, :3], axis=1)
    m = np.linalg.norm(out[:, 3:], axis=1)
    k = int(np.argmax(f))
    weight = tree.total_mass * float(np.linalg.norm(tree.gravity))
    return {
        "force_peak": float(f.max()),
        "force_rms": float(np.sqrt(np.mean(f**2))),
        "torque_peak": float(m.max()),
        "torque_rms": float(np.sqrt(np.mean(m**2))),
        "force_peak_time": float(t[k]),
        "body_weight": weight,
    }
