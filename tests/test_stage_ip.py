"""stage-ip (our interior point on the block-tridiagonal Newton step) against IPOPT + MUMPS, an
independent implementation of the same algorithm: the same optimum, the same verdict, and the
motion checked by MuJoCo and the replay (every solve's summary)."""

import numpy as np
import pytest

import spacetime as st
from spacetime.results.check import mujoco_residuals


@pytest.mark.parametrize(
    "scene,rep,steps",
    [
        ("arm3-reach", "hermite-simpson", 100),
        ("luxo-jump", "fd", 100),
        ("luxo-jump", "hermite-simpson", 40),
        ("biped5-walk", "fd", 40),  # periodic: the heel-strike map from the last sample to the first, the border
    ],
)
def test_stage_ip_reaches_ipopts_optimum(scene, rep, steps):
    task = st.load_scene(scene).with_steps(steps)
    common = dict(representation=rep, refinements=0, refine=False, residuals=False)
    ip = task.solve(solver="ipopt", **common)
    ours = task.solve(solver="stage-ip", **common)
    assert ours.summary["solver"] == "stage-ip"
    assert ours.status == ip.status, ours.summary.get("reason")
    assert ours.status in ("solved", "unresolved")  # the equations hold; the replay decides between the two
    assert abs(ours.objective - ip.objective) <= 5e-3 * ip.objective
    assert mujoco_residuals(ours.model_xml, ours)["max_dynamics_residual"] < 1e-6


def test_stage_ip_refuses_rows_between_far_stages_that_are_nonlinear_in_both_by_name():
    """A row between stages far apart enters the Newton step as its border, which needs the
    row's Hessian within stages (linear in one end, as a periodic map is in the start state)."""
    import casadi as ca

    from spacetime.nlp.stage_nlp import Block, StageNLP
    from spacetime.solvers import get_solver

    z, zn, p = ca.SX.sym("z", 1), ca.SX.sym("zn", 1), ca.SX.sym("p", 0)
    nlp = StageNLP(1, 5)
    nlp.add(Block("effort", ca.Function("e", [z, zn, p], [z**2]), np.arange(4), np.zeros((0, 4)), objective=True))
    nlp.add(Block("ends", ca.Function("n", [z, zn, p], [z * zn]), [3], np.zeros((0, 1)), 1.0, 1.0, partner=[0]))
    nlp.build()
    assert "ends" in get_solver("stage-ip").accepts(nlp)
    nlp = StageNLP(1, 5)
    nlp.add(Block("effort", ca.Function("e", [z, zn, p], [z**2]), np.arange(4), np.zeros((0, 4)), objective=True))
    nlp.add(Block("ends", ca.Function("n", [z, zn, p], [z**2 - zn]), [3], np.zeros((0, 1)), 0.0, 0.0, partner=[0]))
    nlp.build()
    assert get_solver("stage-ip").accepts(nlp) is None


def test_the_refined_step_solves_the_kkt_system_assembled_apart():
    """The step stage-ip takes (factorization in the Riccati order, equilibration, refinement) against
    the KKT matrix assembled independently from the NLP's sparse Hessian and Jacobian (SciPy), at the
    start of a contact task (its least-squares multipliers, random right-hand sides): the residual
    within IPOPT's residual_ratio_max (1e-10 of ‖x‖ + ‖b‖), the fixed variables' zero step and the
    slacks' step read back."""
    import numpy as np
    import scipy.sparse as sps

    from spacetime.formulation.problem import build_problem
    from spacetime.solvers.stage_ip import InteriorPoint

    p = build_problem(st.load_scene("luxo-jump").with_steps(6), "hermite-simpson")
    ip = InteriorPoint(p.nlp, p.initial_guess(), None, {})
    rng = np.random.default_rng(1)
    sig_w, sig_s = ip._sigmas()
    d_c = np.zeros(ip.m)
    d_c[ip.ineq] = 1.0 / sig_s
    assert ip.factorize(ip._hessian(ip.lam), sig_w, d_c)
    r_x, r_c, r_s = rng.standard_normal(p.nlp.nw), rng.standard_normal(ip.m), rng.standard_normal(int(ip.ineq.sum()))
    dw, dlam, ds = ip.direction(r_x, r_c, r_s, sig_s)
    H, d_x, d_cc = ip.matrix
    f = np.flatnonzero(ip.free)
    Hs = (H + sps.triu(H, 1).T).tocsc()[f][:, f] + sps.diags(d_x[f])
    Js = (sps.diags(ip.dg) @ ip.J.tocsr()).tocsc()[:, f]
    K = sps.bmat([[Hs, Js.T], [Js, -sps.diags(d_cc)]]).tocsr()
    rc = r_c.copy()
    rc[ip.ineq] -= r_s / sig_s
    rhs = np.concatenate([r_x[f], rc])
    residual = K @ np.concatenate([dw[f], dlam]) - rhs
    x = np.concatenate([dw[f], dlam])
    assert np.abs(residual).max() <= 1e-10 * (np.abs(x).max() + np.abs(rhs).max())
    assert np.all(dw[ip.fixed] == 0)
    np.testing.assert_allclose(ds, (dlam[ip.ineq] - r_s) / sig_s)


def test_bench_solvers_runs_both_solvers_each_in_its_process_and_tabulates_them():
    """`spacetime bench --solvers` on one scene: two fresh processes, IPOPT's optimum and ours
    agree (P1: a QP, one optimum), and the table has the scene's line with both."""
    from spacetime.cli.bench import solvers, solvers_table

    rows = solvers(["particle"])
    assert [r["solver"] for r in rows] == ["stage-ip", "ipopt"]
    assert all(r["status"] == "solved" for r in rows)
    assert abs(rows[0]["objective"] - rows[1]["objective"]) <= 1e-6 * rows[1]["objective"]
    line = [ln for ln in solvers_table(rows, known={}).splitlines() if ln.startswith("| particle |")]
    assert len(line) == 1 and line[0].count(f"{rows[1]['objective']:.4f}") == 2
    # against a best optimum known on the same grid: how far above it each stopped, or below it
    J = rows[1]["objective"]
    above = solvers_table(rows, known={"particle": {"objective": J / 1.1, "grid": "fd 100", "found_by": "-"}})
    assert above.count("(+10.00 %)") == 2
    below = solvers_table(rows, known={"particle": {"objective": J * 1.1, "grid": "fd 100", "found_by": "-"}})
    assert below.count("below the best known") == 2
    other_grid = solvers_table(rows, known={"particle": {"objective": J / 1.1, "grid": "fd 200", "found_by": "-"}})
    assert "%" not in other_grid.splitlines()[-1]
