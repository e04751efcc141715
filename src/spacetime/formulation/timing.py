"""Free timing: unknown durations, the step constant inside each segment between breaks."""

from __future__ import annotations

import casadi as ca
import numpy as np

from spacetime.nlp.stage_nlp import Block


def add_timing(problem, s) -> None:
    """Free timing: t_{k+1} = t_k + h_k and h_{k−1} of stage k + 1 = h_k of stage k, the step
    constant inside each segment; t_0 = 0, t_N within the duration's bounds, each step within
    the segment fractions of the nominal step."""
    task, nlp, K, h = problem.task, problem.nlp, problem.K, problem.tr.h
    z, zn = s.z, s.zn
    tm = task.timing
    it, ihm, ihp = problem.time_index, problem.time_index + 1, problem.time_index + 2
    none = ca.SX.sym("none", 0)
    breaks = {round(b / h) for b in tm.breaks}
    link = [zn[it] - z[it] - z[ihp], zn[ihm] - z[ihp]]
    same = [k for k in range(K - 1) if k + 1 not in breaks]
    at_break = [k for k in range(K - 1) if k + 1 in breaks]
    fn = ca.Function("timing", [z, zn, none], [ca.vertcat(*link, zn[ihp] - z[ihp])])
    nlp.add(Block("timing", fn, same, np.zeros((0, len(same))), 0.0, 0.0))
    if at_break:
        fb = ca.Function("timing_break", [z, zn, none], [ca.vertcat(*link)])
        nlp.add(Block("timing", fb, at_break, np.zeros((0, len(at_break))), 0.0, 0.0))
    f0 = ca.Function("timing_start", [z, zn, none], [z[ihm] - z[ihp]])
    nlp.add(Block("timing", f0, [0], np.zeros((0, 1)), 0.0, 0.0))
    nlp.lbx[it, 0] = nlp.ubx[it, 0] = 0.0
    nlp.lbx[it, K - 1], nlp.ubx[it, K - 1] = tm.lower, tm.upper
    nlp.lbx[ihm : ihp + 1, :K] = max(tm.min_fraction * h, tm.lower / task.steps / tm.max_fraction)
    nlp.ubx[ihm : ihp + 1, :K] = tm.max_fraction * h
