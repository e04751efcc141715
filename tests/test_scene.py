"""Scene files: valid ones become tasks; malformed ones name the field, the value and the fix."""

import textwrap

import pytest

import spacetime as st
from conftest import converged, shipped
from spacetime.io.scene import examples, load_scene, parse_scene, task_to_scene, task_to_toml

BASE = textwrap.dedent(
    """
    name = "t"
    [character]
    builtin = "particle"
    [time]
    duration = 1.0
    steps = 10
    [[constraint]]
    at = 0.0
    pose = [0.0, 0.0]
    velocity = 0.0
    [[constraint]]
    at = 1.0
    pose = { x = 1.0, z = 0.0 }
    velocity = 0.0
    [[objective]]
    term = "effort"
    """
)


def _parse(text):
    import tomllib

    return parse_scene(tomllib.loads(text))


def test_base_scene_parses():
    task = _parse(BASE)
    assert task.steps == 10 and len(task.poses) == 2
    assert converged(task.solve())


MALFORMED = [
    # (replace this, with this, field in message, words in message)
    ("steps = 10", "steps = 1", "time.steps", "greater than or equal to 2"),
    ("steps = 10", 'steps = "ten"', "time.steps", "integer"),
    ("duration = 1.0", "duration = -1.0", "time.duration", "greater than 0"),
    ("duration = 1.0\n", "", "time.duration", "missing"),
    ('builtin = "particle"', 'builtin = "robot"', "character.builtin", "particle"),
    ('builtin = "particle"', 'builtin = "particle"\nmass = 0', "character.mass", "greater than 0"),
    ('builtin = "particle"', 'builtin = "particle"\ncolor = "red"', "character.color", "not a known field"),
    ("at = 1.0", "at = 2.0", "constraint[1].at", "outside the task's duration"),
    ("at = 1.0", "at = 0.55", "constraint[1].at", "not a sample time"),
    ("pose = [0.0, 0.0]", "pose = [0.0, 0.0, 0.0]", "constraint[0].pose", "3 values"),
    ("pose = { x = 1.0, z = 0.0 }", "pose = { x = 1.0, y = 0.0 }", "constraint[1].pose", "unknown coordinate 'y'"),
    ("pose = [0.0, 0.0]", 'pose = [0.0, "a"]', "constraint[0].pose[1]", "finite number"),
    ("velocity = 0.0\n[[constraint]]", "velocity = [1.0]\n[[constraint]]", "constraint[0].velocity", "1 values"),
    ('term = "effort"', 'term = "comfort"', "objective[0].term", "effort"),
    ('term = "effort"', 'term = "effort"\nweight = -1', "objective[0].weight", "greater than or equal to 0"),
    ('[[objective]]\nterm = "effort"', "", "objective", "missing"),
    ("[[objective]]", '[solver]\nname = "snopt"\n[[objective]]', "solver.name", "ipopt"),
    (
        "[[objective]]",
        '[[bound]]\ncoordinate = "w"\nlower = 0\n[[objective]]',
        "bound[0].coordinate",
        "unknown coordinate",
    ),
    ("[[objective]]", '[[bound]]\nforce = "x"\nlower = 2\nupper = 1\n[[objective]]', "bound[0].force", "above upper"),
    ("[[objective]]", "[[force_limit]]\nmaximum = 0\n[[objective]]", "force_limit[0].maximum", "greater than 0"),
    ("at = 0.0", "when = 0.0", "constraint[0].at", "missing"),
    ('builtin = "particle"', 'builtin = "particle"\nmass_scale = { point = 2.0 }', "character.mass_scale", "mass"),
]


@pytest.mark.parametrize("old,new,field,words", MALFORMED)
def test_malformed_scene_names_the_field(old, new, field, words):
    text = BASE.replace(old, new, 1)
    assert text != BASE
    with pytest.raises(st.TaskError) as e:  # SceneError, or TaskError from the solve
        task = _parse(text)
        task.solve()  # some errors (a time off the grid) are found when the grid is known
    assert e.value.field == field, str(e.value)
    assert words in str(e.value)
    assert "\n" not in str(e.value)


def test_invalid_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(st.SceneError, match="not valid TOML"):
        load_scene(bad)
    with pytest.raises(st.SceneError, match="no such file"):
        load_scene(tmp_path / "none.toml")
    with pytest.raises(st.SceneError, match="neither a scene file nor a built-in example"):
        load_scene("no-such-example")


