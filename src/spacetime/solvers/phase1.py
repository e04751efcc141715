"""The phase-1 check behind "infeasible": how close can any motion come to the constraints?"""

from __future__ import annotations

import casadi as ca
import numpy as np


def least_violation(
    problem, w0, max_iterations: int = 500, max_seconds: float = 30.0
) -> tuple[float, np.ndarray] | None:
    """Phase-1 check: how close can any decision vector come to meeting every constraint?
    Solves min ½‖e‖² + ½ ρ‖w − w0‖² subject to lbg ≤ g(w) + e ≤ ubg and the variable bounds (a
    tiny ρ keeps directions that no constraint sees well-posed). A positive optimum proves
    (locally) that the task is infeasible. Returns (max |e|, |e| per row), or None when this
    check itself does not converge (within max_iterations and max_seconds)."""
    nlp = problem.nlp
    nw, ng = nlp.nw, nlp.ng
    # the proximity term's price shows up as violation, growing with the grid: measured on P1 with a
    # constraint stated twice (feasible) from a zero start, ρ = 1e-8 left 6.9e-6 / 6.5e-5 / 1.9e-4
    # at N = 50 / 500 / 2 000 (the last two above the 10 × TOLERANCE that says "infeasible"),
    # ρ = 1e-12 leaves 6.9e-10 / 6.7e-9 / 2.7e-8; a contradictory pair (x = 0.5 and 0.6) still 0.05
    rho = 1e-12
    x = ca.MX.sym("x", nw + ng)
    w, e = x[:nw], x[nw:]
    p = ca.MX.sym("p", 0)
    g_w, J_w = nlp.jac_g_fn(w, p)
    g = g_w + e
    f = 0.5 * ca.sumsqr(e) + 0.5 * rho * ca.sumsqr(w - w0)
    J = ca.horzcat(J_w, ca.MX(ca.DM.eye(ng)))
    grad = ca.vertcat(rho * (w - w0), e)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    H = nlp.hess_triu_fn(w, p, 0, lam_g)
    H = ca.diagcat(H + lam_f * rho * ca.MX(ca.DM.eye(nw)), lam_f * ca.MX(ca.DM.eye(ng)))
    opts = {
        "print_time": False,
        "grad_f": ca.Function("g", [x, p], [f, grad], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("j", [x, p], [g, J], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(
            "h", [x, p, lam_f, lam_g], [ca.triu(H)], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
        ),
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": max_iterations,
        "ipopt.max_wall_time": float(max_seconds),
        "ipopt.tol": 1e-10,
        "ipopt.mumps_mem_percent": 5,
    }
    S = ca.nlpsol("phase1", "ipopt", {"x": x, "f": f, "g": g}, opts)
    g0 = np.asarray(nlp.fg_fn(w0)[1]).ravel()
    e0 = np.clip(g0, nlp.lbg, nlp.ubg) - g0
    lbx = np.concatenate([nlp.flat(nlp.lbx), np.full(ng, -np.inf)])
    ubx = np.concatenate([nlp.flat(nlp.ubx), np.full(ng, np.inf)])
    r = S(x0=np.concatenate([np.clip(w0, lbx[:nw], ubx[:nw]), e0]), lbg=nlp.lbg, ubg=nlp.ubg, lbx=lbx, ubx=ubx)
    if not S.stats().get("success", False):
        return None
    e_opt = np.abs(np.asarray(r["x"]).ravel()[nw:])
    return float(e_opt.max(initial=0.0)), e_opt
