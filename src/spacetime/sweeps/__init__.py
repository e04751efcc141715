"""Families of motions: a scene solved over a grid of its parameters (``spacetime sweep``), or
a task made by a Python function for each point (``spacetime.sweeps``).

Points start from a solved neighbour (continuation, ``sweep.plan``), run in this process, a pool
of local processes or on a Ray cluster (``sweep.engines``), and are written as they finish into
one folder with a table and a gallery (``sweep.store``, ``viz.gallery``).
"""

from __future__ import annotations

import copy
import hashlib
import json
import tempfile
import tomllib
from pathlib import Path

from spacetime.core.errors import SceneError
from spacetime.sweeps.axes import Axis, SweepError, make_axes, parse_vary, point_scene, points
from spacetime.sweeps.run import Outcome, Point, Sweep, run, validate

__all__ = ["Axis", "Outcome", "SweepError", "from_scene", "from_factory", "run", "sweep", "table"]


def from_scene(scene: str | Path, vary: list[str], mode: str = "grid", steps: int | None = None) -> Sweep:
    """The sweep of a scene file (or built-in example) over ``--vary`` specs (``steps``: the
    scene's time.steps replaced); every point's scene is checked before anything is solved."""
    from spacetime.io.scene import parse_scene, scene_path

    path = scene_path(scene)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError) as e:
        raise SceneError(f"cannot be read as a scene ({e})", str(path)) from None
    if steps is not None:
        data.setdefault("time", {})["steps"] = steps
    base = parse_scene(copy.deepcopy(data), str(path))
    axes = make_axes(data, [parse_vary(v) for v in vary], base.character.coord_names)
    pts = [Point(g, v, point_scene(data, axes, v)) for g, v in points(axes, mode)]
    sw = Sweep(base.name, axes, pts, mode, str(path))
    sw.definition = {
        "scene": str(path),
        "scene_sha256": hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest(),
        "axes": [{"key": a.key, "values": list(a.values)} for a in axes],
    }
    validate(sw)
    return sw


def from_factory(task_factory, params, mode: str = "grid", name: str | None = None) -> Sweep:
    """The sweep of ``task_factory(**point)`` over ``params``: a mapping of names to values (their
    grid, or with mode="zip" their values taken together), or a list of mappings (the points
    themselves, in order). Each point's Task is written as a scene, so that any worker can build
    it again."""
    from spacetime.io.scene import task_to_scene

    if isinstance(params, dict):
        if not params:
            raise SweepError("params: give at least one parameter and its values")
        axes = [Axis(str(k), (), tuple(_plain(v))) for k, v in params.items()]
        grid = points(axes, mode)
    else:
        listed = [dict(p) for p in params]
        if not listed:
            raise SweepError("params: give at least one point")
        keys = list(listed[0])
        for j, p in enumerate(listed):
            if list(p) != keys:
                raise SweepError(
                    f"params[{j}]: has {sorted(p)}, the first point {sorted(keys)}; give every point the same names"
                )
        axes = [Axis(k, (), tuple(p[k] for p in listed)) for k in keys]
        mode = "zip"
        grid = [((i,) * len(keys), tuple(p[k] for k in keys)) for i, p in enumerate(listed)]
    pts = []
    for g, values in grid:
        kwargs = dict(zip([a.key for a in axes], values))
        task = task_factory(**kwargs)
        try:
            scene = task_to_scene(task)
        except SceneError as e:
            raise SweepError(f"the task of {kwargs} cannot be written as a scene for a worker ({e})") from None
        pts.append(Point(g, values, scene))
    sw = Sweep(name or task.name, axes, pts, mode, str(Path.cwd() / "sweep.toml"))
    sw.definition = {
        "scene": f"python:{getattr(task_factory, '__qualname__', 'task_factory')}",
        "scene_sha256": hashlib.sha256(
            json.dumps([p.scene for p in pts], sort_keys=True, default=str).encode()
        ).hexdigest(),
        "axes": [{"key": a.key, "values": [_json(v) for v in a.values]} for a in axes],
    }
    return sw


def _plain(values):
    try:
        return [_json(v) for v in values]
    except TypeError:
        raise SweepError(f"params: {values!r} is not a list of values") from None


def _json(v):
    return v.item() if hasattr(v, "item") else v


def table(rows):
    """The rows as a pandas DataFrame when pandas is installed, else the list of dicts."""
    ordered = [rows[i] for i in sorted(rows)] if isinstance(rows, dict) else list(rows)
    try:
        import pandas as pd
    except ImportError:
        return ordered
    return pd.DataFrame(ordered)


def sweep(
    task_factory,
    params,
    out=None,
    mode: str = "grid",
    workers: int = 1,
    ray: str | None = None,
    resume: bool = False,
    replace: bool = False,
    timeout: float | None = None,
    roots: int | None = None,
    viewer: bool = True,
    check: bool = True,
    continuation: bool = True,
    **options,
):
    """Solve ``task_factory(**point)`` at every point of ``params`` (see ``from_factory``) and
    return the table: a pandas DataFrame if pandas is installed, else a list of dicts, one per
    point (its parameters, status, objective and terms, iterations, seconds, start, the check).
    ``out``: the folder of the points' results, the table and the gallery (default: a new
    temporary folder); ``options`` go to every ``Task.solve`` (solver, representation,
    max_iterations …). Raises ``core.interrupt.Interrupted`` after Ctrl-C, with what finished
    written (``resume=True`` finishes it)."""
    from spacetime.core import interrupt

    sw = from_factory(task_factory, params, mode)
    out = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix=f"spacetime-sweep-{sw.name}-"))
    result = run(
        sw,
        out,
        workers=workers,
        ray=ray,
        roots=roots,
        resume=resume,
        replace=replace,
        timeout=timeout,
        options=options,
        viewer=viewer,
        check=check,
        continuation=continuation,
    )
    if result.interrupted:
        raise interrupt.Interrupted(result.interrupted)
    return table(result.rows)
