"""Whether a task's problem fits the machine's memory, estimated before anything is built.

Measured peak memory of a solve (IPOPT with MUMPS, the problem built and two iterations run) grows
linearly in the steps; per step, with s = nq + nv + 3·(contact points), on finite differences:
particle (s = 4) 12 kB, luxo (s = 18) 137 kB, biped5-walk (s = 17) 215 kB, the humanoid (s = 90)
1.6 MB — at most 3.1 kB · s^1.5 (the fit over all four, which this takes); Hermite–Simpson 2.8–3.5×
that (luxo 385 kB, the humanoid 5.6 MB). The estimate errs high (particle, 10⁵ steps: 2.5 GB
estimated, 1.2 GB measured; the humanoid, 240 steps: 0.64 against 0.49 GB), so that what is
refused would not have fit.
"""

from __future__ import annotations

from spacetime.core.errors import TaskError
from spacetime.core.machine import available_memory, gigabytes

BYTES_PER_STEP = 3.1e3  # × s^1.5, finite differences (the module's text)
FACTOR = {"fd": 1.0, "fd-one-sided": 1.0, "bspline": 1.5, "hermite-simpson": 3.5}
FIT = 0.9  # of the memory available


def stage_size(task) -> int:
    ch = task.character
    points = {p for ph in task.contacts for p in ph.points}
    return ch.nq + ch.nv + 3 * len(points)


def estimate_bytes(task, representation: str, steps: int | None = None) -> float:
    """Bytes a solve of ``task`` on ``steps`` (default: its own) in ``representation`` needs, beyond
    what the process holds already."""
    n = task.steps if steps is None else steps
    return FACTOR.get(representation, 3.5) * BYTES_PER_STEP * stage_size(task) ** 1.5 * n


def fits(task, representation: str, steps: int | None = None) -> tuple[bool, str]:
    """(whether the solve fits in memory, a sentence with the estimate and what is available)."""
    need = estimate_bytes(task, representation, steps)
    avail = available_memory()
    n = task.steps if steps is None else steps
    say = f"{n:,} steps of {task.character.name} on {representation} need about {gigabytes(need)} of memory"
    if avail is None:
        return True, say
    return need <= FIT * avail, f"{say}, and {gigabytes(avail)} is available"


def check(task, representation: str) -> None:
    """A TaskError (field "steps") when the task's solve would not fit in memory."""
    ok, say = fits(task, representation)
    if not ok:
        raise TaskError(
            f"{say}: give fewer steps, or --no-memory-check to try anyway (memory_check=False in Python)", "steps"
        )
