"""Exports (glTF, BVH, CSV), read back and compared with spacetime's own forward kinematics (an
implementation independent of the MuJoCo kinematics the exporters use)."""

import csv

import numpy as np
import pygltflib
import pytest

import spacetime as st
from conftest import converged, pose_motion
from spacetime.dynamics import forward_kinematics
from spacetime.io.export import C, euler_zyx
from spacetime.io.scene import load_scene
from spacetime.results import Motion


@pytest.fixture(scope="module")
def luxo(tmp_path_factory):
    m = load_scene("luxo-jump").solve()
    assert converged(m)
    out = m.save(tmp_path_factory.mktemp("luxo"), viewer=False)
    return Motion.load(out), m


def synthetic_motion(ch, K=25, T=1.0, seed=0):
    """A smooth motion of any character (joint angles and a tumbling free root), for checks of
    the geometry of exports; the dynamics play no part in them."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, T, K)
    if not hasattr(ch, "joints"):  # a particle: a parabola-like path
        q = np.column_stack([np.sin(t + i) for i in range(ch.nq)])
    else:
        q = np.tile(np.asarray(ch.rest, float), (K, 1))
    iq = 0
    for j in getattr(ch, "joints", ()):
        if j.type == "free":
            q[:, iq : iq + 3] += np.outer(np.sin(2 * t), [0.3, -0.2, 0.1])
            ang = 1.5 * t
            axis = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
            q[:, iq + 3 : iq + 7] = np.column_stack([np.cos(ang / 2), np.outer(np.sin(ang / 2), axis)])
            iq += 7
        elif j.type == "ball":
            ang = 0.8 * np.sin(3 * t + rng.uniform())
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            q[:, iq : iq + 4] = np.column_stack([np.cos(ang / 2), np.outer(np.sin(ang / 2), axis)])
            iq += 4
        else:
            q[:, iq] += 0.6 * np.sin(2 * np.pi * t + rng.uniform(0, 6))
            iq += 1
    return pose_motion(ch, t, q)


def _subject(which, luxo):
    """(motion, character): luxo's solved jump, or the 3D humanoid tumbling through a free root."""
    if which == "luxo":
        return luxo[0], st.characters.luxo()
    ch = st.characters.humanoid()
    return synthetic_motion(ch), ch


def _accessor(gl, blob, i):
    acc = gl.accessors[i]
    view = gl.bufferViews[acc.bufferView]
    n = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
    dtype = np.uint32 if acc.componentType == pygltflib.UNSIGNED_INT else np.float32
    raw = np.frombuffer(blob, dtype=dtype, count=acc.count * n, offset=view.byteOffset + (acc.byteOffset or 0))
    return raw.reshape(acc.count, n) if n > 1 else raw


def _rot_of_xyzw(q):
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.mark.parametrize("which", ["luxo", "humanoid"])
def test_glb_node_animation_equals_forward_kinematics(which, luxo, tmp_path):
    motion, ch = _subject(which, luxo)
    path = motion.export(tmp_path / "m.glb")
    gl = pygltflib.GLTF2().load(str(path))
    blob = gl.binary_blob()
    fk = forward_kinematics(ch, motion.q)
    assert [n.name for n in gl.nodes] == [b.name for b in ch.bodies]
    anim = gl.animations[0]
    for ch_ in anim.channels:
        node = gl.nodes[ch_.target.node]
        s = anim.samplers[ch_.sampler]
        times = _accessor(gl, blob, s.input)
        np.testing.assert_allclose(times, motion.t - motion.t[0], atol=1e-6)
        out = _accessor(gl, blob, s.output)
        assert out.shape[0] == motion.t.size  # every sample kept
        if ch_.target.path == "translation":
            np.testing.assert_allclose(out, fk["body_position"][node.name] @ C.T, atol=1e-5)
        else:
            R = np.array([_rot_of_xyzw(qq) for qq in out])
            np.testing.assert_allclose(R, C @ fk["body_rotation"][node.name] @ C.T, atol=1e-5)
    # y-up: the character stands along +y in the file; meshes exist for every body with a shape
    assert len(gl.meshes) == sum(1 for n in gl.nodes if n.mesh is not None) > 0
    if which == "luxo":  # the base's box, 0.2 × 0.08 × 0.05 m: its extent along y (up) is 0.05
        base = gl.meshes[gl.nodes[0].mesh].primitives[0]
        v = _accessor(gl, blob, base.attributes.POSITION)
        np.testing.assert_allclose(np.ptp(v, axis=0), [0.2, 0.05, 0.08], atol=1e-6)


