"""Scenes on robots' own files (examples/robots/): solved within their actuators, checked by
MuJoCo against the original file, replayed; the pieces they use (on_ground, rolling contact
points, the time limit), each against something independent."""

import json
import signal
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import spacetime as st
from registry_data import robots_examples
from spacetime.io.scene import parse_scene, scene_path

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def robots(tmp_path_factory):
    return robots_examples(tmp_path_factory.mktemp("examples"))


def _ctrl_within_range(model, motion) -> float:
    """The largest excess of the controls a motion needs over the file's ranges, read off MuJoCo's
    own actuator model (one actuator a joint, as in these files): the actuator's force on its
    joint is gear · (gain · ctrl + b₀ + b₁ · length + b₂ · velocity) with length = gear · q —
    a motor's biases are zero, a position servo's b₁ = −kp, b₂ = −kv — so ctrl follows from τ;
    it must lie in ctrlrange (ctrl units), and τ in the joint's actuatorfrcrange (N·m)."""
    worst = 0.0
    for a in range(model.nu):
        j = model.actuator_trnid[a, 0]
        dof, adr = model.jnt_dofadr[j], model.jnt_qposadr[j]
        gear, gain, bias = model.actuator_gear[a, 0], model.actuator_gainprm[a, 0], model.actuator_biasprm[a]
        length, velocity = gear * motion.q[:, adr], gear * motion.qd[:, dof]
        ctrl = (motion.tau[:, dof] / gear - bias[0] - bias[1] * length - bias[2] * velocity) / gain
        lo, hi = model.actuator_ctrlrange[a]
        worst = max(worst, float(np.max(ctrl - hi)), float(np.max(lo - ctrl)))
        if model.jnt_actfrclimited[j]:
            lo, hi = model.jnt_actfrcrange[j]
            worst = max(worst, float(np.max(motion.tau[:, dof] - hi)), float(np.max(lo - motion.tau[:, dof])))
    return worst


