"""model.xml + motion.npz: MuJoCo's inverse dynamics of (q, qd, qdd) equals tau (docs/design.md)."""

import numpy as np
import pytest

from conftest import CONVERGED, converged, p1_task, p1b_task

mujoco = pytest.importorskip("mujoco")


@pytest.mark.parametrize("rep", ["fd", "fd-one-sided", "bspline"])
@pytest.mark.parametrize("dim", [2, 3])
def test_mujoco_inverse_dynamics_equals_tau(tmp_path, rep, dim):
    task = p1b_task(40) if dim == 2 else p1_task(40, dim=3)
    m = task.solve(representation=rep)
    assert converged(m)
    out = m.save(tmp_path / "o")
    model = mujoco.MjModel.from_xml_path(str(out / "model.xml"))
    data = mujoco.MjData(model)
    arr = np.load(out / "motion.npz")
    assert model.nq == arr["q"].shape[1] and model.nv == arr["qd"].shape[1]
    names = [model.joint(i).name for i in range(model.njnt)]
    assert names == list(arr["coord_names"])
    worst = 0.0
    for k in np.flatnonzero(arr["dynamics_enforced"]):
        data.qpos[:] = arr["q"][k]
        data.qvel[:] = arr["qd"][k]
        data.qacc[:] = arr["qdd"][k]
        mujoco.mj_inverse(model, data)
        worst = max(worst, np.abs(data.qfrc_inverse - arr["tau"][k]).max())
    assert worst < 1e-6


def test_motion_load_round_trip(tmp_path):
    from spacetime.results import Motion

    m = p1b_task(20).solve()
    m.save(tmp_path / "m")
    back = Motion.load(tmp_path / "m")
    for k in ("t", "q", "qd", "qdd", "tau"):
        np.testing.assert_array_equal(getattr(back, k), getattr(m, k))
    assert back.summary["objective"] == m.summary["objective"]
    assert back.status in CONVERGED
