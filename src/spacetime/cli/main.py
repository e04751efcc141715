"""``spacetime``: solve scenes, list the built-in ones.

Exit codes (DESIGN.md): 0 solved, 1 the solve failed (reason on stderr, partial results still
written), 2 bad input. Heavy modules load inside the commands, so ``--help`` stays fast.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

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
        Optional[str], typer.Option("--solver", help="ipopt | sqp | fatrop [default: the scene's, else ipopt]")
    ] = None,
    representation: Annotated[
        Optional[str], typer.Option("--representation", help="fd | fd-one-sided | bspline")
    ] = None,
    max_iterations: Annotated[Optional[int], typer.Option("--max-iterations", help="iteration limit")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress display")] = False,
) -> None:
    """Solve a scene and write summary.json, motion.npz, model.xml and task.toml into OUT."""
    from spacetime.errors import SpacetimeError
    from spacetime.io.scene import load_scene
    from spacetime.solve import SOLVERS
    from spacetime.transcription import REPRESENTATIONS

    if solver is not None and solver not in SOLVERS:
        _fail_input(f"--solver: unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    if representation is not None and representation not in REPRESENTATIONS:
        _fail_input(
            f"--representation: unknown representation {representation!r}; choose one of {', '.join(REPRESENTATIONS)}"
        )
    try:
        task = load_scene(scene)
        if steps is not None:
            if steps < 2:
                _fail_input(f"--steps: must be at least 2, got {steps}")
            task = task.with_steps(steps)
        opts = dict(task.solver_defaults)
        if solver:
            opts["solver"] = solver
        if representation:
            opts["representation"] = representation
        if max_iterations:
            opts["max_iterations"] = max_iterations
        task.solver_defaults = {**task.solver_defaults, **opts}
        out = out or Path("out") / task.name
        if not quiet:
            print(
                f"solving {task.name}: {task.character.name}, N = {task.steps}, T = {task.duration} s, "
                f"{opts.get('solver', 'ipopt')} on {opts.get('representation', 'fd')}",
                file=sys.stderr,
            )
        motion = task.solve(progress=not quiet)
    except SpacetimeError as e:
        _fail_input(str(e))
    motion.save(out)
    s = motion.summary
    line = (
        f"{s['status']}: objective {s['objective']:.8g} in {s['iterations']} iterations "
        f"(build {s['build_seconds']:.2f} s, solve {s['solve_seconds']:.2f} s); wrote {out}/"
    )
    if motion.solved:
        if not quiet:
            print(line, file=sys.stderr)
        raise typer.Exit(0)
    print(line, file=sys.stderr)
    print(f"error: {s.get('reason', s['status'])}", file=sys.stderr)
    raise typer.Exit(1)


@app.command()
def examples() -> None:
    """List the built-in scenes: name, then a short description."""
    from spacetime.io.scene import examples as list_examples

    for name, description in list_examples():
        print(f"{name}\t{description}")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
