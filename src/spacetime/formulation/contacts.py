"""Contact phases: stuck points (or sliding ones, under Coulomb's kinetic friction), unilateral
bounded forces in the friction cone, zero force and no penetration outside; a point arrives on the ground and leaves it at rest (or arrives with a
plastic impact: formulation/impacts.py). Points that pin one rigid body more than once get only the independent
rows (heel and toe on a planar sole: both heights, one horizontal position), so the constraint
Jacobian keeps full rank."""

from __future__ import annotations

import casadi as ca
import numpy as np

from spacetime.core.errors import TaskError
from spacetime.dynamics import forward_kinematics
from spacetime.dynamics.manifold import quaternion_rate
from spacetime.dynamics.tree import points_sx, rolling_step
from spacetime.nlp.stage_nlp import Block


def add_contacts(problem, s) -> None:
    """Every contact phase's blocks and force bounds; sets ``problem.in_contact`` (C, K)."""
    task, K = problem.task, problem.K
    idx = {n: i for i, n in enumerate(problem.contact_points)}
    in_contact = np.zeros((len(idx), K), dtype=bool)
    lo = np.full((3 * len(idx), K), 0.0)
    hi = np.full((3 * len(idx), K), 0.0)
    ground_min = {n: np.inf for n in idx}
    # the points at the next sample (same sample parameters); for FATROP written through the
    # chain link with this stage's variables, so that sticking rows involve one stage each
    z_next = problem.tr.next_stage_local(s.z) if problem.stage_local else None
    ptn = problem.pts_fn(z_next if z_next is not None else s.zn, s.p2)
    posed = _posed_samples(problem)
    struck = np.zeros_like(in_contact)  # where points arrive with an impact (their force free at once)
    for ph in task.contacts:
        ks = [k for k in problem.tr.samples_in(ph.start, ph.end) if 0 <= k < K]
        if not ks:
            continue
        _check_posed(problem, ph, [posed[k] for k in ks if k in posed])
        if problem.tr.velocity_unknowns:
            _held(problem, s, ph, [idx[n] for n in ph.points], ks, posed)
        else:
            _stick(problem, s, ph, [idx[n] for n in ph.points], ks, posed, ptn, z_next)
            _rest_at_edges(problem, s, ph, ks)
        for n in ph.points:
            i = idx[n]
            in_contact[i, ks] = True
            struck[i, ks[0]] |= ph.impact
            ground_min[n] = min(ground_min[n], ph.ground)
            _force_bounds(lo, hi, i, ks, ph, problem.character.planar)
            if ph.slip:
                _slide(problem, s, n, i, ks, ph.friction)
            else:
                _friction_cone(problem, s, n, i, ks, ph.friction)
    _zero_at_edges(in_contact, hi, struck)
    problem.nlp.lbx[problem.lam_slice, :K] = lo
    problem.nlp.ubx[problem.lam_slice, :K] = hi
    for n, i in idx.items():  # above the ground whenever not in contact
        free = np.flatnonzero(~in_contact[i])
        if free.size:
            fn = s.function("above", s.pts[i][2])
            problem.nlp.add(Block(f"above_ground:{n}", fn, free, problem.sample_params[:, free], ground_min[n], np.inf))
    problem.in_contact = in_contact


def _posed_samples(problem) -> dict:
    """{sample: pose} where a pose prescribes every coordinate: there the points' heights follow
    from it, and checking them instead of adding rows keeps the Jacobian's rank (with the rows,
    the humanoid's jump has 12 dependent rows at its two posed samples)."""
    posed = {}
    for c in problem.task.poses:
        k, u = problem.tr.where(c.time, c.field + ".at")
        if u == 0.0 and len(c.coords) == problem.nq:
            posed[k] = c
    return posed


def _check_posed(problem, ph, poses) -> None:
    """Each full pose in the phase puts its points on the ground, and all of them at the same
    places (the points do not slide during a phase)."""
    where = {}
    for c in sorted(poses, key=lambda c: c.time):
        qk = np.array([c.coords[j] for j in range(problem.nq)])
        fk = forward_kinematics(problem.character, qk)["point"]
        for n in ph.points:
            if n in where and not ph.slip and np.abs(fk[n][:2] - where[n][1]).max() > 1e-6:
                raise TaskError(
                    f"the poses at t = {where[n][0]:g} s and t = {c.time:g} s put the contact point {n!r} at "
                    f"x, y = {np.round(where[n][1], 6).tolist()} and {np.round(fk[n][:2], 6).tolist()} m, but it "
                    f"stays on the ground between them ({ph.field}); correct a pose, or end the phase between them",
                    c.field + ".pose",
                )
            where.setdefault(n, (c.time, fk[n][:2]))
            zk = fk[n][2]
            if abs(zk - ph.ground) > 1e-6:
                raise TaskError(
                    f"the pose at t = {c.time:g} s puts the contact point {n!r} at z = {zk:.6g} m, but it "
                    f"is on the ground z = {ph.ground:g} m then ({ph.field}); correct the pose or the phase",
                    c.field + ".pose",
                )


