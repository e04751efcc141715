"""Task → problem → solver → Motion, with the status the output contract defines."""

from __future__ import annotations

import numbers
import signal
import time
from dataclasses import dataclass

from spacetime.core import interrupt
from spacetime.core.errors import SolverError, TaskError
from spacetime.formulation import Problem
from spacetime.nlp.compiled import Compiler
from spacetime.pipeline import continuation as cont
from spacetime.pipeline import refinement as mesh
from spacetime.pipeline import size
from spacetime.pipeline.choice import choose_solver, solver_choices
from spacetime.pipeline.result import diagnose, make_motion, mark_interrupted, needs_diagnosis, timed_out
from spacetime.results import Motion
from spacetime.solvers import get_solver, run_solver


@dataclass
class _Options:
    """What every stage of a solve shares (continuation included)."""

    solver: str
    representation: str
    max_iterations: int
    tolerance: float
    progress: object
    solver_options: dict | None
    compile: bool
    built: dict  # {id(task): (problem, compiler, seconds)}: problems already built, to reuse
    last: Motion | None = None  # the last stage's motion (what an interrupt keeps)
    best: Motion | None = None  # the last stage that converged (what a stop mid-stage keeps instead)
    memory_check: bool = True  # refuse a grid whose solve would not fit in memory (pipeline.size)
    time_limit: float | None = None  # s: the solve's wall-time limit, which is then refinement's budget
    warm_newton: bool = True  # a start with multipliers: the active-set Newton method first
    # (motion, problem, solver result) of the last failed solve, whose diagnosis waits until it is
    # known whether its motion is the one returned (``_solve``)
    undiagnosed: tuple | None = None


def solve_task(
    task,
    solver: str = "ipopt",
    representation: str = "auto",
    max_iterations: int = 1000,
    tolerance: float = 1e-9,
    guess: Motion | None = None,
    progress=None,
    solver_options: dict | None = None,
    refine: bool | None = None,
    residuals: bool | None = None,
    compile: bool = False,
    announce=None,
    refinements: int | None = None,
    memory_check: bool = True,
    time_limit: float | None = None,
    warm_newton: bool = True,
) -> Motion:
    """Solve a task; see ``Task.solve``. Never raises for a failed solve: the Motion's status
    says why, and its arrays hold the solver's last iterate. ``announce``: called with the name
    of the solver that runs ("ipopt (auto)") once it is known.

    Two continuations give robust starts (each counted in the summary's iterations):

    * ``refine`` (default: on for tasks with contacts and at least REFINE_FROM steps, and for
      free-floating 3D characters with contacts from 2·MIN_COARSE steps): solve the task on a
      coarse grid first (about 100 steps, or a quarter of the steps for a 3D character, where every
      constraint time is still a sample) and start from that motion, resampled. On fine grids a start from keyframes alone
      takes several times the iterations and can settle in a poorer optimum (luxo-jump, N = 400).
    * ``residuals`` (default: first for free-floating 3D characters with contacts, else only
      when the direct solve fails): solve with every joint actuated, the root's "residual" forces penalized
      (RESIDUAL_WEIGHT × their effort), then from that motion without them. The humanoid's jump
      stalls from keyframes alone and converges this way.

    Then the replay (``pipeline.refinement``): a motion that does not replay is "unresolved", and
    is re-solved on twice the steps, warm, up to ``refinements`` times (default REFINEMENTS; 0:
    the first grid's verdict).

    ``memory_check``: refuse (TaskError, field "steps") a task whose solve would not fit in the
    memory available (``pipeline.size``'s estimate), and refine no further than what fits.

    ``warm_newton`` (default on): a start from a motion solved on the same grid (``guess`` with
    its multipliers) is first re-solved by the active-set Newton method (``solvers.active_set``),
    then, if that does not converge, by ``solver`` from the same start; the summary's
    "warm_newton" records the attempt.

    ``time_limit`` (s of wall time): the solve stops there as on Ctrl-C, with status "timeout" and
    the best motion it has — the last stage that converged (a coarse grid's, a first phase's),
    else the solver's last iterate.

    Ctrl-C (SIGINT) or SIGTERM stops the solver at its next iteration and the solve there: the
    Motion's status is "interrupted" and its arrays the last iterate (``core.interrupt``); an
    interrupt before any solver has run raises ``core.interrupt.Interrupted``."""
    # (the representation is set once the task is checked: mesh.first_representation)
    opts = _Options(
        solver,
        "fd",
        max_iterations,
        tolerance,
        progress,
        solver_options,
        compile,
        {},
        memory_check=memory_check,
        time_limit=time_limit,
        warm_newton=warm_newton,
    )
    if time_limit is not None and (isinstance(time_limit, bool) or not 0 < time_limit < float("inf")):
        raise TaskError(f"must be a number of seconds above 0, got {time_limit!r}", "time_limit")
    with interrupt.stop_on_signals(), interrupt.time_limit(time_limit):
        try:
            motion = _solve_task(task, opts, representation, guess, refine, residuals, announce, refinements)
        except Exception:
            if not interrupt.requested():
                raise
            stopped = interrupt.Interrupted(interrupt.requested())
        except (interrupt.Interrupted, KeyboardInterrupt) as e:
            stopped = e if isinstance(e, interrupt.Interrupted) else interrupt.Interrupted()
        else:
            timed = motion.status == "interrupted" and motion.summary.get("signal") == "SIGALRM"
            if timed and opts.best is not None and motion is opts.last:
                # the time limit inside a stage: the last stage that converged is the better motion
                motion = mark_interrupted(opts.best, signal.SIGALRM, between=True)
            return _of_the_task(timed_out(motion, time_limit), task)
        if opts.last is None:
            raise stopped from None
        keep = opts.last
        if stopped.signum == signal.SIGALRM and keep.status == "interrupted" and opts.best is not None:
            keep = opts.best
        stopped_motion = mark_interrupted(keep, stopped.signum, between=keep.status != "interrupted")
        return _of_the_task(timed_out(stopped_motion, time_limit), task)


