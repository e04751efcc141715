"""A clip fitted to a character: its markers placed in the character's world, and q(t) by inverse
kinematics frame by frame.

1. **Map** (``skeletons.marker_map``): which clip joint each marker of the character follows.
2. **Scale** by limb lengths: the clip is scaled uniformly so that its legs (hip to knee to ankle,
   the median over the frames, both sides) are the character's.
3. **Place**: turned about the vertical so that at the first frame its left hip is to the left
   (+y) of its right hip (the character faces +x), moved so that its pelvis starts above the
   origin, and lifted so that its lowest ankle over the clip is as high above the floor as the
   character's ankle stands above its sole. The markers beyond each ankle (the ball, the toe)
   are put in the foot's frame where the clip has them when the foot is flat
   (``_calibrated_feet``): feet differ most between skeletons.
   Where the clip's root joint is the pelvis marker, the pelvis follows the root's own rotation
   too (``_root_rotations``), and the pelvis marker is put where the clip has its root from its
   hips in that frame (``_calibrated_pelvis``): the markers alone leave the pelvis's pitch free
   when the clip's root is level with its hips (a CMU-style clip's is; the humanoid's pelvis
   origin is 7 cm above), and the fit lay the pelvis down (measured: pitched −84° on
   test_mocapbank.bvh, the lumbar and the hips bent 77–88° the other way).
4. **Fit**: each frame's q minimizes Σ w_m |p_m(q) − target_m|² (plus, with the root's
   rotation, ROOT_ROTATION |R_pelvis(q) − R_target|²) within the joints' ranges, plus a
   small pull toward the previous frame's q (which starts it there, keeps quaternions on one side
   and picks the nearer of two equal fits), by IPOPT on the exact derivatives.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from spacetime.dynamics import forward_kinematics
from spacetime.dynamics.manifold import manifold_of
from spacetime.dynamics.tree import forward_kinematics_sx
from spacetime.mocap.bvh import Clip, ClipError
from spacetime.mocap.skeletons import HUMANOID_WEIGHTS, marker_map
from spacetime.model.tree import coordinate_names

PULL = 1e-4  # weight of |q − q_previous|² against the markers' m²: a tie-breaker, not a filter
# weight of the pelvis's rotation, |R − R_target|² (Frobenius: about 2 θ² for a small angle θ),
# against the markers' m²: 0.1 rad off costs as much as a marker 6 cm off
ROOT_ROTATION = 0.2


@dataclass(frozen=True, eq=False)
class Fit:
    """A clip fitted to a character. ``times`` (F,) s from the window's first frame; ``q`` (F, nq)
    the character's coordinates; ``targets`` (F, M, 3) the markers' places (m, the character's
    world) and ``errors`` (F, M) how far the fitted character's markers are from them; ``scale``
    the clip's lengths' factor (character m per clip m) and ``turn`` its turn about z (rad)."""

    clip: Clip
    convention: str
    map: dict
    markers: tuple[str, ...]
    weights: np.ndarray
    scale: float
    turn: float
    times: np.ndarray
    q: np.ndarray
    targets: np.ndarray
    errors: np.ndarray
    seconds: float
    info: dict = field(default_factory=dict)

    @property
    def rms_error(self) -> float:
        """The markers' RMS distance from their targets over the clip (m)."""
        return float(np.sqrt(np.mean(self.errors**2)))


def marker_frames(character, names) -> list[tuple[int, np.ndarray]]:
    """(body index, offset in the body frame) of each marker: a body's origin, or a site."""
    out = []
    bodies = [b.name for b in character.bodies]
    for n in names:
        if n in bodies:
            out.append((bodies.index(n), np.zeros(3)))
            continue
        try:
            out.append(character.point(n))
        except Exception:
            raise ClipError(
                f"the character {character.name!r} has no body or site {n!r} (markers are named as the "
                "humanoid's); map the clip onto this character's own bodies (map.BODY = \"ClipJoint\"); its bodies: "
                + ", ".join(bodies),
                f"map.{n}",
            ) from None
    return out


@lru_cache(maxsize=16)
def _solver(character, frames: tuple, rotated: int = -1) -> tuple:
    """IPOPT on one frame's fit: parameters (targets (3M), weights (M), q_prev, the rotated
    body's target rotation (9, column by column) and its weight); ``rotated`` the body whose
    rotation is followed (−1: none, the last two parameters unused)."""
    fr = [(b, np.asarray(off)) for b, off in frames]
    M = len(fr)
    q = ca.SX.sym("q", character.nq)
    tgt = ca.SX.sym("targets", 3 * M)
    w = ca.SX.sym("w", M)
    q_prev = ca.SX.sym("q_prev", character.nq)
    R_t = ca.SX.sym("R_target", 9)
    w_R = ca.SX.sym("w_R")
    states, _ = forward_kinematics_sx(character, q)
    pts = [states[b].p + states[b].R @ ca.DM(off) for b, off in fr]
    f = sum(w[m] * ca.sumsqr(pts[m] - tgt[3 * m : 3 * m + 3]) for m in range(M)) + PULL * ca.sumsqr(q - q_prev)
    if rotated >= 0:
        f += w_R * ca.sumsqr(ca.reshape(states[rotated].R, 9, 1) - R_t)
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10, "ipopt.max_iter": 200}
    solver = ca.nlpsol("mocap_ik", "ipopt", {"x": q, "p": ca.vertcat(tgt, w, q_prev, R_t, w_R), "f": f}, opts)
    where = ca.Function("markers", [q], [ca.horzcat(*pts).T])
    return solver, where


