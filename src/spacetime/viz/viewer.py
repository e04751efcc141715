"""The web viewer: one self-contained ``viewer.html`` that plays a motion offline.

The page is three.js (a pinned npm dependency, bundled with the viewer's own script by esbuild
into ``_viewer.js`` when the package is built: ``make viewer``) and the motion's data, both
inlined; it makes no network request. Shapes, body poses and the centre of mass come from MuJoCo
on the motion's ``model.xml``, so every character — built-in or loaded from MJCF/URDF, meshes
included — is drawn the same way, without special cases.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

from spacetime.core import interrupt
from spacetime.core.errors import SpacetimeError
from spacetime.model.load import geoms_of
from spacetime.results.check import mujoco_model
from spacetime.results.units import coord_units

MAX_FRAMES = 2000  # the viewer downsamples longer motions for display (docs/design.md)
# how the tests and the benchmarks start Debian's chromium headless: software WebGL (no GPU here),
# and none of the background connections a closed network refuses
HEADLESS_CHROMIUM_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
BUNDLE = Path(__file__).resolve().parent / "_viewer.js"


def _b64(a, dtype=np.float32) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def display_frames(K: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Indices of the samples the viewer shows: all of them up to ``max_frames``, else evenly
    spread ones, first and last included."""
    if K <= max_frames:
        return np.arange(K)
    return np.unique(np.round(np.linspace(0, K - 1, max_frames)).astype(int))


def body_poses(motion, frames=None):
    """World poses of every body at the given samples, from MuJoCo's forward kinematics on the
    motion's model.xml: (names, pos (F, B, 3), quat (F, B, 4) w-x-y-z, com (F, 3), model)."""
    import mujoco

    if motion.model_xml is None:
        raise SpacetimeError("the motion has no model.xml; save it with motion.save(out) or solve it again")
    m = mujoco_model(motion.model_xml, motion)[1]
    d = mujoco.MjData(m)
    idx = np.arange(motion.t.size) if frames is None else np.asarray(frames)
    B = m.nbody - 1
    pos = np.empty((idx.size, B, 3))
    quat = np.empty((idx.size, B, 4))
    com = np.empty((idx.size, 3))
    for i, k in enumerate(idx):
        d.qpos[:] = motion.q[k]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        pos[i] = d.xpos[1:]
        quat[i] = d.xquat[1:]
        com[i] = d.subtree_com[0]
    names = [m.body(b).name for b in range(1, m.nbody)]
    return names, pos, quat, com, m


def _geoms(m, body: int) -> list[dict]:
    """The body's visual shapes as the page wants them (mesh arrays base64-encoded)."""
    out = []
    for g in geoms_of(m, body):
        spec = {"type": g.type, "size": list(g.size), "pos": list(g.pos), "quat": list(g.quat), "rgba": list(g.rgba)}
        if g.type == "mesh":
            spec["vertices"] = _b64(g.vertices)
            spec["faces"] = _b64(g.faces, np.uint32)
        out.append(spec)
    if not out:  # a body without shapes: a thin rod to each child and a ball at its origin
        r = 0.01
        out.append({"type": "sphere", "size": [2 * r, 0, 0], "pos": [0, 0, 0], "quat": [1, 0, 0, 0], "rgba": _GREY})
        for c in np.flatnonzero(m.body_parentid == body):
            if c == body:
                continue
            p = np.asarray(m.body_pos[c], float)
            L = float(np.linalg.norm(p))
            if L < 1e-9:
                continue
            out.append(
                {"type": "capsule", "size": [r, L / 2, 0], "pos": list(p / 2), "quat": _z_to(p / L), "rgba": _GREY}
            )
    return out


_GREY = [0.6, 0.62, 0.66, 1.0]


