"""Benchmarks: `spacetime bench [--quick] [--compare OLD.json] [--viewer-only] [--robots] [--mocap] [--edit] [--validity] [--representations] [--newton-step] [--peer] [--solvers]` (`make bench`).

Measures P1 (the jet particle) on N = 100 … 100 000 steps for each solver, every built-in scene
as `spacetime solve` runs it (iterations include continuation stages), luxo-jump at N = 100 …
1 000, end-to-end times of `spacetime solve`, the import time of the package and its command, and
viewer.html sizes and opening times in headless Chromium (`--viewer-only` for just those). Prints a table and writes
benchmarks/results/latest.json. The machine is small and noisy: compare ratios within one run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

DEFAULT_OUT = Path("benchmarks") / "results" / "latest.json"

# solver → largest N measured (sqpmethod+qrqp and FATROP's CasADi front end grow faster than
# linearly in setup time: 49 s and 130 s at N = 10 000 when first measured)
SOLVER_MAX_N = {"ipopt": 100_000, "sqp": 1_000, "fatrop": 1_000, "direct": 100_000, "stage-ip": 100_000}


def p1(steps: int, representation: str, solver: str) -> dict:
    return {**scene("particle", steps, solver, representation), "problem": "P1"}


SAVED = Path("/tmp/st-bench-scenes")  # each built-in scene's motion, for the viewer figures


def scene(
    name: str,
    steps: int | None = None,
    solver: str = "ipopt",
    representation: str | None = "fd",  # None: the scene's own, else auto
    save: bool = False,
    label: str | None = None,
    task=None,
    **options,
) -> dict:
    import spacetime as st

    task = task if task is not None else st.load_scene(name)
    if steps:
        task = task.with_steps(steps)
    t0 = time.perf_counter()
    m = task.solve(solver=solver, representation=representation, **options)
    wall = time.perf_counter() - t0
    if save:
        m.save(SAVED / name)
    s = m.summary
    return {
        "problem": label or name,
        "representation": s["representation"] if representation is None else representation,
        "solver": solver,
        "N": task.steps,
        "status": s["status"],
        "iterations": s["iterations"],
        "build_s": s["build_seconds"],
        "solve_s": s["solve_seconds"],
        "wall_s": wall,
        # the last solver run's seconds over its own iterations (continuation stages are in wall_s)
        "s_per_iter": s["solve_seconds"]
        / max(1, s["iterations"] - sum(c["iterations"] for c in s.get("continuation", []))),
        "function_share": (s["function_seconds"] / s["solve_seconds"])
        if s.get("function_seconds") is not None and s["solve_seconds"] > 0
        else None,
        "objective": s["objective"],
        # the replay's verdict and what refinement did (docs/theory.md, mesh refinement)
        "replay_pct": 100 * s["replay"]["max_relative_defect"],
        "replay_s": s["replay"].get("seconds"),
        "final": f"{s['representation']} {s['steps']}",
        "grids": [
            (g["representation"], g["steps"], g["status"], 100 * g["max_relative_defect"], g["seconds"])
            for g in s.get("refinements", [])
        ],
    }


def validity() -> list[dict]:
    """Every built-in scene as `spacetime solve` runs it (solver and representation auto, refinement
    on), issue 17's far jump, and arm3-reach and luxo-jump on 40 steps: status, worst replayed
    interval, the grids refinement tried, wall seconds."""
    import tomllib

    from spacetime.io.scene import EXAMPLES, examples, parse_scene

    rows = []
    for name, _ in examples():  # the scene's own representation where it names one, as `spacetime solve`
        rows.append(scene(name, solver="auto", representation=None))
        print(_validity_row(rows[-1]), flush=True)
    for name in ("arm3-reach", "luxo-jump"):
        rows.append(scene(name, 40, solver="auto", representation="auto", label=f"{name} --steps 40"))
        print(_validity_row(rows[-1]), flush=True)
    text = (EXAMPLES / "luxo-jump.toml").read_text().replace("pose = [0.5, 0.0, 0.0", "pose = [10.0, 0.0, 0.0")
    far = parse_scene(tomllib.loads(text)).with_steps(40)
    rows.append(scene("luxo-jump", solver="auto", representation="auto", label="far jump (10 m), 40 steps", task=far))
    print(_validity_row(rows[-1]), flush=True)
    return rows


REFERENCE = (
    ("P1", "particle"),
    ("P2", "arm3-reach"),
    ("P3", "luxo-jump"),
    ("P4", "biped5-walk"),
    ("P5", "humanoid-jump"),
)


def representations() -> list[dict]:
    """Each reference problem (docs/problems.md) on each representation that takes it, on its own
    steps, refinement off: the replay's verdict, objective and cost. The humanoid (quaternions: no
    B-spline) runs Hermite–Simpson on half its steps — the same samples — started from fd's motion,
    since from its keyframes alone it takes most of an hour."""
    import spacetime as st

    rows = []
    for label, name in REFERENCE:
        task = st.load_scene(name)
        fd = None
        for rep in ("fd", "bspline", "hermite-simpson"):
            t, opts = task, {}
            if name == "humanoid-jump" and rep == "bspline":
                continue
            if name == "humanoid-jump" and rep == "hermite-simpson":
                t, opts = task.with_steps(task.steps // 2), {"guess": fd, "refine": False}
            t0 = time.perf_counter()
            m = t.solve(solver="ipopt", representation=rep, refinements=0, **opts)
            if rep == "fd":
                fd = m
            s = m.summary
            rows.append(
                {
                    "problem": f"{label} {name}",
                    "representation": rep,
                    "steps": s["steps"],
                    "samples": int(m.t.size),
                    "status": s["status"],
                    "replay_pct": 100 * s["replay"]["max_relative_defect"],
                    "where": f"{s['replay']['dof']}, t = {s['replay']['time']:.3g} s" if s["replay"]["dof"] else "",
                    "objective": s["objective"],
                    "iterations": s["iterations"],
                    "wall_s": time.perf_counter() - t0,
                }
            )
            print(_representation_row(rows[-1]), flush=True)
    return rows


def _representation_row(r: dict) -> str:
    return (
        f"| {r['problem']} | {r['representation']} | {r['steps']} ({r['samples']}) | {r['status']} | "
        f"{r['replay_pct']:.3g} % ({r['where']}) | {r['objective']:.6g} | {r['iterations']} | {r['wall_s']:.1f} |"
    )


def representations_table(rows: list[dict]) -> str:
    out = [
        "| problem | representation | steps (samples) | status | worst replayed interval | objective | iterations | wall s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    return "\n".join(out + [_representation_row(r) for r in rows])


def validity_table(rows: list[dict]) -> str:
    out = [
        "| scene | status | worst replayed interval | final grid | grids tried (representation, N: defect) | "
        "replay s | wall s |",
        "|---|---|---|---|---|---|---|",
    ]
    return "\n".join(out + [_validity_row(r) for r in rows])


def _validity_row(r: dict) -> str:
    grids = ", ".join(f"{g[0]} {g[1]}: {g[3]:.3g} %" for g in r["grids"]) or "–"
    rs = "–" if r.get("replay_s") is None else f"{r['replay_s']:.2f}"
    return (
        f"| {r['problem']} | {r['status']} | {r['replay_pct']:.3g} % | {r['final']} | {grids} | {rs} | "
        f"{r['wall_s']:.1f} |"
    )


# (scene, representation, steps, whether IPOPT solves it for its own time per iteration: the
# humanoid's Hermite–Simpson solve takes half an hour here, luxo-jump at fd 1000 minutes)
NEWTON_CASES = [
    ("luxo-jump", "fd", 100, True),
    ("luxo-jump", "fd", 1000, False),
    ("luxo-jump", "hermite-simpson", 100, True),
    ("luxo-jump", "hermite-simpson", 200, True),
    ("humanoid-jump", "hermite-simpson", 60, False),
    ("biped5-walk", "fd", 80, True),  # periodic: a border of 14 rows
]


def newton_step(scene_name: str, rep: str, steps: int, with_ipopt: bool = True, repeat: int = 5) -> dict:
    """One Newton step's linear algebra on a scene's KKT matrix at its start (Hessian with random
    multipliers, a barrier-like diagonal): factorize and solve by the block-tridiagonal LDLᵀ
    (solvers/blocktri.py) against SciPy's SuperLU on the same matrix, best of ``repeat``, with the
    two steps' largest difference (relative); and IPOPT + MUMPS's own search direction per
    iteration on the scene (CasADi's MUMPS linsol was tried as the same-matrix reference and
    returned steps with residual 8e2 on luxo-jump's matrix: not used)."""
    import numpy as np
    import scipy.sparse as sps
    import scipy.sparse.linalg as spl

    import spacetime as st
    from spacetime.formulation.problem import build_problem
    from spacetime.solvers.blocktri import StageKKT, one_blas_thread

    p = build_problem(st.load_scene(scene_name).with_steps(steps), rep)
    nlp, num = p.nlp, p.nlp.numeric
    w = p.initial_guess()
    H = num.hess(w, 1.0, np.random.default_rng(0).standard_normal(nlp.ng)).tocoo()
    J = num.jac_coo(w)
    free = nlp.flat(nlp.lbx) != nlp.flat(nlp.ubx)
    d_x, d_c = np.full(nlp.nw, 1e-2), np.where(nlp.lbg == nlp.ubg, 1e-8, 1.0)
    kkt = StageKKT(nlp, free, (H.row, H.col), (J.row, J.col))
    r_x, r_c = np.ones(nlp.nw), np.ones(nlp.ng)
    rhs = kkt.rhs(r_x, r_c)

    def ours():
        kkt.fill(H.data, J.data, d_x, d_c)
        inertia = kkt.factorize()
        return inertia, kkt.unpack(kkt.solve(rhs))

    def best(fn):
        out, ts = None, []
        for _ in range(repeat + 1):  # the first call compiles (numba) or analyses (MUMPS)
            t0 = time.perf_counter()
            out = fn()
            ts.append(time.perf_counter() - t0)
        return min(ts[1:]), out

    with one_blas_thread():  # as stage-ip runs it
        t_fill = best(lambda: kkt.fill(H.data, J.data, d_x, d_c))[0]
        t_ours, (inertia, (dw, dl)) = best(ours)
    f = np.flatnonzero(free)
    Hf = (H + sps.triu(H, 1).T).tocsc()[f][:, f] + sps.diags(d_x[f])
    Jf = J.tocsc()[:, f]
    K = sps.bmat([[Hf, Jf.T], [Jf, -sps.diags(d_c)]]).tocsc()
    b = np.concatenate([r_x[f], r_c])
    t_lu, x = best(lambda: spl.splu(K).solve(b))
    ref = np.concatenate([dw[f], dl])
    ipopt = _ipopt_direction(scene_name, rep, steps) if with_ipopt else None
    return {
        "scene": scene_name,
        "representation": rep,
        "steps": steps,
        "kkt_rows": int(K.shape[0]),
        "blocks": int(kkt.bt.N),
        "block_size": int(kkt.bt.s),
        "coupled": int(kkt.bt.c),
        "border": int(kkt.border.size),
        "inertia": list(inertia),
        "ours_ms": 1e3 * (t_ours - t_fill),
        "fill_ms": 1e3 * t_fill,
        "superlu_ms": 1e3 * t_lu,
        "ipopt_direction_ms": ipopt,
        "difference": float(np.abs(ref - x).max() / max(np.abs(x).max(), 1e-300)),
    }


def _ipopt_direction(scene_name: str, rep: str, steps: int) -> float | None:
    """IPOPT + MUMPS's own time per iteration for its search direction (its timing statistics:
    ComputeSearchDirection, which includes the inertia corrections' refactorizations), solving the
    scene once (refinement and continuation off), in a subprocess whose output is read."""
    import re

    code = (
        f"import spacetime as st; st.load_scene({scene_name!r}).with_steps({steps}).solve(solver='ipopt', "
        f"representation={rep!r}, refinements=0, refine=False, residuals=False, "
        "solver_options={'ipopt.print_timing_statistics': 'yes', 'ipopt.print_level': 5})"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout
    its = re.search(r"Number of Iterations\.*:\s*(\d+)", out)
    sd = re.search(r"ComputeSearchDirection\.*:\s*[\d.]+ \(sys:\s*[\d.]+ wall:\s*([\d.]+)\)", out)
    if not (its and sd) or int(its.group(1)) == 0:
        return None
    return 1e3 * float(sd.group(1)) / int(its.group(1))


PEER_SCRIPT = Path(__file__).resolve().parents[3] / "benchmarks" / "peer_rockit_luxo.py"
PEER_TIMEOUT = 600  # s (rockit + FATROP did not finish N = 100 in 20 minutes)


def _last_json(cmd: list[str], timeout: float) -> tuple[dict | None, str]:
    """(the last JSON line a subprocess printed, or None; why there is none: its last line on
    stderr, or the timeout)."""
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, f"did not finish in {timeout} s"
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    return (json.loads(lines[-1]) if lines else None), (r.stderr.strip().splitlines() or ["?"])[-1]


def peer(steps: int = 100) -> list[dict]:
    """P3's jump by the peer (rockit + FATROP, rockit + IPOPT; each in its own process, when rockit
    is installed and the script is there: a clone of the repository) and by spacetime's luxo-jump
    on the same grid (fd, the replay ladder off, so that one NLP is solved; then as shipped). The
    two formulations differ (docs/problems.md, P3): the objectives are each one's own."""
    import importlib.util

    rows = []
    if importlib.util.find_spec("rockit") is None or not PEER_SCRIPT.exists():
        print("(the peer needs rockit (pip install rockit-meco) and a clone of the repository)", flush=True)
    else:
        for solver in ("fatrop", "ipopt"):
            row, _ = _last_json([sys.executable, str(PEER_SCRIPT), str(steps), solver], PEER_TIMEOUT)
            row = row or {"peer": f"rockit + {solver}", "status": "did not finish"}
            rows.append(row)
            print(row, flush=True)
    for solver in ("stage-ip", "ipopt"):
        for label, opts in (
            (f"spacetime luxo-jump fd {steps}", {"refinements": 0, "refine": False}),
            ("spacetime luxo-jump as shipped", {}),
        ):
            r = scene("luxo-jump", steps if opts else None, solver, "fd" if opts else None, **opts)
            rows.append(
                {
                    "peer": f"{label}, {solver}",
                    "steps": r["N"],
                    "status": r["status"],
                    "iterations": r["iterations"],
                    "objective": r["objective"],
                    "build_s": r["build_s"],
                    "solve_s": r["solve_s"],
                    "wall_s": r["wall_s"],
                }
            )
            print(rows[-1], flush=True)
    return rows


def peer_table(rows: list[dict]) -> str:
    out = [
        "| run | N | status | iterations | objective | build s | solve s (the last solver run's) | end to end s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "objective" not in r:
            out.append(f"| {r['peer']} | – | {r['status']} | – | – | – | – | – |")
            continue
        wall = r.get("wall_s", r["build_s"] + r["solve_s"])
        out.append(
            f"| {r['peer']} | {r['steps']} | {r['status']} | {r['iterations']} | {r['objective']:.4g} | "
            f"{r['build_s']:.2f} | {r['solve_s']:.2f} | {wall:.2f} |"
        )
    return "\n".join(out)


BEST_OPTIMA = Path(__file__).resolve().parents[3] / "benchmarks" / "best_optima.json"
SOLVER_TIMEOUT = 1800  # s, one scene on one solver (luxo-soup takes minutes on both)
SOLVERS_COMPARED = ("stage-ip", "ipopt")


def solvers(names: list[str] | None = None) -> list[dict]:
    """Every built-in scene (or ``names``) as `spacetime solve SCENE --solver S` runs it (the
    replay's ladder, the continuation), on stage-ip and on IPOPT, each solve in a fresh process
    so that its seconds are a first solve's (numba's compiled code loaded, the kernels made, the
    problem built: from ``task.solve`` on, the imports before it left out)."""
    from spacetime.io.scene import examples

    rows = []
    for name in names or [n for n, _ in examples() if n != "humanoid-jump"]:
        for solver in SOLVERS_COMPARED:
            code = (
                "import json, spacetime.cli.bench as b; "
                f"r = b.scene({name!r}, None, {solver!r}, None); print(json.dumps(r, default=str))"
            )
            row, why = _last_json([sys.executable, "-c", code], SOLVER_TIMEOUT)
            row = row or {"error": why}
            row.update(problem=name, solver=solver)
            rows.append(row)
            print(row, flush=True)
    return rows


def best_known() -> dict:
    """{scene: {"objective", "grid", "found_by"}}: the best optima known (benchmarks/best_optima.json
    in a clone of the repository; empty without it)."""
    return json.loads(BEST_OPTIMA.read_text())["scenes"] if BEST_OPTIMA.exists() else {}


def solvers_table(rows: list[dict], known: dict | None = None) -> str:
    """One line a scene: each solver's objective / iterations / seconds end to end (its status
    when not solved, and how far above the best optimum known on the same grid it stopped), the
    best known and stage-ip's seconds over IPOPT's. A run below the best known says so."""
    known = best_known() if known is None else known
    by = {}
    for r in rows:
        by.setdefault(r["problem"], {})[r["solver"]] = r
    out = [
        "| scene | " + " | ".join(f"{s} J / iterations / s (above the best)" for s in SOLVERS_COMPARED)
        + " | best known J (grid) | time ratio |",
        "|---|" + "---|" * len(SOLVERS_COMPARED) + "---|---|",
    ]  # fmt: skip
    for name, got in by.items():
        best = known.get(name)
        cells = []
        for s in SOLVERS_COMPARED:
            r = got.get(s, {"error": "not run"})
            if "objective" not in r:
                cells.append(r.get("error", "?"))
                continue
            tag = "" if r["status"] == "solved" else f" ({r['status']})"
            cell = f"{r['objective']:.4f} / {r['iterations']} / {r['wall_s']:.2f}{tag}"
            if best is not None and r.get("final") == best["grid"]:
                gap = (r["objective"] - best["objective"]) / abs(best["objective"])
                cell += " **below the best known**" if gap < -1e-6 else f" (+{100 * max(gap, 0.0):.2f} %)"
            cells.append(cell)
        a, b = (got.get(s, {}) for s in SOLVERS_COMPARED)
        ratio = f"{a['wall_s'] / b['wall_s']:.2f}" if "wall_s" in a and "wall_s" in b and b["wall_s"] > 0 else "–"
        ref = f"{best['objective']:.4f} ({best['grid']})" if best is not None else "–"
        out.append(f"| {name} | " + " | ".join(cells) + f" | {ref} | {ratio} |")
    return "\n".join(out)


def newton_table(rows: list[dict]) -> str:
    out = [
        "| scene | representation | N | KKT rows | blocks × size (coupled) + border | block LDLᵀ ms | fill ms | SuperLU ms "
        "| IPOPT + MUMPS direction ms / iteration | step difference |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['scene']} | {r['representation']} | {r['steps']} | {r['kkt_rows']} | {r['blocks']} × {r['block_size']} "
            f"({r['coupled']})"
            + (f" + {r['border']}" if r.get("border") else "")
            + f" | {r['ours_ms']:.2f} | {r['fill_ms']:.2f} | {r['superlu_ms']:.2f} | "
            + (f"{r['ipopt_direction_ms']:.2f}" if r["ipopt_direction_ms"] is not None else "–")
            + f" | {r['difference']:.1e} |"
        )
    return "\n".join(out)


def dynamics_eval(name: str, states: int = 2000) -> dict:
    """Inverse dynamics of a built-in character: µs per state of the SX function and of its
    Jacobian with respect to (q, q̇, q̈), evaluated mapped over many random states."""
    import casadi as ca
    import numpy as np

    from spacetime.dynamics import inverse_dynamics_expr
    from spacetime.model import characters

    ch = characters.by_name(name)
    q, v, a = ca.SX.sym("q", ch.nq), ca.SX.sym("v", ch.nv), ca.SX.sym("a", ch.nv)
    e = inverse_dynamics_expr(ch, q, v, a)
    x = ca.vertcat(q, v, a)
    f = ca.Function("id", [x], [e])
    J = ca.Function("id_jacobian", [x], [ca.jacobian(e, x)])
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (x.shape[0], states))
    out = {"character": name, "nq": ch.nq, "nv": ch.nv, "id_nodes": f.n_nodes(), "jac_nnz": J.sparsity_out(0).nnz()}
    for key, fn in (("id_us", f), ("jac_us", J)):
        m = fn.map(states)
        m(X)
        t0 = time.perf_counter()
        reps = 5
        for _ in range(reps):
            m(X)
        out[key] = (time.perf_counter() - t0) / reps / states * 1e6
    return out


def cli_wall(args: list[str], repeat: int = 1) -> float:
    exe = [sys.executable, "-m", "spacetime.cli.main"]
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = subprocess.run([*exe, *args], capture_output=True, text=True, cwd="/tmp")
        best = min(best, time.perf_counter() - t0)
        if r.returncode != 0:
            raise RuntimeError(r.stderr)
    return best


def import_time(code: str, repeat: int = 5) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    return best


def compiled_and_warm() -> list[dict]:
    """luxo-jump with compiled stage kernels (a cold cache, then a warm one), and re-solves after
    a small change (the landing 2 cm further) from scratch and from the previous motion."""
    import dataclasses
    import tempfile

    import spacetime as st

    rows = []
    with tempfile.TemporaryDirectory() as cache:
        old = os.environ.get("SPACETIME_CACHE")
        os.environ["SPACETIME_CACHE"] = cache
        try:
            rows.append(scene("luxo-jump", label="luxo-jump (compiled, cold cache)", compile=True))
            rows.append(scene("luxo-jump", label="luxo-jump (compiled, warm cache)", compile=True))
        finally:
            if old is None:
                os.environ.pop("SPACETIME_CACHE")
            else:
                os.environ["SPACETIME_CACHE"] = old
    task = st.load_scene("luxo-jump")
    first = task.solve()
    moved = task.with_steps(task.steps)
    p = moved.poses[-1]
    moved.poses[-1] = dataclasses.replace(p, coords={**p.coords, 0: p.coords[0] + 0.02})
    rows.append(scene("luxo-jump", label="luxo-jump, landing +2 cm (cold)", task=moved))
    rows.append(scene("luxo-jump", label="luxo-jump, landing +2 cm (warm start)", task=moved, guess=first))
    for r in rows:
        print(_row(r), flush=True)
    return rows


def viewer_open(files: dict, repeat: int = 3) -> list[dict]:
    """viewer.html: its size, and the milliseconds from navigation to the first drawn frame in
    headless Chromium (software WebGL), best of ``repeat`` fresh pages."""
    import shutil

    out = []
    chromium = shutil.which("chromium")
    if chromium is None:
        print("no chromium: viewer open times not measured (make test installs it)", flush=True)
    from playwright.sync_api import sync_playwright

    from spacetime.viz.viewer import HEADLESS_CHROMIUM_ARGS

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=list(HEADLESS_CHROMIUM_ARGS)) if chromium else None
        for name, f in files.items():
            if not f.exists():
                continue
            ms = []
            for _ in range(repeat if browser else 0):
                page = browser.new_page(viewport={"width": 1000, "height": 700})
                page.goto(f.resolve().as_uri())
                while not page.evaluate("!!(window.spacetime && window.spacetime.ready)"):  # (CSP: no eval)
                    time.sleep(0.01)
                ms.append(page.evaluate("window.spacetime.readyMs"))
                page.close()
            row = {"motion": name, "bytes": f.stat().st_size, "open_ms": min(ms) if ms else None}
            out.append(row)
            print(row, flush=True)
        if browser:
            browser.close()
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="spacetime bench", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="N up to 10 000 only")
    ap.add_argument("--compare", type=Path, help="a previous results JSON to compare with")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"results JSON [default: {DEFAULT_OUT}]")
    ap.add_argument(
        "--validity",
        action="store_true",
        help="only the replay figures: every built-in scene as `spacetime solve` runs it, the far jump, 40-step grids",
    )
    ap.add_argument(
        "--viewer-only",
        action="store_true",
        help="only the viewer figures (luxo-jump solved again; other scenes' motions reused from " + str(SAVED) + ")",
    )
    ap.add_argument(
        "--representations",
        action="store_true",
        help="only the representations compared: each reference problem on fd, bspline and hermite-simpson",
    )
    ap.add_argument(
        "--newton-step",
        action="store_true",
        help="only the Newton step's linear algebra: the block-tridiagonal LDLᵀ against MUMPS on scenes' KKT matrices",
    )
    ap.add_argument(
        "--peer",
        action="store_true",
        help="only the peer: P3's jump written by hand in rockit (benchmarks/peer_rockit_luxo.py; needs "
        "`pip install rockit-meco`) with FATROP and IPOPT, beside luxo-jump on stage-ip and IPOPT",
    )
    ap.add_argument(
        "--solvers",
        action="store_true",
        help="only the solvers compared: every built-in scene but the humanoid as shipped, on stage-ip and on IPOPT, "
        "each solve in its own process",
    )
    ap.add_argument(
        "--interrupt",
        action="store_true",
        help="only Ctrl-C to exit: every built-in scene as `spacetime solve` runs it, interrupted at a random point",
    )
    ap.add_argument(
        "--robots",
        action="store_true",
        help="only the robots' own files: each scene of examples/robots/ solved and checked as a user runs them "
        "(its models first: python examples/robots/fetch.py)",
    )
    ap.add_argument(
        "--mocap",
        action="store_true",
        help="only motion capture: examples/mocap/'s clips imported, fitted and solved as a user runs them, a "
        "transformation solved warm (its clips first: python examples/mocap/fetch.py)",
    )
    ap.add_argument(
        "--sweep",
        action="store_true",
        help="only the sweeps: luxo-jump's landing over 21 points with and without continuation, and a 40-point "
        "sweep on 1 and 2 workers (about 20 minutes on 2 cores)",
    )
    ap.add_argument(
        "--edit",
        action="store_true",
        help="only the editor: 20 scripted drags of luxo-jump's landing in headless Chromium (release to "
        "drawn), and hand drags of the humanoid's flight re-solved in their window (about 6 minutes)",
    )
    a = ap.parse_args(argv)
    only = [
        (a.edit, "edit", edit_rows, edit_table),
        (a.robots, "robots", robot_rows, robots_table),
        (a.mocap, "mocap", mocap_rows, mocap_table),
        (a.sweep, "sweep", sweep_rows, sweep_table),
        (a.interrupt, "interrupt", interrupt_rows, interrupt_table),
        (a.solvers, "solvers", solvers, solvers_table),
        (a.peer, "peer", peer, peer_table),
        (a.newton_step, "newton_step", _newton_rows, newton_table),
    ]
    only += [(a.representations, "representations", representations, representations_table)]
    only += [(a.validity, "validity", validity, validity_table)]
    for asked, key, measure, tabulate in only:
        if asked:
            rows = measure()
            a.out.parent.mkdir(parents=True, exist_ok=True)
            a.out.write_text(json.dumps({key: rows, "when": time.strftime("%Y-%m-%d %H:%M:%S")}, indent=2) + "\n")
            print()
            print(tabulate(rows))
            return
    if a.viewer_only:
        _viewer_only()
        return
    sizes = [100, 1_000, 10_000] + ([] if a.quick else [100_000])
    rows = _p1_rows(sizes)
    scenes = _scene_rows()
    dyn = [dynamics_eval(n) for n in ("arm3", "luxo", "biped5", "humanoid")]
    for d in dyn:
        print(d, flush=True)
    cli = _cli_rows(sizes)
    result = {
        "viewer": viewer_open(_viewer_files()),
        "machine": os.uname().nodename,
        "cpus": os.cpu_count(),
        "p1": rows,
        "scenes": scenes,
        "dynamics": dyn,
        "cli_end_to_end_s": cli,
        "import_s": _import_rows(),
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(result, indent=2) + "\n")
    print()
    print(table(result, json.loads(a.compare.read_text()) if a.compare else None))
    print(f"\nwrote {a.out}")