def _limits(character) -> tuple[np.ndarray, np.ndarray]:
    lbx, ubx = np.full(character.nq, -np.inf), np.full(character.nq, np.inf)
    iq = 0
    for j in character.joints:
        if j.limits is not None and j.type in ("hinge", "slide"):
            lbx[iq], ubx[iq] = j.limits
        iq += len(coordinate_names(j))
    return lbx, ubx


def _rest_place(fk, bodies, frame) -> np.ndarray:
    """World place of a marker given as (body, offset) in the character's rest pose (fk: its
    forward kinematics there)."""
    b, off = frame
    return fk["body_position"][bodies[b]] + fk["body_rotation"][bodies[b]] @ np.asarray(off)


def _leg_length(P: dict) -> float:
    """Hip to knee to ankle, both sides' mean, the median over frames (m)."""
    out = []
    for s in ("left", "right"):
        a, b, c = P[f"thigh_{s}"], P[f"shank_{s}"], P[f"foot_{s}"]
        out.append(np.linalg.norm(b - a, axis=-1) + np.linalg.norm(c - b, axis=-1))
    return float(np.median(np.mean(out, axis=0)))


def _heights_above_sole(character, names) -> float:
    """How high the lowest of the named markers stands above the lowest point of its foot in the
    rest pose (m)."""
    fk = forward_kinematics(character, character.rest)
    out = []
    for b, off in marker_frames(character, names):
        body = character.bodies[b]
        here = fk["body_position"][body.name] + fk["body_rotation"][body.name] @ off
        low = min((fk["point"][n][2] for n, _ in body.points), default=here[2])
        out.append(here[2] - low)
    return float(min(out))


def _calibrated_feet(character, markers, frames, T) -> list:
    """The markers on each foot beyond its ankle (the ball, the toe) moved in the foot's frame to
    where the clip has them from its ankle when both are lowest (the foot flat on the floor): skeletons differ most in their feet (a clip's ankle joint 10 cm above its floor, the
    humanoid's 7 cm), and a toe marker taken as it is would pitch the feet."""
    frames = list(frames)
    bodies = [b.name for b in character.bodies]
    fk = forward_kinematics(character, character.rest)
    for side in ("left", "right"):
        ankle = f"foot_{side}"
        if ankle not in markers or f"foot_{side}" not in bodies:
            continue
        bi = bodies.index(ankle)
        R = fk["body_rotation"][ankle]
        for n in (f"ball_{side}", f"toe_{side}"):
            if n not in markers:
                continue
            i, a = markers.index(n), markers.index(ankle)
            k = int(np.argmin(T[:, i, 2] + T[:, a, 2]))  # both low: the foot flat on the floor
            v = T[k, i] - T[k, a]
            frames[i] = (bi, R.T @ np.array([np.hypot(v[0], v[1]), 0.0, v[2]]))
    return frames


def _root_rotations(character, fk, clip: Clip, m: dict, markers, frames, Rz) -> tuple[int, np.ndarray] | None:
    """(the pelvis's body, (F, 3, 3) its target rotations): the clip's root rotation, turned as
    the clip is, from the character's rest pelvis, the rest poses' headings matched by the hips
    (the clip's left hip from its right in its rest pose onto the character's); None where the
    pelvis marker is not the clip's root or the clip has no rotations. ``fk``: the character's
    forward kinematics in its rest pose."""
    if clip.root_rotation is None or clip.rest is None or m.get("pelvis") != clip.names[0]:
        return None
    if not all(n in markers for n in ("thigh_left", "thigh_right")):
        return None
    b = frames[markers.index("pelvis")][0]
    if b != 0:  # the pelvis marker is on the root body (a free joint's): its rotation is the root's
        return None
    bodies = [x.name for x in character.bodies]
    theirs = clip.rest[clip.index(m["thigh_left"])] - clip.rest[clip.index(m["thigh_right"])]
    ours = _rest_place(fk, bodies, frames[markers.index("thigh_left")]) - _rest_place(
        fk, bodies, frames[markers.index("thigh_right")]
    )
    a = np.arctan2(theirs[1], theirs[0]) - np.arctan2(ours[1], ours[0])
    Y = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    R0 = fk["body_rotation"][bodies[b]]
    return b, np.einsum("ij,fjk,kl->fil", Rz, clip.root_rotation, Y @ R0)


