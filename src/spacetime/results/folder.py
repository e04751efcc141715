"""The output folder: always one whole result, one writer at a time, a good result kept.

* ``writable(out)`` says before a solve whether ``out`` can hold a result (a file in the way, a
  folder of something else, no permission), so a bad ``-o`` fails in a second, not after the solve.
* ``Lock(out)``: a writer holds ``.<name>.lock`` beside the folder (its pid and start time); a
  second writer is refused while that process lives, and takes over a stale lock.
* ``replace(out, fill)`` fills a temporary sibling and renames it into place, so readers see the
  old result or the new one, never a mix (and no file of the old result stays behind).
* ``destination(out, status)``: an unsolved result never replaces a solved one; it goes beside it,
  to ``<out>.<status>``, unless the caller asks to replace.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import time
from pathlib import Path

from spacetime.core.errors import SpacetimeError

# a result folder holds these (any of them marks a folder as ours, safe to replace)
RESULT_FILES = ("summary.json", "motion.npz", "model.xml", "task.toml", "viewer.html")


class OutputError(SpacetimeError):
    """The output folder cannot be written (the message says why and what to do)."""


def is_result(folder: Path) -> bool:
    return any((folder / n).is_file() for n in RESULT_FILES[:2])


def status_of(folder: Path) -> str | None:
    """The status recorded in a result folder's summary.json (None: none readable)."""
    try:
        return json.loads((folder / "summary.json").read_text()).get("status")
    except (OSError, ValueError, AttributeError):
        return None


def writable(out, option: str = "-o") -> Path:
    """``out`` as an absolute path, after checking that a result can be written there: its
    parent is created if missing (or the reason it cannot be), a file or another program's folder
    in its place is refused. Raises OutputError naming ``option``."""
    out = Path(out)
    try:
        absolute = out.resolve()
    except (OSError, RuntimeError) as e:
        raise OutputError(f"{option}: cannot use {str(out)!r} ({e}); give a folder to write the result into") from None
    for p in absolute.parents:
        if p.exists() and not p.is_dir():
            raise OutputError(f"{option}: {str(out)!r} is inside a file ({p}); give a folder to write the result into")
    _refuse_other(absolute, f"{option}: {str(out)!r}")
    parent = absolute.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        probe = parent / f".{absolute.name}.probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        why = e.strerror or str(e)
        raise OutputError(
            f"{option}: cannot write into {str(parent)!r} ({why}); give a folder you can write to"
        ) from None
    return absolute


def _refuse_other(out: Path, name: str) -> None:
    """An OutputError when ``out`` is a file, or a folder of something other than a result
    (which a result, replacing its folder whole, would delete)."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"{name} is a file ({out}); give a folder to write the result into")
    if out.is_dir() and any(out.iterdir()) and not is_result(out):
        first = sorted(p.name for p in out.iterdir())[0]
        raise OutputError(
            f"{name} is a folder that holds no spacetime result ({first} …); a result replaces its folder "
            "whole, so give a new or empty folder (e.g. out/<name>)"
        )


def destination(out: Path, status: str, replace_solved: bool = False) -> tuple[Path, str | None]:
    """Where a result of ``status`` goes: ``out``, or — when ``out`` holds a solved result and
    this one is not solved — ``<out>.<status>`` beside it; and a line saying so (None: out)."""
    out = Path(out)
    if status == "solved" or replace_solved or status_of(out) != "solved":
        return out, None
    other = out.with_name(f"{out.name}.{status}")
    return other, (
        f"{out} holds a solved result, kept; this {status} one went to {other} (--replace to let it replace the solved one)"
    )


def replace(out: Path, fill) -> Path:
    """Write a result into ``out`` whole: ``fill(folder)`` writes the files into a temporary
    sibling, which then takes ``out``'s place (the old folder removed after). On any error —
    or an interrupt — the temporary folder is removed and ``out`` is left as it was."""
    out = Path(out)
    _refuse_other(out, repr(str(out)))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    old = out.with_name(f".{out.name}.old-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        tmp.mkdir()
        fill(tmp)
        os.chmod(tmp, 0o777 & ~_umask())  # mkdir's mode is the process's, as a plain mkdir would be
        if out.exists():
            os.rename(out, old)
        os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old.exists() and not out.exists():
            os.rename(old, out)
        raise
    shutil.rmtree(old, ignore_errors=True)
    return out


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


class Lock:
    """Held by one writer of ``out`` (``.<name>.lock`` beside it: pid and start time); re-entrant
    within a process. ``acquire`` raises OutputError when a live process holds it."""

    def __init__(self, out):
        out = Path(out)
        self.path = out.with_name(f".{out.name}.lock")
        self.out = out
        self.held = False

    def acquire(self) -> Lock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                pid, since = self._owner()
                if pid is None and _age(self.path) < 5.0:  # being written just now by its owner
                    raise OutputError(
                        f"{self.out} is being written by another spacetime process (its lock {self.path} is new); "
                        "wait for it to finish or give another folder with -o"
                    ) from None
                if pid == os.getpid():
                    return self  # this process holds it already (the command, then Motion.save)
                if pid is not None and _alive(pid):
                    raise OutputError(
                        f"{self.out} is being written by another spacetime process (pid {pid}, since {since}); "
                        "wait for it to finish or give another folder with -o"
                    ) from None
                try:  # stale: its owner is gone
                    self.path.unlink()
                except FileNotFoundError:
                    pass
                continue
            with os.fdopen(fd, "w") as f:
                f.write(f"{os.getpid()} {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
            self.held = True
            return self
        raise OutputError(f"{self.out}: could not take the lock {self.path}; remove it if no spacetime is running")

    def _owner(self) -> tuple[int | None, str]:
        try:
            pid, _, since = self.path.read_text().strip().partition(" ")
            return int(pid), since
        except (OSError, ValueError):
            return None, "?"

    def release(self) -> None:
        if self.held:
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass
            self.held = False

    def __enter__(self) -> Lock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _age(path: Path) -> float:
    try:
        return time.time() - path.stat().st_mtime
    except OSError:
        return float("inf")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError as e:
        return e.errno == errno.EPERM  # someone else's process: alive
    return True