def _z_to(u) -> list[float]:
    """The unit quaternion (w, x, y, z) turning the z axis onto the unit vector u."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ u)
    if c < -1 + 1e-12:
        return [0.0, 1.0, 0.0, 0.0]
    axis = np.cross(z, u)
    q = np.array([1 + c, *axis])
    return list(q / np.linalg.norm(q))


def payload(motion, max_frames: int = MAX_FRAMES) -> dict:
    """The data viewer.html plays (every array as little-endian float32, base64)."""
    frames = display_frames(motion.t.size, max_frames)
    names, pos, quat, com, m = body_poses(motion, frames)
    pose = np.concatenate([pos, quat], axis=2)
    cp = motion.contact_point[frames]
    cf = motion.contact_force[frames]
    reach = _reach(m)[None, :, None]  # each body's shapes lie within this distance of its origin
    lo = np.minimum((pos - reach).min(axis=(0, 1)), com.min(axis=0))
    hi = np.maximum((pos + reach).max(axis=(0, 1)), com.max(axis=0))
    if cp.size:
        lo, hi = np.minimum(lo, cp.min(axis=(0, 1))), np.maximum(hi, cp.max(axis=(0, 1)))
    mass = float(m.body_subtreemass[0])
    g = float(np.linalg.norm(m.opt.gravity)) or 9.81
    series = []
    tau = motion.tau[frames]
    driven = [j for j in range(tau.shape[1]) if np.any(motion.tau[:, j] != 0)]
    if driven:
        units = [{"m/s": "N", "rad/s": "N·m"}[u] for u in coord_units(m)[1]]
        series.append(
            {
                "title": "actuation: generalized forces (" + ", ".join(sorted({units[j] for j in driven})) + ")",
                "names": [str(motion.dof_names[j]) for j in driven],
                "data": _b64(tau[:, driven]),
            }
        )
    rest = getattr(motion, "muscle_rest", None)
    if rest is not None and rest.size:
        series.append(
            {
                "title": "muscle rest angles (rad)",
                "names": [str(n) for n in motion.muscle_name],
                "data": _b64(rest[frames]),
            }
        )
    if cf.shape[1]:
        series.append(
            {
                "title": "contact forces: normal component (N)",
                "names": [str(n) for n in motion.contact_name],
                "data": _b64(cf[:, :, 2]),
            }
        )
    grounds = _grounds(motion)
    floor = min(grounds) if grounds else 0.0
    return {
        "name": str(motion.summary.get("character", "")),
        "status": str(motion.summary.get("status", "")),
        "objective": finite_number(motion.summary.get("objective")),
        "samples": int(motion.t.size),
        "t": [finite_number(x) or 0.0 for x in motion.t[frames]],
        "bodies": [{"name": n, "geoms": _geoms(m, b + 1)} for b, n in enumerate(names)],
        "pose": _b64(pose),
        "com": _b64(com),
        "contacts": {
            "names": [str(n) for n in motion.contact_name],
            "point": _b64(cp),
            "force": _b64(cf),
        },
        "series": series,
        # a failed solve may hold non-finite numbers: the page still opens (JSON has no NaN)
        "extent": [float(x) for x in np.nan_to_num(np.concatenate([lo, hi]), nan=0.0, posinf=1.0, neginf=-1.0)],
        "floor": finite_number(floor) or 0.0,
        # higher grounds than the floor (a platform to take off from): height and the x-y range
        # of the contact points standing on it
        "platforms": [
            {"height": h, "lo": [float(v) for v in r[0]], "hi": [float(v) for v in r[1]]}
            for h, r in grounds.items()
            if h > floor + 1e-9
        ],
        "weight": finite_number(mass * g) or 1.0,
    }


def _grounds(motion) -> dict:
    """{ground height: (lowest (x, y), highest (x, y)) of the contact points on it}: from the
    task's contact phases when the motion has its task, else from where contact forces push."""
    cp, cf = motion.contact_point, motion.contact_force
    out: dict = {}

    def add(h, pts):
        if pts.size == 0 or not np.isfinite(pts).all():
            return
        lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
        if h in out:
            lo, hi = np.minimum(lo, out[h][0]), np.maximum(hi, out[h][1])
        out[h] = (lo, hi)

    task = getattr(motion, "task", None)
    if task is not None and getattr(task, "contacts", None):
        names = [str(n) for n in motion.contact_name]
        dt = task.duration / max(motion.t.size - 1, 1)  # the samples' nominal spacing (any representation)
        for ph in task.contacts:
            ks = range(int(np.ceil(ph.start / dt - 1e-6)), min(int(np.floor(ph.end / dt + 1e-6)) + 1, motion.t.size))
            cols = [names.index(n) for n in ph.points if n in names]
            ks = list(ks)
            add(float(ph.ground), cp[np.ix_(ks, cols)].reshape(-1, 3) if ks and cols else np.zeros((0, 3)))
    elif cf.size:
        on = cf[:, :, 2] > 1e-6
        for h in np.unique(np.round(cp[:, :, 2][on], 4)):
            sel = on & (np.abs(cp[:, :, 2] - h) < 1e-3)
            add(float(h), cp[sel])
    return out


