"""What a sweep varies: ``KEY=START:STOP:COUNT`` or ``KEY=V1,V2,…`` on a scene's TOML path.

A KEY is the path of one value of the scene file, as the scene's own errors name it:
``time.duration``, ``character.head_mass``, ``objective[0].weight``, ``constraint[1].pose[0]``
— or, for a pose written as a list, the coordinate by name: ``constraint[1].pose.x``. The
points are the cartesian grid of the axes (``grid``) or their values taken together
(``zip``, every axis of the same length). Every point's scene is the base scene with its values
set, and is validated as a scene before anything is solved.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from dataclasses import dataclass

from spacetime.core.errors import SpacetimeError

_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


class SweepError(SpacetimeError):
    """A sweep's definition is malformed (the message names the option and the fix)."""


@dataclass(frozen=True)
class Axis:
    """One varied value: its KEY, the path into the scene's data, and its values."""

    key: str
    path: tuple  # str (a table's key) and int (an array's index) parts
    values: tuple

    @property
    def numeric(self) -> bool:
        """Whether neighbouring values are close (numbers): only then does a solved neighbour
        along this axis make a good start."""
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values)


def parse_path(key: str) -> tuple:
    """``constraint[1].pose[0]`` → ("constraint", 1, "pose", 0)."""
    out: list = []
    for part in key.split("."):
        m = _PART.fullmatch(part)
        if m is None:
            raise SweepError(
                f"--vary {key!r}: {part!r} is not a scene field; write the path as the scene names it, "
                "e.g. time.duration, character.head_mass, objective[0].weight, constraint[1].pose[0]"
            )
        out.append(m.group(1))
        out += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return tuple(out)


