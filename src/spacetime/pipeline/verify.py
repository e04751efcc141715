"""What ``spacetime check`` decides about a motion, as data: MuJoCo's inverse dynamics, the task's
own residuals re-evaluated on the motion's arrays, and MuJoCo's replay of every interval."""

from __future__ import annotations

from spacetime.formulation import Problem, constraint_residuals
from spacetime.results.check import coulomb_residuals, mujoco_residuals
from spacetime.results.replay import impact_holds, replay, replays

TOLERANCE = 1e-6  # the largest residual accepted (N, N·m, m, rad)


def check_motion(task, motion, tolerance: float = TOLERANCE) -> dict:
    """{"rows": [(name, largest residual, where)], "residuals_ok", "physics" (MuJoCo's
    residuals), "replay" (its result), "replays", "impacts_ok", "passed"}: passed when every
    residual is within ``tolerance`` and every interval and impact replays."""
    physics = mujoco_residuals(motion.model_xml, motion)
    rep = motion.summary.get("representation", task.solver_defaults.get("representation", "fd"))
    problem = Problem(task, rep)
    own = constraint_residuals(task, motion, rep, problem)
    where = f"sample {physics['at_sample']}, {physics['dof']}" if physics["dof"] else ""
    rows = [("dynamics (MuJoCo mj_inverse)", physics["max_dynamics_residual"], where)]
    rows.append(("dynamics (spacetime)", own["max_dynamics_residual"], ""))
    # a phase holds the samples the transcription gave it (nominal times: free timing moves them)
    phases = [(problem.tr.samples_in(p.start, p.end), p.points, p.friction, p.impact) for p in task.contacts]
    law = coulomb_residuals(motion, phases)
    where = f"sample {law['at_sample']}, {law['point']}'s {law['kind']}" if law["point"] else ""
    rows.append(("friction cone (Coulomb's law)", law["max_cone_excess"], where))
    rows.append(("ground pulls (f_n < 0)", law["max_pull"], ""))
    rows.append(("ground force off its phases", law["max_force_off_ground"], ""))
    for kind, v in sorted(own["constraint_violation_by_kind"].items()):
        rows.append((kind, v, ""))
    r = replay(motion.model_xml, motion)
    residuals_ok = all(v <= tolerance for _, v, _ in rows)
    impacts_ok = all(impact_holds(i, r["tolerance"]) for i in r.get("impacts", []))
    return {
        "rows": rows,
        "residuals_ok": residuals_ok,
        "physics": physics,
        "coulomb": law,
        "replay": r,
        "replays": replays(r),
        "impacts_ok": impacts_ok,
        "passed": residuals_ok and replays(r),
        "tolerance": tolerance,
    }