def _parse_bvh(text):
    lines = [ln.strip() for ln in text.splitlines()]
    joints, stack, order = {}, [], []
    i = 0
    pending = None
    while lines[i] != "MOTION":
        tok = lines[i].split()
        if tok[0] in ("ROOT", "JOINT"):
            pending = tok[1]
        elif tok[0] == "End":
            pending = None
            i += 4  # End Site { OFFSET }
            continue
        elif tok[0] == "{" and pending is not None:
            joints[pending] = {"parent": stack[-1] if stack else None}
            stack.append(pending)
            order.append(pending)
            pending = None
        elif tok[0] == "}":
            stack.pop()
        elif tok[0] == "OFFSET":
            joints[stack[-1]]["offset"] = np.array([float(x) for x in tok[1:4]])
        elif tok[0] == "CHANNELS":
            joints[stack[-1]]["channels"] = tok[2:]
        i += 1
    frames = int(lines[i + 1].split()[1])
    dt = float(lines[i + 2].split()[2])
    data = np.array([[float(x) for x in ln.split()] for ln in lines[i + 3 : i + 3 + frames]])
    return joints, order, dt, data


def _R(axis, deg):
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


@pytest.mark.parametrize("which", ["luxo", "humanoid"])
def test_bvh_parses_back_to_forward_kinematics(which, luxo, tmp_path):
    motion, ch = _subject(which, luxo)
    path = motion.export(tmp_path / "m.bvh")
    joints, order, dt, data = _parse_bvh(path.read_text())
    assert order == [b.name for b in ch.bodies]  # the kinematic tree, parents first
    assert data.shape[0] == motion.t.size
    assert dt == pytest.approx(motion.t[1] - motion.t[0], abs=1e-8)
    fk = forward_kinematics(ch, motion.q)
    for k in range(0, motion.t.size, 7):
        col = 0
        world = {}
        for name in order:
            j = joints[name]
            p = j["offset"].copy()
            R = np.eye(3)
            for c in j["channels"]:
                v = data[k, col]
                col += 1
                if c.endswith("position"):
                    p[" XYZ".index(c[0]) - 1] += v
                else:
                    R = R @ _R(c[0], v)
            if j["parent"] is None:
                world[name] = (p, R)
            else:
                pp, pR = world[j["parent"]]
                world[name] = (pp + pR @ p, pR @ R)
        for name in order:
            np.testing.assert_allclose(world[name][0], C @ fk["body_position"][name][k], atol=1e-5)
            np.testing.assert_allclose(world[name][1], C @ fk["body_rotation"][name][k] @ C.T, atol=1e-5)
    if which == "luxo":
        # luxo's hinges turn about y (ours), which is −z in the file: Zrotation = −θ, in degrees
        assert joints["lower_arm"]["channels"] == ["Zrotation", "Yrotation", "Xrotation"]
        col = 6  # the root's 6 channels come first
        np.testing.assert_allclose(data[:, col], -np.degrees(motion.q[:, 3]), atol=1e-4)
        np.testing.assert_allclose(data[:, col + 1 : col + 3], 0, atol=1e-4)


def test_euler_angles_rebuild_the_rotation():
    rng = np.random.default_rng(1)
    for _ in range(20):
        z, y, x = rng.uniform(-170, 170), rng.uniform(-85, 85), rng.uniform(-170, 170)
        R = _R("Z", z) @ _R("Y", y) @ _R("X", x)
        np.testing.assert_allclose(euler_zyx(R), [z, y, x], atol=1e-8)