def test_a_folder_named_like_a_built_in_does_not_hide_it(tmp_path, monkeypatch):
    """`spacetime solve particle -o particle`, run twice in one folder: the second run still finds
    the built-in (it used to read the output folder and fail with IsADirectoryError); any other
    folder is refused by name."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "particle").mkdir()
    (tmp_path / "mine").mkdir()
    assert load_scene("particle").name == "particle"
    with pytest.raises(st.SceneError, match="is a folder, not a scene file"):
        load_scene("mine")


def test_examples_listed_and_solvable():
    names = dict(examples())
    assert {"particle", "particle-waypoint"} <= set(names)
    for name in names:
        assert names[name], f"{name} has no description"
        assert converged(shipped(name)), name


def test_every_example_states_its_goal_on_line_one():
    from spacetime.io.scene import EXAMPLES

    for f in EXAMPLES.glob("*.toml"):
        first = f.read_text().splitlines()[0]
        assert first.startswith("# ") and len(first) > 20, f


def test_task_round_trips_through_toml(tmp_path):
    task = load_scene("particle-waypoint")
    task.bound("z", upper=0.7)
    task.limit_force(40.0)
    p = tmp_path / "rt.toml"
    p.write_text(task_to_toml(task))
    again = load_scene(p)
    a, b = task.solve(), again.solve()
    assert converged(a) and converged(b)
    assert a.objective == pytest.approx(b.objective, rel=1e-12)
    assert [(c.time, c.coords, c.velocity) for c in again.poses] == [(c.time, c.coords, c.velocity) for c in task.poses]


def test_muscles_in_a_scene_round_trip(tmp_path):
    text = BASE.replace('builtin = "particle"', 'builtin = "arm3"\nmuscles = { stiffness = 40.0, damping = 0.2 }')
    text = text.replace("pose = [0.0, 0.0]", "pose = [0.0, 0.0, 0.0]").replace(
        "pose = { x = 1.0, z = 0.0 }", "pose = { q1 = 0.5, q2 = 0.0, q3 = 0.0 }"
    )
    task = _parse(text)
    assert task.character.muscles == ((40.0, 0.2),) * 3
    p = tmp_path / "m.toml"
    p.write_text(task_to_toml(task))
    assert load_scene(p).character.muscles == task.character.muscles
    bad = text.replace("stiffness = 40.0", "stiffness = -1")
    with pytest.raises(st.SceneError) as e:
        _parse(bad)
    assert e.value.field == "character.muscles.stiffness"


def test_scene_with_a_model_file_and_a_point(tmp_path):
    from test_load_models import WALKER

    (tmp_path / "walker2d.xml").write_text(WALKER)
    scene = tmp_path / "w.toml"
    scene.write_text(
        textwrap.dedent("""
        name = "walker-reach"
        [character]
        file = "walker2d.xml"
        [time]
        duration = 1.0
        steps = 20
        [[constraint]]
        at = 0.0
        pose = { rootx = 0.0, rootz = 0.0, rooty = 0.0, thigh_joint = -0.2, leg_joint = 0.0 }
        velocity = 0.0
        [[constraint]]
        at = 1.0
        point = "foot"
        position = { x = 0.3 }
        [[objective]]
        term = "effort"
        """)
    )
    task = load_scene(scene)
    assert task.character.coord_names[0] == "rootx" and len(task.points) == 1
    again = tmp_path / "again.toml"
    again.write_text(task_to_toml(task))
    t2 = load_scene(again)
    assert t2.character.coord_names == task.character.coord_names
    assert [(p.point, p.position) for p in t2.points] == [("foot", (0.3, None, None))]
    bad = scene.read_text().replace('file = "walker2d.xml"', 'file = "nope.xml"')
    scene.write_text(bad)
    with pytest.raises(st.SceneError) as e:
        load_scene(scene)
    assert e.value.field == "character.file" and "no such model file" in str(e.value)


@pytest.mark.parametrize("builtin", ["arm3", "luxo", "biped5", "humanoid"])
def test_every_builtin_round_trips_through_a_scene(tmp_path, builtin):
    ch = st.characters.by_name(builtin)
    task = st.Task(ch, duration=1.0, steps=10)
    task.minimize(st.effort())
    p = tmp_path / "b.toml"
    p.write_text(task_to_toml(task))
    again = load_scene(p).character
    assert again == ch


def test_luxo_head_mass_round_trips(tmp_path):
    task = load_scene("luxo-heavy-head")
    assert task.character.bodies[-1].mass == 2.0
    p = tmp_path / "h.toml"
    p.write_text(task_to_toml(task))
    assert load_scene(p).character == task.character


def test_a_body_made_heavier_by_a_scene(tmp_path):
    """[character] mass_scale: on a built-in, against hand-worked statics (luxo's head is a leaf:
    its joint carries only the head's weight, so held still its torque doubles with the head's
    mass); on a file's own model (the humanoid), against MuJoCo's compile of the same file with
    the bodies edited by MjSpec (masses, inertias, inverse dynamics); round trips; bad entries."""
    import tomllib
    from pathlib import Path

    import casadi as ca
    import mujoco
    import numpy as np

    from spacetime.dynamics.tree import inverse_dynamics_tree
    from spacetime.io.scene import SceneError, scene_path
    from spacetime.model.mjcf import to_mjcf

    data = tomllib.loads(scene_path("luxo-jump").read_text())
    data["character"]["mass_scale"] = {"head": 2.0}
    heavy = parse_scene(data).character
    plain = st.characters.luxo()
    i = plain.coord_names.index("theta3")
    pose = np.array(plain.rest)
    pose[i] += 1.0  # the head tipped: its weight's lever about its joint ~7 cm
    tau = [st.inverse_dynamics(c, pose, np.zeros(c.nv), np.zeros(c.nv)) for c in (plain, heavy)]
    assert tau[1].ravel()[i] == pytest.approx(2.0 * tau[0].ravel()[i], rel=1e-12) and abs(tau[0].ravel()[i]) > 0.1
    m = mujoco.MjModel.from_xml_string(to_mjcf(heavy))
    assert m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "head")] == pytest.approx(1.0, abs=1e-12)
    task = parse_scene(data)
    p = tmp_path / "heavy.toml"
    p.write_text(task_to_toml(task))
    again = load_scene(p).character
    assert again == heavy and tomllib.loads(p.read_text())["character"]["mass_scale"] == {"head": 2.0}

    # the humanoid, a file's own model: model.xml against MuJoCo's compile of the file, edited
    scales = {"forearm_left": 2.0, "upper_arm_left": 1.5}
    scene = {
        "name": "h",
        "character": {"builtin": "humanoid", "mass_scale": scales},
        "time": {"duration": 1.0, "steps": 10},
    }
    scene["objective"] = [{"term": "effort"}]
    robot = parse_scene(scene).character
    spec = mujoco.MjSpec.from_file(str(Path(st.characters.__file__).parent / "assets" / "humanoid.xml"))
    for name, f in scales.items():
        b = spec.body(name)
        b.mass *= f
        b.inertia = [x * f for x in b.inertia]
    ref = spec.compile()
    ours = mujoco.MjModel.from_xml_string(to_mjcf(robot))
    for name in ("forearm_left", "upper_arm_left", "forearm_right", "pelvis"):
        j, k = (mujoco.mj_name2id(x, mujoco.mjtObj.mjOBJ_BODY, name) for x in (ours, ref))
        assert ours.body_mass[j] == pytest.approx(ref.body_mass[k], rel=1e-12)
        np.testing.assert_allclose(ours.body_inertia[j], ref.body_inertia[k], rtol=1e-12)
    ref.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    d = mujoco.MjData(ref)
    q, qd, qdd = ca.SX.sym("q", robot.nq), ca.SX.sym("qd", robot.nv), ca.SX.sym("qdd", robot.nv)
    f = ca.Function("id", [q, qd, qdd], [inverse_dynamics_tree(robot, q, qd, qdd)])
    rng = np.random.default_rng(4)
    for _ in range(5):
        x = robot.normalized(np.array(robot.rest) + rng.uniform(-0.3, 0.3, robot.nq))
        v, a = rng.uniform(-1, 1, robot.nv), rng.uniform(-1, 1, robot.nv)
        d.qpos[:], d.qvel[:], d.qacc[:] = x, v, a
        mujoco.mj_inverse(ref, d)
        np.testing.assert_allclose(np.asarray(f(x, v, a)).ravel(), d.qfrc_inverse, atol=1e-8, rtol=0)
    assert task_to_scene(parse_scene(scene))["character"] == {"builtin": "humanoid", "mass_scale": scales}

    # bad entries name themselves and their fix
    for bad, field, words in (
        ({"forearm_lft": 2.0}, "character.mass_scale.forearm_lft", "did you mean 'forearm_left'"),
        ({"forearm_left": -1.0}, "character.mass_scale.forearm_left", "positive number"),
    ):
        scene["character"]["mass_scale"] = bad
        with pytest.raises(SceneError) as e:
            parse_scene(scene)
        assert e.value.field == field and words in str(e.value)


def test_above_constraints_round_trip_and_reject_both(tmp_path):
    task = load_scene("luxo-hurdle")
    assert [(p.point, p.above) for p in task.points] == [("heel", True), ("toe", True)]
    p = tmp_path / "h.toml"
    p.write_text(task_to_toml(task))
    assert [(q.point, q.position, q.above) for q in load_scene(p).points] == [
        (q.point, q.position, q.above) for q in task.points
    ]
    bad = p.read_text().replace("above = 0.3", "above = 0.3\nposition = { z = 0.2 }", 1)
    p.write_text(bad)
    with pytest.raises(st.SceneError, match="not both"):
        load_scene(p)