def _of_the_task(motion: Motion, task) -> Motion:
    """A motion stopped inside the root-residual stage names the user's task (on the stage's grid),
    not the stage's, whose extra root actuators no scene can say: its task.toml then reads back,
    and `spacetime check` grades it (failing it, as a motion with root forces should)."""
    stage = motion.task
    if stage is not None and stage is not task and any(o.name == "root_residuals" for o in stage.objectives):
        motion.task = task.with_steps(stage.steps)
        motion.task.solver_defaults = dict(stage.solver_defaults)
    return motion


def _solve_task(task, opts: _Options, representation, guess, refine, residuals, announce, refinements) -> Motion:
    solver = opts.solver
    if solver not in solver_choices():
        raise TaskError(f"unknown solver {solver!r}; choose one of " + ", ".join(solver_choices()), "solver")
    if solver == WARM_NEWTON and guess is None:
        raise TaskError(
            f'"{WARM_NEWTON}" re-solves from a nearby optimum: give guess= a motion solved on the same grid '
            '(or choose another solver, e.g. "ipopt")',
            "solver",
        )
    if not task.objectives:
        raise TaskError("the task has no objective; add one, e.g. task.minimize(spacetime.effort())", "objective")
    its = opts.max_iterations
    if isinstance(its, bool) or not isinstance(its, numbers.Integral) or its < 1:
        raise TaskError(f"must be a whole number of at least 1, got {its!r}", "max_iterations")
    tol = opts.tolerance
    if isinstance(tol, bool) or not isinstance(tol, numbers.Real) or not 0 < tol < 1:
        raise TaskError(f"must be a number between 0 and 1, got {tol!r}", "tolerance")
    limit = mesh.REFINEMENTS if refinements is None else int(refinements)
    if limit < 0:
        raise TaskError(f"refinements must be 0 (off) or more, got {refinements!r}", "refinements")
    opts.representation = mesh.first_representation(representation, task)
    if opts.memory_check:
        size.check(task, opts.representation)
    t0 = time.perf_counter()
    motion = _solve_grid(task, opts, guess, refine, residuals, announce)
    if motion.status == "interrupted":
        return motion
    grids = [mesh.entry(motion, time.perf_counter() - t0)]
    first = motion
    while nexts := mesh.next_grids(motion, representation, limit, len(grids) - 1):
        # fd did not converge: one solve on the same steps, started afresh (not from its last
        # iterate), outside the budget, which bounds the doublings
        retry = motion.status in mesh.RETRY
        if not retry and not mesh.within_budget(grids, opts.time_limit):
            motion.summary["reason"] += (
                f"; refinement stopped after {len(grids) - 1} of {limit}: the next grid would take the solve past "
                f"{mesh.budget(grids, opts.time_limit):.0f} s ("
                + ("its time limit" if opts.time_limit is not None else "give --time-limit to allow more")
                + "; or --steps to start finer)"
            )
            break
        if opts.memory_check:
            fit, say = size.fits(task, nexts[0][0], nexts[0][1])
            if not fit:
                motion.summary["reason"] += f"; refinement stopped: {say}"
                break
        t0 = time.perf_counter()
        opts.solver = solver
        finer_task = _takes(task, nexts, opts)
        if finer_task is None:
            break
        finer = _solve_grid(finer_task, opts, guess if retry else motion, refine if retry else False, residuals, None)
        if finer.status == "interrupted":
            finer.summary["iterations"] += motion.summary["iterations"]
            finer.summary["refinements"] = grids
            return finer
        grids.append(mesh.entry(finer, time.perf_counter() - t0))
        if finer.status not in ("solved", "unresolved") and motion.status in ("unresolved", *mesh.RETRY):
            # the finer grid's solve failed: keep the coarser motion (which met its equations, or is
            # fd's own failed solve when Hermite–Simpson was its retry)
            motion.summary["reason"] += (
                f"; on {finer.summary['steps']} steps ({finer.summary['representation']}) the solve ended "
                f"{finer.status}: {finer.summary.get('reason')}"
            )
            motion.summary["iterations"] += finer.summary["iterations"]
            break
        finer.summary["iterations"] += motion.summary["iterations"]
        motion = finer
    if len(grids) > 1 or first.status == "unresolved":
        motion.summary["refinements"] = grids
    if representation == "auto":
        motion.summary["representation_choice"] = {
            "requested": "auto",
            "chosen": motion.summary["representation"],
            "reason": mesh.choice_reason(first.status, grids),
        }
    return motion


