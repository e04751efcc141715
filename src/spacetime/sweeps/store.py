"""A sweep's output folder.

    OUT/sweep.json      what the sweep is: its scene, axes, mode, points (a resume checks it)
    OUT/p000/ …         every point's result, as `spacetime solve` writes one
    OUT/rows/p000.json  every finished point's row (written after its folder: its record)
    OUT/sweep.csv       the table, one row per finished point (rewritten after each point)
    OUT/sweep.parquet   the same table, when pyarrow is installed
    OUT/index.html      the gallery (``viz.gallery``)

Every file is written whole (a temporary file or folder renamed into place), so a sweep killed
at any moment leaves finished points that a ``--resume`` keeps, and nothing half-written.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

from spacetime.core.files import write_text_whole, write_whole
from spacetime.results import folder
from spacetime.sweeps.axes import SweepError

VERSION = 1

# the table's columns after the point, its folder and its parameters (then objective.<term>)
COLUMNS = (
    "status",
    "objective",
    "iterations",
    "seconds",
    "solve_seconds",
    "build_seconds",
    "solver",
    "representation",
    "steps",
    "start",
    "check",
    "replays",
    "replay_max_relative_defect",
    "replay_worst_dof",
    "mujoco_max_dynamics_residual",
    "largest_residual",
    "max_dynamics_residual",
    "max_constraint_violation",
    "reason",
)
# a point with these statuses is finished (a resume does not solve it again)
UNFINISHED = ("interrupted",)


def point_name(index: int, n: int) -> str:
    return f"p{index:0{max(3, len(str(n - 1)))}d}"


def _json_value(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):
        return v.item()
    return v


class Store:
    """The folder ``out`` of one sweep, defined by ``definition`` (JSON data)."""

    def __init__(self, out: Path, definition: dict, keys: list[str]):
        self.out = Path(out)
        self.definition = {"version": VERSION} | definition
        self.keys = keys  # the parameters' columns
        self.n = definition["points"]
        self.lock = folder.Lock(self.out)

    # ------------------------------------------------------------------ opening
    def open(self, resume: bool = False, replace: bool = False) -> dict[int, dict]:
        """Take the folder (and its lock); the rows of the points already finished (a resume)."""
        out = self.out
        if out.exists() and not out.is_dir():
            raise SweepError(f"-o: {str(out)!r} is a file; give a folder for the sweep")
        if not out.exists():
            folder.writable(out)  # (its parents, permissions), before anything is solved
        self.lock.acquire()
        try:
            return self._open(resume, replace)
        except BaseException:
            self.lock.release()
            raise

    def _open(self, resume: bool, replace: bool) -> dict[int, dict]:
        out, manifest = self.out, self.out / "sweep.json"
        if out.is_dir() and any(out.iterdir()):
            if not manifest.is_file():
                first = sorted(p.name for p in out.iterdir())[0]
                raise SweepError(
                    f"-o: {str(out)!r} holds something other than a sweep ({first} …); give a new or empty folder"
                )
            try:
                old = json.loads(manifest.read_text())
            except (OSError, ValueError) as e:
                raise SweepError(f"{manifest}: not a sweep's definition ({e}); give another -o or --replace") from None
            if replace:
                self._clear()
            elif not resume:
                done = len(list((out / "rows").glob("*.json"))) if (out / "rows").is_dir() else 0
                raise SweepError(
                    f"-o: {str(out)!r} holds a sweep ({done} of {old.get('points', '?')} points finished); "
                    "--resume to finish it, --replace to start it over, or give another folder"
                )
            elif _comparable(old) != _comparable(self.definition):
                what = _difference(old, self.definition)
                raise SweepError(
                    f"--resume: {str(out)!r} holds another sweep ({what}); give the same scene and --vary, "
                    "or another folder, or --replace"
                )
        out.mkdir(parents=True, exist_ok=True)
        (out / "rows").mkdir(exist_ok=True)
        self._tidy()
        write_text_whole(manifest, json.dumps(self.definition, indent=2, default=_json_value) + "\n")
        return self._finished() if resume else {}

    def _tidy(self) -> None:
        """What a killed sweep left half-written (temporary folders and files) goes."""
        for d in (self.out, self.out / "rows"):
            for p in d.glob(".*.tmp-*"):
                if p.is_dir():
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    p.unlink(missing_ok=True)
            for p in d.glob(".*.old-*"):
                shutil.rmtree(p, ignore_errors=True)

    def _clear(self) -> None:
        for p in self.out.iterdir():
            if p.is_dir():
                shutil.rmtree(p)
            else:
                p.unlink()

    def _finished(self) -> dict[int, dict]:
        rows = {}
        for i in range(self.n):
            p = self.out / "rows" / f"{point_name(i, self.n)}.json"
            if not p.is_file():
                continue
            try:
                row = json.loads(p.read_text())
            except (OSError, ValueError):
                continue  # damaged: the point is solved again
            if row.get("status") not in UNFINISHED:
                rows[i] = row
        return rows

    def close(self) -> None:
        self.lock.release()

    # ------------------------------------------------------------------ writing
    def folder(self, index: int) -> Path:
        return self.out / point_name(index, self.n)

    def write_point(self, answer: dict, params: dict, viewer: bool = True) -> dict:
        """The point's folder (when it has a motion), then its row; returns the row."""
        from spacetime.viz.viewer import BUNDLE, write_viewer

        i = answer["index"]
        name = point_name(i, self.n)
        motion = answer.get("motion")
        row = {"point": i, "folder": name if motion is not None else ""} | params | answer["row"]
        if motion is not None:

            def fill(into: Path) -> None:
                motion.write_data(into)
                if answer.get("task_toml"):
                    (into / "task.toml").write_text(answer["task_toml"])
                if viewer and motion.model_xml is not None and BUNDLE.exists():
                    write_viewer(motion, into / "viewer.html")

            folder.replace(self.folder(i), fill)
        row = {k: _json_value(v) for k, v in row.items()}
        write_text_whole(self.out / "rows" / f"{name}.json", json.dumps(row, indent=1) + "\n")
        return row

    def write_table(self, rows: dict[int, dict], parquet: bool = True) -> list[str]:
        """sweep.csv (and sweep.parquet with pyarrow) of the finished points, in point order;
        returns the files written."""
        ordered = [rows[i] for i in sorted(rows)]
        columns = self.columns(ordered)
        lines = [columns]
        for r in ordered:
            lines.append([_csv_cell(r.get(c)) for c in columns])

        def write_csv(tmp):
            with open(tmp, "w", newline="") as f:
                csv.writer(f).writerows(lines)

        write_whole(self.out / "sweep.csv", write_csv)
        written = ["sweep.csv"]
        if parquet:
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError:
                return written
            table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in ordered])
            write_whole(self.out / "sweep.parquet", lambda tmp: pq.write_table(table, tmp))
            written.append("sweep.parquet")
        return written

    def columns(self, rows: list[dict]) -> list[str]:
        terms = sorted({k for r in rows for k in r if k.startswith("objective.")})
        head = ["point", "folder", *self.keys, "status", "objective", *terms]
        return head + [c for c in COLUMNS if c not in head]


def _csv_cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _comparable(d: dict) -> dict:
    """What must agree for a resume: the scene and the points (not how they are run)."""
    return {k: d.get(k) for k in ("version", "scene", "axes", "mode", "points", "options")}


def _difference(old: dict, new: dict) -> str:
    for k in ("scene", "axes", "mode", "points", "options"):
        if old.get(k) != new.get(k):
            return f"its {k} differ" if k.endswith("s") else f"its {k} differs"
    return "its definition differs"
