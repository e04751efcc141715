"""A solved (or partly solved) motion and its files (docs/design.md's output contract)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spacetime.core.errors import SpacetimeError
from spacetime.core.hooks import implementation

STATUSES = (
    "solved", "unresolved", "infeasible", "iteration_limit", "diverged", "not_converged", "interrupted", "timeout",
)  # fmt: skip

ARRAY_KEYS = (
    "t",
    "q",
    "qd",
    "qdd",
    "tau",
    "coord_names",
    "dof_names",
    "contact_name",
    "contact_body",
    "contact_point",
    "contact_force",
    "contact_active",
    "contact_impulse",
    "qd_before",
    "dynamics_enforced",
    "muscle_name",
    "muscle_rest",
)


@dataclass
class Motion:
    """Arrays of a motion at its K samples, and how it was obtained.

    t (K,) s; q (K, nq) m or rad; qd (K, nv) m/s or rad/s; qdd (K, nv) m/s² or rad/s²;
    tau (K, nv) N or N·m (zero on unactuated coordinates); contact_point and contact_force
    (K, C, 3) m and N, world frame; contact_active (K, C) where each point is held on the ground;
    contact_impulse (K, C, 3) N·s, world frame, the impulses of plastic impacts (zero but at an
    impact's sample); qd_before (K, nv) the velocity just before each sample (qd but at an impact,
    where qd is the velocity after it). ``summary`` holds status, solver statistics and residuals.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    coord_names: np.ndarray
    dof_names: np.ndarray
    summary: dict
    dynamics_enforced: np.ndarray | None = None  # (K,) bool: samples where the dynamics hold
    muscle_name: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    muscle_rest: np.ndarray | None = None  # (K, n_muscles) rad: the muscles' rest angles θ̄
    contact_name: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    contact_body: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    contact_point: np.ndarray | None = None
    contact_force: np.ndarray | None = None
    # (K, C) bool: the contact schedule, True where the point is held on the ground (None: where
    # its force is non-zero, for files written before it existed)
    contact_active: np.ndarray | None = None
    contact_impulse: np.ndarray | None = None  # (K, C, 3) N·s (None: no impacts, for older files)
    qd_before: np.ndarray | None = None  # (K, nv) (None: qd, for files written before impacts)
    model_xml: str | None = None
    task: object | None = field(default=None, repr=False)
    solution: dict | None = field(default=None, repr=False)  # decision vector and multipliers
    folder: Path | None = field(default=None, repr=False)  # where it was loaded from

    def __post_init__(self):
        K = self.t.shape[0]
        if self.contact_point is None:
            self.contact_point = np.zeros((K, 0, 3))
        if self.contact_force is None:
            self.contact_force = np.zeros((K, 0, 3))
        if self.contact_impulse is None:
            self.contact_impulse = np.zeros_like(np.asarray(self.contact_force, float))
        if self.qd_before is None:
            self.qd_before = np.array(self.qd, dtype=float, copy=True)
        if self.contact_active is None:
            self.contact_active = np.any(np.asarray(self.contact_force) != 0.0, axis=2)
        if self.muscle_rest is None:
            self.muscle_rest = np.zeros((K, 0))
        if self.dynamics_enforced is None:
            self.dynamics_enforced = np.ones(K, dtype=bool)

    @property
    def status(self) -> str:
        return self.summary["status"]

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def objective(self) -> float:
        return self.summary["objective"]

    def __repr__(self) -> str:
        s = self.summary
        objective = s["objective"] if isinstance(s["objective"], (int, float)) else float("nan")
        return (
            f"<Motion {s.get('character')} {s['status']}: K={self.t.size}, objective={objective:.6g}, "
            f"{s['iterations']} iterations of {s['solver']}>"
        )

    # ------------------------------------------------------------------ files
    def save(self, out, viewer: bool = True, replace_solved: bool = False) -> Path:
        """Write summary.json, motion.npz, model.xml and task.toml into the folder ``out``, and
        viewer.html (the motion in a browser, offline) unless ``viewer`` is False; returns the
        folder written. The folder is replaced whole (written beside it, then renamed into
        place), never by a motion that is not solved when it holds a solved one: that motion goes
        to ``<out>.<status>`` instead, unless ``replace_solved``."""
        return implementation("save")(self, out, viewer=viewer, replace_solved=replace_solved)

    def write_data(self, out) -> Path:
        """Write the motion's own files into the folder ``out``: motion.npz, model.xml and, last,
        summary.json (``save`` adds task.toml and viewer.html). Non-finite numbers of the
        summary are written as null (JSON has no NaN)."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        np.savez(out / "motion.npz", **{k: getattr(self, k) for k in ARRAY_KEYS})
        if self.model_xml is not None:
            (out / "model.xml").write_text(self.model_xml)
        text = json.dumps(_finite(self.summary), indent=2, default=_json_default, allow_nan=False)
        (out / "summary.json").write_text(text + "\n")
        return out

    @classmethod
    def load(cls, out) -> Motion:
        """Read a folder written by ``save`` (the task itself stays as task.toml)."""
        out = Path(out)
        if not (out / "motion.npz").is_file() or not (out / "summary.json").is_file():
            raise SpacetimeError(
                f"{str(out)!r} holds no motion (motion.npz and summary.json); give the folder `spacetime solve` wrote"
            )
        arrays = _read_arrays(out / "motion.npz")
        summary = _read_summary(out / "summary.json")
        try:
            xml = (out / "model.xml").read_text(encoding="utf-8") if (out / "model.xml").exists() else None
        except (OSError, UnicodeDecodeError) as e:
            raise SpacetimeError(f"{out / 'model.xml'}: cannot be read ({e}); solve the scene again") from None
        motion = cls(**arrays, summary=summary, model_xml=xml)
        motion.folder = out
        return motion

    # ------------------------------------------------- views and exports (delegations)
    def view(self, path=None, open_browser: bool = True) -> Path:
        """Write viewer.html (to ``path``, else next to the saved motion, else a temporary
        folder) and open it in the browser; returns the file."""
        return implementation("view")(self, path, open_browser=open_browser)

    def plot(self, kind: str = "all", path=None):
        """A matplotlib figure of the motion: "trajectories", "torques", "forces",
        "convergence", "sparsity" (needs the task), or "all" (a dict of them). Saved as PNG
        when ``path`` is given (a folder for "all")."""
        return implementation("plot")(self, kind, path)

    def export(self, path, format: str | None = None, fps: float | None = None) -> Path:
        """Write the motion as glTF binary (.glb), BVH (.bvh) or CSV (.csv), chosen by
        ``format`` or the file's suffix; every sample unless ``fps`` resamples it."""
        return implementation("export")(self, path, format=format, fps=fps)


