"""An editing session: the scene, its history, and the solver process that keeps its motion.

    from spacetime.edit import Session
    with Session("luxo-jump") as s:
        s.wait()                                          # the first solve
        s.edit({"op": "point", "time": 1.0, "point": "toe", "position": [0.55, 0, 0]})
        m = s.wait()                                      # {"type": "motion", "status": "solved", …}
        s.undo(); s.wait()
        s.save("out/luxo-edited", scene_path="luxo-edited.toml")

The page (``spacetime edit``) and scripts drive the same object: ``edit`` takes the protocol's
edit messages (``spacetime.edit.edits``); every message the solver process sends (status,
motion, cancelled, error, saved) and every change of the scene reaches ``listeners``. A bad edit
raises ``SceneError`` (field, value, fix) and changes nothing.
"""

from __future__ import annotations

import copy
import multiprocessing
import threading
import time
import tomllib
from pathlib import Path

import numpy as np

from spacetime.core.errors import SceneError, SpacetimeError
from spacetime.edit import worker
from spacetime.edit.edits import apply_edit


class Session:
    def __init__(self, scene, listeners=(), window="auto"):
        """``scene``: a scene file, a built-in example's name, or the scene's data (a dict)."""
        from spacetime.io.scene import parse_scene, scene_path

        # a built-in example (named, not a file): saved as NAME.toml here, not over the package's
        self.builtin = isinstance(scene, dict) or not Path(scene).is_file()
        if isinstance(scene, dict):
            self.source, data = None, copy.deepcopy(scene)
        else:
            path = scene_path(scene)
            self.source = path
            try:
                data = tomllib.loads(path.read_text())
            except tomllib.TOMLDecodeError as e:
                raise SceneError(f"{path} is not valid TOML ({e}); fix the file", "scene") from None
        self.task = parse_scene(data, self._src())
        self.name = self.task.name
        self.scene = data
        self.past: list[dict] = []
        self.future: list[dict] = []
        self.gen = 0
        self.window = window
        self.default_out = None  # where save writes when it is not told (spacetime edit -o)
        self.default_scene_path = None
        self.listeners = list(listeners)
        self.shown: dict | None = None  # the last motion message (what the page shows)
        self._cond = threading.Condition()
        self._messages: list[dict] = []
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=worker.run, args=(child,), name="spacetime-edit-worker", daemon=True)
        self._proc.start()
        child.close()
        self._reader = threading.Thread(target=self._read, name="spacetime-edit-reader", daemon=True)
        self._reader.start()
        self._solve(None)

    def _src(self) -> str:
        return str(self.source) if self.source is not None else "<scene>"

    # ------------------------------------------------------------------ the solver's messages
    def _read(self) -> None:
        while True:
            try:
                msg = self._conn.recv()
            except (EOFError, OSError):
                msg = {"type": "error", "gen": self.gen, "message": "the solver process ended", "field": None}
                self._publish(msg)
                return
            self._publish(msg)

    def _publish(self, msg: dict) -> None:
        revert = (
            msg["type"] == "error" and msg.get("input") and msg.get("job") == "solve" and msg.get("gen") == self.gen
        )
        if revert and self.past:
            # the newest edit made a task that cannot be solved (a pose that puts a foot in contact
            # off the ground): taken back, the motion on screen is still the one before it
            self.scene = self.past.pop()
            self.task = self._parse(self.scene)
            msg = msg | {"reverted": True}
        with self._cond:
            if msg["type"] == "motion":
                self.shown = msg
            self._messages.append(msg)
            del self._messages[:-200]
            self._cond.notify_all()
        for fn in list(self.listeners):
            fn(msg)
        if revert:
            self._publish(self.state())

    def state(self) -> dict:
        """What a new page is told first: the scene, the history's ends, the window."""
        return {
            "type": "scene",
            "gen": self.gen,
            "scene": self.scene,
            "can_undo": bool(self.past),
            "can_redo": bool(self.future),
            "window": self.window,
            "name": self.name,
        }

    # ------------------------------------------------------------------ edits
    def edit(self, message: dict) -> int:
        """Apply an edit message (``spacetime.edit.edits``; also "undo", "redo", "window") and
        start its re-solve; returns the generation whose motion will answer it."""
        op = message.get("op") if isinstance(message, dict) else None
        if op == "undo":
            return self.undo()
        if op == "redo":
            return self.redo()
        if op == "window":
            return self.set_window(message.get("window", "auto"))
        motion = None
        if self.shown is not None:
            motion = (np.asarray(self.shown["t"]), np.asarray(self.shown["q"]))
        new = apply_edit(self.scene, message, self.task.character, motion)
        task = self._parse(new)
        self.past.append(self.scene)
        self.future.clear()
        self.scene, self.task = new, task
        return self._solve(_edit_time(message))

    def _parse(self, scene: dict):
        from spacetime.io.scene import parse_scene

        return parse_scene(scene, self._src())

    def undo(self) -> int:
        return self._travel(self.past, self.future, "undo")

    def redo(self) -> int:
        return self._travel(self.future, self.past, "redo")

    def _travel(self, source: list, other: list, what: str) -> int:
        """The scene on top of ``source`` made current, the current one kept on ``other``."""
        if not source:
            raise SceneError(f"nothing to {what}", "op")
        other.append(self.scene)
        self.scene = source.pop()
        self.task = self._parse(self.scene)
        return self._solve(None)

    def set_window(self, window) -> int:
        """The time window of the next re-solves: "auto", "whole", or [t0, t1] (s)."""
        if window not in ("auto", "whole"):
            ok = isinstance(window, list | tuple) and len(window) == 2
            ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in window)
            if not ok or not 0 <= window[0] < window[1] <= self.task.duration + 1e-9:
                raise SceneError(
                    f'must be "auto", "whole" or [t0, t1] within 0 … {self.task.duration:g} s, got {window!r}',
                    "window",
                )
            window = [float(window[0]), float(window[1])]
        self.window = window
        self._publish(self.state())
        return self.gen

    def _solve(self, edit_time) -> int:
        self.gen += 1
        self._publish(self.state())
        self._conn.send(
            {
                "type": "solve",
                "gen": self.gen,
                "scene": self.scene,
                "source": self._src(),
                "edit_time": edit_time,
                "window": self.window,
            }
        )
        return self.gen

    # ------------------------------------------------------------------ results
    def wait(self, gen: int | None = None, timeout: float = 300.0) -> dict:
        """The answer to generation ``gen`` (default: the newest): its "motion" message, or the
        "error" it met; raises SpacetimeError after ``timeout`` s or if it was cancelled."""
        gen = self.gen if gen is None else gen
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for m in reversed(self._messages):
                    if m.get("gen") == gen and m["type"] in ("motion", "error"):
                        return m
                    if m.get("gen") == gen and m["type"] == "cancelled":
                        raise SpacetimeError(f"the solve of edit {gen} was cancelled by a newer edit")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise SpacetimeError(f"no motion for edit {gen} after {timeout:g} s")
                if not self._proc.is_alive():
                    raise SpacetimeError("the solver process ended")
                self._cond.wait(min(left, 0.5))

    def messages(self, gen: int | None = None) -> list[dict]:
        """The messages received (for one generation)."""
        with self._cond:
            return [m for m in self._messages if gen is None or m.get("gen") == gen]

    def cancel(self) -> None:
        """Stop the solve in flight (the motion on screen stays)."""
        self._conn.send({"type": "cancel", "gen": self.gen})

    def save(self, out=None, scene_path=None, timeout: float = 900.0, wait: bool = True) -> dict | None:
        """Write the scene (``scene_path``; default: the scene's own file, or NAME.toml here for a
        built-in) and the folder ``spacetime solve`` writes for it (``out``; default out/NAME):
        the whole pipeline from the motion on screen, with its replay check. Returns the "saved"
        message (its status says whether the motion replays); ``wait`` False returns at once
        (the message reaches the listeners)."""
        out = out if out is not None else self.default_out
        out = Path(out) if out is not None else Path("out") / self.name
        scene_path = scene_path if scene_path is not None else self.default_scene_path
        if scene_path is None:
            scene_path = Path(f"{self.name}.toml") if self.builtin else self.source
        gen = self.gen
        self._conn.send(
            {
                "type": "save",
                "gen": gen,
                "scene": self.scene,
                "source": self._src(),
                "out": str(out),
                "scene_path": str(scene_path),
            }
        )
        if not wait:
            return None
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for m in reversed(self._messages):
                    if m.get("gen") == gen and m["type"] in ("saved", "error") and m.get("out", str(out)) == str(out):
                        if m["type"] == "error":
                            raise SpacetimeError(f"saving failed: {m['message']}")
                        return m
                left = deadline - time.monotonic()
                if left <= 0:
                    raise SpacetimeError(f"saving did not finish in {timeout:g} s")
                self._cond.wait(min(left, 0.5))

    def close(self) -> None:
        """Stop the solver process (a solve in flight stops at its next iteration)."""
        try:
            self._conn.send({"type": "stop"})
        except (OSError, BrokenPipeError):
            pass
        self._proc.join(5.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(2.0)
        self._conn.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _edit_time(message: dict):
    """The one time an edit is about (its window's centre), or None (a weight, the duration)."""
    return message.get("time") if message.get("op") in ("point", "pose") else None