ROBOTS = Path(__file__).resolve().parents[3] / "examples" / "robots"


def robot_rows() -> list[dict]:
    """Each scene of examples/robots/ as a user runs it: `spacetime solve SCENE` and `spacetime
    check` in their own processes; wall seconds, status, iterations, the grid, the worst replayed
    interval, the check's verdict (MuJoCo's inverse dynamics on the original file and the replay)
    and the largest share of an actuator's range the motion uses."""
    import tempfile

    import numpy as np

    from spacetime.io.scene import load_scene
    from spacetime.results import Motion

    if not (ROBOTS / "models").exists():
        raise SystemExit(f"no models in {ROBOTS / 'models'}: run python {ROBOTS / 'fetch.py'} first")
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for path in sorted(ROBOTS.glob("*.toml")):
            out = Path(d) / path.stem
            t0 = time.perf_counter()
            p = subprocess.run(
                [sys.executable, "-m", "spacetime.cli.main", "solve", str(path), "-o", str(out), "-q"],
                capture_output=True,
                text=True,
            )
            wall = time.perf_counter() - t0
            c = subprocess.run(
                [sys.executable, "-m", "spacetime.cli.main", "check", str(out)], capture_output=True, text=True
            )
            m = Motion.load(out)
            ch = load_scene(path).character
            used = 0.0
            for j in ch.joints:
                if j.force_range is not None:
                    i = ch.dof_names.index(j.name)
                    lo, hi = j.force_range
                    used = max(
                        used,
                        float(np.max(np.maximum(m.tau[:, i] / hi if hi > 0 else 0, m.tau[:, i] / lo if lo < 0 else 0))),
                    )
            s = m.summary
            rows.append(
                {
                    "scene": path.stem,
                    "robot": ch.name,
                    "nq": ch.nq,
                    "status": s["status"],
                    "exit": p.returncode,
                    "wall_s": wall,
                    "iterations": s["iterations"],
                    "grid": f"{s['representation']} {s['steps']}",
                    "replay_pct": 100 * float(s.get("replay", {}).get("max_relative_defect", float("nan"))),
                    "check": "passed" if c.returncode == 0 else f"failed ({c.returncode})",
                    "actuator_share": used,
                }
            )
            print(rows[-1], flush=True)
    return rows


