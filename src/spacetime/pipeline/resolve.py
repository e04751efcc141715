"""Solving a task again after a small change, fast: the editor's re-solve (``spacetime.edit``).

A ``Resolver`` keeps IPOPT's nlpsol function of the last task it solved. A task whose NLP has
the same structure — the same stage functions, stages and parameters; only bounds moved (a
dragged target; a weight is no bound and rebuilds) — is solved by that function again with the
new bounds: no nlpsol is made again, and the stage derivatives come from the kernels' cache. The start is the
motion on screen (its decision vector), so a small change takes few iterations.

A *time window* [k0, k1] of samples re-solves only there (``WindowNLP``): an NLP of the whole
task's blocks on the window's stages and one fixed stage at each end, held at the motion's
values — so the chain's links across the window's ends hold the positions and velocities there,
and every equation of the whole task holds on the merged motion (its residuals are computed on
the whole problem, not on the window's). The window's blocks are the whole problem's functions,
so their derivatives come from the kernels' cache (``nlp.kernels``) and its build is cheap; its
iterations evaluate the window's stages only (the humanoid: a third of the motion, a third of
the cost).
"""

from __future__ import annotations

import dataclasses
import hashlib
import time

import numpy as np

from spacetime.core import interrupt
from spacetime.core.errors import TaskError
from spacetime.formulation import Problem
from spacetime.nlp.stage_nlp import Block, StageNLP
from spacetime.pipeline.result import make_motion, mark_interrupted
from spacetime.pipeline.solve import WARM_NEWTON, attempt_record, record_warm_newton, warm_newton, warm_start
from spacetime.results import Motion
from spacetime.solvers import active_set, get_solver
from spacetime.solvers.ipopt import outcome
from spacetime.solvers.nlpsol import call_nlpsol, make_nlpsol
from spacetime.solvers.progress import Progress


def structure_key(problem: Problem) -> str:
    """A digest of what the NLP's functions depend on (not its bounds): equal keys, the same
    nlpsol function solves both. Each kernel group's functions are digested once, by the
    derivation (``nlp.kernels``)."""
    nlp = problem.nlp
    h = hashlib.sha256()
    h.update(f"{problem.representation}|{nlp.nz}|{nlp.S}|{nlp.nw}|{nlp.ng}".encode())
    for g in nlp.groups:
        h.update(g.key.encode())
        for a in (g.stages, g.partner, g.params, g.rows):
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


# IPOPT's options on top of its own for a re-solve: no point is "acceptable" short of the
# tolerance. From a nearby optimum a line search can fail at a point that meets IPOPT's looser
# acceptable criteria, and IPOPT stops there (luxo-jump, the landing back 2 cm: 24 iterations,
# residuals 6e-7: not solved); without them it restores and goes on (33 iterations, solved;
# measured over five landings in a row, all solved)
RESOLVE_OPTIONS = {"ipopt.acceptable_tol": 1e-10, "ipopt.acceptable_constr_viol_tol": 1e-10}
# IPOPT's first attempt where the active-set method is not tried (its blocks too large: the
# humanoid): every trial step taken whole (no line search) and the adaptive barrier, at most
# QUICK_ITERATIONS, then IPOPT as configured from the same start. Measured on 16 drags of the
# humanoid's wrists, head and a toe in its three phases' windows: fewer iterations on 14 (18–40
# against the line search's 24–209 and two of its 500-iteration failures), 40 against 38 on one
# and 89 against 32 on one; one answer (the head 6 cm up in flight) an optimum twice as costly
# where the line search found none. On luxo-jump's whole motion it was worse (a 5 cm landing:
# 488 iterations against 58), but there the active-set method answers first
QUICK_OPTIONS = {"ipopt.accept_every_trial_step": "yes", **get_solver("ipopt").adaptive_barrier_options()}
QUICK_ITERATIONS = 40
# solved motions kept to start from: an edit taken back (undo, a drag back to where it was) starts
# from the motion that solved it before, not from the one on screen
MEMORY = 16


def _bounds(problem: Problem) -> np.ndarray:
    """What a re-solve of one structure changes: the NLP's bounds (a dragged target, a moved
    keyframe)."""
    nlp = problem.nlp
    return np.concatenate([nlp.lbg, nlp.ubg, nlp.flat(nlp.lbx), nlp.flat(nlp.ubx)])


