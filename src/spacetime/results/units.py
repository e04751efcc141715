"""Units of a motion's columns, read off its MuJoCo model's joint types."""

from __future__ import annotations


def coord_units(m) -> tuple[list[str], list[str]]:
    """Units of each qpos and qvel column of MuJoCo model m, from its joint types ("1" for
    quaternion components)."""
    uq, uv = [], []
    for j in range(m.njnt):
        t = int(m.jnt_type[j])
        uq += {0: ["m"] * 3 + ["1"] * 4, 1: ["1"] * 4, 2: ["m"], 3: ["rad"]}[t]
        uv += {0: ["m/s"] * 3 + ["rad/s"] * 3, 1: ["rad/s"] * 3, 2: ["m/s"], 3: ["rad/s"]}[t]
    return uq, uv