def robots_table(rows: list[dict]) -> str:
    out = [
        "| scene | robot (nq) | status | wall s | iterations | final grid | worst replayed interval | "
        "spacetime check | largest share of an actuator's range |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['scene']} | {r['robot']} ({r['nq']}) | {r['status']} | {r['wall_s']:.1f} | {r['iterations']} | "
            f"{r['grid']} | {r['replay_pct']:.3g} % | {r['check']} | {100 * r['actuator_share']:.0f} % |"
        )
    return "\n".join(out)


MOCAP = Path(__file__).resolve().parents[3] / "examples" / "mocap"
# (name, the clip, `spacetime import`'s options, `spacetime solve`'s, the case it starts from)
MOCAP_CASES = (
    (
        "step (the walk's first 0.5 s)",
        "test_freebvh.bvh",
        ["--end", "0.5"],
        ["--representation", "fd", "--refinements", "0"],
        None,
    ),
    (
        "step, 20 % longer",
        "test_freebvh.bvh",
        ["--end", "0.5", "--stride", "1.2"],
        ["--representation", "fd", "--refinements", "0"],
        "step (the walk's first 0.5 s)",
    ),
    (
        "stand (CMU style, a user's map), 1 s",
        "test_mocapbank.bvh",
        ["--end", "1", "--map", "head_top="],
        ["--representation", "fd", "--refinements", "0"],
        None,
    ),
    ("walk, turn and walk back (2.27 s)", "test_freebvh.bvh", [], ["--time-limit", "900"], None),
)


