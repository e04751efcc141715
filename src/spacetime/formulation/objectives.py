"""How each objective term of ``spacetime.task.objectives`` enters the NLP, keyed by the term's
class: an integrand L(q, q̇, q̈, τ) that the representation's quadrature sums, or blocks of
events (the duration, touchdowns, force rates) added to the problem directly.

A new term: its dataclass in ``task/objectives.py`` and one function here, decorated with
``@integrand(Term)`` or ``@events(Term)``. The derivative test of every registered term runs by
itself (``tests/test_terms.py``).
"""

from __future__ import annotations

import re

import casadi as ca
import numpy as np

from spacetime.core.errors import TaskError
from spacetime.dynamics.tree import forward_kinematics_sx, points_sx
from spacetime.model.tree import coordinate_names
from spacetime.nlp.stage_nlp import Block
from spacetime.task.objectives import (
    Acceleration,
    BodyAcceleration,
    ContactTime,
    Duration,
    Effort,
    ForceRate,
    TouchdownSpeed,
    Track,
)

INTEGRANDS: dict = {}  # term class → fn(term, q, qd, qdd, tau, character) -> SX scalar
EVENTS: dict = {}  # term class → fn(problem, objective, z, zn, p2) adding objective blocks


def integrand(cls):
    """Register the integrand of an integral term."""

    def register(fn):
        INTEGRANDS[cls] = fn
        return fn

    return register


def events(cls):
    """Register the block builder of an event term."""

    def register(fn):
        EVENTS[cls] = fn
        return fn

    return register


def function_name(name: str) -> str:
    """A CasADi function name for a user's term name (letters, digits, single underscores)."""
    out = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", name)).strip("_")
    return "term_" + out if not out[:1].isalpha() else out


# ------------------------------------------------------------------ integrals
@integrand(Effort)
def _effort(term: Effort, q, qd, qdd, tau, character):
    if term.dofs is None:
        return ca.sumsqr(tau)
    act = list(character.actuated_dofs)
    return ca.sumsqr(ca.vertcat(*[tau[act.index(d)] for d in term.dofs]))


@integrand(Acceleration)
def _acceleration(term: Acceleration, q, qd, qdd, tau, character):
    return ca.sumsqr(qdd)


@integrand(BodyAcceleration)
def _body_acceleration(term: BodyAcceleration, q, qd, qdd, tau, character):
    bi = character.body_index(term.body)
    s = forward_kinematics_sx(character, q, qd, qdd)[0][bi]
    r = s.R @ ca.DM(character.bodies[bi].com)
    a_com = s.a + ca.cross(s.dw, r) + ca.cross(s.w, ca.cross(s.w, r))
    return ca.sumsqr(a_com) + ca.sumsqr(s.dw)


# ------------------------------------------------------------------ events
_NONE = ca.SX.sym("none", 0)


def _needs_timing(problem, kind: str, call: str) -> None:
    if problem.task.timing is None:
        raise TaskError(
            f"the objective {kind!r} is a constant when the timing is fixed; call task.{call}(...) first", "minimize"
        )


@events(Duration)
def _duration(problem, o, z, zn, p2) -> None:
    _needs_timing(problem, "duration", "free_duration")
    fn = ca.Function(function_name(o.name), [z, zn, _NONE], [o.weight * z[problem.time_index]])
    problem.nlp.add(Block(o.name, fn, [problem.K - 1], np.zeros((0, 1)), objective=True))


@events(ContactTime)
def _contact_time(problem, o, z, zn, p2) -> None:
    _needs_timing(problem, "contact_time", "free_phases")
    for ph in problem.task.contacts:
        ks = [k for k in problem.tr.samples_in(ph.start, ph.end) if 0 <= k < problem.K][:-1]
        if ks:
            fn = ca.Function(function_name(o.name), [z, zn, _NONE], [o.weight * problem.tr.steps_of(z)[1]])
            problem.nlp.add(Block(o.name, fn, ks, np.zeros((0, len(ks))), objective=True))


