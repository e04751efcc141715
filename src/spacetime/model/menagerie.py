"""Robots of MuJoCo Menagerie by name, from the ``mujoco-menagerie`` package's cache.

spacetime never downloads a model: a robot is used where the package keeps it (its cache, or a
checkout named by ``MENAGERIE_ROOT``) and a robot that is not there yet is refused with the one
command that fetches it.
"""

from __future__ import annotations

import difflib
from pathlib import Path

from spacetime.core.errors import ModelError


def menagerie_file(name: str, entry: str | None = None) -> Path:
    """The XML file of a Menagerie robot (``entry``: one of its entry points, e.g. "scene"; by
    default the robot alone), or a ModelError saying what is missing and how to get it."""
    try:
        import mujoco_menagerie as mm
    except ImportError:
        raise ModelError(
            f"menagerie = {name!r} needs the mujoco-menagerie package: pip install 'spacetime[robots]'"
        ) from None
    try:
        robot = mm.get(name)
    except mm.UnknownRobotError:
        close = difflib.get_close_matches(name, mm.names(), n=3)
        hint = (
            f"; did you mean {', '.join(repr(c) for c in close)}?" if close else "; `mujoco-menagerie names` lists them"
        )
        raise ModelError(f"Menagerie has no robot {name!r}{hint}") from None
    try:
        point = robot.entry(entry or robot.default_model)
    except mm.UnknownEntryPointError:
        raise ModelError(
            f"the Menagerie robot {name!r} has no entry {entry!r}; it has " + ", ".join(robot.entry_names)
        ) from None
    cache = mm.Cache()
    if cache.root is not None:
        where = cache.root / robot.name
        if not where.is_dir():
            raise ModelError(f"the Menagerie robot {name!r} is not in MENAGERIE_ROOT={cache.root}")
    elif cache.is_cached(robot):
        where = cache.model_path(robot)
    else:
        size = f" ({robot.download_size / 1e6:.1f} MB)" if robot.download_size else ""
        raise ModelError(
            f"the Menagerie robot {name!r} is not on this machine; fetch it once with "
            f"`mujoco-menagerie prefetch {name}`{size} (spacetime never downloads)"
        )
    path = where / point.file
    if not path.exists():
        raise ModelError(f"the Menagerie robot {name!r} has no file {point.file} in {where}")
    return path
