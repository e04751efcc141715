"""The editor's solver process: it holds the motion on screen and re-solves the scene each edit
makes, warm, cancelling the solve in flight when a newer edit arrives.

It runs in a process of its own (``multiprocessing``, spawned), so the server and the page
never wait on the solver, and speaks with ``Session`` over a pipe in plain dicts:

* in:  {"type": "solve", "gen", "scene", "source", "edit_time", "window"} — the newest replaces
  any older one still waiting, and stops one that runs (``core.interrupt.request``: IPOPT's
  iteration callback ends it); {"type": "save", "gen", "out", "scene_path", "scene"};
  {"type": "stop"}.
* out: {"type": "status", "gen", "state": "solving", "iteration", "objective", "inf_pr"},
  {"type": "motion", "gen", …} (``motion_message``), {"type": "cancelled", "gen"},
  {"type": "error", "gen", "message", "field"}, {"type": "saved", "gen", "out", "status", …}.

The solves: the first one (and any edit that changes the grid or the character) runs the whole
pipeline on the scene's own grid (its continuations, no refinement: interactive); every other
one is a ``pipeline.resolve.Resolver`` re-solve from the motion on screen, on a time window
around the edit when the task is large. A failed re-solve is tried once more from the
keyframes. Saving runs the whole pipeline (with its replay and refinements) from the motion on
screen and writes what ``spacetime solve`` writes.
"""

from __future__ import annotations

import dataclasses
import signal
import threading
import time
import traceback
from pathlib import Path

import numpy as np

from spacetime.core.files import write_whole
from spacetime.viz.viewer import finite_number

# a task at most this large (steps × velocities) is re-solved whole; a larger one in a window
WHOLE_BELOW = 1500
STATUS_EVERY = 0.1  # s between two progress messages of one solve


