"""The physics check against an independent engine: MuJoCo's inverse dynamics of the motion."""

from __future__ import annotations

import numpy as np

from spacetime.core.errors import ModelError


def mujoco_model(model_xml: str, motion):
    """(the mujoco module, MjModel of model.xml), checked to have the motion's coordinates."""
    try:
        import mujoco
    except ImportError:  # pragma: no cover - mujoco is a dependency
        raise ModelError("the physics check needs the mujoco package: pip install mujoco") from None
    try:
        model = mujoco.MjModel.from_xml_string(model_xml)
    except ValueError as e:
        why = " ".join(str(e).split())
        raise ModelError(f"model.xml does not load in MuJoCo ({why}); solve the scene again to rewrite it") from None
    if model.nq != motion.q.shape[1] or model.nv != motion.qd.shape[1]:
        raise ModelError(
            f"model.xml has nq = {model.nq}, nv = {model.nv} but motion.npz has {motion.q.shape[1]} "
            f"and {motion.qd.shape[1]} columns"
        )
    return mujoco, model


def own_forces_only(mujoco, model) -> None:
    """The motion's own forces only: MuJoCo's contacts, joint limits and dry friction would add
    forces of their own, and a file's actuators (a servo pushes at ctrl = 0) would add theirs to
    the motion's generalized forces; the inverse dynamics are the continuous ones."""
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_INVDISCRETE)


def contact_sites(mujoco, model, motion) -> list[int]:
    """The site id of each of the motion's contact points (its name in model.xml)."""
    out = []
    for name in motion.contact_name:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, str(name))
        if sid < 0:
            raise ModelError(f"model.xml has no site {str(name)!r} for the contact point of that name")
        out.append(sid)
    return out


def contact_jacobian(mujoco, model, data, jac, site: int, point) -> None:
    """Into jac (3, nv): the velocity Jacobian of the material point of the site's body at the
    world position ``point`` — the site itself for a point fixed in its body, the bottom of the
    sphere for a rolling one (motion.npz's contact_point is where the force acts)."""
    mujoco.mj_jac(model, data, jac, None, np.asarray(point, float), int(model.site_bodyid[site]))


def mujoco_residuals(model_xml: str, motion) -> dict:
    """Largest |MuJoCo's inverse dynamics − (τ + Σ Jᵀ f_contact)| (N or N·m) over the samples where
    the dynamics were enforced, and where it occurs. Needs the ``mujoco`` package."""
    mujoco, model = mujoco_model(model_xml, motion)
    own_forces_only(mujoco, model)
    data = mujoco.MjData(model)
    sites = contact_sites(mujoco, model, motion)
    jac = np.zeros((3, model.nv))
    worst, where, per_dof = 0.0, None, np.zeros(model.nv)
    samples = np.flatnonzero(motion.dynamics_enforced)
    for k in samples:
        data.qpos[:] = motion.q[k]
        data.qvel[:] = motion.qd[k]
        data.qacc[:] = motion.qdd[k]
        mujoco.mj_inverse(model, data)
        ground = np.zeros(model.nv)
        if sites:  # what the ground forces supply: Σ Jᵀ f at the contact points
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            for c, sid in enumerate(sites):
                contact_jacobian(mujoco, model, data, jac, sid, motion.contact_point[k, c])
                ground += jac.T @ motion.contact_force[k, c]
        r = np.abs(data.qfrc_inverse - motion.tau[k] - ground)
        per_dof = np.maximum(per_dof, r)
        if r.max() > worst:
            worst, where = float(r.max()), (int(k), str(motion.dof_names[int(np.argmax(r))]))
    return {
        "max_dynamics_residual": worst,
        "at_sample": where[0] if where else None,
        "dof": where[1] if where else None,
        "samples_checked": int(samples.size),
        "per_dof": {str(n): float(v) for n, v in zip(motion.dof_names, per_dof)},
    }


def coulomb_residuals(motion, phases) -> dict:
    """Coulomb's law on the motion's ground forces, as the law reads and not as any solver's rows
    write it: in each phase, each of its points' forces is unilateral and inside the circular
    cone, f_n ≥ 0 and |f_t| ≤ μ f_n (the ground's normal is the world's z), and so is an impact's
    impulse at the phase's first sample; outside its phases a point gets no force at all.
    ``phases`` is a sequence of (samples, points, μ, impact), samples being the indices of the
    motion's samples the phase holds. They are the transcription's (a phase is written on the
    nominal grid: under free timing its samples' real times differ from the phase's start and end).
    Returns the largest excess |f_t| − μ f_n (N, or N·s for an impulse) and where it occurs, the
    largest pull −f_n, the largest force on a point off the ground's phases, and the largest
    |f_t| / (μ f_n) over the samples that carry a force."""
    f = np.asarray(motion.contact_force, float)
    imp = np.asarray(motion.contact_impulse, float)
    names = [str(n) for n in motion.contact_name]
    floor = 1e-6 * max(1.0, float(np.max(f[..., 2], initial=0.0)))  # a normal force that carries friction
    held = np.zeros(f.shape[:2], dtype=bool)
    worst, where, pull, ratio = 0.0, None, 0.0, 0.0
    for samples, points, mu, impact in phases:
        ks = np.array([k for k in samples if 0 <= k < f.shape[0]], dtype=int)
        for name in points:
            if name not in names or not ks.size:
                continue
            c = names.index(name)
            held[ks, c] = True
            checks = [(f[ks, c], ks, "force")]
            if impact:
                checks.append((imp[ks[:1], c], ks[:1], "impulse"))
            for v, at, what in checks:
                tangential, normal = np.linalg.norm(v[:, :2], axis=1), v[:, 2]
                excess = tangential - mu * normal
                pull = max(pull, float(np.max(-normal, initial=0.0)))
                i = int(np.argmax(excess))
                if excess[i] > worst:
                    worst, where = float(excess[i]), (int(at[i]), name, what)
                loaded = normal > floor
                if mu > 0 and loaded.any():
                    ratio = max(ratio, float(np.max(tangential[loaded] / (mu * normal[loaded]))))
    off = np.linalg.norm(f, axis=2)[~held]
    return {
        "max_cone_excess": worst,
        "at_sample": where[0] if where else None,
        "point": where[1] if where else None,
        "kind": where[2] if where else None,
        "max_pull": pull,
        "max_force_off_ground": float(np.max(off, initial=0.0)),
        "max_cone_ratio": ratio,
    }