def _takes(task, nexts, opts: _Options):
    """The task of the first (representation, steps) in ``nexts`` whose problem builds (it is kept
    for the solve), with ``opts.representation`` set to it; None when none does."""
    for rep, n in nexts:
        finer = task.with_steps(n)
        if rep == opts.representation:
            return finer
        if opts.solver != "auto" and get_solver(opts.solver).stage_local:
            continue  # (FATROP takes only explicit chain links)
        t0 = time.perf_counter()
        compiler = Compiler() if opts.compile else None
        try:
            built = Problem(finer, rep, compile_kernels=compiler)
        except TaskError:  # it does not take this task (rotations, free timing, a phase at a midpoint)
            continue
        opts.representation = rep
        opts.built[id(finer)] = (built, compiler, time.perf_counter() - t0)
        return finer
    return None


def _solve_grid(task, opts: _Options, guess, refine, residuals, announce) -> Motion:
    """One grid's solve, judged by the replay (between the samples: each interval replayed by
    MuJoCo from the motion's state at its start)."""
    if opts.solver == "auto":
        motion = _solve_auto(task, opts, guess, refine, residuals, announce)
    else:
        if announce is not None:
            announce(opts.solver)
        motion = _solve(task, opts, guess, refine, residuals)
    if motion.status != "interrupted":  # (stopping stays quick: no replay of a partial iterate)
        mesh.judge(motion)
    return motion


def _solve_auto(task, opts: _Options, guess, refine, residuals, announce) -> Motion:
    """The solver ``choose_solver`` picks on the task's own problem (built once, and reused when
    the chosen solver takes that form); IPOPT when the pick fails (the direct step of a QP on a
    singular KKT system: IPOPT, which regularizes, solves the task)."""
    t0 = time.perf_counter()
    if id(task) in opts.built:  # built already (a refinement that changed the representation)
        problem, compiler, seconds = opts.built.pop(id(task))
        t0 -= seconds
    else:
        compiler = Compiler() if opts.compile else None
        problem = Problem(task, opts.representation, compile_kernels=compiler)
    chosen, reason = choose_solver(problem.nlp, task.steps)
    if not get_solver(chosen).stage_local:
        opts.built[id(task)] = (problem, compiler, time.perf_counter() - t0)
    if announce is not None:
        announce(f"{chosen} (auto)")
    choice = {"requested": "auto", "chosen": chosen, "reason": reason}
    opts.solver = chosen
    try:
        motion, why = _solve(task, opts, guess, refine, residuals), None
    except SolverError as e:  # the NLP is not what its kind promised
        if chosen == "ipopt":
            raise
        motion, why = None, str(e)
    if motion is not None and (motion.solved or chosen == "ipopt" or motion.status == "interrupted"):
        motion.summary["solver_choice"] = choice
        return motion
    why = why if motion is None else motion.summary.get("reason", motion.status)
    opts.solver = "ipopt"
    fallback = _solve(task, opts, guess, refine, residuals)
    choice["fallback"] = {"solver": "ipopt", "because": f"{chosen} did not solve the task: {why}"}
    fallback.summary["solver_choice"] = choice
    if motion is not None:  # the contract counts every iteration, the failed attempt's too
        fallback.summary.setdefault("continuation", []).insert(
            0, cont.stage_entry(f"{chosen} (auto's first choice)", motion)
        )
        fallback.summary["iterations"] += motion.summary["iterations"]
    return fallback


