"""How a trajectory becomes decision variables: each file of this package is one representation
(see docs/theory.md for the exact layouts), registered in ``REPRESENTATIONS``."""

from dataclasses import replace

from spacetime.core.errors import TaskError
from spacetime.core.registry import import_modules
from spacetime.dynamics.manifold import Manifold
from spacetime.transcription.base import REPRESENTATIONS, Representation, representation

import_modules(__name__, __path__)


def make_transcription(
    name: str,
    nq: int,
    steps: int,
    duration: float,
    manifold: Manifold | None = None,
    time_index: int | None = None,
    nu: int = 0,
    impacts: tuple[float, ...] = (),
) -> Representation:
    """The representation ``name`` on a grid of ``steps`` steps over ``duration`` s, with plastic
    impacts at the times ``impacts`` (s)."""
    cls = REPRESENTATIONS.get(name, "representation")
    why = cls.refuse(manifold, time_index)
    if why is not None:
        raise TaskError(why, "representation")
    tr = cls(nq, steps, duration, manifold, time_index, nu)
    if not impacts:
        return tr
    if not cls.takes_impacts:
        raise TaskError(
            f"a contact with an impact needs velocities that can jump at a sample; representation {name!r} "
            'has none: use representation "hermite-simpson" (or remove impact)',
            "representation",
        )
    return replace(tr, impacts=tuple(sorted({tr.impact_sample(t) for t in impacts})))


__all__ = ["REPRESENTATIONS", "Representation", "make_transcription", "representation"]
