"""The replay check: is a motion physically valid *between* its samples?

Each interval [t_k, t_{k+1}] is integrated on its own by MuJoCo — not by our equations — from the
motion's state (q_k, q̇_k), with the motion's generalized forces and contact forces applied as the
representations define them between the samples (``summary["forces_between_samples"]``):
"linear" — finite differences' forces are sample values joined linearly, the B-spline's are linear
B-splines — or "quadratic" — Hermite–Simpson's are the parabola through each step's knot, midpoint
and knot (samples 2j, 2j + 1, 2j + 2), as its Simpson rule integrates them —, MuJoCo's own
contacts, joint limits and other constraints off. Where it lands is compared with the motion's
q_{k+1}.

A plastic impact at sample k (``contact_impulse`` non-zero there) splits the motion: the interval
before it ends on the state just before (``qd_before``; the points that arrive there push only
after it, so their force at k counts as zero before it), the one after starts from the state after
(``qd``). The impact itself is checked with MuJoCo's mass matrix and point Jacobians:
M (q̇_k − q̇⁻) = Σ Jᵀ Λ relative to |M (q̇_k − q̇⁻)|, and the struck points' speed after it relative
to before.

The defect of an interval is measured in the coordinates' own units (m or rad; a quaternion's
in rad, as MuJoCo's ``mj_differentiatePos`` gives it) and relative to the interval's own
displacement, floored at 1 mm / 1 mrad (an interval that hardly moves is judged in absolute terms).
"""

from __future__ import annotations

import numpy as np

from spacetime.core.machine import cores
from spacetime.results.check import contact_jacobian, contact_sites, mujoco_model, own_forces_only

TOLERANCE = 0.01  # relative to the interval's displacement
FLOOR = 1e-3  # m or rad: displacements below it count as this much
SUBSTEPS = 20  # RK4 steps an interval (luxo-jump: its worst defect within 1e-4 of 160 steps', in 0.1 s)
# ... at most: a substep need not be shorter than 20 of luxo-jump's 10 ms intervals' (on P1's
# 100 000 steps of 10 µs, 20 substeps each took 6.4 s of MuJoCo's rollouts; 2 take a tenth)
SUBSTEP_LONGEST = 5e-4


def substeps_for(h: float, most: int = SUBSTEPS) -> int:
    """RK4 substeps for an interval of h s: enough that none is longer than SUBSTEP_LONGEST, at
    least 2, at most ``most``."""
    return int(max(2, min(most, int(np.ceil(h / SUBSTEP_LONGEST - 1e-9)))))


def replay(model_xml: str, motion, substeps: int = SUBSTEPS) -> dict:
    """The worst interval of the motion replayed by MuJoCo: {"max_relative_defect", "max_defect"
    (m or rad), "interval", "time" (s, its start), "dof" (its worst coordinate), "velocity_defect"
    (m/s or rad/s, the same interval's), "per_dof" (the worst defect of each velocity coordinate),
    "intervals", "substeps", "tolerance"}."""
    mujoco, m = _model(model_xml, motion)
    d = mujoco.MjData(m)
    sites = contact_sites(mujoco, m, motion)
    t = np.asarray(motion.t, float)
    worst = {"max_relative_defect": 0.0, "max_defect": 0.0, "interval": None, "time": None, "dof": None}
    worst["velocity_defect"] = 0.0
    per_dof = np.zeros(m.nv)
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda text: None)  # a blow-up is reported as an infinite defect
    try:
        if sites:
            rows = [_interval(mujoco, m, d, motion, sites, k, substeps) for k in range(t.size - 1)]
            defects = np.array([r[0] for r in rows]).reshape(-1, m.nv)
            moved = np.array([r[1] for r in rows]).reshape(-1, m.nv)
            v_defects = np.array([r[2] for r in rows])
        else:
            defects, moved, v_defects = _rollouts(mujoco, m, motion, substeps)
        if defects.size:
            per_dof = np.max(np.abs(defects), axis=0)
            with np.errstate(invalid="ignore"):
                rel = np.max(np.abs(defects), axis=1) / np.maximum(np.max(np.abs(moved), axis=1), FLOOR)
            rel = np.where(np.isnan(rel), np.inf, rel)
            k = int(np.argmax(rel))  # the first of the worst, as the loop found it
            if rel[k] > 0.0:
                j = int(np.argmax(np.abs(defects[k])))
                worst.update(max_relative_defect=float(rel[k]), max_defect=float(abs(defects[k, j])), interval=k)
                worst.update(time=float(t[k]), dof=str(motion.dof_names[j]), velocity_defect=float(v_defects[k]))
    finally:
        mujoco.set_mju_user_warning(previous)
    worst["per_dof"] = {str(n): float(v) for n, v in zip(motion.dof_names, per_dof)}
    longest = float(np.max(np.diff(t))) if t.size > 1 else 0.0
    worst.update(intervals=int(t.size - 1), substeps=substeps_for(longest, substeps), tolerance=TOLERANCE)
    struck = impact_samples(motion)
    if struck.size:
        worst["impacts"] = [_impact(mujoco, m, d, motion, sites, k) for k in struck]
    return worst


