"""How each constraint of ``spacetime.task`` enters the NLP, keyed by its class: one function per
kind that adds its blocks (``@constraint(Kind)``). Contacts, periodicity and free timing shape the
whole chain and have files of their own."""

from __future__ import annotations

import casadi as ca
import numpy as np

from spacetime.core.errors import TaskError
from spacetime.dynamics import forward_kinematics
from spacetime.dynamics import quaternion as quat_sx
from spacetime.dynamics.tree import forward_kinematics_sx, named_point_position, points_sx
from spacetime.model import Tree
from spacetime.model.tree import coordinate_names, dof_names
from spacetime.nlp.stage_nlp import Block
from spacetime.task.constraints import Bound, ForceLimit, Level, PointConstraint, PointVelocity, PoseConstraint

CONSTRAINTS: dict = {}  # constraint class → fn(problem, constraint, symbols) adding its blocks


def constraint(cls):
    """Register the block builder of a constraint class."""

    def register(fn):
        CONSTRAINTS[cls] = fn
        return fn

    return register


def _at(problem, c, s):
    """(k, u, its block's parameters, (q, q̇, parameter symbol)) of a constraint at one time."""
    k, u = problem.tr.where(c.time, c.field + ".at")
    par = problem.sample_params[:, [k]] if u == 0.0 else np.array([[u]])
    return k, par, s.at(u)


@constraint(PoseConstraint)
def _pose(problem, c: PoseConstraint, s) -> None:
    """Prescribed coordinates and velocities at one time."""
    k, par, (qq, qqd, psym) = _at(problem, c, s)
    rows, target = pose_rows(problem, c, qq)
    rows += [qqd[j] for j in sorted(c.velocity)]
    target += [c.velocity[j] for j in sorted(c.velocity)]
    if rows:
        fn = s.function("pose", ca.vertcat(*rows), psym)
        problem.nlp.add(Block(f"pose@{c.time:g}", fn, [k], par, np.array(target), np.array(target)))


def pose_rows(problem, c: PoseConstraint, qq) -> tuple[list, list]:
    """Rows and targets of a prescribed pose: each plain coordinate, and three equations per
    quaternion (all four of its entries must be given)."""
    rows, target = [], []
    in_quat = {iq + k: iq for iq, _ in problem.manifold.quats for k in range(4)}
    done = set()
    for j in sorted(c.coords):
        if j not in in_quat:
            rows.append(qq[j])
            target.append(c.coords[j])
            continue
        iq = in_quat[j]
        if iq in done:
            continue
        if not all(iq + k in c.coords for k in range(4)):
            names = ", ".join(problem.character.coord_names[iq : iq + 4])
            raise TaskError(f"a pose gives part of a quaternion; give all of {names} or none", c.field + ".pose")
        done.add(iq)
        e = quat_sx.error(qq[iq : iq + 4], [c.coords[iq + k] for k in range(4)])
        rows += [e[0], e[1], e[2]]
        target += [0.0, 0.0, 0.0]
    return rows, target


@constraint(PointConstraint)
def _point(problem, c: PointConstraint, s) -> None:
    """A named point at a world position (or above a height) at one time."""
    k, par, (qq, _, psym) = _at(problem, c, s)
    axes = [a for a in range(3) if c.position[a] is not None]
    pos = named_point_position(problem.character, qq, c.point)
    target = np.array([c.position[a] for a in axes])
    upper = np.full_like(target, np.inf) if c.above else target
    fn = s.function("point", ca.vertcat(*[pos[a] for a in axes]), psym)
    problem.nlp.add(Block(f"point@{c.time:g}", fn, [k], par, target, upper))


@constraint(PointVelocity)
def _point_velocity(problem, c: PointVelocity, s) -> None:
    """Bounds on a named point's world velocity at one time."""
    k, par, (qq, qqd, psym) = _at(problem, c, s)
    ((_, J),) = points_sx(problem.character, qq, [c.point])
    vel = J @ qqd
    axes = [a for a in range(3) if c.lower[a] is not None or c.upper[a] is not None]
    lo = np.array([-np.inf if c.lower[a] is None else c.lower[a] for a in axes])
    hi = np.array([np.inf if c.upper[a] is None else c.upper[a] for a in axes])
    fn = s.function("point_velocity", ca.vertcat(*[vel[a] for a in axes]), psym)
    problem.nlp.add(Block(f"point_velocity@{c.time:g}", fn, [k], par, lo, hi))