def mocap_rows() -> list[dict]:
    """Each case of MOCAP_CASES as a user runs it: `spacetime import`, `spacetime solve` (warm with
    --start-from where the case names one) and `spacetime check`, each in its own process."""
    import tempfile

    from spacetime.results import Motion

    clips = MOCAP / "clips"
    if not clips.exists():
        raise SystemExit(f"no clips in {clips}: run python {MOCAP / 'fetch.py'} first")
    rows, outs = [], {}
    with tempfile.TemporaryDirectory() as d:
        for name, clip, opts, solve_opts, start in MOCAP_CASES:
            scene, out = Path(d) / f"{len(rows)}.toml", Path(d) / f"out{len(rows)}"
            cmd = [sys.executable, "-m", "spacetime.cli.main"]
            t0 = time.perf_counter()
            imp = subprocess.run(
                [*cmd, "import", str(clips / clip), "-o", str(scene), *opts], capture_output=True, text=True
            )
            import_wall = time.perf_counter() - t0
            if imp.returncode != 0:
                rows.append({"case": name, "status": f"import failed: {imp.stderr.strip()[-200:]}"})
                continue
            warm = ["--start-from", str(outs[start])] if start in outs else []
            t0 = time.perf_counter()
            p = subprocess.run(
                [*cmd, "solve", str(scene), "-o", str(out), "-q", *solve_opts, *warm], capture_output=True, text=True
            )
            wall = time.perf_counter() - t0
            # an unsolved result goes beside the folder asked for (OUT.unresolved, OUT.timeout …)
            written = next((f for f in sorted(Path(d).glob(out.name + "*")) if (f / "summary.json").exists()), out)
            outs[name] = written
            c = subprocess.run([*cmd, "check", str(written)], capture_output=True, text=True)
            s = Motion.load(written).summary
            tr = s.get("tracking", {})
            raw, res = tr.get("clip_root_force") or {}, tr.get("root_force") or {}
            rows.append(
                {
                    "case": name,
                    "import_s": import_wall,
                    "fit_s": tr.get("fit", {}).get("fit_seconds", float("nan")),
                    "fit_rms_cm": 100 * tr.get("fit", {}).get("fit_rms_marker_error", float("nan")),
                    "status": s["status"],
                    "exit": p.returncode,
                    "solve_wall_s": wall,
                    "iterations": s["iterations"],
                    "grid": f"{s['representation']} {s['steps']}",
                    "rms_angle_deg": math.degrees(tr.get("rms_angle_error", float("nan"))),
                    "rms_marker_cm": 100 * tr.get("rms_marker_error", float("nan")),
                    "clip_root_force": (raw.get("force_peak", float("nan")), raw.get("force_rms", float("nan"))),
                    "root_force": (res.get("force_peak", float("nan")), res.get("force_rms", float("nan"))),
                    "replay_pct": 100 * float(s.get("replay", {}).get("max_relative_defect", float("nan"))),
                    "check": "passed" if c.returncode == 0 else f"failed ({c.returncode})",
                    "warm": bool(warm),
                }
            )
            print(rows[-1], flush=True)
    return rows


