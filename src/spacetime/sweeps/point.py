"""One point of a sweep, as a worker solves it: its scene, its start, its solve, its check.

Everything here crosses a process (or a machine) boundary: a ``Job`` holds the point's scene as
data and its neighbour's motion (``Motion`` without its task: arrays, summary, the decision
vector); the answer is a dict with the motion, its task.toml and its row of the table. Writing
the point's folder is the driver's (``sweep.store``), so a worker on another machine needs no
shared disk.
"""

from __future__ import annotations

import math
import os
import time
import traceback
from dataclasses import dataclass

WARM_LIMIT = 2.0  # a start on the neighbour's grid gets this many times its iterations (at least WARM_FLOOR) …
WARM_FLOOR = 100  # … before the point is solved on its own grid instead (``_solve``)
KEPT = ("solved", "unresolved", "interrupted", "timeout")  # a warm solve's outcomes that are the point's
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@dataclass
class Job:
    index: int
    scene: dict  # the point's scene data (the base scene with its values set)
    source: str  # the scene file it came from (character files relative to it)
    name: str  # the point's task name
    options: dict  # solver options given to the sweep (solver, representation, max_iterations, …)
    timeout: float | None = None  # s of wall time before the point's solve is stopped
    guess: object | None = None  # a solved neighbour's Motion (task None)
    start: str = "cold"  # "cold", or the folder of the neighbour the guess is
    guess_fell_back: bool = False  # that neighbour's own start on its neighbour's grid had failed
    own_steps: bool = False  # the sweep varies time.steps: keep the point's own grid
    own_representation: bool = False  # the sweep varies solver.representation
    check: bool = True  # run `spacetime check`'s tests on the motion


def one_thread() -> None:
    """A worker solves one point at a time on one core: BLAS and numba on one thread each (two
    workers on two cores would otherwise fight over both)."""
    for v in THREAD_VARIABLES:
        os.environ[v] = "1"
    os.environ.setdefault("MUJOCO_GL", "disable")
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except Exception:  # pragma: no cover - threadpoolctl is a dependency
        pass


def run(job: Job) -> dict:
    """Solve one point; never raises for the point's own failure (the answer's status says it).
    Status: the Motion's, "timeout" (stopped at the time limit: the motion is its last iterate)
    or "error" (the task could not be built or solved; ``row["reason"]`` says why)."""
    import signal

    from spacetime.core import interrupt
    from spacetime.core.errors import SpacetimeError

    t0 = time.perf_counter()
    try:
        with interrupt.stop_on_signals(), interrupt.time_limit(job.timeout):
            try:
                task, motion, start = _solve(job)
            except interrupt.Interrupted as e:  # before any solver ran
                status = "timeout" if e.signum == signal.SIGALRM else "interrupted"
                return _answer(
                    job,
                    status,
                    None,
                    None,
                    t0,
                    job.start,
                    f"stopped by {interrupt.name(e.signum)} before the solve began",
                )
    except SpacetimeError as e:
        return _answer(job, "error", None, None, t0, job.start, str(e))
    except Exception as e:  # a defect of ours: recorded with its place, the sweep goes on
        where = traceback.extract_tb(e.__traceback__)[-1]
        why = f"{type(e).__name__}: {e} ({os.path.basename(where.filename)}:{where.lineno})"
        return _answer(job, "error", None, None, t0, job.start, why)
    status = motion.status
    if status == "interrupted":
        signum = getattr(signal.Signals, motion.summary.get("signal", "SIGINT"))
        status = "timeout" if signum == signal.SIGALRM else "interrupted"
    return _answer(job, status, task, motion, t0, start, motion.summary.get("reason", ""))


def _task(job: Job):
    """The point's Task and its solve options (the scene's, then the sweep's on top)."""
    from spacetime.io.scene import parse_scene

    task = parse_scene(job.scene, job.source)
    task.name = job.name
    opts = {**task.solver_defaults, **job.options}
    opts.setdefault("solver", "auto")
    return task, opts


