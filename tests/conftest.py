import numpy as np
import pytest

import spacetime as st

G = 9.81
CONVERGED = ("solved", "unresolved")  # the equations hold at the samples (the replay may not)


def converged(m) -> bool:
    """The solve met its equations and constraints at the samples: "solved", or "unresolved" (the
    replay between the samples is tested on its own, tests/test_replay.py and test_refinement.py)."""
    return m.status in CONVERGED


@pytest.fixture(autouse=True, scope="session")
def _no_refinement():
    """Tests solve on the grids they name (module fixtures too): refinement runs only in tests
    marked ``refinement``."""
    from spacetime.pipeline import refinement

    mp = pytest.MonkeyPatch()
    mp.setattr(refinement, "REFINEMENTS", 0)
    yield
    mp.undo()


@pytest.fixture(autouse=True)
def _refinement_where_asked(request, monkeypatch):
    if request.node.get_closest_marker("refinement") is not None:
        from spacetime.pipeline import refinement

        monkeypatch.setattr(refinement, "REFINEMENTS", 3)