def mocap_table(rows: list[dict]) -> str:
    out = [
        "| case | import s (fit s) | fit RMS | status | solve wall s | iterations | grid | RMS angle to clip | "
        "RMS marker to clip | clip's root force peak / RMS | result's | worst replayed interval | spacetime check |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "import_s" not in r:
            out.append(f"| {r['case']} | {r['status']} |" + " |" * 11)
            continue
        raw, res = r["clip_root_force"], r["root_force"]
        out.append(
            f"| {r['case']}{' (warm)' if r['warm'] else ''} | {r['import_s']:.1f} ({r['fit_s']:.1f}) | "
            f"{r['fit_rms_cm']:.2g} cm | {r['status']} | {r['solve_wall_s']:.0f} | {r['iterations']} | {r['grid']} | "
            f"{r['rms_angle_deg']:.2g}° | {r['rms_marker_cm']:.2g} cm | {raw[0]:.0f} / {raw[1]:.0f} N | "
            f"{res[0]:.2g} / {res[1]:.2g} N | {r['replay_pct']:.3g} % | {r['check']} |"
        )
    return "\n".join(out)


# the sweeps measured: (what, the command's arguments after `spacetime sweep`)
SWEEPS = (
    ("21 landings, continuation", ["luxo-jump", "--vary", "constraint[1].pose.x=0.2:1.2:21"]),
    ("21 landings, every point cold", ["luxo-jump", "--vary", "constraint[1].pose.x=0.2:1.2:21", "--no-continuation"]),
    ("40 landings, 1 worker", ["luxo-jump", "--vary", "constraint[1].pose.x=0.3:0.7:40", "--workers", "1"]),
    ("40 landings, 2 workers", ["luxo-jump", "--vary", "constraint[1].pose.x=0.3:0.7:40", "--workers", "2"]),
)


def sweep_rows() -> list[dict]:
    """Each sweep of SWEEPS as a user runs it (`spacetime sweep … --no-viewer`, each point checked),
    in its own process: its wall time, and from its table the statuses, checks, iterations and
    cold starts. The two 21-point sweeps (one thread each) run side by side, one per core, so that
    both see the same machine; the 40-point ones alone (the second takes both cores)."""
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory() as d:
        for batch in (SWEEPS[:2], SWEEPS[2:3], SWEEPS[3:]):
            running = []
            for what, args in batch:
                out = f"{d}/{len(rows) + len(running)}"
                cmd = [sys.executable, "-m", "spacetime.cli.main", "sweep", *args, "--no-viewer", "-q", "-o", out]
                running.append(
                    (what, out, time.perf_counter(), subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True))
                )
            for what, out, t0, p in running:
                p.communicate(timeout=7200)
                rows.append(_sweep_row(what, out, time.perf_counter() - t0, p.returncode))
                print({k: v for k, v in rows[-1].items() if k != "objectives"}, flush=True)
    return rows