def _solve_with(task, opts: dict, **extra):
    task.solver_defaults = {**task.solver_defaults, **opts}  # (task.toml says what ran)
    run_opts = {k: v for k, v in opts.items() if k not in ("solver", "representation")} | extra
    return task.solve(opts["solver"], opts["representation"], progress=False, **run_opts)


def _solve(job: Job):
    """(task, motion, start): the point solved from its neighbour's motion, or cold.

    A neighbour whose motion replays ("solved"), and which was itself solved that way (or cold),
    is a start on its own final grid, multipliers and all: a nearby point usually needs few
    iterations there. Otherwise — the neighbour did not replay (its final grid is the finest the
    point's own solve would reach, its motion a violent one), its own start there had failed
    (the family changes fast around it), or the attempt does not converge within WARM_LIMIT ×
    the neighbour's iterations — the point is solved as a cold solve is (its own first grid,
    refined) but from the neighbour's motion resampled onto that grid, so that the iterations of
    a change of regime fall on the cheap coarse grids. Measured on luxo-jump's landing from
    x = 0.8 m (J = 153, Hermite–Simpson 200) to 0.85 m: on the neighbour's grid 278–949
    iterations, 40–96 s, whatever IPOPT's barrier or warm-start options (to J = 211.4, which
    does not replay); resampled onto 100 steps 25 s (J = 196.1, replays); cold 49 s (J = 204.3).
    The 21 landings 0.2–1.2 m: 395 s against 21 cold starts' 698 s (docs/theory.md). Only
    when that start fails too is the point solved cold."""
    from spacetime.core.errors import TaskError
    from spacetime.pipeline.refinement import first_representation

    task, opts = _task(job)
    guess, start = job.guess, job.start
    if guess is None:
        return task, _solve_with(task, opts), start
    g = guess.summary
    # the neighbour's final grid is the point's own first one: a start there is the same either way
    same = (g.get("steps"), g.get("representation")) == (
        task.steps,
        first_representation(opts["representation"], task),
    )
    spent, why = 0, None
    if g.get("status") != "solved":
        why = f"its motion did not replay on {g.get('steps')} steps"
    elif job.guess_fell_back:
        why = "its own start on its neighbour's grid had failed"  # (the family changes fast there)
    else:
        task1, opts1 = _on_the_neighbours_grid(job, task, dict(opts), g)
        limit = int(opts.get("max_iterations", 1000))
        grids = g.get("refinements") or []
        last = (grids[-1].get("iterations") if grids else None) or g.get("iterations") or 0  # on its final grid
        warm_limit = min(limit, max(WARM_FLOOR, int(WARM_LIMIT * last)))
        try:
            # (no root-residual stage after a failure: the point's own solve follows)
            motion = _solve_with(task1, opts1, guess=guess, max_iterations=warm_limit, residuals=False)
            if motion.status in KEPT:
                return task1, motion, start
            spent = motion.summary.get("iterations") or 0
            why = f"{motion.status} after {spent} iterations"
        except TaskError as e:
            if e.field != "guess":
                raise
            why = f"its motion does not fit: {e.message}"
        if same:
            return _cold(job, spent, f"cold (from {start}: {why})")
        task, opts = _task(job)  # (the attempt set its options on the task)
    how = start if same else f"{start}, resampled onto {task.steps} steps"
    try:
        motion = _solve_with(task, opts, guess=guess)
    except TaskError as e:
        if e.field != "guess":
            raise
        return _cold(job, spent, f"cold (from {start}: {why}; its motion does not fit: {e.message})")
    motion.summary["iterations"] = (motion.summary.get("iterations") or 0) + spent
    if motion.status in KEPT:
        return task, motion, how if same else f"{how} ({why})"
    return _cold(job, motion.summary["iterations"], f"cold (from {how}: {why}; then {motion.status})")


