"""From a task to a stage-structured NLP: one small CasADi function per stage kind."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from spacetime.dynamics import actuator_force_expr, generalized_force_expr, inverse_dynamics, inverse_dynamics_expr
from spacetime.dynamics.manifold import Manifold, manifold_of, quaternion_error
from spacetime.dynamics.tree import forward_kinematics_sx, point_position_tree, points_sx
from spacetime.errors import TaskError
from spacetime.solve.stage_nlp import Block, StageNLP, _Batch
from spacetime.task import Task
from spacetime.transcription import make_transcription


@dataclass
class JacobianPattern:
    """The constraint Jacobian's sparsity: row and column of every structural nonzero."""

    rows: np.ndarray
    cols: np.ndarray
    shape: tuple[int, int]
    stage_of_row: np.ndarray  # (ng,) stage that owns each constraint row
    stage_of_col: np.ndarray  # (nw,) stage of each decision variable
    row_kind: np.ndarray  # (ng,) block name of each row

    @property
    def nnz(self) -> int:
        return int(self.rows.size)

    def bandwidth_in_stages(self) -> int:
        """Largest |stage of column − stage of row| over the nonzeros (1 for a chain)."""
        return int(np.max(np.abs(self.stage_of_col[self.cols] - self.stage_of_row[self.rows]))) if self.nnz else 0

    def plot(self, ax=None, **kwargs):
        """Draw the pattern with matplotlib (see spacetime.viz.plot_jacobian_sparsity)."""
        from spacetime.viz import plot_jacobian_sparsity

        return plot_jacobian_sparsity(self, ax=ax, **kwargs)


@dataclass
class DerivativeCheck:
    """Largest relative differences between exact derivatives and central differences."""

    jacobian_error: float
    hessian_error: float
    gradient_error: float
    points: int

    @property
    def ok(self) -> bool:
        return max(self.jacobian_error, self.hessian_error, self.gradient_error) < 1e-5

    def __str__(self) -> str:
        return (
            f"derivative check at {self.points} points: Jacobian {self.jacobian_error:.2e}, "
            f"Hessian {self.hessian_error:.2e}, gradient {self.gradient_error:.2e} "
            f"(relative; {'ok' if self.ok else 'MISMATCH'})"
        )


