"""Export a character to MJCF whose generalized coordinates are exactly our q."""

from __future__ import annotations

from spacetime.core.errors import ModelError
from spacetime.model.character import GRAVITY, Character, Particle
from spacetime.model.tree import Tree

_SHAPE_RGBA = "0.36 0.55 0.78 1"  # the built-in characters' shapes: one colour
_AXES = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}


def to_mjcf(character: Character) -> str:
    """MJCF text of the character (the ``model.xml`` of the output contract)."""
    if isinstance(character, Particle):
        return _particle(character)
    if isinstance(character, Tree):
        return _tree(character)
    raise ModelError(f"no MJCF export for characters of kind {type(character).__name__}")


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
