"""Every registered objective term and constraint kind, each on its own: its exact derivatives
(CasADi's, assembled stage by stage) against central finite differences of its values. A term
or constraint registered without a way to pose it here fails, so each new one gets its test."""

import dataclasses

import numpy as np
import pytest

import spacetime as st
from spacetime.dynamics import forward_kinematics
from spacetime.formulation import build_problem
from spacetime.formulation.constraints import CONSTRAINTS
from spacetime.formulation.objectives import EVENTS, INTEGRANDS
from spacetime.io.scene import load_scene
from spacetime.task import TERMS, Reference, Track
from spacetime.task.constraints import Bound, ForceLimit, Level, PointConstraint, PointVelocity, PoseConstraint

# scenes whose structure each kind of term needs (free timing, contacts after t = 0), coarse
BASES = ("luxo-jump", "biped5-bear", "biped5-hot-coals")


def _base(name: str):
    task = load_scene(name)
    return task.with_steps({"luxo-jump": 20, "biped5-bear": 16, "biped5-hot-coals": 16}[name])


def _reference(ch, T=1.0):
    """A clip of the character's own: its rest pose swaying, its bodies' origins as markers."""
    t = np.linspace(0.0, T, 31)
    q = np.tile(np.asarray(ch.rest, float), (t.size, 1)) + 0.1 * np.sin(2 * np.pi * t)[:, None]
    names = tuple(b.name for b in ch.bodies)
    fk = forward_kinematics(ch, q)["body_position"]
    targets = np.stack([fk[n] for n in names], axis=1) + 0.01
    qd = 0.2 * np.pi * np.cos(2 * np.pi * t)[:, None] * np.ones((1, ch.nv))
    return Reference(t, q, names, names, np.zeros((len(names), 3)), targets, np.ones(len(names)), {}, {}, qd)


def _term_of(cls, character):
    """The term with its required parameters filled from the character (a body's name)."""
    if cls is Track:
        return Track(1.0, 10.0, 0.5, _reference(character))
    required = [f for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING]
    values = {f.name: character.bodies[-1].name for f in required if f.name == "body"}
    assert len(values) == len(required), f"{cls.__name__}: say here how to pose its parameters {required}"
    return cls(**values)


@pytest.mark.parametrize("kind", TERMS.names())
def test_every_objective_term_has_an_evaluator_and_exact_derivatives(kind):
    cls = TERMS.get(kind)
    assert cls in (INTEGRANDS if cls.integral else EVENTS), f"{kind}: no evaluator in formulation/objectives.py"
    for name in BASES:
        task = _base(name)
        task.objectives = []
        task.minimize(_term_of(cls, task.character), 1.0)
        try:
            problem = build_problem(task)
        except st.TaskError:  # this base lacks what the term needs (free timing …): the next one
            continue
        check = problem.check_derivatives(points=2, seed=1)
        assert check.ok, f"{kind} on {name}: {check}"
        return
    pytest.fail(f"{kind}: none of {BASES} can pose it; add a base scene that can")


# how to add one constraint of each kind to luxo-jump's task (20 steps)
ADD = {
    PoseConstraint: lambda t: t.at(0.5).pose(z=0.3, velocity=None),
    PointConstraint: lambda t: t.at(0.5).above("heel", 0.1),
    PointVelocity: lambda t: t.at(0.3).point_velocity("toe", lower=(None, None, 0.0)),
    Bound: lambda t: t.bound("theta2", -2.0, 0.5).bound_force("theta1", -30.0, 30.0),
    Level: lambda t: t.keep_level("head", 0.3),
    ForceLimit: lambda t: t.limit_force(60.0),
}


@pytest.mark.parametrize("cls", list(CONSTRAINTS), ids=lambda c: c.__name__)
def test_every_constraint_kind_has_exact_derivatives(cls):
    assert cls in ADD, f"{cls.__name__}: say here how to add one to a task"
    task = _base("luxo-jump")
    before = build_problem(task).nlp.ng
    ADD[cls](task)
    problem = build_problem(task)
    assert problem.nlp.ng > before  # its rows are there
    check = problem.check_derivatives(points=2, seed=2)
    assert check.ok, f"{cls.__name__}: {check}"
