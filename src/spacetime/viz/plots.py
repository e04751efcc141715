"""Matplotlib figures. matplotlib is imported inside each function (Agg when no display)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spacetime.core.errors import SpacetimeError
from spacetime.results.check import mujoco_model
from spacetime.results.units import coord_units


def _axes(ax):
    if ax is not None:
        return ax.figure, ax
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg") and not _has_display():
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    return fig, ax


def _has_display() -> bool:
    import os

    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def plot_jacobian_sparsity(pattern, ax=None, markersize: float | None = None, color_by_kind: bool = True):
    """Draw the constraint Jacobian's structural nonzeros (one dot each: x = variable, y =
    constraint row, rows downwards) on ``ax`` (a new figure if None); returns the Figure.

    ``pattern`` is a ``JacobianPattern`` (``task.jacobian_sparsity()``). Rows are coloured by the
    kind of constraint they belong to (chain link, dynamics, pose, ...)."""
    fig, ax = _axes(ax)
    nrow, ncol = pattern.shape
    ms = markersize if markersize is not None else max(0.2, min(6.0, 3000.0 / max(nrow, ncol)))
    if color_by_kind:
        kinds = pattern.row_kind[pattern.rows]
        kinds = np.array([str(k).split("@")[0] for k in kinds])
        for kind in dict.fromkeys(kinds):
            sel = kinds == kind
            ax.scatter(pattern.cols[sel], pattern.rows[sel], s=ms, marker="s", linewidths=0, label=kind)
        ax.legend(loc="upper right", fontsize="small", markerscale=max(1.0, 4 / ms))
    else:
        ax.scatter(pattern.cols, pattern.rows, s=ms, marker="s", linewidths=0, color="k")
    ax.set_xlim(-0.5, ncol - 0.5)
    ax.set_ylim(nrow - 0.5, -0.5)
    ax.set_xlabel(f"decision variable ({ncol})")
    ax.set_ylabel(f"constraint ({nrow})")
    ax.set_title(f"constraint Jacobian: {pattern.nnz} nonzeros, band of {pattern.bandwidth_in_stages()} stage(s)")
    ax.set_aspect("auto")
    return fig


KINDS = ("trajectories", "torques", "forces", "convergence", "sparsity")


def _figure(nrows: int = 1, height: float = 3.2):
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg") and not _has_display():
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, 1, figsize=(7.5, height * nrows), sharex=True, squeeze=False)
    return fig, list(axes[:, 0])


def _rotational(motion) -> np.ndarray:
    """Per coordinate: True for angles and quaternion components, False for lengths (m)."""
    return np.array([u != "m" for u in coord_units(mujoco_model(motion.model_xml, motion)[1])[0]])


def plot_trajectories(motion):
    """Generalized coordinates over time: lengths (m) above, angles (rad) below."""
    rot = _rotational(motion) if motion.model_xml is not None else np.zeros(motion.q.shape[1], bool)
    groups = [(~rot, "position (m)"), (rot, "angle (rad)")]
    groups = [(sel, label) for sel, label in groups if sel.any()]
    fig, axes = _figure(len(groups))
    for ax, (sel, label) in zip(axes, groups):
        for j in np.flatnonzero(sel):
            ax.plot(motion.t, motion.q[:, j], label=str(motion.coord_names[j]))
        ax.set_ylabel(label)
        ax.legend(fontsize="small", ncol=4, loc="best")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(f"{motion.summary.get('character', '')}: generalized coordinates q(t)")
    return fig


def plot_torques(motion):
    """Actuation on the driven coordinates (N·m, N), and the muscles' rest angles if any."""
    driven = [j for j in range(motion.tau.shape[1]) if np.any(motion.tau[:, j] != 0)]
    rest = motion.muscle_rest if motion.muscle_rest is not None else np.zeros((motion.t.size, 0))
    fig, axes = _figure(2 if rest.shape[1] else 1)
    ax = axes[0]
    for j in driven:
        ax.plot(motion.t, motion.tau[:, j], label=str(motion.dof_names[j]))
    ax.set_ylabel("generalized force (N·m or N)")
    ax.set_title(f"{motion.summary.get('character', '')}: actuation τ(t)")
    if driven:
        ax.legend(fontsize="small", ncol=4)
    ax.grid(alpha=0.3)
    if rest.shape[1]:
        for i in range(rest.shape[1]):
            axes[1].plot(motion.t, rest[:, i], label=str(motion.muscle_name[i]))
        axes[1].set_ylabel("muscle rest angle (rad)")
        axes[1].legend(fontsize="small", ncol=4)
        axes[1].grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return fig


