"""Figures (matplotlib, imported lazily); later the web viewer."""

from spacetime.viz.plots import plot_jacobian_sparsity

__all__ = ["plot_jacobian_sparsity"]
