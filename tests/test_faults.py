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