def _sweep_row(what: str, out: str, wall: float, code: int) -> dict:
    import csv

    with open(f"{out}/sweep.csv", newline="") as f:
        table = list(csv.DictReader(f))
    statuses: dict = {}
    for r in table:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    return {
        "sweep": what,
        "points": len(table),
        "wall_s": wall,
        "exit_code": code,
        "statuses": statuses,
        "checked": sum(r["check"] == "passed" for r in table),
        "cold": sum(r["start"].startswith("cold") for r in table),
        "iterations": sum(int(r["iterations"] or 0) for r in table),
        "point_s": sum(float(r["seconds"] or 0) for r in table),
        "objectives": [float(r["objective"]) if r["objective"] else None for r in table],
    }


def sweep_table(rows: list[dict]) -> str:
    out = [
        "| sweep | points | wall s | statuses | check passed | cold starts | iterations |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        told = ", ".join(f"{v} {k}" for k, v in sorted(r["statuses"].items()))
        out.append(
            f"| {r['sweep']} | {r['points']} | {r['wall_s']:.0f} | {told} | {r['checked']} | {r['cold']} | {r['iterations']} |"
        )
    by = {r["sweep"]: r for r in rows}
    pairs = [
        ("continuation against cold starts", "21 landings, every point cold", "21 landings, continuation"),
        ("2 workers against 1", "40 landings, 1 worker", "40 landings, 2 workers"),
    ]
    for name, slow, fast in pairs:
        if slow in by and fast in by:
            out.append(f"\n{name}: {by[slow]['wall_s'] / by[fast]['wall_s']:.2f}× the throughput")
    return "\n".join(out)


INTERRUPT_AFTER = (0.3, 0.9)  # where in a scene's solve Ctrl-C comes: a uniform fraction of its length


def interrupt_rows(seed: int = 0) -> list[dict]:
    """Ctrl-C to exit, on every built-in scene as `spacetime solve` runs it: the scene solved once
    to learn its length, then again with SIGINT at a random fraction of it; the seconds from the
    signal to the process's exit, its exit code, and what it saved (the stage it stopped in)."""
    import random
    import signal
    import tempfile

    from spacetime.io.scene import examples

    rng = random.Random(seed)
    rows = []
    for name, _ in examples():
        with tempfile.TemporaryDirectory() as d:
            cmd = [sys.executable, "-m", "spacetime.cli.main", "solve", name, "-q", "--no-viewer", "-o"]
            t0 = time.perf_counter()
            subprocess.run([*cmd, f"{d}/first"], capture_output=True, timeout=3600)
            length = time.perf_counter() - t0
            at = rng.uniform(*INTERRUPT_AFTER) * length
            p = subprocess.Popen(
                [*cmd, f"{d}/out"],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
            )
            time.sleep(at)
            t1 = time.perf_counter()
            p.send_signal(signal.SIGINT)
            _, err = p.communicate(timeout=600)
            exit_s = time.perf_counter() - t1
            line = next((ln for ln in err.splitlines() if ln.startswith("interrupted")), err.strip()[-160:])
            summary = Path(d) / "out" / "summary.json"
            saved = json.loads(summary.read_text()) if summary.exists() else None
        row = {
            "scene": name,
            "solve_s": length,
            "signal_at_s": at,
            "exit_s": exit_s,
            "exit_code": p.returncode,
            "saved": None if saved is None else f"{saved['representation']} {saved['steps']}, {saved['status']}",
            "line": line,
        }
        rows.append(row)
        print(row, flush=True)
    return rows


def interrupt_table(rows: list[dict]) -> str:
    out = ["| scene | solve s | Ctrl-C at s | to exit s | exit | saved |", "|---|---|---|---|---|---|"]
    for r in rows:
        out.append(
            f"| {r['scene']} | {r['solve_s']:.1f} | {r['signal_at_s']:.2f} | {r['exit_s']:.3f} | {r['exit_code']} | "
            f"{r['saved'] or 'nothing'} |"
        )
    worst = max(rows, key=lambda r: r["exit_s"])
    out.append(f"\nworst: {worst['exit_s']:.3f} s ({worst['scene']})")
    return "\n".join(out)


def _newton_rows() -> list[dict]:
    rows = []
    for case in NEWTON_CASES:
        rows.append(newton_step(*case))
        print(rows[-1], flush=True)
    return rows


def _viewer_only() -> None:
    """The viewer figures alone: luxo-jump solved again, P1 at 100 000 steps for the downsampling."""
    scene("luxo-jump", save=True)
    cmd = ["solve", "particle", "--steps", "100000", "-q", "-o", "/tmp/st-bench-100000"]
    subprocess.run([sys.executable, "-m", "spacetime.cli.main", *cmd], check=True)
    print(_viewer_table(viewer_open(_viewer_files())))


def _p1_rows(sizes) -> list[dict]:
    """P1 for every solver and representation up to the sizes each is measured at."""
    import scipy.sparse.linalg  # noqa: F401 (the direct solver's; its import is not a solve's time)

    rows = []
    for solver in ("ipopt", "direct", "sqp", "fatrop", "stage-ip"):
        for rep in ("fd", "bspline"):
            for n in sizes:
                if n <= SOLVER_MAX_N[solver]:
                    rows.append(p1(n, rep, solver))
                    print(_row(rows[-1]), flush=True)
    return rows


def _scene_rows() -> list[dict]:
    """Every built-in scene as a user runs it, arm3-reach on other solvers, luxo-jump's growth
    with N, and the compiled and warm-started solves."""
    from spacetime.io.scene import examples

    scenes = [scene("arm3-reach", 100, representation="bspline"), scene("arm3-reach", 100, solver="fatrop")]
    scenes += [scene("arm3-reach", 100, solver="stage-ip"), scene("luxo-jump", 100, solver="stage-ip")]
    for r in scenes:
        print(_row(r), flush=True)
    for name, _ in examples():
        if not name.startswith("particle"):
            scenes.append(scene(name, save=True))
            print(_row(scenes[-1]), flush=True)
    for n in (200, 400, 1000):  # P3's growth with N (contact tasks from 200 steps start coarse)
        scenes.append(scene("luxo-jump", n))
        print(_row(scenes[-1]), flush=True)
    return scenes + compiled_and_warm()


def _cli_rows(sizes) -> dict:
    """`spacetime solve` end to end: P1 with the default (auto) and with IPOPT named, and three scenes."""
    cli = {}
    for n in sizes:  # the default, auto (the 100 000-step one also gives the viewer's downsampling figure)
        cli[f"particle --steps {n}"] = cli_wall(
            ["solve", "particle", "--steps", str(n), "-o", f"/tmp/st-bench-{n}", "--quiet"]
        )
    for n in sizes:
        cli[f"particle --steps {n} --solver ipopt"] = cli_wall(
            ["solve", "particle", "--steps", str(n), "--solver", "ipopt", "-o", f"/tmp/st-bench-ipopt-{n}", "--quiet"]
        )
    for name in ("luxo-jump", "biped5-walk", "biped5-walk-ankle"):
        cli[name] = cli_wall(["solve", name, "-o", f"/tmp/st-bench-{name}", "--quiet"])
    for k, v in cli.items():
        print(f"spacetime solve {k}: {v:.2f} s end to end", flush=True)
    return cli


def _import_rows() -> dict:
    imp = {
        "import spacetime": import_time("import spacetime"),
        "import spacetime.cli.main": import_time("import spacetime.cli.main"),
        "python -c pass": import_time("pass"),
    }
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "spacetime.cli.main", "--help"], check=True, capture_output=True)
    imp["spacetime --help"] = time.perf_counter() - t0
    return imp


