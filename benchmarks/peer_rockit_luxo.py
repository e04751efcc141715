"""A peer on P3 (docs/problems.md): Luxo's jump written by hand in rockit, the optimal-control front
end by FATROP's authors, solved by FATROP and by IPOPT — the formulation rockit's users write:
states q and q̇, the accelerations, joint torques and contact forces as controls, the equation of
motion M(q) q̈ + h(q, q̇) = S τ + Σ Jᵀ f as a path constraint, multiple shooting (q̈ piecewise
constant, so the integrator is exact). The lamp is P3's, with spacetime's conventions (a body's
+z at pitch a is (sin a, cos a) in the x–z plane), its dynamics by Lagrange's equations in CasADi.

Run by `spacetime bench --peer` when rockit is installed (`pip install rockit-meco`); by hand:
``python benchmarks/peer_rockit_luxo.py [N] [fatrop|ipopt]`` prints one JSON row.
"""

from __future__ import annotations

import json
import sys
import time

import casadi as ca
import numpy as np

G = 9.81
ARM, HEAD_COM = 0.4, 0.1
ROD_I = 0.3 * (3 * 0.01**2 + ARM**2) / 12  # spacetime's rod (radius 0.01) about its hinge's axis
REST = np.array([0.0, 0.0, 0.0, 0.4, -0.9, 0.6])
JUMP, T = 0.5, 1.0
F_MAX, MU = 41.2, 1.0
LIMITS = np.array([1.42, 3.07, 1.88])


def _axis(a):
    return ca.vertcat(ca.sin(a), ca.cos(a))


def _side(a):
    return ca.vertcat(ca.cos(a), -ca.sin(a))


def dynamics():
    """CasADi functions of the planar lamp: (M, h) with M q̈ + h = S τ + Σ Jᵀ f, and the sole's
    heel and toe positions with their Jacobians."""
    q, qd = ca.SX.sym("q", 6), ca.SX.sym("qd", 6)
    x, z, phi, t1, t2, t3 = ca.vertsplit(q)
    a = [phi, phi + t1, phi + t1 + t2, phi + t1 + t2 + t3]
    sole = ca.vertcat(x, z)
    j1 = sole + 0.05 * _axis(a[0])
    j2 = j1 + ARM * _axis(a[1])
    j3 = j2 + ARM * _axis(a[2])
    bodies = [  # (mass, centre of mass, inertia, angle)
        (1.0, sole + 0.025 * _axis(a[0]), 0.0035, a[0]),
        (0.3, j1 + ARM / 2 * _axis(a[1]), ROD_I, a[1]),
        (0.3, j2 + ARM / 2 * _axis(a[2]), ROD_I, a[2]),
        (0.5, j3 + HEAD_COM * _axis(a[3]), 0.005, a[3]),
    ]
    M = ca.SX.zeros(6, 6)
    V = 0
    for m, c, inertia, ang in bodies:
        Jc, Ja = ca.jacobian(c, q), ca.jacobian(ang, q)
        M += m * Jc.T @ Jc + inertia * Ja.T @ Ja
        V += m * G * c[1]
    kinetic = 0.5 * qd.T @ M @ qd
    h = ca.jacobian(M @ qd, q) @ qd - ca.gradient(kinetic, q) + ca.gradient(V, q)
    heel, toe = sole - 0.1 * _side(a[0]), sole + 0.1 * _side(a[0])
    return (
        ca.Function("eom", [q, qd], [M, h]),
        ca.Function("feet", [q], [heel, toe, ca.jacobian(heel, q), ca.jacobian(toe, q)]),
    )


