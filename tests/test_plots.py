"""Figures: their content is the motion's numbers (lines, points), not just a file on disk."""

import io

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from rich.console import Console

import spacetime as st
from conftest import converged, p1_task
from spacetime.cli.progress import LiveProgress
from spacetime.io.scene import load_scene
from spacetime.results import Motion


@pytest.fixture(scope="module")
def luxo(tmp_path_factory):
    m = load_scene("luxo-jump").solve()
    out = m.save(tmp_path_factory.mktemp("luxo"), viewer=False)
    return out, m


def _lines(ax):
    return {ln.get_label(): (ln.get_xdata(), ln.get_ydata()) for ln in ax.get_lines()}


def test_torque_and_force_figures_draw_the_motion(luxo):
    _, m = luxo
    fig = m.plot("torques")
    lines = _lines(fig.axes[0])
    assert set(lines) == {"theta1", "theta2", "theta3"}
    np.testing.assert_allclose(lines["theta2"][1], m.tau[:, 4])
    fig = m.plot("forces")
    normal, tangential = _lines(fig.axes[0]), _lines(fig.axes[1])
    np.testing.assert_allclose(normal["toe"][1], m.contact_force[:, 1, 2])
    np.testing.assert_allclose(tangential["heel"][1], np.hypot(*m.contact_force[:, 0, :2].T))
    fig = m.plot("trajectories")
    lengths, angles = _lines(fig.axes[0]), _lines(fig.axes[1])
    assert set(lengths) == {"x", "z"} and set(angles) == {"phi", "theta1", "theta2", "theta3"}
    np.testing.assert_allclose(angles["theta3"][1], m.q[:, 5])


def test_convergence_figure_is_the_solver_log(luxo):
    _, m = luxo
    fig = m.plot("convergence")
    obj = fig.axes[0].get_lines()[0].get_ydata()
    log = m.summary["log"]
    # (the log's length against summary["iterations"]: 170 entries for 167 iterations on luxo-jump,
    # whose solve now passes through IPOPT's restoration phase; noted as its own issue)
    assert len(obj) == len(log)
    np.testing.assert_allclose(obj, [r["objective"] for r in log])
    assert obj[-1] == pytest.approx(m.objective)
    inf = {ln.get_label(): ln.get_ydata() for ln in fig.axes[1].get_lines()}
    np.testing.assert_allclose(inf["primal infeasibility"], [r["inf_pr"] for r in log])


def test_sparsity_figure_points_are_the_jacobian_pattern(luxo):
    out, m = luxo
    loaded = Motion.load(out)  # the task comes back from task.toml
    fig = loaded.plot("sparsity")
    pattern = m.task.jacobian_sparsity()
    pts = np.concatenate([c.get_offsets() for c in fig.axes[0].collections])
    got = {(int(x), int(y)) for x, y in pts}
    assert got == set(zip(pattern.cols.tolist(), pattern.rows.tolist()))
    assert len(pts) == pattern.nnz


def test_plot_all_writes_one_png_per_figure(luxo, tmp_path):
    _, m = luxo
    figs = m.plot("all", tmp_path / "figs")
    for kind in figs:
        data = (tmp_path / "figs" / f"{kind}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(st.SpacetimeError, match="trajectories"):
        m.plot("spectrum")


def test_live_progress_shows_each_iteration_and_the_dual_infeasibility():
    rows = []
    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, width=120)
    with LiveProgress("P1", console=console) as live:

        def printer(row):
            rows.append(row)
            live(row)

        m = p1_task(50).solve(progress=printer)
    assert converged(m)
    text = buf.getvalue()
    assert "objective" in text and "inf_du" in text
    assert f"{rows[-1]['objective']:.7g}" in text
    # the dual infeasibility is ‖∇f + Jᵀλ_g + λ_x‖∞: zero at the optimum of this QP, not at the start
    assert rows[-1]["inf_du"] < 1e-6 < rows[0]["inf_du"]
