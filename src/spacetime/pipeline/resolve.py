"""Solving a task again after a small change, fast: the editor's re-solve (``spacetime.edit``).

A ``Resolver`` keeps the last problem it built and IPOPT's nlpsol function on it. A task whose
NLP has the same structure as the last one — the same blocks, stages, parameters and stage
functions; only bounds moved (a dragged target, a weight is no bound and rebuilds) — is solved
by that function again with the new bounds: nothing is rebuilt or re-derived. The start is the
motion on screen (its decision vector), so a small change takes few iterations.

A *time window* [k0, k1] of samples re-solves only there: every variable of the stages before
k0 and after k1 is fixed at the motion's value (IPOPT takes fixed variables out of its linear
algebra), so the chain's links across the window's ends hold the positions and velocities
there, and the constraints wholly outside are left as they were (their rows freed: constant
rows would make IPOPT's Jacobian rank-deficient). The NLP is the whole task's, so a window
needs no function of its own either.
"""

from __future__ import annotations

import hashlib
import time

import numpy as np

from spacetime.core import interrupt
from spacetime.core.errors import TaskError
from spacetime.formulation import Problem
from spacetime.pipeline.result import make_motion, mark_interrupted
from spacetime.results import Motion
from spacetime.solvers import get_solver
from spacetime.solvers.ipopt import outcome
from spacetime.solvers.nlpsol import call_nlpsol, make_nlpsol
from spacetime.solvers.progress import Progress


def structure_key(problem: Problem) -> str:
    """A digest of what the NLP's functions depend on (not its bounds): equal keys, the same
    nlpsol function solves both."""
    nlp = problem.nlp
    h = hashlib.sha256()
    h.update(f"{problem.representation}|{nlp.nz}|{nlp.S}|{nlp.nw}|{nlp.ng}".encode())
    for b in nlp.blocks:
        h.update(b.name.encode())
        h.update(b.fn.serialize().encode())
        for a in (b.stages, b.partner, b.params):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(b"o" if b.objective else b"c")
    return h.hexdigest()


class Resolver:
    """Re-solves tasks of one structure warm, reusing the nlpsol function (see the module)."""

    def __init__(self, max_iterations: int = 500, tolerance: float = 1e-9, solver_options: dict | None = None):
        self.max_iterations, self.tolerance = max_iterations, tolerance
        self.solver_options = solver_options
        self._key = None
        self._S = None
        self._cb: Progress | None = None
        self.reused = 0  # solves that reused the function (for the bench)
        self.built = 0

    def solve(self, task, guess: Motion, window: tuple[int, int] | None = None, progress=None) -> Motion:
        """Solve ``task`` from ``guess`` (a motion of the same task on its grid: the same steps
        and representation), optionally only on samples ``window`` = (k0, k1). ``progress``: a
        callable receiving each iteration's row. A stop asked for (``core.interrupt.request``)
        ends it at the next iteration, status "interrupted"."""
        representation = guess.summary.get("representation", "fd")
        t0 = time.perf_counter()
        problem = Problem(task, representation)
        if problem.K != guess.t.size:
            raise TaskError(f"the motion has {guess.t.size} samples, the task on {representation} {problem.K}", "guess")
        key = structure_key(problem)
        ipopt = get_solver("ipopt")
        reused = key == self._key
        if not reused:
            opts = ipopt.options(problem, self.max_iterations, self.tolerance, self.solver_options)
            self._cb = Progress(problem.nlp, None)
            self._S = make_nlpsol(problem, "ipopt", "ipopt", opts, self._cb)
            self._key = key
            self.built += 1
        else:
            self.reused += 1
        cb = self._cb
        cb.printer, cb.rows, cb.last, cb.t0 = progress, [], None, time.perf_counter()
        w0, lam_g, lam_x = _start(problem, guess)
        bounds = window_bounds(problem, w0, window) if window is not None else None
        setup = time.perf_counter() - t0
        res = call_nlpsol(self._S, cb, problem, w0, lam_g, lam_x, outcome, setup_seconds=setup, bounds=bounds)
        motion = make_motion(problem, res, "ipopt", build_seconds=setup)
        motion.summary["resolve"] = {
            "reused_function": reused,
            "window": None if window is None else [int(window[0]), int(window[1])],
            "window_seconds": None if window is None else [float(motion.t[window[0]]), float(motion.t[window[1]])],
        }
        if interrupt.requested():
            return mark_interrupted(motion, interrupt.requested())
        return motion


def _start(problem: Problem, guess: Motion):
    """(w0, λ_g0, λ_x0): the guess's own decision vector when it has one of this size, else its
    arrays turned into one."""
    sol = guess.solution or {}
    w = sol.get("w")
    if w is not None and w.size == problem.nlp.nw:
        lg, lx = sol.get("lam_g"), sol.get("lam_x")
        return (
            w,
            lg if lg is not None and lg.size == problem.nlp.ng else None,
            lx if lx is not None and lx.size == problem.nlp.nw else None,
        )
    return problem.guess_from_motion(guess), None, None


def window_bounds(problem: Problem, w0: np.ndarray, window: tuple[int, int]) -> dict:
    """The bounds that re-solve only samples k0 … k1: the stages outside fixed at w0, the rows
    that then depend on fixed variables alone freed."""
    nlp = problem.nlp
    k0, k1 = int(window[0]), int(window[1])
    if not 0 <= k0 < k1 <= problem.K - 1:
        raise TaskError(f"a window runs over samples 0 … {problem.K - 1}, k0 < k1; got {k0} … {k1}", "window")
    fixed = np.ones(nlp.S, dtype=bool)
    fixed[k0 : k1 + 1] = False
    lbx, ubx = nlp.flat(nlp.lbx).copy(), nlp.flat(nlp.ubx).copy()
    Z0 = nlp.unflat(w0)
    Zl, Zu = nlp.unflat(lbx), nlp.unflat(ubx)
    Zl[:, fixed] = Z0[:, fixed]
    Zu[:, fixed] = Z0[:, fixed]
    lbg, ubg = nlp.lbg.copy(), nlp.ubg.copy()
    for b in nlp.cons:
        on_next = _depends_on_next(b.fn)  # (m,) rows that read the partner stage's variables
        for j in range(b.stages.size):
            if not fixed[b.stages[j]]:
                continue
            rows = b.rows[:, j] if fixed[b.partner[j]] else b.rows[~on_next, j]
            lbg[rows], ubg[rows] = -np.inf, np.inf
    return {"lbx": nlp.flat(Zl), "ubx": nlp.flat(Zu), "lbg": lbg, "ubg": ubg}


_NEXT: dict = {}


def _depends_on_next(fn) -> np.ndarray:
    """(m,) bool: which outputs of a block's function (z_k, z_next, p) read z_next."""
    key = id(fn)
    if key not in _NEXT:
        sp = fn.jac_sparsity(0, 1)
        dep = np.zeros(fn.size1_out(0), dtype=bool)
        dep[np.unique(np.asarray(sp.get_triplet()[0], dtype=int))] = True
        _NEXT[key] = (fn, dep)
    return _NEXT[key][1]
