"""A solver's result as a Motion: the arrays the contract names, the status, the summary."""

from __future__ import annotations

import signal
import time

import numpy as np

from spacetime.core import interrupt
from spacetime.dynamics import actuator_controls, forward_kinematics, inverse_dynamics, root_residual
from spacetime.formulation.contacts import points_down
from spacetime.formulation.impacts import impact_phases
from spacetime.model import to_mjcf
from spacetime.model.tree import coordinate_names
from spacetime.results import Motion
from spacetime.solvers import least_violation
from spacetime.task.objectives import Track

TOLERANCE = 1e-6  # the contract's bound on every residual, unscaled


def make_motion(problem, res, solver: str, build_seconds: float) -> Motion:
    """The Motion of a solver's last iterate on the problem, with its status and summary."""
    Z = problem.stage_matrix(res.w)
    kin = problem.kinematics(Z)
    tau, muscle_rest, enforced = _actuation(problem, kin)
    resid = problem.residuals(res.w)
    contacts = _contacts(problem, Z)
    ch = problem.character
    qd_before = np.array(kin["qd"], dtype=float, copy=True)
    for k in problem.tr.impacts:  # the left limit, the state the step before ends on
        qd_before[k] = np.asarray(problem.tr.before(Z[:, k - 1])[1], float).ravel()
    summary = _summary(problem, res, solver, build_seconds, resid, kin)
    if problem.tr.impacts:
        summary["impacts"] = _impacts(problem, kin, contacts, qd_before)
    return Motion(
        t=kin["t"],
        q=kin["q"],
        qd=kin["qd"],
        qd_before=qd_before,
        qdd=kin["qdd"],
        tau=tau,
        dynamics_enforced=enforced,
        muscle_rest=muscle_rest,
        muscle_name=np.array(ch.muscle_dofs, dtype=str),
        **contacts,
        coord_names=np.array(ch.coord_names),
        dof_names=np.array(ch.dof_names),
        summary=summary,
        model_xml=to_mjcf(ch),
        task=problem.task,
        solution={"w": res.w, "lam_g": res.lam_g, "lam_x": res.lam_x},
    )


def _actuation(problem, kin):
    """tau (K, nv), the muscles' rest angles (K, n_muscles) and where the dynamics hold (K,): at
    ends without dynamics, the force of the one-sided values (and the rest angle that gives it)."""
    ch, K = problem.character, problem.K
    act = np.array(ch.actuated)
    tau = np.zeros((K, ch.nv))
    tau[:, act] = kin["tau"]
    muscle_cols = [k for k, m in enumerate(ch.muscles) if m is not None]
    muscle_rest = kin["u"][:, muscle_cols]
    enforced = np.zeros(K, dtype=bool)
    enforced[problem.dynamics_samples] = True
    if not enforced.all():
        sel = ~enforced
        need = inverse_dynamics(ch, kin["q"][sel], kin["qd"][sel], kin["qdd"][sel])
        tau[sel] = np.where(act, need, 0.0)
        muscle_rest[sel] = actuator_controls(ch, kin["q"][sel], kin["qd"][sel], tau[sel][:, act])[:, muscle_cols]
    return tau, muscle_rest, enforced


def _contacts(problem, Z) -> dict:
    """The contact points' names, bodies, world positions and forces (K, C, 3)."""
    ch, K = problem.character, problem.K
    C = len(problem.contact_points)
    out = {
        "contact_name": np.array(problem.contact_points, dtype=str),
        "contact_body": np.array([ch.bodies[ch.point(n)[0]].name for n in problem.contact_points], dtype=str),
        "contact_point": np.zeros((K, C, 3)),
        "contact_force": np.zeros((K, C, 3)),
        "contact_active": np.zeros((K, C), dtype=bool),
        "contact_impulse": np.zeros((K, C, 3)),
    }
    if C:
        pts = np.asarray(problem.pts_fn.map(K)(Z[:, :K], problem.sample_params))  # (3, C·K)
        out["contact_point"] = pts.reshape(3, C, K, order="F").transpose(2, 1, 0)
        out["contact_force"] = Z[problem.lam_slice, :K].T.reshape(K, C, 3)
        out["contact_active"] = np.asarray(problem.in_contact, dtype=bool).T.copy()
        if problem.impulse_slice is not None:
            out["contact_impulse"] = Z[problem.impulse_slice, :K].T.reshape(K, C, 3)
    return out