def _holding_rows(ch, ph) -> tuple[list[str], list[tuple[str, int]]]:
    """``pinning_rows`` of a phase's points; a sliding phase holds only their heights."""
    heights, horizontal = pinning_rows(ch, ph.points)
    return heights, [] if ph.slip else horizontal


def _stick(problem, s, ph, cols, ks, posed, ptn, z_next) -> None:
    """The phase's points on the ground (their heights, at the samples not fixed by a pose) and
    not sliding from one sample to the next (a point fixed in its body stays put; a sphere's
    lowest point rolls: the material point touching the ground does not move, ``rolling_step``)
    — but into a sample whose pose fixes them where an
    earlier posed sample of the phase had them (that step's rows would be implied: exactly
    dependent rows, measured on a stand-dip-stand of luxo; the poses are checked to agree)."""
    heights, horizontal = _holding_rows(problem.character, ph)
    col = dict(zip(ph.points, cols))
    sp, nlp, names = problem.sample_params, problem.nlp, "+".join(ph.points)
    kz = [k for k in ks if k not in posed]
    if kz:
        fz = s.function("contact", ca.vertcat(*[s.pts[col[n]][2] for n in heights]))
        nlp.add(Block(f"contact_height:{names}", fz, kz, sp[:, kz], ph.ground, ph.ground))
    first = min((k for k in ks if k in posed), default=None)
    kk = [k for k in ks[:-1] if not (k + 1 in posed and first is not None and k + 1 > first)]
    if kk and horizontal:
        ch = problem.character
        q_next = None
        slide = []
        for n, a in horizontal:
            if getattr(ch, "radius", lambda _: 0.0)(n):  # a sphere's lowest point: it rolls, no slip
                if q_next is None:
                    q_next = problem.tr.kinematics(z_next if z_next is not None else s.zn, s.p2)[0]
                slide.append(rolling_step(ch, s.q, q_next, n)[a])
            else:  # a point fixed in its body stays where it is
                slide.append(ptn[a, col[n]] - s.pts[col[n]][a])
        nlp.add(Block(f"contact_stick:{names}", s.function("stick", ca.vertcat(*slide)), kk, sp[:, kk], 0.0, 0.0))


