"""What the convenience methods of low layers do (``Task.solve``, ``Motion.save`` …), written
here, above every layer they need, and found through ``spacetime.core.hooks``."""

from __future__ import annotations

import sys
from pathlib import Path

from spacetime.core.errors import SceneError, SpacetimeError
from spacetime.formulation import build_problem
from spacetime.io.export import export as export_motion
from spacetime.io.scene import load_scene, task_to_toml
from spacetime.pipeline import solve_task
from spacetime.results import folder
from spacetime.viz.plots import plot_jacobian_sparsity, plot_motion
from spacetime.viz.viewer import BUNDLE, open_viewer, write_viewer


def solve(task, **options):
    """``Task.solve``: see ``spacetime.pipeline.solve_task``."""
    return solve_task(task, **options)


def jacobian_sparsity(task, representation: str = "fd"):
    """``Task.jacobian_sparsity``: the constraint Jacobian's pattern of the task's problem."""
    return build_problem(task, representation).jacobian_pattern()


def check_derivatives(task, representation: str = "fd", points: int = 3, seed: int = 0):
    """``Task.check_derivatives``: exact derivatives against central differences."""
    return build_problem(task, representation).check_derivatives(points=points, seed=seed)


def plot_sparsity(pattern, ax=None, **kwargs):
    """``JacobianPattern.plot``."""
    return plot_jacobian_sparsity(pattern, ax=ax, **kwargs)


def save(motion, out, viewer: bool = True, replace_solved: bool = False) -> Path:
    """``Motion.save``: the motion's own files, task.toml, and viewer.html, as one whole folder
    (``results.folder``); a motion that is not solved goes beside a solved result, not over it."""
    target, note = folder.destination(Path(out), motion.status, replace_solved)

    def fill(into: Path) -> None:
        motion.write_data(into)
        if motion.task is not None:
            try:
                text = task_to_toml(motion.task)
            except SceneError as e:  # a task no scene can say (a hand-made reference): the rest is saved
                print(f"note: no task.toml: {e}", file=sys.stderr)
            else:
                (into / "task.toml").write_text(text)
        if viewer and motion.model_xml is not None:
            if BUNDLE.exists():
                write_viewer(motion, into / "viewer.html")
            else:
                print("note: no viewer.html: the viewer's script is not built (run `make viewer`)", file=sys.stderr)

    with folder.Lock(Path(out)):
        folder.replace(target, fill)
    if note is not None:
        print(f"note: {note}", file=sys.stderr)
    return target


def view(motion, path=None, open_browser: bool = True) -> Path:
    """``Motion.view``."""
    return open_viewer(motion, path, open_browser=open_browser)


def task_of(motion):
    """The task a motion solved: its own, or the task.toml saved next to it."""
    if motion.task is not None:
        return motion.task
    toml = Path(motion.folder) / "task.toml" if motion.folder is not None else None
    if toml is None or not toml.exists():
        raise SpacetimeError("the sparsity plot needs the motion's task (task.toml next to motion.npz)")
    return load_scene(toml)


def plot(motion, kind: str = "all", path=None):
    """``Motion.plot``; the sparsity figure rebuilds the problem of the motion's task."""
    representation = motion.summary.get("representation", "fd")
    return plot_motion(motion, kind, path, sparsity=lambda: jacobian_sparsity(task_of(motion), representation))


def export(motion, path, format: str | None = None, fps: float | None = None) -> Path:
    """``Motion.export``."""
    return export_motion(motion, path, format=format, fps=fps)
