"""What IPOPT, SQP and FATROP share: CasADi's ``nlpsol`` on the problem's NLP, its statistics
read back into a ``SolverResult``."""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager

import casadi as ca
import numpy as np

from spacetime.core import interrupt
from spacetime.core.errors import SolverError
from spacetime.solvers.base import SolverResult
from spacetime.solvers.progress import Progress


def outcome_of(status: str, success: bool) -> str:
    """The contract's word for a solver's return status (solved | infeasible | iteration_limit |
    diverged | not_converged)."""
    s = status.lower()
    if success:
        return "solved"
    if "infeasib" in s:
        return "infeasible"
    if "max" in s and "iter" in s:
        return "iteration_limit"
    if "diverg" in s:
        return "diverged"
    return "not_converged"


def first_error_line(text: str) -> str:
    lines = [ln for ln in text.splitlines() if ln.strip() and "Error in Function" not in ln]
    return lines[0].split(": ", 1)[-1] if lines else text


def run_nlpsol(
    problem,
    name: str,
    plugin: str,
    options: dict,
    w0,
    lam_g0,
    lam_x0,
    printer,
    callback: bool,
    outcome=outcome_of,
    status_key: str = "return_status",
) -> SolverResult:
    """Solve with CasADi's nlpsol ``plugin`` and ``options`` (the solver's own, the user's on
    top). ``callback``: attach the per-iteration callback (the live display and the log of
    solvers that keep none themselves). ``status_key``: the statistic that holds the return
    status as a word; ``outcome`` maps it to the contract's word."""
    cb = Progress(problem.nlp, printer) if callback else None
    t0 = time.perf_counter()
    S = make_nlpsol(problem, name, plugin, options, cb)
    return call_nlpsol(S, cb, problem, w0, lam_g0, lam_x0, outcome, status_key, time.perf_counter() - t0)


def make_nlpsol(problem, name: str, plugin: str, options: dict, cb=None) -> ca.Function:
    """CasADi's nlpsol ``plugin`` on the problem's NLP (``cb``: its iteration callback). The
    function depends on the NLP's structure only, not on its bounds: a task whose numbers moved
    (a dragged target) is solved again by the same function
    (``pipeline.resolve``)."""
    nlp = problem.nlp
    # no multipliers for parameters (there are none) and no clipping pass afterwards: each cost
    # a derivative of the whole mapped graph at setup (0.9 s of 1.4 s at N = 100 000)
    opts = {"print_time": False, "calc_lam_p": False, "bound_consistency": False, **options}
    if cb is not None:
        opts["iteration_callback"] = cb
    try:
        return ca.nlpsol("spacetime", plugin, {"x": nlp.w, "f": nlp.f, "g": nlp.g}, opts)
    except RuntimeError as e:
        raise SolverError(f"could not start {name}: {first_error_line(str(e))}") from e


def call_nlpsol(
    S,
    cb,
    problem,
    w0,
    lam_g0,
    lam_x0,
    outcome=outcome_of,
    status_key: str = "return_status",
    setup_seconds: float = 0.0,
) -> SolverResult:
    """Run the nlpsol function ``S`` from w0 (and multipliers) on the problem's bounds (``S`` may
    have been made on another problem of the same structure: ``pipeline.resolve``)."""
    nlp = problem.nlp
    t1 = time.perf_counter()
    args = {"x0": w0, "lbg": nlp.lbg, "ubg": nlp.ubg, "lbx": nlp.flat(nlp.lbx), "ubx": nlp.flat(nlp.ubx)}
    if lam_g0 is not None:
        args["lam_g0"] = lam_g0
    if lam_x0 is not None:
        args["lam_x0"] = lam_x0
    try:
        with _without_interrupt_warning():
            r = S(**args)
        st = S.stats()
    except (interrupt.Interrupted, RuntimeError):  # sqpmethod lets it escape (as CasADi's error); IPOPT returns
        if not interrupt.requested() or cb is None or cb.last is None:
            raise
        r, st = cb.last, {"return_status": "Interrupted", "iter_count": max(len(cb.rows) - 1, 0)}
    t2 = time.perf_counter()
    status = str(st.get(status_key, st.get("return_status", "unknown")))
    success = bool(st.get("success", False)) and status not in ("Solved_To_Acceptable_Level",)
    result = outcome(status, success)
    if interrupt.requested():  # CasADi caught the signal's exception and returned its last iterate
        result, success = "interrupted", False
    log = _log(st, cb)
    fn_keys = [k for k in st if k.startswith("t_wall_nlp_")]
    return SolverResult(
        w=np.asarray(r["x"]).ravel(),
        lam_g=np.asarray(r["lam_g"]).ravel(),
        lam_x=np.asarray(r["lam_x"]).ravel(),
        success=success and result == "solved",
        outcome=result,
        message=status,
        iterations=int(st.get("iter_count", max(len(log) - 1, 0))),
        log=log,
        setup_seconds=setup_seconds,
        solve_seconds=t2 - t1,
        function_seconds=float(sum(st[k] for k in fn_keys)) if fn_keys else None,
    )


class _Filter:
    """sys.stderr without CasADi's warning line about the interrupt it caught (the solve's own
    line says what happened); everything else passes as it is written."""

    def __init__(self, stream):
        self.stream, self.held = stream, ""

    def write(self, s: str) -> int:
        if self.held or s.startswith("CasADi - "):
            self.held += s
            if "\n" in self.held:
                line, _, rest = self.held.partition("\n")
                self.held = ""
                if "KeyboardInterruptException" not in line:
                    self.stream.write(line + "\n")
                if rest:
                    self.write(rest)
            return len(s)
        return self.stream.write(s)

    def flush(self) -> None:
        self.stream.flush()

    def __getattr__(self, name):
        return getattr(self.stream, name)


@contextmanager
def _without_interrupt_warning():
    before = sys.stderr
    sys.stderr = _Filter(before)
    try:
        yield
    finally:
        if sys.stderr.held:
            before.write(sys.stderr.held)
        sys.stderr = before


def _log(st: dict, cb) -> list[dict]:
    """Per iteration: objective, primal and dual infeasibility — the solver's own record, else
    the callback's rows."""
    its = st.get("iterations")
    if isinstance(its, dict) and "obj" in its:
        return [
            {
                "iteration": i,
                "objective": float(its["obj"][i]),
                "inf_pr": float(its["inf_pr"][i]) if "inf_pr" in its else None,
                "inf_du": float(its["inf_du"][i]) if "inf_du" in its else None,
            }
            for i in range(len(its["obj"]))
        ]
    if cb is not None:
        return [{k: r_[k] for k in ("iteration", "objective", "inf_pr")} | {"inf_du": None} for r_ in cb.rows]
    return []


def note_no_progress(name: str, printer) -> None:
    if printer is not None:
        print(f"({name} reports no per-iteration progress; the result follows when it is done)", file=sys.stderr)
