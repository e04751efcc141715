"""The editor (spacetime edit): edits of a scene, re-solves that reuse the solver and hold a
window, the session's history, cancel and save, and the page itself in headless Chromium driven
through the command a user runs. Positions are checked with MuJoCo's sites on model.xml, the
saved folder with `spacetime check`, re-solves against fresh solves of the edited scene."""

from __future__ import annotations

import copy
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import tomllib
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from spacetime.core.errors import SceneError
from spacetime.edit import Session, apply_edit
from spacetime.io.scene import parse_scene, scene_path
from spacetime.model import characters
from spacetime.model.mjcf import to_mjcf
from spacetime.pipeline.resolve import RESOLVE_OPTIONS, Resolver
from spacetime.viz.viewer import HEADLESS_CHROMIUM_ARGS

CHROMIUM = shutil.which("chromium")
BIN = Path(sys.executable).parent


def luxo_scene() -> dict:
    return tomllib.loads(scene_path("luxo-jump").read_text())


def site(character, q, name: str) -> np.ndarray:
    """A named point's world position by MuJoCo (model.xml's site), not by our kinematics."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(to_mjcf(character))
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    return np.array(d.site(name).xpos)


# ------------------------------------------------------------------ edits of the scene


def test_a_dragged_keyframe_moves_its_pose_and_keeps_the_other_foot_on_its_body():
    scene = luxo_scene()
    ch = parse_scene(scene).character
    q1 = np.array(scene["constraint"][1]["pose"])
    toe = site(ch, q1, "toe")
    new = apply_edit(scene, {"op": "point", "time": 1.0, "point": "toe", "position": list(toe + [0.05, 0, 0])}, ch)
    assert scene["constraint"][1]["pose"] == list(q1)  # the caller's scene is not changed
    q2 = np.array(new["constraint"][1]["pose"])
    np.testing.assert_allclose(site(ch, q2, "toe"), toe + [0.05, 0, 0], atol=1e-9)
    # the heel is on the toe's body and in contact then: it slides with it, the lamp's shape stays
    np.testing.assert_allclose(site(ch, q2, "heel"), site(ch, q1, "heel") + [0.05, 0, 0], atol=1e-9)
    np.testing.assert_allclose(q2[3:], q1[3:], atol=1e-9)
    assert len(new["constraint"]) == len(scene["constraint"])


def test_a_drag_between_keyframes_sets_then_moves_a_point_constraint():
    scene = luxo_scene()
    ch = parse_scene(scene).character
    a = apply_edit(scene, {"op": "point", "time": 0.5001, "point": "head_tip", "position": [0.3, 0.0, 0.9]}, ch)
    assert a["constraint"][-1] == {"at": 0.5, "point": "head_tip", "position": {"x": 0.3, "z": 0.9}}
    b = apply_edit(a, {"op": "point", "time": 0.5, "point": "head_tip", "position": [0.32, 0.0, 0.95]}, ch)
    assert len(b["constraint"]) == len(a["constraint"])
    assert b["constraint"][-1]["position"] == {"x": 0.32, "z": 0.95}
    parse_scene(b)  # a scene the format reads


@pytest.mark.parametrize(
    "edit, field",
    [
        ({"op": "fly"}, "op"),
        ({"op": "point", "time": 0.5, "point": "nose", "position": [0, 0, 1]}, "point"),
        ({"op": "point", "time": 2.0, "point": "toe", "position": [0, 0, 1]}, "time"),
        ({"op": "point", "time": 0.5, "point": "toe", "position": [0, "a", 1]}, "position"),
        ({"op": "point", "time": 0.5, "point": "toe", "position": [0, float("nan"), 1]}, "position"),
        ({"op": "delete", "index": 7}, "index"),
        ({"op": "remove_objective", "index": 0}, "index"),
        ({"op": "duration", "value": -1}, "value"),
        ({"op": "contact", "start": 0.5, "end": 0.4}, "end"),
        ({"op": "objective", "index": 0, "weight": -2}, "weight"),
    ],
)
def test_a_bad_edit_names_its_field_and_changes_nothing(edit, field):
    scene = luxo_scene()
    before = copy.deepcopy(scene)
    with pytest.raises(SceneError) as e:
        apply_edit(scene, edit, parse_scene(scene).character)
    assert e.value.field == field
    assert scene == before


def test_a_duration_scales_every_time_on_the_grid():
    new = apply_edit(luxo_scene(), {"op": "duration", "value": 1.2})
    assert new["time"]["duration"] == 1.2
    assert [c["at"] for c in new["constraint"]] == [0.0, 1.2]
    assert [(p["start"], p["end"]) for p in new["contact"]] == [(0.0, 0.42), (0.78, 1.2)]
    parse_scene(new)


# ------------------------------------------------------------------ re-solves


@pytest.fixture(scope="module")
def luxo_motion():
    task = parse_scene(luxo_scene())
    return task.solve(refinements=0)


def test_a_resolve_reuses_the_solver_and_matches_a_fresh_solve(luxo_motion):
    scene = luxo_scene()
    scene["constraint"][1]["pose"][0] = 0.55
    task = parse_scene(scene)
    r = Resolver(warm_newton=False)  # IPOPT's function each time (the Newton method needs none: test_active_set)
    first = r.solve(task, luxo_motion)
    scene["constraint"][1]["pose"][0] = 0.53
    task = parse_scene(scene)
    again = r.solve(task, first)
    assert (r.built, r.reused) == (1, 1) and again.summary["resolve"]["reused_function"]
    assert again.status == "solved"
    assert again.q[-1, 0] == pytest.approx(0.53, abs=1e-9)
    # the reused function on the new bounds is the solve a new build gives
    fresh = task.solve(
        refinements=0,
        guess=first,
        representation=first.summary["representation"],
        solver_options=RESOLVE_OPTIONS,
        warm_newton=False,
    )
    np.testing.assert_allclose(again.q, fresh.q, atol=1e-7)
    assert again.summary["objective"] == pytest.approx(fresh.summary["objective"], rel=1e-9)


def test_a_window_holds_the_motion_outside_it_and_the_dynamics_inside(luxo_motion):
    scene = luxo_scene()
    ch = parse_scene(scene).character
    k = 50  # 0.5 s, in the flight (0.35 … 0.65 s: the window)
    target = site(ch, luxo_motion.q[k], "head_tip") + [0.0, 0.0, 0.005]
    scene["constraint"].append({"at": 0.5, "point": "head_tip", "position": {"x": target[0], "z": target[2]}})
    task = parse_scene(scene)
    m = Resolver().solve(task, luxo_motion, window=(35, 65))
    assert m.status == "solved", m.summary.get("reason")
    assert m.summary["resolve"]["variables"] < luxo_motion.summary["variables"] / 3
    np.testing.assert_array_equal(m.q[:35], luxo_motion.q[:35])
    np.testing.assert_array_equal(m.q[66:], luxo_motion.q[66:])
    assert np.abs(m.q[36:65] - luxo_motion.q[36:65]).max() > 1e-3  # it did move inside
    np.testing.assert_allclose(site(ch, m.q[k], "head_tip"), target, atol=1e-6)
    # every equation of the whole task holds at the samples (MuJoCo's inverse dynamics included;
    # the replay between them is the refinement's business, on save)
    from spacetime.pipeline.verify import check_motion

    c = check_motion(task, m)
    assert c["residuals_ok"], c["rows"]


def _head_in_flight(luxo_motion, dz: float):
    scene = luxo_scene()
    ch = parse_scene(scene).character
    target = site(ch, luxo_motion.q[50], "head_tip") + [0.0, 0.0, dz]
    scene["constraint"].append({"at": 0.5, "point": "head_tip", "position": {"x": target[0], "z": target[2]}})
    return parse_scene(scene), ch, target


def test_where_blocks_are_too_large_for_the_active_set_method_ipopt_takes_whole_steps_first(luxo_motion, monkeypatch):
    """The humanoid's path (its blocks too large for the active-set method), on luxo's flight
    with that limit lowered: IPOPT without its line search first, to the optimum IPOPT with it
    finds from the same start; and where that attempt does not solve it (here its iterations
    cut to 2), IPOPT as configured from the same start, both attempts counted."""
    from spacetime.pipeline import resolve
    from spacetime.solvers import active_set

    task, ch, target = _head_in_flight(luxo_motion, 0.01)
    plain = Resolver(warm_newton=False).solve(task, luxo_motion, window=(35, 65))
    assert plain.status == "solved" and "quick_ipopt" not in plain.summary["resolve"]
    monkeypatch.setattr(active_set, "MAX_BLOCK", 10)
    m = Resolver().solve(task, luxo_motion, window=(35, 65))
    q = m.summary["resolve"]["quick_ipopt"]
    assert m.status == "solved" and q["outcome"] == "solved", q
    assert m.summary["solver"] == "ipopt" and "warm_newton" not in m.summary
    assert m.summary["iterations"] == q["iterations"] <= resolve.QUICK_ITERATIONS
    # (whole steps reach it in fewer iterations: measured 35 against the line search's 156)
    assert q["iterations"] < plain.summary["iterations"]
    assert m.objective == pytest.approx(plain.objective, rel=1e-7)
    np.testing.assert_allclose(m.q, plain.q, atol=1e-5)
    np.testing.assert_allclose(site(ch, m.q[50], "head_tip"), target, atol=1e-6)

    monkeypatch.setattr(resolve, "QUICK_ITERATIONS", 2)
    again = Resolver().solve(task, luxo_motion, window=(35, 65))
    q = again.summary["resolve"]["quick_ipopt"]
    assert q["outcome"] == "iteration_limit" and q["iterations"] == 2, q
    assert again.status == "solved"
    assert again.summary["iterations"] == 2 + plain.summary["iterations"]
    assert again.summary["solve_seconds"] >= q["seconds"]
    np.testing.assert_allclose(again.q, plain.q, atol=1e-7)


# ------------------------------------------------------------------ the session


@pytest.fixture(scope="module")
def session():
    s = Session("luxo-jump")
    first = s.wait(timeout=300)
    assert first["type"] == "motion", first
    yield s
    s.close()


def test_the_session_resolves_through_a_dragged_point(session):
    s = session
    ch = s.task.character
    t = np.array(s.shown["t"])
    k = int(np.argmin(np.abs(t - 0.5)))
    target = site(ch, np.array(s.shown["q"])[k], "head_tip") + [0.02, 0.0, -0.01]
    gen = s.edit({"op": "point", "time": float(t[k]), "point": "head_tip", "position": list(target)})
    m = s.wait(gen)
    assert m["type"] == "motion" and m["status"] == "solved", m
    assert m["how"] == "warm"
    np.testing.assert_allclose(site(ch, np.array(m["q"])[k], "head_tip")[[0, 2]], target[[0, 2]], atol=1e-6)
    # undo takes the constraint back, redo puts it again
    before = copy.deepcopy(s.scene)
    s.undo()
    assert len(s.scene["constraint"]) == len(before["constraint"]) - 1
    s.redo()
    assert s.scene == before
    assert s.wait()["status"] == "solved"


def test_a_newer_edit_cancels_the_solve_in_flight(session):
    s = session
    t = np.array(s.shown["t"])
    q_end = s.scene["constraint"][1]["pose"]
    toe = site(s.task.character, np.array(q_end), "toe")
    g1 = s.edit({"op": "point", "time": 1.0, "point": "toe", "position": list(toe + [0.3, 0, 0])})
    deadline = time.monotonic() + 60
    while not any(m["type"] == "status" and m.get("iteration", 0) >= 1 for m in s.messages(g1)):
        assert time.monotonic() < deadline, s.messages(g1)
        time.sleep(0.01)
    g2 = s.edit({"op": "point", "time": 1.0, "point": "toe", "position": list(toe + [0.02, 0, 0])})
    m = s.wait(g2)
    kinds = [x["type"] for x in s.messages(g1)]
    assert "cancelled" in kinds and "motion" not in kinds, kinds
    assert m["status"] == "solved"
    np.testing.assert_allclose(site(s.task.character, np.array(m["q"])[-1], "toe"), toe + [0.02, 0, 0], atol=1e-6)
    assert t.size == len(m["t"])


def test_an_edit_the_task_cannot_take_is_taken_back(session):
    s = session
    before = copy.deepcopy(s.scene)
    shown = s.shown["gen"]
    # the heel lifted off the ground where the landing holds it: the problem refuses that pose
    pose = list(before["constraint"][1]["pose"])
    pose[2] = 0.3  # the base tilted
    g = s.edit({"op": "pose", "time": 1.0, "pose": pose})
    m = s.wait(g)
    assert m["type"] == "error" and "heel" in m["message"] and m.get("reverted")
    assert s.scene == before and s.shown["gen"] == shown


# ------------------------------------------------------------------ the page, through the command


def _start_editor(tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen(
        [str(BIN / "spacetime"), "edit", "luxo-jump", "--no-browser", "-o", str(tmp_path / "out")]
        + ["--scene-out", str(tmp_path / "edited.toml")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    line = p.stdout.readline()
    m = re.search(r"(http://127\.0\.0\.1:(\d+)/\?token=(\S+))", line)
    assert m, line + p.stderr.read() if p.poll() is not None else line
    return p, m.group(1), int(m.group(2)), m.group(3)


def _wait(page, expr, timeout=120.0):
    end = time.monotonic() + timeout
    while not page.evaluate(expr):
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {expr}")
        time.sleep(0.02)


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (make test installs it)")
def test_the_page_drags_a_handle_resolves_and_saves(tmp_path):
    from playwright.sync_api import sync_playwright

    proc, url, port, token = _start_editor(tmp_path)
    try:
        # the token is required, and nothing listens beyond this machine
        for bad in (f"http://127.0.0.1:{port}/", f"http://127.0.0.1:{port}/?token=x{token}"):
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(bad, timeout=10)
            assert e.value.code == 403
        assert b"spacetime edit" in urllib.request.urlopen(url, timeout=10).read()
        others = _other_addresses()
        for ip in others:
            with pytest.raises(OSError):
                socket.create_connection((ip, port), timeout=2).close()
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=list(HEADLESS_CHROMIUM_ARGS), headless=True)
            page = browser.new_page(viewport={"width": 1000, "height": 800})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.goto(url)
            _wait(page, "!!(window.spacetime && window.spacetime.ready)")
            page.click("#play")  # pause
            # in flight (0.5 s): drag the head's handle up and forward with the mouse
            page.evaluate("window.spacetime.frame(50)")
            h = page.evaluate("window.spacetime.editor.handleScreen('head_tip')")
            page.mouse.move(h["x"], h["y"])
            page.mouse.down()
            # the page says which time the drag pins the point at
            assert page.inner_text("#status") == "moving head_tip at t = 0.500 s: release to solve"
            page.mouse.move(h["x"] + 6, h["y"] - 4, steps=4)
            page.mouse.move(h["x"] + 12, h["y"] - 8, steps=4)
            page.mouse.up()
            _wait(page, "window.spacetime.editor.latencies.length >= 1")
            edit = page.evaluate("window.spacetime.editor.lastEdit")
            assert edit["op"] == "point" and edit["point"] == "head_tip" and edit["time"] == pytest.approx(0.5)
            assert page.evaluate("window.spacetime.editor.state") == "solved"
            q = np.array(page.evaluate("window.spacetime.editor.motion.q"))
            got = site(characters.luxo(), q[50], "head_tip")
            np.testing.assert_allclose(got[[0, 2]], np.array(edit["position"])[[0, 2]], atol=1e-6)
            # a newer drag stops the solve in flight: the landing dragged 30 cm, then, while that
            # solves, 2 cm; only the second is answered, and its motion puts the toe there
            page.evaluate("window.spacetime.frame(window.spacetime.frames - 1)")
            toe = np.array(page.evaluate("window.spacetime.editor.handlePosition('toe')"))
            g0 = page.evaluate("window.spacetime.editor.gen")
            page.evaluate(f"window.spacetime.editor.drag('toe', {[float(toe[0] + 0.3), 0.0, 0.0]})")
            _wait(page, f"window.spacetime.editor.gen > {g0} && window.spacetime.editor.state === 'solving'")
            time.sleep(0.3)
            page.evaluate(f"window.spacetime.editor.drag('toe', {[float(toe[0] + 0.02), 0.0, 0.0]})")
            _wait(page, f"window.spacetime.editor.shown >= {g0 + 2}")
            assert page.evaluate("window.spacetime.editor.cancelled").count(g0 + 1) == 1
            m = page.evaluate("window.spacetime.editor.motion")
            assert m["gen"] == g0 + 2 and m["status"] == "solved"
            got = site(characters.luxo(), np.array(m["q"])[-1], "toe")
            np.testing.assert_allclose(got[[0, 2]], [toe[0] + 0.02, 0.0], atol=1e-6)
            page.evaluate("window.spacetime.frame(50)")
            # the timeline: the new point constraint's diamond dragged from 0.5 s to 0.55 s moves
            # it; Ctrl-Z takes the move back
            n = len(page.evaluate("window.spacetime.editor.scene.constraint"))
            box = page.locator("#timeline").bounding_box()
            x_of = lambda t: box["x"] + 90 + t / 1.0 * (box["width"] - 90 - 12)  # noqa: E731 (editor.js: PADL 90)
            page.mouse.move(x_of(0.5), box["y"] + 14)
            page.mouse.down()
            page.mouse.move(x_of(0.53), box["y"] + 14, steps=3)
            page.mouse.move(x_of(0.55), box["y"] + 14, steps=3)
            page.mouse.up()
            moved = "window.spacetime.editor.scene.constraint.some(c => c.point === 'head_tip' && Math.abs(c.at - 0.55) < 1e-9)"
            _wait(page, moved)
            _wait(page, "window.spacetime.editor.state === 'solved'")
            page.keyboard.press("Control+z")
            _wait(page, "!(" + moved + ")")
            _wait(
                page,
                "window.spacetime.editor.state === 'solved' && window.spacetime.editor.shown === window.spacetime.editor.gen",
            )
            assert len(page.evaluate("window.spacetime.editor.scene.constraint")) == n
            # a bad edit from the page: said, and the motion stays
            shown = page.evaluate("window.spacetime.editor.shown")
            page.evaluate("window.spacetime.editor.edit({op: 'point', time: 0.5, point: 'nose', position: [0, 0, 1]})")
            _wait(page, "document.getElementById('error').textContent.includes('nose')")
            assert page.evaluate("window.spacetime.editor.shown") == shown
            # a second client, a script on the same socket: its edit reaches the page too
            from websockets.exceptions import InvalidStatus
            from websockets.sync.client import connect

            ws_url = f"ws://127.0.0.1:{port}/ws?token={token}"
            with pytest.raises(InvalidStatus):
                connect(ws_url.replace(token, "x" + token), open_timeout=10)
            before = page.evaluate("(() => { const m = window.spacetime.editor.motion; return [m.objective, m.q]; })()")
            with connect(ws_url, open_timeout=10) as ws:
                first = json.loads(ws.recv(timeout=30))
                assert first["type"] == "scene" and first["scene"]["name"] == "luxo-jump"
                weight = 1.5
                ws.send(json.dumps({"type": "edit", "edit": {"op": "objective", "index": 0, "weight": weight}}))
                gen = None
                while True:
                    msg = json.loads(ws.recv(timeout=120))
                    if msg["type"] == "scene" and msg["scene"]["objective"][0].get("weight") == weight:
                        gen = msg["gen"]
                    if gen is not None and msg["type"] == "motion" and msg["gen"] == gen:
                        break
                assert msg["status"] == "solved"
                # effort is the only term: weighting it scales the objective, not the optimal motion
                assert msg["objective"] == pytest.approx(weight * before[0], rel=1e-6)
                np.testing.assert_allclose(np.array(msg["q"]), np.array(before[1]), atol=1e-5)
            _wait(page, f"window.spacetime.editor.shown >= {gen}")
            page_scene = page.evaluate("window.spacetime.editor.scene")
            # save: the scene file and the folder spacetime solve writes
            page.click("#save")
            _wait(page, "!!window.spacetime.editor.saved", timeout=300)
            saved = page.evaluate("window.spacetime.editor.saved")
            browser.close()
        assert errors == []
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
    assert proc.returncode == 0, proc.stderr.read()
    assert saved["status"] == "solved", saved
    check = subprocess.run([str(BIN / "spacetime"), "check", saved["out"]], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    # the scene file reads back as the scene edited, and names the dragged point's target
    scene = tomllib.loads((tmp_path / "edited.toml").read_text())
    (entry,) = [c for c in scene["constraint"] if c.get("point") == "head_tip" and c["at"] == 0.5]
    assert entry["position"] == pytest.approx({"x": edit["position"][0], "z": edit["position"][2]}, abs=1e-12)
    assert scene == page_scene  # the file reads back as the scene edited, exactly
    summary = json.loads((Path(saved["out"]) / "summary.json").read_text())
    assert summary["status"] == "solved"


def _other_addresses() -> list[str]:
    """This machine's addresses other than loopback (where the editor must not listen)."""
    out = []
    try:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.connect(("10.255.255.255", 1))  # no packet is sent: it picks the outgoing interface
        ip = s.getsockname()[0]
        s.close()
        if not ip.startswith("127."):
            out.append(ip)
    except OSError:
        pass
    return out