def growth_exponents(result: dict) -> list[tuple[str, str, float]]:
    """Least-squares slope of log(seconds per iteration) against log N for each N-series (P1 per
    representation and solver, luxo-jump), over the rows that solved."""
    import numpy as np

    series: dict[str, list[tuple[int, float]]] = {}
    for r in result.get("p1", []):
        series.setdefault(f"P1 {r['representation']} {r['solver']}", []).append((r["N"], r["s_per_iter"]))
    for r in result.get("scenes", []):
        if r["problem"] == "luxo-jump" and r["solver"] == "ipopt" and r["representation"] == "fd":
            series.setdefault("luxo-jump fd ipopt", []).append((r["N"], r["s_per_iter"]))
    out = []
    for name, pts in series.items():
        pts = sorted({n: t for n, t in pts if t > 0}.items())
        if len(pts) >= 3:
            n, t = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
            out.append((name, f"{pts[0][0]} … {pts[-1][0]}", float(np.polyfit(n, t, 1)[0])))
    return out


def _viewer_files() -> dict:
    files = {n: SAVED / n / "viewer.html" for n in ("luxo-jump", "biped5-walk", "humanoid-jump")}
    files["particle --steps 100000"] = Path("/tmp/st-bench-100000/viewer.html")
    return files


def _viewer_table(rows: list[dict]) -> str:
    out = ["| viewer.html of | MB | opens in (ms, headless Chromium) |", "|---|---|---|"]
    for r in rows:
        ms = "–" if r["open_ms"] is None else f"{r['open_ms']:.0f}"
        out.append(f"| {r['motion']} | {r['bytes'] / 1e6:.2f} | {ms} |")
    return "\n".join(out)


def _row(r: dict) -> str:
    return (
        f"| {r['problem']} | {r['representation']} | {r['solver']} | {r['N']} | {r['status']} | {r['iterations']} | "
        f"{r['build_s']:.3f} | {r['solve_s']:.3f} | {r['s_per_iter']:.4f} | {r.get('wall_s', 0):.2f} | "
        f"{r.get('objective', 0):.5g} | {_share(r.get('function_share'))} |"
    )


def _share(x) -> str:
    return "–" if x is None else f"{100 * x:.0f} %"


def table(result: dict, old: dict | None = None) -> str:
    out = [
        "| problem | representation | solver | N | status | iterations | build s | solve s | s/iteration | wall s | objective "
        "| functions' share of solve |" + (" solve s before |" if old else ""),
        "|---|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" if old else ""),
    ]
    prev = {(r["representation"], r["solver"], r["N"]): r for r in (old or {}).get("p1", [])}
    for r in result["p1"]:
        line = _row(r)
        if old:
            p = prev.get((r["representation"], r["solver"], r["N"]))
            line += f" {p['solve_s']:.3f} |" if p else " – |"
        out.append(line)
    prev_s = {(r["problem"], r["solver"], r["representation"], r["N"]): r for r in (old or {}).get("scenes", [])}
    for r in result.get("scenes", []):
        p = prev_s.get((r["problem"], r["solver"], r["representation"], r["N"]))
        out.append(_row(r) + ((f" {p['solve_s']:.3f} |" if p else " – |") if old else ""))
    out.append("")
    out.append("| character | nq | nv | inverse dynamics µs/state | its Jacobian µs/state | SX nodes |")
    out.append("|---|---|---|---|---|---|")
    for d in result.get("dynamics", []):
        out.append(
            f"| {d['character']} | {d['nq']} | {d['nv']} | {d['id_us']:.2f} | {d['jac_us']:.2f} | {d['id_nodes']} |"
        )
    out.append("")
    out.append("| command | seconds |")
    out.append("|---|---|")
    for n, s in result["cli_end_to_end_s"].items():
        out.append(f"| spacetime solve {n} (end to end) | {s:.2f} |")
    for k, v in result["import_s"].items():
        out.append(f"| {k} | {v:.3f} |")
    growth = growth_exponents(result)
    if growth:
        out += ["", "| series | N | seconds per iteration ∝ N^k: k |", "|---|---|---|"]
        out += [f"| {name} | {ns} | {k:.2f} |" for name, ns, k in growth]
    if result.get("viewer"):
        out += ["", _viewer_table(result["viewer"])]
    return "\n".join(out)


EDIT_DRAGS = 20  # drags of luxo-jump's landing in each of the two sequences


