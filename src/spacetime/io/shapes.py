"""Triangle meshes of MuJoCo geoms (for glTF export): vertices, faces and vertex normals in the
body's frame."""

from __future__ import annotations

import numpy as np

SEGMENTS = 24  # around an axis
RINGS = 12  # pole to pole


def _sphere(rings: int = RINGS, seg: int = SEGMENTS):
    th = np.linspace(0, np.pi, rings + 1)
    ph = np.linspace(0, 2 * np.pi, seg + 1)
    T, P = np.meshgrid(th, ph, indexing="ij")
    v = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1).reshape(-1, 3)
    return v, _grid_faces(rings + 1, seg + 1)


def _grid_faces(nr: int, nc: int) -> np.ndarray:
    i, j = np.meshgrid(np.arange(nr - 1), np.arange(nc - 1), indexing="ij")
    a = (i * nc + j).ravel()
    b, c, d = a + nc, a + 1, a + nc + 1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([c, b, d], 1)])


def _capsule(r: float, hl: float):
    """A capsule along z: the sphere's upper half lifted by hl, the lower half lowered."""
    rings = RINGS if RINGS % 2 == 0 else RINGS + 1
    th = np.concatenate([np.linspace(0, np.pi / 2, rings // 2 + 1), np.linspace(np.pi / 2, np.pi, rings // 2 + 1)])
    off = np.concatenate([np.full(rings // 2 + 1, hl), np.full(rings // 2 + 1, -hl)])
    ph = np.linspace(0, 2 * np.pi, SEGMENTS + 1)
    T, P = np.meshgrid(th, ph, indexing="ij")
    n = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1).reshape(-1, 3)
    v = r * n + np.repeat(off, SEGMENTS + 1)[:, None] * np.array([0.0, 0.0, 1.0])
    return v, _grid_faces(th.size, SEGMENTS + 1), n


def _cylinder(r: float, hl: float):
    ph = np.linspace(0, 2 * np.pi, SEGMENTS + 1)
    ring = np.stack([np.cos(ph), np.sin(ph), np.zeros_like(ph)], 1)
    side_v = np.concatenate([r * ring + [0, 0, hl], r * ring - [0, 0, hl]])
    side_n = np.concatenate([ring, ring])
    side_f = _grid_faces(2, SEGMENTS + 1)
    verts, faces, norms = [side_v], [side_f], [side_n]
    base = side_v.shape[0]
    for z, sgn in ((hl, 1.0), (-hl, -1.0)):
        cap = np.concatenate([[[0, 0, z]], r * ring + [0, 0, z]])
        idx = np.arange(1, SEGMENTS + 1)
        f = (
            np.stack([np.zeros(SEGMENTS, int), idx, idx + 1], 1)
            if sgn > 0
            else np.stack([np.zeros(SEGMENTS, int), idx + 1, idx], 1)
        )
        verts.append(cap)
        faces.append(f + base)
        norms.append(np.tile([0, 0, sgn], (cap.shape[0], 1)))
        base += cap.shape[0]
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(norms).astype(float)


def _box(a: float, b: float, c: float):
    verts, faces, norms = [], [], []
    for axis in range(3):
        for sgn in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sgn
            u, w = [i for i in range(3) if i != axis]
            corners = []
            for su, sw in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[w] = sgn, su, sw
                corners.append(p)
            corners = np.array(corners) * [a, b, c]
            base = 4 * len(verts)
            f = np.array([[0, 1, 2], [0, 2, 3]]) + base
            if np.dot(np.cross(corners[1] - corners[0], corners[2] - corners[0]), n) < 0:
                f = f[:, ::-1]
            verts.append(corners)
            faces.append(f)
            norms.append(np.tile(n, (4, 1)))
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(norms)


def vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0, length, 1.0)


def geom_triangles(g):
    """(vertices (V, 3), faces (F, 3), normals (V, 3)) of a visual shape (``model.Geom``: MuJoCo's
    types and sizes) in its body's frame."""
    a, b, c = (float(x) for x in g.size)
    if g.type == "sphere":
        u, f = _sphere()
        v, n = a * u, u
    elif g.type == "ellipsoid":
        u, f = _sphere()
        v = u * [a, b, c]
        n = vertex_normals(v, f)
    elif g.type == "capsule":
        v, f, n = _capsule(a, b)
    elif g.type == "cylinder":
        v, f, n = _cylinder(a, b)
    elif g.type == "box":
        v, f, n = _box(a, b, c)
    elif g.type == "mesh":
        v = np.asarray(g.vertices, float).reshape(-1, 3)
        f = np.asarray(g.faces, int).reshape(-1, 3)
        n = vertex_normals(v, f)
    else:
        raise ValueError(f"no triangles for a {g.type!r} shape")
    w, x, y, z = (float(q) for q in g.quat)
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return v @ R.T + np.asarray(g.pos, float), np.asarray(f, int), n @ R.T