_REQUIRED = ("t", "q", "qd", "qdd", "tau", "coord_names", "dof_names")


def _damaged(path: Path, why: str) -> SpacetimeError:
    return SpacetimeError(
        f"{path}: {why}; the file is damaged or was not written by spacetime (solve the scene again to rewrite it)"
    )


def _read_arrays(path: Path) -> dict:
    """motion.npz's arrays, every one read and its shape checked (a truncated or foreign file is
    refused with the reason, never a traceback)."""
    import zipfile
    import zlib

    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in ARRAY_KEYS if k in data.files}
    except EOFError:
        raise _damaged(path, "it is empty") from None
    except (OSError, ValueError, zipfile.BadZipFile, zlib.error, KeyError) as e:
        raise _damaged(path, f"it cannot be read as NumPy arrays ({str(e).split('. ')[0]})") from None
    missing = [k for k in _REQUIRED if k not in arrays]
    if missing:
        raise _damaged(path, f"it has no {', '.join(missing)}")
    t = arrays["t"]
    K = t.shape[0] if t.ndim == 1 else -1
    nq, nv = arrays["coord_names"].size, arrays["dof_names"].size
    shapes = {"t": (K,), "q": (K, nq), "qd": (K, nv), "qdd": (K, nv), "tau": (K, nv)}
    for k, want in shapes.items():
        a = arrays[k]
        if K < 1 or a.shape != want or not np.issubdtype(a.dtype, np.floating):
            raise _damaged(path, f"its {k} has shape {a.shape} ({a.dtype}), not {want} floats")
    if not np.isfinite(t).all():
        raise _damaged(path, "its times t are not all finite")
    return arrays


def _read_summary(path: Path) -> dict:
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise _damaged(path, f"it is not valid JSON ({e})") from None
    if not isinstance(summary, dict) or summary.get("status") not in STATUSES:
        got = summary.get("status") if isinstance(summary, dict) else type(summary).__name__
        raise _damaged(path, f"it has no status of {', '.join(STATUSES)} (got {got!r})")
    summary.setdefault("objective", None)
    summary.setdefault("iterations", 0)
    summary.setdefault("solver", "?")
    return summary


def _finite(o):
    """The summary with every non-finite float as None (JSON's null)."""
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    if isinstance(o, (float, np.floating)):
        return float(o) if np.isfinite(o) else None
    return o


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))