@events(ForceRate)
def _force_rate(problem, o, z, zn, p2) -> None:
    if not problem.contact_points:
        raise TaskError("the objective 'force_rate' needs contact phases", "minimize")
    K = problem.K
    d = zn[problem.lam_slice] - z[problem.lam_slice]
    fn = ca.Function(function_name(o.name), [z, zn, _NONE], [o.weight * ca.sumsqr(d) / problem.tr.steps_of(z)[1]])
    problem.nlp.add(Block(o.name, fn, np.arange(K - 1), np.zeros((0, K - 1)), objective=True))


@events(TouchdownSpeed)
def _touchdown_speed(problem, o, z, zn, p2) -> None:
    task, K = problem.task, problem.K
    q, qd, _ = problem.tr.kinematics(z, p2)
    where = []  # (sample, point names)
    for ph in task.contacts:
        k0 = problem.tr.samples_in(ph.start, ph.end)[0]
        if 0 < k0 < K:
            where.append((k0 - 1, list(ph.points)))
    per = task.periodic_map
    if per is not None and per.impact is not None:
        where.append((K - 1, [per.impact]))
    if not where:
        raise TaskError("the objective 'touchdown_speed' needs a contact phase after t = 0 or an impact", "minimize")
    for k, names in where:
        speed = sum(ca.sumsqr(J @ qd) for _, J in points_sx(problem.character, q, names))
        fn = ca.Function(function_name(o.name), [z, zn, p2], [o.weight * speed])
        problem.nlp.add(Block(o.name, fn, [k], problem.sample_params[:, [k]], objective=True))


@events(Track)
def _track(problem, o, z, zn, p2) -> None:
    """Σ_k w_k (angles · Σ joint errors² + markers · Σ_m w_m |p_m − p̂_m|² + velocities · |q̇ −
    q̂̇|²) over the samples, the clip read at each sample's time (``Reference.q_at``, ``qd_at``,
    ``targets_at``): per-sample parameters."""
    term, ch, tr, K = o.term, problem.character, problem.tr, problem.K
    ref = term.reference
    if problem.task.timing is not None:
        raise TaskError("the objective 'track' follows the clip's own times; it takes no free timing", "minimize")
    weights = tr.sample_weights()
    if weights is None:  # interval by interval representations: the trapezoidal rule on the samples
        weights = np.full(K, tr.h)
        weights[0] = weights[-1] = tr.h / 2
    M = len(ref.markers)
    pq = ca.SX.sym("q_hat", problem.nq)
    pv = ca.SX.sym("qd_hat", problem.nv)
    pm = ca.SX.sym("p_hat", 3 * M)
    pw = ca.SX.sym("w", 1)
    q, qd, _ = tr.kinematics(z, p2)
    err = 0
    iq = 0
    for j in ch.joints:
        n = len(coordinate_names(j))
        if j.type in ("hinge", "slide"):
            err += (q[iq] - pq[iq]) ** 2
        elif j.type == "ball":
            err += 4 * (1 - ca.dot(q[iq : iq + 4], pq[iq : iq + 4]) ** 2)
        elif j.type == "free":  # its orientation; its position is the markers'
            err += 4 * (1 - ca.dot(q[iq + 3 : iq + 7], pq[iq + 3 : iq + 7]) ** 2)
        iq += n
    states, _ = forward_kinematics_sx(ch, q)
    bodies = [b.name for b in ch.bodies]
    dist = 0
    for m in range(M):
        s = states[bodies.index(ref.bodies[m])]
        p = s.p + s.R @ ca.DM(ref.offsets[m])
        dist += float(ref.weights[m]) * ca.sumsqr(p - pm[3 * m : 3 * m + 3])
    speed = ca.sumsqr(qd - pv) if term.velocities > 0 else 0
    expr = pw * (term.angles * err + term.markers * dist + term.velocities * speed)
    par = ca.vertcat(p2, pw, pq, pv, pm)
    fn = ca.Function(function_name(o.name), [z, zn, par], [o.weight * expr])
    times = tr.times
    quats = ch.quaternion_slices()
    qd_hat = ref.qd_at(times) if term.velocities > 0 else np.zeros((K, problem.nv))
    P = np.vstack(
        [
            problem.sample_params,
            weights[None, :],
            ref.q_at(times, quats).T,
            qd_hat.T,
            ref.targets_at(times).reshape(K, -1).T,
        ]
    )
    problem.nlp.add(Block(o.name, fn, np.arange(K), P, objective=True))
