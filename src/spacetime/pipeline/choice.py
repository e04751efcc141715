"""``solver="auto"``: the solver measured fastest end to end on tasks of the problem's kind, read
off the registry (each solver's ``auto_choice`` holds its own measurements)."""

from __future__ import annotations

from spacetime.solvers import SOLVERS


def solver_choices() -> tuple[str, ...]:
    """What ``solver=`` accepts: every registered solver, and "auto"."""
    return (*SOLVERS.names(), "auto")


def choose_solver(nlp, steps: int) -> tuple[str, str]:
    """(name, why) of the solver ``auto`` runs on this NLP of ``steps`` steps: the first solver in
    the registry that picks itself; the reasons of those that could take it but were measured
    slower follow."""
    declined = []
    for name, s in SOLVERS.items():
        if s.accepts(nlp) is not None:
            continue
        said = s.auto_choice(nlp, steps)
        if said is None:
            continue
        pick, why = said
        if pick:
            return name, "; ".join([why] + [f"not {n}: {w}" for n, w in declined])
        declined.append((name, why))
    return "ipopt", "no solver picked itself; IPOPT takes any NLP"
