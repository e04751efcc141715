"""Task → problem → solver → Motion, with the status the output contract defines."""

from __future__ import annotations

import time

import numpy as np

from spacetime.dynamics import inverse_dynamics
from spacetime.errors import SolverError, TaskError
from spacetime.model import to_mjcf
from spacetime.motion import Motion
from spacetime.solve.problem import Problem
from spacetime.solve.solvers import SOLVERS, least_violation, run_solver

TOLERANCE = 1e-6  # the contract's bound on every residual, unscaled


def solve_task(
    task,
    solver: str = "ipopt",
    representation: str = "fd",
    max_iterations: int = 1000,
    tolerance: float = 1e-9,
    guess: Motion | None = None,
    progress=None,
    solver_options: dict | None = None,
    refine: bool | None = None,
    residuals: bool | None = None,
    compile: bool = False,
) -> Motion:
    """Solve a task; see ``Task.solve``. Never raises for a failed solve: the Motion's status
    says why, and its arrays hold the solver's last iterate.

    Two continuations give robust starts (each counted in the summary's iterations):

    * ``refine`` (default: on for tasks with contacts and at least REFINE_FROM steps, and for
      free-floating 3D characters with contacts from 2·MIN_COARSE steps): solve the task on a
      coarse grid first (about 100 steps, or a quarter of the steps for a 3D character, where every
      constraint time is still a sample) and start from that motion, resampled. On fine grids a start from keyframes alone
      takes several times the iterations and can settle in a poorer optimum (luxo-jump, N = 400).
    * ``residuals`` (default: first for free-floating 3D characters with contacts, else only
      when the direct solve fails): solve with every joint actuated, the root's "residual" forces penalized
      (RESIDUAL_WEIGHT × their effort), then from that motion without them. The humanoid's jump
      stalls from keyframes alone and converges this way."""
    if solver not in SOLVER_CHOICES:
        raise TaskError(f"unknown solver {solver!r}; choose one of " + ", ".join(SOLVER_CHOICES), "solver")
    if not task.objectives:
        raise TaskError("the task has no objective; add one, e.g. task.minimize(spacetime.effort())", "objective")
    opts = dict(
        representation=representation,
        max_iterations=max_iterations,
        tolerance=tolerance,
        progress=progress,
        solver_options=solver_options,
        compile=compile,
    )
    if solver == "auto":  # the rest of the solve, continuation included, runs the chosen one
        chosen, reason = choose_solver(task)
        kw = dict(opts, guess=guess, refine=refine, residuals=residuals)
        choice = {"requested": "auto", "chosen": chosen, "reason": reason}
        try:
            motion = solve_task(task, solver=chosen, **kw)
        except SolverError as e:  # the NLP is not what its task's kind promised: IPOPT takes it
            if chosen == "ipopt":
                raise
            motion, why = None, str(e)
        if motion is not None and (motion.solved or chosen == "ipopt"):
            motion.summary["solver_choice"] = choice
            return motion
        # "direct" is one exact step of a QP: when it fails (a singular KKT system, redundant
        # constraints) IPOPT, which regularizes, solves the task
        why = why if motion is None else motion.summary.get("reason", motion.status)
        fallback = solve_task(task, solver="ipopt", **kw)
        choice["fallback"] = {"solver": "ipopt", "because": f"{chosen} did not solve the task: {why}"}
        fallback.summary["solver_choice"] = choice
        if motion is not None:  # the contract counts every iteration, the failed attempt's too
            fallback.summary.setdefault("continuation", []).insert(
                0, _stage_entry(f"{chosen} (auto's first choice)", motion)
            )
            fallback.summary["iterations"] += motion.summary["iterations"]
        return fallback
    opts["solver"] = solver
    stages = []
    floating = _floating_on_contacts(task)
    auto = (task.steps >= REFINE_FROM and bool(task.contacts)) or (floating and task.steps >= 2 * MIN_COARSE)
    if guess is None and (refine if refine is not None else auto):
        # a free-floating 3D character goes to a quarter of its grid, down to MIN_COARSE steps, and
        # the refinement runs IPOPT's adaptive barrier (see _solve_once). Measured on the humanoid's
        # jump (60 steps; from keyframes alone it did not converge in 25 min): 15 → 60 steps 427-454
        # iterations, 45-51 s, J = 1 138-1 147 (with the monotone barrier 602 iterations, 82 s,
        # J = 1 143); 15 → 30 → 60, both refinements adaptive, 545-600 iterations, 60-69 s
        target = max(MIN_COARSE, task.steps // 4) if floating else COARSE_STEPS
        coarse_steps = _coarse_steps(task, representation, target)
        if coarse_steps is not None:  # solve on a coarse grid first; its motion is the start here
            coarse = solve_task(
                task.with_steps(coarse_steps), **opts, refine=None if floating else False, residuals=residuals
            )
            stages.append((f"coarse grid, {coarse_steps} steps", coarse))
            if coarse.solved:
                guess = coarse
    helped = _residual_task(task)
    first = residuals if residuals is not None else (guess is None and floating)
    motion = None
    if not (first and helped is not None and guess is None):
        motion = _solve_once(task, guess=guess, **opts)
    if helped is not None and (motion is None or (not motion.solved and residuals is not False)):
        if motion is not None:
            stages.append(("direct", motion))
        start = _solve_once(helped, guess=guess, **opts)
        stages.append(("root residuals", start))
        motion = _solve_once(task, guess=start, **opts)
    if stages:  # the contract counts every iteration, continuation included
        motion.summary["continuation"] = [_stage_entry(name, m) for name, m in stages]
        motion.summary["iterations"] += sum(m.summary["iterations"] for _, m in stages)
    return motion


def _stage_entry(name: str, m: Motion) -> dict:
    """A continuation stage as ``summary.json`` lists it."""
    return {
        "stage": name,
        "steps": m.summary["steps"],
        "status": m.status,
        "iterations": m.summary["iterations"],
        # its own continuation included (a coarse grid's root-residual stage)
        "seconds": m.summary["build_seconds"]
        + m.summary["solve_seconds"]
        + sum(c["seconds"] for c in m.summary.get("continuation", [])),
    }


SOLVER_CHOICES = (*SOLVERS, "auto")
# from this many steps "auto" takes an equality-constrained QP to the direct KKT step (measured end
# to end on P1, best of six interleaved runs: direct 1.45 / 1.43 / 1.47 s at N = 3 000 / 5 000 /
# 10 000, IPOPT 1.13 / 1.34 / 1.89 s; below, SciPy's import is most of the direct step's time)
DIRECT_FROM = 5000


def choose_solver(task) -> tuple[str, str]:
    """The solver ``solver="auto"`` runs for this task, and why: the one measured fastest end to
    end (``spacetime bench``) on tasks of its kind, to an optimum at least as good.

    Measured on this project's reference problems (2 cores):
    * Equality-constrained QPs (P1, the particle with poses, points and prescribed velocities):
      "direct", one factorization of the KKT system on the stage-ordered NLP, which never builds
      the NLP's CasADi graph (P1, N = 100 000: 1.6–2.1 s end to end against IPOPT's 5–7 s, the same
      motion), from DIRECT_FROM steps; below, IPOPT's one iteration is faster end to end. QPs with
      inequalities: one IPOPT iteration; FATROP's CasADi front end first
      expands and differentiates the whole NLP itself (P1, N = 1 000: 1.7 s of setup against 0.04 s).
    * Nonlinear chains FATROP can take (every constraint on one stage): luxo-jump, N = 100, IPOPT
      67 iterations, 0.8 s, J = 22.77; FATROP 220 iterations, 1.6 s + 1.3 s setup, J = 23.30 (a
      poorer optimum); at N = 1 000 FATROP takes minutes where IPOPT takes 6 s.
    * Constraints that tie stages together (contact sticking in its two-stage form, periodic
      gaits, free timing): only IPOPT and SQP take them, and IPOPT is the faster.
    SQP (CasADi's sqpmethod with a dense-active-set QP) is slower than IPOPT from N ≈ 1 000."""
    problem_kind = _kind(task)
    if problem_kind == "qp" and _equality_qp(task):
        if task.steps >= DIRECT_FROM:
            return "direct", (
                "an equality-constrained QP (the particle with quadratic objectives and no inequalities): "
                "one factorization of its KKT system, without building the NLP's graph (P1, N = 100 000: "
                "3.6 s end to end against 14 s with IPOPT; N = 10 000: 1.5 against 1.9 s)"
            )
        return "ipopt", (
            f"an equality-constrained QP of fewer than {DIRECT_FROM} steps: IPOPT solves it in one "
            "iteration, and the direct step's SciPy import costs more than it saves (end to end, P1: "
            "0.9 against 1.2 s at N = 100, 1.1 against 1.5 s at N = 3 000)"
        )
    reasons = {
        "qp": "linear dynamics (the particle): IPOPT solves the QP of an effort objective in one "
        "iteration, and FATROP's setup alone costs more (measured on P1)",
        "coupled": "constraints tie stages together (periodic gait or free timing): FATROP cannot "
        "take them, and IPOPT is faster than SQP",
        "chain": "a nonlinear chain: IPOPT was measured faster end to end than FATROP, and to a better "
        "optimum (luxo-jump, N = 100: 0.8 s, J = 22.77 against 2.9 s, J = 23.30)",
    }
    return "ipopt", reasons[problem_kind]


def _kind(task) -> str:
    """ "qp", "coupled" (constraints across stages) or "chain", read off the task (building the
    problem to ask it would double the setup time)."""
    from spacetime.model.character import Particle

    if isinstance(task.character, Particle) and not task.contacts:
        return "qp"  # m q̈ = f is linear, and the particle's objectives are quadratic
    if task.periodic_map is not None or task.timing is not None:
        return "coupled"
    return "chain"


def _equality_qp(task) -> bool:
    """A particle task whose NLP has only equality constraints and a quadratic objective (what the
    "direct" solver takes; it checks the NLP itself again)."""
    return (
        not task.bounds
        and not task.force_limits
        and not task.levels
        and task.timing is None
        and task.periodic_map is None
        and not any(c.above for c in task.points)
        and all(lo == hi for c in task.point_velocities for lo, hi in zip(c.lower, c.upper))
        and all(o.term.kind in ("effort", "acceleration") for o in task.objectives)
    )


RESIDUAL_WEIGHT = 10.0


def _floating_on_contacts(task) -> bool:
    """A free-floating 3D character (a free root joint) with contact phases: the tasks whose
    continuation starts with root residuals and whose refinement runs the adaptive barrier."""
    return any(j.type == "free" for j in getattr(task.character, "joints", ())) and bool(task.contacts)


def _residual_task(task):
    """The task with every joint actuated and the new (root) actuators' effort penalized, or None
    when the character has no unactuated joint to help."""
    ch = task.character
    if not hasattr(ch, "with_all_actuated") or ch.nu == ch.nv or ch.muscle_dofs:
        return None
    from spacetime.task import effort

    full = ch.with_all_actuated()
    extra = [d for d in full.actuated_dofs if d not in ch.actuated_dofs]
    t = task.with_steps(task.steps)
    t.character = full
    t.objectives = []
    for o in task.objectives:  # the task's own effort stays over its own actuators
        term = effort(ch.actuated_dofs) if o.term.kind == "effort" and o.term.dofs is None else o.term
        t.minimize(term, o.weight, o.name)
    t.minimize(effort(extra), RESIDUAL_WEIGHT, "root_residuals")
    return t


def _solve_once(
    task, solver, representation, max_iterations, tolerance, guess, progress, solver_options, compile=False
) -> Motion:
    t0 = time.perf_counter()
    compiler = None
    if compile:
        from spacetime.solve.compiled import Compiler

        compiler = Compiler()
    problem = Problem(task, representation, stage_local=solver == "fatrop", compile_kernels=compiler)
    lam_g0 = lam_x0 = None
    w = (guess.solution or {}).get("w") if guess is not None else None
    if guess is None and solver == "direct":  # one exact step of a QP: the start is immaterial
        w0 = np.zeros(problem.nlp.nw)
    elif guess is None:
        w0 = problem.initial_guess()
    elif guess.q.shape[0] == problem.K and w is not None and w.size == problem.nlp.nw:
        w0, lam_g0, lam_x0 = _warm(problem, guess)
    else:
        w0 = problem.guess_from_motion(guess)
        if solver == "ipopt" and _floating_on_contacts(task):
            # a refinement of a 3D character: the resampled start is off its dynamics where contact
            # begins and ends (the humanoid's jump: 1 700 N at take-off and landing). The monotone
            # barrier regains feasibility at 7× the objective and then descends at μ = 0.01 for
            # most of the solve; the adaptive one (measured, 60 steps from a 15-step optimum:
            # 153-179 iterations against 327) takes the same path down faster — from another
            # 15-step optimum 293 against 397: the iteration path stays that sensitive.
            # On luxo's refinements it gained nothing (luxo-jump, N = 400: 42 fine iterations
            # against 29) or found poorer optima (luxo-hurdle, N = 400: J = 70 against 42), so it
            # is kept to 3D characters
            solver_options = {"ipopt.mu_strategy": "adaptive", **(solver_options or {})}
    t1 = time.perf_counter()
    res = run_solver(
        problem,
        solver,
        w0=w0,
        lam_g0=lam_g0,
        lam_x0=lam_x0,
        max_iterations=max_iterations,
        tolerance=tolerance,
        progress=progress,
        solver_options=solver_options,
    )
    motion = make_motion(problem, res, solver, build_seconds=t1 - t0 + res.setup_seconds)
    if compiler is not None:  # build_seconds includes the compile time
        motion.summary["compiled_kernels"] = {
            "compiled": compiler.compiled,
            "reused": compiler.reused,
            "interpreted": compiler.interpreted,
            "seconds": compiler.seconds,
            "cache": str(compiler.dir),
        }
    # (not after "direct": its one step fails only on a singular KKT matrix, which its message names
    # — redundant or contradictory constraints — and under "auto" IPOPT then solves the task)
    if (
        solver != "direct"
        and motion.status in ("iteration_limit", "not_converged", "diverged")
        and (
            motion.summary["max_constraint_violation"] > TOLERANCE
            or motion.summary["max_dynamics_residual"] > TOLERANCE
        )
    ):
        _diagnose(problem, res, motion)
    return motion


REFINE_FROM = 200  # steps from which a contact task is first solved on a coarse grid
COARSE_STEPS = 100
MIN_COARSE = 15


def _coarse_steps(task, representation: str, target: int = COARSE_STEPS) -> int | None:
    """The coarse grid: the number of steps nearest ``target`` (at most half the task's) on
    which every time of the task is still a sample time; None when there is none."""
    times = [c.time for c in task.poses + task.points + task.point_velocities]
    times += [t for ph in task.contacts for t in (ph.start, ph.end)]
    if task.timing is not None:
        times += list(task.timing.breaks)
    best = None
    for n in range(min(target, task.steps // 2), min(MIN_COARSE, 10) - 1, -1):
        h = task.duration / n
        if all(abs(t / h - round(t / h)) < 1e-6 for t in times):
            best = n
            break
    return best


def _diagnose(problem: Problem, res, motion: Motion) -> None:
    """A failed solve that ends infeasible: is there any motion that meets the constraints?"""
    t = time.perf_counter()
    # never much longer than the solve itself took
    found = least_violation(problem, res.w, max_seconds=max(5.0, res.solve_seconds))
    motion.summary["diagnosis_seconds"] = time.perf_counter() - t
    if found is None:
        return
    total, per_row = found
    if total > 10 * TOLERANCE:  # no motion comes within the contract's tolerance
        kinds = np.empty(problem.nlp.ng, dtype=object)
        stage = np.zeros(problem.nlp.ng, dtype=np.int64)
        for b in problem.nlp.cons:
            kinds[b.rows] = b.name
            stage[b.rows] = b.stages[None, :]
        worst = int(np.argmax(per_row))
        t_worst = min(stage[worst], problem.K - 1) * problem.tr.h
        motion.summary["status"] = "infeasible"
        motion.summary["least_violation"] = total
        motion.summary["reason"] = (
            f"no motion meets every constraint: the closest any motion comes leaves a violation of "
            f"{total:.4g}, largest at the {kinds[worst]} constraint near t = {t_worst:.4g} s; "
            f"the solver itself stopped with {res.message}. Relax a bound or a limit."
        )


def _warm(problem: Problem, guess: Motion):
    sol = guess.solution or {}
    w = sol.get("w")
    if w is not None and w.size == problem.nlp.nw:
        lg = sol.get("lam_g")
        return w, (lg if lg is not None and lg.size == problem.nlp.ng else None), sol.get("lam_x")
    raise TaskError(
        "the guess motion was solved on another grid or character; re-solve it with the same steps and representation",
        "guess",
    )


def make_motion(problem: Problem, res, solver: str, build_seconds: float) -> Motion:
    task, ch = problem.task, problem.character
    Z = problem.stage_matrix(res.w)
    kin = problem.kinematics(Z)
    K = problem.K
    tau = np.zeros((K, ch.nv))
    act = np.array(ch.actuated)
    tau[:, act] = kin["tau"]
    muscle_cols = [k for k, m in enumerate(ch.muscles) if m is not None]
    muscle_rest = kin["u"][:, muscle_cols]
    enforced = np.zeros(K, dtype=bool)
    enforced[problem.dynamics_samples] = True
    if not enforced.all():  # ends without dynamics: the force of the one-sided values
        need = inverse_dynamics(ch, kin["q"][~enforced], kin["qd"][~enforced], kin["qdd"][~enforced])
        tau[~enforced] = np.where(act, need, 0.0)
        for c, k in enumerate(muscle_cols):  # and the rest angle whose spring gives that torque
            ks, kd = ch.muscles[k]
            j = np.flatnonzero(act)[k]
            sel = ~enforced
            muscle_rest[sel, c] = kin["q"][sel, j] + (tau[sel, j] + kd * kin["qd"][sel, j]) / ks
    resid = problem.residuals(res.w)
    ok = res.success and resid["max_dynamics_residual"] <= TOLERANCE and resid["max_constraint_violation"] <= TOLERANCE
    status = "solved" if ok else (res.outcome if res.outcome != "solved" else "not_converged")
    summary = {
        "status": status,
        "solver": solver,
        "solver_status": res.message,
        "representation": problem.representation,
        "iterations": res.iterations,
        "objective": resid["objective"],
        "objective_terms": resid["objective_terms"],
        "max_dynamics_residual": resid["max_dynamics_residual"],
        "max_constraint_violation": resid["max_constraint_violation"],
        "constraint_violation_by_kind": resid["constraint_violation_by_kind"],
        "build_seconds": build_seconds,
        "solve_seconds": res.solve_seconds,
        # where the solve time went: NLP function evaluations vs the solver's own work (linear
        # algebra); None when the solver keeps no timers
        "function_seconds": res.function_seconds,
        "steps": task.steps,
        "duration": float(kin["t"][-1]),
        "nq": ch.nq,
        "nv": ch.nv,
        "character": ch.name,
        "task": task.name,
        "variables": problem.nlp.nw,
        "constraints": problem.nlp.ng,
        "log": res.log,
    }
    if not res.log:
        summary["log_note"] = f"{solver} reports no per-iteration values through CasADi"
    if status != "solved":
        summary["reason"] = _reason(status, res, resid)
    C = len(problem.contact_points)
    contact_point = np.zeros((K, C, 3))
    contact_force = np.zeros((K, C, 3))
    contact_body = []
    if C:
        pts = np.asarray(problem.pts_fn.map(K)(Z[:, :K], problem.sample_params))  # (3, C·K)
        contact_point = pts.reshape(3, C, K, order="F").transpose(2, 1, 0)
        contact_force = Z[problem.lam_slice, :K].T.reshape(K, C, 3)
        contact_body = [ch.bodies[ch.point(n)[0]].name for n in problem.contact_points]
    return Motion(
        t=kin["t"],
        q=kin["q"],
        qd=kin["qd"],
        qdd=kin["qdd"],
        tau=tau,
        dynamics_enforced=enforced,
        muscle_rest=muscle_rest,
        muscle_name=np.array(ch.muscle_dofs, dtype=str),
        contact_name=np.array(problem.contact_points, dtype=str),
        contact_body=np.array(contact_body, dtype=str),
        contact_point=contact_point,
        contact_force=contact_force,
        coord_names=np.array(ch.coord_names),
        dof_names=np.array(ch.dof_names),
        summary=summary,
        model_xml=to_mjcf(ch),
        task=task,
        solution={"w": res.w, "lam_g": res.lam_g, "lam_x": res.lam_x},
    )


def _reason(status: str, res, resid) -> str:
    worst = max(resid["constraint_violation_by_kind"].items(), key=lambda kv: kv[1], default=("none", 0.0))
    detail = (
        f"largest dynamics residual {resid['max_dynamics_residual']:.2e}, "
        f"largest constraint violation {worst[1]:.2e} ({worst[0]})"
    )
    if status == "infeasible":
        return f"the solver found no motion that meets every constraint ({res.message}); {detail}"
    if status == "iteration_limit":
        return f"stopped at the iteration limit after {res.iterations} iterations ({res.message}); {detail}"
    if status == "diverged":
        return f"the iterates diverged ({res.message}); {detail}"
    if res.success:
        return f"the solver reported success but the residuals exceed {TOLERANCE:g}: {detail}"
    return f"the solver stopped without converging ({res.message}); {detail}"
