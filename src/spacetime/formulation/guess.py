"""Initial guesses: from the task's keyframes (and hints), or from a motion on another grid."""

from __future__ import annotations

import numpy as np

from spacetime.core.errors import TaskError
from spacetime.dynamics import (
    actuator_controls,
    forward_kinematics,
    ground_forces,
    inverse_dynamics,
    inverse_kinematics,
)
from spacetime.dynamics.manifold import Manifold
from spacetime.dynamics.tools import motion_controls
from spacetime.formulation.contacts import points_down
from spacetime.task.objectives import Track


def initial_guess(problem) -> np.ndarray:
    """Keyframes interpolated linearly in time (coordinates never prescribed stay at 0),
    velocities from the interpolation, forces that hold the character against gravity."""
    K = problem.K
    q = keyframe_poses(problem)
    qd0, qdN = _end_velocities(problem)
    Z = np.zeros((problem.nz, problem.S))
    Z[: problem.tr.chain_size] = problem.tr.chain_from_samples(q, qd0, qdN)
    if problem.time_index is not None:  # the nominal grid
        Z[problem.time_index, :K] = problem.tr.times
        Z[problem.time_index + 1 : problem.time_index + 3, :K] = problem.tr.h
    kin = problem.kinematics(Z)
    if _tracked(problem.task) is not None and problem.contact_points and _free_root(problem.character):
        # a clip: its accelerations are the motion's, and the ground forces that best carry them
        forces, qdd = _carrying_forces(problem, Z, kin), kin["qdd"]
    else:
        forces, qdd = _holding_forces(problem, Z), np.zeros_like(kin["qdd"])
    need = inverse_dynamics(problem.character, kin["q"], kin["qd"], qdd, forces=forces)
    act = np.array(problem.character.actuated)
    Z[problem.tau_slice, :K] = actuator_controls(problem.character, kin["q"], kin["qd"], need[:, act]).T
    problem.tr.complete(Z)
    return problem.nlp.flat(np.clip(Z, problem.nlp.lbx, problem.nlp.ubx))


def keyframe_poses(problem) -> np.ndarray:
    """(K, nq): the task's poses and hints interpolated in time, then its points (and hinted
    points) placed by inverse kinematics at their times and interpolated again."""
    task, ch = problem.task, problem.character
    t = problem.tr.times
    ref = _tracked(task)
    if ref is not None:  # a tracked clip: its fitted motion, where no pose says otherwise
        q = ref.q_at(t, ch.quaternion_slices())
        for c in task.poses:
            k = int(np.clip(round(c.time / problem.tr.dt), 0, problem.K - 1))
            for j, v in c.coords.items():
                q[k, j] = v
        return problem.manifold.aligned_np(q) if problem.manifold.quats else q
    rest = ch.rest if hasattr(ch, "rest") else np.zeros(problem.nq)
    keys = [[] for _ in range(problem.nq)]
    for c in task.poses:
        for j, v in c.coords.items():
            keys[j].append((c.time, v))
    for c in task.hint_poses:  # the user's rough keyframes, where no constraint says otherwise
        for j, v in c.coords.items():
            if not any(abs(tk - c.time) < 1e-12 for tk, _ in keys[j]):
                keys[j].append((c.time, v))
    q = _interpolate(problem, t, keys, rest)
    points = task.points + task.hint_points
    if not points:
        return q
    by_time: dict = {}
    for c in points:
        by_time.setdefault(c.time, []).append(c)
    for time_, cs in sorted(by_time.items()):
        k = int(np.clip(round(time_ / problem.tr.dt), 0, problem.K - 1))
        sol = _placed(problem, q[k], time_, cs)
        for j in range(problem.nq):
            if not any(abs(tk - time_) < 1e-12 for tk, _ in keys[j]):
                keys[j].append((time_, float(sol.q[j])))
    return _interpolate(problem, t, keys, rest)


def _placed(problem, qk: np.ndarray, time_: float, cs):
    """Inverse kinematics of the points asked for at one time, from the pose interpolated so far
    (the coordinates a pose or hint gives then held)."""
    task, ch = problem.task, problem.character
    targets, fixed = {}, {}
    for c in cs:
        cur = forward_kinematics(ch, qk)["point"][c.point]
        want = [cur[a] if c.position[a] is None else c.position[a] for a in range(3)]
        if c.above:  # only lifted when it is below
            want[2] = max(cur[2], c.position[2])
        targets[c.point] = want
    for pc in task.poses + task.hint_poses:
        if abs(pc.time - time_) < 1e-12:
            fixed.update({ch.coord_names[j]: v for j, v in pc.coords.items()})
    return inverse_kinematics(ch, targets, q0=qk, fixed=fixed)


def _tracked(task):
    """The Reference of the task's track term, or None."""
    return next((o.term.reference for o in task.objectives if isinstance(o.term, Track)), None)


def _free_root(ch) -> bool:
    return bool(getattr(ch, "joints", ())) and ch.joints[0].type == "free"


def _carrying_forces(problem, Z, kin) -> dict:
    """The ground forces (within the friction cones) that best carry a tracked clip's motion
    (``dynamics.ground_forces``), written into Z's force rows."""
    K = problem.K
    active, mu = points_down(problem)
    found, _ = ground_forces(problem.character, kin["q"], kin["qd"], kin["qdd"], active, friction=mu)
    forces = {}
    for i, name in enumerate(problem.contact_points):
        f = found.get(name, np.zeros((K, 3)))
        forces[name] = f
        Z[problem.lam_slice.start + 3 * i : problem.lam_slice.start + 3 * i + 3, :K] = f.T
    return forces