def run(conn) -> None:
    """The process's body: serve ``conn`` until a stop message or the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C in the terminal is the server's to answer
    Worker(conn).serve()


class Worker:
    def __init__(self, conn):
        self.conn = conn
        self.send_lock = threading.Lock()
        self.cond = threading.Condition()
        self.pending: dict | None = None  # the newest solve not started yet
        self.saves: list[dict] = []
        self.running: int | None = None  # the generation being solved
        self.running_kind = None  # "solve" or "save"
        self.stopping = False
        self.good = None  # the last solved motion (the start of the next re-solve)
        self.resolver = None

    def send(self, msg: dict) -> None:
        with self.send_lock:
            try:
                self.conn.send(msg)
            except (BrokenPipeError, OSError):
                self.stopping = True

    def serve(self) -> None:
        from spacetime.core import interrupt

        thread = threading.Thread(target=self._solve_loop, name="spacetime-edit-solver", daemon=True)
        thread.start()
        while True:
            try:
                msg = self.conn.recv()
            except (EOFError, OSError):
                msg = {"type": "stop"}
            with self.cond:
                if msg["type"] == "stop":
                    self.stopping = True
                    interrupt.request()
                    self.cond.notify_all()
                    break
                if msg["type"] == "solve":
                    if self.pending is not None:
                        self.send({"type": "cancelled", "gen": self.pending["gen"]})
                    self.pending = msg
                    if self.running is not None and self.running < msg["gen"] and self.running_kind == "solve":
                        interrupt.request()  # (a save is never cut short)  # the solve in flight stops at its next iteration
                elif msg["type"] == "save":
                    self.saves.append(msg)
                elif msg["type"] == "cancel":
                    if self.pending is not None:
                        self.send({"type": "cancelled", "gen": self.pending["gen"]})
                        self.pending = None
                    if self.running is not None and self.running_kind == "solve":
                        interrupt.request()
                self.cond.notify_all()
        thread.join(5.0)

    def _solve_loop(self) -> None:
        from spacetime.core import interrupt

        while True:
            with self.cond:
                while not self.stopping and self.pending is None and not self.saves:
                    self.cond.wait()
                if self.stopping:
                    return
                if self.pending is not None:
                    job, self.pending = self.pending, None
                else:
                    job = self.saves.pop(0)
                self.running, self.running_kind = job["gen"], job["type"]
                interrupt.clear()
            try:
                if job["type"] == "solve":
                    self._solve(job)
                else:
                    self._save(job)
            except Exception as e:  # a bug must not take the editor down: it says what happened
                from spacetime.core.errors import SpacetimeError

                known = isinstance(e, SpacetimeError)  # the input's fault: the session takes the edit back
                msg = {"type": "error", "gen": job["gen"], "message": _message(e), "field": _field(e), "input": known}
                self.send(msg | {"job": job["type"]})
                if not known:
                    traceback.print_exc()
            finally:
                with self.cond:
                    self.running = None
                    interrupt.clear()

    # ------------------------------------------------------------------ solving
    def _progress(self, gen: int):
        last = [0.0]

        def printer(row: dict) -> None:
            now = time.perf_counter()
            if now - last[0] >= STATUS_EVERY:
                last[0] = now
                self.send(
                    {
                        "type": "status",
                        "gen": gen,
                        "state": "solving",
                        "iteration": row["iteration"],
                        "objective": finite_number(row["objective"]),
                        "inf_pr": finite_number(row["inf_pr"]),
                    }
                )

        printer.dual = False  # (the solver need not compute the dual infeasibility for it)
        return printer

    def _solve(self, job: dict) -> None:
        from spacetime.core import interrupt
        from spacetime.io.scene import parse_scene
        from spacetime.pipeline.resolve import Resolver

        gen = job["gen"]
        t0 = time.perf_counter()
        task = parse_scene(job["scene"], job.get("source") or "<scene>")
        self.send({"type": "status", "gen": gen, "state": "solving", "iteration": 0})
        printer = self._progress(gen)
        good = self.good
        warm = good is not None and _same_grid(good, task)
        window = None
        if warm:
            window = choose_window(task, job.get("edit_time"), job.get("window"), good)
            if self.resolver is None:
                self.resolver = Resolver()
            guess = _scaled(good, task)
            try:
                motion = self.resolver.solve(task, guess, window=window, progress=printer)
            except interrupt.Interrupted:
                self.send({"type": "cancelled", "gen": gen})
                return
            how = "window" if window is not None else "warm"
            if motion.status not in ("solved", "interrupted") and window is not None:
                # the window could not take the edit (a landing moved while the flight before it is
                # held): the whole motion, warm
                motion = self.resolver.solve(task, guess, progress=printer)
                how, window = "warm (the window could not take the edit)", None
        if not warm or motion.status not in ("solved", "interrupted"):
            try:
                motion = task.solve(refinements=0, progress=printer)
            except interrupt.Interrupted:
                self.send({"type": "cancelled", "gen": gen})
                return
            how = "cold"
        if motion.status == "interrupted":
            self.send({"type": "cancelled", "gen": gen})
            return
        if motion.status == "solved" or self.good is None:
            self.good = motion
        self.send(motion_message(motion, gen, how, window, time.perf_counter() - t0))

    def _save(self, job: dict) -> None:
        from spacetime.io.scene import parse_scene, write_scene

        gen = job["gen"]
        self.send({"type": "status", "gen": gen, "state": "saving"})
        task = parse_scene(job["scene"], job.get("source") or "<scene>")
        start = self.good if self.good is not None and _same_grid(self.good, task) else None
        # the whole pipeline from the motion on screen: its replay, and a finer grid where it
        # does not replay — the folder is what `spacetime solve` writes for the saved scene
        motion = task.solve(progress=self._progress(gen), **({"guess": start} if start is not None else {}))
        scene_path = job.get("scene_path")
        if scene_path:
            _write_whole(Path(scene_path), lambda p: write_scene(job["scene"], p))
        written = motion.save(job["out"])
        self.send(
            {
                "type": "saved",
                "gen": gen,
                "out": str(written),
                "scene_path": scene_path,
                "status": motion.status,
                "reason": motion.summary.get("reason"),
                "replay": (motion.summary.get("replay") or {}).get("max_relative_defect"),
                "steps": int(motion.summary.get("steps", 0)),
                "representation": motion.summary.get("representation"),
            }
        )


def _write_whole(path: Path, write) -> None:
    """Write a file beside its place, then rename it there (in a folder made for it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_whole(path, write)


def _message(e: BaseException) -> str:
    return getattr(e, "message", None) or str(e) or type(e).__name__


def _field(e: BaseException):
    return getattr(e, "field", None)


def _same_grid(motion, task) -> bool:
    """Whether a re-solve can start from the motion: the same coordinates and steps (a
    character's shapes or masses may change; its coordinates may not)."""
    t = motion.task
    if t is None or t.steps != task.steps:
        return False
    a, b = t.character, task.character
    return a.coord_names == b.coord_names and a.dof_names == b.dof_names and a.actuated == b.actuated


def _scaled(motion, task):
    """The motion stretched in time to the task's duration (a changed duration keeps its beats)."""
    T0 = float(motion.t[-1] - motion.t[0])
    s = task.duration / T0 if T0 > 0 else 1.0
    if abs(s - 1.0) < 1e-12:
        return motion
    return dataclasses.replace(
        motion, t=motion.t * s, qd=motion.qd / s, qdd=motion.qdd / s**2, qd_before=None, solution=None
    )


def choose_window(task, edit_time, window, motion) -> tuple[int, int] | None:
    """The samples (k0, k1) a re-solve works on, or None for the whole motion. ``window``:
    "auto" (default), "whole", or [t0, t1] in s; "auto" is the whole motion for a small task
    (steps × velocities < WHOLE_BELOW) or an edit of no one time (a weight, the duration), else the
    stretch between the contact changes around the edit (its contact phase, or its flight)."""
    if window in (None, "auto"):
        if edit_time is None or task.steps * task.character.nv < WHOLE_BELOW:
            return None
        t0, t1 = segment_around(task, float(edit_time))
    elif window == "whole":
        return None
    else:
        t0, t1 = float(window[0]), float(window[1])
    if task.timing is not None or task.periodic_map is not None:
        return None  # free timing moves every sample; a periodic motion ties its ends together
    times = np.asarray(motion.t, float)
    k0, k1 = int(np.argmin(np.abs(times - t0))), int(np.argmin(np.abs(times - t1)))
    if k1 - k0 < 2 or (k0 == 0 and k1 == times.size - 1):
        return None
    return k0, k1


def segment_around(task, t: float) -> tuple[float, float]:
    """The stretch of time between the contact changes (phase starts and ends) around ``t``;
    at a change itself, the two stretches on either side."""
    cuts = sorted({0.0, float(task.duration)} | {float(x) for p in task.contacts for x in (p.start, p.end)})
    cuts = [c for c in cuts if 0.0 <= c <= task.duration]
    lo = max([c for c in cuts if c < t - 1e-9], default=0.0)
    hi = min([c for c in cuts if c > t + 1e-9], default=float(task.duration))
    return lo, hi


def motion_message(motion, gen: int, how: str, window, seconds: float) -> dict:
    """What the page and a script are told of a solved motion: its viewer data, its poses, the
    solver's state and why it failed if it did."""
    from spacetime.edit.points import point_tracks
    from spacetime.viz.viewer import payload

    s = motion.summary
    data = payload(motion)
    data["points"] = point_tracks(motion)
    return {
        "type": "motion",
        "gen": gen,
        "status": s.get("status"),
        "reason": s.get("reason"),
        "how": how,
        "solver": s.get("solver"),
        "iterations": s.get("iterations"),
        "objective": finite_number(s.get("objective")),
        "objective_terms": {k: finite_number(v) for k, v in (s.get("objective_terms") or {}).items()},
        "max_constraint_violation": finite_number(s.get("max_constraint_violation")),
        "max_dynamics_residual": finite_number(s.get("max_dynamics_residual")),
        "seconds": seconds,
        "solve_seconds": finite_number(s.get("solve_seconds")),
        "window": None if window is None else [float(motion.t[window[0]]), float(motion.t[window[1]])],
        "t": np.nan_to_num(np.asarray(motion.t, float)).tolist(),
        "q": np.nan_to_num(np.asarray(motion.q, float)).tolist(),
        "data": data,
    }