def replays(r: dict) -> bool:
    """Whether a replay (``replay``'s dict) holds: its worst interval, and every impact, within the
    tolerance."""
    return r["max_relative_defect"] <= r["tolerance"] and all(
        impact_holds(i, r["tolerance"]) for i in r.get("impacts", [])
    )


def impact_holds(impact: dict, tolerance: float) -> bool:
    """Whether one impact of a replay (``replay``'s ``impacts``) holds: MuJoCo's impact map and the
    struck points' stop, both within the tolerance."""
    return impact["relative_residual"] <= tolerance and impact["relative_speed_after"] <= tolerance


def impact_samples(motion) -> np.ndarray:
    """The samples of plastic impacts: where some point's impulse is non-zero."""
    imp = np.asarray(motion.contact_impulse, float)
    return np.flatnonzero(np.any(imp != 0.0, axis=(1, 2))) if imp.size else np.zeros(0, dtype=int)


def _struck(motion, k: int) -> np.ndarray:
    """(C,) the points that arrive on the ground at sample k."""
    active = np.asarray(motion.contact_active, bool)
    return active[k] & ~active[k - 1] if k > 0 else active[k]


def _impact(mujoco, m, d, motion, sites, k: int) -> dict:
    """MuJoCo's impact map at sample k: {"time", "sample", "residual" (N·s or N·m·s, the largest
    of M Δq̇ − Σ Jᵀ Λ), "relative_residual" (to the largest of M Δq̇), "speed_before" and
    "speed_after" (m/s, the struck points' largest), "relative_speed_after"}."""
    d.qpos[:] = motion.q[k]
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    dv = np.asarray(motion.qd[k], float) - np.asarray(motion.qd_before[k], float)
    Mdv = M @ dv
    r = Mdv.copy()
    jac = np.zeros((3, m.nv))
    before, after = 0.0, 0.0
    struck = _struck(motion, k)
    for c, sid in enumerate(sites):
        contact_jacobian(mujoco, m, d, jac, sid, motion.contact_point[k, c])
        r -= jac.T @ np.asarray(motion.contact_impulse[k, c], float)
        if struck[c]:
            before = max(before, float(np.linalg.norm(jac @ motion.qd_before[k])))
            after = max(after, float(np.linalg.norm(jac @ motion.qd[k])))
    res = float(np.max(np.abs(r)))
    return {
        "time": float(motion.t[k]),
        "sample": int(k),
        "residual": res,
        "relative_residual": res / max(float(np.max(np.abs(Mdv))), 1e-12),
        "speed_before": before,
        "speed_after": after,
        "relative_speed_after": after / max(before, FLOOR),
    }


def _model(model_xml: str, motion):
    mujoco, m = mujoco_model(model_xml, motion)
    own_forces_only(mujoco, m)  # no contacts, limits, friction or actuators of MuJoCo's
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    return mujoco, m


