"""A fuzzer of scene files (issue 20): built-in scenes perturbed field by field — a value of
another type, out of its range, not finite, missing, an unknown key — and solved by the command
as a user would. For every input: exit 0, 1 or 2, never a traceback, "solved" only when
`spacetime check` passes too, and the output folder either the previous result (untouched), or
one whole new result beside or in it.

The budget is fixed (FUZZ_EXAMPLES inputs, seeded); `FUZZ_EXAMPLES=500 pytest tests/test_fuzz_scenes.py`
runs a longer campaign."""

import json
import math
import os
import shutil
import tomllib

import hypothesis.strategies as hs
import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, seed, settings
from typer.testing import CliRunner

from spacetime.cli.main import app
from spacetime.io.scene import EXAMPLES

EXAMPLES_FUZZED = ("particle", "particle-waypoint", "arm3-reach", "luxo-jump")
BUDGET = int(os.environ.get("FUZZ_EXAMPLES", "40"))
STATS = {"inputs": 0, "exit": {0: 0, 1: 0, 2: 0}}

VALUES = hs.one_of(
    hs.booleans(),
    hs.integers(-(10**12), 10**12),
    hs.sampled_from([0, -1, 1, 2, 3, 10**9, 0.0, -0.5, 1e-12, 1e300, math.inf, -math.inf, math.nan]),
    hs.floats(allow_nan=True, allow_infinity=True),
    hs.text(max_size=12),
    hs.sampled_from(["", "heel", "x", "auto", "ipopt", "fd", "effort", "humanoid", "\x00", "é" * 5]),
    hs.lists(hs.floats(-10, 10), max_size=8),
    hs.dictionaries(hs.sampled_from(["x", "z", "y", "q1", "bogus"]), hs.floats(-5, 5), max_size=3),
)


def _paths(node, prefix=()):
    """Every (path, value) in a parsed scene: keys of tables, items of arrays."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((prefix + (k,), v))
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((prefix + (i,), v))
            out += _paths(v, prefix + (i,))
    return out


def _set(doc, path, value, delete=False):
    node = doc
    for p in path[:-1]:
        node = node[p]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value


@hs.composite
def perturbed_scene(draw):
    name = draw(hs.sampled_from(EXAMPLES_FUZZED))
    doc = tomllib.loads((EXAMPLES / f"{name}.toml").read_text())
    doc["time"]["steps"] = min(doc["time"]["steps"], 100)  # a fuzz input is a quick solve
    for _ in range(draw(hs.integers(1, 2))):
        paths = _paths(doc)
        path, _old = draw(hs.sampled_from(paths))
        how = draw(hs.sampled_from(["replace", "replace", "nudge", "nudge", "delete", "unknown key"]))
        if how == "nudge":  # a valid scene of another size: a number scaled (times stay on the grid or not)
            nums = [(p, v) for p, v in paths if isinstance(v, (int, float)) and not isinstance(v, bool)]
            if nums:
                p, v = draw(hs.sampled_from(nums))
                f = draw(hs.sampled_from([0.5, 0.9, 1.1, 2.0]))
                _set(doc, p, type(v)(v * f) if isinstance(v, float) else max(int(v * f), 0))
        elif how == "delete":
            _set(doc, path, None, delete=True)
        elif how == "unknown key":
            parent = doc
            for p in path[:-1]:
                parent = parent[p]
            if isinstance(parent, dict):
                parent[draw(hs.sampled_from(["colour", "stepz", "at_", "frictoin"]))] = draw(VALUES)
        else:
            _set(doc, path, draw(VALUES))
    return name, doc


def _text(doc) -> str | None:
    try:
        return tomli_w.dumps(doc)
    except (TypeError, ValueError):  # (what TOML cannot hold: the fuzzer's own limit)
        return None


@pytest.fixture(scope="module")
def previous(tmp_path_factory):
    """A solved result the fuzzed solves write over (or, when they do not solve, beside)."""
    root = tmp_path_factory.mktemp("fuzz")
    r = CliRunner().invoke(app, ["solve", "particle", "-o", str(root / "good"), "--no-viewer", "-q"])
    assert r.exit_code == 0, r.output
    return root


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()} if folder.exists() else None


def _whole(folder) -> bool:
    from spacetime.results import Motion

    names = {p.name for p in folder.iterdir()}
    if not {"summary.json", "motion.npz", "model.xml", "task.toml"} <= names:
        return False
    json.loads((folder / "summary.json").read_text())  # strict JSON (NaN would not parse)
    m = Motion.load(folder)
    return m.q.shape[0] == m.t.size and np.isfinite(m.t).all()


@seed(20261220)
@settings(max_examples=BUDGET, deadline=None, suppress_health_check=list(HealthCheck), database=None)
@given(case=perturbed_scene())
def test_fuzzed_scenes(previous, tmp_path_factory, case):
    name, doc = case
    text = _text(doc)
    if text is None:
        return
    work = tmp_path_factory.mktemp("in")
    scene = work / "scene.toml"
    scene.write_text(text)
    out = work / "out"
    shutil.copytree(previous / "good", out)
    before = _snapshot(out)
    runner = CliRunner()
    args = ["solve", str(scene), "-o", str(out), "--max-iterations", "60", "--refinements", "0", "--no-viewer", "-q"]
    r = runner.invoke(app, args)
    STATS["inputs"] += 1
    assert r.exception is None or isinstance(r.exception, SystemExit), (text, r.output, r.exception)
    assert "Traceback" not in r.output, (text, r.output)
    assert r.exit_code in (0, 1, 2), (text, r.exit_code, r.output)
    STATS["exit"][r.exit_code] += 1
    if r.exit_code == 2:  # bad input: nothing written, the previous result as it was
        assert _snapshot(out) == before, text
        assert r.output.strip().startswith("error: ") or "Error" in r.output, (text, r.output)
        return
    status = json.loads((out / "summary.json").read_text())["status"]
    if status == "solved":  # a whole new result, which the independent check passes
        assert _whole(out), text
        c = runner.invoke(app, ["check", str(out)])
        assert c.exit_code == 0, (text, c.output)
    else:  # the solved result stays; the new one went beside it, whole, named by its status
        assert _snapshot(out) == before, text
        side = [p for p in out.parent.iterdir() if p.name.startswith("out.")]
        assert len(side) == 1 and _whole(side[0]), (text, side)
        assert json.loads((side[0] / "summary.json").read_text())["status"] == side[0].name[4:]


def test_fuzz_counts():
    """(The fuzzer's counts, for the note: `pytest -s`.)"""
    print(f"\nfuzzed scene inputs: {STATS['inputs']}, exits {STATS['exit']}")
