"""Export a character to MJCF whose generalized coordinates are exactly our q."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from spacetime.core.errors import ModelError
from spacetime.model.character import GRAVITY, Character, Particle
from spacetime.model.tree import Tree

_SHAPE_RGBA = "0.36 0.55 0.78 1"  # the built-in characters' shapes: one colour
_AXES = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}


def to_mjcf(character: Character) -> str:
    """MJCF text of the character (the ``model.xml`` of the output contract): a character loaded
    from a file is that file as MuJoCo reads it (``own_mjcf``), a built-in one its reconstruction."""
    if isinstance(character, Particle):
        return _particle(character)
    if isinstance(character, Tree) and character.source is not None:
        return own_mjcf(character)
    if isinstance(character, Tree):
        return _tree(character)
    raise ModelError(f"no MJCF export for characters of kind {type(character).__name__}")


def own_mjcf(tree: Tree) -> str:
    """The user's own model, whole and self-contained: the file the tree was loaded from (MJCF, or
    URDF as MuJoCo converts it) written back by MuJoCo's ``MjSpec`` — actuators, tendons, defaults
    classes, ref, armature, damping, friction, collision geoms and all — with its mesh files
    inlined as vertices and faces (so that ``model.xml`` loads from its text alone) and texture
    files dropped (they only colour). q is its qpos: the map from our coordinates to the file's
    is the identity. Made once per file version."""
    p = Path(tree.source)
    try:
        stamp = p.stat().st_mtime_ns
    except OSError:
        raise ModelError(f"{tree.name}: its model file {str(p)!r} is gone; load the character again") from None
    # the named points the file has no site for (those on its geoms) become sites, at the
    # point (a rolling point's centre), so that MuJoCo's check and replay find them by name
    points = tuple((b.name, n, tuple(local)) for b in tree.bodies for n, local in b.points)
    return _own_mjcf(str(p), stamp, points, tuple(tree.mass_scales))


@lru_cache(maxsize=8)
def _own_mjcf(path: str, stamp: int, points: tuple, mass_scales: tuple = ()) -> str:
    import warnings

    with warnings.catch_warnings():  # the file's own deprecations were told when it was loaded
        warnings.simplefilter("ignore")
        return _write_own(path, points, mass_scales)


def _write_own(path: str, points: tuple, mass_scales: tuple = ()) -> str:
    """``own_mjcf``'s text; ``mass_scales`` ((body, factor), …): those bodies' mass and inertia
    times the factors (``Tree.with_mass_scale``), written with the other inertials."""
    import mujoco

    file = Path(path).name
    try:
        spec = mujoco.MjSpec.from_file(path)
        m = spec.compile()
    except ValueError as e:
        raise ModelError(f"{file}: MuJoCo cannot load it: {' '.join(str(e).split())}") from None
    # every element that carries numbers is named (as the loader names them: body3, site2, …),
    # so that its compiled values can be written back to it below
    kinds = (("body", spec.bodies), ("joint", spec.joints), ("geom", spec.geoms), ("site", spec.sites))
    for kind, elems in (*kinds, ("tendon", spec.tendons)):
        names = {e.name for e in elems if e.name}
        for e in elems:
            if not e.name and e.id > 0 or not e.name and kind != "body":
                e.name = f"{kind}{e.id}"
                if e.name in names:  # pragma: no cover - a file naming its elements like that
                    raise ModelError(f"{file}: cannot name its unnamed {kind} {e.id}: {e.name!r} is taken")
    sites = {x.name for x in spec.sites}
    for body, name, local in points:
        if name not in sites:
            target = spec.body(body)
            if target is None:
                raise ModelError(f"{file}: has no body {body!r} for the point {name!r}")
            target.add_site(name=name, pos=list(local), size=[0.005, 0.005, 0.005], group=5)
    m = spec.compile()  # with those names and sites
    for body, f in mass_scales:  # the compiled inertials, which _exact writes out, scaled
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        m.body_mass[i] *= f
        m.body_inertia[i] *= f
    for k, mesh in enumerate(spec.meshes):  # the compiled (centred) vertices, as MuJoCo uses them
        v0, nv = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
        f0, nf = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
        mesh.file = ""
        mesh.uservert = np.asarray(m.mesh_vert[v0 : v0 + nv], float).ravel().tolist()
        mesh.userface = np.asarray(m.mesh_face[f0 : f0 + nf]).ravel().tolist()
        mesh.usernormal = []
        mesh.usertexcoord = []
        mesh.scale = [1.0, 1.0, 1.0]
        mesh.refpos = [0.0, 0.0, 0.0]
        mesh.refquat = [1.0, 0.0, 0.0, 0.0]
    gone = set()
    for tex in list(spec.textures):
        if tex.file or any(tex.cubefiles):
            gone.add(tex.name)
            spec.delete(tex)
    for mat in spec.materials:  # their colours stay
        if any(t in gone for t in mat.textures):
            mat.textures = ["" if t in gone else t for t in mat.textures]
    for skin in list(spec.skins):  # a skin only covers the bodies, for the eye
        if skin.file:
            spec.delete(skin)
    if any(h.file for h in spec.hfields):
        raise ModelError(f"{file}: has height-field files; spacetime cannot write it whole yet")
    text = _exact(spec.to_xml(), m, file)
    try:
        again = mujoco.MjModel.from_xml_string(text)
    except ValueError as e:  # pragma: no cover - MuJoCo wrote it
        raise ModelError(f"{file}: MuJoCo's own copy of it does not load ({e})") from None
    for field in _EXACT:
        x, y = np.asarray(getattr(m, field), float), np.asarray(getattr(again, field), float)
        if x.shape != y.shape or np.any(np.abs(x - y) > 1e-12 * np.maximum(1.0, np.abs(x))):
            raise ModelError(f"{file}: MuJoCo's copy of it differs from the file in {field}")
    return text


# what the dynamics and the named points depend on: model.xml must give them to the last bit
_EXACT = (
    "body_pos", "body_quat", "body_mass", "body_ipos", "body_iquat", "body_inertia", "body_gravcomp",
    "jnt_pos", "jnt_axis", "qpos0", "qpos_spring", "dof_armature", "dof_damping", "jnt_stiffness",
    "site_pos", "site_quat", "dof_frictionloss", "tendon_stiffness", "tendon_damping", "tendon_lengthspring",
    "wrap_prm",
)  # fmt: skip
_ORIENTATIONS = ("euler", "axisangle", "xyaxes", "zaxis", "fromto")


def _exact(text: str, m, file: str) -> str:
    """MuJoCo's writer keeps six significant digits and turns ``fromto`` into rounded poses: the
    bodies', joints', geoms' and sites' numbers are written again from the compiled model,
    exactly (each body's inertia as an explicit ``<inertial>``), and frames are flattened into
    their bodies (the compiled poses are relative to the body)."""
    import xml.etree.ElementTree as ET

    import mujoco

    root = ET.fromstring(text)
    world = root.find("worldbody")

    def flatten(parent):
        for i, child in reversed(list(enumerate(parent))):
            if child.tag == "frame":
                flatten(child)
                parent.remove(child)
                for k, grandchild in enumerate(list(child)):
                    parent.insert(i + k, grandchild)
            else:
                flatten(child)

    flatten(world)

    def put(elem, key, values):
        elem.set(key, " ".join(repr(float(v)) for v in np.atleast_1d(values)))

    def pose(elem, pos, quat):
        for key in _ORIENTATIONS:
            elem.attrib.pop(key, None)
        put(elem, "pos", pos)
        put(elem, "quat", quat)

    def ident(kind, elem):
        i = mujoco.mj_name2id(m, kind, elem.get("name", ""))
        if i < 0:  # pragma: no cover - every element was named
            raise ModelError(f"{file}: MuJoCo's copy of it has a {elem.tag} {elem.get('name')!r} the model has not")
        return i

    comp = root.find("compiler")
    if comp is None:
        comp = ET.Element("compiler")
        root.insert(0, comp)
    comp.set("inertiafromgeom", "false")
    comp.attrib.pop("settotalmass", None)  # the masses below are already scaled
    obj = mujoco.mjtObj
    for body in world.iter("body"):
        i = ident(obj.mjOBJ_BODY, body)
        pose(body, m.body_pos[i], m.body_quat[i])
        put(body, "gravcomp", m.body_gravcomp[i])
        for old in body.findall("inertial"):
            body.remove(old)
        if m.body_mass[i] > 0:
            inertial = ET.Element("inertial")
            put(inertial, "pos", m.body_ipos[i])
            put(inertial, "quat", m.body_iquat[i])
            put(inertial, "mass", m.body_mass[i])
            put(inertial, "diaginertia", m.body_inertia[i])
            body.insert(0, inertial)
    for elem in world.iter():
        if elem.tag == "joint":
            j = ident(obj.mjOBJ_JOINT, elem)
            put(elem, "pos", m.jnt_pos[j])
            dof = m.jnt_dofadr[j]
            put(elem, "damping", m.dof_damping[dof])
            put(elem, "armature", m.dof_armature[dof])
            put(elem, "frictionloss", m.dof_frictionloss[dof])
            put(elem, "stiffness", m.jnt_stiffness[j])
            if int(m.jnt_type[j]) in (2, 3):
                put(elem, "axis", m.jnt_axis[j])
                put(elem, "ref", m.qpos0[m.jnt_qposadr[j]])
                put(elem, "springref", m.qpos_spring[m.jnt_qposadr[j]])
        elif elem.tag == "site":
            s = ident(obj.mjOBJ_SITE, elem)
            pose(elem, m.site_pos[s], m.site_quat[s])
        elif elem.tag == "geom":
            g = ident(obj.mjOBJ_GEOM, elem)
            pose(elem, m.geom_pos[g], m.geom_quat[g])
            if int(m.geom_type[g]) != int(mujoco.mjtGeom.mjGEOM_MESH):
                put(elem, "size", m.geom_size[g])
    tendons = root.find("tendon")
    for elem in tendons if tendons is not None else ():
        t = ident(obj.mjOBJ_TENDON, elem)
        put(elem, "stiffness", m.tendon_stiffness[t])
        put(elem, "damping", m.tendon_damping[t])
        put(elem, "springlength", m.tendon_lengthspring[t])
        if elem.tag == "fixed":
            for w, joint in enumerate(elem.findall("joint")):
                put(joint, "coef", m.wrap_prm[m.tendon_adr[t] + w])
    return ET.tostring(root, encoding="unicode")


def _particle(p: Particle) -> str:
    # a point mass: MuJoCo needs a positive inertia, which slide joints never feel
    joints = "\n".join(
        f'      <joint name="{c}" type="slide" axis="{_AXES[c]}" damping="0" armature="0"/>' for c in p.coord_names
    )
    return f"""<mujoco model="{p.name}">
  <compiler angle="radian"/>
  <option gravity="0 0 {-GRAVITY}" timestep="0.001"/>
  <worldbody>
    <body name="{p.name}" pos="0 0 0">
{joints}
      <inertial pos="0 0 0" mass="{p.mass!r}" diaginertia="1e-06 1e-06 1e-06"/>
      <geom type="sphere" size="0.05" contype="0" conaffinity="0" mass="0"/>
    </body>
  </worldbody>
</mujoco>
"""


def _v(x) -> str:
    return " ".join(repr(float(a)) for a in x)


def _tree(t: Tree) -> str:
    children: dict[int, list[int]] = {}
    for i, b in enumerate(t.bodies):
        children.setdefault(b.parent, []).append(i)

    def body(i: int, depth: int) -> list[str]:
        b = t.bodies[i]
        pad = "  " * depth
        I = b.inertia
        out = [f'{pad}<body name="{b.name}" pos="{_v(b.pos)}" quat="{_v(b.quat)}">']
        for j in b.joints:
            if j.type == "free":
                out.append(f'{pad}  <freejoint name="{j.name}"/>')
                continue
            axis = f' axis="{_v(j.axis)}"' if j.type != "ball" else ""
            out.append(
                f'{pad}  <joint name="{j.name}" type="{j.type}"{axis} pos="{_v(j.anchor)}" '
                f'damping="0" armature="0" stiffness="0" limited="false"/>'
            )
        full = (I[0][0], I[1][1], I[2][2], I[0][1], I[0][2], I[1][2])
        out.append(f'{pad}  <inertial pos="{_v(b.com)}" mass="{b.mass!r}" fullinertia="{_v(full)}"/>')
        for n, p in b.points:
            out.append(f'{pad}  <site name="{n}" pos="{_v(p)}" size="0.01"/>')
        if b.shape is not None:
            kind, size = b.shape
            if kind == "capsule":
                out.append(
                    f'{pad}  <geom type="capsule" size="{size[0]!r}" fromto="{_v(size[1:7])}" '
                    f'rgba="{_SHAPE_RGBA}" contype="0" conaffinity="0" mass="0"/>'
                )
            elif kind == "box":
                out.append(
                    f'{pad}  <geom type="box" size="{_v(size[0:3])}" pos="{_v(size[3:6])}" '
                    f'rgba="{_SHAPE_RGBA}" contype="0" conaffinity="0" mass="0"/>'
                )
            elif kind == "sphere":
                out.append(
                    f'{pad}  <geom type="sphere" size="{size[0]!r}" pos="{_v(size[1:4])}" '
                    f'rgba="{_SHAPE_RGBA}" contype="0" conaffinity="0" mass="0"/>'
                )
        for g in b.geoms:
            mesh = ""
            if g.type == "mesh":
                mesh = f' mesh="mesh{len(meshes)}"'
                meshes.append(
                    f'    <mesh name="mesh{len(meshes)}" vertex="{_v(g.vertices)}" '
                    f'face="{" ".join(str(int(f)) for f in g.faces)}"/>'
                )
            out.append(
                f'{pad}  <geom type="{g.type}" size="{_v(g.size)}" pos="{_v(g.pos)}" quat="{_v(g.quat)}" '
                f'rgba="{_v(g.rgba)}"{mesh} contype="0" conaffinity="0" mass="0" group="1"/>'
            )
        for c in children.get(i, []):
            out += body(c, depth + 1)
        out.append(f"{pad}</body>")
        return out

    lines: list[str] = []
    meshes: list[str] = []
    for r in children.get(-1, []):
        lines += body(r, 2)
    g = t.gravity
    bodies = "\n".join(lines)
    assets = "  <asset>\n" + "\n".join(meshes) + "\n  </asset>\n" if meshes else ""
    return f"""<mujoco model="{t.name}">
  <compiler angle="radian" autolimits="false"/>
  <option gravity="{_v(g)}" timestep="0.001"/>
{assets}  <worldbody>
{bodies}
  </worldbody>
</mujoco>
"""