def _held(problem, s, ph, cols, ks, posed) -> None:
    """Where velocities and accelerations are unknowns at every sample (Hermite–Simpson, whose
    samples alternate knots and midpoints): the phase's points do not accelerate at any of its
    samples (J q̈ + J̇ q̇ = 0), and are on the ground and at rest at one sample — one whose pose
    prescribes every coordinate and velocity, else the phase's first. The collocation's links then
    hold them still over every step (exactly for points whose position is linear in q, to the
    links' O(h⁴) otherwise). Positions and velocities at every knot instead were measured to make
    the Jacobian near-singular (luxo-jump: two singular values of 1e-8 a step of the stance).
    A phase that begins with an impact is at rest at its first sample, the impact's knot, always;
    a later sample at rest (every velocity prescribed) replaces the acceleration rows at its
    sample."""
    if ks[0] % 2 or ks[-1] % 2:
        raise TaskError(
            f"the contact phase {ph.start:g}–{ph.end:g} s begins or ends at a midpoint of the Hermite–Simpson grid; "
            "its first and last samples must be knots: choose a number of steps with a knot at both times",
            ph.field,
        )
    heights, horizontal = _holding_rows(problem.character, ph)
    rows = [(n, 2) for n in heights] + list(horizontal)
    col = dict(zip(ph.points, cols))
    sp, nlp, names = problem.sample_params, problem.nlp, "+".join(ph.points)
    # samples where the task prescribes every velocity (a pose at rest, or velocity = 0 alone)
    full = [
        (k, c)
        for c in problem.task.poses
        if len(c.velocity) == problem.nv
        for k in [int(round(c.time / problem.tr.dt))]
        if abs(problem.tr.times[k] - c.time) < 1e-9
    ]
    still = {k for k, _ in full}
    rest = {k for k, c in full if not any(c.velocity.values())}  # … and every one of them zero
    pts = dict(zip(ph.points, points_sx(problem.character, s.q, ph.points)))
    vel_rows = [(pts[n][1] @ s.qd)[a] for n, a in rows]
    vel = ca.vertcat(*vel_rows)
    resting = sorted(still & set(ks))
    # the anchor: the first sample at rest (the phase's first when none is, or when the points
    # are struck there); a later sample at rest stands for the hold at its sample — both would
    # fix the points' velocity there, the rows nearly dependent (measured: on the humanoid's
    # landing, with the anchor left at the end pose, the feet still moved 0.36 m/s just after the
    # impact; Go2 standing on four feet from rest to velocity = 0 alone, IPOPT's dual
    # infeasibility stalled at 1e-2 for 600 iterations)
    anchor = ks[0] if ph.impact or not resting else resting[0]
    held = [k for k in ks if k not in set(resting) - {anchor}]
    # a later sample whose pose prescribes every coordinate fixes the points' positions there,
    # which the hold from the anchor implies (exactly where the points move linearly with q:
    # luxo's sole): the sample before it holds the points' forces steady into it instead of their
    # accelerations (on the G1's squat, both feet held from one posed stand to another, the
    # rows left the multipliers of the two poses at 6e4 and IPOPT's dual infeasibility at 0.6
    # for 200 iterations, 2 s each, on 40 steps; 13 iterations without. Dropping those rows
    # alone left that sample's forces free: luxo-hard-landing's last interval replayed 7.8 % off)
    tail = [k for k in held if k + 1 in posed and k + 1 > anchor]
    held = [k for k in held if k not in set(tail)]
    keep = _independent_at_rest(problem, ph, rows, posed[anchor]) if anchor in rest and anchor in posed else None
    if keep is not None:  # the anchor's own rows, the dependent ones left out
        held = [k for k in held if k != anchor]
        sub = ca.vertcat(*[vel_rows[i] for i in keep])
        fn = s.function("still_anchor", ca.jtimes(sub, s.z, _flow(problem, s)))
        nlp.add(Block(f"contact_acceleration:{names}", fn, [anchor], sp[:, [anchor]], 0.0, 0.0))
    if tail:
        axes = [a for a in ((0, 2) if problem.character.planar else (0, 1, 2)) if a == 2 or ph.friction > 0.0]
        lam_next = s.zn[problem.lam_slice]
        steady = ca.vertcat(*[s.lam[3 * i + a] - lam_next[3 * i + a] for i in cols for a in axes])
        nlp.add(Block(f"contact_steady:{names}", s.function("steady", steady), tail, sp[:, tail], 0.0, 0.0))
    if not set(posed) & set(ks):  # on the ground at the anchor (a prescribed pose in the phase says so itself)
        fz = s.function("contact", ca.vertcat(*[s.pts[col[n]][2] for n in heights]))
        nlp.add(Block(f"contact_height:{names}", fz, [anchor], sp[:, [anchor]], ph.ground, ph.ground))
    if anchor not in still:  # at rest there: prescribed velocities say so themselves
        nlp.add(Block(f"contact_velocity:{names}", s.function("held", vel), [anchor], sp[:, [anchor]], 0.0, 0.0))
    acc = ca.jtimes(vel, s.z, _flow(problem, s))
    nlp.add(Block(f"contact_acceleration:{names}", s.function("still", acc), held, sp[:, held], 0.0, 0.0))


def _flow(problem, s):
    """d/dt of the stage's (q, q̇, …): on a quaternion dq/dt = ½ q ⊗ (0, ω)."""
    rate = quaternion_rate(problem.manifold, s.q, s.qd)
    return ca.vertcat(rate, s.qdd, ca.SX.zeros(problem.nz - problem.nq - problem.nv))


