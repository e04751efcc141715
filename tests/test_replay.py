"""The replay check integrates each interval with MuJoCo: against P1's analytic motion (which
replays exactly), a tampered force (which does not), and a jump too far for its grid."""

import json

import numpy as np
import pytest

import spacetime as st
from conftest import G, p1_force, p1_position
from spacetime.io.scene import EXAMPLES, parse_scene
from spacetime.model import to_mjcf
from spacetime.results import Motion
from spacetime.results.replay import replay


def analytic_p1(K: int = 101) -> Motion:
    """P1's exact motion (the cubic, its linear force) sampled at K points."""
    t = np.linspace(0.0, 1.0, K)
    s = t
    q = p1_position(t)
    qd = np.stack([6 * s - 6 * s**2, 0 * s], axis=1)
    qdd = np.stack([6 - 12 * s, 0 * s], axis=1)
    tau = p1_force(t)
    p = st.characters.particle()
    return Motion(
        t=t,
        q=q,
        qd=qd,
        qdd=qdd,
        tau=tau,
        coord_names=np.array(p.coord_names),
        dof_names=np.array(p.dof_names),
        summary={"status": "solved"},
        model_xml=to_mjcf(p),
    )


def test_the_exact_p1_motion_replays():
    m = analytic_p1()
    np.testing.assert_allclose(m.tau[0], [6.0, G])  # f(0) = m[(b − a)·6 − g⃗]
    r = replay(m.model_xml, m)
    # the force is linear in time and the motion a cubic: only the substeps' midpoint rule errs,
    # b·h·dt²/12 ≈ 2.5e-9 m an interval (b = 12 N/s, h = 0.01 s, dt = h/20)
    assert r["max_defect"] < 1e-8 and r["max_relative_defect"] < 1e-5
    assert r["intervals"] == 100 and set(r["per_dof"]) == {"x", "z"}


def test_a_tampered_force_is_seen_in_its_intervals():
    m = analytic_p1()
    m.tau = m.tau.copy()
    m.tau[40, 1] += 2.0  # 2 N more thrust at one sample: it acts over the two intervals around it
    r = replay(m.model_xml, m)
    # each interval starts from the true state: the extra force rises 0 → 2 N over interval 39
    # (Δz = ∫ (h − s) f(s) ds = 2 h²/6) and falls 2 → 0 N over interval 40 (Δz = 2 h²/3), h = 0.01 s, 1 kg
    assert r["interval"] == 40 and r["dof"] == "z"
    assert r["max_defect"] == pytest.approx(2 * 0.01**2 / 3, rel=1e-3)
    moved = float(np.diff(p1_position(np.array([0.40, 0.41]))[:, 0])[0])  # x, the interval's largest move
    assert r["max_relative_defect"] == pytest.approx(r["max_defect"] / moved, rel=1e-3)


def test_a_far_jump_does_not_replay(tmp_path):
    """Luxo asked to jump 10 m in a 0.3 s flight on 40 steps: the discrete equations hold at the
    samples, but between them the lamp would have to move as no force makes it."""
    text = (EXAMPLES / "luxo-jump.toml").read_text()
    assert "pose = [0.5, 0.0, 0.0, 0.4, -0.9, 0.6]" in text
    import tomllib

    task = parse_scene(tomllib.loads(text.replace("pose = [0.5, 0.0, 0.0", "pose = [10.0, 0.0, 0.0")))
    motion = task.with_steps(40).solve(max_iterations=400)
    r = motion.summary["replay"]
    assert r["max_relative_defect"] > 1.0, r  # lands more than its own displacement away
    motion.save(tmp_path / "far", viewer=False)
    saved = json.loads((tmp_path / "far" / "summary.json").read_text())["replay"]
    assert saved["interval"] == r["interval"] and saved["max_defect"] == pytest.approx(r["max_defect"])


def test_a_motion_that_blows_up_is_infinitely_off_and_says_where():
    m = analytic_p1()
    m.tau = m.tau.copy()
    m.tau[70, 0] = 1e30  # MuJoCo's integration cannot survive this interval's force
    r = replay(m.model_xml, m)
    assert r["max_relative_defect"] == float("inf") and r["interval"] == 69
    m = analytic_p1()
    m.q = m.q.copy()
    m.q[50] = np.nan  # a diverged solve's last iterate
    r = replay(m.model_xml, m)
    assert r["max_defect"] == float("inf") and r["interval"] == 49


@pytest.mark.parametrize("between,defect", [("quadratic", 0.0), ("linear", 12 * 0.1**4 / 12)])
def test_forces_run_between_the_samples_as_the_representation_says(between, defect):
    """One Hermite–Simpson step (knot, midpoint, knot, h = 0.2 s) of a 1 kg particle pushed along
    x by f = 12 t² N: x = t⁴. Replayed with the parabola through the three samples' forces (as
    Simpson's rule integrates them) both intervals land on x(t) but for the substeps' own error;
    with the forces joined linearly, f = 1.2 t in the first, it overshoots by
    ∫₀ᵃ (a − s)(1.2 s − 12 s²) ds = 1.2 a³/6 − a⁴ = 1e-4 m (a = 0.1 s)."""
    t = np.array([0.0, 0.1, 0.2])
    p = st.characters.particle()
    zero = np.zeros(3)
    m = Motion(
        t=t,
        q=np.stack([t**4, zero], axis=1),
        qd=np.stack([4 * t**3, zero], axis=1),
        qdd=np.stack([12 * t**2, zero], axis=1),
        tau=np.stack([12 * t**2, np.full(3, G)], axis=1),  # z: the weight held
        coord_names=np.array(p.coord_names),
        dof_names=np.array(p.dof_names),
        summary={"status": "solved", "forces_between_samples": between},
        model_xml=to_mjcf(p),
    )
    r = replay(m.model_xml, m)
    if defect:
        assert r["interval"] == 0 and r["dof"] == "x"
        assert r["max_defect"] == pytest.approx(defect, rel=0.01)  # (the substeps' error: 2.5e-7 m)
    else:  # each substep holds its midpoint's force: dt²/12 (f(t₁) − f(t₀)) − dt² a²/2 = 6.25e-7 m at most
        assert r["max_defect"] < 1e-6
