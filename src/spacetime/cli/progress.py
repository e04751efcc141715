"""The solver's progress while solving: a live ``rich`` table on a terminal, a plain line per
iteration otherwise (stderr piped to a file or to another program)."""

from __future__ import annotations

import sys
import time

from spacetime.solvers.progress import stderr_printer

ROWS = 12  # iterations kept on screen


class LiveProgress:
    """A printer for ``task.solve(progress=...)``: iteration, objective, primal and dual
    infeasibility and elapsed time of the last iterations, updated in place. A new solver run
    (iteration 0 again: a continuation stage) starts a new block. Use as a context manager."""

    def __init__(self, title: str, console=None):
        from rich.console import Console

        self.console = console or Console(stderr=True)
        self.title = title
        self.rows: list[dict] = []
        self.run = 0
        self.t0 = time.perf_counter()
        self.live = None

    def __enter__(self):
        from rich.live import Live

        self.live = Live(self._table(), console=self.console, refresh_per_second=8, transient=False)
        self.live.__enter__()
        return self

    def __exit__(self, *exc):
        if self.live is not None:
            self.live.update(self._table())
            self.live.__exit__(*exc)
        return False

    def __call__(self, row: dict) -> None:
        if row["iteration"] == 0 and self.rows:
            self.run += 1
        self.rows.append({**row, "run": self.run})
        if self.live is not None:
            self.live.update(self._table())

    def _table(self):
        from rich.table import Table

        total = time.perf_counter() - self.t0
        its = len(self.rows)
        stage = f", solver run {self.run + 1}" if self.run else ""
        t = Table(
            title=f"{self.title} — {its} iterations{stage}, {total:.1f} s",
            title_justify="left",
            expand=False,
            box=None,
        )
        for name in ("run", "iter", "objective", "inf_pr", "inf_du", "time s"):
            t.add_column(name, justify="right")
        for r in self.rows[-ROWS:]:
            du = r.get("inf_du")
            t.add_row(
                str(r["run"] + 1),
                str(r["iteration"]),
                f"{r['objective']:.7g}",
                f"{r['inf_pr']:.2e}",
                "" if du is None else f"{du:.2e}",
                f"{r['elapsed']:.2f}",
            )
        return t


def progress_printer(title: str, quiet: bool = False):
    """(context manager, printer) for the CLI: the live table when stderr is a terminal, else
    the plain per-iteration log; nothing when quiet."""
    from contextlib import nullcontext

    if quiet:
        return nullcontext(), None
    if sys.stderr.isatty():
        live = LiveProgress(title)
        return live, live
    return nullcontext(), stderr_printer