def _end_velocities(problem) -> tuple[np.ndarray, np.ndarray]:
    """The velocities the task prescribes at its first and last samples (0 elsewhere)."""
    qd_end = [np.zeros(problem.nv), np.zeros(problem.nv)]
    for c in problem.task.poses:
        k, u = problem.tr.where(c.time, c.field + ".at")
        if u:
            continue
        for j, v in c.velocity.items():
            if k == 0:
                qd_end[0][j] = v
            if k == problem.K - 1:
                qd_end[1][j] = v
    return qd_end[0], qd_end[1]


def _holding_forces(problem, Z) -> dict | None:
    """The character's weight shared by the points on the ground ({point: (K, 3) N}), written
    into Z's force rows; None without contacts."""
    if not problem.contact_points:
        return None
    ch, K = problem.character, problem.K
    share = np.zeros((len(problem.contact_points), K))
    n_down = problem.in_contact.sum(axis=0)
    weight = ch.total_mass * float(np.linalg.norm(ch.gravity))
    share[:, n_down > 0] = weight / n_down[n_down > 0]
    share *= problem.in_contact
    forces = {}
    for i, name in enumerate(problem.contact_points):
        f = np.zeros((K, 3))
        f[:, 2] = share[i]
        forces[name] = f
        Z[problem.lam_slice.start + 3 * i + 2, :K] = share[i]
    return forces


def guess_from_motion(problem, motion) -> np.ndarray:
    """Stage variables from a motion of the same task on any grid (a coarse solve to refine):
    every array resampled by sample index (so phases and free timing line up), the chain then
    rebuilt to hold exactly, forces clipped into their bounds."""
    ch, K = problem.character, problem.K
    if motion.q.shape[1] != problem.nq:
        raise TaskError(f"the guess has {motion.q.shape[1]} coordinates, the task's character {problem.nq}", "guess")
    Kc = motion.q.shape[0]
    s = np.linspace(0.0, Kc - 1.0, K)  # fine sample k sits at coarse index s_k
    idx = np.arange(Kc)

    def res(a):
        a = np.asarray(a, float).reshape(Kc, -1)
        return np.stack([np.interp(s, idx, a[:, j]) for j in range(a.shape[1])], axis=1)

    qd = res(motion.qd)
    # a quintic through the motion's positions, velocities and accelerations (index time: the
    # coarse velocity times the coarse step is its derivative per index); not linear, whose
    # second difference on the fine grid would be all spikes (the humanoid's 30 → 60-step refine
    # started 479 N·m off its dynamics that way), nor cubic, whose acceleration jumps at nodes
    step = np.gradient(np.asarray(motion.t, float))[:, None]
    per_index = np.asarray(motion.qd, float) * step
    q = problem.manifold.quintic_np(s, idx, motion.q, per_index, np.asarray(motion.qdd, float) * step**2)
    Z = np.zeros((problem.nz, problem.S))
    Z[: problem.tr.chain_size] = problem.tr.chain_from_samples(q, qd[0], qd[-1], central=True)
    if ch.nu:
        Z[problem.tau_slice, :K] = res(motion_controls(ch, motion.tau, motion.muscle_rest)).T
    if problem.contact_points:
        names = list(motion.contact_name)
        for i, n in enumerate(problem.contact_points):
            if n in names:
                rows = slice(problem.lam_slice.start + 3 * i, problem.lam_slice.start + 3 * i + 3)
                Z[rows, :K] = res(motion.contact_force[:, names.index(n)]).T
    if problem.time_index is not None:
        t = res(motion.t)[:, 0]
        steps = np.diff(t)
        Z[problem.time_index, :K] = t
        Z[problem.time_index + 1, :K] = np.insert(steps, 0, steps[0])
        Z[problem.time_index + 2, :K] = np.append(steps, steps[-1])
    for k in problem.tr.free_end_samples():
        Z[problem.controls, k] = 0.0
    problem.tr.complete(Z)
    return problem.nlp.flat(np.clip(Z, problem.nlp.lbx, problem.nlp.ubx))


def _interpolate(problem, t: np.ndarray, keys: list, rest: np.ndarray) -> np.ndarray:
    """Poses (K, nq) through each coordinate's keyframes (the rest pose where it has none);
    a quaternion is interpolated as a whole, through the times where all of it is given."""
    q = np.tile(np.asarray(rest, dtype=float), (t.size, 1))
    quats = problem.manifold.quats
    in_quat = {iq + k for iq, _ in quats for k in range(4)}
    for j, kj in enumerate(keys):
        if kj and j not in in_quat:
            kt, kv = zip(*sorted(set(kj)))
            q[:, j] = np.interp(t, kt, kv)
    for iq, _ in quats:
        times = sorted(set.intersection(*[{tk for tk, _ in keys[iq + k]} for k in range(4)]))
        if times:
            frames = [[dict(keys[iq + k])[tk] for k in range(4)] for tk in times]
            q[:, iq : iq + 4] = Manifold(4, 3, (), ((0, 0),)).interpolate_np(t, times, frames)
    return q
