"""`spacetime check` judges ground forces by Coulomb's law itself (the circular cone), not by the
rows a solver enforced: forces built by hand with known excesses (solved 3D motions are held to the
circle in test_humanoid and test_mocap, and by `spacetime check` in test_robot_examples)."""

from types import SimpleNamespace

import numpy as np
import pytest

from spacetime.results.check import coulomb_residuals


def _motion(force, impulse=None, t=None):
    force = np.asarray(force, float)
    K, C = force.shape[:2]
    return SimpleNamespace(
        t=np.linspace(0.0, 1.0, K) if t is None else t,
        contact_force=force,
        contact_impulse=np.zeros_like(force) if impulse is None else impulse,
        contact_name=np.array([f"p{c}" for c in range(C)]),
    )


def test_a_force_inside_the_circle_passes_and_its_ratio_is_read():
    f = np.zeros((5, 2, 3))
    f[:, 0] = [60.0, 40.0, 100.0]  # |f_t| = √5200 = 72.11 N under μ f_n = 80 N
    f[:, 1] = [0.0, 0.0, 50.0]
    law = coulomb_residuals(_motion(f), [(range(5), ("p0", "p1"), 0.8, False)])
    assert law["max_cone_excess"] == 0.0 and law["point"] is None
    assert law["max_cone_ratio"] == pytest.approx(np.sqrt(5200.0) / 80.0, rel=1e-12)
    assert law["max_pull"] == 0.0 and law["max_force_off_ground"] == 0.0


def test_the_square_pyramids_corner_is_outside_coulombs_cone():
    # |f_x|, |f_y| ≤ μ f_n admits (μ f_n, μ f_n, f_n): |f_t| = √2 μ f_n, 41.4 % too much
    f = np.zeros((5, 1, 3))
    f[:, 0] = [10.0, 10.0, 40.0]
    f[3, 0] = [0.5 * 200.0, 0.5 * 200.0, 200.0]
    law = coulomb_residuals(_motion(f), [(range(5), ("p0",), 0.5, False)])
    assert law["max_cone_excess"] == pytest.approx((np.sqrt(2) - 1) * 100.0, rel=1e-12)
    assert (law["at_sample"], law["point"], law["kind"]) == (3, "p0", "force")
    assert law["max_cone_ratio"] == pytest.approx(np.sqrt(2), rel=1e-12)


def test_a_pull_a_force_off_the_ground_and_an_impulse_are_seen():
    t = np.linspace(0.0, 1.0, 11)
    f = np.zeros((11, 1, 3))
    f[:6, 0] = [0.0, 0.0, 30.0]
    f[2, 0, 2] = -2.0  # the ground pulls 2 N
    f[8, 0] = [0.0, 3.0, 4.0]  # 5 N at t = 0.8, where no phase holds the point
    imp = np.zeros_like(f)
    imp[0, 0] = [0.0, 6.0, 2.0]  # the impact's impulse: |Λ_t| = 6 N·s, μ Λ_n = 2 N·s (the pull's excess: 2 N)
    law = coulomb_residuals(_motion(f, imp, t), [(range(6), ("p0",), 1.0, True)])
    assert law["max_pull"] == pytest.approx(2.0) and law["max_force_off_ground"] == pytest.approx(5.0)
    assert law["max_cone_excess"] == pytest.approx(4.0) and law["kind"] == "impulse"
    # a phase holds the samples it names, whatever their times: a phase past the motion's end stops there
    f[2, 0, 2] = 30.0
    f[6:, 0] = [0.0, 0.0, 7.0]
    assert coulomb_residuals(_motion(f, None, t), [(range(6), ("p0",), 1.0, False)])["max_force_off_ground"] == 7.0
    assert coulomb_residuals(_motion(f, None, t), [(range(0, 40), ("p0",), 1.0, False)])["max_force_off_ground"] == 0.0