def _on_the_neighbours_grid(job: Job, task, opts: dict, g: dict):
    """(task, options) of a start on the neighbour's final grid: its steps and representation
    (unless the sweep varies them), refined no further than the point's own solve would go:
    the grids that solve would have passed through to reach this one (auto's change of order
    one, each doubling of the steps one) count against its refinements."""
    from spacetime.core.errors import TaskError
    from spacetime.pipeline import refinement as mesh

    requested = opts.get("representation", "auto")
    base_steps, base_rep = task.steps, mesh.first_representation(requested, task)
    used = 0
    if not job.own_steps and g.get("steps") and g["steps"] != task.steps:
        try:  # the neighbour's grid (its refinement's): its decision vector is the start
            finer = task.with_steps(int(g["steps"]))
            used += max(0, round(math.log2(finer.steps / base_steps)))
            task = finer
        except TaskError:
            pass  # a constraint time off that grid: the point's own, the guess resampled
    if not job.own_representation and g.get("representation"):
        opts["representation"] = g["representation"]
        used += requested == "auto" and g["representation"] != base_rep
    if used:
        allowed = opts.get("refinements")
        opts["refinements"] = max(0, (mesh.REFINEMENTS if allowed is None else int(allowed)) - used)
    return task, opts


def _cold(job: Job, spent: int, start: str):
    """The point solved cold, the iterations of the attempts before it counted."""
    task, opts = _task(job)
    cold = _solve_with(task, opts)
    cold.summary["iterations"] = (cold.summary.get("iterations") or 0) + spent
    return task, cold, start


def _answer(job: Job, status: str, task, motion, t0: float, start: str, reason: str) -> dict:
    from spacetime.io.scene import task_to_toml

    row: dict = {"status": status, "start": start, "reason": reason if status != "solved" else ""}
    answer = {"index": job.index, "status": status, "motion": None, "task_toml": None, "row": row}
    if motion is not None:
        s = motion.summary
        row |= {
            "objective": s.get("objective"),
            "iterations": s.get("iterations"),
            "solver": s.get("solver"),
            "representation": s.get("representation"),
            "steps": s.get("steps"),
            "build_seconds": s.get("build_seconds"),
            "solve_seconds": s.get("solve_seconds"),
            "max_dynamics_residual": s.get("max_dynamics_residual"),
            "max_constraint_violation": s.get("max_constraint_violation"),
        }
        row |= {f"objective.{k}": v for k, v in (s.get("objective_terms") or {}).items()}
        if job.check and status not in ("interrupted",):
            row |= _check(motion)
        final = motion.task if motion.task is not None else task
        try:
            answer["task_toml"] = task_to_toml(final)
        except Exception:  # a character no scene can name: the folder goes without task.toml
            answer["task_toml"] = None
        motion.task = None  # (crosses the process boundary as arrays and summary)
        answer["motion"] = motion
    row["seconds"] = time.perf_counter() - t0
    return answer


def _check(motion) -> dict:
    """`spacetime check`'s verdicts: MuJoCo's inverse dynamics, the task's residuals, the replay."""
    from spacetime.core.errors import SpacetimeError
    from spacetime.pipeline.verify import check_motion

    if motion.model_xml is None or motion.task is None:
        return {"check": "not run (no model or task)"}
    try:
        c = check_motion(motion.task, motion)
    except SpacetimeError as e:
        return {"check": f"error: {e}"}
    except Exception as e:  # a last iterate MuJoCo cannot take (non-finite numbers …): said, not raised
        return {"check": f"error: {type(e).__name__}: {e}"}
    r = c["replay"]
    return {
        "check": "passed" if c["passed"] else "failed",
        "mujoco_max_dynamics_residual": c["physics"]["max_dynamics_residual"],
        "largest_residual": max(v for _, v, _ in c["rows"]),
        "replays": c["replays"],
        "replay_max_relative_defect": r["max_relative_defect"],
        "replay_worst_dof": r.get("dof"),
    }
