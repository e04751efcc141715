"""Matplotlib figures. matplotlib is imported inside each function (Agg when no display)."""

from __future__ import annotations

import numpy as np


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
