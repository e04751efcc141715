"""From a task to a stage-structured NLP: one small CasADi function per stage kind.

The order in which blocks are added is the order of the constraint rows within a stage (the
chain, timing, unit quaternions, dynamics, contacts, impacts, poses, points, point velocities,
periodicity, bounds, levels, force limits, then the objective): keep it, the solvers' iterates
depend on it.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from spacetime.dynamics import actuator_force_expr, generalized_force_expr, inverse_dynamics_expr
from spacetime.dynamics.manifold import manifold_of
from spacetime.formulation import guess, inspection
from spacetime.formulation.constraints import CONSTRAINTS, model_limits
from spacetime.formulation.contacts import add_contacts
from spacetime.formulation.impacts import add_impacts
from spacetime.formulation.objectives import EVENTS, INTEGRANDS, function_name
from spacetime.formulation.periodic import add_periodic
from spacetime.formulation.residuals import residuals, stages_of_motion
from spacetime.formulation.symbols import StageSymbols
from spacetime.formulation.timing import add_timing
from spacetime.nlp.numeric import Batch
from spacetime.nlp.stage_nlp import Block, StageNLP
from spacetime.task import Task
from spacetime.transcription import REPRESENTATIONS, make_transcription


class Problem:
    """A task transcribed: the stage NLP plus what is needed to read a motion back out of it.

    Stage variables z (nz,) = (c, v, ā) of the chain (nq + 2 nv), the actuators' controls (nu),
    the contact points' world forces (3 per point ever in contact), where a contact begins with an
    impact their impulses (3 per point), and under free timing (t_k, h_{k−1}, h_k); see
    docs/theory.md."""

    def __init__(self, task: Task, representation: str = "fd", stage_local: bool = False, compile_kernels=None):
        """``stage_local``: write every constraint on one stage's variables where the
        representation allows (contact sticking through the chain link), the form FATROP needs.
        The same constraints; IPOPT keeps the two-stage form, on which its iterates were measured
        (the humanoid's jump lands in another optimum with the one-stage form)."""
        self.task, self.representation, self.stage_local = task, representation, stage_local
        self._layout(task, compile_kernels)
        s = StageSymbols(self)
        self._readers(s)
        self._chain(s)
        self._dynamics(s)
        if self.contact_points:
            add_contacts(self, s)
            add_impacts(self, s)
        for c in [*task.poses, *task.points, *task.point_velocities]:
            CONSTRAINTS[type(c)](self, c, s)
        if task.periodic_map is not None:
            add_periodic(self, task.periodic_map, s)
        # bounds over the whole motion: the task's, and the character's joint and torque limits
        for c in [*task.bounds, *model_limits(self.character), *task.levels, *task.force_limits]:
            CONSTRAINTS[type(c)](self, c, s)
        for o in task.objectives:
            self._objective(o, s)
        self.nlp.build()

    def _layout(self, task, compile_kernels) -> None:
        """Sizes and slices of the stage variables, the representation, the empty NLP."""
        ch = self.character = task.character
        self.manifold = manifold_of(ch)
        self.nq, self.nv, self.nu = nq, nv, nu = ch.nq, ch.nv, ch.nu
        # every point that is ever in contact carries a world force (3,) at every stage
        self.contact_points = list(dict.fromkeys(p for ph in task.contacts for p in ph.points))
        chain = REPRESENTATIONS.get(self.representation, "representation").chain_size_for(nq, nv, nu)
        n_forces = chain + nu + 3 * len(self.contact_points)
        # plastic impacts: every contact point's impulse (3,) at every stage (zero but at the impacts)
        impacts = tuple(ph.start for ph in task.contacts if ph.impact)
        n_impulses = 3 * len(self.contact_points) if impacts else 0
        self.impulse_slice = slice(n_forces, n_forces + n_impulses) if impacts else None
        # free timing: (t_k, h_{k−1}, h_k) after the forces
        self.time_index = n_forces + n_impulses if task.timing is not None else None
        self.nz = n_forces + n_impulses + (3 if task.timing is not None else 0)
        self.tr = make_transcription(
            self.representation,
            nq,
            task.steps,
            task.duration,
            self.manifold,
            time_index=self.time_index,
            nu=nu,
            impacts=impacts,
        )
        self.K = self.tr.K
        self.S = self.K + 1
        self.tau_slice = slice(self.tr.chain_size, self.tr.chain_size + nu)  # the actuators' controls
        self.lam_slice = slice(self.tr.chain_size + nu, n_forces)  # the contact forces, 3 a point
        self.controls = slice(self.tr.accelerations.start, n_forces)  # ā, then the controls and forces
        self.nlp = StageNLP(self.nz, self.S, terminal=self.tr.nx, compile_kernels=compile_kernels)
        self.sample_params = self.tr.sample_params()

    def _readers(self, s: StageSymbols) -> None:
        """The functions that read a motion off the stage variables."""
        self.pts_fn = ca.Function("points", [s.z, s.p2], [ca.horzcat(*s.pts) if s.pts else ca.SX(3, 0)])
        times = s.z[self.time_index] if self.time_index is not None else ca.SX(0)
        self.kin_fn = ca.Function("kinematics", [s.z, s.p2], [s.q, s.qd, s.qdd, s.tau, s.z[self.tau_slice], times])
        self._kin_batch = None

    def _chain(self, s: StageSymbols) -> None:
        """The chain's links, the ends without unknown accelerations, free timing, and unit
        quaternions turned at most a quarter turn a step."""
        nlp, tr, nq = self.nlp, self.tr, self.nq
        for name, defect, stages, chain in tr.link_blocks(s.z, s.zn):
            fn = ca.Function(name, [s.z, s.zn, s.none], [defect])
            nlp.add(Block(name, fn, stages, np.zeros((0, len(stages))), 0.0, 0.0, chain=chain))
        for part, stages in tr.unused():
            nlp.lbx[part, stages] = 0.0
            nlp.ubx[part, stages] = 0.0
        for k in tr.free_end_samples():
            nlp.lbx[self.controls, k] = 0.0
            nlp.ubx[self.controls, k] = 0.0
        if self.task.timing is not None:
            add_timing(self, s)
        quats = self.manifold.quats
        if not quats:
            return
        # quaternions start on the unit sphere; the chain's rotations keep them there
        unit = ca.vertcat(*[ca.sumsqr(s.z[iq : iq + 4]) - 1 for iq, _ in quats])
        nlp.add(
            Block("unit_quaternion", ca.Function("unit", [s.z, s.zn, s.none], [unit]), [0], np.zeros((0, 1)), 0.0, 0.0)
        )
        # and each step turns a rotation by exp(h ω): past half a turn per step the grid no longer
        # resolves it (at |h ω| = 2π it is no turn at all, yet ω enters the dynamics). Measured:
        # the humanoid's jump without this bound "solved" with shoulders at 210 rad/s, 4 rad a
        # step. So |h ω_i| ≤ π / (2√3) on every component: at most a quarter turn per step
        timing = self.task.timing
        h_max = tr.h if timing is None else timing.max_fraction * tr.h
        w_max = np.pi / (2 * np.sqrt(3) * h_max)
        for _, iv in quats:
            nlp.lbx[nq + iv : nq + iv + 3, :] = -w_max
            nlp.ubx[nq + iv : nq + iv + 3, :] = w_max

    def _dynamics(self, s: StageSymbols) -> None:
        """ID(q, q̇, q̈) − B τ − Σ Jᵀ λ = 0 at every sample where the representation enforces it."""
        ch = self.character
        self.dynamics_samples = ds = self.tr.dynamics_samples()
        dyn = inverse_dynamics_expr(ch, s.q, s.qd, s.qdd) - generalized_force_expr(ch, s.tau) - s.ext
        fn = ca.Function("dynamics", [s.z, s.zn, s.p2], [dyn])
        self.nlp.add(Block("dynamics", fn, ds, self.sample_params[:, ds], 0.0, 0.0))

    def _objective(self, o, s: StageSymbols) -> None:
        """One objective term: its events, or its integrand summed by the representation's rule."""
        if not o.term.is_integral:
            EVENTS[type(o.term)](self, o, s.z, s.zn, s.p2)
            return
        L = INTEGRANDS[type(o.term)]
        ch, tr, K = self.character, self.tr, self.K
        weights = tr.sample_weights()
        if weights is None:  # interval by interval (the B-spline's Simpson rule)
            factor, nodes = tr.interval_rule()
            total = 0
            for u, w in nodes:
                qq, qqd, qqdd, tau = self._interval_node(s, u)
                total = total + w * L(o.term, qq, qqd, qqdd, tau, ch)
            fn = ca.Function(function_name(o.name), [s.z, s.zn, s.none], [o.weight * factor * total])
            self.nlp.add(Block(o.name, fn, np.arange(K - 1), np.zeros((0, K - 1)), objective=True))
            return
        ps = ca.SX.sym("ps", 3 if self.task.timing is None else 4)  # α, β, then the quadrature weight(s)
        qs, qds, qdds = tr.kinematics(s.z, ps[0:2])
        if self.task.timing is not None:  # sample k weighs a_k h_{k−1} + b_k h_k
            hm, hp = tr.steps_of(s.z)
            weight_expr, weight_par = ps[2] * hm + ps[3] * hp, tr.step_weights()
        else:
            weight_expr, weight_par = ps[2], weights[None, :]
        expr = weight_expr * o.weight * L(o.term, qs, qds, qdds, s.act(s.z, ps[0:2]), ch)
        fn = ca.Function(function_name(o.name), [s.z, s.zn, ps], [expr])
        self.nlp.add(Block(o.name, fn, np.arange(K), np.vstack([self.sample_params, weight_par]), objective=True))

    def _interval_node(self, s: StageSymbols, u: float):
        """(q, q̇, q̈, τ) at t = (k + u) h: the knots' own readings at u = 0 and 1, the
        representation's between them; the controls are linear between the knots."""
        p0 = ca.DM(self.sample_params[:, 0])
        if u == 0.0:
            return (*self.tr.kinematics(s.z, p0), s.act(s.z, p0))
        if u == 1.0:
            return (*self.tr.kinematics(s.zn, p0), s.act(s.zn, p0))
        qq, qqd, qqdd = self.tr.kinematics_between(s.z, s.zn, u)
        uu = (1 - u) * s.z[self.tau_slice] + u * s.zn[self.tau_slice]
        return qq, qqd, qqdd, actuator_force_expr(self.character, uu, qq, qqd)

    # ------------------------------------------------------------ decision vector
    def stage_matrix(self, w) -> np.ndarray:
        return self.nlp.unflat(w)

    def initial_guess(self) -> np.ndarray:
        """Keyframes interpolated in time, forces that hold the character against gravity."""
        return guess.initial_guess(self)

    def guess_from_motion(self, motion) -> np.ndarray:
        """Stage variables from a motion of the same task on any grid."""
        return guess.guess_from_motion(self, motion)

    def kinematics(self, Z: np.ndarray) -> dict:
        """q, q̇, q̈ (K, nq) at the samples from a stage matrix (nz, S)."""
        K = self.K
        if self._kin_batch is None:
            self._kin_batch = Batch(self.kin_fn, K)
        out = self._kin_batch(np.ascontiguousarray(Z[:, :K].T), np.ascontiguousarray(self.sample_params.T))
        kin = dict(zip(("q", "qd", "qdd", "tau", "u", "t"), out))
        kin["t"] = kin["t"].ravel() if self.time_index is not None else self.tr.times
        kin["q"] = self.character.normalized(kin["q"]) if self.manifold.quats else kin["q"]
        kin["qdd"] = self.tr.reported_accelerations(kin["qdd"])
        return kin

    # ---------------------------------------------------------------- residuals, inspection
    def residuals(self, w) -> dict:
        """Unscaled residuals: dynamics (N or N·m), every other constraint and bound."""
        return residuals(self, w)

    def jacobian_pattern(self) -> inspection.JacobianPattern:
        return inspection.jacobian_pattern(self)

    def check_derivatives(self, points: int = 3, seed: int = 0, eps: float = 1e-6) -> inspection.DerivativeCheck:
        """Exact Jacobian, gradient and Hessian-vector products against central differences."""
        return inspection.check_derivatives(self, points=points, seed=seed, eps=eps)


def build_problem(task: Task, representation: str = "fd") -> Problem:
    return Problem(task, representation)


def constraint_residuals(task: Task, motion, representation: str, problem: Problem | None = None) -> dict:
    """The task's own residuals (poses, bounds, limits, dynamics) re-evaluated on a motion's arrays,
    rebuilt into the representation's stage variables; see ``Problem.residuals``. ``problem``, when
    given, is ``Problem(task, representation)`` already built."""
    problem = Problem(task, representation) if problem is None else problem
    return problem.residuals(problem.nlp.flat(stages_of_motion(problem, motion)))
