"""Load an MJCF or URDF file into a ``Tree`` through MuJoCo's own parser and compiler."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from spacetime.core import quaternion
from spacetime.core.errors import ModelError
from spacetime.model.tree import Body, Geom, Joint, Tree

_TYPES = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}  # mjtJoint
_GEOMS = {2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder", 6: "box", 7: "mesh"}  # mjtGeom


def load_character(path, name: str | None = None, passive: str = "error") -> Tree:
    """A character from an MJCF (.xml) or URDF (.urdf) file.

    Bodies, masses, centres of mass, inertia tensors, hinge and slide joints (axes, anchors,
    limits), sites (as named points) and gravity are read from MuJoCo's compiled model; bodies that
    URDF joins by fixed joints are merged by MuJoCo's compiler. A joint is actuated when an
    actuator drives it (every joint, when the file has no actuators). ``passive``: "error" (the
    default) refuses joints with damping, stiffness or armature, which spacetime does not model
    yet; "ignore" drops them. Free and ball joints carry unit quaternions (MuJoCo's conventions).
    """
    m, mujoco = _compiled(path)
    p = Path(path)
    driven = {int(m.actuator_trnid[a, 0]) for a in range(m.nu) if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}
    bodies = [_body(m, i, driven, passive, p.name) for i in range(1, m.nbody)]
    g = tuple(float(v) for v in m.opt.gravity)
    planar = all(
        j.type == "slide" and abs(j.axis[1]) < 1e-12 or j.type == "hinge" and abs(abs(j.axis[1]) - 1) < 1e-12
        for b in bodies
        for j in b.joints
    )
    return replace(Tree.make(name or p.stem, bodies, planar=planar), gravity=g, source=str(p.resolve()))


def _compiled(path):
    """(MjModel, the mujoco module) of the file, or a ModelError saying why not."""
    try:
        import mujoco
    except ImportError:  # pragma: no cover
        raise ModelError("loading MJCF/URDF needs the mujoco package: pip install mujoco") from None
    p = Path(path)
    if not p.exists():
        raise ModelError(f"no such model file {str(p)!r}")
    try:
        return mujoco.MjModel.from_xml_path(str(p)), mujoco
    except ValueError as e:
        msg = " ".join(str(e).split())
        raise ModelError(f"{p.name}: MuJoCo cannot load it: {msg}") from None


def _body(m, i: int, driven: set, passive: str, file: str) -> Body:
    """Body i of the compiled model: mass, centre of mass, inertia (in the body frame), joints,
    sites as named points, visual geoms."""
    bname = m.body(i).name or f"body{i}"
    joints = tuple(
        _joint(m, j, driven, passive, file) for j in range(m.body_jntadr[i], m.body_jntadr[i] + m.body_jntnum[i])
    )
    R = quaternion.matrix(m.body_iquat[i])
    inertia = R @ np.diag(m.body_inertia[i]) @ R.T
    if m.body_mass[i] <= 0:
        raise ModelError(f"{file}: body {bname!r} has no mass; give it an <inertial> or a geom with mass")
    points = tuple(
        (m.site(s).name or f"site{s}", tuple(float(v) for v in m.site_pos[s]))
        for s in range(m.nsite)
        if m.site_bodyid[s] == i
    )
    return Body(
        bname,
        int(m.body_parentid[i]) - 1,
        tuple(float(v) for v in m.body_pos[i]),
        float(m.body_mass[i]),
        tuple(float(v) for v in m.body_ipos[i]),
        tuple(tuple(float(v) for v in row) for row in inertia),
        joints,
        tuple(float(v) for v in m.body_quat[i]),
        points,
        geoms=geoms_of(m, i),
    )


def _joint(m, j: int, driven: set, passive: str, file: str) -> Joint:
    """Joint j: type, axis, anchor, range; actuated when an actuator drives it (or none exists)."""
    jname = m.joint(j).name or f"joint{j}"
    t = int(m.jnt_type[j])
    dof = int(m.jnt_dofadr[j])
    nd = {0: 6, 1: 3}.get(t, 1)
    for what, val in (
        ("damping", max(m.dof_damping[dof : dof + nd])),
        ("armature", max(m.dof_armature[dof : dof + nd])),
        ("stiffness", m.jnt_stiffness[j]),
    ):
        if val != 0 and passive == "error":
            raise ModelError(
                f"{file}: joint {jname!r} has {what} {val:g}; spacetime does not model joint "
                f'{what} yet — remove it from the file or load with passive="ignore"'
            )
    limits = None
    if m.jnt_limited[j] and t in (2, 3):
        limits = tuple(float(v) for v in m.jnt_range[j])
    elif m.jnt_limited[j] and t == 1:  # a ball joint's range is its largest rotation angle
        limits = (0.0, float(m.jnt_range[j][1]))
    axis = tuple(float(v) for v in m.jnt_axis[j])
    anchor = tuple(float(v) for v in m.jnt_pos[j])
    return Joint(jname, _TYPES[t], axis, anchor, limits, actuated=(not driven) or j in driven)


def geoms_of(m, body: int) -> tuple[Geom, ...]:
    """The body's visual shapes: its geoms in groups 0–2 (those MuJoCo's viewer shows by
    default; group 3 and up usually hold collision proxies), planes and height fields left out."""
    out = []
    for g in np.flatnonzero(m.geom_bodyid == body):
        t = _GEOMS.get(int(m.geom_type[g]))
        if t is None or m.geom_group[g] >= 3:
            continue
        rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
        verts: tuple = ()
        faces: tuple = ()
        if t == "mesh":
            k = int(m.geom_dataid[g])
            v0, nv = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
            f0, nf = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
            verts = tuple(float(x) for x in m.mesh_vert[v0 : v0 + nv].ravel())
            faces = tuple(int(x) for x in m.mesh_face[f0 : f0 + nf].ravel())
        out.append(
            Geom(
                t,
                tuple(float(x) for x in m.geom_size[g]),
                tuple(float(x) for x in m.geom_pos[g]),
                tuple(float(x) for x in m.geom_quat[g]),
                tuple(float(x) for x in rgba),
                verts,
                faces,
            )
        )
    return tuple(out)
