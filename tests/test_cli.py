"""The command line: contract files, shapes and keys, exit codes 0 / 1 / 2."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

EXE = [sys.executable, "-m", "spacetime.cli.main"]
SUMMARY_KEYS = {
    "status",
    "solver",
    "iterations",
    "objective",
    "objective_terms",
    "max_dynamics_residual",
    "max_constraint_violation",
    "build_seconds",
    "solve_seconds",
    "steps",
    "duration",
    "nq",
    "nv",
    "character",
    "log",
}


def run(*args, cwd=None):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.run([*EXE, *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env, timeout=300)


def test_solve_particle_writes_contract(tmp_path):
    out = tmp_path / "p"
    r = run("solve", "particle", "-o", out)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(s)
    # the command's default is auto: P1 at 100 steps is a QP IPOPT solves in one iteration
    assert s["status"] == "solved" and s["solver"] == "ipopt" and s["solver_choice"]["requested"] == "auto"
    assert "fewer than 5000 steps" in s["solver_choice"]["reason"] and "ipopt (auto)" in r.stderr
    assert s["steps"] == 100 and s["nq"] == 2 and s["nv"] == 2 and s["duration"] == 1.0
    assert s["objective_terms"]["fuel"] == pytest.approx(s["objective"])
    assert s["log"] and {"objective", "inf_pr", "inf_du"} <= set(s["log"][-1])
    m = np.load(out / "motion.npz")
    K = 101
    assert m["t"].shape == (K,)
    for key in ("q", "qd", "qdd", "tau"):
        assert m[key].shape == (K, 2), key
    assert list(m["coord_names"]) == ["x", "z"] and list(m["dof_names"]) == ["x", "z"]
    assert m["contact_name"].shape == (0,) and m["contact_body"].shape == (0,)
    assert m["contact_point"].shape == (K, 0, 3) and m["contact_force"].shape == (K, 0, 3)
    assert (out / "model.xml").read_text().startswith("<mujoco")
    assert "[[constraint]]" in (out / "task.toml").read_text()
    assert (out / "viewer.html").read_text().startswith("<!doctype html>")
    assert 0 < s["function_seconds"] <= s["solve_seconds"]  # IPOPT's own timers of f, g and derivatives
    assert m["muscle_rest"].shape == (K, 0)
    # progress went to stderr, not stdout: a plain line per iteration (stderr is a pipe here)
    assert "iter" in r.stderr and "inf_du" in r.stderr and r.stdout == ""
    last = [ln.split() for ln in r.stderr.splitlines() if ln.strip()[:1].isdigit()][-1]
    assert float(last[1]) == pytest.approx(s["objective"], rel=1e-6)


def test_view_plot_export_commands(tmp_path):
    out = tmp_path / "p"
    assert run("solve", "particle", "-o", out, "-q", "--no-viewer").returncode == 0
    assert not (out / "viewer.html").exists()
    r = run("view", out, "--no-browser")
    assert r.returncode == 0, r.stderr
    assert (out / "viewer.html").exists() and r.stdout.strip().endswith("viewer.html")
    r = run("plot", out, "--kind", "torques")
    assert r.returncode == 0, r.stderr
    assert (out / "plots" / "torques.png").read_bytes()[:4] == b"\x89PNG"
    for fmt in ("glb", "bvh", "csv"):
        r = run("export", out, "--format", fmt)
        assert r.returncode == 0, r.stderr
        assert (out / f"motion.{fmt}").stat().st_size > 0
    r = run("export", out, "-o", tmp_path / "p30.csv", "--fps", "30")
    assert r.returncode == 0, r.stderr
    assert len((tmp_path / "p30.csv").read_text().splitlines()) == 1 + 31
    for args, words in (
        (("export", out), "--format"),
        (("export", out, "--format", "fbx"), "fbx"),
        (("plot", out, "--kind", "spectrum"), "spectrum"),
        (("view", tmp_path / "nowhere", "--no-browser"), "nowhere"),
    ):
        r = run(*args)
        assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)


def test_solve_options(tmp_path):
    out = tmp_path / "x"
    r = run(
        "solve",
        "particle-waypoint",
        "--steps",
        40,
        "--solver",
        "sqp",
        "--representation",
        "bspline",
        "-o",
        out,
        "--quiet",
    )
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    s = json.loads((out / "summary.json").read_text())
    assert (s["solver"], s["steps"], s["representation"]) == ("sqp", 40, "bspline")
    assert np.load(out / "motion.npz")["q"].shape == (41, 2)
    # task.toml is the task as solved: solving it again gives the same motion
    again = tmp_path / "again"
    assert run("solve", out / "task.toml", "-o", again, "-q").returncode == 0
    s2 = json.loads((again / "summary.json").read_text())
    assert s2["objective"] == pytest.approx(s["objective"], rel=1e-9)


def test_solver_auto_says_which_ran_and_why(tmp_path):
    out = tmp_path / "auto"
    r = run("solve", "particle", "--steps", 5000, "-o", out, "-q")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    # P1 from 5 000 steps, an equality-constrained QP: one KKT factorization
    assert s["solver"] == "direct" and s["status"] == "solved" and s["iterations"] == 1
    assert s["solver_choice"]["requested"] == "auto" and s["solver_choice"]["chosen"] == "direct"
    assert "equality-constrained QP" in s["solver_choice"]["reason"]
    # the same motion as naming IPOPT
    named = tmp_path / "named"
    assert run("solve", "particle", "--steps", 5000, "--solver", "ipopt", "-o", named, "-q").returncode == 0
    assert json.loads((named / "summary.json").read_text())["objective"] == pytest.approx(s["objective"], rel=1e-12)
    a, b = np.load(out / "motion.npz"), np.load(named / "motion.npz")
    np.testing.assert_allclose(a["tau"], b["tau"], atol=1e-7)
    # a chain task with contacts gets IPOPT, and says why
    chain = tmp_path / "chain"
    # (on finite differences, refinement off: the first grid's choice; this motion does not replay)
    args = ("--solver", "auto", "--representation", "fd", "--refinements", "0")
    assert run("solve", "arm3-reach", *args, "-o", chain, "-q").returncode == 1
    c = json.loads((chain / "summary.json").read_text())
    assert c["solver"] == "ipopt" and "nonlinear chain" in c["solver_choice"]["reason"]


def test_direct_solver_refuses_what_it_cannot_solve(tmp_path):
    r = run("solve", "arm3-reach", "--solver", "direct", "-o", tmp_path / "x", "-q")
    assert r.returncode == 2
    assert "equality-constrained QPs" in r.stderr and "nonlinear" in r.stderr and "ipopt" in r.stderr
    assert "Traceback" not in r.stderr


def test_default_out_folder(tmp_path):
    r = run("solve", "particle", "-q", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "particle" / "summary.json").exists()


def test_infeasible_exits_1_and_still_writes(tmp_path):
    scene = tmp_path / "inf.toml"
    from spacetime.io.scene import EXAMPLES

    scene.write_text((EXAMPLES / "particle.toml").read_text() + "\n[[force_limit]]\nmaximum = 5.0\n")
    out = tmp_path / "inf"
    r = run("solve", scene, "-o", out, "--steps", 30, "--max-iterations", 200, "-q")
    assert r.returncode == 1
    assert "infeasible" in r.stderr and "error:" in r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "infeasible"
    assert (out / "motion.npz").exists()


@pytest.mark.parametrize(
    "args,words",
    [
        (["solve", "nope"], "neither a scene file"),
        (["solve", "particle", "--solver", "snopt"], "--solver"),
        (["solve", "particle", "--representation", "splines"], "--representation"),
        (["solve", "particle", "--steps", "1"], "--steps"),
        (["solve", "particle", "--steps", "33"], "not a sample time"),  # P1b-free: particle has t=1 only
    ],
)
def test_bad_input_exits_2(args, words, tmp_path):
    if words == "not a sample time":
        args = ["solve", "particle-waypoint", "--steps", "33"]
    r = run(*args, "-o", tmp_path / "o")
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert words in r.stderr
    assert "Traceback" not in r.stderr


def test_malformed_scene_exits_2_naming_the_field(tmp_path):
    scene = tmp_path / "bad.toml"
    scene.write_text(
        '[character]\nbuiltin = "particle"\n[time]\nduration = 1.0\nsteps = 10\n'
        '[[constraint]]\nat = "soon"\npose = [0, 0]\n[[objective]]\nterm = "effort"\n'
    )
    r = run("solve", scene)
    assert r.returncode == 2
    assert "constraint[0].at" in r.stderr and "'soon'" in r.stderr
    assert "Traceback" not in r.stderr


def test_bench_command_passes_its_options_on():
    r = run("bench", "--help-bench")
    assert r.returncode == 0 and "--viewer-only" in r.stdout and "--compare" in r.stdout


def test_examples_lists_name_and_description():
    r = run("examples")
    assert r.returncode == 0
    rows = [line.split("\t") for line in r.stdout.strip().splitlines()]
    assert {"particle", "particle-waypoint"} <= {n for n, _ in rows}
    assert all(len(d) > 10 for _, d in rows)


def test_help_is_fast_to_import():
    # the command's import must not pull in CasADi (measured for speed in benchmarks/)
    code = "import sys, spacetime.cli.main; print('casadi' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "False"


@pytest.mark.parametrize(
    "scene,rep",
    [("particle-waypoint", "fd-one-sided"), ("particle-waypoint", "bspline"), ("arm3-reach", "hermite-simpson")],
)
def test_check_passes_on_a_solved_motion_and_fails_on_a_tampered_one(tmp_path, scene, rep):
    out = tmp_path / "o"
    assert run("solve", scene, "--representation", rep, "-o", out, "-q").returncode == 0
    r = run("check", out)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "passed" in r.stdout and "MuJoCo" in r.stdout
    data = dict(np.load(out / "motion.npz"))
    data["tau"] = data["tau"].copy()
    data["tau"][7, 0] += 1e-3  # a millinewton off at one sample
    np.savez(out / "motion.npz", **data)
    r = run("check", out)
    assert r.returncode == 1
    assert "FAILED" in r.stdout and "sample 7" in r.stdout


def test_check_of_a_folder_without_results_exits_2(tmp_path):
    r = run("check", tmp_path)
    assert r.returncode == 2 and "motion.npz" in r.stderr


def test_malformed_model_file_exits_2_naming_the_element(tmp_path):
    (tmp_path / "bad.xml").write_text("<mujoco><worldbody><body><geom type='box'/><jiont/></body></worldbody></mujoco>")
    scene = tmp_path / "s.toml"
    scene.write_text(
        '[character]\nfile = "bad.xml"\n[time]\nduration = 1.0\nsteps = 10\n[[objective]]\nterm = "effort"\n'
    )
    r = run("solve", scene)
    assert r.returncode == 2
    assert "character.file" in r.stderr and "jiont" in r.stderr
    assert "Traceback" not in r.stderr


def test_a_closed_progress_pipe_does_not_stop_the_solve(tmp_path):
    # `spacetime solve … 2>&1 | head -2`: once the reader has gone, printing fails; the solve goes on
    # without its display (it used to end at iteration 0 with IPOPT's User_Requested_Stop)
    out = tmp_path / "lj"
    p = subprocess.Popen([*EXE, "solve", "biped5-walk", "-o", str(out)], stderr=subprocess.PIPE, text=True)
    lines = [p.stderr.readline() for _ in range(2)]
    p.stderr.close()
    assert p.wait(timeout=300) == 0
    assert "iter" in lines[1]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "solved" and s["iterations"] > 1


def test_solvers_lists_the_registries():
    from spacetime.solvers import SOLVERS
    from spacetime.transcription import REPRESENTATIONS

    r = run("solvers")
    assert r.returncode == 0, r.stderr
    listed = {line.split("\t")[0].strip() for line in r.stdout.splitlines() if "\t" in line}
    assert listed == set(SOLVERS) | set(REPRESENTATIONS)
    bad = run("solve", "particle", "--representation", "nope")
    assert bad.returncode == 2 and "choose one of" in bad.stderr and "bspline" in bad.stderr