def _impacts(problem, kin, contacts, qd_before) -> list[dict]:
    """Each impact as the summary lists it: when, which points, their impulses (N·s) and the
    largest velocity jump (m/s or rad/s, by coordinate)."""
    out = []
    for k, phases in impact_phases(problem).items():
        points = [n for ph in phases for n in ph.points]
        jump = np.abs(kin["qd"][k] - qd_before[k])
        j = int(np.argmax(jump))
        imp = {n: contacts["contact_impulse"][k, problem.contact_points.index(n)].tolist() for n in points}
        out.append(
            {
                "time": float(kin["t"][k]),
                "sample": int(k),
                "points": points,
                "impulse": imp,
                "total_impulse": np.sum(list(imp.values()), axis=0).tolist(),
                "largest_velocity_jump": float(jump[j]),
                "dof": problem.character.dof_names[j],
            }
        )
    return out


def _summary(problem, res, solver: str, build_seconds: float, resid: dict, kin: dict) -> dict:
    task, ch = problem.task, problem.character
    ok = res.success and resid["max_dynamics_residual"] <= TOLERANCE and resid["max_constraint_violation"] <= TOLERANCE
    status = "solved" if ok else (res.outcome if res.outcome != "solved" else "not_converged")
    summary = {
        "status": status,
        "solver": solver,
        "solver_status": res.message,
        "representation": problem.representation,
        "forces_between_samples": problem.tr.forces_between,
        "iterations": res.iterations,
        "objective": resid["objective"],
        "objective_terms": resid["objective_terms"],
        "max_dynamics_residual": resid["max_dynamics_residual"],
        "max_constraint_violation": resid["max_constraint_violation"],
        "constraint_violation_by_kind": resid["constraint_violation_by_kind"],
        "build_seconds": build_seconds,
        "solve_seconds": res.solve_seconds,
        # where the solve time went: NLP function evaluations vs the solver's own work (linear
        # algebra); None when the solver keeps no timers
        "function_seconds": res.function_seconds,
        "steps": task.steps,
        "duration": float(kin["t"][-1]),
        "nq": ch.nq,
        "nv": ch.nv,
        "character": ch.name,
        "task": task.name,
        "variables": problem.nlp.nw,
        "constraints": problem.nlp.ng,
        "log": res.log,
    }
    tracked = [o.term.reference for o in task.objectives if isinstance(o.term, Track)]
    if tracked:
        summary["tracking"] = tracking_report(problem, tracked[0], kin)
    if not res.log:
        summary["log_note"] = f"{solver} reports no per-iteration values through CasADi"
    if status != "solved":
        summary["reason"] = _reason(status, res, resid)
    return summary


def _reason(status: str, res, resid) -> str:
    worst = max(resid["constraint_violation_by_kind"].items(), key=lambda kv: kv[1], default=("none", 0.0))
    where = resid.get("worst_constraint")
    at = ""
    if where is not None and where["violation"] > TOLERANCE and worst[0] != "variable_bounds":
        at = f", largest at the {where['name']} constraint near t = {where['time']:.4g} s"
    detail = (
        f"largest dynamics residual {resid['max_dynamics_residual']:.2e}, "
        f"largest constraint violation {worst[1]:.2e} ({worst[0]}{at})"
    )
    if "Not_Enough_Degrees_Of_Freedom" in str(res.message):
        return (
            f"the task prescribes more than a motion has freedom for ({res.message}): more independent equality "
            "constraints than unknowns — a constraint given twice in another form (a pose and a point at the same "
            f"time, a pose at a sample a contact also fixes), or more steps needed; {detail}"
        )
    if status == "infeasible":
        return f"the solver found no motion that meets every constraint ({res.message}); {detail}"
    if status == "iteration_limit":
        return f"stopped at the iteration limit after {res.iterations} iterations ({res.message}); {detail}"
    if status == "diverged":
        return f"the iterates diverged ({res.message}); {detail}"
    if res.success:
        return f"the solver reported success but the residuals exceed {TOLERANCE:g}: {detail}"
    return f"the solver stopped without converging ({res.message}); {detail}"


def mark_interrupted(motion: Motion, signum: int, between: bool = False) -> Motion:
    """The motion of a solve stopped by a signal: status "interrupted", the signal's name, and
    the reason. ``between``: the signal came after this stage's solver had finished (while the
    next stage was being prepared), so the motion is that stage's result as it stood."""
    s = motion.summary
    was = s["status"]
    s["status"] = "interrupted"
    s["signal"] = signal.Signals(signum).name
    where = f"{s['solver']} on {s['representation']}, {s['steps']} steps"
    if between:
        s["reason"] = (
            f"interrupted ({interrupt.name(signum)}) between two stages of the solve: this is the last "
            f"finished stage's motion ({where}, which ended {was})"
        )
    else:
        s["reason"] = (
            f"interrupted ({interrupt.name(signum)}) after {s['iterations']} iterations ({where}): the motion is "
            "the solver's last iterate, not a solution"
        )
    return motion


