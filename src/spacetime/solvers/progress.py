"""A solve's progress: the iteration callback the CasADi solvers call, and the plain printer."""

from __future__ import annotations

import sys
import time

import casadi as ca
import numpy as np

from spacetime.core import interrupt


class Progress(ca.Callback):
    """Called by the solver after every iteration: records objective and primal infeasibility,
    and, when a printer is attached (unless its ``dual`` attribute is False), the dual infeasibility ‖∇f + Jᵀλ_g + λ_x‖∞ (unscaled: one
    gradient and one Jacobian evaluation more per iteration) and hands the row to the printer."""

    def __init__(self, nlp, printer):
        ca.Callback.__init__(self)
        self.nlp = nlp
        self.nw, self.ng = nlp.nw, nlp.ng
        self.lbg, self.ubg = nlp.lbg, nlp.ubg
        self.printer = printer
        self.rows: list[dict] = []
        self.last: dict | None = None
        self.t0 = time.perf_counter()
        self.construct("progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nw)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        try:
            self._record(arg)
        except interrupt.Interrupted:  # Ctrl-C while in this callback: ask the solver to stop
            return [1]
        # a stop asked for from another thread (interrupt.request: a newer edit in the editor)
        return [1 if interrupt.requested() else 0]

    def _record(self, arg):
        # the iterate, kept for a solver that lets an interrupt escape (sqpmethod): its last one
        self.last = {k: np.asarray(arg[i]).ravel().copy() for k, i in (("x", 0), ("lam_x", 3), ("lam_g", 4))}
        f = float(arg[1])
        g = np.asarray(arg[2]).ravel()
        inf_pr = float(np.max(np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0), initial=0.0))
        row = {"iteration": len(self.rows), "objective": f, "inf_pr": inf_pr, "elapsed": time.perf_counter() - self.t0}
        if self.printer is not None and getattr(self.printer, "dual", True):  # (a printer may not want it)
            x = np.asarray(arg[0]).ravel()
            grad = np.asarray(self.nlp.grad_f_fn(x, [])[1]).ravel()
            jac = self.nlp.jac_g_fn(x, [])[1]
            lam_g = np.asarray(arg[4]).ravel()
            lam_x = np.asarray(arg[3]).ravel()
            r = grad + np.asarray(ca.mtimes(jac.T, ca.DM(lam_g))).ravel() + lam_x
            row["inf_du"] = float(np.max(np.abs(r), initial=0.0))
        self.rows.append(row)
        self.printer = show(self.printer, row)


def show(printer, row: dict):
    """Hand the row to the printer; the printer, or None once its output has gone away (stderr
    piped into a program that stopped reading: the solve goes on without the display, where the
    error would have stopped the solver)."""
    if printer is None:
        return None
    try:
        printer(row)
    except OSError:
        return None
    return printer


def stderr_printer(row: dict) -> None:
    """One plain line per iteration on stderr (the display when stderr is not a terminal)."""
    if row["iteration"] == 0:
        print(f"{'iter':>5} {'objective':>14} {'inf_pr':>10} {'inf_du':>10} {'time s':>8}", file=sys.stderr)
    du = row.get("inf_du")
    print(
        f"{row['iteration']:5d} {row['objective']:14.7g} {row['inf_pr']:10.2e} "
        f"{du if du is not None else float('nan'):10.2e} {row['elapsed']:8.3f}",
        file=sys.stderr,
        flush=True,
    )
