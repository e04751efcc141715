"""spacetime: physically valid character motion by spacetime constraints (Witkin & Kass 1988).

    import spacetime as st
    p = st.characters.particle()
    task = st.Task(p, duration=1.0, steps=100)
    task.at(0.0).pose([0, 0], velocity=0)
    task.at(1.0).pose([1, 0], velocity=0)
    task.minimize(st.effort())
    motion = task.solve()

Heavy modules (CasADi) load on first use, so ``import spacetime`` stays fast.
"""

from __future__ import annotations

import importlib

from spacetime.core import hooks as _hooks

__version__ = "0.1.0"

_LAZY = {
    "Task": "spacetime.task",
    "effort": "spacetime.task",
    "acceleration": "spacetime.task",
    "duration": "spacetime.task",
    "body_acceleration": "spacetime.task",
    "contact_time": "spacetime.task",
    "force_rate": "spacetime.task",
    "touchdown_speed": "spacetime.task",
    "track": "spacetime.task",
    "read_bvh": "spacetime.mocap",
    "fit_clip": "spacetime.mocap",
    "import_clip": "spacetime.mocap",
    "mocap": "spacetime.mocap",
    "Motion": "spacetime.results",
    "Character": "spacetime.model",
    "load_character": "spacetime.model",
    "forward_kinematics": "spacetime.dynamics",
    "inverse_kinematics": "spacetime.dynamics",
    "nearest_pose": "spacetime.dynamics",
    "place_on_ground": "spacetime.dynamics",
    "inverse_dynamics": "spacetime.dynamics",
    "forward_dynamics": "spacetime.dynamics",
    "simulate": "spacetime.dynamics",
    "mass_matrix": "spacetime.dynamics",
    "point_jacobian": "spacetime.dynamics",
    "load_scene": "spacetime.io.scene",
    "sweep": "spacetime.sweeps",
    "characters": "spacetime.model.characters",
    "SpacetimeError": "spacetime.core.errors",
    "TaskError": "spacetime.core.errors",
    "SceneError": "spacetime.core.errors",
    "ModelError": "spacetime.core.errors",
    "SolverError": "spacetime.core.errors",
}

__all__ = list(_LAZY)


def _implementation(name: str):
    """The convenience methods (``Task.solve``, ``Motion.save`` …) are implemented in
    ``spacetime.api``, above the layers they need; imported on first use."""
    from spacetime import api

    return getattr(api, name)


_hooks.install(_implementation)


def __getattr__(name: str):
    if name in _LAZY:
        mod = importlib.import_module(_LAZY[name])
        value = mod if name in ("characters", "mocap") else getattr(mod, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'spacetime' has no attribute {name!r}")
