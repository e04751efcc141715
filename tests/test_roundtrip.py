"""task.toml is the task that was solved: a scene written by ``task_to_toml`` loads back into an
equal task, for every built-in scene and for random tasks built through the Python API."""

import dataclasses

import hypothesis.strategies as hs
import pytest
from hypothesis import HealthCheck, given, reject, settings

import spacetime as st
from spacetime.io.scene import examples, load_scene, parse_scene, task_to_scene, task_to_toml
from spacetime.model import to_mjcf
from spacetime.task import TERMS


def state(task, solver_defaults: bool = True) -> dict:
    """Everything a task says, comparable with ==: the character as its MJCF, each constraint
    without the ``field`` it was named by in error messages (the API's ``at(0.5)`` and a scene's
    ``constraint[2]`` name the same constraint)."""

    def plain(x):
        if dataclasses.is_dataclass(x) and not isinstance(x, type):
            if any(f.name == "field" for f in dataclasses.fields(x)):
                return dataclasses.replace(x, field="")
        return x

    out = {}
    for k, v in vars(task).items():
        if k == "character":
            out[k] = (v.name, to_mjcf(v), v.muscles)
        elif isinstance(v, list):
            out[k] = [plain(x) for x in v]
        else:
            out[k] = plain(v)
    if not solver_defaults:
        out.pop("solver_defaults")
    return out


def round_trip(task, tmp_path=None):
    """The task as written to a scene and read back (through the TOML text)."""
    import tomllib

    return parse_scene(tomllib.loads(task_to_toml(task)), str(tmp_path / "task.toml") if tmp_path else "task.toml")


@pytest.mark.parametrize("name", [n for n, _ in examples()])
def test_every_builtin_scene_round_trips(name):
    once = load_scene(name)
    assert state(round_trip(once)) == state(once)


def test_effort_on_some_dofs_round_trips():
    # the defect this test was written for: effort(dofs=...) came back as effort over every dof
    arm = st.characters.arm3()
    task = st.Task(arm, 1.0, 20)
    task.at(0.0).pose([0, 0, 0], velocity=0)
    task.at(1.0).pose([1, 0, 0], velocity=0)
    task.minimize(st.effort(dofs=["q1"]), name="shoulder")
    back = round_trip(round_trip(task))
    (o,) = back.objectives
    assert o.term.dofs == ("q1",) and o.name == "shoulder"
    assert task_to_scene(back)["objective"] == [{"term": "effort", "weight": 1.0, "name": "shoulder", "dofs": ["q1"]}]


# ---------------------------------------------------------------- random tasks
CHARACTERS = {
    "particle": lambda: st.characters.particle(mass=2.5, dim=2),
    "particle3": lambda: st.characters.particle(dim=3),
    "arm3": lambda: st.characters.arm3(length=0.4, mass=1.5),
    "luxo": lambda: st.characters.luxo(head_mass=0.7),
    "luxo-muscles": lambda: st.characters.luxo().with_muscles(40.0, 0.3),
    "biped5": lambda: st.characters.biped5(),
}

finite = hs.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)


def _term(draw, ch):
    kind = draw(hs.sampled_from(TERMS.names()))
    if kind == "effort":
        if ch.nu and draw(hs.booleans()):
            return st.effort(dofs=draw(hs.lists(hs.sampled_from(ch.actuated_dofs), min_size=1, unique=True)))
        return st.effort()
    if kind == "body_acceleration":
        bodies = [b.name for b in getattr(ch, "bodies", ())]
        return st.body_acceleration(draw(hs.sampled_from(bodies))) if bodies else st.acceleration()
    return TERMS.get(kind)()


