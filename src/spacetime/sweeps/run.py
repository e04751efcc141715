"""The driver of a sweep: points in continuation order, handed to an engine, written as they
finish (``sweep.store``), a gallery at the end.

A point is submitted once the neighbour it starts from (``sweep.plan``) is finished; it starts
from that neighbour's motion when it solved, else from another solved neighbour, else cold. A
point that fails or passes its time limit is recorded and the sweep goes on. Ctrl-C or SIGTERM
stops the sweep: the points finished are kept (their rows and the table written), those being
solved are dropped, and ``--resume`` later solves only what is left.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from pathlib import Path

from spacetime.core import interrupt
from spacetime.core.errors import SceneError
from spacetime.sweeps import engines
from spacetime.sweeps.axes import Axis, SweepError, describe
from spacetime.sweeps.plan import plan as make_plan
from spacetime.sweeps.point import Job
from spacetime.sweeps.store import Store, point_name

# a neighbour whose motion is a start: its equations hold (the replay may not, on its grid)
STARTS = ("solved", "unresolved")


@dataclass
class Point:
    grid: tuple  # index along each axis
    values: tuple  # value along each axis
    scene: dict  # the point's scene data


@dataclass
class Sweep:
    """A sweep's points over its axes, each with its scene; ``source`` is the scene file the
    scenes came from (character files are relative to it)."""

    name: str
    axes: list[Axis]
    points: list[Point]
    mode: str
    source: str
    definition: dict = field(default_factory=dict)  # what identifies it for a resume


@dataclass
class Outcome:
    rows: dict  # point index: its row
    interrupted: int | None  # the signal that stopped the sweep (None: it ran to the end)
    out: Path
    seconds: float
    files: list


def validate(sw: Sweep) -> None:
    """Every point's scene read as a scene (its own errors naming the point) before any solve."""
    from spacetime.io.scene import parse_scene

    for i, p in enumerate(sw.points):
        try:
            parse_scene(copy.deepcopy(p.scene), sw.source)
        except SceneError as e:
            raise SweepError(f"point {i} ({describe(sw.axes, p.values)}): {e}") from None


def run(
    sw: Sweep,
    out: Path,
    workers: int = 1,
    ray: str | None = None,
    roots: int | None = None,
    resume: bool = False,
    replace: bool = False,
    timeout: float | None = None,
    options: dict | None = None,
    viewer: bool = True,
    check: bool = True,
    report=None,
    continuation: bool = True,
) -> Outcome:
    """Solve every point of ``sw`` into ``out``; ``report(line)`` hears one line per point.
    ``continuation``: False starts every point cold (what the bench compares against)."""
    t_start = time.perf_counter()
    options = dict(options or {})
    n = len(sw.points)
    keys = [a.key for a in sw.axes]
    store = Store(out, sw.definition | {"points": n, "mode": sw.mode, "options": options}, keys)
    finished = store.open(resume=resume, replace=replace)
    try:
        args = (workers, ray, roots, timeout, options, viewer, check, report, continuation)
        return _run(sw, store, finished, *args, t_start)
    finally:
        store.close()


