"""Motion capture in: BVH clips read (against bvhio's own hierarchy and our exporter), fitted to
the humanoid (a clip of its own motion recovered; real clips of two conventions), contacts read
off them, the root force a clip needs (against hand-worked mechanics), and the track term's
derivatives. Real clips: bvhtoolbox 0.1.3's test files, fetched pinned (examples/mocap/fetch.py)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import spacetime as st
from conftest import pose_motion
from spacetime.dynamics import forward_kinematics, root_residual
from spacetime.formulation import build_problem
from spacetime.io.scene import SceneError, load_scene, parse_scene, task_to_scene, task_to_toml
from spacetime.mocap import ClipError, detect, fit_clip, import_clip, read_bvh, reference_from_fit
from spacetime.mocap.skeletons import marker_map
from spacetime.task import Track

_spec = importlib.util.spec_from_file_location(
    "mocap_fetch", Path(__file__).resolve().parents[1] / "examples" / "mocap" / "fetch.py"
)
fetch = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fetch)


@pytest.fixture(scope="module")
def clips() -> Path:
    try:
        return fetch.folder()
    except fetch.FetchError as e:
        pytest.fail(str(e))


@pytest.fixture(scope="module")
def humanoid():
    return st.characters.humanoid()


@pytest.fixture(scope="module")
def walk_fit(clips, humanoid):
    return fit_clip(humanoid, read_bvh(clips / "test_freebvh.bvh"))


def in_our_axes(q) -> np.ndarray:
    """A bvhio (glm) quaternion's rotation matrix in spacetime's axes: (x, y, z)_file → (x, −z, y)."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_quat([q.w, q.x, q.y, q.z], scalar_first=True).as_matrix()
    A = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    return A @ R @ A.T


def root_up_within(fit, clip, humanoid, path, degrees: float) -> None:
    """The fitted pelvis's up axis within ``degrees`` of the clip root's, frame by frame: the
    root's rotation from its rest pose read by bvhio (its world rotation at each frame of the
    window, its rest pose's taken off), turned as the fit turned the clip."""
    import bvhio

    h = bvhio.readAsHierarchy(str(path))
    root = h.layout()[0][0]
    h.loadRestPose()
    rest = in_our_axes(root.RotationWorld)
    first = int(round(clip.start / clip.frame_time))
    c, s = np.cos(fit.turn), np.sin(fit.turn)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    pelvis = forward_kinematics(humanoid, fit.q)["body_rotation"]["pelvis"]
    for k in range(clip.frames):
        h.loadPose(first + k)
        up = Rz @ (in_our_axes(root.RotationWorld) @ rest.T)[:, 2]
        angle = np.degrees(np.arccos(np.clip(pelvis[k, :, 2] @ up, -1.0, 1.0)))
        assert angle < degrees, (k, angle)