def _calibrated_pelvis(character, fk, markers, frames, T, R) -> list:
    """The pelvis marker put where the clip has its root from its hips' midpoint, in the pelvis's
    frame (R: its target rotations), the median over the frames: skeletons put the root at
    different heights above the hips, and a root marker the hips' markers cannot meet with the
    rotation followed would pull the pelvis off both. A clip of the character's own skeleton
    keeps it where it is."""
    frames = list(frames)
    bodies = [b.name for b in character.bodies]
    i, l, r = (markers.index(n) for n in ("pelvis", "thigh_left", "thigh_right"))
    b = frames[i][0]
    P0, R0 = fk["body_position"][bodies[b]], fk["body_rotation"][bodies[b]]
    hips = (_rest_place(fk, bodies, frames[l]) + _rest_place(fk, bodies, frames[r])) / 2
    mid = R0.T @ (hips - P0)  # the hips' midpoint in the pelvis's frame
    v = np.einsum("fji,fj->fi", R, T[:, i] - (T[:, l] + T[:, r]) / 2)  # the clip's root from its hips, in it
    frames[i] = (b, mid + np.median(v, axis=0))
    return frames


def fit_clip(character, clip: Clip, convention: str = "auto", map: dict | None = None, weights=None) -> Fit:
    """Fit ``clip`` to ``character`` (the built-in humanoid, or any character whose bodies a
    user's map names): see the module's steps. ``weights`` {marker: weight} replace the default
    ones (2 on the pelvis and the ankles, 0.5 on the toes and the head's top, 1 elsewhere), and
    ``root_rotation`` the pelvis rotation's (ROOT_ROTATION; 0 fits the markers alone)."""
    t0 = time.perf_counter()
    conv, m = marker_map(clip, convention, map)
    markers = tuple(m)
    frames = marker_frames(character, markers)
    w = {**HUMANOID_WEIGHTS, **(weights or {})}
    wv = np.array([float(w.get(n, 1.0)) for n in markers])
    P = {n: clip.position(m[n]) for n in markers}  # (F, 3) m, z up
    fk = forward_kinematics(character, character.rest)
    bodies = [b.name for b in character.bodies]
    ours = {n: _rest_place(fk, bodies, frame) for n, frame in zip(markers, frames)}
    scale = _leg_length({k: ours[k][None] for k in ours}) / _leg_length(P)
    if not (0.05 < scale < 20.0) or not np.isfinite(scale):
        raise ClipError(f"{clip.source}: the clip's legs are {1 / scale:g} times the character's; check the map")
    lr = P["thigh_left"][0] - P["thigh_right"][0]
    turn = float(np.pi / 2 - np.arctan2(lr[1], lr[0]))
    c, s = np.cos(turn), np.sin(turn)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    origin = P["pelvis"][0].copy()
    T = np.stack([(Rz @ (scale * (P[n] - origin)).T).T for n in markers], axis=1)  # (F, M, 3)
    ankles = [markers.index("foot_left"), markers.index("foot_right")]
    T[..., 2] += _heights_above_sole(character, ["foot_left", "foot_right"]) - T[:, ankles, 2].min()
    frames = _calibrated_feet(character, markers, frames, T)
    rotation = _root_rotations(character, fk, clip, m, markers, frames, Rz)
    if rotation is not None:
        frames = _calibrated_pelvis(character, fk, markers, frames, T, rotation[1])
    rotated, w_R = (-1, 0.0) if rotation is None else (rotation[0], float(w.get("root_rotation", ROOT_ROTATION)))
    R_t = np.zeros((T.shape[0], 9)) if rotation is None else rotation[1].transpose(0, 2, 1).reshape(-1, 9)
    # frame by frame, each from the last
    solver, where = _solver(character, tuple((b, tuple(off)) for b, off in frames), rotated)
    lbx, ubx = _limits(character)
    man = manifold_of(character)
    F = T.shape[0]
    q = np.zeros((F, character.nq))
    qk = np.array(character.rest, float)
    if character.nq >= 7 and any(j.type == "free" for j in character.joints):
        qk[:3] = T[0, markers.index("pelvis")] if "pelvis" in markers else qk[:3]
    for k in range(F):
        x0 = np.clip(qk, lbx, ubx)
        for _ in range(2):  # the first solve from the last frame, polished from its own answer
            p = np.concatenate([T[k].ravel(), wv, x0, R_t[k], [w_R]])
            x0 = np.asarray(solver(x0=x0, p=p, lbx=lbx, ubx=ubx)["x"]).ravel()
        qk = character.normalized(x0) if man.quats else x0
        q[k] = qk
    q = man.aligned_np(q) if man.quats else q
    placed = np.stack([np.asarray(where(q[k])) for k in range(F)])
    errors = np.linalg.norm(placed - T, axis=-1)
    info = {"offsets": {n: [float(x) for x in off] for n, (_, off) in zip(markers, frames)}}
    info["root_rotation"] = rotation is not None
    seconds = time.perf_counter() - t0
    return Fit(clip, conv, dict(m), markers, wv, float(scale), turn, clip.times, q, T, errors, seconds, info)