class Problem:
    """A task transcribed: the stage NLP plus what is needed to read a motion back out of it."""

    def __init__(self, task: Task, representation: str = "fd", stage_local: bool = False, compile_kernels=None):
        """``stage_local``: write every constraint on one stage's variables where the
        representation allows (contact sticking through the chain link), the form FATROP needs.
        The same constraints; IPOPT keeps the two-stage form, on which its iterates were measured
        (the humanoid's jump lands in another optimum with the one-stage form)."""
        self.task = task
        self.stage_local = stage_local
        ch = task.character
        self.character = ch
        self.manifold = mf = manifold_of(ch)
        self.representation = representation
        nq, nv, nu = ch.nq, ch.nv, ch.nu
        self.nq, self.nv, self.nu = nq, nv, nu
        # every point that is ever in contact carries a world force (3,) at every stage
        self.contact_points = list(dict.fromkeys(p for ph in task.contacts for p in ph.points))
        nc = len(self.contact_points)
        n_forces = nq + 2 * nv + nu + 3 * nc
        # free timing: (t_k, h_{k−1}, h_k) after the forces
        self.time_index = n_forces if task.timing is not None else None
        self.nz = nz = n_forces + (3 if task.timing is not None else 0)
        self.tr = tr = make_transcription(
            representation, ch.nq, task.steps, task.duration, mf, time_index=self.time_index
        )
        self.K = K = tr.K
        self.S = S = K + 1
        self.tau_slice = slice(nq + 2 * nv, nq + 2 * nv + nu)
        self.lam_slice = slice(nq + 2 * nv + nu, n_forces)
        nlp = self.nlp = StageNLP(nz, S, terminal=tr.nx, compile_kernels=compile_kernels)
        self.sample_params = sp = tr.sample_params()

        z = ca.SX.sym("z", nz)
        zn = ca.SX.sym("zn", nz)
        p2 = ca.SX.sym("ab", 2)
        none = ca.SX.sym("none", 0)
        q, qd, qdd = tr.kinematics(z, p2)
        u_ctl = z[self.tau_slice]  # torques, or a muscle's rest angle

        def act(zz, ab):
            qq, qqd, _ = tr.kinematics(zz, ab)
            return actuator_force_expr(ch, zz[self.tau_slice], qq, qqd)

        tau = act(z, p2)
        # contact points: world positions, and the generalized force Σ Jᵀ λ of their ground forces
        lam = z[self.lam_slice]
        ext = ca.SX.zeros(nv, 1)
        pts = []
        if nc:
            for i, (pos, J) in enumerate(points_sx(ch, q, self.contact_points)):
                pts.append(pos)
                ext += J.T @ lam[3 * i : 3 * i + 3]
        self.pts_fn = ca.Function("points", [z, p2], [ca.horzcat(*pts) if pts else ca.SX(3, 0)])
        times = z[self.time_index] if self.time_index is not None else ca.SX(0)
        self.kin_fn = ca.Function("kinematics", [z, p2], [q, qd, qdd, tau, u_ctl, times])
        self._kin_batch = None
        allk = np.arange(K)

        # the chain
        nlp.add(Block("gap", ca.Function("gap", [z, zn, none], [tr.gap(z, zn)]), allk, np.zeros((0, K)), 0.0, 0.0))
        for k in tr.free_end_samples():
            nlp.lbx[nq + nv : n_forces, k] = 0.0
            nlp.ubx[nq + nv : n_forces, k] = 0.0
        if task.timing is not None:
            self._add_timing(z, zn)
        # quaternions start on the unit sphere; the chain's rotations keep them there
        if mf.quats:
            unit = ca.vertcat(*[ca.sumsqr(z[iq : iq + 4]) - 1 for iq, _ in mf.quats])
            nlp.add(
                Block("unit_quaternion", ca.Function("unit", [z, zn, none], [unit]), [0], np.zeros((0, 1)), 0.0, 0.0)
            )
            # and each step turns a rotation by exp(h ω): past half a turn per step the grid no longer
            # resolves it (at |h ω| = 2π it is no turn at all, yet ω enters the dynamics). Measured:
            # the humanoid's jump without this bound "solved" with shoulders at 210 rad/s, 4 rad a
            # step. So |h ω_i| ≤ π / (2√3) on every component: at most a quarter turn per step
            h_max = tr.h if task.timing is None else task.timing.max_fraction * tr.h
            w_max = np.pi / (2 * np.sqrt(3) * h_max)
            for _, iv in mf.quats:
                nlp.lbx[nq + iv : nq + iv + 3, :] = -w_max
                nlp.ubx[nq + iv : nq + iv + 3, :] = w_max
        self.dynamics_samples = ds = tr.dynamics_samples()
        # the dynamics: ID(q, q̇, q̈) − B τ = 0 at every sample
        dyn = inverse_dynamics_expr(ch, q, qd, qdd) - generalized_force_expr(ch, tau) - ext
        nlp.add(Block("dynamics", ca.Function("dynamics", [z, zn, p2], [dyn]), ds, sp[:, ds], 0.0, 0.0))

        if nc:
            self._add_contacts(z, zn, p2, pts, lam)

        # prescribed poses and velocities
        pu = ca.SX.sym("u", 1)
        qu, qdu, _ = tr.spline_kinematics(z, zn, pu) if representation == "bspline" else (None, None, None)
        for i, c in enumerate(task.poses):
            k, u = self._where(c)
            at_sample = u == 0.0
            qq, qqd = (q, qd) if at_sample else (qu, qdu)
            rows, target = self._pose_rows(c, qq)
            rows += [qqd[j] for j in sorted(c.velocity)]
            target += [c.velocity[j] for j in sorted(c.velocity)]
            if not rows:
                continue
            if at_sample:
                fn = ca.Function(f"pose{i}", [z, zn, p2], [ca.vertcat(*rows)])
                par = sp[:, [k]]
            else:
                fn = ca.Function(f"pose{i}", [z, zn, pu], [ca.vertcat(*rows)])
                par = np.array([[u]])
            nlp.add(Block(f"pose@{c.time:g}", fn, [k], par, np.array(target), np.array(target)))

        # named points at world positions
        for i, c in enumerate(task.points):
            k, u = self._where(c)
            body, local = ch.point(c.point)
            axes = [a for a in range(3) if c.position[a] is not None]
            qq = q if u == 0.0 else qu
            pos = point_position_tree(ch, qq, body, local)
            fn = ca.Function(f"point{i}", [z, zn, p2 if u == 0.0 else pu], [ca.vertcat(*[pos[a] for a in axes])])
            par = sp[:, [k]] if u == 0.0 else np.array([[u]])
            target = np.array([c.position[a] for a in axes])
            upper = np.full_like(target, np.inf) if c.above else target
            nlp.add(Block(f"point@{c.time:g}", fn, [k], par, target, upper))

        # named points' velocities
        for i, c in enumerate(task.point_velocities):
            k, u = self._where(c)
            qq, qqd = (q, qd) if u == 0.0 else (qu, qdu)
            ((_, J),) = points_sx(ch, qq, [c.point])
            vel = J @ qqd
            axes = [a for a in range(3) if c.lower[a] is not None or c.upper[a] is not None]
            fn = ca.Function(
                f"point_velocity{i}", [z, zn, p2 if u == 0.0 else pu], [ca.vertcat(*[vel[a] for a in axes])]
            )
            par = sp[:, [k]] if u == 0.0 else np.array([[u]])
            lo = np.array([-np.inf if c.lower[a] is None else c.lower[a] for a in axes])
            hi = np.array([np.inf if c.upper[a] is None else c.upper[a] for a in axes])
            nlp.add(Block(f"point_velocity@{c.time:g}", fn, [k], par, lo, hi))

        if task.periodic_map is not None:
            self._add_periodic(task.periodic_map, z, zn)

        # bounds over the whole motion: the task's, and the character's joint and torque limits
        for b in task.bounds + self._model_limits():
            if b.kind == "coordinate":
                fn = ca.Function("bound", [z, zn, p2], [q[b.index]])
                nlp.add(Block(f"bound:{ch.coord_names[b.index]}", fn, allk, sp, b.lower, b.upper))
            elif b.kind == "rotation":  # a ball joint's angle, through its quaternion's w (either sign)
                fn = ca.Function("bound", [z, zn, p2], [q[b.index] ** 2 / ca.sumsqr(q[b.index : b.index + 4])])
                name = ch.coord_names[b.index].rsplit("_", 1)[0]
                nlp.add(Block(f"bound:{name}", fn, allk, sp, b.lower, b.upper))
            elif ch.muscles[b.index] is not None:  # a muscle's torque depends on the state
                fn = ca.Function("bound", [z, zn, p2], [tau[b.index]])
                nlp.add(Block(f"bound_force:{ch.actuated_dofs[b.index]}", fn, allk, sp, b.lower, b.upper))
            else:
                col = nq + 2 * nv + b.index
                nlp.lbx[col, :K] = np.maximum(nlp.lbx[col, :K], b.lower)
                nlp.ubx[col, :K] = np.minimum(nlp.ubx[col, :K], b.upper)
        for lv in task.levels:  # a body kept level (soup on it)
            Rrel = forward_kinematics_sx(ch, q)[0][lv.body].R @ ca.DM(np.asarray(lv.reference)).T
            if ch.planar:  # the pitch from the reference, about y
                fn = ca.Function("level", [z, zn, p2], [ca.atan2(Rrel[0, 2], Rrel[0, 0])])
                nlp.add(Block(f"level:{ch.bodies[lv.body].name}", fn, allk, sp, -lv.tolerance, lv.tolerance))
            else:  # the tilt of the body's vertical axis
                fn = ca.Function("level", [z, zn, p2], [Rrel[2, 2]])
                nlp.add(Block(f"level:{ch.bodies[lv.body].name}", fn, allk, sp, np.cos(lv.tolerance), np.inf))
        for fl in task.force_limits:
            fn = ca.Function("force_limit", [z, zn, p2], [ca.sumsqr(tau)])
            nlp.add(Block("force_limit", fn, allk, sp, -np.inf, fl.maximum**2))

        # objective terms, each integrated by the representation's own rule
        kind, weights = tr.quadrature()
        ps = ca.SX.sym("ps", 3)  # α, β, quadrature weight
        qs, qds, qdds = tr.kinematics(z, ps[0:2])
        if task.timing is not None:  # sample k weighs a_k h_{k−1} + b_k h_k
            ps = ca.SX.sym("ps", 4)
            qs, qds, qdds = tr.kinematics(z, ps[0:2])
            hm, hp = tr.steps_of(z)
            weight_expr, weight_par = ps[2] * hm + ps[3] * hp, tr.step_weights()
        else:
            weight_expr, weight_par = ps[2], weights[None, :] if weights is not None else None
        for o in task.objectives:
            if not o.term.is_integral:
                self._add_event_objective(o, z, zn, p2)
            elif kind == "samples":
                L = o.term.integrand(qs, qds, qdds, act(z, ps[0:2]), ch)
                fn = ca.Function(_safe(o.name), [z, zn, ps], [weight_expr * o.weight * L])
                par = np.vstack([sp, weight_par])
                nlp.add(Block(o.name, fn, allk, par, objective=True))
            else:
                a0, b0 = float(sp[0, 0]), float(sp[1, 0])
                qa, qda, qdda = tr.kinematics(z, ca.DM([a0, b0]))
                qb, qdb, qddb = tr.kinematics(zn, ca.DM([a0, b0]))
                qm, qdm, qddm = tr.spline_kinematics(z, zn, 0.5)
                # forces (or a muscle's rest angle) are linear splines between the knots
                um = (z[self.tau_slice] + zn[self.tau_slice]) / 2
                La = o.term.integrand(qa, qda, qdda, act(z, ca.DM([a0, b0])), ch)
                Lb = o.term.integrand(qb, qdb, qddb, act(zn, ca.DM([a0, b0])), ch)
                Lm = o.term.integrand(qm, qdm, qddm, actuator_force_expr(ch, um, qm, qdm), ch)
                expr = o.weight * tr.h / 6 * (La + 4 * Lm + Lb)
                fn = ca.Function(_safe(o.name), [z, zn, none], [expr])
                nlp.add(Block(o.name, fn, np.arange(K - 1), np.zeros((0, K - 1)), objective=True))
        nlp.build()

    def _add_contacts(self, z, zn, p2, pts, lam) -> None:
        """Contact phases: stuck points, unilateral bounded forces in the friction cone, zero force
        and no penetration outside. Points that pin one rigid body more than once get only the
        independent rows (heel and toe on a planar sole: both heights, one horizontal position),
        so the constraint Jacobian keeps full rank."""
        task, ch, nlp, K = self.task, self.character, self.nlp, self.K
        sp = self.sample_params
        idx = {n: i for i, n in enumerate(self.contact_points)}
        planar = ch.planar
        in_contact = np.zeros((len(idx), K), dtype=bool)
        lo = np.full((3 * len(idx), K), 0.0)
        hi = np.full((3 * len(idx), K), 0.0)
        ground_min = {n: np.inf for n in idx}
        # the points at the next sample (same sample parameters); for FATROP written through the
        # chain link with this stage's variables, so that sticking rows involve one stage each
        z_next = self.tr.next_stage_local(z) if self.stage_local else None
        ptn = self.pts_fn(z_next if z_next is not None else zn, p2)
        # where a pose prescribes every coordinate, the points' heights follow from it: checking
        # them here instead of adding rows keeps the Jacobian's rank (with the rows, the
        # humanoid's jump has 12 dependent rows at its two posed samples)
        posed = {}
        for c in task.poses:
            k, u = self._where(c)
            if u == 0.0 and len(c.coords) == self.nq:
                posed[k] = c
        for ph_i, ph in enumerate(task.contacts):
            ks = [k for k in task.contact_samples(ph) if 0 <= k < K]
            if not ks:
                continue
            for k in [k for k in ks if k in posed]:
                c = posed[k]
                qk = np.array([c.coords[j] for j in range(self.nq)])
                for n in ph.points:
                    zk = self._point_now(qk, n)[2]
                    if abs(zk - ph.ground) > 1e-6:
                        raise TaskError(
                            f"the pose at t = {c.time:g} s puts the contact point {n!r} at z = {zk:.6g} m, but it "
                            f"is on the ground z = {ph.ground:g} m then ({ph.field}); correct the pose or the phase",
                            c.field + ".pose",
                        )
            heights, horizontal = _pinning_rows(ch, ph.points)
            z_rows = [pts[idx[n]][2] for n in heights]
            slide_rows = [ptn[a, idx[n]] - pts[idx[n]][a] for n, a in horizontal]
            fz = ca.Function(f"contact{ph_i}", [z, zn, p2], [ca.vertcat(*z_rows)])
            kz = [k for k in ks if k not in posed]
            if kz:
                nlp.add(Block(f"contact_height:{'+'.join(ph.points)}", fz, kz, sp[:, kz], ph.ground, ph.ground))
            if len(ks) > 1:
                fs = ca.Function(f"stick{ph_i}", [z, zn, p2], [ca.vertcat(*slide_rows)])
                kk = ks[:-1]
                nlp.add(Block(f"contact_stick:{'+'.join(ph.points)}", fs, kk, sp[:, kk], 0.0, 0.0))
            for n in ph.points:
                i = idx[n]
                in_contact[i, ks] = True
                ground_min[n] = min(ground_min[n], ph.ground)
                lo[3 * i + 2, ks] = 0.0
                hi[3 * i + 2, ks] = np.inf if ph.max_force is None else ph.max_force
                for a in (0, 1):
                    if a == 1 and planar:
                        continue
                    lo[3 * i + a, ks] = -np.inf
                    hi[3 * i + a, ks] = np.inf
                mu = ph.friction
                cone = [lam[3 * i] - mu * lam[3 * i + 2], -lam[3 * i] - mu * lam[3 * i + 2]]
                if not planar:
                    cone += [lam[3 * i + 1] - mu * lam[3 * i + 2], -lam[3 * i + 1] - mu * lam[3 * i + 2]]
                fc = ca.Function(f"cone{ph_i}_{i}", [z, zn, p2], [ca.vertcat(*cone)])
                nlp.add(Block(f"friction_cone:{n}", fc, ks, sp[:, ks], -np.inf, 0.0))
        # a sample where contact begins or ends stands for a time cell of which only half is in
        # contact: its force is the cell's average, so half the bound (else the last sample of a
        # take-off delivers a bounded kick over a whole cell: an O(h) artifact, measured as a
        # 15 % drift of luxo-jump's objective from N = 400 to 1 000)
        inside = np.pad(in_contact, ((0, 0), (1, 1)), constant_values=True)
        edge = in_contact & ~(inside[:, :-2] & inside[:, 2:])
        for i in range(len(idx)):
            ks = np.flatnonzero(edge[i])
            hi[3 * i + 2, ks] = hi[3 * i + 2, ks] / 2
        nlp.lbx[self.lam_slice, :K] = lo
        nlp.ubx[self.lam_slice, :K] = hi
        for n, i in idx.items():  # above the ground whenever not in contact
            free = np.flatnonzero(~in_contact[i])
            if free.size:
                fn = ca.Function(f"above{i}", [z, zn, p2], [pts[i][2]])
                nlp.add(Block(f"above_ground:{n}", fn, free, sp[:, free], ground_min[n], np.inf))
        self.in_contact = in_contact

    def _add_timing(self, z, zn) -> None:
        """Free timing: t_{k+1} = t_k + h_k and h_{k−1} of stage k + 1 = h_k of stage k, the step
        constant inside each segment; t_0 = 0, t_N within the duration's bounds, each step within
        the segment fractions of the nominal step."""
        task, nlp, K, h = self.task, self.nlp, self.K, self.tr.h
        tm = task.timing
        it, ihm, ihp = self.time_index, self.time_index + 1, self.time_index + 2
        none = ca.SX.sym("none", 0)
        breaks = {round(b / h) for b in tm.breaks}
        link = [zn[it] - z[it] - z[ihp], zn[ihm] - z[ihp]]
        same = [k for k in range(K - 1) if k + 1 not in breaks]
        at_break = [k for k in range(K - 1) if k + 1 in breaks]
        fn = ca.Function("timing", [z, zn, none], [ca.vertcat(*link, zn[ihp] - z[ihp])])
        nlp.add(Block("timing", fn, same, np.zeros((0, len(same))), 0.0, 0.0))
        if at_break:
            fb = ca.Function("timing_break", [z, zn, none], [ca.vertcat(*link)])
            nlp.add(Block("timing", fb, at_break, np.zeros((0, len(at_break))), 0.0, 0.0))
        f0 = ca.Function("timing_start", [z, zn, none], [z[ihm] - z[ihp]])
        nlp.add(Block("timing", f0, [0], np.zeros((0, 1)), 0.0, 0.0))
        nlp.lbx[it, 0] = nlp.ubx[it, 0] = 0.0
        nlp.lbx[it, K - 1], nlp.ubx[it, K - 1] = tm.lower, tm.upper
        nlp.lbx[ihm : ihp + 1, :K] = max(tm.min_fraction * h, tm.lower / task.steps / tm.max_fraction)
        nlp.ubx[ihm : ihp + 1, :K] = tm.max_fraction * h

    def _add_event_objective(self, o, z, zn, p2) -> None:
        """Objective terms that are not integrals of the state: duration, contact time, the rate
        of the ground forces, touchdown speeds."""
        task, nlp, K, tr = self.task, self.nlp, self.K, self.tr
        kind, w = o.term.kind, o.weight
        none = ca.SX.sym("none", 0)
        if kind in ("duration", "contact_time") and task.timing is None:
            need = "free_duration" if kind == "duration" else "free_phases"
            raise TaskError(
                f"the objective {kind!r} is a constant when the timing is fixed; call task.{need}(...) first",
                "minimize",
            )
        if kind == "duration":
            fn = ca.Function(_safe(o.name), [z, zn, none], [w * z[self.time_index]])
            nlp.add(Block(o.name, fn, [K - 1], np.zeros((0, 1)), objective=True))
        elif kind == "contact_time":
            for ph in task.contacts:
                ks = [k for k in task.contact_samples(ph) if 0 <= k < K][:-1]
                if ks:
                    fn = ca.Function(_safe(o.name), [z, zn, none], [w * tr.steps_of(z)[1]])
                    nlp.add(Block(o.name, fn, ks, np.zeros((0, len(ks))), objective=True))
        elif kind == "force_rate":
            if not self.contact_points:
                raise TaskError("the objective 'force_rate' needs contact phases", "minimize")
            d = zn[self.lam_slice] - z[self.lam_slice]
            fn = ca.Function(_safe(o.name), [z, zn, none], [w * ca.sumsqr(d) / tr.steps_of(z)[1]])
            nlp.add(Block(o.name, fn, np.arange(K - 1), np.zeros((0, K - 1)), objective=True))
        elif kind == "touchdown_speed":
            q, qd, _ = tr.kinematics(z, p2)
            where = []  # (sample, point names)
            for ph in task.contacts:
                k0 = task.contact_samples(ph)[0]
                if 0 < k0 < K:
                    where.append((k0 - 1, list(ph.points)))
            per = task.periodic_map
            if per is not None and per.impact is not None:
                where.append((K - 1, [per.impact]))
            if not where:
                raise TaskError(
                    "the objective 'touchdown_speed' needs a contact phase after t = 0 or an impact", "minimize"
                )
            for k, names in where:
                speed = sum(ca.sumsqr(J @ qd) for _, J in points_sx(self.character, q, names))
                fn = ca.Function(_safe(o.name), [z, zn, p2], [w * speed])
                nlp.add(Block(o.name, fn, [k], self.sample_params[:, [k]], objective=True))

    def _add_periodic(self, per, z, zn) -> None:
        """q_0 = Π q_N − shift, q̇_0 = Π q̇⁺ with q̇⁺ = q̇_N − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁻¹ J q̇_N (the plastic
        impact of the point ``per.impact``: J q̇⁺ = 0), and its impulse Λ = −(J M⁻¹ Jᵀ)⁻¹ J q̇_N
        unilateral and in the friction cone. One block linking the last sample to the first."""
        ch, tr, nlp, K = self.character, self.tr, self.nlp, self.K
        pp = ca.SX.sym("pp", 4)  # α, β of sample N, then of sample 0
        qN, qdN, _ = tr.kinematics(z, pp[0:2])
        q0, qd0, _ = tr.kinematics(zn, pp[2:4])
        Pi = ca.DM(np.array(per.matrix))
        shift = ca.DM([per.shift.get(i, 0.0) for i in range(self.nq)])
        rows = [q0 - (Pi @ qN - shift)]
        lo, hi = [np.zeros(self.nq)], [np.zeros(self.nq)]
        qd_plus = qdN
        if per.impact is not None:
            # a root pinned to the world by a hinge is freed for the instant of the impact
            # (slides along x and z added), so that the old stance foot can leave the ground
            tree = _freed_root(ch)
            nf = tree.nv - self.nv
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
            mu, n = per.friction, Lam[-1]
            cone = ca.vertcat(*[s_ * Lam[t] - mu * n for t in range(len(axes) - 1) for s_ in (1, -1)])
            rows.append(cone)
            lo.append(np.full(cone.shape[0], -np.inf))
            hi.append(np.zeros(cone.shape[0]))
        rows.insert(1, qd0 - Pi @ qd_plus)
        lo.insert(1, np.zeros(self.nv))
        hi.insert(1, np.zeros(self.nv))
        # just before the impact the points still in contact are at rest: the last sample's
        # central difference reaches past T (a ghost point), and without this the last sample's
        # ground force could kick the state (measured: 2 200 N on the walk's stance foot)
        stuck = [n for i, n in enumerate(self.contact_points) if self.in_contact[i, K - 1] and n != per.impact]
        if stuck:
            heights, horizontal = _pinning_rows(ch, stuck)
            v = {n: J @ qdN for n, (_, J) in zip(stuck, points_sx(ch, qN, stuck))}
            vel = [v[n][2] for n in heights] + [v[n][a] for n, a in horizontal]
            rows.append(ca.vertcat(*vel))
            lo.append(np.zeros(len(vel)))
            hi.append(np.zeros(len(vel)))
        fn = ca.Function("periodic", [z, zn, pp], [ca.vertcat(*rows)])
        sp = self.sample_params
        par = np.concatenate([sp[:, K - 1], sp[:, 0]])[:, None]
        nlp.add(Block("periodic", fn, [K - 1], par, np.concatenate(lo), np.concatenate(hi), partner=[0]))

    def _pose_rows(self, c, qq) -> tuple[list, list]:
        """Rows and targets of a prescribed pose: each plain coordinate, and three equations per
        quaternion (all four of its entries must be given)."""
        rows, target = [], []
        in_quat = {}
        for iq, _ in self.manifold.quats:
            for k in range(4):
                in_quat[iq + k] = iq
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
                names = ", ".join(self.character.coord_names[iq : iq + 4])
                raise TaskError(f"a pose gives part of a quaternion; give all of {names} or none", c.field + ".pose")
            done.add(iq)
            e = quaternion_error(qq[iq : iq + 4], [c.coords[iq + k] for k in range(4)])
            rows += [e[0], e[1], e[2]]
            target += [0.0, 0.0, 0.0]
        return rows, target

    def _model_limits(self) -> list:
        """The character's joint ranges and torque limits as bounds of the task."""
        from spacetime.model import Tree
        from spacetime.task.task import Bound

        ch = self.character
        if not isinstance(ch, Tree):
            return []
        from spacetime.model.tree import coordinate_names, dof_names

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
                        out.append(
                            Bound(
                                "force", act.index(d), -j.torque_limit, j.torque_limit, f"joint {j.name} torque limit"
                            )
                        )
            iq += len(coordinate_names(j))
        return out

    def _where(self, c) -> tuple[int, float]:
        """(k, u): a constraint at time t acts at sample k (u = 0) or, for the B-spline, at
        t = (k + u) h inside the knot interval k; finite differences exist only at samples."""
        h, N = self.tr.h, self.task.steps
        s = c.time / h
        k = int(round(s))
        if abs(s - k) <= 1e-6:
            return k, 0.0
        if self.representation == "bspline":
            k = min(int(np.floor(s)), N - 1)
            return k, float(s - k)
        raise TaskError(
            f"time {c.time!r} s is not a sample time of a grid with {N} steps of {h:.6g} s; finite "
            f"differences know the motion only at samples: choose a number of steps that puts a sample "
            f'at {c.time!r} s, or use representation "bspline", which is defined at every time',
            c.field + ".at",
        )

    # ------------------------------------------------------------ decision vector
    def stage_matrix(self, w) -> np.ndarray:
        return self.nlp.unflat(w)

    def initial_guess(self) -> np.ndarray:
        """Keyframes interpolated linearly in time (coordinates never prescribed stay at 0),
        velocities from the interpolation, forces that hold the character against gravity."""
        task, ch, K = self.task, self.character, self.K
        t = self.tr.times
        rest = ch.rest if hasattr(ch, "rest") else np.zeros(self.nq)
        qd_end = [np.zeros(self.nv), np.zeros(self.nv)]
        keys = [[] for _ in range(self.nq)]
        for c in task.poses:
            for j, v in c.coords.items():
                keys[j].append((c.time, v))
        for c in task.hint_poses:  # the user's rough keyframes, where no constraint says otherwise
            for j, v in c.coords.items():
                if not any(abs(tk - c.time) < 1e-12 for tk, _ in keys[j]):
                    keys[j].append((c.time, v))
        q = self._interpolate(t, keys, rest)
        points = task.points + task.hint_points
        if points:  # points placed by inverse kinematics, from the pose interpolated so far
            from spacetime.dynamics import inverse_kinematics

            by_time: dict = {}
            for c in points:
                by_time.setdefault(c.time, []).append(c)
            for time_, cs in sorted(by_time.items()):
                k = int(np.clip(round(time_ / self.tr.h), 0, K - 1))
                fk_targets, fixed = {}, {}
                for c in cs:
                    cur = self._point_now(q[k], c.point)
                    want = [cur[a] if c.position[a] is None else c.position[a] for a in range(3)]
                    if c.above:  # only lifted when it is below
                        want[2] = max(cur[2], c.position[2])
                    fk_targets[c.point] = want
                for pc in task.poses + task.hint_poses:
                    if abs(pc.time - time_) < 1e-12:
                        fixed.update({ch.coord_names[j]: v for j, v in pc.coords.items()})
                sol = inverse_kinematics(ch, fk_targets, q0=q[k], fixed=fixed)
                for j in range(self.nq):
                    if not any(abs(tk - time_) < 1e-12 for tk, _ in keys[j]):
                        keys[j].append((time_, float(sol.q[j])))
            q = self._interpolate(t, keys, rest)
        for c in task.poses:
            k, u = self._where(c)
            if u:
                continue
            for j, v in c.velocity.items():
                if k == 0:
                    qd_end[0][j] = v
                if k == K - 1:
                    qd_end[1][j] = v
        Z = np.zeros((self.nz, self.S))
        Z[: self.nq + 2 * self.nv] = self.tr.chain_from_samples(q, qd_end[0], qd_end[1])
        if self.time_index is not None:  # the nominal grid
            Z[self.time_index, :K] = t
            Z[self.time_index + 1 : self.time_index + 3, :K] = self.tr.h
        kin = self.kinematics(Z)
        forces = None
        if self.contact_points:  # the weight shared by the points on the ground
            share = np.zeros((len(self.contact_points), K))
            n_down = self.in_contact.sum(axis=0)
            weight = getattr(ch, "total_mass", 0.0) * 9.81
            share[:, n_down > 0] = weight / n_down[n_down > 0]
            share *= self.in_contact
            forces = {}
            for i, name in enumerate(self.contact_points):
                f = np.zeros((K, 3))
                f[:, 2] = share[i]
                forces[name] = f
                Z[self.lam_slice.start + 3 * i + 2, :K] = share[i]
        need = inverse_dynamics(ch, kin["q"], kin["qd"], np.zeros_like(kin["qdd"]), forces=forces)
        act = np.array(ch.actuated)
        u = need[:, act].T
        for k, m in enumerate(ch.muscles):
            if m is not None:  # the rest angle whose spring gives the needed torque
                j = np.flatnonzero(act)[k]
                u[k] = kin["q"][:, j] + (u[k] + m[1] * kin["qd"][:, j]) / m[0]
        Z[self.tau_slice, :K] = u
        lo, hi = self.nlp.lbx, self.nlp.ubx
        return self.nlp.flat(np.clip(Z, lo, hi))

    def guess_from_motion(self, motion) -> np.ndarray:
        """Stage variables from a motion of the same task on any grid (a coarse solve to refine):
        every array resampled by sample index (so phases and free timing line up), the chain then
        rebuilt to hold exactly, forces clipped into their bounds."""
        ch, K = self.character, self.K
        if motion.q.shape[1] != self.nq:
            raise TaskError(f"the guess has {motion.q.shape[1]} coordinates, the task's character {self.nq}", "guess")
        Kc = motion.q.shape[0]
        s = np.linspace(0.0, Kc - 1.0, K)  # fine sample k sits at coarse index s_k
        idx = np.arange(Kc)

        def res(a):
            a = np.asarray(a, float).reshape(Kc, -1)
            return np.stack([np.interp(s, idx, a[:, j]) for j in range(a.shape[1])], axis=1)

        qd = res(motion.qd)
        # a cubic through the motion's positions and velocities (index time: the coarse velocity
        # times the coarse step is its derivative per index); not linear, whose second
        # difference on the fine grid would be all spikes (the humanoid's 30 → 60-step refine
        # started 479 N·m off its dynamics that way)
        per_index = np.asarray(motion.qd, float) * np.gradient(np.asarray(motion.t, float))[:, None]
        q = self.manifold.hermite_np(s, idx, motion.q, per_index)
        Z = np.zeros((self.nz, self.S))
        Z[: self.nq + 2 * self.nv] = self.tr.chain_from_samples(q, qd[0], qd[-1], central=True)
        u = res(np.asarray(motion.tau)[:, np.array(ch.actuated)]) if ch.nu else np.zeros((K, 0))
        mi = 0
        for k, m in enumerate(ch.muscles):
            if m is not None:
                u[:, k] = res(motion.muscle_rest[:, mi])[:, 0]
                mi += 1
        Z[self.tau_slice, :K] = u.T
        if self.contact_points:
            names = list(motion.contact_name)
            for i, n in enumerate(self.contact_points):
                if n in names:
                    Z[self.lam_slice.start + 3 * i : self.lam_slice.start + 3 * i + 3, :K] = res(
                        motion.contact_force[:, names.index(n)]
                    ).T
        if self.time_index is not None:
            t = res(motion.t)[:, 0]
            steps = np.diff(t)
            Z[self.time_index, :K] = t
            Z[self.time_index + 1, :K] = np.insert(steps, 0, steps[0])
            Z[self.time_index + 2, :K] = np.append(steps, steps[-1])
        for k in self.tr.free_end_samples():
            Z[self.nq + self.nv : self.lam_slice.stop, k] = 0.0
        return self.nlp.flat(np.clip(Z, self.nlp.lbx, self.nlp.ubx))

    def _interpolate(self, t: np.ndarray, keys: list, rest: np.ndarray) -> np.ndarray:
        """Poses (K, nq) through each coordinate's keyframes (the rest pose where it has none);
        a quaternion is interpolated as a whole, through the times where all of it is given."""
        q = np.tile(np.asarray(rest, dtype=float), (t.size, 1))
        in_quat = {iq + k for iq, _ in self.manifold.quats for k in range(4)}
        for j, kj in enumerate(keys):
            if kj and j not in in_quat:
                kt, kv = zip(*sorted(set(kj)))
                q[:, j] = np.interp(t, kt, kv)
        for iq, _ in self.manifold.quats:
            times = sorted(set.intersection(*[{tk for tk, _ in keys[iq + k]} for k in range(4)]))
            if not times:
                continue
            frames = []
            for tk in times:
                frames.append([dict(keys[iq + k])[tk] for k in range(4)])
            sub = Manifold(4, 3, (), ((0, 0),))
            q[:, iq : iq + 4] = sub.interpolate_np(t, times, frames)
        return q

    def _point_now(self, qk: np.ndarray, name: str) -> np.ndarray:
        from spacetime.dynamics import forward_kinematics

        return forward_kinematics(self.character, qk)["point"][name]

    def kinematics(self, Z: np.ndarray) -> dict:
        """q, q̇, q̈ (K, nq) at the samples from a stage matrix (nz, S)."""
        K = self.K
        if self._kin_batch is None:
            self._kin_batch = _Batch(self.kin_fn, K)
        out = self._kin_batch(np.ascontiguousarray(Z[:, :K].T), np.ascontiguousarray(self.sample_params.T))
        kin = dict(zip(("q", "qd", "qdd", "tau", "u", "t"), out))
        kin["t"] = kin["t"].ravel() if self.time_index is not None else self.tr.times
        kin["q"] = self.character.normalized(kin["q"]) if self.manifold.quats else kin["q"]
        kin["qdd"] = self.tr.reported_accelerations(kin["qdd"])
        return kin

    # ---------------------------------------------------------------- residuals
    def residuals(self, w) -> dict:
        """Unscaled residuals: dynamics (N or N·m), every other constraint and bound."""
        nlp = self.nlp
        f, g, terms = nlp.numeric.fg(w)
        viol = np.maximum(nlp.lbg - g, 0) + np.maximum(g - nlp.ubg, 0)
        by_kind = {}
        for b in nlp.cons:
            v = viol[b.rows.ravel()]
            key = b.name.split("@")[0]
            by_kind[key] = max(by_kind.get(key, 0.0), float(v.max()) if v.size else 0.0)
        wv = np.asarray(w, float)
        xv = np.maximum(nlp.flat(nlp.lbx) - wv, 0) + np.maximum(wv - nlp.flat(nlp.ubx), 0)
        by_kind["variable_bounds"] = float(xv.max()) if xv.size else 0.0
        dyn = by_kind.pop("dynamics", 0.0)
        return {
            "objective": f,
            "objective_terms": terms,
            "max_dynamics_residual": dyn,
            "max_constraint_violation": max(by_kind.values()) if by_kind else 0.0,
            "constraint_violation_by_kind": by_kind,
        }

    # ---------------------------------------------------------------- inspection
    def jacobian_pattern(self) -> JacobianPattern:
        sp = self.nlp.jacobian_sparsity
        r, c = sp.get_triplet()
        stage_of_row = self.nlp.row_stage()
        kind = np.empty(self.nlp.ng, dtype=object)
        for b in self.nlp.cons:
            kind[b.rows] = b.name
        return JacobianPattern(
            np.asarray(r, np.int64),
            np.asarray(c, np.int64),
            (sp.size1(), sp.size2()),
            stage_of_row,
            np.repeat(np.arange(self.S), self.nz)[: self.nlp.nw],
            kind,
        )

    def check_derivatives(self, points: int = 3, seed: int = 0, eps: float = 1e-6) -> DerivativeCheck:
        """Exact Jacobian, gradient and Hessian-vector products against central differences,
        at random points near the initial guess."""
        rng = np.random.default_rng(seed)
        nlp = self.nlp
        w0 = self.initial_guess()

        def g_of(x):
            return np.asarray(nlp.fg_fn(x)[1]).ravel()

        def f_of(x):
            return float(nlp.fg_fn(x)[0])

        def grad_lagrangian(x, lam):
            _, gx = nlp.grad_f_fn(x, [])
            _, Jx = nlp.jac_g_fn(x, [])
            return np.asarray(gx).ravel() + np.asarray(ca.mtimes(Jx.T, ca.DM(lam))).ravel()

        worst_j = worst_h = worst_g = 0.0
        lb, ub = nlp.flat(nlp.lbx), nlp.flat(nlp.ubx)
        width = ub - lb
        scale = np.where(np.isfinite(width), np.minimum(0.1, 0.1 * width), 0.1)  # time steps stay positive
        for _ in range(points):
            w = np.clip(w0 + scale * rng.standard_normal(w0.size), lb, ub)
            lam = rng.standard_normal(nlp.ng)
            d = rng.standard_normal(w0.size)
            _, J = nlp.jac_g_fn(w, [])
            _, gr = nlp.grad_f_fn(w, [])
            H = nlp.hess_full_fn(w, [], 1.0, lam)
            Jd = np.asarray(ca.mtimes(J, ca.DM(d))).ravel()
            worst_j = max(worst_j, _rel(Jd, (g_of(w + eps * d) - g_of(w - eps * d)) / (2 * eps)))
            gd = np.array([float(np.dot(np.asarray(gr).ravel(), d))])
            worst_g = max(worst_g, _rel(gd, np.array([(f_of(w + eps * d) - f_of(w - eps * d)) / (2 * eps)])))
            Hd = np.asarray(ca.mtimes(H, ca.DM(d))).ravel()
            fdh = (grad_lagrangian(w + eps * d, lam) - grad_lagrangian(w - eps * d, lam)) / (2 * eps)
            worst_h = max(worst_h, _rel(Hd, fdh))
        return DerivativeCheck(worst_j, worst_h, worst_g, points)