# g1-squat is measured by `spacetime bench --robots` only (CI time: g1-step covers the G1 and its soles)
@pytest.mark.parametrize("scene", ["hopper-hop", "walker-step", "cheetah-leap", "go2-trot-step", "g1-step"])
def test_robot_scenes_solve_within_their_actuators_and_replay(robots, scene, tmp_path):
    out = tmp_path / scene
    r = subprocess.run(
        [sys.executable, "-m", "spacetime.cli.main", "solve", str(robots / f"{scene}.toml"), "-o", str(out), "-q"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    check = subprocess.run(
        [sys.executable, "-m", "spacetime.cli.main", "check", str(out)], capture_output=True, text=True
    )
    assert check.returncode == 0, check.stdout[-2000:] + check.stderr[-1000:]
    motion = st.Motion.load(out)
    data = tomllib.loads((robots / f"{scene}.toml").read_text())
    original = mujoco.MjModel.from_xml_path(str(robots / data["character"]["file"]))
    # the controls stay in the file's ctrlrange (motors: τ = gear · gain · ctrl on the joint);
    # frictionloss is kept in reserve, so they stay inside by at least that
    assert _ctrl_within_range(original, motion) <= 1e-6
    # model.xml is the original file: the same model, numbers and all
    written = mujoco.MjModel.from_xml_string(motion.model_xml)
    for field in ("body_mass", "body_inertia", "dof_damping", "dof_armature", "qpos0", "actuator_gear"):
        np.testing.assert_array_equal(getattr(written, field), getattr(original, field))
    # the feet roll without slipping: MuJoCo's velocity of the body's material point at each
    # contact point vanishes while it is held (Hermite–Simpson holds points by their
    # accelerations: to the links' O(h⁴) — measured at worst 0.5 % of the points' top speed, on
    # the cheetah, and 0.34 mm in height on the walker), and the point is its sphere's lowest point (MuJoCo's
    # site less the radius)
    d, dw = mujoco.MjData(original), mujoco.MjData(written)
    jac = np.zeros((3, original.nv))
    held = np.asarray(motion.contact_active, bool)
    radius = {}
    for name in motion.contact_name:  # foot_0 is an end of the capsule "foot", FL the sphere "FL",
        # geom15 the G1's unnamed sphere number 15
        g = mujoco.mj_name2id(original, mujoco.mjtObj.mjOBJ_GEOM, str(name))
        if g < 0:
            g = mujoco.mj_name2id(original, mujoco.mjtObj.mjOBJ_GEOM, str(name).rsplit("_", 1)[0])
        if g < 0:
            g = int(str(name).removeprefix("geom"))
            assert not original.geom(g).name
        radius[str(name)] = original.geom_size[g, 0]
    slip = below = sink = fastest = 0.0
    ground_power, actuator_power = np.zeros(motion.t.size), np.zeros(motion.t.size)
    for k in range(motion.t.size):
        actuator_power[k] = abs(float(motion.tau[k] @ motion.qd[k]))
        d.qpos[:] = dw.qpos[:] = motion.q[k]
        mujoco.mj_kinematics(original, d)
        mujoco.mj_comPos(original, d)
        mujoco.mj_kinematics(written, dw)
        for c, name in enumerate(motion.contact_name):
            site = dw.site_xpos[mujoco.mj_name2id(written, mujoco.mjtObj.mjOBJ_SITE, str(name))]
            below = max(below, float(np.abs(site - [0, 0, radius[str(name)]] - motion.contact_point[k, c]).max()))
            body = mujoco.mj_name2id(original, mujoco.mjtObj.mjOBJ_BODY, str(motion.contact_body[c]))
            mujoco.mj_jac(original, d, jac, None, motion.contact_point[k, c], body)
            speed = float(np.abs(jac @ motion.qd[k]).max())
            ground_power[k] += float(motion.contact_force[k, c] @ (jac @ motion.qd[k]))
            fastest = max(fastest, speed)
            if held[k, c]:
                slip = max(slip, speed)
                sink = max(sink, abs(float(motion.contact_point[k, c, 2])))
    # (a scene whose feet never leave the ground, the squat, is held to 0.1 mm/s instead)
    assert below < 1e-9 and slip < max(0.01 * fastest, 1e-4) and sink < 1e-3, (below, slip, fastest, sink)
    # and the ground does no work: no take-off kick (a one-sample push on a point already moving
    # had supplied 33 J where the actuators did 0.28 J); MuJoCo's point velocities, trapezoid rule
    ground, actuators = np.trapezoid(np.abs(ground_power), motion.t), np.trapezoid(actuator_power, motion.t)
    assert ground < 0.01 * actuators, (ground, actuators)


def test_on_ground_puts_the_contact_points_on_the_ground(robots):
    """on_ground changes only the root's height and tilt; MuJoCo then has the foot capsule's lowest
    points on the floor."""
    scene = robots / "hopper-hop.toml"
    task = st.load_scene(scene)
    given = tomllib.loads(scene.read_text())["constraint"][0]["pose"]
    pose = task.poses[0]
    q = np.array([pose.coords[j] for j in range(task.character.nq)])
    names = task.character.coord_names
    for n in ("rootx", "waist", "hip", "knee", "ankle"):
        assert q[names.index(n)] == given[n]
    m = mujoco.MjModel.from_xml_path(str(robots / "models" / "dm_control" / "hopper.xml"))
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "foot")
    axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
    half, radius = m.geom_size[g, 1], m.geom_size[g, 0]
    lowest = [(d.geom_xpos[g] + s * half * axis)[2] - radius for s in (1, -1)]
    np.testing.assert_allclose(lowest, 0.0, atol=1e-9)
    bad = tomllib.loads(scene.read_text())
    bad["constraint"][0]["pose"] = {"rootx": 0.0}
    with pytest.raises(st.SceneError, match="constraint.0..pose: on_ground needs every coordinate"):
        parse_scene(bad, str(scene))
    bad = tomllib.loads(scene.read_text())
    bad["contact"] = []
    with pytest.raises(
        st.SceneError, match=r"constraint\[0\].on_ground: no contact phase holds points at t = 0 s to put on the ground"
    ):
        parse_scene(bad, str(scene))


def _equality_singular_values(data: dict, representation: str) -> np.ndarray:
    """The singular values of the equality rows' Jacobian of a scene, at its initial guess."""
    from spacetime.formulation.problem import build_problem

    nlp = (problem := build_problem(parse_scene(data, "x.toml"), representation)).nlp
    guess = problem.initial_guess()
    J = nlp.numeric.jac(nlp.flat(guess) if np.ndim(guess) == 2 else guess).toarray()
    return np.linalg.svd(J[np.flatnonzero(nlp.lbg == nlp.ubg)], compute_uv=False)


def test_velocity_alone_at_rest_keeps_the_contact_rows_independent():
    """Hermite–Simpson holds a contact's points by their accelerations; a later sample whose
    velocities are all prescribed (velocity = 0 without a pose) replaces those rows there — with
    both, the equality rows were exactly dependent (smallest singular value 1e-15 of 18) and IPOPT
    stalled (Go2 standing from rest to rest: 600 iterations at a dual infeasibility of 1e-2)."""
    data = tomllib.loads(scene_path("luxo-jump").read_text())
    data["constraint"][1] = {"at": 1.0, "velocity": 0.0}
    data["constraint"].append({"at": 1.0, "point": "toe", "position": {"x": 0.6}})
    data["time"]["steps"] = 20
    sv = _equality_singular_values(data, "hermite-simpson")
    assert sv.min() > 1e-6 * sv.max()


@pytest.mark.parametrize("representation", ["hermite-simpson", "fd"])
def test_a_hold_between_two_full_poses_keeps_the_contact_rows_independent(representation):
    """A contact phase held from one fully posed sample to another (stand, dip, stand): the later
    pose fixes the points' positions that the hold from the first implies, so the step into it
    holds them differently (finite differences: no sticking rows on that step; Hermite–Simpson:
    the sample before it holds the forces steady instead of the points' accelerations) — with
    the rows as elsewhere the equality rows were exactly dependent (smallest singular value
    5e-17 of the largest here, both representations; 4e-5 and 3e-8 now) and IPOPT stalled on
    the G1's squat (a dual infeasibility of 0.6 for 200 iterations on 40 steps; 24 now)."""
    from spacetime.formulation.problem import build_problem

    data = tomllib.loads(scene_path("luxo-jump").read_text())
    rest = data["constraint"][0]["pose"]
    data["constraint"] = [
        {"at": 0.0, "pose": rest, "velocity": 0.0},
        {"at": 0.5, "pose": {"theta1": 0.8}},
        {"at": 1.0, "pose": rest, "velocity": 0.0},
    ]
    data["contact"] = [dict(data["contact"][0], start=0.0, end=1.0)]
    data["time"]["steps"] = 10
    sv = _equality_singular_values(data, representation)
    assert sv.min() > 1e-10 * sv.max()
    # the poses must then agree on where the points are
    data["constraint"][2]["pose"] = [rest[0] + 0.01, *rest[1:]]
    with pytest.raises(st.TaskError, match="put the contact point 'heel' at x, y = .* but it stays on the ground"):
        build_problem(parse_scene(data, "x.toml"), representation)


def test_a_time_limit_keeps_the_last_stage_that_converged(tmp_path):
    """The time limit (here its signal, raised at the second stage's third iteration) stops the
    solve with status timeout and the coarse stage's converged motion, not the unfinished iterate."""
    task = st.load_scene("luxo-jump").with_steps(200)  # solved on ~100 steps first, then 200
    seen = {"stage": 0, "last": None}

    def progress(info):
        if seen["last"] is not None and info["iteration"] < seen["last"]:
            seen["stage"] += 1
        seen["last"] = info["iteration"]
        if seen["stage"] == 1 and info["iteration"] == 3:
            signal.raise_signal(signal.SIGALRM)

    motion = task.solve(time_limit=1000, progress=progress, refine=True)
    assert motion.status == "timeout"
    assert "stopped at the time limit (1000 s) between two stages" in motion.summary["reason"]
    assert motion.summary["steps"] < 200 and "ended solved" in motion.summary["reason"]
    motion.save(tmp_path / "out")
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "timeout"
    with pytest.raises(st.TaskError, match="time_limit"):
        task.solve(time_limit=-1)


def test_the_command_line_time_limit_saves_beside_a_solved_result(tmp_path):
    out = tmp_path / "jump"
    run = [sys.executable, "-m", "spacetime.cli.main", "solve", "luxo-jump", "-o", str(out), "-q"]
    assert subprocess.run(run, capture_output=True).returncode == 0
    r = subprocess.run([*run, "--time-limit", "0.3", "--steps", "400"], capture_output=True, text=True)
    assert r.returncode == 1 and "stopped at the time limit (0.3 s)" in r.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "solved"  # kept
    assert json.loads((tmp_path / "jump.timeout" / "summary.json").read_text())["status"] == "timeout"
    r = subprocess.run([*run, "--time-limit", "inf"], capture_output=True, text=True)
    assert r.returncode == 2 and "--time-limit: must be a number of seconds above 0" in r.stderr


def test_a_contact_names_bodies_for_the_points_on_their_geoms(robots):
    """bodies = ["foot"] stands for the points on the foot's collision geoms (the capsule's two
    end spheres), as MuJoCo's model names its geoms."""
    data = tomllib.loads((robots / "hopper-hop.toml").read_text())
    for c in data["contact"]:
        c.pop("points")
        c["bodies"] = ["foot"]
    task = parse_scene(data, str(robots / "hopper-hop.toml"))
    assert [ph.points for ph in task.contacts] == [("foot_0", "foot_1")] * 2
    m = mujoco.MjModel.from_xml_path(str(robots / "models" / "dm_control" / "hopper.xml"))
    foot = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "foot")
    colliding = [g for g in range(m.ngeom) if m.geom_bodyid[g] == foot and (m.geom_contype[g] or m.geom_conaffinity[g])]
    assert [m.geom(g).name for g in colliding] == ["foot"]  # one capsule: its two ends
    data["contact"][0]["bodies"] = ["toe"]
    with pytest.raises(st.SceneError, match=r"contact\[0\].bodies: hopper has no body 'toe'; its bodies: torso"):
        parse_scene(data, str(robots / "hopper-hop.toml"))
    data["contact"][0]["bodies"] = []
    with pytest.raises(st.SceneError, match=r'contact\[0\]: name its points = \["..."\] or bodies'):
        parse_scene(data, str(robots / "hopper-hop.toml"))