def _apart(a: np.ndarray, b: np.ndarray) -> float:
    """How far two problems' bounds are apart: the largest change of a finite bound (inf where a
    bound is finite in one and not in the other)."""
    fa, fb = np.isfinite(a), np.isfinite(b)
    if np.any(fa != fb):
        return np.inf
    return float(np.abs(a[fa] - b[fa]).max(initial=0.0))


class Resolver:
    """Re-solves tasks of one structure warm, reusing the nlpsol function (see the module).
    ``warm_newton`` (default on): Newton's steps taken whole first — the active-set method where
    its blocks are small, else IPOPT without its line search (QUICK_OPTIONS) —, then IPOPT as
    configured where they do not solve it; off: IPOPT as configured alone."""

    def __init__(
        self,
        max_iterations: int = 500,
        tolerance: float = 1e-9,
        solver_options: dict | None = None,
        warm_newton: bool = True,
    ):
        self.max_iterations, self.tolerance = max_iterations, tolerance
        self.warm_newton = warm_newton
        self.solver_options = {**RESOLVE_OPTIONS, **(solver_options or {})}
        self._cache: dict = {}  # ((structure key, window stages), quick) → (nlpsol function, callback)
        self._solved: list = []  # (structure key, bounds, motion) of solved motions, the newest last
        self.reused = 0  # solves that reused the function, and those that made one
        self.built = 0

    def solve(self, task, guess: Motion, window: tuple[int, int] | None = None, progress=None) -> Motion:
        """Solve ``task`` from ``guess`` (a motion of the same task on its grid: the same steps
        and representation), optionally only on samples ``window`` = (k0, k1). ``progress``: a
        callable receiving each iteration's row. A stop asked for (``core.interrupt.request``)
        ends it at the next iteration, status "interrupted"."""
        representation = guess.summary.get("representation", "fd")
        t0 = time.perf_counter()
        problem = Problem(task, representation)
        built = time.perf_counter() - t0
        key, bounds, chosen = structure_key(problem), None, None
        if window is None:  # (a window holds the motion on screen outside it: no other start)
            bounds = _bounds(problem)
            guess, chosen = self._nearest(key, bounds, guess, representation)
        w0, lam_g, lam_x = _start(problem, guess)
        part = None if window is None else WindowNLP(problem, w0, window)
        nlp_of = problem if part is None else part
        start = (w0, lam_g, lam_x) if part is None else part.start(lam_g, lam_x)
        res, newton, quick, reused = None, None, None, None
        solver, setup = WARM_NEWTON, built
        small = active_set.fits(nlp_of.nlp)
        if self.warm_newton and small and start[1] is not None and start[2] is not None:
            # the active-set Newton method keeps the start's active set (pipeline.solve.warm_newton)
            res, newton = warm_newton(nlp_of, *start, self.tolerance, progress)
        fn_key = (key, None if part is None else (part.a, part.b))
        if res is None and self.warm_newton and not small:
            # blocks too large for the active-set method (the humanoid): IPOPT taking whole steps
            # first (QUICK_OPTIONS), as configured where that does not solve it
            res, reused = self._ipopt(fn_key, True, nlp_of, start, progress, t0)
            solver, setup, quick = "ipopt", res.setup_seconds, attempt_record(res)
            if not (res.success or res.outcome == "interrupted" or interrupt.requested()):
                res = None
        if res is None:
            res, again = self._ipopt(fn_key, False, nlp_of, start, progress, t0)
            if quick is None:
                reused, setup, solver = again, res.setup_seconds, "ipopt"
            else:  # the attempt before it counts in the solve
                res = dataclasses.replace(
                    res,
                    iterations=res.iterations + quick["iterations"],
                    solve_seconds=res.solve_seconds + quick["seconds"],
                )
        if part is not None:
            res = part.merge(res)
        motion = make_motion(problem, res, solver, build_seconds=setup)
        record_warm_newton(motion, newton)
        motion.summary["resolve"] = {
            "reused_function": reused,
            "window": None if window is None else [int(window[0]), int(window[1])],
            "window_seconds": None if window is None else [float(motion.t[window[0]]), float(motion.t[window[1]])],
            "variables": int(nlp_of.nlp.nw),
            "start": chosen,
        }
        if quick is not None:
            motion.summary["resolve"]["quick_ipopt"] = quick
        if interrupt.requested():
            return mark_interrupted(motion, interrupt.requested())
        if window is None and motion.status == "solved":
            self._remember(key, bounds, motion)
        return motion

    def _ipopt(self, fn_key, quick: bool, nlp_of, start, progress, t0):
        """IPOPT from ``start``, by the nlpsol function kept for the structure (made once; ``quick``:
        with QUICK_OPTIONS, at most QUICK_ITERATIONS): (its result — its setup_seconds from ``t0`` to
        its start —, whether the function was reused)."""
        key = (fn_key, quick)
        reused = key in self._cache
        if not reused:
            options = {**QUICK_OPTIONS, **self.solver_options} if quick else self.solver_options
            iterations = min(self.max_iterations, QUICK_ITERATIONS) if quick else self.max_iterations
            opts = get_solver("ipopt").options(nlp_of, iterations, self.tolerance, options)
            cb = Progress(nlp_of.nlp, None)
            # the newest structure's functions only
            self._cache = {k: v for k, v in self._cache.items() if k[0] == fn_key}
            self._cache[key] = (make_nlpsol(nlp_of, "ipopt", "ipopt", opts, cb), cb)
            self.built += 1
        else:
            self.reused += 1
        S, cb = self._cache[key]
        cb.printer, cb.rows, cb.last, cb.t0 = progress, [], None, time.perf_counter()
        cb.lbg, cb.ubg = nlp_of.nlp.lbg, nlp_of.nlp.ubg
        return call_nlpsol(S, cb, nlp_of, *start, outcome, setup_seconds=time.perf_counter() - t0), reused

    def _remember(self, key: str, bounds: np.ndarray, motion: Motion) -> None:
        self._solved = [e for e in self._solved if e[2] is not motion][-(MEMORY - 1) :] + [(key, bounds, motion)]

    def _nearest(self, key: str, bounds: np.ndarray, guess: Motion, representation: str):
        """The start: the motion on screen, or a motion solved before whose problem's bounds are
        nearer to this one's (an edit taken back); and what was chosen, for the summary."""
        mine = next((e for e in self._solved if e[2] is guess), None)
        if mine is None and guess.task is not None and guess.status in ("solved", "unresolved"):
            try:  # the motion on screen came from elsewhere (the first solve): its bounds once
                own = Problem(guess.task, representation)
                mine = (structure_key(own), _bounds(own), guess)
                self._remember(*mine)
            except Exception:  # its task cannot be built on this grid: it is only the start
                mine = None
        here = _apart(mine[1], bounds) if mine is not None and mine[0] == key else np.inf
        best = min(
            ((d, m) for k, b, m in self._solved if k == key and m is not guess and (d := _apart(b, bounds)) < here),
            key=lambda e: e[0],
            default=None,
        )
        if best is None:
            return guess, "the motion shown"
        apart, motion = best
        return motion, f"a motion solved before (its bounds {apart:.3g} from this edit's, the shown one's {here:.3g})"


