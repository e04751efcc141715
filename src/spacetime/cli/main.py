"""``spacetime``: solve scenes, list the built-in ones.

Exit codes (docs/design.md): 0 solved, 1 the solve failed (reason on stderr, partial results still
written), 2 bad input. Heavy modules load inside the commands, so ``--help`` stays fast.
"""

from __future__ import annotations

import os
import shlex
import signal
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

# this process never renders with MuJoCo (it is the referee, and the viewer is our own page): its
# import then skips loading an OpenGL window library (50 ms of every command that touches MuJoCo)
os.environ.setdefault("MUJOCO_GL", "disable")

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Physically valid character motion by spacetime constraints (Witkin & Kass 1988).",
    pretty_exceptions_enable=False,
)


def _fail_input(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    raise typer.Exit(2)


@app.command()
def solve(
    scene: Annotated[str, typer.Argument(help="a scene file (.toml) or a built-in example name")],
    out: Annotated[
        Optional[Path], typer.Option("-o", "--out", help="output folder [default: out/<scene name>]")
    ] = None,
    steps: Annotated[Optional[int], typer.Option("--steps", help="number of time steps N")] = None,
    solver: Annotated[
        Optional[str],
        typer.Option(
            "--solver",
            help="auto (the one measured fastest for the task's kind), or a solver by name: `spacetime solvers` "
            "lists them [default: the scene's, else auto]",
        ),
    ] = None,
    representation: Annotated[
        Optional[str],
        typer.Option(
            "--representation",
            help="auto (finite differences, then Hermite–Simpson where the motion does not replay), or a "
            "representation by name (`spacetime solvers` lists them) [default: the scene's, else auto]",
        ),
    ] = None,
    max_iterations: Annotated[Optional[int], typer.Option("--max-iterations", help="iteration limit")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress display")] = False,
    viewer: Annotated[bool, typer.Option("--viewer/--no-viewer", help="also write viewer.html")] = True,
    compile: Annotated[
        bool, typer.Option("--compile", help="compile the stage derivatives to C (cached on disk for the next solve)")
    ] = False,
    refinements: Annotated[
        Optional[int],
        typer.Option(
            "--refinements",
            help="how many times a motion that does not replay is re-solved on twice the steps; 0: off, "
            "the first grid's verdict [default: the scene's, else 3]",
        ),
    ] = None,
    memory_check: Annotated[
        bool,
        typer.Option(
            "--memory-check/--no-memory-check",
            help="refuse a task whose solve would not fit in memory (estimated from its size)",
        ),
    ] = True,
    time_limit: Annotated[
        Optional[float],
        typer.Option(
            "--time-limit",
            help="seconds of wall time: stop there, status timeout, and save the best motion so far "
            "[default: the scene's, else none]",
        ),
    ] = None,
    replace: Annotated[
        bool,
        typer.Option(
            "--replace",
            help="let a result that is not solved replace a solved one in OUT (otherwise it goes to OUT.<status>)",
        ),
    ] = False,
    start_from: Annotated[
        Optional[Path],
        typer.Option(
            "--start-from",
            help="a folder written by `spacetime solve`: start from its motion (warm: a changed scene, "
            "a transformed clip) instead of the scene's keyframes",
        ),
    ] = None,
) -> None:
    """Solve a scene and write summary.json, motion.npz, model.xml, task.toml and viewer.html into OUT.

    OUT is replaced whole when the solve ends (never half-written, one writer at a time); a result
    that is not solved goes beside a solved one (OUT.<status>) unless --replace. Ctrl-C or SIGTERM
    stops the solver at its next iteration, saves its last iterate as "interrupted" and exits 130
    (143); a second one exits at once."""
    from spacetime.cli.progress import progress_printer
    from spacetime.core import interrupt
    from spacetime.core.errors import SpacetimeError
    from spacetime.io.scene import load_scene
    from spacetime.results.folder import Lock, writable

    try:
        task = load_scene(scene)
        if steps is not None:
            if steps < 2:
                _fail_input(f"--steps: must be at least 2, got {steps}")
            task = task.with_steps(steps)
        if refinements is not None and refinements < 0:
            _fail_input(f"--refinements: must be 0 (off) or more, got {refinements}")
        if max_iterations is not None and max_iterations < 1:
            _fail_input(f"--max-iterations: must be at least 1, got {max_iterations}")
        if time_limit is not None and not 0 < time_limit < float("inf"):  # (nan, inf and negatives)
            _fail_input(f"--time-limit: must be a number of seconds above 0, got {time_limit}")
        opts = _solve_options(task, solver, representation, max_iterations, compile, refinements)
        guess = _start(start_from, task) if start_from is not None else None
        if time_limit is not None:
            task.solver_defaults["time_limit"] = opts["time_limit"] = float(time_limit)
        out = out or Path("out") / task.name
        writable(out)  # before anything is built: a bad -o fails now, not after the solve
        lock = Lock(out).acquire()  # a second writer of OUT is refused while this one lives
        display, printer = progress_printer(task.name, quiet)

        def announce(name: str) -> None:  # the solver that runs ("ipopt (auto)"), once it is chosen
            if hasattr(display, "title"):
                display.title = f"{task.name} ({name})"
            if not quiet:
                print(
                    f"solving {task.name}: {task.character.name}, N = {task.steps}, T = {task.duration} s, "
                    f"{name} on {opts.get('representation', 'auto')}",
                    file=sys.stderr,
                )

    except SpacetimeError as e:
        _fail_input(str(e))
    try:
        with interrupt.stop_on_signals():
            try:
                with display:
                    motion = task.solve(
                        progress=printer if printer is not None else False,
                        announce=announce,
                        memory_check=memory_check,
                        **({} if guess is None else {"guess": guess}),
                    )
            except interrupt.Interrupted as e:
                print(
                    f"interrupted ({interrupt.name(e.signum)}) before the first iteration: nothing written",
                    file=sys.stderr,
                )
                raise typer.Exit(e.exit_code) from None
            except SpacetimeError as e:
                _fail_input(str(e))
            with interrupt.deferred():  # the result is written whole; a second signal exits at once
                written = motion.save(out, viewer=viewer, replace_solved=replace)
    finally:
        lock.release()
    _report(motion, written, viewer, quiet)
    if motion.status == "interrupted":
        raise typer.Exit(128 + int(getattr(signal.Signals, motion.summary.get("signal", "SIGINT"))))
    raise typer.Exit(0 if motion.solved else 1)


def _start(folder: Path, task):
    """The motion of a solve's folder, to start a task from (its character's coordinates)."""
    motion = _load(folder)
    if motion.q.shape[1] != task.character.nq:
        _fail_input(
            f"--start-from: {folder} holds a motion of {motion.q.shape[1]} coordinates; this scene's character "
            f"{task.character.name!r} has {task.character.nq}"
        )
    return motion


def _solve_options(task, solver, representation, max_iterations, compile, refinements=None) -> dict:
    """The task's solver defaults with the command's options on top; written back into the task
    (so task.toml says what ran). The command's default solver is "auto": the one measured fastest
    for the task's kind (the same motion); the Python API's stays IPOPT."""
    opts = dict(task.solver_defaults) | _given_options(solver, representation, max_iterations, refinements)
    if compile:
        opts["compile"] = True
    opts.setdefault("solver", "auto")
    task.solver_defaults = {**task.solver_defaults, **opts}
    return opts


def _given_options(solver, representation, max_iterations, refinements) -> dict:
    """The solve options a command was given, the names checked against the registries."""
    from spacetime.pipeline import solver_choices
    from spacetime.transcription import REPRESENTATIONS

    if solver is not None and solver not in solver_choices():
        _fail_input(f"--solver: unknown solver {solver!r}; choose one of {', '.join(solver_choices())}")
    if representation is not None and representation not in [*REPRESENTATIONS, "auto"]:
        _fail_input(
            f"--representation: unknown representation {representation!r}; choose one of "
            f"{', '.join([*REPRESENTATIONS, 'auto'])}"
        )
    given = {"solver": solver, "representation": representation, "max_iterations": max_iterations}
    out = {k: v for k, v in given.items() if v}
    return out | ({} if refinements is None else {"refinements": refinements})


def _report(motion, out: Path, viewer: bool, quiet: bool) -> None:
    """The solve's last lines on stderr: what it reached and where it wrote; why, if it failed."""
    s = motion.summary
    if s["status"] == "interrupted":
        try:
            print(f"{s['reason']}; saved in {out}/", file=sys.stderr)
        except BrokenPipeError:
            pass
        return
    line = (
        f"{s['status']}: objective {_number(s['objective'])} in {s['iterations']} iterations "
        f"(build {s['build_seconds']:.2f} s, solve {s['solve_seconds']:.2f} s); wrote {out}/"
    )
    if (out / "viewer.html").exists() and viewer:
        line += f"; watch it: open {shlex.quote(str(out / 'viewer.html'))} (or spacetime view {shlex.quote(str(out))})"
    try:  # (the results are written: a closed stderr pipe changes nothing but these lines)
        if not motion.solved or not quiet:
            print(line, file=sys.stderr)
        for g in s.get("refinements", []):
            print(
                f"  {g['representation']}, {g['steps']} steps: {g['status']}, worst replayed interval "
                f"{100 * g['max_relative_defect']:.3g} % off ({g['dof']}, t = {g['time']:.4g} s), {g['seconds']:.2f} s",
                file=sys.stderr,
            )
        if not motion.solved:
            print(f"error: {s.get('reason', s['status'])}", file=sys.stderr)
    except BrokenPipeError:
        pass


def _number(x) -> str:
    return "NaN" if x is None or x != x else f"{x:.8g}"


@app.command()
def check(
    out: Annotated[Path, typer.Argument(help="a folder written by `spacetime solve`")],
    tolerance: Annotated[float, typer.Option("--tolerance", help="largest residual accepted (N, N·m, m, rad)")] = 1e-6,
) -> None:
    """Recompute OUT's dynamics with MuJoCo and its task's constraints, and replay each interval in
    MuJoCo; exit 0 only when both are within tolerance."""
    from spacetime.core.errors import SpacetimeError
    from spacetime.io.scene import load_scene
    from spacetime.pipeline.verify import check_motion
    from spacetime.results import Motion
    from spacetime.results.replay import impact_holds

    for name in ("motion.npz", "model.xml", "summary.json", "task.toml"):
        if not (out / name).exists():
            _fail_input(f"{out}: no {name}; give a folder written by `spacetime solve`")
    try:
        motion = Motion.load(out)
        task = load_scene(out / "task.toml")
        c = check_motion(task, motion, tolerance)
    except SpacetimeError as e:
        _fail_input(str(e))
    rows, physics, r = c["rows"], c["physics"], c["replay"]
    for name, v, where in rows:
        mark = "ok " if v <= tolerance else "BAD"
        print(f"{mark} {name:32s} {v:10.3e}  {where}")
    print(
        f"{'passed' if c['residuals_ok'] else 'FAILED'}: largest residual {max(v for _, v, _ in rows):.3e} "
        f"(tolerance {tolerance:g}); {physics['samples_checked']} samples checked against MuJoCo"
    )
    print(("ok  " if c["replays"] else "BAD ") + _replay_line(r, motion))
    for i in r.get("impacts", []):
        print(
            ("ok  " if impact_holds(i, r["tolerance"]) else "BAD ")
            + f"impact at {i['time']:.4g} s (MuJoCo's mass matrix): M Δq̇ − Σ JᵀΛ = {i['residual']:.3e} "
            f"({100 * i['relative_residual']:.3g} % of M Δq̇); struck points {i['speed_before']:.3g} m/s before, "
            f"{i['speed_after']:.3g} m/s after"
        )
    raise typer.Exit(0 if c["passed"] else 1)


def _replay_line(r: dict, motion) -> str:
    """The replay's worst interval, in one line."""
    if r["interval"] is None:
        return f"replay: {r['intervals']} intervals, none off (MuJoCo, each from its own start)"
    k = r["interval"]
    t0, t1 = float(motion.t[k]), float(motion.t[k + 1])
    return (
        f"replay: worst interval [{t0:.4g}, {t1:.4g}] s: {r['dof']} lands {r['max_defect']:.3e} off "
        f"({100 * r['max_relative_defect']:.3g} % of the interval's own displacement; tolerance "
        f"{100 * r['tolerance']:g} %), {r['intervals']} intervals replayed by MuJoCo from their own starts"
    )


def _load(out: Path):
    from spacetime.core.errors import SpacetimeError
    from spacetime.results import Motion

    try:
        return Motion.load(out)
    except SpacetimeError as e:
        _fail_input(str(e))


@app.command()
def view(
    out: Annotated[Path, typer.Argument(help="a folder written by `spacetime solve`")],
    serve: Annotated[
        bool, typer.Option("--serve", help="serve the folder on 127.0.0.1 instead of opening the file")
    ] = False,
    port: Annotated[int, typer.Option("--port", help="port for --serve (0: any free one)")] = 0,
    no_browser: Annotated[bool, typer.Option("--no-browser", help="write viewer.html, open nothing")] = False,
) -> None:
    """Open OUT's viewer.html in the browser (written first if it is missing)."""
    from spacetime.core.errors import SpacetimeError
    from spacetime.viz.viewer import open_viewer
    from spacetime.viz.viewer import serve as serve_folder

    if not 0 <= port <= 65535:
        _fail_input(f"--port: must be 0 (any free one) to 65535, got {port}")
    motion = _load(out)
    try:
        file = out / "viewer.html"
        if not file.exists():
            open_viewer(motion, out, open_browser=False)
        if serve:
            serve_folder(out, port, open_browser=not no_browser)
            return
        if not no_browser:
            import webbrowser

            webbrowser.open(file.resolve().as_uri())
    except SpacetimeError as e:
        _fail_input(str(e))
    print(file)


@app.command()
def edit(
    scene: Annotated[str, typer.Argument(help="a scene file (.toml) or a built-in example name")],
    out: Annotated[
        Optional[Path], typer.Option("-o", "--out", help="the folder save writes [default: out/<scene name>]")
    ] = None,
    scene_out: Annotated[
        Optional[Path],
        typer.Option("--scene-out", help="the scene file save writes [default: SCENE itself, or <name>.toml here]"),
    ] = None,
    port: Annotated[int, typer.Option("--port", help="port on 127.0.0.1 (0: any free one)")] = 0,
    no_browser: Annotated[bool, typer.Option("--no-browser", help="print the URL, open nothing")] = False,
) -> None:
    """Edit a motion by hand in the browser: drag the character's points, move keyframes and
    contact phases on the timeline, change the duration and the terms; it re-solves as you edit.

    Serves 127.0.0.1 only, behind a random token in the URL it prints (and opens). Save writes
    the scene and the folder `spacetime solve` writes. Ctrl-C stops."""
    from spacetime.core import interrupt
    from spacetime.core.errors import SpacetimeError
    from spacetime.edit import Session
    from spacetime.edit.server import EditServer

    if not 0 <= port <= 65535:
        _fail_input(f"--port: must be 0 (any free one) to 65535, got {port}")
    try:
        session = Session(scene)
    except SpacetimeError as e:
        _fail_input(str(e))
    server = None
    try:
        session.default_out, session.default_scene_path = out, scene_out
        server = EditServer(session, port=port).start()
        print(f"editing {session.name} at {server.url} (Ctrl-C stops)", flush=True)
        if not no_browser:
            import webbrowser

            webbrowser.open(server.url)
        server.serve_forever()
    except SpacetimeError as e:
        _fail_input(str(e))
    except (KeyboardInterrupt, interrupt.Interrupted):
        print("stopped", file=sys.stderr)
    finally:
        if server is not None:
            server.stop()
        session.close()


@app.command()
def plot(
    out: Annotated[Path, typer.Argument(help="a folder written by `spacetime solve`")],
    kind: Annotated[
        str, typer.Option("--kind", "-k", help="all | trajectories | torques | forces | convergence | sparsity")
    ] = "all",
    to: Annotated[Optional[Path], typer.Option("-o", "--out", help="folder for the PNGs [default: OUT/plots]")] = None,
) -> None:
    """Write PNG figures of OUT: trajectories, torques, contact forces, convergence, Jacobian sparsity."""
    from spacetime.core.errors import SpacetimeError
    from spacetime.viz.plots import KINDS

    if kind != "all" and kind not in KINDS:
        _fail_input(f"--kind: unknown plot {kind!r}; choose one of all, {', '.join(KINDS)}")
    motion = _load(out)
    folder = to or out / "plots"
    try:
        motion.plot(kind, folder)
    except SpacetimeError as e:
        _fail_input(str(e))
    for k in KINDS if kind == "all" else (kind,):
        print(folder / f"{k}.png")


@app.command()
def export(
    out: Annotated[Path, typer.Argument(help="a folder written by `spacetime solve`")],
    format: Annotated[Optional[str], typer.Option("--format", "-f", help="glb | bvh | csv [default: from -o]")] = None,
    to: Annotated[
        Optional[Path], typer.Option("-o", "--out", help="file to write [default: OUT/motion.<format>]")
    ] = None,
    fps: Annotated[Optional[float], typer.Option("--fps", help="resample to this many frames per second")] = None,
) -> None:
    """Export OUT's motion as glTF binary (Blender, game engines), BVH (mocap tools) or CSV."""
    from spacetime.core.errors import SpacetimeError
    from spacetime.io.export import FORMATS

    if format is None and to is None:
        _fail_input("give --format glb|bvh|csv or -o FILE with one of those suffixes")
    if format is not None and format.lower() not in FORMATS + ("gltf",):
        _fail_input(f"--format: unknown format {format!r}; choose one of {', '.join(FORMATS)}")
    motion = _load(out)
    path = to or out / f"motion.{format.lower()}"
    try:
        written = motion.export(path, format=format, fps=fps)
    except SpacetimeError as e:
        _fail_input(str(e))
    print(written)


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def bench(ctx: typer.Context) -> None:
    """Run the benchmark suite (every reference problem and built-in scene; options: --quick,
    --compare OLD.json, --out FILE, --viewer-only; see `spacetime bench --help-bench`)."""
    from spacetime.cli.bench import main as bench_main

    args = ["--help" if a == "--help-bench" else a for a in ctx.args]
    bench_main(args)


@app.command()
def sweep(
    scene: Annotated[str, typer.Argument(help="a scene file (.toml) or a built-in example name")],
    vary: Annotated[
        Optional[list[str]],
        typer.Option(
            "--vary",
            help="KEY=START:STOP:COUNT or KEY=V1,V2,…: a scene value by its TOML path (time.duration, "
            "character.head_mass, objective[0].weight, constraint[1].pose[0] or constraint[1].pose.x); repeat for more axes",
        ),
    ] = None,
    zip_axes: Annotated[
        bool, typer.Option("--zip/--grid", help="take the axes' values together (--zip) or every combination (--grid)")
    ] = False,
    out: Annotated[
        Optional[Path], typer.Option("-o", "--out", help="output folder [default: out/<scene name>-sweep]")
    ] = None,
    workers: Annotated[int, typer.Option("--workers", help="local processes solving points at once")] = 1,
    ray: Annotated[
        Optional[str],
        typer.Option("--ray", help="solve the points on the Ray cluster at ADDRESS (host:port, or auto)"),
    ] = None,
    roots: Annotated[
        Optional[int],
        typer.Option(
            "--roots",
            help="how many points start cold [default: one per two workers]; the others start from a solved neighbour",
        ),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="finish the sweep in OUT, keeping its finished points")
    ] = False,
    replace: Annotated[bool, typer.Option("--replace", help="start over when OUT holds a sweep")] = False,
    timeout: Annotated[
        Optional[float], typer.Option("--timeout", help="seconds a point may take; then it is recorded as timeout")
    ] = None,
    steps: Annotated[Optional[int], typer.Option("--steps", help="number of time steps N of every point")] = None,
    solver: Annotated[Optional[str], typer.Option("--solver", help="as for `spacetime solve`")] = None,
    representation: Annotated[Optional[str], typer.Option("--representation", help="as for `spacetime solve`")] = None,
    max_iterations: Annotated[Optional[int], typer.Option("--max-iterations", help="iteration limit per solve")] = None,
    refinements: Annotated[Optional[int], typer.Option("--refinements", help="as for `spacetime solve`")] = None,
    viewer: Annotated[bool, typer.Option("--viewer/--no-viewer", help="a viewer.html in every point's folder")] = True,
    check: Annotated[
        bool, typer.Option("--check/--no-check", help="run `spacetime check` on every point (MuJoCo, replay)")
    ] = True,
    continuation: Annotated[
        bool,
        typer.Option(
            "--continuation/--no-continuation", help="start points from solved neighbours (or every one cold)"
        ),
    ] = True,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no line per point")] = False,
) -> None:
    """Solve a scene over a grid of its parameters: every point's folder as `spacetime solve`
    writes it, OUT/sweep.csv (and sweep.parquet with pyarrow), and OUT/index.html (the motions
    side by side, the objective against the parameters).

    Points start from a solved neighbour (the first of each part cold). A point that fails or
    passes --timeout is recorded and the sweep goes on. Ctrl-C keeps the finished points; run
    again with --resume to solve the rest. Exit 0 when every point solved, 1 when some did not,
    2 for bad input, 130 (143) when interrupted."""
    from spacetime.core.errors import SpacetimeError
    from spacetime.sweeps import SweepError, from_scene, run

    if not vary:
        _fail_input("--vary: give at least one, e.g. --vary constraint[1].pose[0]=0.2:1.2:21")
    if workers < 1:
        _fail_input(f"--workers: must be at least 1, got {workers}")
    if roots is not None and roots < 1:
        _fail_input(f"--roots: must be at least 1, got {roots}")
    if timeout is not None and not timeout > 0:
        _fail_input(f"--timeout: must be a number of seconds above 0, got {timeout}")
    if steps is not None and steps < 2:
        _fail_input(f"--steps: must be at least 2, got {steps}")
    if resume and replace:
        _fail_input("--resume and --replace: give one (finish the sweep in OUT, or start it over)")
    if max_iterations is not None and max_iterations < 1:
        _fail_input(f"--max-iterations: must be at least 1, got {max_iterations}")
    if refinements is not None and refinements < 0:
        _fail_input(f"--refinements: must be 0 (off) or more, got {refinements}")
    options = _given_options(solver, representation, max_iterations, refinements)
    if ray is None and workers == 1:  # solved here, one point at a time on one core, as a worker would
        from spacetime.sweeps.point import one_thread

        one_thread()
    try:
        sw = from_scene(scene, vary, "zip" if zip_axes else "grid", steps)
        out = out or Path("out") / f"{sw.name}-sweep"
        if not quiet:
            where = f"the Ray cluster at {ray}" if ray else (f"{workers} processes" if workers > 1 else "this process")
            print(
                f"sweeping {sw.name}: {len(sw.points)} points ({', '.join(a.key for a in sw.axes)}) on {where}",
                file=sys.stderr,
            )
        report = None if quiet else (lambda line: print(line, file=sys.stderr, flush=True))
        result = run(
            sw,
            out,
            workers=workers,
            ray=ray,
            roots=roots,
            resume=resume,
            replace=replace,
            timeout=timeout,
            options=options,
            viewer=viewer,
            check=check,
            report=report,
            continuation=continuation,
        )
    except (SweepError, SpacetimeError) as e:
        _fail_input(str(e))
    rows = list(result.rows.values())
    counts: dict = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    told = ", ".join(f"{v} {k}" for k, v in sorted(counts.items(), key=lambda kv: (kv[0] != "solved", kv[0])))
    cold = sum(r.get("start") == "cold" for r in rows)
    files = ", ".join(result.files)
    line = f"{len(rows)} of {len(sw.points)} points: {told or 'none finished'}; {result.seconds:.1f} s, {cold} cold starts; wrote {result.out}/ ({files})"
    if result.interrupted:
        from spacetime.core import interrupt

        print(f"interrupted ({interrupt.name(result.interrupted)}): {line}; --resume solves the rest", file=sys.stderr)
        raise typer.Exit(128 + int(result.interrupted))
    print(line, file=sys.stderr)
    if rows and (result.out / "index.html").exists() and not quiet:
        print(f"gallery: open {shlex.quote(str(result.out / 'index.html'))}", file=sys.stderr)
    raise typer.Exit(0 if counts.get("solved", 0) == len(sw.points) else 1)


@app.command("import")
def import_(
    clip: Annotated[Path, typer.Argument(help="a motion capture clip (.bvh)")],
    character: Annotated[str, typer.Option("--character", help="the built-in character to fit it to")] = "humanoid",
    start: Annotated[Optional[float], typer.Option("--start", help="s from the clip's first frame")] = None,
    end: Annotated[Optional[float], typer.Option("--end", help="s from the clip's first frame")] = None,
    convention: Annotated[
        str, typer.Option("--convention", help="the skeleton's joint names: auto, mixamo or cmu")
    ] = "auto",
    map: Annotated[
        Optional[list[str]], typer.Option("--map", help="marker=ClipJoint (repeat it): a joint the convention misses")
    ] = None,
    unit: Annotated[Optional[float], typer.Option("--unit", help="m per file unit [default: from its height]")] = None,
    out: Annotated[Optional[Path], typer.Option("-o", "--out", help="scene file to write [default: CLIP.toml]")] = None,
    stride: Annotated[float, typer.Option("--stride", help="steps this many times as long, in the same time")] = 1.0,
    speed: Annotated[float, typer.Option("--speed", help="the clip played this many times as fast")] = 1.0,
) -> None:
    """Import a motion capture clip as a scene: fit it to the character, read its contacts, and
    track it (`spacetime solve SCENE` then gives the physically valid motion nearest to it)."""
    from spacetime.core.errors import SpacetimeError
    from spacetime.io.scene import write_scene
    from spacetime.mocap import import_clip

    user = {}
    for entry in map or []:
        if "=" not in entry:
            _fail_input(f"--map: give marker=ClipJoint, got {entry!r}")
        k, v = entry.split("=", 1)
        user[k.strip()] = v.strip()
    target = out or clip.with_suffix(".toml")
    try:
        scene, imp = import_clip(
            clip, character, start, end, convention, user, unit, name=target.stem, stride=stride, speed=speed
        )
        rel = os.path.relpath(Path(scene["clip"]["file"]).resolve(), target.resolve().parent)
        scene["clip"]["file"] = rel
        write_scene(scene, target)
    except SpacetimeError as e:
        _fail_input(str(e))
    info, fit = imp.reference.info, imp.fit
    raw = info["clip_root_force"]
    w = raw["body_weight"]
    print(
        f"{clip}: {info['frames']} frames ({fit.times[-1]:g} s; skeleton: {fit.convention}), scaled {fit.scale:.3g}; "
        f"fitted in {fit.seconds:.2f} s, markers {100 * fit.rms_error:.2g} cm RMS off the clip"
    )
    print(f"  {len(imp.phases)} contact phases read off the feet (edit them in the scene)")
    verdict = "no muscle makes it" if raw["force_peak"] > 0.01 * w else "the clip is close to physical"
    # what the least-squares fit leaves of an exact answer (1e-13 N) is no force
    peak, rms, torque = (v if v > 1e-9 * w else 0.0 for v in (raw["force_peak"], raw["force_rms"], raw["torque_peak"]))
    print(
        f"  the clip needs a root force of {peak:.3g} N at most ({100 * peak / w:.2g} % of "
        f"its weight), {rms:.3g} N RMS, and {torque:.3g} N·m: {verdict}"
    )
    print(f"wrote {target}; solve it: spacetime solve {shlex.quote(str(target))}")


@app.command()
def solvers() -> None:
    """List the solvers and the representations, one per line: name, then what it is."""
    from spacetime.solvers import SOLVERS
    from spacetime.transcription import REPRESENTATIONS

    print("solvers (--solver; auto picks one by the task's kind):")
    for name, s in SOLVERS.items():
        print(f"  {name}\t{s.summary}")
    print("representations (--representation):")
    for name, cls in REPRESENTATIONS.items():
        print(f"  {name}\t{cls.summary}")


@app.command()
def examples() -> None:
    """List the built-in scenes: name, then a short description."""
    from spacetime.io.scene import examples as list_examples

    for name, description in list_examples():
        print(f"{name}\t{description}")


def main() -> None:
    """The command, with Ctrl-C and SIGTERM answered in one line and exit 128 + the signal's
    number wherever they come (``solve`` itself saves what it has first)."""
    from spacetime.core import interrupt

    with interrupt.stop_on_signals():
        try:
            app()
        except interrupt.Interrupted as e:
            print(f"interrupted ({interrupt.name(e.signum)}): stopped", file=sys.stderr)
            sys.exit(e.exit_code)


if __name__ == "__main__":
    main()
