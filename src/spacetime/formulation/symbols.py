"""The symbols every block of a problem is written in, and what follows from them at a sample."""

from __future__ import annotations

import casadi as ca

from spacetime.dynamics import actuator_force_expr
from spacetime.dynamics.tree import points_sx


class StageSymbols:
    """Stage k's variables ``z``, the next stage's ``zn``, a sample's reading parameters ``p2``
    (α, β), and at that sample q, q̇, q̈, the actuator forces ``tau``, the contact forces ``lam``,
    the contact points' world positions ``pts`` and their generalized force ``ext`` = Σ Jᵀ λ.
    ``between()`` gives the kinematics at a time u ∈ (0, 1) inside interval k (the symbol ``pu``),
    for representations defined between their samples."""

    def __init__(self, problem):
        tr, ch = problem.tr, problem.character
        self.tr, self.character, self.tau_slice = tr, ch, problem.tau_slice
        self.z = z = ca.SX.sym("z", problem.nz)
        self.zn = ca.SX.sym("zn", problem.nz)
        self.p2 = ca.SX.sym("ab", 2)
        self.none = ca.SX.sym("none", 0)
        self.pu = ca.SX.sym("u", 1)
        self.q, self.qd, self.qdd = tr.kinematics(z, self.p2)
        self.tau = self.act(z, self.p2)
        self.lam = z[problem.lam_slice]
        self.ext = ca.SX.zeros(problem.nv, 1)
        self.pts, self.jac = [], []  # the contact points' world positions and velocity Jacobians
        for i, (pos, J) in enumerate(points_sx(ch, self.q, problem.contact_points) if problem.contact_points else ()):
            self.pts.append(pos)
            self.jac.append(J)
            self.ext += J.T @ self.lam[3 * i : 3 * i + 3]
        self._between = None

    def act(self, zz, ab):
        """Actuator forces (nu,) from stage variables zz read with sample parameters ab: a torque's
        control, or a muscle's spring toward its rest angle."""
        qq, qqd, _ = self.tr.kinematics(zz, ab)
        return actuator_force_expr(self.character, zz[self.tau_slice], qq, qqd)

    def between(self):
        """(q, q̇, q̈) at t = (k + u) h, u the symbol ``pu`` (made on first use)."""
        if self._between is None:
            self._between = self.tr.kinematics_between(self.z, self.zn, self.pu)
        return self._between

    def at(self, u: float):
        """(q, q̇, parameter symbol) of a constraint at a sample (u = 0) or inside an interval."""
        if u == 0.0:
            return self.q, self.qd, self.p2
        qu, qdu, _ = self.between()
        return qu, qdu, self.pu

    def function(self, name: str, out, param=None) -> ca.Function:
        """A block's stage function (z_k, z_{k+1}, p) -> out; p defaults to the sample's (α, β)."""
        return ca.Function(name, [self.z, self.zn, self.p2 if param is None else param], [out])
