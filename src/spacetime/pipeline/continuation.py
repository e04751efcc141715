"""Robust starts, each counted in the summary's iterations: a coarse grid first, and root
"residual" forces that help a free-floating character before the task proper."""

from __future__ import annotations

from spacetime.task import effort

REFINE_FROM = 200  # steps from which a contact task is first solved on a coarse grid
COARSE_STEPS = 100
MIN_COARSE = 15
RESIDUAL_WEIGHT = 10.0


def floating_on_contacts(task) -> bool:
    """A free-floating 3D character (a free root joint) with contact phases: the tasks whose
    continuation starts with root residuals and whose refinement runs the adaptive barrier."""
    return any(j.type == "free" for j in getattr(task.character, "joints", ())) and bool(task.contacts)


def wants_coarse_start(task, refine: bool | None) -> bool:
    """Whether to solve on a coarse grid first (``refine``; default: contact tasks of REFINE_FROM
    steps or more, free-floating 3D characters with contacts from 2·MIN_COARSE steps)."""
    if refine is not None:
        return refine
    return (task.steps >= REFINE_FROM and bool(task.contacts)) or (
        floating_on_contacts(task) and task.steps >= 2 * MIN_COARSE
    )


def coarse_target(task) -> int:
    """The coarse grid's size to aim for: a quarter of the steps for a free-floating 3D
    character (down to MIN_COARSE), else COARSE_STEPS.

    Measured on the humanoid's jump (60 steps; from keyframes alone it did not converge in 25 min):
    15 → 60 steps 427-454 iterations, 45-51 s, J = 1 138-1 147 (with the monotone barrier 602
    iterations, 82 s, J = 1 143); 15 → 30 → 60, both refinements adaptive, 545-600 iterations,
    60-69 s."""
    return max(MIN_COARSE, task.steps // 4) if floating_on_contacts(task) else COARSE_STEPS


def coarse_steps(task, target: int = COARSE_STEPS) -> int | None:
    """The coarse grid: the number of steps nearest ``target`` (at most half the task's) on
    which every time of the task is still a sample time; None when there is none."""
    times = [c.time for c in task.poses + task.points + task.point_velocities]
    times += [t for ph in task.contacts for t in (ph.start, ph.end)]
    if task.timing is not None:
        times += list(task.timing.breaks)
    for n in range(min(target, task.steps // 2), min(MIN_COARSE, 10) - 1, -1):
        h = task.duration / n
        if all(abs(t / h - round(t / h)) < 1e-6 for t in times):
            return n
    return None


def residual_task(task):
    """The task with every joint actuated and the new (root) actuators' effort penalized
    (RESIDUAL_WEIGHT × their effort), or None when the character has no unactuated joint to help."""
    ch = task.character
    if not hasattr(ch, "with_all_actuated") or ch.nu == ch.nv or ch.muscle_dofs:
        return None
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


def stage_entry(name: str, m) -> dict:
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


def record(motion, stages: list) -> None:
    """List the continuation's stages in the motion's summary and count their iterations (the
    contract counts every iteration)."""
    if stages:
        motion.summary["continuation"] = [stage_entry(name, m) for name, m in stages]
        motion.summary["iterations"] += sum(m.summary["iterations"] for _, m in stages)
