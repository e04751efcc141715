"""Files written whole: a reader sees the old file or the new one, never half of either."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path


def temporary(path: Path) -> Path:
    """Where ``path`` is written before it is renamed into place: a hidden file beside it, named
    for this process (``.NAME.tmp-PID``; a sweep's ``--resume`` removes such leftovers)."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def write_whole(path: Path, write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` writes the file's contents to a temporary beside ``path``, which is then
    renamed to ``path`` in one step; on any error the temporary is removed and the error raised."""
    path = Path(path)
    tmp = temporary(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def write_text_whole(path: Path, text: str) -> Path:
    """``path``'s text, written whole (``write_whole``)."""
    return write_whole(path, lambda tmp: tmp.write_text(text))
