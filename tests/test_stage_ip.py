"""stage-ip (our interior point on the block-tridiagonal Newton step) against IPOPT + MUMPS, an
independent implementation of the same algorithm: the same optimum, the same verdict, and the
motion checked by MuJoCo and the replay (every solve's summary)."""

import pytest

import spacetime as st
from spacetime.core.errors import SolverError
from spacetime.results.check import mujoco_residuals


@pytest.mark.parametrize(
    "scene,rep,steps",
    [("arm3-reach", "hermite-simpson", 100), ("luxo-jump", "fd", 100), ("luxo-jump", "hermite-simpson", 40)],
)
def test_stage_ip_reaches_ipopts_optimum(scene, rep, steps):
    task = st.load_scene(scene).with_steps(steps)
    common = dict(representation=rep, refinements=0, refine=False, residuals=False)
    ip = task.solve(solver="ipopt", **common)
    ours = task.solve(solver="stage-ip", **common)
    assert ours.summary["solver"] == "stage-ip"
    assert ours.status == ip.status, ours.summary.get("reason")
    assert ours.status in ("solved", "unresolved")  # the equations hold; the replay decides between the two
    assert abs(ours.objective - ip.objective) <= 5e-3 * ip.objective
    assert mujoco_residuals(ours.model_xml, ours)["max_dynamics_residual"] < 1e-6


def test_stage_ip_refuses_periodic_tasks_by_name():
    with pytest.raises(SolverError, match="periodic"):
        st.load_scene("biped5-walk").solve(solver="stage-ip", refinements=0)
