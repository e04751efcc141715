"""Export a character to MJCF whose generalized coordinates are exactly our q."""

from __future__ import annotations

from spacetime.errors import ModelError
from spacetime.model.character import GRAVITY, Character, Particle

_AXES = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}


def to_mjcf(character: Character) -> str:
    """MJCF text of the character (the ``model.xml`` of the output contract)."""
    if isinstance(character, Particle):
        return _particle(character)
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