def timed_out(motion: Motion, seconds: float | None) -> Motion:
    """A motion stopped by the time limit (SIGALRM): status "timeout", the reason saying so."""
    s = motion.summary
    if s["status"] != "interrupted" or s.get("signal") != "SIGALRM":
        return motion
    s["status"] = "timeout"
    limit = f"the time limit ({seconds:g} s)" if seconds else "the time limit"
    s["reason"] = s["reason"].replace("interrupted (the time limit)", f"stopped at {limit}")
    return motion


def needs_diagnosis(motion: Motion) -> bool:
    """A failed solve that ends with violated constraints: worth asking whether any motion meets them."""
    s = motion.summary
    return motion.status in ("iteration_limit", "not_converged", "diverged") and (
        s["max_constraint_violation"] > TOLERANCE or s["max_dynamics_residual"] > TOLERANCE
    )


def diagnose(problem, res, motion: Motion) -> None:
    """A failed solve that ends infeasible: is there any motion that meets the constraints?"""
    t = time.perf_counter()
    # never much longer than the solve itself took
    found = least_violation(problem, res.w, max_seconds=max(5.0, res.solve_seconds))
    motion.summary["diagnosis_seconds"] = time.perf_counter() - t
    if found is None:
        return
    total, per_row = found
    if total > 10 * TOLERANCE:  # no motion comes within the contract's tolerance
        kinds = np.empty(problem.nlp.ng, dtype=object)
        stage = np.zeros(problem.nlp.ng, dtype=np.int64)
        for b in problem.nlp.cons:
            kinds[b.rows] = b.name
            stage[b.rows] = b.stages[None, :]
        worst = int(np.argmax(per_row))
        t_worst = problem.tr.times[min(stage[worst], problem.K - 1)]
        motion.summary["status"] = "infeasible"
        motion.summary["least_violation"] = total
        motion.summary["reason"] = (
            f"no motion meets every constraint: the closest any motion comes leaves a violation of "
            f"{total:.4g}, largest at the {kinds[worst]} constraint near t = {t_worst:.4g} s; "
            f"the solver itself stopped with {res.message}. Relax a bound or a limit."
        )


def _angle_errors(ch, q: np.ndarray, q_hat: np.ndarray) -> np.ndarray:
    """(K, joints) each joint's angle from the clip's (rad): a hinge's difference, a ball's (and
    the root's orientation's) rotation angle; slides and the root's position left out."""
    cols, iq = [], 0
    for j in ch.joints:
        n = len(coordinate_names(j))
        if j.type == "hinge":
            cols.append(np.abs(q[:, iq] - q_hat[:, iq]))
        elif j.type in ("ball", "free"):
            a = iq + (3 if j.type == "free" else 0)
            d = np.abs(np.sum(q[:, a : a + 4] * q_hat[:, a : a + 4], axis=1))
            cols.append(2 * np.arccos(np.clip(d / np.linalg.norm(q[:, a : a + 4], axis=1), -1.0, 1.0)))
        iq += n
    return np.stack(cols, axis=1) if cols else np.zeros((q.shape[0], 0))


def tracking_report(problem, ref, kin) -> dict:
    """How far a tracked motion is from its clip (RMS joint angle and marker error), and the root
    force each needs beyond what the ground gives: the raw clip's (measured when it was fitted)
    and the motion's (the same measure on its own q, q̇, q̈: zero where it is physical)."""
    ch, t = problem.character, kin["t"]
    ang = _angle_errors(ch, kin["q"], ref.q_at(t, ch.quaternion_slices()))
    fk = forward_kinematics(ch, kin["q"])
    where = []
    for b, off in zip(ref.bodies, ref.offsets):
        where.append(fk["body_position"][b] + np.einsum("kij,j->ki", fk["body_rotation"][b], off))
    dist = np.linalg.norm(np.stack(where, axis=1) - ref.targets_at(t), axis=-1)  # (K, M)
    k, m = np.unravel_index(int(np.argmax(dist)), dist.shape)
    out = {
        "rms_angle_error": float(np.sqrt(np.mean(ang**2))),
        "max_angle_error": float(ang.max()) if ang.size else 0.0,
        "rms_marker_error": float(np.sqrt(np.mean(dist**2))),
        "max_marker_error": float(dist[k, m]),
        "max_marker_error_at": {"marker": ref.markers[m], "time": float(t[k])},
        "fit": {k2: v for k2, v in ref.info.items() if k2 != "clip_root_force"},
        "clip_root_force": ref.info.get("clip_root_force"),
    }
    if ch.joints and ch.joints[0].type == "free":
        active, mu = points_down(problem)
        out["root_force"] = root_residual(ch, t, kin["q"], active, friction=mu, qd=kin["qd"], qdd=kin["qdd"])
    return out