@constraint(Bound)
def _bound(problem, b: Bound, s) -> None:
    """lower ≤ value ≤ upper at every sample: a coordinate, a ball joint's angle, a muscle's torque
    (rows), or a plain actuator's force (the variable's own bounds)."""
    ch, nlp, K, sp = problem.character, problem.nlp, problem.K, problem.sample_params
    allk = np.arange(K)
    if b.kind == "coordinate":
        nlp.add(
            Block(f"bound:{ch.coord_names[b.index]}", s.function("bound", s.q[b.index]), allk, sp, b.lower, b.upper)
        )
    elif b.kind == "rotation":  # a ball joint's angle, through its quaternion's w (either sign)
        w2 = s.q[b.index] ** 2 / ca.sumsqr(s.q[b.index : b.index + 4])
        name = ch.coord_names[b.index].rsplit("_", 1)[0]
        nlp.add(Block(f"bound:{name}", s.function("bound", w2), allk, sp, b.lower, b.upper))
    elif b.kind == "servo":  # what a servo can give depends on the state: τ + a q + b q̇ in range
        iq, iv, a, c = b.servo
        expr = s.tau[b.index] + a * s.q[iq] + c * s.qd[iv]
        fn = s.function("bound", expr)
        nlp.add(Block(f"bound_servo:{ch.actuated_dofs[b.index]}", fn, allk, sp, b.lower, b.upper))
    elif ch.muscles[b.index] is not None:  # a muscle's torque depends on the state
        fn = s.function("bound", s.tau[b.index])
        nlp.add(Block(f"bound_force:{ch.actuated_dofs[b.index]}", fn, allk, sp, b.lower, b.upper))
    else:
        col = problem.tau_slice.start + b.index
        nlp.lbx[col, :K] = np.maximum(nlp.lbx[col, :K], b.lower)
        nlp.ubx[col, :K] = np.minimum(nlp.ubx[col, :K], b.upper)


@constraint(Level)
def _level(problem, lv: Level, s) -> None:
    """A body's orientation near its reference one at every sample: the pitch (planar) or the
    tilt of its vertical axis (3D)."""
    ch, K = problem.character, problem.K
    ref = forward_kinematics(ch, np.asarray(ch.rest if lv.pose is None else lv.pose, float))
    R0 = ref["body_rotation"][ch.bodies[lv.body].name]
    Rrel = forward_kinematics_sx(ch, s.q)[0][lv.body].R @ ca.DM(R0).T
    name = f"level:{ch.bodies[lv.body].name}"
    if ch.planar:  # the pitch from the reference, about y
        fn = s.function("level", ca.atan2(Rrel[0, 2], Rrel[0, 0]))
        problem.nlp.add(Block(name, fn, np.arange(K), problem.sample_params, -lv.tolerance, lv.tolerance))
    else:  # the tilt of the body's vertical axis
        fn = s.function("level", Rrel[2, 2])
        problem.nlp.add(Block(name, fn, np.arange(K), problem.sample_params, np.cos(lv.tolerance), np.inf))


@constraint(ForceLimit)
def _force_limit(problem, fl: ForceLimit, s) -> None:
    """|τ| ≤ maximum at every sample."""
    fn = s.function("force_limit", ca.sumsqr(s.tau))
    problem.nlp.add(Block("force_limit", fn, np.arange(problem.K), problem.sample_params, -np.inf, fl.maximum**2))


def model_limits(ch) -> list[Bound]:
    """The character's joint ranges and torque limits as bounds of the task."""
    if not isinstance(ch, Tree):
        return []
    out = []
    act = list(ch.actuated_dofs)
    iq = 0
    for j in ch.joints:
        if j.limits is not None and j.type == "ball":  # rotation angle θ ≤ max: w² ≥ cos²(max/2)
            w_min = np.cos(min(j.limits[1], np.pi) / 2) ** 2
            out.append(Bound("rotation", iq, w_min, np.inf, f"joint {j.name} range"))
        elif j.limits is not None:  # hinge and slide joints: one coordinate
            out.append(Bound("coordinate", iq, j.limits[0], j.limits[1], f"joint {j.name} range"))
        if j.torque_limit is not None:
            for d in dof_names(j):
                if d in act:
                    lim = j.torque_limit
                    out.append(Bound("force", act.index(d), -lim, lim, f"joint {j.name} torque limit"))
        if j.force_range is not None and j.name in act:  # a file's actuators: gear × ctrlrange …
            lo, hi = j.force_range
            out.append(Bound("force", act.index(j.name), lo, hi, f"joint {j.name} actuator range"))
        if j.servo is not None and j.name in act:  # … or a servo's reach: lo ≤ τ + a q + b q̇ ≤ hi
            a, c, lo, hi = j.servo
            iv = ch.dof_names.index(j.name)
            out.append(Bound("servo", act.index(j.name), lo, hi, f"joint {j.name} servo range", (iq, iv, a, c)))
        iq += len(coordinate_names(j))
    return out