def plot_forces(motion):
    """Contact forces on the character (world frame): normal component above, tangential
    magnitude below, one line per contact point."""
    f = motion.contact_force
    fig, axes = _figure(2)
    for c in range(f.shape[1]):
        name = str(motion.contact_name[c])
        axes[0].plot(motion.t, f[:, c, 2], label=name)
        axes[1].plot(motion.t, np.hypot(f[:, c, 0], f[:, c, 1]), label=name)
    axes[0].set_ylabel("normal force (N)")
    axes[1].set_ylabel("tangential force (N)")
    axes[0].set_title(f"{motion.summary.get('character', '')}: contact forces" + ("" if f.shape[1] else " (none)"))
    for ax in axes:
        ax.grid(alpha=0.3)
        if f.shape[1]:
            ax.legend(fontsize="small", ncol=4)
    axes[-1].set_xlabel("time (s)")
    return fig


def plot_convergence(motion):
    """The solver's log: objective above, primal and dual infeasibility (log scale) below, per
    iteration (of the last solver run; continuation stages are in summary['continuation'])."""
    log = motion.summary.get("log") or []
    it = np.array([r["iteration"] for r in log], float)
    fig, axes = _figure(2)
    axes[0].plot(it, [r["objective"] for r in log], marker=".", color="k")
    axes[0].set_ylabel("objective")
    for key, label in (("inf_pr", "primal infeasibility"), ("inf_du", "dual infeasibility")):
        vals = np.array([np.nan if r.get(key) is None else r[key] for r in log], float)
        if np.isfinite(vals).any():
            axes[1].semilogy(it, np.where(vals > 0, vals, np.nan), marker=".", label=label)
    axes[1].set_ylabel("infeasibility")
    axes[1].legend(fontsize="small")
    axes[1].set_xlabel("iteration")
    s = motion.summary
    axes[0].set_title(
        f"{s.get('character', '')}: {s.get('solver', '')} {s.get('status', '')}, {len(log) - 1} iterations"
    )
    for ax in axes:
        ax.grid(alpha=0.3)
    return fig


def plot_motion(motion, kind: str = "all", path=None, sparsity=None):
    """One figure (``kind`` in KINDS) or a dict of all of them ("all"); written as PNG when
    ``path`` is given (a file for one figure, a folder — one <kind>.png each — for "all").
    ``sparsity``: a callable giving the Jacobian pattern of the motion's task (the "sparsity"
    figure; ``Motion.plot`` passes one that rebuilds the task's problem)."""

    def jacobian(m):
        if sparsity is None:
            raise SpacetimeError("the sparsity plot needs the motion's task (task.toml next to motion.npz)")
        return plot_jacobian_sparsity(sparsity())

    makers = {
        "trajectories": plot_trajectories,
        "torques": plot_torques,
        "forces": plot_forces,
        "convergence": plot_convergence,
        "sparsity": jacobian,
    }
    if kind != "all" and kind not in makers:
        raise SpacetimeError(f"unknown plot {kind!r}; choose one of {', '.join(KINDS)} or all")
    kinds = KINDS if kind == "all" else (kind,)
    figs = {k: makers[k](motion) for k in kinds}
    if path is not None:
        path = Path(path)
        if kind == "all" or path.suffix.lower() != ".png":
            path.mkdir(parents=True, exist_ok=True)
            for k, fig in figs.items():
                fig.savefig(path / f"{k}.png", dpi=110, bbox_inches="tight")
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            figs[kind].savefig(path, dpi=110, bbox_inches="tight")
    return figs if kind == "all" else figs[kind]