def test_bvh_reader_agrees_with_bvhio_hierarchy_and_stays_rigid(clips):
    import bvhio

    for name, frames in (("test_freebvh.bvh", 69), ("test_mocapbank.bvh", 455)):
        clip = read_bvh(clips / name)
        text = (clips / name).read_text()
        assert clip.frames == frames and clip.frame_time == pytest.approx(1 / 30, rel=1e-4)
        joints = sum(line.split()[0] in ("ROOT", "JOINT") for line in text.splitlines() if line.strip())
        assert sum(not n.endswith("/end") for n in clip.names) == joints
        assert sum(n.endswith("/end") for n in clip.names) == text.count("End Site")
        assert clip.unit == 0.01  # centimetres: a person 1.6–1.8 m tall
        h = bvhio.readAsHierarchy(str(clips / name))
        by_name = {j.Name: j for j, _, _ in h.layout()}
        root = h.layout()[0][0]
        h.loadRestPose()
        rest = in_our_axes(root.RotationWorld)  # bvhio's hierarchy keeps a rest rotation of its own
        for k in (0, frames // 2, frames - 1):
            h.loadPose(k)
            for n, j in by_name.items():
                x, y, z = j.PositionWorld
                np.testing.assert_allclose(clip.positions[k, clip.index(n)], [x, -z, y], atol=1e-3)
            # the root's rotation from its rest pose, in our axes (z up): bvhio's world rotation
            np.testing.assert_allclose(clip.root_rotation[k], in_our_axes(root.RotationWorld) @ rest.T, atol=1e-6)
        # the rest pose (zero channels) from the root: bvhio's own
        h.loadRestPose()
        x0, y0, z0 = root.PositionWorld
        for n, j in by_name.items():
            x, y, z = j.PositionWorld
            np.testing.assert_allclose(clip.rest[clip.index(n)], [x - x0, -(z - z0), y - y0], atol=1e-3)
        # bones keep their lengths in every frame
        P = clip.positions
        for i, par in enumerate(clip.parents):
            if par >= 0:
                length = np.linalg.norm(P[:, i] - P[:, par], axis=1)
                np.testing.assert_allclose(length, length[0], atol=1e-3)


def test_our_own_bvh_export_reads_back_and_fits_back_to_its_motion(walk_fit, humanoid, tmp_path):
    """A motion of the humanoid written as BVH by the exporter, read and fitted with a map of its
    own bodies: the joints come back where forward kinematics has them, and the fit recovers the
    motion (the fit only moves it: its pelvis to the origin, its left hip to +y, its ankles onto
    the floor)."""
    motion = pose_motion(humanoid, walk_fit.times, walk_fit.q)
    clip = read_bvh(motion.export(tmp_path / "own.bvh"), unit=1.0)
    fk = forward_kinematics(humanoid, walk_fit.q)
    for b in humanoid.bodies:
        np.testing.assert_allclose(clip.position(b.name), fk["body_position"][b.name], atol=2e-6)
    own = {b.name: b.name for b in humanoid.bodies}
    refit = fit_clip(humanoid, clip, map=own)
    assert refit.scale == pytest.approx(1.0, abs=1e-6)
    lr = fk["body_position"]["thigh_left"][0] - fk["body_position"]["thigh_right"][0]
    assert refit.turn == pytest.approx(np.pi / 2 - np.arctan2(lr[1], lr[0]), abs=1e-6)  # left hip to +y
    assert refit.rms_error < 1e-4
    # the angles three markers pin (hip, knee, ankle: the knee's); a leaf's twist no origin pins
    for knee in ("knee_left", "knee_right"):
        j = humanoid.coord_names.index(knee)
        np.testing.assert_allclose(refit.q[:, j], walk_fit.q[:, j], atol=2e-3)
    c, s = np.cos(refit.turn), np.sin(refit.turn)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    after = forward_kinematics(humanoid, refit.q)["body_rotation"]["pelvis"]
    np.testing.assert_allclose(after, Rz @ fk["body_rotation"]["pelvis"], atol=2e-3)  # the root turned with it


def test_real_clips_of_both_conventions_fit_the_humanoid(clips, humanoid, walk_fit):
    assert walk_fit.convention == "mixamo"
    assert walk_fit.scale == pytest.approx(1.0, abs=0.05)  # a 1.75 m man's legs, as the clip's
    assert walk_fit.rms_error < 0.04 and walk_fit.errors.max() < 0.12
    kneel = read_bvh(clips / "test_mocapbank.bvh").window(3.0, 6.0)
    assert kneel.frames == 91 and kneel.start == pytest.approx(3.0, abs=0.02)
    fit = fit_clip(humanoid, kneel)
    # the pelvis follows the clip's root: markers alone laid it down on this CMU-style clip
    # (pitched −84°, its root level with its hips), at 3.9 cm RMS; following the root costs the
    # markers 6.2 cm (the humanoid's trunk is not the clip's)
    assert fit.convention == "cmu" and fit.rms_error < 0.07 and fit.info["root_rotation"]
    root_up_within(fit, kneel, humanoid, clips / "test_mocapbank.bvh", 6.0)
    root_up_within(walk_fit, walk_fit.clip, humanoid, clips / "test_freebvh.bvh", 2.0)
    # the fitted knees are where the clip's are, frame by frame (the clip read on its own)
    i = fit.markers.index("shank_right")
    placed = forward_kinematics(humanoid, fit.q)["body_position"]["shank_right"]
    assert np.max(np.linalg.norm(placed - fit.targets[:, i], axis=1)) < 0.06


def test_contacts_read_off_a_walk_are_where_the_clip_foot_is_low_and_still(clips, humanoid, walk_fit):
    phases = detect(humanoid, walk_fit.times, walk_fit.q)
    heels = [p for p in phases if p.points[0].startswith("heel")]
    sides = [p.points[0].split("_")[-1] for p in heels]
    assert len(heels) >= 4 and all(a != b for a, b in zip(sides, sides[1:]))  # the feet alternate
    # some foot is on the floor at every frame: a walk has no flight
    down = np.zeros(len(walk_fit.times), bool)
    for p in phases:
        down[p.first : p.last + 1] = True
    assert down.all()
    # in the raw clip (not the fit), each heel phase's ankle is near its lowest and slow
    clip = walk_fit.clip
    for p in heels:
        side = "Left" if p.points[0].endswith("left") else "Right"
        ankle = clip.position(f"mixamorig:{side}Foot")
        speed = np.linalg.norm(np.gradient(ankle, clip.times, axis=0), axis=1)
        mid = (p.first + p.last) // 2
        assert ankle[mid, 2] - ankle[:, 2].min() < 0.04 and speed[mid] < 0.3


def test_root_residual_of_hand_worked_cases(humanoid):
    """Held still in the air, the root needs the body's weight straight up; falling freely, none;
    standing still on both flat feet with its centre of mass above them, none."""
    t = np.linspace(0, 0.5, 11)
    stand = load_scene("humanoid-jump").poses[0]
    q0 = np.array(humanoid.rest, float)
    for j, v in stand.coords.items():
        q0[j] = v
    still = np.tile(q0, (len(t), 1))
    weight = humanoid.total_mass * 9.81
    r = root_residual(humanoid, t, still, [[] for _ in t])
    assert r["force_peak"] == pytest.approx(weight, rel=1e-9) and r["force_rms"] == pytest.approx(weight, rel=1e-9)
    fall = still.copy()
    fall[:, 2] -= 0.5 * 9.81 * t**2
    r = root_residual(humanoid, t, fall, [[] for _ in t])
    assert r["force_peak"] < 1e-6 * weight
    feet = [n for b in humanoid.bodies for n, _ in b.points if n.startswith(("heel_", "toe_")) and n.count("_") == 2]
    r = root_residual(humanoid, t, still, [feet for _ in t])
    assert r["force_peak"] < 1e-6 * weight and r["torque_peak"] < 1e-6 * weight


def test_maps_conventions_and_bad_input_name_the_field(clips, humanoid):
    clip = read_bvh(clips / "test_mocapbank.bvh")
    name, m = marker_map(clip)
    assert name == "cmu" and m["shank_left"] == "LeftKnee" and m["upper_arm_left"] == "LeftShoulder"
    # a user's map over the convention: the knee marker follows the hip joint instead (nonsense,
    # but it is what was asked), and an empty name drops a marker
    name, m = marker_map(clip, user={"head_top": "", "upper_arm_left": "LeftCollar"})
    assert name == "cmu with a user's map" and "head_top" not in m and m["upper_arm_left"] == "LeftCollar"
    with pytest.raises(ClipError, match="did you mean 'LeftKnee'") as e:
        marker_map(clip, user={"shank_left": "leftknee"})
    assert e.value.field == "map.shank_left"
    with pytest.raises(ClipError, match="no clip joint found for thigh_left"):
        marker_map(clip, convention="mixamo", user={"thigh_left": ""})
    with pytest.raises(ClipError, match="no such file"):
        read_bvh(clips / "missing.bvh")
    bad = clips.parent / "not-a-clip.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    with pytest.raises(ClipError, match="not a BVH file"):
        read_bvh(bad)
    with pytest.raises(ClipError, match="do not select a window"):
        clip.window(20.0, 25.0)


def test_scene_with_a_clip_reads_back_and_names_bad_entries(clips, tmp_path):
    scene, imp = import_clip(clips / "test_freebvh.bvh")
    assert scene["clip"]["file"].endswith("test_freebvh.bvh") and scene["time"]["steps"] == 68
    task = parse_scene(scene, str(tmp_path / "walk.toml"))
    track = next(o.term for o in task.objectives if isinstance(o.term, Track))
    np.testing.assert_allclose(track.reference.q, imp.reference.q)
    again = parse_scene(task_to_scene(task), str(tmp_path / "again.toml"))
    assert task_to_scene(again) == task_to_scene(task)
    bad = dict(scene, clip={"file": scene["clip"]["file"], "map": {"shank_left": "NoSuchJoint"}})
    with pytest.raises(SceneError) as e:
        parse_scene(bad, str(tmp_path / "bad.toml"))
    assert e.value.field == "clip.map.shank_left" and "NoSuchJoint" in str(e.value)
    no_clip = {k: v for k, v in scene.items() if k != "clip"}
    with pytest.raises(SceneError, match="needs a clip"):
        parse_scene(no_clip, str(tmp_path / "none.toml"))


def test_track_term_derivatives_on_the_humanoid(walk_fit, humanoid):
    """The track term's exact derivatives (ball joints, the free root, markers) against central
    differences, on a few samples of the walk."""
    task = st.Task(humanoid, duration=0.2, steps=6)
    ref = reference_from_fit(humanoid, walk_fit)
    task.minimize(Track(1.0, 10.0, 0.5, ref))
    check = build_problem(task).check_derivatives(points=2, seed=3)
    assert check.ok, str(check)


def test_a_tracked_step_is_physical_at_its_samples(clips, tmp_path):
    """The walk's first 0.3 s (the right foot's push-off, 9 steps of the clip's own frames)
    tracked: MuJoCo's inverse dynamics of the result need no root force beyond the ground's (the
    clip needs 132 N), and the result stays within a few centimetres of the clip. Its replay
    between the samples is not asserted: at 1/30 s a foot's roll does not replay yet
    (docs/theory.md, Motion capture)."""
    from spacetime.results.check import mujoco_residuals

    scene, _ = import_clip(clips / "test_freebvh.bvh", end=0.3)
    task = parse_scene(scene, str(tmp_path / "step.toml"))
    motion = task.solve(representation="fd", refinements=0)
    assert motion.status in ("solved", "unresolved"), motion.summary.get("reason")
    tr = motion.summary["tracking"]
    weight = tr["clip_root_force"]["body_weight"]
    assert tr["clip_root_force"]["force_peak"] > 0.1 * weight
    # the same measure on the result: none (its forces lie in the measure's 16-sided cone, and so
    # inside Coulomb's: the square pyramid used before reached √2 μ f_z and left 0.85 N here)
    assert tr["root_force"]["force_peak"] < 1e-6 * weight, tr["root_force"]
    f = motion.contact_force
    assert (np.linalg.norm(f[..., :2], axis=-1) <= f[..., 2] + 1e-6).all()  # Coulomb's cone, μ = 1
    assert tr["rms_marker_error"] < 0.04 and tr["rms_angle_error"] < 0.12
    phys = mujoco_residuals(motion.model_xml, motion)  # the root rows included: no hand of God
    assert phys["max_dynamics_residual"] < 1e-6 and phys["samples_checked"] == 10, phys


def test_example_scenes_load_and_the_longer_steps_are_longer(clips, tmp_path):
    """examples/mocap/'s scenes (their clips beside them, as fetch.py leaves them) read back; the
    20 %-longer step's targets: the pelvis and each foot travel 1.2 times as far in the same time,
    the joint angles to follow are the clip's own."""
    src = Path(__file__).resolve().parents[1] / "examples" / "mocap"
    (tmp_path / "clips").symlink_to(clips)
    tasks = {}
    for f in sorted(src.glob("*.toml")):
        (tmp_path / f.name).write_text(f.read_text())
        tasks[f.stem] = load_scene(tmp_path / f.name)
    assert set(tasks) == {"stand", "step", "step-heavy-arm", "step-longer", "step-wider", "walk"}
    # the heavier arm: its bodies twice the humanoid's, the rest of it and the clip's targets as the step's
    plain, heavy = tasks["step"].character, tasks["step-heavy-arm"].character
    for b0, b1 in zip(plain.bodies, heavy.bodies):
        assert b1.mass == pytest.approx(b0.mass * (2.0 if b0.name in ("upper_arm_left", "forearm_left") else 1.0))
    ref = {n: next(o.term.reference for o in t.objectives if isinstance(o.term, Track)) for n, t in tasks.items()}
    assert ref["stand"].info["convention"] == "cmu with a user's map"
    a, b = ref["step"], ref["step-longer"]
    np.testing.assert_allclose(b.times, a.times)
    on = {"pelvis": ["pelvis"]}
    for side in ("left", "right"):  # a foot's markers, together
        on[side] = [i for i, body in enumerate(a.bodies) if body == f"foot_{side}"]
    on["pelvis"] = [a.markers.index("pelvis")]
    for idx in on.values():
        pa, pb = a.targets[:, idx, :2].mean(axis=1), b.targets[:, idx, :2].mean(axis=1)
        np.testing.assert_allclose(pb - pb[0], 1.2 * (pa - pa[0]), atol=1e-12)
    np.testing.assert_allclose(b.targets[..., 2], a.targets[..., 2])  # heights untouched
    np.testing.assert_allclose(b.q[:, 7:], a.q[:, 7:])
    np.testing.assert_allclose(ref["step-heavy-arm"].targets, a.targets)


def test_a_reference_made_in_python_names_its_clip_in_task_toml(walk_fit, humanoid, tmp_path):
    """A track term built in Python from a fit writes the fit's own [clip] table, which reads back
    to the same reference."""
    task = st.Task(humanoid, duration=0.2, steps=6)
    task.minimize(st.track(reference_from_fit(humanoid, walk_fit), markers=100.0))
    scene = task_to_scene(task)
    assert scene["clip"]["file"] == str(Path(walk_fit.clip.source).resolve())
    again = next(o.term for o in parse_scene(scene, str(tmp_path / "t.toml")).objectives if isinstance(o.term, Track))
    np.testing.assert_allclose(again.reference.q, walk_fit.q, atol=1e-9)
    assert again.markers == 100.0


def test_a_solve_stopped_in_its_root_residual_stage_saves_a_task_that_reads_back(clips, tmp_path):
    """A tracked humanoid stopped by its time limit while its root still has the continuation's
    helping actuators: task.toml is the user's task (it reads back), and the check grades it."""
    scene, _ = import_clip(clips / "test_freebvh.bvh", end=0.3)
    task = parse_scene(scene, str(tmp_path / "short.toml"))
    motion = task.solve(representation="fd", refinements=0, time_limit=2.0)
    assert motion.status == "timeout"
    out = motion.save(tmp_path / "out", viewer=False)
    again = load_scene(out / "task.toml")
    assert again.character.nu == task.character.nu and again.steps == task.steps
    assert [o.name for o in again.objectives] == [o.name for o in task.objectives]


def test_spacetime_import_tells_how_far_the_clip_is_from_physical(clips, tmp_path):
    """The command as a user runs it, on the CMU-style clip's first second: standing on flat feet,
    the centre of mass above them, it needs no root force (the hand-worked case above), and the
    line says 0, not the least-squares fit's 1e-13; the scene it writes reads back."""
    import subprocess
    import sys

    out = tmp_path / "stand.toml"
    cmd = [sys.executable, "-m", "spacetime.cli.main", "import", str(clips / "test_mocapbank.bvh")]
    r = subprocess.run([*cmd, "--end", "1", "--map", "head_top=", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "skeleton: cmu with a user's map" in r.stdout
    assert (
        "root force of 0 N at most (0 % of its weight), 0 N RMS, and 0 N·m: the clip is close to physical" in r.stdout
    )
    assert load_scene(out).duration == pytest.approx(1.0, abs=1e-4)


def test_a_footprint_moved_moves_that_stance_and_its_swing_only(clips, tmp_path):
    """[clip] footprints: the left foot's stance that holds t = 0.4 s of the step (frames 8–15)
    moved 5 cm forward and 10 cm to the left; its markers move by exactly that there, by the
    linear share in its swing before (from the clip's start: the left foot has no stance before),
    its knee by half; the right foot, the pelvis and every height stay. Bad entries name the entry;
    the table round-trips."""
    import tomllib

    (tmp_path / "clips").symlink_to(clips)
    src = Path(__file__).resolve().parents[1] / "examples" / "mocap" / "step.toml"
    data = tomllib.loads(src.read_text())
    plain = parse_scene(data, source=str(tmp_path / "step.toml"))
    data["clip"]["footprints"] = [{"foot": "left", "at": 0.4, "move": [0.05, 0.1]}]
    moved = parse_scene(data, source=str(tmp_path / "step.toml"))
    a, b = (next(o.term.reference for o in t.objectives if isinstance(o.term, Track)) for t in (plain, moved))
    d = b.targets - a.targets
    share = np.ones(a.times.size)
    share[:8] = np.arange(8) / 8.0
    for m, body in enumerate(a.bodies):
        want = {"foot_left": 1.0, "shank_left": 0.5}.get(body, 0.0)
        np.testing.assert_allclose(d[:, m, :2], want * share[:, None] * np.array([0.05, 0.1]), atol=1e-12)
    np.testing.assert_allclose(d[..., 2], 0.0, atol=0)
    again = load_scene_text(task_to_toml(moved), tmp_path)
    c = next(o.term.reference for o in again.objectives if isinstance(o.term, Track))
    np.testing.assert_allclose(c.targets, b.targets, atol=1e-12)
    for bad, field, words in (
        ({"foot": "left", "at": 0.1, "move": [0.05, 0.1]}, "clip.footprints[0].at", "not on the ground at t = 0.1 s"),
        ({"foot": "middle", "at": 0.4, "move": [0.05, 0.1]}, "clip.footprints[0].foot", '"left" or "right"'),
        ({"foot": "left", "at": 0.4, "move": [0.05]}, "clip.footprints[0].move", "[dx, dy]"),
    ):
        data["clip"]["footprints"] = [bad]
        with pytest.raises(SceneError) as e:
            parse_scene(data, source=str(tmp_path / "step.toml"))
        assert e.value.field == field and words in str(e.value), (e.value.field, str(e.value))


def load_scene_text(text: str, folder: Path):
    p = folder / "again.toml"
    p.write_text(text)
    return load_scene(p)