def _solve(task, opts: _Options, guess, refine, residuals, final: bool = True) -> Motion:
    """The continuation around the solve proper: a coarse grid first, root residuals first. Only
    the motion returned is diagnosed when it failed (``final``: not even that one, for a coarse
    grid's, which is only a start): a stage's failure is the next stage's start, and phase 1 on
    it took up to the stage's own time (measured: the mocap walk's root-residual stage, 40
    iterations in 22 s, then 15 s of diagnosis that nothing read)."""
    stages = []
    floating = cont.floating_on_contacts(task)
    if guess is None and cont.wants_coarse_start(task, refine):
        n = cont.coarse_steps(task, cont.coarse_target(task))
        if n is not None:  # solve on a coarse grid first; its motion is the start here
            coarse = _solve(task.with_steps(n), opts, None, None if floating else False, residuals, final=False)
            if coarse.status == "interrupted":
                return coarse
            stages.append((f"coarse grid, {n} steps", coarse))
            if coarse.solved:
                guess = coarse
    helped = cont.residual_task(task)
    first = residuals if residuals is not None else (guess is None and floating)
    motion = None
    if not (first and helped is not None and guess is None):
        motion = _solve_once(task, opts, guess)
    if motion is not None and motion.status == "interrupted":
        pass
    elif helped is not None and (motion is None or (not motion.solved and residuals is not False)):
        if motion is not None:
            stages.append(("without root residuals", motion))
        start = _solve_once(helped, opts, guess)
        stages.append(("root residuals", start))
        motion = start if start.status == "interrupted" else _solve_once(task, opts, start)
    failed, opts.undiagnosed = opts.undiagnosed, None
    if final and failed is not None and failed[0] is motion:
        diagnose(failed[1], failed[2], motion)
    cont.record(motion, stages)
    return motion


def _build(task, opts: _Options, stage_local: bool):
    """(problem, compiler, seconds): the problem built for this solve, or the one built already."""
    if id(task) in opts.built:
        return opts.built.pop(id(task))
    t0 = time.perf_counter()
    compiler = Compiler() if opts.compile else None
    problem = Problem(task, opts.representation, stage_local=stage_local, compile_kernels=compiler)
    return problem, compiler, time.perf_counter() - t0


def _solve_once(task, opts: _Options, guess) -> Motion:
    if interrupt.requested():  # recorded where nothing raised it (a loop that polls): stop here
        raise interrupt.Interrupted(interrupt.requested())
    solver = get_solver(opts.solver)
    problem, compiler, seconds = _build(task, opts, solver.stage_local)
    t0 = time.perf_counter()
    w0, lam_g0, lam_x0, solver_options = _start(problem, solver, task, guess, opts.solver_options)
    problem.starts_from_optimum = guess is not None  # (IPOPT's choice of ordering: solvers/ipopt.py)
    t1 = time.perf_counter()
    res, newton = None, None
    if opts.warm_newton and lam_g0 is not None and lam_x0 is not None and opts.solver != WARM_NEWTON:
        res, newton = warm_newton(problem, w0, lam_g0, lam_x0, opts.tolerance, opts.progress)
    name = WARM_NEWTON if res is not None else opts.solver
    if res is None:
        res = run_solver(
            problem,
            opts.solver,
            w0=w0,
            lam_g0=lam_g0,
            lam_x0=lam_x0,
            max_iterations=opts.max_iterations,
            tolerance=opts.tolerance,
            progress=opts.progress,
            solver_options=solver_options,
        )
    motion = make_motion(problem, res, name, build_seconds=seconds + t1 - t0 + res.setup_seconds)
    record_warm_newton(motion, newton)
    if compiler is not None:  # build_seconds includes the compile time
        motion.summary["compiled_kernels"] = {
            "compiled": compiler.compiled,
            "reused": compiler.reused,
            "interpreted": compiler.interpreted,
            "seconds": compiler.seconds,
            "cache": str(compiler.dir),
        }
    opts.last = motion
    if interrupt.requested():
        return mark_interrupted(motion, interrupt.requested())
    if motion.status == "solved":
        opts.best = motion
    if solver.diagnose and needs_diagnosis(motion):
        opts.undiagnosed = (motion, problem, res)  # diagnosed if it is the motion returned (``_solve``)
    else:
        opts.undiagnosed = None
    return motion


WARM_NEWTON = "active-set"