def _start(problem: Problem, guess: Motion):
    """(w0, λ_g0, λ_x0): the guess's own decision vector and multipliers when they fit this
    problem (``pipeline.solve.warm_start``), else its arrays turned into a start."""
    try:
        return warm_start(problem, guess)
    except TaskError:
        return problem.guess_from_motion(guess), None, None


class WindowNLP:
    """The whole problem's blocks on samples k0 … k1 (their stages free) and one stage on each
    side fixed at w0: ``nlp`` to solve, ``start`` its start from the whole problem's, ``merge``
    its result back into the whole problem's decision vector and multipliers."""

    def __init__(self, problem: Problem, w0: np.ndarray, window: tuple[int, int]):
        full = problem.nlp
        K, S = problem.K, full.S
        k0, k1 = int(window[0]), int(window[1])
        if not 0 <= k0 < k1 <= K - 1:
            raise TaskError(f"a window runs over samples 0 … {K - 1}, k0 < k1; got {k0} … {k1}", "window")
        lo, hi = k0, (k1 if k1 < K - 1 else S - 1)  # the last sample takes the terminal stage with it
        a, b = (lo - 1 if lo > 0 else lo), (hi + 1 if hi < S - 1 else hi)
        self.full, self.w0, self.a, self.b = full, np.asarray(w0, float), a, b
        fixed = np.ones(b - a + 1, dtype=bool)
        fixed[lo - a : hi - a + 1] = False
        sub = StageNLP(full.nz, b - a + 1, terminal=full.nterm if b == S - 1 else full.nz)
        Z0 = full.unflat(w0)
        self.pairs = []  # (the whole problem's block, its columns taken, the window's block)
        for blk in full.blocks:
            st, pa = blk.stages, blk.partner
            inside = (st >= a) & (st <= b) & (pa >= a) & (pa <= b)
            free_st = (st >= lo) & (st <= hi)
            free_pa = (pa >= lo) & (pa <= hi)
            if np.any((free_st | free_pa) & ~inside):
                raise TaskError(
                    f"{blk.name} ties the window's samples to others outside it; re-solve the whole motion", "window"
                )
            sel = np.flatnonzero(inside & (free_st | free_pa))  # instances on fixed stages alone are constants
            if sel.size == 0:
                continue
            lower = upper = None
            if not blk.objective:
                lower, upper = blk.lower[:, sel].copy(), blk.upper[:, sel].copy()
                held = ~free_st[sel]  # its stage fixed, its partner free: only rows that read the partner
                if held.any():
                    constant = ~_reads_next(blk.fn)
                    for j in np.flatnonzero(held):
                        lower[constant, j], upper[constant, j] = -np.inf, np.inf
            nb = Block(
                blk.name,
                blk.fn,
                st[sel] - a,
                blk.params[:, sel],
                lower,
                upper,
                objective=blk.objective,
                partner=pa[sel] - a,
                chain=blk.chain,
            )
            sub.add(nb)
            self.pairs.append((blk, sel, nb))
        sub.lbx[:, :] = full.lbx[:, a : b + 1]
        sub.ubx[:, :] = full.ubx[:, a : b + 1]
        sub.lbx[:, fixed] = Z0[:, a : b + 1][:, fixed]
        sub.ubx[:, fixed] = Z0[:, a : b + 1][:, fixed]
        sub.build()
        self.nlp = sub

    def start(self, lam_g, lam_x):
        """(w, λ_g, λ_x) of the window from the whole problem's."""
        sub, full = self.nlp, self.full
        w = sub.flat(full.unflat(self.w0)[:, self.a : self.b + 1])
        lg = None
        if lam_g is not None:
            lg = np.zeros(sub.ng)
            for blk, sel, nb in self.pairs:
                if not blk.objective:
                    lg[nb.rows.ravel()] = lam_g[blk.rows[:, sel].ravel()]
        lx = None if lam_x is None else sub.flat(full.unflat(lam_x)[:, self.a : self.b + 1])
        return w, lg, lx

    def merge(self, res):
        """The window's SolverResult as the whole problem's (the motion outside unchanged)."""
        sub, full = self.nlp, self.full
        Z = full.unflat(self.w0)
        Z[:, self.a : self.b + 1] = sub.unflat(res.w)
        lam_g = np.zeros(full.ng)
        for blk, sel, nb in self.pairs:
            if not blk.objective:
                lam_g[blk.rows[:, sel].ravel()] = res.lam_g[nb.rows.ravel()]
        LX = np.zeros((full.nz, full.S))
        LX[:, self.a : self.b + 1] = sub.unflat(res.lam_x)
        return dataclasses.replace(res, w=full.flat(Z), lam_g=lam_g, lam_x=full.flat(LX))


def _reads_next(fn) -> np.ndarray:
    """(m,) bool: which outputs of a block's function (z_k, z_next, p) read z_next."""
    dep = np.zeros(fn.size1_out(0), dtype=bool)
    dep[np.unique(np.asarray(fn.jac_sparsity(0, 1).get_triplet()[0], dtype=int))] = True
    return dep