def _interval(mujoco, m, d, motion, sites, k: int, substeps: int):
    """(defect (nv,), displacement (nv,), velocity defect) of interval k; infinite where the motion
    holds non-finite values or MuJoCo's integration blew up."""
    arrays = (motion.q[k : k + 2], motion.qd[k : k + 2], motion.tau[k : k + 2], motion.contact_force[k : k + 2])
    if not all(np.all(np.isfinite(a)) for a in arrays):
        inf = np.full(m.nv, np.inf)
        return inf, np.zeros(m.nv), float("inf")
    bad = [int(getattr(mujoco.mjtWarning, w)) for w in ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")]
    before = sum(d.warning[w].number for w in bad)
    q_end, v_end = _integrate(mujoco, m, d, motion, sites, k, substeps)
    q0, q1 = np.asarray(motion.q[k], float), np.asarray(motion.q[k + 1], float)
    moved = np.zeros(m.nv)
    mujoco.mj_differentiatePos(m, moved, 1.0, q0, q1)
    if sum(d.warning[w].number for w in bad) > before:
        return np.full(m.nv, np.inf), moved, float("inf")
    defect = np.zeros(m.nv)
    mujoco.mj_differentiatePos(m, defect, 1.0, q1, q_end)
    return defect, moved, float(np.max(np.abs(v_end - np.asarray(motion.qd_before[k + 1], float))))


def _rollouts(mujoco, m, motion, substeps: int):
    """(defects (K − 1, nv), displacements, velocity defects (K − 1,)) of every interval at once,
    for a motion without contact forces: its generalized forces do not depend on the state, so the
    intervals are independent open-loop rollouts, run by MuJoCo's ``rollout`` (C, threaded) —
    grouped by step length, each with its own timestep. The same integration as ``_interval``
    (measured on P1 at 100 000 steps: 47 s in the interval loop)."""
    from mujoco import rollout

    t = np.asarray(motion.t, float)
    K1 = t.size - 1
    q, qd = np.asarray(motion.q, float), np.asarray(motion.qd, float)
    tau = np.asarray(motion.tau, float)
    qd_before = np.asarray(motion.qd_before, float)
    nq, nv = m.nq, m.nv
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    nstate = mujoco.mj_stateSize(m, spec)
    q_end, v_end = np.full((K1, nq), np.nan), np.full((K1, nv), np.nan)
    h = np.diff(t)
    finite = np.all(np.isfinite(q[:-1]), axis=1) & np.all(np.isfinite(q[1:]), axis=1)
    finite &= (
        np.all(np.isfinite(qd[:-1]), axis=1)
        & np.all(np.isfinite(tau[:-1]), axis=1)
        & np.all(np.isfinite(tau[1:]), axis=1)
    )
    keys = np.round(h / max(float(np.abs(h).max()), 1e-300), 12)
    for key in np.unique(keys[finite]):
        ks = np.flatnonzero((keys == key) & finite)
        hk = float(h[ks[0]])
        n_sub = substeps_for(hk, substeps)
        state0 = np.zeros((ks.size, nstate))
        state0[:, 0] = 1.0  # a start time MuJoCo's reset (on a blow-up) would not keep
        state0[:, 1 : 1 + nq] = q[ks]
        state0[:, 1 + nq : 1 + nq + nv] = qd[ks]
        samples = _force_samples(motion, ks)
        ts = t[samples]
        control = np.empty((ks.size, n_sub, nv))
        for j in range(n_sub):  # the forces at each substep's midpoint, as _integrate runs them
            w = _lagrange_many(ts, t[ks] + (j + 0.5) / n_sub * hk)  # (n, 2 or 3)
            control[:, j] = np.einsum("ns,nsv->nv", w, tau[samples])
        m.opt.timestep = hk / n_sub
        datas = [mujoco.MjData(m) for _ in range(cores())]
        out, _ = rollout.rollout(m, datas, state0, control, control_spec=int(mujoco.mjtState.mjSTATE_QFRC_APPLIED))
        q_end[ks] = out[:, -1, 1 : 1 + nq]
        v_end[ks] = out[:, -1, 1 + nq : 1 + nq + nv]
        # a blow-up makes MuJoCo reset the data (time back to 0) and warn: infinitely off
        blown = ~np.isclose(out[:, -1, 0], 1.0 + hk, rtol=0.0, atol=1e-9 * max(1.0, hk))
        q_end[ks[blown]] = np.nan
    done = np.all(np.isfinite(q_end), axis=1) & np.all(np.isfinite(v_end), axis=1)
    defects, moved = np.full((K1, nv), np.inf), np.zeros((K1, nv))
    if nq == nv and not np.isin(m.jnt_type, [0, 1]).any():  # hinges and slides: differences are plain
        moved = q[1:] - q[:-1]
        defects[done] = (q_end - q[1:])[done]
    else:
        for k in range(K1):
            mujoco.mj_differentiatePos(m, moved[k], 1.0, q[k], q[k + 1])
            if done[k]:
                mujoco.mj_differentiatePos(m, defects[k], 1.0, q[k + 1], q_end[k])
    v_def = np.where(np.isfinite(defects).all(axis=1), np.max(np.abs(v_end - qd_before[1:]), axis=1), np.inf)
    return defects, moved, v_def


def forces_between(motion) -> str:
    """How the motion's forces run between its samples: "linear" or "quadratic" (per step of
    two intervals); motions written before this was recorded are linear."""
    return str(motion.summary.get("forces_between_samples", "linear"))


def _force_samples(motion, k):
    """The samples whose forces define them in interval k: its ends (linear) or its step's knot,
    midpoint and knot (quadratic); for an array of intervals, one row each."""
    k = np.asarray(k)
    if forces_between(motion) == "quadratic":
        return (2 * (k // 2))[..., None] + np.arange(3)
    return k[..., None] + np.arange(2)


def _lagrange_many(ts: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Lagrange weights of many polynomials: the one through sample times ts[i] (n, p) evaluated
    at t[i] (n,), weights (n, p)."""
    w = np.ones_like(ts)
    for i in range(ts.shape[1]):
        for j in range(ts.shape[1]):
            if j != i:
                w[:, i] *= (t - ts[:, j]) / (ts[:, i] - ts[:, j])
    return w


def _lagrange(ts: np.ndarray, t: float) -> np.ndarray:
    """Weights of the polynomial through the samples at times ts, evaluated at t."""
    return _lagrange_many(np.asarray(ts, float)[None, :], np.array([t]))[0]


def _point_offsets(mujoco, m, d, motion, sites, k: int) -> np.ndarray:
    """(C, 3) world offsets of the contact points from their sites at sample k (zero for points
    fixed in their bodies, (0, 0, −r) for a sphere rolling on its lowest point), which the
    interval keeps."""
    if not sites:
        return np.zeros((0, 3))
    d.qpos[:] = motion.q[k]
    mujoco.mj_kinematics(m, d)
    return np.array([np.asarray(motion.contact_point[k, c], float) - d.site_xpos[sid] for c, sid in enumerate(sites)])


def _integrate(mujoco, m, d, motion, sites, k: int, substeps: int):
    """(q, q̇) at t_{k+1} from the motion's state at t_k, its forces run across the interval as its
    representation defines them (``_force_samples``)."""
    t = np.asarray(motion.t, float)
    h = float(t[k + 1] - t[k])
    substeps = substeps_for(h, substeps)
    m.opt.timestep = h / substeps
    d.qpos[:] = motion.q[k]
    d.qvel[:] = motion.qd[k]
    d.time = 0.0
    samples = _force_samples(motion, k)
    tau = np.asarray(motion.tau[samples], float)
    force = np.asarray(motion.contact_force[samples], float).copy()
    last = samples[-1]
    if last > k and np.any(np.asarray(motion.contact_impulse[last]) != 0.0):
        # the interval ends on an impact: the struck points push only after it
        force[-1, _struck(motion, last)] = 0.0
    jac = np.zeros((3, m.nv))
    offset = _point_offsets(mujoco, m, d, motion, sites, k)
    for j in range(substeps):
        # the substep's midpoint: the forces, smooth in the interval, integrated to second order
        w = _lagrange(t[samples], t[k] + (j + 0.5) / substeps * h)
        qfrc = w @ tau
        if sites:
            f = np.tensordot(w, force, axes=1)
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            for c, sid in enumerate(sites):
                # where the force acts: the site, or below it by a rolling sphere's radius
                contact_jacobian(mujoco, m, d, jac, sid, d.site_xpos[sid] + offset[c])
                qfrc = qfrc + jac.T @ f[c]
        d.qfrc_applied[:] = qfrc
        mujoco.mj_step(m, d)
    return d.qpos.copy(), d.qvel.copy()