def edit_rows() -> list[dict]:
    """The editor as a user meets it. luxo-jump: `spacetime edit`'s server and page (headless
    Chromium), two sequences of EDIT_DRAGS drags of the toe at the landing keyframe — 5 cm forward
    and back, then 5 cm forward and 4 cm back —, each timed from its release to the new motion
    drawn (the page's own clock). humanoid-jump: a
    session, the right wrist dragged at 0.6 s (in flight) 5 cm up, 10 cm up and back, each timed
    from the edit to its motion (re-solved in the flight's window)."""
    import shutil
    import statistics

    import numpy as np

    from spacetime.edit import Session
    from spacetime.edit.edits import point_names
    from spacetime.edit.points import point_positions
    from spacetime.edit.server import EditServer
    from spacetime.viz.viewer import HEADLESS_CHROMIUM_ARGS

    rows = []
    chromium = shutil.which("chromium")
    if chromium is None:
        raise SystemExit("the editor's bench drives Debian's chromium: install it (make browser)")
    from playwright.sync_api import sync_playwright

    t0 = time.perf_counter()
    s = Session("luxo-jump")
    server = EditServer(s).start()
    try:
        first = s.wait(timeout=600)
        first_s = time.perf_counter() - t0
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, args=list(HEADLESS_CHROMIUM_ARGS), headless=True)
            page = browser.new_page(viewport={"width": 1000, "height": 800})
            page.goto(server.url)
            end = time.monotonic() + 120
            while not page.evaluate("!!(window.spacetime && window.spacetime.ready)"):
                if time.monotonic() > end:
                    raise SystemExit("the editor's page did not show its first motion in 2 minutes")
                time.sleep(0.05)
            page.click("#play")
            page.evaluate("window.spacetime.frame(window.spacetime.frames - 1)")
            toe = np.array(page.evaluate("window.spacetime.editor.handlePosition('toe')"))
            # two sequences of EDIT_DRAGS drags each: 5 cm forward and back to where it was (every
            # other drag returns to a motion solved before), then 5 cm forward and 4 cm back (no
            # drag returns to one)
            cases = [
                ("landing dragged 5 cm and back", [0.05 if i % 2 == 0 else 0.0 for i in range(EDIT_DRAGS)]),
                (
                    "landing dragged 5 cm on, 4 cm back (never to a place solved before)",
                    [0.05 + 0.01 * (i // 2) if i % 2 == 0 else 0.01 * ((i + 1) // 2) for i in range(EDIT_DRAGS)],
                ),
            ]
            done = 0
            for label, offsets in cases:
                drags = []
                for dx in offsets:
                    target = toe + [dx, 0, 0]
                    page.evaluate(f"window.spacetime.editor.drag('toe', {json.dumps([float(v) for v in target])})")
                    end = time.monotonic() + 120
                    while page.evaluate("window.spacetime.editor.latencies.length") < done + 1:
                        errors = page.evaluate("window.spacetime.editor.errors")
                        if errors:
                            raise SystemExit(f"drag {done + 1} was refused: {errors[-1]}")
                        if time.monotonic() > end:
                            raise SystemExit(f"drag {done + 1} got no motion in 2 minutes")
                        time.sleep(0.005)
                    m = page.evaluate(
                        "(() => { const m = window.spacetime.editor.motion; return {status: m.status, "
                        "iterations: m.iterations, seconds: m.seconds, how: m.how, solver: m.solver}; })()"
                    )
                    m["latency_ms"] = page.evaluate(f"window.spacetime.editor.latencies[{done}]")
                    done += 1
                    drags.append(m)
                    print(m, flush=True)
                lat = sorted(d["latency_ms"] for d in drags)
                rows.append(
                    {
                        "case": f"luxo-jump: {label} ({len(drags)} drags, page in Chromium)",
                        "first_solve_s": first_s,
                        "first_status": first.get("status"),
                        "p50_ms": statistics.median(lat),
                        "p95_ms": lat[min(len(lat) - 1, int(round(0.95 * (len(lat) - 1))))],
                        "max_ms": lat[-1],
                        "solver_s_median": statistics.median(d["seconds"] for d in drags),
                        "iterations_median": statistics.median(d["iterations"] for d in drags),
                        "solved": sum(d["status"] == "solved" for d in drags),
                        "drags": len(drags),
                        "how": sorted({d["how"] for d in drags}),
                        "solvers": _solvers_of(drags),
                    }
                )
            browser.close()
    finally:
        server.stop()
        s.close()

    t0 = time.perf_counter()
    with Session("humanoid-jump") as h:
        first = h.wait(timeout=1800)
        first_s = time.perf_counter() - t0
        ch = h.task.character
        t = np.array(first["t"])
        k = int(np.argmin(np.abs(t - 0.6)))
        i = point_names(ch).index("wrist_right")
        p = point_positions(ch, np.array(first["q"])[k])[0, i]
        drags = []
        for dz in (0.05, 0.10, 0.0):
            t1 = time.perf_counter()
            h.edit({"op": "point", "time": float(t[k]), "point": "wrist_right", "position": list(p + [0, 0, dz])})
            m = h.wait(timeout=600)
            got = point_positions(ch, np.array(m["q"])[k])[0, i]
            drags.append(
                {
                    "seconds": time.perf_counter() - t1,
                    "status": m["status"],
                    "iterations": m["iterations"],
                    "window": m["window"],
                    "how": m["how"],
                    "solver": m.get("solver"),
                    "error_m": float(np.abs(got - (p + [0, 0, dz])).max()),
                }
            )
            print(drags[-1], flush=True)
        rows.append(
            {
                "case": "humanoid-jump: right wrist dragged in flight (0.6 s), 5 cm, 10 cm, back",
                "first_solve_s": first_s,
                "first_status": first.get("status"),
                "p50_ms": 1000 * statistics.median(d["seconds"] for d in drags),
                "p95_ms": 1000 * max(d["seconds"] for d in drags),
                "max_ms": 1000 * max(d["seconds"] for d in drags),
                "solver_s_median": statistics.median(d["seconds"] for d in drags),
                "iterations_median": statistics.median(d["iterations"] for d in drags),
                "solved": sum(d["status"] == "solved" for d in drags),
                "drags": len(drags),
                "how": sorted({d["how"] for d in drags}),
                "window": drags[0]["window"],
                "max_error_m": max(d["error_m"] for d in drags),
                "solvers": _solvers_of(drags),
            }
        )
    return rows


def _solvers_of(drags: list[dict]) -> dict:
    """How many drags each solver answered, by name."""
    from collections import Counter

    return dict(sorted(Counter(str(d.get("solver")) for d in drags).items()))


def edit_table(rows: list[dict]) -> str:
    out = [
        "| case | first solve s (status) | release → drawn p50 / p95 / max ms | solve s (median) | "
        "iterations (median) | solved | re-solve |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        how = ", ".join(r["how"]) + (f" [{r['window'][0]:.2f}, {r['window'][1]:.2f}] s" if r.get("window") else "")
        if r.get("solvers"):
            how += " (" + ", ".join(f"{k} {v}" for k, v in r["solvers"].items()) + ")"
        out.append(
            f"| {r['case']} | {r['first_solve_s']:.1f} ({r['first_status']}) | {r['p50_ms']:.0f} / "
            f"{r['p95_ms']:.0f} / {r['max_ms']:.0f} | {r['solver_s_median']:.2f} | {r['iterations_median']:.0f} | "
            f"{r['solved']} of {r['drags']} | {how} |"
        )
    return "\n".join(out)


if __name__ == "__main__":
    main()