def _run(sw, store, finished, workers, ray, roots, timeout, options, viewer, check, report, continuation, t_start):
    n = len(sw.points)
    numeric = [a.numeric for a in sw.axes]
    scenes, working_dir = _shipped_scenes(sw, ray is not None)
    varied = {a.path[:2] for a in sw.axes if a.path}
    own_steps = ("time", "steps") in varied
    own_rep = ("solver", "representation") in varied
    eng = None
    rows = dict(finished)
    cache: dict[int, object] = {}  # solved points' motions (with their decision vectors), while a neighbour needs one
    stopped = None
    say = report or (lambda line: None)
    if len(rows) == n:
        say(f"all {n} points are finished already")
    try:
        with interrupt.stop_on_signals():
            eng = engines.engine(workers, ray, working_dir)
            # a root has two sides that run at once: one root per two workers keeps the plan (and so the
            # table) of a single worker for two
            pl = make_plan([p.grid for p in sw.points], numeric, sw.mode, roots or max(1, (eng.capacity + 1) // 2))
            submitted = set(rows)
            ready = [i for i in pl.order if i not in rows and (pl.parent[i] is None or pl.parent[i] in rows)]

            far: dict[int, int] = {}  # a stolen point: the finished point it starts from (see steal)
            plain = {"cold", *(point_name(k, n) for k in range(n))}  # the starts that are no fallback

            def job(i: int) -> Job:
                start, guess, fell_back = "cold", None, False
                for j in ([far[i]] if i in far else []) + (_candidates(pl, i) if continuation else []):
                    if j in rows and rows[j].get("status") in STARTS:
                        guess = cache.get(j) or _load(store.folder(j))
                        if guess is not None:
                            # (a start other than cold or a point's folder is a fallback: sweep.point)
                            start, fell_back = point_name(j, n), (rows[j].get("start") or "cold") not in plain
                            break
                return Job(
                    index=i,
                    scene=scenes[i],
                    source=scenes["source"],
                    name=f"{sw.name}-{point_name(i, n)}",
                    options=options,
                    timeout=timeout,
                    guess=guess,
                    start=start,
                    guess_fell_back=fell_back,
                    own_steps=own_steps,
                    own_representation=own_rep,
                    check=check,
                )

            while ready or eng.busy():
                while ready and eng.busy() < eng.capacity:
                    i = ready.pop(0)
                    submitted.add(i)
                    eng.submit(job(i))
                while continuation and not ready and eng.busy() < eng.capacity:
                    i = steal(pl, submitted, rows, far)
                    if i is None:
                        break
                    submitted.add(i)
                    eng.submit(job(i))
                for answer in engines.wait_some(eng):
                    i = answer["index"]
                    if answer["status"] == "interrupted":
                        stopped = interrupt.requested() or 2
                        continue
                    with interrupt.deferred():  # a result is written whole, then the signal is heard
                        params = dict(zip([a.key for a in sw.axes], sw.points[i].values))
                        rows[i] = store.write_point(answer, params, viewer=viewer)
                        store.write_table(rows, parquet=False)
                    if answer.get("motion") is not None and answer["status"] in STARTS:
                        cache[i] = answer["motion"]
                    say(_line(sw, rows[i], len(rows), n))
                    for c in pl.children[i]:
                        if c not in submitted and c not in ready:
                            ready.append(c)
                    for j in [i, *pl.neighbours[i]]:  # a motion no point still waits for is let go: its
                        # neighbours are all submitted, and none of its children is in flight (a point
                        # stolen from behind one starts from it)
                        if j in cache and all(k in submitted for k in pl.neighbours[j]):
                            if not any(c in submitted and c not in rows for c in pl.children[j]):
                                del cache[j]
                    if interrupt.requested():
                        raise interrupt.Interrupted(interrupt.requested())
                if stopped:
                    raise interrupt.Interrupted(stopped)
    except interrupt.Interrupted as e:
        stopped = e.signum
    finally:
        if eng is not None:
            eng.close(cancel=stopped is not None)
    files = store.write_table(rows) if rows else []
    if rows:
        from spacetime.viz.gallery import write_gallery

        write_gallery(store.out / "index.html", sw.name, [a.key for a in sw.axes], [rows[i] for i in sorted(rows)])
        files.append("index.html")
    return Outcome(rows, stopped, store.out, time.perf_counter() - t_start, files)


STEAL_MIN = 4  # a branch is split for an idle worker when this many of its points wait


def steal(pl, submitted: set, rows: dict, far: dict) -> int | None:
    """A point for an idle worker when none is ready: the plan's branches are uneven (a side
    whose points take longer), so the one with the most points waiting behind a point in flight
    is split — the waiting point whose own branch is nearest half of it is detached and starts
    from the nearest finished point before it (``far``), its branch behind it. None when no
    branch has STEAL_MIN points waiting, or when nothing before them is finished (a start is
    never cold: one worker's plan keeps its roots). Work stealing with warm starts kept: a
    stolen point starts a few steps from its start instead of one."""
    # the points of each branch not yet submitted, its first included: summed from the leaves up,
    # in reverse breadth-first order (a recursion would pass Python's limit on a long chain)
    waiting = dict.fromkeys(pl.order, 0)
    for i in reversed(pl.order):
        waiting[i] += i not in submitted
        if pl.parent[i] is not None and i in pl.children[pl.parent[i]]:
            waiting[pl.parent[i]] += waiting[i]

    best = None  # (points waiting, the point to detach, its start)
    for f in submitted:
        if f in rows:
            continue
        total = waiting[f]
        if total < STEAL_MIN:
            continue
        start = _finished_before(pl, f, rows)
        if start is None:
            continue
        # the waiting point whose branch is nearest half of the waiting ones
        stack, pick = list(pl.children[f]), None
        while stack:
            c = stack.pop()
            if c in submitted:
                continue
            if pick is None or abs(waiting[c] - total / 2) < abs(waiting[pick] - total / 2):
                pick = c
            stack += pl.children[c]
        if pick is not None and (best is None or total > best[0]):
            best = (total, pick, start)
    if best is None:
        return None
    _, i, start = best
    parent = pl.parent[i]
    pl.children[parent].remove(i)
    far[i] = start
    return i


def _finished_before(pl, i: int, rows: dict) -> int | None:
    """The nearest point up i's branch (i's parent, its parent, …) that finished as a start."""
    j = pl.parent[i]
    while j is not None:
        if j in rows and rows[j].get("status") in STARTS:
            return j
        j = pl.parent[j]
    return None


def _candidates(pl, i: int) -> list[int]:
    """The neighbours a point may start from: its parent first, then the others."""
    first = [pl.parent[i]] if pl.parent[i] is not None else []
    return first + [j for j in pl.neighbours[i] if j not in first]


def _load(path: Path):
    """A finished point's motion from its folder (a resume: no decision vector, so the start is
    resampled from its arrays); None when it cannot be read."""
    from spacetime.core.errors import SpacetimeError
    from spacetime.results import Motion

    try:
        return Motion.load(path)
    except SpacetimeError:
        return None


def _shipped_scenes(sw: Sweep, remote: bool) -> tuple[dict, Path | None]:
    """The points' scenes as the workers get them ({index: scene, "source": path}) and the folder
    Ray ships as their working folder: a character's model file is named absolutely for local
    workers, and relative to its own folder — shipped to each node — for Ray's."""
    out: dict = {"source": str(Path(sw.source).resolve())}
    working_dir = None
    for i, p in enumerate(sw.points):
        scene = copy.deepcopy(p.scene)
        ch = scene.get("character", {})
        if isinstance(ch, dict) and isinstance(ch.get("file"), str):
            path = Path(ch["file"])
            if not path.is_absolute():
                path = Path(sw.source).resolve().parent / path
            if remote:
                working_dir = path.parent
                ch["file"] = path.name
            else:
                ch["file"] = str(path)
        out[i] = scene
    if remote and working_dir is not None:
        out["source"] = "scene.toml"  # (relative: the worker's folder is the shipped one)
    return out, working_dir


def _line(sw: Sweep, row: dict, done: int, n: int) -> str:
    """``[ 5/21] p003 constraint[1].pose[0] = 0.45: solved, J = 80.12 in 45 iterations, 3.2 s (from p004)``"""
    values = tuple(row.get(a.key) for a in sw.axes)
    what = row["status"]
    if row.get("objective") is not None:
        what += f", J = {row['objective']:.6g} in {row.get('iterations')} iterations"
    what += f", {row.get('seconds', 0):.1f} s"
    start = row.get("start", "") or "cold"
    what += f" ({start})" if start.startswith("cold") else f" (from {start})"
    if row.get("check") and row["check"] != "passed":
        what += f"; check {row['check']}"
    if row["status"] != "solved" and row.get("reason"):
        what += f": {row['reason']}"
    w = len(str(n))
    return f"[{done:>{w}}/{n}] {point_name(row['point'], n)} {describe(sw.axes, values)}: {what}"