def test_a_hold_from_straight_legs_keeps_the_contact_rows_independent(robots):
    """The walker crouching from straight legs with both feet held (examples/robots/walker-crouch):
    MuJoCo's Jacobians of the two feet (x, z, pitch) lose a rank there — each foot's height says
    only that the root does not move vertically — and the formulation keeps the independent rows at
    that sample (with both, the smallest singular value of the equality rows was 0 and IPOPT took
    741 iterations on Hermite–Simpson 40; 130 now)."""
    scene = robots / "walker-crouch.toml"
    data = tomllib.loads(scene.read_text())
    model = mujoco.MjModel.from_xml_path(str(robots / "models" / "dm_control" / "walker.xml"))
    d = mujoco.MjData(model)
    start = data["constraint"][0]["pose"]
    for j in range(model.njnt):
        d.qpos[model.jnt_qposadr[j]] = start[model.joint(j).name]
    mujoco.mj_kinematics(model, d)
    mujoco.mj_comPos(model, d)
    rows = []
    for foot in ("right_foot", "left_foot"):
        jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacBody(model, d, jp, jr, model.body(foot).id)
        rows += [jp[0], jp[2], jr[1]]
    feet = np.linalg.svd(np.array(rows), compute_uv=False)
    assert feet.min() < 1e-12 * feet.max()  # the premise: straight legs are singular
    data["character"]["file"] = str(robots / data["character"]["file"])
    data["time"]["steps"] = 10
    for representation in ("hermite-simpson", "fd"):
        sv = _equality_singular_values(data, representation)
        assert sv.min() > 1e-10 * sv.max(), representation


