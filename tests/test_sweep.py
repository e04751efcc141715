"""Sweeps (`spacetime sweep`, `spacetime.sweeps`): the points against P1's analytic optimum, the
table read back from its files, continuation, workers, a kill and a resume, a Ctrl-C, a time
limit, the input errors, and the gallery in a browser."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import spacetime as st
from spacetime.results import Motion
from spacetime.sweeps.axes import Axis, SweepError, make_axes, parse_vary, point_scene, points
from spacetime.sweeps.plan import plan

G = 9.81
SPACETIME = [sys.executable, "-m", "spacetime.cli.main"]
# P1 with the goal x = d and the mass m varied: J* = m² (12 d² / T³ + g² T), T = 1 (docs/problems.md)
PARTICLE = ["particle", "--vary", "constraint[1].pose.x=0.5:1.5:3", "--vary", "character.mass=1,2", "--no-viewer"]


def j_star(d, m):
    return m**2 * (12 * d**2 + G**2)


def sweep(*args, check=True, timeout=600, **kw):
    p = subprocess.run([*SPACETIME, "sweep", *args], capture_output=True, text=True, timeout=timeout, **kw)
    if check:
        assert p.returncode in (0, 1), p.stderr
    return p


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# ---------------------------------------------------------------- definitions
def test_vary_specs():
    assert parse_vary("time.duration=1:2:5") == ("time.duration", (1.0, 1.25, 1.5, 1.75, 2.0))
    assert parse_vary("objective[0].weight=0.1,1,10") == ("objective[0].weight", (0.1, 1.0, 10.0))
    assert parse_vary("solver.name=ipopt,fatrop") == ("solver.name", ("ipopt", "fatrop"))
    for bad, said in [
        ("time.duration", "KEY=START:STOP:COUNT"),
        ("time.duration=1:2", "START:STOP:COUNT"),
        ("time.duration=1:2:0", "at least 1"),
        ("time.duration=1:x:3", "STOP 'x' is not a number"),
        ("time.duration=1,,2", "empty value"),
        ("time.duration=1,ipopt", "mixes numbers and names"),
    ]:
        with pytest.raises(SweepError, match=said):
            parse_vary(bad)


def test_keys_resolve_on_the_scene():
    data = {
        "time": {"duration": 1.0, "steps": 100},
        "constraint": [{"at": 0.0, "pose": [0.0, 0.0, 0.4]}, {"at": 1.0, "pose": [0.5, 0.0, 0.4]}],
        "character": {"builtin": "luxo"},
    }
    names = ["x", "z", "phi"]
    (a,) = make_axes(data, [("constraint[1].pose.x", (0.2, 0.3))], names)
    assert a.path == ("constraint", 1, "pose", 0)
    (b,) = make_axes(data, [("character.head_mass", (0.5, 1.0))], names)  # a field at its default
    assert b.path == ("character", "head_mass")
    (c,) = make_axes(data, [("time.steps", (50.0, 100.0))], names)
    assert c.values == (50, 100) and all(isinstance(v, int) for v in c.values)
    # a body's mass factor, where the scene has no mass_scale table yet: the point's scene gets one
    (m,) = make_axes(data, [("character.mass_scale.head", (1.0, 2.0))], names)
    assert m.path == ("character", "mass_scale", "head")
    assert point_scene(data, [m], (2.0,))["character"]["mass_scale"] == {"head": 2.0}
    assert "mass_scale" not in data["character"]  # the base scene untouched
    for key, values, said in [
        ("constraint[2].at", (1.0,), "has 2 entries"),
        ("constraint[1].pose.w", (1.0,), "no coordinate 'w'"),
        ("constraint[1].pose", (1.0,), "is an array, not one value"),
        ("time.steps", (50.5,), "whole number"),
        ("timing.duration", (1.0,), "no timing"),
        ("time.duration[0]", (1.0,), "not an array"),
        ("character.mass_scal.head", (1.0,), "no character.mass_scal"),
    ]:
        with pytest.raises(SweepError, match=said):
            make_axes(data, [(key, values)], names)
    with pytest.raises(SweepError, match="vary each value once"):
        make_axes(data, [("constraint[1].pose.x", (1.0,)), ("constraint[1].pose[0]", (2.0,))], names)


def test_grid_and_zip_points():
    axes = [Axis("a", ("a",), (1.0, 2.0)), Axis("b", ("b",), (10.0, 20.0, 30.0))]
    grid = points(axes, "grid")
    assert [v for _, v in grid] == [(a, b) for a in (1.0, 2.0) for b in (10.0, 20.0, 30.0)]
    with pytest.raises(SweepError, match="one length"):
        points(axes, "zip")
    same = [axes[0], Axis("c", ("c",), (5.0, 6.0))]
    assert [v for _, v in points(same, "zip")] == [(1.0, 5.0), (2.0, 6.0)]


def test_plan_starts_every_point_from_an_adjacent_one():
    one = plan([(i,) for i in range(21)], [True], "grid", roots=1)
    assert one.roots == [10]  # the centre: both sides can run at once
    for i, p in enumerate(one.parent):
        assert p is None or abs(p - i) == 1
    two = plan([(i,) for i in range(40)], [True], "grid", roots=2)
    lo, hi = sorted(two.roots)  # the centres of the halves
    assert 9 <= lo <= 10 and 29 <= hi <= 30
    depth = [0] * 40
    for i in two.order:
        depth[i] = 0 if two.parent[i] is None else depth[two.parent[i]] + 1
    assert max(depth) <= 11
    # a name axis splits the grid: each solver's points start from their own cold root
    g = [(i, j) for i in range(3) for j in range(2)]
    split = plan(g, [True, False], "grid", roots=1)
    assert len(split.roots) == 2 and {g[r][1] for r in split.roots} == {0, 1}
    for i, p in enumerate(split.parent):
        assert p is None or (g[p][1] == g[i][1] and abs(g[p][0] - g[i][0]) == 1)


def test_an_idle_worker_splits_the_longest_branch():
    """19 points, one root (9): one side has run to its end while the other is at its first point;
    an idle worker then takes the waiting point whose branch is nearest half of that side's waiting
    points and starts it from the root (the nearest finished point before it), never cold."""
    from spacetime.sweeps.run import STEAL_MIN, steal

    pl = plan([(i,) for i in range(19)], [True], "grid", roots=1)
    assert pl.roots == [9]
    far: dict = {}
    assert steal(pl, {9}, {}, far) is None  # the root alone in flight: nothing finished to start from
    done = {i: {"status": "solved"} for i in range(0, 10)}  # the root and its lower side finished
    submitted = set(done) | {10}  # 10 in flight, 11 … 18 (8 points) waiting behind it
    assert steal(pl, submitted, done, far) == 15 and far == {15: 9}  # 15 … 18: half of the 8
    assert 15 not in pl.children[14] and pl.parent[15] == 14 and pl.children[15] == [16]
    submitted.add(15)
    # 11 … 14 wait behind 10 (STEAL_MIN of them: split again, from the root), 16 … 18 behind 15
    # (fewer: left whole)
    assert STEAL_MIN == 4
    assert steal(pl, submitted, done, far) == 13 and far[13] == 9
    submitted.add(13)
    assert steal(pl, submitted, done, far) is None
    # a long chain (1 499 waiting behind one point in flight): split in its middle, from the root
    long = plan([(i,) for i in range(3001)], [True], "grid", roots=1)
    done = {i: {"status": "solved"} for i in range(1501)}
    assert long.roots == [1500] and steal(long, set(done) | {1501}, done, far := {}) == 2251 and far == {2251: 1500}
    # a failed root is no start: nothing is stolen then
    assert (
        steal(
            plan([(i,) for i in range(19)], [True], "grid", roots=1),
            {*range(10), 10},
            {9: {"status": "infeasible"}},
            {},
        )
        is None
    )


# ---------------------------------------------------------------- a sweep, its files
@pytest.fixture(scope="module")
def particle_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "p1"
    p = sweep(*PARTICLE, "-o", str(out))
    assert p.returncode == 0, p.stderr
    return out, p


def test_points_reach_the_analytic_optimum(particle_sweep):
    out, p = particle_sweep
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == 6
    for r in rows:
        d, m = float(r["constraint[1].pose.x"]), float(r["character.mass"])
        assert r["status"] == "solved" and r["check"] == "passed" and r["replays"] == "true"
        assert float(r["objective"]) == pytest.approx(j_star(d, m), rel=2e-3)
        assert float(r["objective.fuel"]) == pytest.approx(float(r["objective"]))
        motion = Motion.load(out / r["folder"])  # each point's folder as `spacetime solve` writes it
        assert motion.q[-1, 0] == pytest.approx(d, abs=1e-8)
        assert json.loads((out / r["folder"] / "summary.json").read_text())["status"] == "solved"
        assert (out / r["folder"] / "task.toml").is_file()
        assert st.load_scene(out / r["folder"] / "task.toml").character.mass == pytest.approx(m)
    starts = [r["start"] for r in rows]
    assert starts.count("cold") == 1  # the centre; every other point from an adjacent solved one
    assert "6 solved" in p.stderr and "index.html" in p.stderr


def test_table_files_agree(particle_sweep):
    pd = pytest.importorskip("pandas")
    out, _ = particle_sweep
    a = pd.read_csv(out / "sweep.csv")
    b = pd.read_parquet(out / "sweep.parquet")
    assert list(a.columns) == list(b.columns)
    np.testing.assert_allclose(a["objective"], b["objective"], rtol=1e-15)
    assert list(a["status"]) == list(b["status"])
    rows = {json.loads(f.read_text())["point"]: json.loads(f.read_text()) for f in (out / "rows").glob("*.json")}
    np.testing.assert_allclose(a["objective"], [rows[i]["objective"] for i in a["point"]], rtol=1e-15)


def test_python_sweep_returns_the_table(tmp_path):
    def particle_task(d, m=1.0):
        p = st.characters.particle(mass=m)
        task = st.Task(p, duration=1.0, steps=50)
        task.at(0.0).pose([0.0, 0.0], velocity=0)
        task.at(1.0).pose([d, 0.0], velocity=0)
        task.minimize(st.effort(), name="fuel")
        return task

    # Hermite–Simpson: P1's optimal path is a cubic, which its interval polynomials hold exactly
    opts = {"out": tmp_path / "api", "viewer": False, "representation": "hermite-simpson"}
    table = st.sweep(particle_task, {"d": [0.5, 1.0], "m": [2.0]}, **opts)
    rows = table.to_dict("records") if hasattr(table, "to_dict") else table
    assert [r["d"] for r in rows] == [0.5, 1.0]
    for r in rows:
        assert r["status"] == "solved"
        assert r["objective"] == pytest.approx(j_star(r["d"], r["m"]), rel=1e-6)
        assert r["representation"] == "hermite-simpson" and r["check"] == "passed"
    cold = [i for i, r in enumerate(rows) if r["start"] == "cold"]
    assert len(cold) == 1 and rows[1 - cold[0]]["start"] == rows[cold[0]]["folder"]  # one from the other
    with pytest.raises(SweepError, match="holds a sweep"):
        st.sweep(particle_task, {"d": [0.5, 1.0], "m": [2.0]}, **opts)
    cold = st.sweep(
        particle_task, {"d": [0.5, 1.0], "m": [2.0]}, **(opts | {"out": tmp_path / "cold"}), continuation=False
    )
    assert list(cold["start"] if hasattr(cold, "to_dict") else [r["start"] for r in cold]) == ["cold", "cold"]


def _landings_warm_and_cold(tmp_path, refinements: int) -> tuple[list[dict], list[dict]]:
    """luxo-jump's landing at 0.46, 0.5 and 0.54 m on 40 fd steps, swept with continuation and
    without: the two tables."""
    args = ["luxo-jump", "--vary", "constraint[1].pose.x=0.46,0.5,0.54", "--steps", "40", "--representation", "fd"]
    args += ["--refinements", str(refinements), "--no-viewer", "--no-check"]
    sweep(*args, "-o", str(tmp_path / "w"))
    sweep(*args, "--no-continuation", "-o", str(tmp_path / "c"))
    return read_csv(tmp_path / "w" / "sweep.csv"), read_csv(tmp_path / "c" / "sweep.csv")


def test_continuation_cuts_iterations(tmp_path):
    # luxo-jump's landing 4 cm apart (on 40 finite-difference steps, the grid kept): from a solved
    # neighbour each point needs fewer iterations, to the optimum a cold start finds by itself
    warm, cold = _landings_warm_and_cold(tmp_path, refinements=0)
    assert [r["start"] for r in cold] == ["cold"] * 3
    assert [r["start"] for r in warm] == ["p001", "cold", "p001"]
    for w, c in zip(warm, cold):
        assert w["status"] == c["status"]
        assert float(w["objective"]) == pytest.approx(float(c["objective"]), rel=1e-6)
        if w["start"] != "cold":
            assert int(w["iterations"]) < 0.6 * int(c["iterations"])


def test_a_neighbour_that_does_not_replay_starts_the_point_on_its_own_grid(tmp_path):
    # fd on 40 steps, refined once to 80: luxo-jump's motion replays on neither, so every neighbour
    # is "unresolved". A point then runs its own solve (40 steps, then 80) from the neighbour's
    # motion resampled onto 40 steps, not on the neighbour's 80: it ends on the grid a cold solve
    # ends on, in fewer iterations, at an optimum within 1 % of a cold start's (fd's landscape has
    # several here: 75.21 against 74.58 at 0.46 m, 92.46 against 92.66 at 0.54 m, measured)
    warm, cold = _landings_warm_and_cold(tmp_path, refinements=1)
    assert [r["status"] for r in cold] == ["unresolved"] * 3 and [r["steps"] for r in cold] == ["80"] * 3
    said = "p001, resampled onto 40 steps (its motion did not replay on 80 steps)"
    assert [r["start"] for r in warm] == [said, "cold", said]
    for w, c in zip(warm, cold):
        assert (w["status"], w["steps"]) == (c["status"], c["steps"])
        assert float(w["objective"]) == pytest.approx(float(c["objective"]), rel=1e-2)
        if w["start"] != "cold":
            assert int(w["iterations"]) < int(c["iterations"])


def test_a_start_on_the_neighbours_grid_refines_no_further_than_a_cold_solve():
    # luxo-jump's cold solve (auto, 100 steps, 3 refinements) goes fd 100, Hermite–Simpson 100,
    # then 200, then 400 (the sweep's points at 0.85 m and beyond, measured): a point started on
    # its neighbour's Hermite–Simpson grid has that many fewer refinements left (3 as shipped; the
    # tests' default is 0)
    from spacetime.sweeps.point import Job, _on_the_neighbours_grid

    task = st.load_scene("luxo-jump")
    job = Job(0, {}, "", "p", {})
    for steps, left in [(100, 2), (200, 1), (400, 0), (800, 0)]:
        t, opts = _on_the_neighbours_grid(
            job,
            task,
            {"representation": "auto", "refinements": 3},
            {"steps": steps, "representation": "hermite-simpson"},
        )
        assert (t.steps, opts["representation"], opts["refinements"]) == (steps, "hermite-simpson", left)
    t, opts = _on_the_neighbours_grid(
        job, task, {"representation": "auto", "refinements": 5}, {"steps": 200, "representation": "hermite-simpson"}
    )
    assert opts["refinements"] == 3
    t, opts = _on_the_neighbours_grid(job, task, {"representation": "fd"}, {"steps": 100, "representation": "fd"})
    assert t.steps == 100 and "refinements" not in opts  # the point's own first grid: nothing used
    own = Job(0, {}, "", "p", {}, own_steps=True)  # the sweep varies the steps: the point keeps its own
    t, opts = _on_the_neighbours_grid(
        own, task, {"representation": "auto", "refinements": 3}, {"steps": 400, "representation": "hermite-simpson"}
    )
    assert (t.steps, opts["refinements"]) == (100, 2)


# ---------------------------------------------------------------- faults
def test_input_errors_name_the_fix(tmp_path):
    cases = [
        (["particle", "--vary", "constraint[5].at=0.5:1:2"], "--vary constraint[5].at: constraint has 2 entries"),
        (["particle", "--vary", "time.duration=0.5:1:2"], "point 0 (time.duration = 0.5): constraint[1].at"),
        (["particle", "--vary", "time.duration=1:2:3", "--workers", "0"], "--workers: must be at least 1"),
        (
            ["particle", "--vary", "time.duration=1:2:2", "--timeout", "0"],
            "--timeout: must be a number of seconds above 0",
        ),
        (["particle"], "--vary: give at least one"),
        (["nosuch", "--vary", "time.duration=1:2:2"], "neither a scene file nor a built-in example"),
    ]
    for args, said in cases:
        p = sweep(*args, "-o", str(tmp_path / "x"), check=False)
        assert p.returncode == 2 and said in p.stderr, (args, p.stderr)
        assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    (tmp_path / "notasweep").mkdir()
    (tmp_path / "notasweep" / "mine.txt").write_text("keep")
    p = sweep(*PARTICLE, "-o", str(tmp_path / "notasweep"), check=False)
    assert p.returncode == 2 and "holds something other than a sweep" in p.stderr
    assert (tmp_path / "notasweep" / "mine.txt").read_text() == "keep"


def _rows_written(out: Path) -> int:
    return len(list((out / "rows").glob("*.json"))) if (out / "rows").is_dir() else 0


def test_a_killed_sweep_resumes_without_redoing_points(tmp_path, particle_sweep):
    out = tmp_path / "k"
    proc = subprocess.Popen([*SPACETIME, "sweep", *PARTICLE, "-o", str(out)], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while _rows_written(out) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.kill()  # SIGKILL: no handler runs, nothing is tidied
    proc.wait()
    done = {f.name: (f.stat().st_mtime_ns, (out / f.stem).stat().st_ino) for f in (out / "rows").glob("*.json")}
    assert 2 <= len(done) < 6
    p = sweep(*PARTICLE, "-o", str(out), check=False)  # no --resume: refused, nothing touched
    assert p.returncode == 2 and "--resume to finish it" in p.stderr
    p = sweep(*PARTICLE, "-o", str(out), "--resume")
    assert p.returncode == 0, p.stderr
    for name, (mtime, inode) in done.items():  # the finished points were not solved again
        assert (out / "rows" / name).stat().st_mtime_ns == mtime
        assert (out / Path(name).stem).stat().st_ino == inode
    resumed, whole = read_csv(out / "sweep.csv"), read_csv(particle_sweep[0] / "sweep.csv")
    assert [r["point"] for r in resumed] == [r["point"] for r in whole]
    for a, b in zip(resumed, whole):
        assert a["status"] == b["status"] == "solved"
        assert float(a["objective"]) == pytest.approx(float(b["objective"]), rel=1e-7)
    assert not list(out.parent.glob(".k.lock"))
    p = sweep(*PARTICLE, "-o", str(out), "--resume")
    assert "all 6 points are finished already" in p.stderr


def test_ctrl_c_keeps_the_finished_points(tmp_path):
    out = tmp_path / "c"
    args = ["luxo-jump", "--vary", "constraint[1].pose.x=0.45:0.55:3", "--steps", "40", "--no-viewer"]
    proc = subprocess.Popen([*SPACETIME, "sweep", *args, "-o", str(out)], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while _rows_written(out) < 1 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130, err
    assert time.monotonic() - t0 < 5
    assert "interrupted (Ctrl-C)" in err and "--resume solves the rest" in err
    rows = read_csv(out / "sweep.csv")
    assert 1 <= len(rows) < 3 and all(r["status"] != "interrupted" for r in rows)


def test_a_point_past_its_time_limit_is_recorded(tmp_path):
    out = tmp_path / "t"
    args = ["luxo-jump", "--vary", "constraint[1].pose.x=0.5,0.6", "--timeout", "0.5", "--refinements", "0"]
    t0 = time.monotonic()
    p = sweep(*args, "--no-viewer", "-o", str(out))
    assert p.returncode == 1
    rows = read_csv(out / "sweep.csv")
    assert [r["status"] for r in rows] == ["timeout", "timeout"]
    assert all("the time limit" in r["reason"] for r in rows)
    assert json.loads((out / rows[0]["folder"] / "summary.json").read_text())["status"] == "timeout"
    assert time.monotonic() - t0 < 60


# ---------------------------------------------------------------- engines
def _same_table(a: list[dict], b: list[dict]) -> None:
    assert [r["point"] for r in a] == [r["point"] for r in b]
    for x, y in zip(a, b):
        for k in ("status", "start", "iterations", "steps", "representation", "check"):
            assert x[k] == y[k], (k, x, y)
        assert float(x["objective"]) == pytest.approx(float(y["objective"]), rel=1e-9)


def test_two_local_workers_give_the_same_table(tmp_path, particle_sweep):
    p = sweep(*PARTICLE, "--workers", "2", "-o", str(tmp_path / "w2"))  # one root per two workers: the same plan
    assert p.returncode == 0, p.stderr
    assert "on 2 processes" in p.stderr
    _same_table(read_csv(tmp_path / "w2" / "sweep.csv"), read_csv(particle_sweep[0] / "sweep.csv"))


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_head(tmp_path_factory):
    pytest.importorskip("ray")
    ray = str(Path(sys.executable).with_name("ray"))
    port = _free_port()
    temp = tmp_path_factory.mktemp("ray")
    env = os.environ | {"RAY_USAGE_STATS_ENABLED": "0"}
    start = [ray, "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1", "--num-cpus=2"]
    start += ["--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp}"]
    p = subprocess.run(start, capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    yield f"127.0.0.1:{port}"
    subprocess.run([ray, "stop", "--force"], capture_output=True, env=env, timeout=120)


def test_ray_cluster_gives_the_same_table(tmp_path, ray_head, particle_sweep):
    env = os.environ | {"RAY_USAGE_STATS_ENABLED": "0"}
    p = sweep(*PARTICLE, "--ray", ray_head, "-o", str(tmp_path / "ray"), env=env)
    assert p.returncode == 0, p.stderr
    assert f"the Ray cluster at {ray_head}" in p.stderr
    _same_table(read_csv(tmp_path / "ray" / "sweep.csv"), read_csv(particle_sweep[0] / "sweep.csv"))
    for r in read_csv(tmp_path / "ray" / "sweep.csv"):  # the driver wrote every point's folder
        assert Motion.load(tmp_path / "ray" / r["folder"]).summary["status"] == "solved"


def test_ray_needs_a_cluster(tmp_path):
    pytest.importorskip("ray")
    p = sweep(*PARTICLE, "--ray", f"127.0.0.1:{_free_port()}", "-o", str(tmp_path / "r"), check=False, timeout=180)
    assert p.returncode == 2 and "cannot connect to a Ray cluster" in p.stderr, p.stderr


# ---------------------------------------------------------------- the gallery
@pytest.fixture(scope="module")
def gallery(tmp_path_factory):
    out = tmp_path_factory.mktemp("gallery") / "g"
    p = sweep("particle", "--vary", "constraint[1].pose.x=0.5,1.0,1.5", "--no-check", "-o", str(out))
    assert p.returncode == 0, p.stderr
    return out


def test_gallery_plots_the_table(gallery):
    import re

    page = (gallery / "index.html").read_text()
    rows = read_csv(gallery / "sweep.csv")
    dots = {
        int(m.group(2)): float(m.group(1)) for m in re.finditer(r'cy="([\d.]+)" r="4.5" [^>]*data-point="(\d+)"', page)
    }
    assert sorted(dots) == [0, 1, 2]
    # higher objective, higher on the page (smaller y): the plot's order is the table's
    by_objective = sorted(rows, key=lambda r: float(r["objective"]))
    assert [dots[int(r["point"])] for r in by_objective] == sorted(dots.values(), reverse=True)
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=", page)  # nothing fetched


@pytest.mark.skipif(
    shutil.which("chromium") is None, reason="Debian's chromium is not installed (make test installs it)"
)
def test_gallery_plays_the_motions_together(gallery):
    from playwright.sync_api import sync_playwright

    from spacetime.viz.viewer import HEADLESS_CHROMIUM_ARGS

    file = (gallery / "index.html").resolve()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=list(HEADLESS_CHROMIUM_ARGS))
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        errors, requests = [], []
        page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: requests.append(r.url))
        page.goto(file.as_uri())

        def frames():
            return [f for f in page.frames if f.url.endswith("viewer.html")]

        def until(check, timeout=60.0):
            end = time.monotonic() + timeout
            while not check():
                state = [
                    (
                        f.url[-20:],
                        f.evaluate("window.spacetime && [window.spacetime.playing(), window.spacetime.time()]"),
                    )
                    for f in frames()
                ]
                assert time.monotonic() < end, f"timed out: {state}"
                time.sleep(0.1)

        until(
            lambda: (
                len(frames()) == 3
                and all(f.evaluate("!!(window.spacetime && window.spacetime.ready)") for f in frames())
            )
        )
        assert sorted(f.url.rsplit("/", 2)[-2] for f in frames()) == ["p000", "p001", "p002"]
        page.click("#pause")
        until(lambda: not any(f.evaluate("window.spacetime.playing()") for f in frames()))
        held = [f.evaluate("window.spacetime.time()") for f in frames()]
        time.sleep(0.3)
        assert [f.evaluate("window.spacetime.time()") for f in frames()] == held  # paused, all of them
        page.click("#restart")
        until(lambda: all(f.evaluate("window.spacetime.playing()") for f in frames()))
        page.click("#pause")
        until(lambda: not any(f.evaluate("window.spacetime.playing()") for f in frames()))
        times = [f.evaluate("window.spacetime.time()") for f in frames()]
        assert max(times) - min(times) < 0.25, times  # restarted together: they play in step
        page.click('tbody tr[data-point="1"]')  # a row hides its motion …
        until(lambda: len(frames()) == 2)
        assert page.evaluate("window.gallery.shown()") == [0, 2]
        page.click('circle[data-point="1"]')  # … a dot shows it again
        until(lambda: len(frames()) == 3)
        browser.close()
    assert errors == []
    assert all(u.startswith("file://") for u in requests), requests


def test_python_points_given_as_a_list():
    from spacetime.sweeps import from_factory

    def task(d):
        t = st.Task(st.characters.particle(), duration=1.0, steps=20)
        t.at(0.0).pose([0.0, 0.0], velocity=0)
        t.at(1.0).pose([d, 0.0], velocity=0)
        return t.minimize(st.effort())

    sw = from_factory(task, [{"d": 0.5}, {"d": 0.7}, {"d": 0.9}])
    assert sw.mode == "zip" and [p.values for p in sw.points] == [(0.5,), (0.7,), (0.9,)]
    assert [p.scene["constraint"][1]["pose"]["x"] for p in sw.points] == [0.5, 0.7, 0.9]  # each point's own task
    with pytest.raises(SweepError, match="give every point the same names"):
        from_factory(task, [{"d": 0.5}, {"e": 0.7}])