def _pinning_rows(ch, names) -> tuple[list[str], list[tuple[str, int]]]:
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


def _freed_root(ch):
    """The character with a root hinge fixed to the world given slides along x and z first (a
    planar pinned foot set free), or the character itself."""
    from dataclasses import replace

    from spacetime.model import Tree
    from spacetime.model.tree import Joint

    root = ch.bodies[0]
    if not (ch.planar and len(root.joints) == 1 and root.joints[0].type == "hinge"):
        return ch
    slides = (
        Joint("impact_x", "slide", (1.0, 0.0, 0.0), actuated=False),
        Joint("impact_z", "slide", (0.0, 0.0, 1.0), actuated=False),
    )
    bodies = (replace(root, joints=slides + root.joints), *ch.bodies[1:])
    return Tree.make(ch.name + "-freed", bodies, planar=True, rest=(0.0, 0.0, *ch.rest))


def _safe(name: str) -> str:
    """A CasADi function name for a user's term name (letters, digits, single underscores)."""
    import re

    out = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", name)).strip("_")
    return "term_" + out if not out[:1].isalpha() else out


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def build_problem(task: Task, representation: str = "fd") -> Problem:
    return Problem(task, representation)


def constraint_residuals(task: Task, motion, representation: str) -> dict:
    """The task's own residuals (poses, bounds, limits, dynamics) re-evaluated on a motion's arrays,
    rebuilt into the representation's stage variables; see ``Problem.residuals``."""
    prob = Problem(task, representation)
    K, nq, nv = prob.K, prob.nq, prob.nv
    if motion.q.shape != (K, nq):
        raise TaskError(
            f"the motion has {motion.q.shape[0]} samples of {motion.q.shape[1]} coordinates, the task {K} of {nq}",
            "motion",
        )
    h = prob.tr.h
    p = prob.sample_params
    t = np.asarray(motion.t, float)
    hp = np.append(np.diff(t), t[-1] - t[-2])  # h_k; the last sample's step is its segment's
    hm = np.insert(hp[:-1], 0, hp[0])  # h_{k−1}; before sample 0, the first step
    if prob.time_index is not None:
        ab = np.asarray(motion.qdd, float).T * (hm + hp) / 2
        p = np.vstack([hm / (hm + hp), p[1]])  # q̇ = v + h₋/(h₋ + h₊) ā
        h = hp[-1]
    else:
        ab = np.asarray(motion.qdd, float).T * h
    for k in prob.tr.free_end_samples():  # the reported one-sided q̈ is not a variable there
        ab[:, k] = 0.0
    Z = np.zeros((prob.nz, prob.S))
    Z[0:nq, :K] = motion.q.T - (p[1] * ab if prob.manifold.flat else 0.0)
    Z[nq : nq + nv, :K] = motion.qd.T - p[0] * ab
    Z[nq + nv : nq + 2 * nv, :K] = ab
    ch = task.character
    u = np.asarray(motion.tau, float)[:, np.array(ch.actuated)].T
    mi = 0
    for k, m in enumerate(ch.muscles):
        if m is not None:
            u[k] = motion.muscle_rest[:, mi]
            mi += 1
    Z[prob.tau_slice, :K] = u
    if prob.contact_points:
        order = [list(motion.contact_name).index(n) for n in prob.contact_points]
        Z[prob.lam_slice, :K] = np.asarray(motion.contact_force, float)[:, order, :].reshape(K, -1).T
    for k in prob.tr.free_end_samples():  # nor are the forces reported there
        Z[prob.tau_slice, k] = 0.0
    if prob.time_index is not None:
        Z[prob.time_index, :K] = t
        Z[prob.time_index + 1, :K] = hm
        Z[prob.time_index + 2, :K] = hp
    v_last = Z[nq : nq + nv, K - 1] + ab[:, K - 1]
    Z[0:nq, K] = prob.manifold.integrate_np(Z[0:nq, K - 1], h * v_last)
    Z[nq : nq + nv, K] = v_last
    return prob.residuals(prob.nlp.flat(Z))