def run(N: int = 100, solver: str = "fatrop") -> dict:
    """Build and solve P3's jump on N steps; the row: iterations, build and solve seconds (the
    solver's own wall time), objective, status, the sole's apex."""
    from rockit import MultipleShooting, Ocp

    t0 = time.perf_counter()
    eom, feet = dynamics()
    ocp = Ocp(t0=0, T=T)
    q, qd = ocp.state(6), ocp.state(6)
    qdd, tau = ocp.control(6), ocp.control(3)
    f_heel, f_toe = ocp.control(2), ocp.control(2)
    stance = ocp.parameter(grid="control")  # 1 where the sole is held, by sample index
    shift = ocp.parameter(grid="control")  # where: 0 at take-off, the jump's length at landing
    ocp.set_der(q, qd)
    ocp.set_der(qd, qdd)
    M, h = eom(q, qd)
    heel, toe, J_heel, J_toe = feet(q)
    S = ca.vertcat(ca.DM.zeros(3, 3), ca.DM.eye(3))
    ocp.subject_to(M @ qdd + h == S @ tau + J_heel.T @ f_heel + J_toe.T @ f_toe)
    for f in (f_heel, f_toe):
        ocp.subject_to(0 <= (f[1] <= F_MAX * stance))
        ocp.subject_to(-MU * f[1] <= (f[0] <= MU * f[1]))
    # the sole held: heel (x, z) and toe z — three equations on the base's three freedoms (the
    # fourth, toe x, repeats them and breaks LICQ: docs/problems.md); written as bounds that are
    # equal in stance and far apart in flight (stance · (…) == 0 leaves rows 0 = 0 in flight,
    # on which FATROP stalled: 1 000 iterations at N = 20)
    free = 10.0 * (1 - stance)
    ocp.subject_to(-free <= (heel[0] - (-0.1 + shift) <= free))
    ocp.subject_to(-free <= (heel[1] <= free))
    ocp.subject_to(-free <= (toe[1] <= free))
    ocp.subject_to(-LIMITS <= (q[3:] <= LIMITS))
    end = REST + np.array([JUMP, 0, 0, 0, 0, 0])
    ocp.subject_to(ocp.at_t0(q) == REST)
    ocp.subject_to(ocp.at_t0(qd) == 0)
    ocp.subject_to(ocp.at_tf(q) == end)
    ocp.subject_to(ocp.at_tf(qd) == 0)
    ocp.add_objective(ocp.integral(ca.sumsqr(tau)))
    i = np.arange(N)
    held = (i <= round(0.35 * N)) | (i >= round(0.65 * N))
    ocp.set_value(stance, held.astype(float))
    ocp.set_value(shift, np.where(i >= round(0.65 * N), JUMP, 0.0))
    ocp.set_initial(q, REST + (end - REST) * ocp.t / T)  # a plain sliding guess
    ocp.set_initial(f_heel, [0, F_MAX / 4])
    ocp.set_initial(f_toe, [0, F_MAX / 4])
    ocp.method(MultipleShooting(N=N, intg="rk"))
    if solver == "fatrop":
        opts = {"fatrop.print_level": 0}  # rockit hands FATROP the stage structure itself
    else:
        opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-8}
    ocp.solver(solver, {"expand": True, "print_time": False, "record_time": True, **opts})
    status = "solved"
    try:
        sol = ocp.solve()
        stats = sol.stats
    except RuntimeError:
        sol = ocp.non_converged_solution
        stats = sol.stats
        status = "not_converged"
    total = time.perf_counter() - t0
    solve_s = float(stats["t_wall_total"])  # the solver's own wall time (record_time)
    _, zs = sol.sample(q[1], grid="control")
    return {
        "peer": f"rockit + {solver}",
        "steps": N,
        "status": status if stats.get("success", status == "solved") else "not_converged",
        "iterations": int(stats.get("iter_count", -1)),
        "objective": float(sol.value(ocp.objective)),
        "build_s": total - solve_s,
        "solve_s": solve_s,
        "apex_m": float(np.max(zs)),
    }


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    print(json.dumps(run(n, sys.argv[2] if len(sys.argv) > 2 else "fatrop")))