def test_the_crouch_from_straight_legs_solves_and_replays(robots, tmp_path):
    """The whole scene as a user runs it: solved (130 iterations on Hermite–Simpson 40, where it
    took 741), checked by MuJoCo against the unedited file and replayed, the feet where they stood
    (MuJoCo's positions of the capsules' ends, within 0.1 mm) and the controls within ctrlrange."""
    out = tmp_path / "crouch"
    scene = robots / "walker-crouch.toml"
    r = subprocess.run(
        [sys.executable, "-m", "spacetime.cli.main", "solve", str(scene), "-o", str(out), "-q"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    check = subprocess.run(
        [sys.executable, "-m", "spacetime.cli.main", "check", str(out)], capture_output=True, text=True
    )
    assert check.returncode == 0, check.stdout[-2000:]
    motion = st.Motion.load(out)
    assert motion.summary["status"] == "solved"
    model = mujoco.MjModel.from_xml_path(str(robots / "models" / "dm_control" / "walker.xml"))
    assert _ctrl_within_range(model, motion) <= 1e-6
    d = mujoco.MjData(model)
    ends = []
    for q in motion.q:
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        ends.append([d.geom_xpos[model.geom(f"{side}_foot").id] for side in ("left", "right")])
    ends = np.array(ends)
    assert np.abs(ends - ends[0]).max() < 1e-4
