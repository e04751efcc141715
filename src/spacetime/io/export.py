"""Motion exports: glTF 2.0 binary (.glb), BVH (.bvh) and CSV (.csv).

Everything comes from the motion's arrays and its ``model.xml`` (through MuJoCo's compiler and
forward kinematics), so every character — built-in or loaded — exports the same way. Every
sample of ``motion.npz`` is kept unless ``fps`` asks for resampling.

Axes: spacetime's world is z-up (x forward, y left). glTF requires y-up, and BVH files are y-up
by convention (Blender's importer assumes it): both get (x, y, z) → (x, z, −y), a rotation, so
handedness and angles are preserved. Lengths stay in metres, times in seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spacetime.core import quaternion
from spacetime.core.errors import SpacetimeError
from spacetime.core.files import write_whole
from spacetime.io.shapes import geom_triangles
from spacetime.model.load import geoms_of
from spacetime.results.check import mujoco_model
from spacetime.results.units import coord_units

FORMATS = ("glb", "bvh", "csv")
# z-up → y-up: x stays, z becomes y, y becomes −z
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def export(motion, path, format: str | None = None, fps: float | None = None) -> Path:
    """Write ``motion`` to ``path`` as ``format`` (default: the file's suffix). The file is
    written beside its name and renamed into place: never a partial file. An export that would
    not fit the free disk space or the memory is refused before anything is written."""
    path = Path(path)
    suffix = path.suffix.lstrip(".").lower()
    fmt = (format or suffix).lower()
    if fmt == "gltf":
        fmt = "glb"
    if fmt not in FORMATS:
        raise SpacetimeError(
            f"export format {fmt or path.name!r} is not one of {', '.join(FORMATS)}; "
            "give --format glb|bvh|csv or a file name ending in one of them"
        )
    if format is not None and suffix in (*FORMATS, "gltf") and (suffix if suffix != "gltf" else "glb") != fmt:
        raise SpacetimeError(
            f"-o {path.name!r} names a .{suffix} file but --format is {format!r}; give a name ending in .{fmt} "
            "(or drop --format)"
        )
    if path.is_dir():
        raise SpacetimeError(f"-o: {str(path)!r} is a folder; give a file name ending in .{fmt}")
    if motion.model_xml is None:
        raise SpacetimeError("the motion has no model.xml; save it with motion.save(out) or solve it again")
    if fps is not None:
        if not (isinstance(fps, (int, float)) and np.isfinite(fps) and fps > 0):
            raise SpacetimeError(f"--fps: must be a finite number of frames per second above 0, got {fps!r}")
        _fits(motion, fmt, fps, path)
        motion = resample(motion, fps)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise SpacetimeError(f"-o: cannot create the folder of {str(path)!r} ({e.strerror or e})") from None
    try:
        write_whole(path, lambda tmp: WRITERS[fmt](motion, tmp))
    except OSError as e:
        raise SpacetimeError(f"-o: cannot write {str(path)!r} ({e.strerror or e}); nothing was written") from None
    return path


def frames_at(motion, fps: float) -> int:
    """How many frames ``resample(motion, fps)`` has."""
    span = float(motion.t[-1] - motion.t[0])
    n = max(int(np.floor(span * fps + 1e-9)) + 1, 2)
    return n + int((n - 1) / fps < span - 1e-12)


def estimate(motion, fmt: str, fps: float) -> tuple[int, float, float]:
    """(frames, file bytes, memory bytes) of exporting ``motion`` at ``fps`` as ``fmt``. The
    file's size is measured: the motion's first samples written twice (4 and 12 frames), scaled
    to the frames asked for."""
    import tempfile

    frames = frames_at(motion, fps)
    sizes = []
    with tempfile.TemporaryDirectory() as d:
        for n in (4, 12):
            f = Path(d) / f"head{n}.{fmt}"
            WRITERS[fmt](_head(motion, n), f)
            sizes.append(f.stat().st_size)
    per_frame = (sizes[1] - sizes[0]) / 8
    file_bytes = sizes[0] + per_frame * (frames - 4)
    floats = sum(np.asarray(getattr(motion, k)).size for k in _PER_SAMPLE) / motion.t.size
    memory = 4 * 8 * floats * frames + 2 * per_frame * frames  # the arrays, their copies, the text
    return frames, file_bytes, memory


def _fits(motion, fmt: str, fps: float, path: Path) -> None:
    """Refuse an export whose file would not fit the free disk space, or whose frames would not
    fit the memory, with the estimates and what the machine has."""
    import shutil

    from spacetime.core.machine import available_memory, gigabytes

    frames, file_bytes, memory = estimate(motion, fmt, fps)
    parent = path.parent if path.parent.exists() else Path.cwd()
    free = shutil.disk_usage(parent).free
    avail = available_memory()
    if file_bytes > 0.9 * free or (avail is not None and memory > 0.8 * avail):
        raise SpacetimeError(
            f"--fps {fps:g}: {frames:,} frames would write about {gigabytes(file_bytes)} "
            f"(free in {parent}: {gigabytes(free)}) and need about {gigabytes(memory)} of memory"
            + (f" (available: {gigabytes(avail)})" if avail is not None else "")
            + "; ask for fewer frames per second"
        )


_PER_SAMPLE = ("t", "q", "qd", "qdd", "tau", "contact_point", "contact_force", "muscle_rest")


def _head(motion, n: int):
    """The motion's first n samples (repeated when it has fewer), for measuring a file's size."""
    from dataclasses import fields, replace

    idx = np.minimum(np.arange(n), motion.t.size - 1)
    K = motion.t.size
    change = {}
    for f in fields(motion):
        a = getattr(motion, f.name)
        if isinstance(a, np.ndarray) and a.ndim >= 1 and a.shape[0] == K and a.dtype.kind not in "USO":
            change[f.name] = a[idx]
    change["t"] = motion.t[0] + np.arange(n) * max(float(motion.t[-1] - motion.t[0]) / max(K - 1, 1), 1e-3)
    return replace(motion, **change)


# ------------------------------------------------------------------ shared
def _model(motion):
    return mujoco_model(motion.model_xml, motion)[1]


def _quat_slices(m) -> list[slice]:
    out = []
    for j in range(m.njnt):
        a = int(m.jnt_qposadr[j])
        if m.jnt_type[j] == 0:
            out.append(slice(a + 3, a + 7))
        elif m.jnt_type[j] == 1:
            out.append(slice(a, a + 4))
    return out


def resample(motion, fps: float):
    """The motion at ``fps`` samples per second from its first to its last time (the last
    sample kept): linear interpolation, quaternions renormalized (their sign kept continuous)."""
    from dataclasses import replace

    if not (fps and fps > 0):
        raise SpacetimeError(f"--fps must be a positive number of frames per second, got {fps!r}")
    t0, t1 = float(motion.t[0]), float(motion.t[-1])
    n = max(int(np.floor((t1 - t0) * fps + 1e-9)) + 1, 2)
    t = t0 + np.arange(n) / fps
    if t[-1] < t1 - 1e-12:
        t = np.append(t, t1)

    def interp(a):
        a = np.asarray(a, float)
        flat = a.reshape(a.shape[0], -1)
        out = np.empty((t.size, flat.shape[1]))
        for j in range(flat.shape[1]):
            out[:, j] = np.interp(t, motion.t, flat[:, j])
        return out.reshape((t.size, *a.shape[1:]))

    q = np.array(motion.q, float)
    quats = _quat_slices(_model(motion))  # compiling the model once
    for s in quats:
        for k in range(1, q.shape[0]):
            if np.dot(q[k, s], q[k - 1, s]) < 0:
                q[k, s] *= -1
    qn = interp(q)
    for s in quats:
        qn[:, s] /= np.linalg.norm(qn[:, s], axis=1, keepdims=True)
    enforced = np.interp(t, motion.t, motion.dynamics_enforced.astype(float)) > 0.5
    summary = {**motion.summary, "resampled_fps": float(fps)}
    return replace(
        motion,
        t=t,
        q=qn,
        qd=interp(motion.qd),
        qdd=interp(motion.qdd),
        tau=interp(motion.tau),
        contact_point=interp(motion.contact_point),
        contact_force=interp(motion.contact_force),
        contact_active=interp(motion.contact_active.astype(float)) > 0.5,
        muscle_rest=interp(motion.muscle_rest),
        dynamics_enforced=enforced,
        summary=summary,
        solution=None,
    )


def _kinematics(motion, m):
    """Body world poses at every sample: pos (K, B, 3), rotation matrices (K, B, 3, 3)."""
    import mujoco

    d = mujoco.MjData(m)
    K, B = motion.t.size, m.nbody - 1
    pos = np.empty((K, B, 3))
    rot = np.empty((K, B, 3, 3))
    for k in range(K):
        d.qpos[:] = motion.q[k]
        mujoco.mj_kinematics(m, d)
        pos[k] = d.xpos[1:]
        rot[k] = d.xmat[1:].reshape(B, 3, 3)
    return pos, rot


# ------------------------------------------------------------------ CSV
def write_csv(motion, path: Path) -> None:
    """One row per sample; the header names every column with its unit in brackets:
    t, q, qd, qdd, tau, contact points and forces (world frame), muscle rest angles."""
    m = _model(motion)
    uq, uv = coord_units(m)
    dd = {"m/s": "m/s²", "rad/s": "rad/s²"}
    force = {"m/s": "N", "rad/s": "N·m"}
    names = ["t [s]"]
    cols = [motion.t[:, None]]
    names += [f"q.{n} [{u}]" for n, u in zip(motion.coord_names, uq)]
    cols.append(motion.q)
    names += [f"qd.{n} [{u}]" for n, u in zip(motion.dof_names, uv)]
    cols.append(motion.qd)
    names += [f"qdd.{n} [{dd[u]}]" for n, u in zip(motion.dof_names, uv)]
    cols.append(motion.qdd)
    names += [f"tau.{n} [{force[u]}]" for n, u in zip(motion.dof_names, uv)]
    cols.append(motion.tau)
    for c, cn in enumerate(motion.contact_name):
        names += [f"contact.{cn}.{a} [m]" for a in "xyz"]
        cols.append(motion.contact_point[:, c, :])
    for c, cn in enumerate(motion.contact_name):
        names += [f"force.{cn}.{a} [N]" for a in "xyz"]
        cols.append(motion.contact_force[:, c, :])
    for i, mn in enumerate(motion.muscle_name):
        names.append(f"muscle_rest.{mn} [rad]")
        cols.append(motion.muscle_rest[:, i : i + 1])
    data = np.concatenate(cols, axis=1)
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(_csv_field(n) for n in names) + "\n")
        np.savetxt(f, data, delimiter=",", fmt="%.10g")


def _csv_field(s: str) -> str:
    return f'"{s}"' if "," in s or '"' in s else s


# ------------------------------------------------------------------ BVH
ORDER = "ZYX"  # every joint's rotation channels: Zrotation Yrotation Xrotation (R = Rz·Ry·Rx)


def euler_zyx(R: np.ndarray) -> np.ndarray:
    """Angles (z, y, x) in degrees with R = Rz(z)·Ry(y)·Rx(x), for (…, 3, 3) matrices,
    unwrapped along the first axis so that curves stay continuous."""
    R = np.asarray(R, float)
    y = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    z = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    x = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    ang = np.stack([z, y, x], axis=-1)
    if ang.ndim > 1:
        ang = np.unwrap(ang, axis=0)
    return np.degrees(ang)


def write_bvh(motion, path: Path) -> None:
    """The kinematic tree as the BVH hierarchy (one joint per body, OFFSET = the body's origin
    in its parent's frame, y-up metres), the root with position channels, every joint with
    rotation channels in ZYX order (plus position channels where a slide joint moves it); one
    frame per sample. BVH needs a constant frame time: a motion on an uneven grid (free phase
    durations) is resampled at its mean step first."""
    t = motion.t
    if t.size > 2 and np.ptp(np.diff(t)) > 1e-9 * max(1.0, t[-1]):
        motion = resample(motion, (t.size - 1) / (t[-1] - t[0]))
        t = motion.t
    m = _model(motion)
    pos, rot = _kinematics(motion, m)
    B = m.nbody - 1
    parent = [int(m.body_parentid[b + 1]) - 1 for b in range(B)]
    # bodies whose origin moves in the parent's frame: a slide or free joint, or a hinge/ball
    # whose anchor is off the origin. They get position channels (and a zero OFFSET, so readers
    # that add the two and readers that replace one by the other agree)
    slides = {
        int(m.jnt_bodyid[j]) - 1
        for j in range(m.njnt)
        if m.jnt_type[j] in (0, 2) or np.linalg.norm(m.jnt_pos[j]) > 1e-12
    }
    loc_p, loc_R = _local_transforms(pos, rot, parent)
    names = [m.body(b + 1).name or f"body{b + 1}" for b in range(B)]
    children: dict[int, list[int]] = {}
    for b in range(B):
        children.setdefault(parent[b], []).append(b)
    lines = ["HIERARCHY"]
    channels: list[tuple[int, bool]] = []  # (body, has position channels)
    roots = children.get(-1, [])
    if len(roots) != 1:
        raise SpacetimeError(
            f"BVH needs one root body; this character has {len(roots)} ({', '.join(names[r] for r in roots)})"
        )
    _hierarchy_lines(m, roots[0], 0, True, names, children, slides, lines, channels)
    ang = {b: euler_zyx(loc_R[:, b]) for b in range(B)}
    rows = []
    for k in range(t.size):
        vals = []
        for b, has_pos in channels:
            if has_pos:
                vals += list(loc_p[k, b])
            vals += list(ang[b][k])
        rows.append(" ".join(f"{v:.6f}" for v in vals))
    h = (t[-1] - t[0]) / max(t.size - 1, 1)
    lines += ["MOTION", f"Frames: {t.size}", f"Frame Time: {h:.8f}", *rows]
    path.write_text("\n".join(lines) + "\n")


def _local_transforms(pos, rot, parent):
    """Each body's position and rotation in its parent's frame (the root's in the world's), in
    y-up axes: (K, B, 3) and (K, B, 3, 3)."""
    loc_p = np.empty_like(pos)
    loc_R = np.empty_like(rot)
    for b in range(len(parent)):
        if parent[b] < 0:
            loc_p[:, b] = pos[:, b]
            loc_R[:, b] = rot[:, b]
        else:
            Rp = rot[:, parent[b]]
            loc_p[:, b] = np.einsum("kji,kj->ki", Rp, pos[:, b] - pos[:, parent[b]])
            loc_R[:, b] = np.einsum("kji,kjl->kil", Rp, rot[:, b])
    return loc_p @ C.T, C @ loc_R @ C.T


def _hierarchy_lines(m, b: int, depth: int, root: bool, names, children, slides, lines, channels) -> None:
    """The BVH HIERARCHY entry of body b and its subtree, appended to ``lines``; each body's
    channels (with or without position) appended to ``channels`` in file order."""
    pad = "  " * depth
    lines.append(f"{pad}{'ROOT' if root else 'JOINT'} {names[b]}")
    lines.append(pad + "{")
    has_pos = root or b in slides
    off = np.zeros(3) if has_pos else (C @ m.body_pos[b + 1])
    lines.append(f"{pad}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
    ch = (["Xposition", "Yposition", "Zposition"] if has_pos else []) + ["Zrotation", "Yrotation", "Xrotation"]
    lines.append(f"{pad}  CHANNELS {len(ch)} " + " ".join(ch))
    channels.append((b, has_pos))
    kids = children.get(b, [])
    for c in kids:
        _hierarchy_lines(m, c, depth + 1, False, names, children, slides, lines, channels)
    if not kids:
        tip = C @ _tip(m, b + 1)
        lines.append(f"{pad}  End Site")
        lines.append(pad + "  {")
        lines.append(f"{pad}    OFFSET {tip[0]:.6f} {tip[1]:.6f} {tip[2]:.6f}")
        lines.append(pad + "  }")
    lines.append(pad + "}")


def _tip(m, body: int) -> np.ndarray:
    """An end-site offset for a leaf body: its farthest geom or site from the origin, else twice
    its centre of mass, else 5 cm up."""
    cands = [np.asarray(m.geom_pos[g]) * 2 for g in range(m.ngeom) if m.geom_bodyid[g] == body]
    cands += [np.asarray(m.site_pos[s]) for s in range(m.nsite) if m.site_bodyid[s] == body]
    cands.append(2 * np.asarray(m.body_ipos[body]))
    best = max(cands, key=lambda v: float(np.linalg.norm(v)))
    return best if np.linalg.norm(best) > 1e-9 else np.array([0.0, 0.0, 0.05])


# ------------------------------------------------------------------ glTF
def write_glb(motion, path: Path) -> None:
    """glTF 2.0 binary: one node per body (world-space rigid animation: translation and rotation
    channels, LINEAR, times in seconds from 0), the body's shapes as one mesh in its frame,
    y-up (z-up converted)."""
    import pygltflib as g

    m = _model(motion)
    pos, rot = _kinematics(motion, m)
    B = m.nbody - 1
    trans = (pos @ C.T).astype(np.float32)  # (K, B, 3)
    quat = quaternion.from_matrix(np.swapaxes(C @ rot @ C.T, 0, 1))[..., [1, 2, 3, 0]].astype(np.float32)  # x y z w
    times = (motion.t - motion.t[0]).astype(np.float32)

    buf = _Buffer(g)
    add = buf.add

    materials: list = []
    meshes: list = []
    nodes: list = []
    t_acc = add(times, g.SCALAR, minmax=True)
    channels, samplers = [], []
    for b in range(B):
        prims = _body_primitives(g, buf, m, b + 1, materials)
        node = g.Node(name=m.body(b + 1).name or f"body{b + 1}", translation=[float(x) for x in trans[0, b]])
        node.rotation = [float(x) for x in quat[b, 0]]
        if prims:
            meshes.append(g.Mesh(name=node.name, primitives=prims))
            node.mesh = len(meshes) - 1
        nodes.append(node)
        ta = add(trans[:, b], g.VEC3)
        ra = add(quat[b], g.VEC4)
        samplers += [
            g.AnimationSampler(input=t_acc, output=ta, interpolation="LINEAR"),
            g.AnimationSampler(input=t_acc, output=ra, interpolation="LINEAR"),
        ]
        channels += [
            g.AnimationChannel(sampler=len(samplers) - 2, target=g.AnimationChannelTarget(node=b, path="translation")),
            g.AnimationChannel(sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=b, path="rotation")),
        ]
    gl = g.GLTF2(
        asset=g.Asset(generator="spacetime", version="2.0"),
        scene=0,
        scenes=[g.Scene(name=str(motion.summary.get("character", "motion")), nodes=list(range(B)))],
        nodes=nodes,
        meshes=meshes,
        materials=materials,
        accessors=buf.accessors,
        bufferViews=buf.views,
        buffers=[g.Buffer(byteLength=len(buf.blob))],
        animations=[g.Animation(name=str(motion.summary.get("task", "motion")), channels=channels, samplers=samplers)],
    )
    gl.set_binary_blob(bytes(buf.blob))
    gl.save_binary(str(path))


class _Buffer:
    """glTF's one binary buffer: arrays appended 4-byte aligned, each with its view and accessor."""

    def __init__(self, g):
        self.g = g
        self.blob = bytearray()
        self.views: list = []
        self.accessors: list = []

    def add(self, arr: np.ndarray, kind: str, target=None, minmax: bool = False) -> int:
        """Append an array; returns its accessor's index."""
        g = self.g
        arr = np.ascontiguousarray(arr)
        while len(self.blob) % 4:
            self.blob.append(0)
        self.views.append(g.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=arr.nbytes, target=target))
        self.blob.extend(arr.tobytes())
        comp = g.UNSIGNED_INT if arr.dtype == np.uint32 else g.FLOAT
        acc = g.Accessor(bufferView=len(self.views) - 1, componentType=comp, count=arr.shape[0], type=kind)
        if minmax:
            acc.min = [float(x) for x in np.atleast_1d(arr.min(axis=0))]
            acc.max = [float(x) for x in np.atleast_1d(arr.max(axis=0))]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _body_primitives(g, buf: _Buffer, m, body: int, materials: list) -> list:
    """The body's shapes as mesh primitives in its frame (y-up), each with its own material."""
    prims = []
    for geom in geoms_of(m, body):
        v, f, nrm = geom_triangles(geom)
        v = (v @ C.T).astype(np.float32)
        nrm = (nrm @ C.T).astype(np.float32)
        rgba = geom.rgba
        materials.append(
            g.Material(
                pbrMetallicRoughness=g.PbrMetallicRoughness(
                    baseColorFactor=[float(x) for x in rgba], metallicFactor=0.0, roughnessFactor=0.7
                ),
                alphaMode="BLEND" if rgba[3] < 1 else "OPAQUE",
            )
        )
        pa = buf.add(v, g.VEC3, g.ARRAY_BUFFER, minmax=True)
        na = buf.add(nrm, g.VEC3, g.ARRAY_BUFFER)
        ia = buf.add(f.astype(np.uint32).ravel(), g.SCALAR, g.ELEMENT_ARRAY_BUFFER)
        prims.append(
            g.Primitive(attributes=g.Attributes(POSITION=pa, NORMAL=na), indices=ia, material=len(materials) - 1)
        )
    return prims


WRITERS = {"glb": write_glb, "bvh": write_bvh, "csv": write_csv}