def _independent_at_rest(problem, ph, rows, pose) -> list[int] | None:
    """The rows (point, axis) whose accelerations are independent at a sample whose ``pose``
    prescribes every coordinate and which is at rest, or None when all are. There the rows' Jacobian
    is a number, and at rest J q̈ = 0 is all they say (J̇ q̇ = 0): a dependent row repeats the others.
    They are dependent in a kinematic singularity — straight legs, where each held foot's height
    says only that the root does not move vertically (measured: dm_control's walker crouching 10 cm
    from straight legs with both feet held, Hermite–Simpson 40: the rows' smallest singular value
    0, and IPOPT took 741 iterations, 21 s; from the knees bent 0.09 rad, 15)."""
    nq = problem.nq
    qs = ca.SX.sym("q", nq)
    jac = dict(zip(ph.points, (J for _, J in points_sx(problem.character, qs, ph.points))))
    A = ca.Function("rows", [qs], [ca.vertcat(*[jac[n][a, :] for n, a in rows])])
    A = np.asarray(A(np.array([pose.coords[j] for j in range(nq)], float)))
    if A.size == 0:
        return None
    import scipy.linalg  # here: ~0.15 s of a process's start, for the few tasks that get this far

    _, r, piv = scipy.linalg.qr(A.T, pivoting=True, mode="economic")
    d = np.abs(np.diag(r))
    rank = int(np.sum(d > 1e-9 * max(d.max(initial=0.0), 1.0)))
    return None if rank == len(rows) else sorted(int(i) for i in piv[:rank])


def _rest_at_edges(problem, s, ph, ks) -> None:
    """A point touches down and lifts off at rest: its velocity, one-sided from the side off the
    ground, is zero at the phase's first and last samples (where they are not the motion's ends).
    A body's velocity cannot jump under finite forces; without these rows the grid lands (or takes
    off) with a velocity jump inside one cell, which no finite force delivers and which the replay
    measured as luxo-jump's worst interval (13.6 %) and biped5-hot-coals' (a 7 400 N push-off)."""
    heights, horizontal = _holding_rows(problem.character, ph)
    rows = [(n, 2) for n in heights] + list(horizontal)
    names = "+".join(ph.points)
    K = problem.K
    for side, k in (("arrival", ks[0]), ("departure", ks[-1])):
        if (side == "arrival" and k == 0) or (side == "departure" and k == K - 1):
            continue  # the motion begins or ends in contact
        j = k + problem.tr.edge_offset(side)
        if not (j == k or 1 <= j <= K - 2):
            continue  # too near an end for a one-sided difference (documented in docs/theory.md)
        q, qd = problem.tr.edge_velocity(s.z, side)
        pts = dict(zip(ph.points, points_sx(problem.character, q, ph.points)))
        vel = ca.vertcat(*[(pts[n][1] @ qd)[a] for n, a in rows])
        fn = s.function(f"rest_{side}", vel)
        problem.nlp.add(Block(f"contact_{side}:{names}", fn, [j], problem.sample_params[:, [j]], 0.0, 0.0))


def _force_bounds(lo, hi, i: int, ks, ph, planar: bool) -> None:
    """Point i's force during the phase: 0 ≤ normal ≤ max_force, tangential free (the cone
    bounds it; planar characters have no y force)."""
    lo[3 * i + 2, ks] = 0.0
    hi[3 * i + 2, ks] = np.inf if ph.max_force is None else ph.max_force
    free = 0.0 if ph.friction == 0.0 else np.inf  # a frictionless floor: no tangential force at all
    for a in (0,) if planar else (0, 1):
        lo[3 * i + a, ks] = -free
        hi[3 * i + a, ks] = free


SLIP_SPEED = 1e-3  # m/s: below it Coulomb's law is smoothed (a sliding point's force fades to zero at rest)


def _slide(problem, s, name: str, i: int, ks, mu: float) -> None:
    """A sliding point's tangential force is Coulomb's kinetic friction: f_t = −μ f_n v / |v|,
    with v the horizontal velocity of the body's material point there (MuJoCo's mj_jac at the
    point), |v| smoothed as √(|v|² + SLIP_SPEED²) so the rows stay differentiable at rest. The
    force then lies in the friction cone by itself (no cone rows)."""
    if mu == 0.0:  # a frictionless floor: the bounds hold the tangential force at zero
        return
    planar = problem.character.planar
    v = s.jac[i] @ s.qd  # (the Jacobian the dynamics' Σ Jᵀ λ already built)
    axes = (0,) if planar else (0, 1)
    speed = ca.sqrt(sum(v[a] ** 2 for a in axes) + SLIP_SPEED**2)
    f = s.lam[3 * i : 3 * i + 3]
    law = ca.vertcat(*[f[a] + mu * f[2] * v[a] / speed for a in axes])
    fn = s.function("slide", law)
    problem.nlp.add(Block(f"contact_slide:{name}", fn, ks, problem.sample_params[:, ks], 0.0, 0.0))


