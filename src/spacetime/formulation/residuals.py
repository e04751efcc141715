"""A motion's residuals on its problem: the task's own constraints re-evaluated, unscaled."""

from __future__ import annotations

import numpy as np

from spacetime.core.errors import TaskError
from spacetime.dynamics.tools import motion_controls


def residuals(problem, w) -> dict:
    """Unscaled residuals: dynamics (N or N·m), every other constraint and bound."""
    nlp = problem.nlp
    f, g, terms = nlp.numeric.fg(w)
    viol = np.maximum(nlp.lbg - g, 0) + np.maximum(g - nlp.ubg, 0)
    viol[~np.isfinite(g)] = np.inf  # a NaN row is violated without bound, never "0"
    by_kind = {}
    worst = (0.0, None, None)  # (violation, constraint, time) of the worst row but the dynamics
    for b in nlp.cons:
        v = viol[b.rows.ravel()]
        key = b.name.split("@")[0]
        largest = float(v.max()) if v.size else 0.0
        by_kind[key] = max(by_kind.get(key, 0.0), largest)
        if key != "dynamics" and largest > worst[0]:
            _, c = np.unravel_index(int(np.argmax(viol[b.rows])), b.rows.shape)
            k = int(b.stages[c])
            worst = (largest, b.name, float(problem.tr.times[min(k, len(problem.tr.times) - 1)]))
    wv = np.asarray(w, float)
    xv = np.maximum(nlp.flat(nlp.lbx) - wv, 0) + np.maximum(wv - nlp.flat(nlp.ubx), 0)
    xv[~np.isfinite(wv)] = np.inf
    by_kind["variable_bounds"] = float(xv.max()) if xv.size else 0.0
    dyn = by_kind.pop("dynamics", 0.0)
    return {
        "objective": f,
        "objective_terms": terms,
        "max_dynamics_residual": dyn,
        "max_constraint_violation": max(by_kind.values()) if by_kind else 0.0,
        "constraint_violation_by_kind": by_kind,
        # where the largest violation (other than the dynamics and the variables' bounds) is
        "worst_constraint": {"name": worst[1], "time": worst[2], "violation": worst[0]} if worst[1] else None,
    }


def stages_of_motion(problem, motion) -> np.ndarray:
    """The stage matrix (nz, S) of a motion's arrays in the problem's representation (the
    inverse of reading q, q̇, q̈ off the stage variables), so its residuals can be evaluated."""
    K, nq = problem.K, problem.nq
    if motion.q.shape != (K, nq):
        raise TaskError(
            f"the motion has {motion.q.shape[0]} samples of {motion.q.shape[1]} coordinates, the task {K} of {nq}",
            "motion",
        )
    t = np.asarray(motion.t, float)
    Z = np.zeros((problem.nz, problem.S))
    Z[: problem.tr.chain_size] = problem.tr.chain_of_samples(motion.q, motion.qd, motion.qdd, t)
    Z[problem.tau_slice, :K] = motion_controls(problem.character, motion.tau, motion.muscle_rest).T
    if problem.contact_points:
        order = [list(motion.contact_name).index(n) for n in problem.contact_points]
        Z[problem.lam_slice, :K] = np.asarray(motion.contact_force, float)[:, order, :].reshape(K, -1).T
        if problem.impulse_slice is not None:
            Z[problem.impulse_slice, :K] = np.asarray(motion.contact_impulse, float)[:, order, :].reshape(K, -1).T
    for k in problem.tr.free_end_samples():  # nor are the forces reported there
        Z[problem.tau_slice, k] = 0.0
    problem.tr.complete(Z)
    for k in problem.tr.impacts:  # the state just before each impact (after ``complete``)
        problem.tr.set_before(Z, k, np.asarray(motion.qd_before[k], float))
    if problem.time_index is not None:  # (t_k, h_{k−1}, h_k), the last sample's step its segment's
        hp = np.append(np.diff(t), t[-1] - t[-2])
        Z[problem.time_index, :K] = t
        Z[problem.time_index + 1, :K] = np.insert(hp[:-1], 0, hp[0])
        Z[problem.time_index + 2, :K] = hp
    return Z
