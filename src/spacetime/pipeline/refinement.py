"""A solved motion must replay: the replay's verdict on a motion's status, and mesh refinement.

After a solve, each interval is replayed by MuJoCo (``results.replay``). A motion whose equations
hold at the samples but whose worst interval lands further than the replay's tolerance from its
next sample is not "solved" but "unresolved": the grid is too coarse for that motion. Refinement
then re-solves, warm-started from the motion resampled, until the replay holds, a solve fails, or
the number of refinements allowed is used; ``summary["refinements"]`` lists every grid tried.

Under ``representation="auto"`` the first grid is finite differences (the cheapest per step, and
enough where the motion is gentle: the walks replay to 0.2–0.5 % at 80 steps) and the first
refinement raises the order instead — Hermite–Simpson on the same steps, where it takes the task —
(measured: arm3-reach at 100 steps, fd 17 %, Hermite–Simpson 0.6 %; fd reached 1.7 % only at 800);
after that, or with a representation named, each refinement doubles the steps (uniformly: our
grids are uniform)."""

from __future__ import annotations

import time

from spacetime.results.replay import impact_holds, replay, replays

REFINEMENTS = 3  # default: at most 8× the task's steps
MAX_STEPS = 6400  # no refinement beyond this many steps (memory, minutes)
BUDGET = 3.0  # no time limit: refinement stops before a grid taking the whole solve past this × the first grid's
MIN_BUDGET = 120.0  # s: … or past this, whichever is larger
GROWTH = 2.5  # a grid of twice the steps (or Hermite–Simpson on the same) takes about this × the last one
FIRST = "fd"  # auto's first grid
HIGHER = "hermite-simpson"  # auto's first refinement, where it takes the task
# first-grid outcomes after which auto tries HIGHER on the same steps from the task's own start (not
# "infeasible": phase 1 showed no motion meets the constraints)
RETRY = ("iteration_limit", "not_converged", "diverged")


def first_representation(requested: str, task=None) -> str:
    """The representation of the first grid: the one requested, or under auto finite differences —
    but Hermite–Simpson where a contact begins with an impact (fd's velocities cannot jump)."""
    if requested != "auto":
        return requested
    return HIGHER if task is not None and any(ph.impact for ph in task.contacts) else FIRST


def judge(motion) -> dict:
    """Replay the motion, record it in the summary, and turn "solved" into "unresolved" (with the
    reason) when the replay does not hold; returns the replay."""
    t0 = time.perf_counter()
    r = replay(motion.model_xml, motion)
    r["seconds"] = time.perf_counter() - t0
    motion.summary["replay"] = r
    if motion.status == "solved" and not replays(r):
        motion.summary["status"] = "unresolved"
        motion.summary["reason"] = unresolved_reason(r, motion)
    return r


def unresolved_reason(r: dict, motion) -> str:
    bad = [i for i in r.get("impacts", []) if not impact_holds(i, r["tolerance"])]
    if bad and r["max_relative_defect"] <= r["tolerance"]:
        i = bad[0]
        return (
            f"the equations hold at the samples, but MuJoCo's impact map at t = {i['time']:.4g} s is "
            f"{100 * i['relative_residual']:.3g} % off (M Δq̇ − Σ JᵀΛ) and the struck points move at "
            f"{i['speed_after']:.3g} m/s after it (tolerance {100 * r['tolerance']:g} %): give more steps "
            f"(--steps {2 * motion.summary['steps']})"
        )
    k = r["interval"]
    t0, t1 = float(motion.t[k]), float(motion.t[k + 1])
    n = motion.summary["steps"]
    return (
        f"the equations hold at the samples, but replayed by MuJoCo the interval [{t0:.4g}, {t1:.4g}] s lands "
        f"{r['max_defect']:.3g} ({r['dof']}) off the next sample, {100 * r['max_relative_defect']:.3g} % of its "
        f"own displacement (tolerance {100 * r['tolerance']:g} %): {n} steps are too coarse for this motion. "
        f"Give more steps (--steps {2 * n}), "
        + (
            ""
            if motion.summary.get("representation") == HIGHER
            else f"a higher-order representation (--representation {HIGHER}), "
        )
        + "more refinements (--refinements), or ask for a gentler motion (more time, a shorter jump, a higher "
        "force limit)"
    )


def entry(motion, seconds: float) -> dict:
    """One grid tried, as ``summary["refinements"]`` lists it."""
    r = motion.summary["replay"]
    return {
        "steps": motion.summary["steps"],
        "representation": motion.summary["representation"],
        "status": motion.status,
        "max_relative_defect": r["max_relative_defect"],
        "max_defect": r["max_defect"],
        "time": r["time"],
        "dof": r["dof"],
        "iterations": motion.summary["iterations"],
        "seconds": seconds,
    }


def budget(grids: list[dict], time_limit: float | None = None) -> float:
    """Seconds the whole solve may take with its refinements: the solve's own time limit when it has
    one (the user said how long to wait), else BUDGET × the first grid's, at least MIN_BUDGET."""
    if time_limit is not None:
        return float(time_limit)
    return max(MIN_BUDGET, BUDGET * grids[0]["seconds"])


def within_budget(grids: list[dict], time_limit: float | None = None) -> bool:
    """Whether one more grid fits the budget (``budget``), projected at GROWTH × the last grid's
    seconds (measured: the humanoid's jump takes ~100 s on fd 60; finite differences doubled three
    times would take most of an hour)."""
    spent = sum(g["seconds"] for g in grids)
    return spent + GROWTH * grids[-1]["seconds"] <= budget(grids, time_limit)


def choice_reason(first_status: str, grids: list[dict]) -> str:
    """Why auto ended on its final representation: what the first (fd) grid did, then the grids
    tried after it (``entry``'s dicts, the first grid's first)."""
    if grids[0]["representation"] == HIGHER:
        tried = "".join(f", then on {g['steps']} steps" for g in grids[1:])
        return f"{HIGHER}: a contact begins with an impact, and only its velocities can jump{tried}"
    if len(grids) == 1:
        outcome = {"solved": "the motion replays", "unresolved": "the motion does not replay; refinement stopped there"}
        return "finite differences: " + outcome.get(first_status, f"the solve ended {first_status}")
    why = "their motion did not replay" if first_status == "unresolved" else f"their solve ended {first_status}"
    tried = ", then ".join(f"{g['representation']} on {g['steps']} steps" for g in grids[1:])
    refused = "" if any(g["representation"] == HIGHER for g in grids) else f" ({HIGHER} does not take this task)"
    return f"finite differences first; {why}, so {tried}{refused}"


def next_grids(motion, requested: str, refinements: int, done: int) -> list[tuple[str, int]]:
    """The next grid to try, (representation, steps), with what to fall back on when the first
    does not take the task; empty when refinement stops here: the motion replays, is not an
    unresolved one (a failed solve is not refined — except auto's first fd grid that did not
    converge, which is tried once on Hermite–Simpson), or the limits are reached."""
    rep, n = motion.summary["representation"], motion.summary["steps"]
    if done >= refinements:
        return []
    if requested == "auto" and done == 0 and rep != HIGHER and motion.status in RETRY:
        return [(HIGHER, n)]  # fd did not converge: the higher order, from the task's own start
    if motion.status != "unresolved":
        return []
    doubled = [(rep, 2 * n)] if 2 * n <= MAX_STEPS else []
    if requested == "auto" and rep != HIGHER:
        return [(HIGHER, n), *doubled]
    return doubled