def _friction_cone(problem, s, name: str, i: int, ks, mu: float) -> None:
    if mu == 0.0:  # (the bounds hold the tangential force at zero: no rows of a degenerate cone)
        return
    fc = s.function("cone", cone_rows(s.lam[3 * i : 3 * i + 3], mu, problem.character.planar))
    problem.nlp.add(Block(f"friction_cone:{name}", fc, ks, problem.sample_params[:, ks], -np.inf, 0.0))


def cone_rows(f, mu: float, planar: bool):
    """SX rows ≤ 0 that keep the world 3-vector f (a force or an impulse) inside Coulomb's cone
    |f_t| ≤ μ f_z: for a planar character |f_x| ≤ μ f_z, the law itself; for a 3D one the square
    pyramid inscribed in the cone with its corners on the axes, |f_x| + |f_y| ≤ μ f_z (the law
    itself along x and along y, 1/√2 of it on the diagonals), so that every force it admits
    Coulomb's law admits. The square |f_x|, |f_y| ≤ μ f_z, which stood here before, reaches √2 μ f_z
    at its corners, and solves went there: the forces of a foot's four corners are free in the
    directions that cancel (they push against each other), and the humanoid's jump had 107 of its
    997 loaded samples beyond Coulomb's cone, by up to 55 N. Measured against the alternatives
    (docs/theory.md, Contacts): the inscribed octagon (8 rows) did not solve the humanoid's jump in
    its 30 minutes; the inscribed square with its sides on the axes solved it in 10 minutes to a
    2 % higher optimum; one smooth row |f_t|² ≤ μ² f_z² met the law only to 4.5e-4 N."""
    if planar:
        return ca.vertcat(f[0] - mu * f[2], -f[0] - mu * f[2])
    return ca.vertcat(*[sx * f[0] + sy * f[1] - mu * f[2] for sx in (1, -1) for sy in (1, -1)])


def _zero_at_edges(in_contact, hi, struck) -> None:
    """A contact's force is zero at the first and last samples of its phase (where they are not
    the motion's ends): it builds up from zero after touchdown and falls to zero before lift-off,
    continuous in time, so that the edge sample's dynamics are the flight's on both sides of it.
    Not where the points arrive with an impact (``struck``): there the sample's own values are the
    ones after the impact, with the points at rest and pushed at once (formulation/impacts.py).
    (A non-zero force there stands for a cell only half in contact; the replay measured that as
    an O(h) defect in the interval before the touchdown: luxo-jump 17, 8.6, 3.9 % at N = 100,
    200, 400 with half the bound there.)"""
    inside = np.pad(in_contact, ((0, 0), (1, 1)), constant_values=True)
    edge = in_contact & ~(inside[:, :-2] & inside[:, 2:]) & ~struck
    for i in range(in_contact.shape[0]):
        ks = np.flatnonzero(edge[i])
        hi[3 * i + 2, ks] = 0.0


def pinning_rows(ch, names) -> tuple[list[str], list[tuple[str, int]]]:
    """Which coordinates of points held on the ground are independent: (points whose height is
    a row, (point, horizontal axis) rows). Points pinning one rigid body more than once get only
    the independent ones: a planar body two heights and one horizontal position, a 3D body three
    heights, both horizontal positions of its first point and one of its second (no turn about
    the vertical). Used for positions (contacts) and velocities (at rest before an impact)."""
    by_body: dict = {}
    for n in names:
        by_body.setdefault(ch.point(n)[0], []).append(n)
    heights, horizontal = [], []
    for group in by_body.values():
        heights += group[: 2 if ch.planar else 3]
        horizontal += [(group[0], 0)] + ([] if ch.planar else [(group[0], 1)])
        if len(group) > 1 and not ch.planar:
            d = ch.point(group[1])[1] - ch.point(group[0])[1]
            horizontal.append((group[1], 1 if abs(d[0]) >= abs(d[1]) else 0))
    return heights, horizontal


def points_down(problem) -> tuple[list[list[str]], float]:
    """The points held on the ground at each sample (from ``problem.in_contact``), and the least
    friction coefficient of the task's phases: what ``dynamics.ground_forces`` takes."""
    if not problem.contact_points:
        return [[] for _ in range(problem.K)], 1.0
    down = [[n for i, n in enumerate(problem.contact_points) if problem.in_contact[i, k]] for k in range(problem.K)]
    return down, min((ph.friction for ph in problem.task.contacts), default=1.0)