def finite_number(x):
    """x as a float, or None when it is no finite number (JSON has no NaN)."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if np.isfinite(x) else None


def _reach(m) -> np.ndarray:
    """Per body (1 …): the largest distance of its shapes from its origin (a bounding sphere)."""
    r = np.zeros(m.nbody - 1)
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g]) - 1
        if b < 0:
            continue
        if m.geom_type[g] == 7:
            k = int(m.geom_dataid[g])
            v = m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]]
            ext = float(np.linalg.norm(v, axis=1).max(initial=0.0))
        else:
            ext = float(m.geom_rbound[g])
        r[b] = max(r[b], float(np.linalg.norm(m.geom_pos[g])) + ext)
    return r


def script_text() -> str:
    """The viewer's script, ready to inline in a page (also the editor's: spacetime.edit.page)."""
    if not BUNDLE.exists():
        raise SpacetimeError(
            f"the viewer's script {BUNDLE.name} is not built; run `make viewer` (it needs Node.js and npm) "
            "or install spacetime from a built wheel"
        )
    return BUNDLE.read_text().replace("</script", "<\\/script")


def viewer_html(motion, max_frames: int = MAX_FRAMES) -> str:
    """The text of viewer.html for the motion."""
    script = script_text()
    data = json.dumps(payload(motion, max_frames), separators=(",", ":"), allow_nan=False)
    data = data.replace("</", "<\\/")  # never closes the script element early
    title = f"spacetime · {motion.summary.get('character', 'motion')}"
    s = motion.summary
    info = (
        f"{s.get('character', '')} · {s.get('status', '')} · objective {s.get('objective', float('nan')):.5g} · "
        f"{motion.t.size} samples · {s.get('iterations', '?')} iterations of {s.get('solver', '?')}"
    )
    return _PAGE.format(
        title=escape_html(title),
        info=escape_html(info),
        data=data,
        style=STYLE,
        bar=BAR,
        script=script,
    )


def escape_html(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def write_viewer(motion, path, max_frames: int = MAX_FRAMES) -> Path:
    """Write viewer.html for the motion to ``path`` (a file, or a folder to hold viewer.html)."""
    path = Path(path)
    if path.suffix != ".html":
        path = path / "viewer.html"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(viewer_html(motion, max_frames), encoding="utf-8")
    return path


# the playback bar under the view, shared with the editor's page (spacetime.edit.page)
BAR = """  <div id="bar">
    <button id="play">pause</button>
    <input id="scrub" type="range" min="0" max="0" step="1" value="0" aria-label="time">
    <label>speed <select id="speed">
      <option value="0.1">0.1×</option><option value="0.25">0.25×</option><option value="0.5">0.5×</option>
      <option value="1" selected>1×</option><option value="2">2×</option></select></label>
    <span id="clock"></span>
  </div>"""

# the page's style, shared with the editor's page, which adds its own
STYLE = """html, body { margin: 0; height: 100%; font: 13px system-ui, sans-serif; color: #222; background: #f7f8fa; }
#app { display: flex; flex-direction: column; height: 100%; }
#view { flex: 1 1 60%; min-height: 240px; position: relative; }
#view canvas { display: block; }
#info { position: absolute; left: 8px; top: 6px; color: #445; background: #ffffffb0; padding: 2px 6px; border-radius: 4px; }
#bar { display: flex; gap: 10px; align-items: center; padding: 6px 10px; background: #fff; border-top: 1px solid #dde; }
#scrub { flex: 1; }
#clock { font-variant-numeric: tabular-nums; min-width: 12em; text-align: right; }
#plots { display: flex; gap: 8px; padding: 6px 8px; flex: 0 0 auto; }
.plot { flex: 1; min-width: 0; background: #fff; border: 1px solid #dde; border-radius: 4px; padding: 4px; }
.plot canvas { width: 100%; height: 150px; display: block; cursor: crosshair; }
.ptitle { font-weight: 600; margin-bottom: 2px; }
.legend { font-size: 11px; display: flex; flex-wrap: wrap; gap: 2px 10px; }
button, select { font: inherit; }
"""

_PAGE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data: blob:">
<title>{title}</title>
<style>
{style}</style>
</head>
<body>
<div id="app">
  <div id="view"><div id="info">{info}</div></div>
{bar}
  <div id="plots"></div>
</div>
<script id="motion" type="application/json">{data}</script>
<script>{script}</script>
</body>
</html>
"""


def open_viewer(motion, path=None, open_browser: bool = True) -> Path:
    """Write the motion's viewer.html and open it in the default browser (from disk: the page
    needs no server). ``path``: a file or folder; default: the folder the motion was loaded
    from, else a new temporary folder."""
    import tempfile
    import webbrowser

    if path is None:
        folder = getattr(motion, "folder", None)
        path = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="spacetime-"))
    file = write_viewer(motion, path)
    if open_browser:
        webbrowser.open(file.resolve().as_uri())
    return file


def serve(folder, port: int = 0, open_browser: bool = True):
    """Serve ``folder`` on 127.0.0.1 only (never another interface) until interrupted; returns
    after Ctrl-C. ``port`` 0 picks a free one."""
    import functools
    import http.server
    import webbrowser

    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(folder))
    try:
        server = http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
    except OSError as e:
        raise SpacetimeError(
            f"--port: cannot serve on 127.0.0.1:{port} ({e.strerror or e}); give another port, or 0"
        ) from None
    with server as httpd:
        url = f"http://127.0.0.1:{httpd.server_address[1]}/viewer.html"
        print(f"serving {folder} at {url} (Ctrl-C stops)", flush=True)
        if open_browser:
            webbrowser.open(url)
        try:
            httpd.serve_forever()
        except (KeyboardInterrupt, interrupt.Interrupted):  # (the command's handler raises the latter)
            pass