@hs.composite
def tasks(draw):
    name = draw(hs.sampled_from(sorted(CHARACTERS)))
    ch = CHARACTERS[name]()
    steps = draw(hs.sampled_from([10, 20, 40]))
    task = st.Task(ch, duration=draw(hs.sampled_from([0.5, 1.0, 2.0])), steps=steps, name=f"random-{name}")
    task.description = draw(hs.text(max_size=20))
    times = [k * task.h for k in range(steps + 1)]
    for _ in range(draw(hs.integers(0, 3))):
        at = task.at(draw(hs.sampled_from(times)))
        if draw(hs.booleans()):
            at.pose(draw(hs.lists(finite, min_size=ch.nq, max_size=ch.nq)), velocity=draw(hs.sampled_from([None, 0.0])))
        else:
            at.pose(**{ch.coord_names[0]: draw(finite)})
    points = [n for b in getattr(ch, "bodies", ()) for n, _ in b.points]
    if points:
        for _ in range(draw(hs.integers(0, 2))):
            t, p = draw(hs.sampled_from(times)), draw(hs.sampled_from(points))
            pos = draw(hs.lists(hs.one_of(hs.none(), finite), min_size=3, max_size=3).filter(lambda v: any(v)))
            task.at(t).point(p, pos)
        if draw(hs.booleans()):
            task.at(draw(hs.sampled_from(times))).above(draw(hs.sampled_from(points)), draw(finite))
        if draw(hs.booleans()):
            task.at(draw(hs.sampled_from(times))).point_velocity(draw(hs.sampled_from(points)), lower=(None, None, 0.0))
        if draw(hs.booleans()):
            a = draw(hs.sampled_from(times[: steps // 2]))
            ph = task.during(a, a + task.h * 2)
            ph.contact(
                draw(hs.sampled_from(points)),
                friction=draw(hs.floats(0.1, 2.0)),
                max_force=draw(hs.sampled_from([None, 40.0])),
            )
        if draw(hs.booleans()):
            task.hint(draw(hs.sampled_from(times))).point(draw(hs.sampled_from(points)), (draw(finite), None, 0.1))
    if draw(hs.booleans()):
        task.hint(draw(hs.sampled_from(times))).pose(**{ch.coord_names[-1]: draw(finite)})
    if draw(hs.booleans()):
        lo = draw(finite)
        task.bound(draw(hs.sampled_from(ch.coord_names)), lo, draw(hs.sampled_from([None, lo + 1.0])))
    if ch.nu and draw(hs.booleans()):
        task.bound_force(draw(hs.sampled_from(ch.actuated_dofs)), None, draw(hs.floats(0.5, 50.0)))
    if draw(hs.booleans()):
        task.limit_force(draw(hs.floats(1.0, 100.0)))
    if getattr(ch, "bodies", ()) and draw(hs.booleans()):
        task.keep_level(ch.bodies[-1].name, draw(hs.floats(0.01, 1.0)), pose=draw(hs.sampled_from([None, ch.rest])))
    if draw(hs.booleans()):
        task.free_duration(task.duration * 0.5, task.duration * draw(hs.sampled_from([1.0, 2.0])))
    if draw(hs.booleans()):
        task.free_phases(times[steps // 2], min_fraction=draw(hs.sampled_from([0.2, 0.5])))
    if name == "biped5" and draw(hs.booleans()):
        task.periodic(
            swap=[("hip_left", "hip_right"), ("knee_left", "knee_right")], shift={"x": 0.5}, impact="foot_right"
        )
    for i in range(draw(hs.integers(1, 3))):
        task.minimize(_term(draw, ch), draw(hs.floats(0.0, 1e3)), name=f"term{i}" if draw(hs.booleans()) else None)
    if draw(hs.booleans()):
        task.solver_defaults = {
            "solver": draw(hs.sampled_from(["ipopt", "sqp", "auto"])),
            "representation": draw(hs.sampled_from(["fd", "fd-one-sided"])),
            "max_iterations": draw(hs.integers(1, 5000)),
            "tolerance": draw(hs.sampled_from([1e-9, 1e-6])),
        }
    return task


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(hs.data())
def test_random_tasks_round_trip(data):
    try:
        task = data.draw(tasks())
    except st.TaskError:  # a drawn combination the API refuses (two terms of the same name …)
        reject()
    once = round_trip(task)
    # load → save → load: the same task; and the first save loses nothing the API said
    assert state(round_trip(once)) == state(once)
    assert state(once, solver_defaults=False) == state(task, solver_defaults=False)
    if task.solver_defaults:
        assert once.solver_defaults == task.solver_defaults