def test_csv_header_units_and_every_sample(luxo, tmp_path):
    motion = luxo[0]
    path = motion.export(tmp_path / "m.csv")
    with open(path) as f:
        header = next(csv.reader(f))
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (motion.t.size, len(header))
    assert header[0] == "t [s]"
    assert "q.theta1 [rad]" in header and "q.x [m]" in header
    assert "tau.theta1 [N·m]" in header and "qdd.z [m/s²]" in header
    assert "force.heel.z [N]" in header and "contact.toe.x [m]" in header
    assert all("[" in h and h.endswith("]") for h in header)
    np.testing.assert_allclose(data[:, 0], motion.t, rtol=1e-9)
    np.testing.assert_allclose(data[:, header.index("q.theta2 [rad]")], motion.q[:, 4], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(
        data[:, header.index("force.toe.z [N]")], motion.contact_force[:, 1, 2], rtol=1e-8, atol=1e-9
    )


def test_fps_resamples_by_interpolation(luxo, tmp_path):
    motion = luxo[0]
    path = motion.export(tmp_path / "m30.csv", fps=30)
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    t = data[:, 0]
    assert t.size == 31 and t[0] == 0 and t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(data[:, 4], np.interp(t, motion.t, motion.q[:, 3]), atol=1e-9)
    # quaternions stay unit after resampling (a tumbling humanoid)
    hm = synthetic_motion(st.characters.humanoid(), K=40)
    out = hm.export(tmp_path / "h.csv", fps=24)
    q = np.loadtxt(out, delimiter=",", skiprows=1)[:, 1 + 3 : 1 + 7]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1, atol=1e-9)


def test_export_errors_name_the_format(luxo, tmp_path):
    with pytest.raises(st.SpacetimeError, match="glb, bvh, csv"):
        luxo[0].export(tmp_path / "m.obj")
    with pytest.raises(st.SpacetimeError, match="fps"):
        luxo[0].export(tmp_path / "m.csv", fps=-1)


MESH_MJCF = """<mujoco model="meshy">
  <asset>
    <mesh name="wedge" vertex="0 0 0  0.2 0 0  0 0.1 0  0 0 0.3"/>
  </asset>
  <worldbody>
    <body name="block" pos="0 0 0.5">
      <freejoint/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom type="mesh" mesh="wedge" rgba="0.9 0.2 0.2 1" contype="0" conaffinity="0"/>
      <geom type="cylinder" size="0.02 0.1" pos="0 0 -0.1" group="3"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_mesh_geoms_travel_into_model_xml_glb_and_viewer(tmp_path):
    from spacetime.viz.viewer import payload

    f = tmp_path / "meshy.xml"
    f.write_text(MESH_MJCF)
    ch = st.load_character(f)
    geoms = ch.bodies[0].geoms
    assert [g.type for g in geoms] == ["mesh"]  # the group-3 collision proxy is left out
    assert len(geoms[0].vertices) == 12 and len(geoms[0].faces) == 12  # 4 vertices, hull of 4 faces
    motion = synthetic_motion(ch, K=10)
    spec = payload(motion)["bodies"][0]["geoms"]
    assert [s["type"] for s in spec] == ["mesh"] and spec[0]["rgba"] == pytest.approx([0.9, 0.2, 0.2, 1])
    gl = pygltflib.GLTF2().load(str(motion.export(tmp_path / "m.glb")))
    prim = gl.meshes[0].primitives[0]
    v = _accessor(gl, gl.binary_blob(), prim.attributes.POSITION)
    assert v.shape == (4, 3)
    # the wedge's edges, wherever MuJoCo's compiler recentred and turned it: 0.1, 0.2 and 0.3 m
    # from one corner, and the three between the others
    d = np.sort(np.linalg.norm(v[:, None] - v[None], axis=2)[np.triu_indices(4, 1)])
    expected = np.sort([0.1, 0.2, 0.3, np.hypot(0.2, 0.1), np.hypot(0.2, 0.3), np.hypot(0.1, 0.3)])
    np.testing.assert_allclose(d, expected, atol=1e-6)


def test_fps_resamples_glb_and_bvh_too(luxo, tmp_path):
    motion = luxo[0]
    gl = pygltflib.GLTF2().load(str(motion.export(tmp_path / "m.glb", fps=24)))
    times = _accessor(gl, gl.binary_blob(), gl.animations[0].samplers[0].input)
    np.testing.assert_allclose(times[:-1], np.arange(times.size - 1) / 24, atol=1e-6)
    assert times[-1] == pytest.approx(1.0)
    _, _, dt, data = _parse_bvh(motion.export(tmp_path / "m.bvh", fps=50).read_text())
    assert dt == pytest.approx(1 / 50) and data.shape[0] == 51