def warm_newton(problem, w0, lam_g0, lam_x0, tolerance: float, progress):
    """A re-solve from a motion solved on the same grid (its multipliers too) by the active-set
    Newton method (``solvers.active_set``), which keeps the start's active set where an
    interior point pushes every variable off its bounds again: (its result when it solved the
    problem or was interrupted, else None: the caller's solver runs from the same start; the
    record of the attempt, the summary's "warm_newton")."""
    res = run_solver(problem, WARM_NEWTON, w0, lam_g0, lam_x0, tolerance=tolerance, progress=progress)
    record = attempt_record(res)
    # a signal during the attempt stops the whole solve there, whatever the attempt's outcome (the
    # signal arrived while the method failed its last step: the solver after it, IPOPT, would not
    # see it, and ran to its end — measured 11–14 s after Ctrl-C on a busy machine)
    stop = res.success or res.outcome == "interrupted" or interrupt.requested()
    return (res if stop else None), record


def attempt_record(res) -> dict:
    """What the summary keeps of a first attempt before the solver asked for: its outcome,
    iterations, seconds and message."""
    return {"outcome": res.outcome, "iterations": res.iterations, "seconds": res.solve_seconds, "message": res.message}


def record_warm_newton(motion: Motion, newton: dict | None) -> None:
    """The summary's "warm_newton": the attempt's record; when another solver then made the
    motion, the attempt's steps and seconds count in its iterations and solve_seconds (as the
    editor's quick IPOPT attempt's do: the summary's figures are the whole solve's)."""
    if newton is None:
        return
    motion.summary["warm_newton"] = newton
    if motion.summary["solver"] != WARM_NEWTON:
        motion.summary["iterations"] += newton["iterations"]
        motion.summary["solve_seconds"] += newton["seconds"]


def _start(problem, solver, task, guess, solver_options):
    """(w0, λ_g0, λ_x0, solver options) of a solve: the solver's own start, a guess motion of the
    same grid (with its multipliers), or one resampled from another grid."""
    if tracks(task) and solver.adaptive_barrier_options():
        # a motion-capture task (a "track" term): every solve on the adaptive barrier. Measured on
        # examples/mocap, cold, fd, monotone → adaptive: the walk (2.27 s, 68 steps) 1 124 → 501
        # iterations, 738 → 179 s (its root-residual stage 1 000, the iteration limit, → 216), the
        # step 720 → 192 (43 → 12 s), stand 197 → 138 (22 → 17 s), the 20 %-longer step 208 →
        # 367 (25 → 33 s); on the humanoid's jump, which tracks nothing, it lost (510 → 613
        # iterations, 59 → 116 s)
        solver_options = {**solver.adaptive_barrier_options(), **(solver_options or {})}
    if guess is None:
        return solver.start(problem), None, None, solver_options
    w = (guess.solution or {}).get("w")
    if guess.q.shape[0] == problem.K and w is not None and w.size == problem.nlp.nw:
        return (*warm_start(problem, guess), solver_options)
    if cont.floating_on_contacts(task) and solver.adaptive_barrier_options():
        # a refinement of a 3D character: the resampled start is off its dynamics where contact
        # begins and ends (the humanoid's jump: 1 700 N at take-off and landing). The monotone
        # barrier regains feasibility at 7× the objective and then descends at μ = 0.01 for
        # most of the solve; the adaptive one (measured, 60 steps from a 15-step optimum:
        # 153-179 iterations against 327) takes the same path down faster — from another
        # 15-step optimum 293 against 397: the iteration path stays that sensitive.
        # On luxo's refinements it gained nothing (luxo-jump, N = 400: 42 fine iterations
        # against 29) or found poorer optima (luxo-hurdle, N = 400: J = 70 against 42), so it
        # is kept to 3D characters
        solver_options = {**solver.adaptive_barrier_options(), **(solver_options or {})}
    return problem.guess_from_motion(guess), None, None, solver_options


def tracks(task) -> bool:
    """Whether the task follows a clip (a "track" term: spacetime.mocap's scenes)."""
    return any(o.term.kind == "track" for o in task.objectives)


def warm_start(problem, guess: Motion):
    """(w, λ_g, λ_x) of a guess solved on this problem's grid (λ_g None when it does not
    fit); a TaskError when its decision vector does not fit."""
    sol = guess.solution or {}
    w = sol.get("w")
    if w is not None and w.size == problem.nlp.nw:
        lg = sol.get("lam_g")
        return w, (lg if lg is not None and lg.size == problem.nlp.ng else None), sol.get("lam_x")
    raise TaskError(
        "the guess motion was solved on another grid or character; re-solve it with the same steps and representation",
        "guess",
    )
