"""Faults around a solve (issue 20): Ctrl-C and SIGTERM, the output folder (a bad -o, one writer,
one whole result, a solved result kept), bad files, sizes, non-finite numbers."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

EXE = [sys.executable, "-m", "spacetime.cli.main"]


def run(*args, cwd=None, timeout=300):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.run([*EXE, *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout)


def start(*args):
    """A solve whose stderr is read line by line (the per-iteration log: stderr is a pipe)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [*EXE, *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        # a test runner may start its children with SIGINT ignored; the command must see it
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def wait_for_iteration(p, k: int) -> list[str]:
    """Read the solve's stderr until its log shows iteration k; the lines read."""
    lines = []
    while True:
        line = p.stderr.readline()
        assert line, f"the solve ended before iteration {k}: {''.join(lines)}"
        lines.append(line)
        head = line.split()
        if head and head[0].isdigit() and int(head[0]) >= k:
            return lines


def summary(folder):
    return json.loads((folder / "summary.json").read_text())


# ----------------------------------------------------------------------- Ctrl-C and SIGTERM
@pytest.mark.parametrize(
    "solver,sig,code",
    [("ipopt", signal.SIGINT, 130), ("stage-ip", signal.SIGTERM, 143)],
)
def test_a_signal_stops_the_solve_keeps_the_solved_result_and_saves_the_iterate(tmp_path, solver, sig, code):
    out = tmp_path / "res"
    assert run("solve", "particle", "-o", out, "--no-viewer").returncode == 0
    good = (out / "motion.npz").read_bytes()
    p = start("solve", "luxo-jump", "--solver", solver, "--refinements", "0", "-o", out)
    wait_for_iteration(p, 5)
    t0 = time.perf_counter()
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    seconds = time.perf_counter() - t0
    assert p.returncode == code, err
    assert seconds < 10, seconds  # (the figure, ≤ 1 s, is measured by the bench, not here)
    assert "Traceback" not in err
    name = "Ctrl-C" if sig == signal.SIGINT else "SIGTERM"
    last = [ln for ln in err.splitlines() if ln.startswith("interrupted")]
    assert len(last) == 1 and name in last[0] and str(out) + ".interrupted" in last[0], err
    # the solved particle stays as it was; the interrupted iterate went beside it
    assert summary(out)["status"] == "solved" and (out / "motion.npz").read_bytes() == good
    s = summary(tmp_path / "res.interrupted")
    assert s["status"] == "interrupted" and s["signal"] == signal.Signals(sig).name
    assert s["task"] == "luxo-jump" and s["solver"] == solver and s["iterations"] >= 5
    data = np.load(tmp_path / "res.interrupted" / "motion.npz")
    assert data["q"].shape == (101, 6) and np.all(np.isfinite(data["q"]))
    # and the iterate is the solver's own: its objective is the one its log's last row shows
    assert s["log"][-1]["objective"] == pytest.approx(s["objective"], rel=1e-9)
    assert not list(tmp_path.glob(".res*")), "no temporary folder or lock stays behind"


def test_replace_lets_an_interrupted_result_replace_a_solved_one(tmp_path):
    out = tmp_path / "res"
    assert run("solve", "particle", "-o", out, "--no-viewer").returncode == 0
    p = start("solve", "luxo-jump", "--refinements", "0", "-o", out, "--replace")
    wait_for_iteration(p, 3)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert summary(out)["status"] == "interrupted" and not (tmp_path / "res.interrupted").exists()


# ----------------------------------------------------------------------------- the output folder
def test_a_bad_output_folder_is_refused_before_the_solve(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for bad in (afile / "sub", afile, "/proc/x"):
        t0 = time.perf_counter()
        r = run("solve", "arm3-reach", "-o", bad)
        assert r.returncode == 2, r.stderr
        assert r.stderr.startswith("error: -o:") and "Traceback" not in r.stderr, r.stderr
        assert time.perf_counter() - t0 < 30  # not after a solve (arm3-reach's takes 44 iterations)
        assert "iter" not in r.stderr
    assert "is inside a file" in run("solve", "particle", "-o", afile / "sub").stderr
    # a folder of something else is never replaced by a result
    other = tmp_path / "docs"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    r = run("solve", "particle", "-o", other)
    assert r.returncode == 2 and "holds no spacetime result" in r.stderr and "notes.txt" in r.stderr
    assert (other / "notes.txt").read_text() == "mine"


def test_one_writer_at_a_time_and_a_stale_lock_is_taken_over(tmp_path):
    out = tmp_path / "res"
    lock = tmp_path / ".res.lock"
    holder = subprocess.Popen(["sleep", "60"])
    try:
        lock.write_text(f"{holder.pid} 2026-12-20 00:00:00\n")
        r = run("solve", "particle", "-o", out)
        assert r.returncode == 2, r.stderr
        assert f"pid {holder.pid}" in r.stderr and "another spacetime process" in r.stderr
        assert not out.exists()
    finally:
        holder.kill()
        holder.wait()
    r = run("solve", "particle", "-o", out)  # its owner is gone: the lock is stale
    assert r.returncode == 0, r.stderr
    assert summary(out)["status"] == "solved" and not lock.exists()


def test_two_solves_into_one_folder_at_once(tmp_path):
    out = tmp_path / "res"
    p = start("solve", "luxo-jump", "--refinements", "0", "-o", out)
    wait_for_iteration(p, 1)
    r = run("solve", "particle", "-o", out)
    assert r.returncode == 2 and f"pid {p.pid}" in r.stderr, r.stderr
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)
    assert summary(out)["task"] == "luxo-jump"


def test_a_result_replaces_its_folder_whole(tmp_path):
    out = tmp_path / "res"
    assert run("solve", "particle", "-o", out).returncode == 0
    assert (out / "viewer.html").exists()
    (out / "plots").mkdir()
    (out / "plots" / "old.png").write_bytes(b"png")
    r = run("solve", "particle-waypoint", "-o", out, "--no-viewer")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["model.xml", "motion.npz", "summary.json", "task.toml"]
    assert summary(out)["task"] == "particle-waypoint"


def test_a_failed_write_leaves_the_old_folder_as_it_was(tmp_path):
    from spacetime.results import folder

    out = tmp_path / "res"
    out.mkdir()
    (out / "summary.json").write_text('{"status": "solved"}')

    def fill(into):
        (into / "motion.npz").write_bytes(b"half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        folder.replace(out, fill)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]
    assert (out / "summary.json").read_text() == '{"status": "solved"}'


# --------------------------------------------------------------------------------- bad files
@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("good") / "particle"
    assert run("solve", "particle", "-o", out).returncode == 0
    return out


def _damage(solved, tmp_path, name, how):
    import shutil

    d = tmp_path / name
    shutil.copytree(solved, d)
    how(d)
    return d


DAMAGES = {
    "truncated npz": lambda d: (d / "motion.npz").write_bytes((d / "motion.npz").read_bytes()[:1000]),
    "garbage npz": lambda d: (d / "motion.npz").write_bytes(bytes(range(256)) * 12),
    "empty npz": lambda d: (d / "motion.npz").write_bytes(b""),
    "flipped bytes in npz": lambda d: (d / "motion.npz").write_bytes(
        (
            lambda b: (
                b[: len(b) // 3] + bytes(x ^ 0x5A for x in b[len(b) // 3 : len(b) // 3 + 200]) + b[len(b) // 3 + 200 :]
            )
        )((d / "motion.npz").read_bytes())
    ),
    "invalid summary": lambda d: (d / "summary.json").write_text('{"status": '),
    "summary without status": lambda d: (d / "summary.json").write_text("[1, 2]"),
    "broken model": lambda d: (d / "model.xml").write_text("<mujoco><worldbody>"),
    "model not UTF-8": lambda d: (d / "model.xml").write_bytes(b"\xff\xfe<mujoco/>"),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_result_is_refused_in_one_line_by_every_reader(solved, tmp_path, damage):
    d = _damage(solved, tmp_path, "d", DAMAGES[damage])
    (d / "viewer.html").unlink()  # (so that view must read the motion)
    for args in (["check", d], ["view", d, "--no-browser"], ["plot", d], ["export", d, "-f", "csv"]):
        r = run(*args)
        assert r.returncode == 2, (damage, args, r.stderr)
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, (damage, args, r.stderr)
        assert r.stderr.startswith("error: ") and str(d) in r.stderr or "model.xml" in r.stderr, r.stderr


def test_a_motion_with_the_wrong_shapes_is_refused(solved, tmp_path):
    def short_q(d):
        data = dict(np.load(d / "motion.npz"))
        data["q"] = data["q"][:5]
        np.savez(d / "motion.npz", **data)

    d = _damage(solved, tmp_path, "s", short_q)
    r = run("check", d)
    assert r.returncode == 2 and "its q has shape (5, 2)" in r.stderr, r.stderr


def test_a_scene_that_is_not_text_is_refused(tmp_path):
    f = tmp_path / "b.toml"
    f.write_bytes(bytes([0xDA, 0x00, 0xFF]) * 1000)
    r = run("solve", f)
    assert r.returncode == 2 and "is not UTF-8 text (byte 0xda at offset 0)" in r.stderr, r.stderr


def test_bad_export_and_view_options(solved, tmp_path):
    cases = [
        (["export", solved, "-f", "csv", "--fps", "inf"], "--fps: must be a finite number"),
        (["export", solved, "-f", "csv", "--fps", "nan"], "--fps: must be a finite number"),
        (["export", solved, "-f", "csv", "--fps", "-3"], "--fps: must be a finite number"),
        (["export", solved, "-o", tmp_path, "-f", "csv"], "is a folder"),
        (["export", solved, "-f", "csv", "-o", tmp_path / "x.glb"], "names a .glb file but --format is 'csv'"),
        (["export", solved, "-f", "csv", "--fps", "1e12"], "frames would write about"),
        (["view", solved, "--serve", "--port", "99999"], "--port: must be 0"),
        (["solve", "particle", "--max-iterations", "-1"], "--max-iterations: must be at least 1"),
        (["solve", "particle", "--max-iterations", "0"], "--max-iterations: must be at least 1"),
    ]
    for args, why in cases:
        r = run(*args)
        assert r.returncode == 2 and why in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)
    assert not (tmp_path / "x.glb").exists() and not list(solved.glob("*.csv"))


def test_an_export_estimate_matches_the_file_and_nothing_partial_stays(solved, tmp_path):
    """The size guard's estimate (the first samples written, scaled) against the file written."""
    import spacetime as st
    from spacetime.io.export import estimate, frames_at, resample

    m = st.Motion.load(solved)
    for fmt in ("glb", "bvh", "csv"):
        frames, size, _ = estimate(m, fmt, 1000.0)
        assert frames == frames_at(m, 1000.0) == resample(m, 1000.0).t.size
        path = m.export(tmp_path / f"m.{fmt}", fps=1000.0)
        assert size == pytest.approx(path.stat().st_size, rel=0.1), fmt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.bvh", "m.csv", "m.glb"]


def test_a_file_written_whole_keeps_the_old_one_when_its_writer_fails(tmp_path):
    from spacetime.core.files import write_text_whole, write_whole

    f = tmp_path / "table.csv"
    write_text_whole(f, "old\n")

    def half_then_fail(tmp):
        tmp.write_text("ne")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        write_whole(f, half_then_fail)
    assert f.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["table.csv"]
    write_whole(f, lambda tmp: tmp.write_text("new\n"))
    assert f.read_text() == "new\n" and [p.name for p in tmp_path.iterdir()] == ["table.csv"]


# ------------------------------------------------------------------------ scenes' small faults
def _scene(tmp_path, base: str, edit) -> str:
    from spacetime.io.scene import EXAMPLES

    text = edit((EXAMPLES / f"{base}.toml").read_text())
    f = tmp_path / f"{base}-edited.toml"
    f.write_text(text)
    return f


def test_true_or_false_is_no_number(tmp_path):
    for old, new, field in [
        ("duration = 1.0", "duration = true", "time.duration"),
        ("steps = 100", "steps = true", "time.steps"),
        ('name = "fuel"', 'name = "fuel"\nweight = true', "objective[0].weight"),
        ("mass = 1.0", "mass = false", "character.mass"),
    ]:
        r = run("solve", _scene(tmp_path, "particle", lambda t, o=old, n=new: t.replace(o, n, 1)), "-o", tmp_path / "o")
        assert r.returncode == 2 and f"{field}: should be a number, not true or false" in r.stderr, r.stderr


def test_a_zero_quaternion_is_refused_at_the_scene(tmp_path):
    f = _scene(tmp_path, "humanoid-jump", lambda t: t.replace("0.972228, 1, 0, 0, 0, 1", "0.972228, 1, 0, 0, 0, 0", 1))
    t0 = time.perf_counter()
    r = run("solve", f)
    assert r.returncode == 2 and time.perf_counter() - t0 < 30
    assert "constraint[0].pose: the quaternion (lumbar_qw, lumbar_qx, lumbar_qy, lumbar_qz)" in r.stderr, r.stderr
    assert "has length 0" in r.stderr


def test_a_quaternion_typed_to_a_few_digits_is_normalized():
    import spacetime as st

    h = st.characters.humanoid()
    task = st.Task(h, duration=1.0, steps=10)
    pose = np.zeros(h.nq)
    for sl in h.quaternion_slices():
        pose[sl.start] = 1.0
    pose[h.coord_names.index("shoulder_left_qw")] = 0.707
    pose[h.coord_names.index("shoulder_left_qz")] = 0.707
    task.at(0.0).pose(pose)
    c = task.poses[0].coords
    q = [c[h.coord_names.index(f"shoulder_left_q{a}")] for a in "wxyz"]
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12) and q[0] == pytest.approx(np.sqrt(0.5))


def test_repeated_constraints_merge_and_conflicting_ones_are_refused(tmp_path):
    extra = "\n[[constraint]]\nat = 0.5\npose = { x = 0.5 }\n"
    r = run("solve", _scene(tmp_path, "particle", lambda t: t + extra * 300), "-o", tmp_path / "o")
    assert r.returncode == 0, r.stderr  # (IPOPT: Not_Enough_Degrees_Of_Freedom before)
    s = summary(tmp_path / "o")
    assert s["constraints"] < 1000
    clash = extra + "\n[[constraint]]\nat = 0.5\npose = { x = 0.6 }\n"
    r = run("solve", _scene(tmp_path, "particle", lambda t: t + clash), "-o", tmp_path / "o2")
    assert r.returncode == 2, r.stderr
    assert "the coordinate x at t = 0.5 s is prescribed twice, as 0.5 (constraint[2]) and as 0.6" in r.stderr


def test_an_infeasible_solve_names_the_constraint_and_the_time(tmp_path):
    extra = '\n[[constraint]]\nat = 0.5\npose = { x = 0.5 }\n[[bound]]\ncoordinate = "x"\nupper = 0.3\n'
    r = run("solve", _scene(tmp_path, "particle", lambda t: t + extra), "-o", tmp_path / "o", "--refinements", "0")
    assert r.returncode == 1
    reason = summary(tmp_path / "o")["reason"]
    assert "largest at the pose@" in reason and "constraint near t = " in reason, reason


def test_only_the_motion_returned_is_diagnosed(monkeypatch):
    """A failed stage that is only the next stage's start (the coarse grid's, the attempt without
    root residuals and the one with them, each cut off at 4 iterations) is not run through phase
    1; the motion returned is, once."""
    import spacetime as st
    from spacetime.pipeline import result

    calls = []
    real = result.least_violation
    monkeypatch.setattr(result, "least_violation", lambda *a, **k: calls.append(a[0].K) or real(*a, **k))
    m = st.load_scene("luxo-jump").with_steps(200).solve(representation="fd", max_iterations=4, refinements=0)
    stages = m.summary["continuation"]
    assert stages[0]["stage"].startswith("coarse grid") and len(stages) == 3, stages
    assert all(c["status"] == "iteration_limit" for c in stages), stages
    assert m.status == "iteration_limit" and "diagnosis_seconds" in m.summary
    assert calls == [m.summary["steps"] + 1], calls  # one phase 1, on the 200-step problem's samples


def test_a_frictionless_floor(tmp_path):
    """μ = 0: the held points get no tangential force (exactly zero in motion.npz), and MuJoCo's
    inverse dynamics agree that the lamp's hop in place needs none: its x row (the horizontal
    momentum's rate) holds with the normal forces alone."""
    from spacetime.results import Motion
    from spacetime.results.check import mujoco_residuals

    f = _scene(
        tmp_path,
        "luxo-jump",
        lambda t: t.replace("friction = 1.0", "friction = 0.0").replace(
            "pose = [0.5, 0.0, 0.0, 0.4, -0.9, 0.6]", "pose = [0.0, 0.0, 0.0, 0.4, -0.9, 0.6]"
        ),
    )
    out = tmp_path / "hop"
    r = run("solve", f, "--steps", "50", "--refinements", "0", "-o", out)
    assert r.returncode in (0, 1), r.stderr
    m = Motion.load(out)
    assert m.summary["max_constraint_violation"] < 1e-6 and m.summary["max_dynamics_residual"] < 1e-6
    assert np.all(m.contact_force[..., 0] == 0.0) and m.contact_force[..., 2].max() > 1.0
    assert mujoco_residuals(m.model_xml, m)["max_dynamics_residual"] < 1e-6
    bad = _scene(tmp_path, "luxo-jump", lambda t: t.replace("friction = 1.0", "friction = -1.0", 1))
    r = run("solve", bad)
    assert r.returncode == 2 and "contact[0].friction" in r.stderr, r.stderr


def test_non_finite_numbers_are_written_as_null(tmp_path):
    from spacetime.results import Motion

    K = 3
    m = Motion(
        t=np.linspace(0, 1, K),
        q=np.zeros((K, 1)),
        qd=np.zeros((K, 1)),
        qdd=np.zeros((K, 1)),
        tau=np.zeros((K, 1)),
        coord_names=np.array(["x"]),
        dof_names=np.array(["x"]),
        summary={
            "status": "not_converged",
            "objective": float("nan"),
            "max_dynamics_residual": float("inf"),
            "iterations": 1,
            "solver": "ipopt",
            "log": [{"inf_du": np.float64("nan")}],
        },
    )
    m.write_data(tmp_path)
    s = json.loads((tmp_path / "summary.json").read_text())  # strict JSON: NaN would not parse in a browser
    assert s["objective"] is None and s["max_dynamics_residual"] is None and s["log"][0]["inf_du"] is None
    assert Motion.load(tmp_path).summary["objective"] is None


# ------------------------------------------------------------------------------------- sizes
def test_a_solve_that_cannot_fit_in_memory_is_refused_before_it_is_built(tmp_path):
    t0 = time.perf_counter()
    r = run("solve", "particle", "--steps", "10000000", "-o", tmp_path / "big")
    assert r.returncode == 2 and time.perf_counter() - t0 < 30, r.stderr
    assert "steps: 10,000,000 steps of particle on fd need about" in r.stderr and "is available" in r.stderr
    assert "--no-memory-check" in r.stderr and not (tmp_path / "big").exists()


@pytest.mark.parametrize("scene,steps,rep", [("particle", 20000, "fd"), ("luxo-jump", 1000, "hermite-simpson")])
def test_the_memory_estimate_is_above_what_a_solve_takes(scene, steps, rep):
    """The estimate against the peak memory a real solve reaches (its own process, two iterations)."""
    from spacetime.io.scene import load_scene
    from spacetime.pipeline.size import estimate_bytes

    # the peak of this process image (VmHWM; ru_maxrss would carry the forking test runner's over exec)
    code = (
        "import spacetime as st\n"
        "from spacetime.io.scene import load_scene\n"
        "def peak():\n"
        "    return next(int(x.split()[1]) for x in open('/proc/self/status') if x.startswith('VmHWM:'))\n"
        f"t = load_scene({scene!r}).with_steps({steps})\n"
        "base = peak()\n"
        f"t.solve(representation={rep!r}, refinements=0, max_iterations=2, refine=False, residuals=False)\n"
        "print(1024 * (peak() - base))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    used = int(r.stdout.split()[-1])
    est = estimate_bytes(load_scene(scene), rep, steps)
    assert used < est < 4 * used, (used, est)
