"""viewer.html: its data against forward kinematics, and the page itself in headless Chromium
(Debian's, installed by `make test`): no console error, no network request, a drawn canvas,
and a picture that follows the scrubber."""

import base64
import json
import re
import shutil

import numpy as np
import pytest

import spacetime as st
from spacetime.dynamics import forward_kinematics
from spacetime.io.scene import load_scene
from spacetime.results import Motion
from spacetime.viz.viewer import BUNDLE, HEADLESS_CHROMIUM_ARGS, MAX_FRAMES, payload, viewer_html
from test_export import synthetic_motion

CHROMIUM = shutil.which("chromium")


def _f32(b64):
    return np.frombuffer(base64.b64decode(b64), dtype=np.float32)


@pytest.fixture(scope="module")
def luxo(tmp_path_factory):
    m = load_scene("luxo-jump").solve()
    out = m.save(tmp_path_factory.mktemp("luxo"))
    return out, m


def test_solve_writes_a_small_self_contained_viewer(luxo):
    out, motion = luxo
    html = (out / "viewer.html").read_text()
    assert len(html.encode()) < 2_000_000  # the figure: under 2 MB for luxo-jump at N = 100
    # nothing to fetch: no external script, stylesheet, image or font, and a CSP that forbids it
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=", html)
    assert "default-src 'none'" in html
    data = json.loads(re.search(r'<script id="motion" type="application/json">(.*?)</script>', html, re.S).group(1))
    assert data["t"] == pytest.approx(list(motion.t))
    assert [b["name"] for b in data["bodies"]] == [b.name for b in st.characters.luxo().bodies]


def test_payload_poses_are_the_forward_kinematics(luxo):
    _, motion = luxo
    data = payload(motion)
    ch = st.characters.luxo()
    fk = forward_kinematics(ch, motion.q)
    pose = _f32(data["pose"]).reshape(motion.t.size, len(ch.bodies), 7)
    for i, b in enumerate(ch.bodies):
        np.testing.assert_allclose(pose[:, i, :3], fk["body_position"][b.name], atol=1e-6)
    cf = _f32(data["contacts"]["force"]).reshape(motion.t.size, 2, 3)
    np.testing.assert_allclose(cf, motion.contact_force, rtol=1e-6, atol=1e-4)
    # the plotted series are the actuated torques and the contact normal forces
    titles = [s["title"] for s in data["series"]]
    assert titles[0].startswith("actuation") and titles[1].startswith("contact forces")
    assert data["series"][0]["names"] == ["theta1", "theta2", "theta3"]
    # the centre of mass: mass-weighted body centres
    com = _f32(data["com"]).reshape(-1, 3)
    masses = np.array([b.mass for b in ch.bodies])
    centres = np.stack(
        [fk["body_position"][b.name] + fk["body_rotation"][b.name] @ np.array(b.com) for b in ch.bodies], axis=1
    )
    np.testing.assert_allclose(com, (masses[None, :, None] * centres).sum(1) / masses.sum(), atol=1e-6)


def test_long_motions_are_downsampled_for_display():
    ch = st.characters.particle()
    m = synthetic_motion(ch, K=100_001, T=1.0)
    data = payload(m)
    assert len(data["t"]) == MAX_FRAMES
    assert data["t"][0] == 0.0 and data["t"][-1] == pytest.approx(1.0)
    assert len(viewer_html(m).encode()) < 2_000_000


def _browser():
    from playwright.sync_api import sync_playwright

    return sync_playwright()


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (make test installs it)")
@pytest.mark.parametrize("scene", ["luxo", "humanoid"])
def test_viewer_in_headless_chromium(scene, luxo, tmp_path):
    assert BUNDLE.exists()
    if scene == "luxo":
        file = luxo[0] / "viewer.html"
    else:  # a loaded MJCF character: shapes from the file, a free root, ball joints
        m = synthetic_motion(st.characters.humanoid(), K=60)
        file = tmp_path / "viewer.html"
        file.write_text(viewer_html(m))
    with _browser() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=list(HEADLESS_CHROMIUM_ARGS), headless=True)
        page = browser.new_page(viewport={"width": 900, "height": 700})
        errors, requests = [], []
        page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: requests.append(r.url))
        page.goto(file.resolve().as_uri())
        wait_until(page, "!!(window.spacetime && window.spacetime.shadows)")
        page.click("#play")  # pause the playback
        assert page.inner_text("#play").endswith("play")
        frames = page.evaluate("window.spacetime.frames")
        page.evaluate("window.spacetime.frame(0)")
        canvas = page.locator("#view canvas")
        a = _png(canvas.screenshot())
        # the canvas is not blank: many colours, and the character's colour is there
        assert len(np.unique(a.reshape(-1, a.shape[2]), axis=0)) > 50
        page.locator("#scrub").fill(str(frames // 2))
        b = _png(canvas.screenshot())
        assert page.input_value("#scrub") == str(frames // 2)
        assert page.inner_text("#clock").startswith(f"{json.loads(_data(file))['t'][frames // 2]:.3f}")
        changed = np.any(a != b, axis=2).mean()
        assert changed > 0.002  # the picture moved with the scrubber
        if scene == "luxo":  # the plots' cursor moved too
            assert page.locator(".plot canvas").count() == 2
            plots = page.locator(".plot canvas").first.screenshot()
            page.locator("#scrub").fill("0")
            assert page.locator(".plot canvas").first.screenshot() != plots
        browser.close()
    assert errors == []
    assert requests == [file.resolve().as_uri()]  # the page itself, nothing else


def wait_until(page, expr: str, timeout: float = 30.0) -> None:
    """Poll a JavaScript expression from Python (page.evaluate goes through the DevTools
    protocol; wait_for_function would evaluate a string inside the page, which the viewer's
    Content-Security-Policy rightly forbids)."""
    import time

    end = time.monotonic() + timeout
    while not page.evaluate(expr):
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {expr}")
        time.sleep(0.02)


def _data(file):
    return re.search(r'<script id="motion" type="application/json">(.*?)</script>', file.read_text(), re.S).group(1)


def _png(data: bytes) -> np.ndarray:
    import io

    import matplotlib.image as mpimg

    return mpimg.imread(io.BytesIO(data), format="png")


def test_motion_view_writes_next_to_the_saved_motion(luxo):
    out, _ = luxo
    m = Motion.load(out)
    (out / "viewer.html").unlink()
    file = m.view(open_browser=False)
    assert file == out / "viewer.html" and file.exists()


def test_a_failed_motion_with_non_finite_numbers_still_gets_a_viewer():
    m = synthetic_motion(st.characters.luxo(), K=20)
    m.q[5:8] = np.nan
    m.summary["objective"] = float("nan")
    m.summary["status"] = "diverged"
    html = viewer_html(m)
    data = json.loads(re.search(r'<script id="motion" type="application/json">(.*?)</script>', html, re.S).group(1))
    assert data["objective"] is None and all(np.isfinite(data["extent"]))


def test_ski_jump_shows_the_take_off_platform_above_the_lower_floor(tmp_path):
    m = load_scene("luxo-ski").solve()
    for motion in (m, Motion.load(m.save(tmp_path, viewer=False))):  # from the task, and from the files alone
        data = payload(motion)
        assert data["floor"] == pytest.approx(-0.2, abs=1e-6)
        (pf,) = data["platforms"]
        assert pf["height"] == pytest.approx(0.0, abs=1e-6)
        # under the base's heel and toe (x = ∓0.1) at take-off
        assert pf["lo"][0] == pytest.approx(-0.1, abs=1e-3) and pf["hi"][0] == pytest.approx(0.1, abs=1e-3)