def _number(text: str, key: str, what: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise SweepError(f"--vary {key}: {what} {text!r} is not a number") from None
    if not math.isfinite(x):
        raise SweepError(f"--vary {key}: {what} {text!r} is not a finite number")
    return x


def parse_vary(spec: str) -> tuple[str, tuple]:
    """``KEY=START:STOP:COUNT`` (COUNT evenly spaced values, both ends included) or
    ``KEY=V1,V2,…`` (numbers, or names such as solver.name=ipopt,fatrop) → (KEY, values)."""
    key, eq, rhs = spec.partition("=")
    key = key.strip()
    if not eq or not key or not rhs.strip():
        raise SweepError(
            f"--vary {spec!r}: write KEY=START:STOP:COUNT or KEY=V1,V2,… (e.g. constraint[1].pose[0]=0.2:1.2:21)"
        )
    rhs = rhs.strip()
    if ":" in rhs:
        parts = rhs.split(":")
        if len(parts) != 3:
            raise SweepError(f"--vary {key}: {rhs!r} is not START:STOP:COUNT (three numbers, e.g. 0.2:1.2:21)")
        start, stop = _number(parts[0], key, "START"), _number(parts[1], key, "STOP")
        try:
            count = int(parts[2])
        except ValueError:
            raise SweepError(f"--vary {key}: COUNT {parts[2]!r} is not a whole number") from None
        if count < 1:
            raise SweepError(f"--vary {key}: COUNT must be at least 1, got {count}")
        if count == 1 and start != stop:
            raise SweepError(f"--vary {key}: one value from {start:g} to {stop:g}; give COUNT ≥ 2 or START = STOP")
        values = tuple(start + (stop - start) * i / (count - 1) if count > 1 else start for i in range(count))
        return key, values
    items = [x.strip() for x in rhs.split(",")]
    if any(not x for x in items):
        raise SweepError(f"--vary {key}: an empty value in {rhs!r}; separate the values by commas (0.2,0.5,0.8)")
    try:
        return key, tuple(float(x) for x in items)
    except ValueError:
        pass
    if all(not _is_number(x) for x in items):
        return key, tuple(items)
    raise SweepError(f"--vary {key}: {rhs!r} mixes numbers and names; give numbers only or names only")


def _is_number(x: str) -> bool:
    try:
        float(x)
    except ValueError:
        return False
    return True


def _step(node, part, key: str, done: str):
    """The child ``part`` of ``node`` (a table or an array), or a SweepError naming what there is."""
    if isinstance(part, int):
        if not isinstance(node, list):
            raise SweepError(f"--vary {key}: {done or 'the scene'} is not an array; remove the index [{part}]")
        if part >= len(node):
            raise SweepError(
                f"--vary {key}: {done} has {len(node)} entries (indices 0 to {len(node) - 1}), not [{part}]"
            )
        return node[part]
    if not isinstance(node, dict):
        raise SweepError(f"--vary {key}: {done or 'the scene'} is not a table; {part!r} cannot be inside it")
    if part not in node:
        has = ", ".join(sorted(node)) or "nothing"
        raise SweepError(f"--vary {key}: the scene has no {_join(done, part)} ({done or 'the top level'} has {has})")
    return node[part]


def _join(done: str, part) -> str:
    return f"{done}[{part}]" if isinstance(part, int) else (f"{done}.{part}" if done else str(part))


def resolve(data: dict, key: str, coord_names=None) -> tuple:
    """The path of ``key`` in the scene ``data``, checked to lead to one value that the scene
    sets — or to a field of a table that the scene leaves at its default (``character.head_mass``,
    checked by the scene's own validation). A coordinate's name after a pose written as an array
    becomes its index (``constraint[1].pose.x`` → ``constraint[1].pose[0]``)."""
    path = list(parse_path(key))
    node, done = data, ""
    for i, part in enumerate(path):
        last = i == len(path) - 1
        if isinstance(part, str) and isinstance(node, list) and coord_names is not None:
            names = list(coord_names)
            if part not in names:
                raise SweepError(
                    f"--vary {key}: {done} has no coordinate {part!r} (its coordinates: {', '.join(names)})"
                )
            if len(node) != len(names):
                raise SweepError(f"--vary {key}: {done} has {len(node)} values, not one per coordinate")
            path[i] = part = names.index(part)
        if last and isinstance(part, str) and isinstance(node, dict) and part not in node:
            return tuple(path)  # a field at its default: the scene's validation says whether it exists
        if i == len(path) - 2 and isinstance(node, dict) and part not in node and isinstance(path[-1], str):
            from spacetime.io.scene import FREE_TABLES

            if _join(done, part) in FREE_TABLES:  # a table of the user's names, not written yet
                return tuple(path)
        node = _step(node, part, key, done)
        done = _join(done, part)
    if isinstance(node, (dict, list)):
        kind = "a table" if isinstance(node, dict) else "an array"
        raise SweepError(f"--vary {key}: {done} is {kind}, not one value; name one of its entries")
    return tuple(path)


def current(data: dict, path: tuple):
    """The value at ``path`` (None: a field the scene leaves at its default)."""
    node = data
    for part in path:
        if isinstance(node, dict) and part not in node:
            return None
        node = node[part]
    return node


def assign(data: dict, path: tuple, value) -> None:
    node = data
    for part in path[:-1]:
        if isinstance(node, dict) and part not in node:  # a table the scene has not written (FREE_TABLES)
            node[part] = {}
        node = node[part]
    node[path[-1]] = value


def typed(axis_values: tuple, base, key: str) -> tuple:
    """The axis's values in the type of the value they replace: whole numbers for an integer
    field (``time.steps``), refused when they are not whole; floats otherwise."""
    if isinstance(base, bool):
        raise SweepError(f"--vary {key}: the scene's value is true or false; a sweep varies numbers and names")
    if isinstance(base, int):
        out = []
        for v in axis_values:
            if isinstance(v, str) or v != round(v):
                raise SweepError(f"--vary {key}: the scene's value is a whole number ({base}), got {v!r}")
            out.append(int(round(v)))
        return tuple(out)
    if isinstance(base, str) and not all(isinstance(v, str) for v in axis_values):
        raise SweepError(f"--vary {key}: the scene's value is a name ({base!r}); give names (A,B,…)")
    if isinstance(base, float) and not all(isinstance(v, float) for v in axis_values):
        raise SweepError(f"--vary {key}: the scene's value is a number ({base:g}); give numbers")
    return tuple(axis_values)


def make_axes(data: dict, specs: list[tuple[str, tuple]], coord_names=None) -> list[Axis]:
    axes, seen = [], {}
    for key, values in specs:
        path = resolve(data, key, coord_names)
        if path in seen:
            raise SweepError(f"--vary {key}: the same value as --vary {seen[path]}; vary each value once")
        seen[path] = key
        axes.append(Axis(key, path, typed(values, current(data, path), key)))
    return axes


def points(axes: list[Axis], mode: str = "grid") -> list[tuple[tuple, tuple]]:
    """[(grid index per axis, values per axis)] of the sweep: the cartesian product (``grid``,
    the last axis fastest) or the axes' values taken together (``zip``)."""
    if not axes:
        raise SweepError("give at least one --vary KEY=START:STOP:COUNT")
    if mode == "zip":
        lengths = {len(a.values) for a in axes}
        if len(lengths) > 1:
            told = ", ".join(f"{a.key}: {len(a.values)}" for a in axes)
            raise SweepError(f"--zip takes axes of one length; these have {told}")
        n = lengths.pop()
        return [((i,) * len(axes), tuple(a.values[i] for a in axes)) for i in range(n)]
    if mode != "grid":
        raise SweepError(f"mode {mode!r}: use grid or zip")
    ranges = [range(len(a.values)) for a in axes]
    return [(idx, tuple(a.values[i] for a, i in zip(axes, idx))) for idx in itertools.product(*ranges)]


def point_scene(data: dict, axes: list[Axis], values: tuple) -> dict:
    """The base scene with one point's values set (a copy)."""
    out = copy.deepcopy(data)
    for a, v in zip(axes, values):
        assign(out, a.path, v)
    return out


def describe(axes: list[Axis], values: tuple) -> str:
    """``constraint[1].pose[0] = 0.45, time.duration = 1.2`` (for messages)."""
    return ", ".join(f"{a.key} = {v:g}" if isinstance(v, float) else f"{a.key} = {v}" for a, v in zip(axes, values))
