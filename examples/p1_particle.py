"""P1 from Python: the jet particle flies from rest to rest with the least fuel, then through a waypoint (P1b)."""

import sys
from pathlib import Path

import spacetime as st


def main(out: Path = Path("out/examples")) -> None:
    p = st.characters.particle(mass=1.0)
    task = st.Task(p, duration=1.0, steps=100)
    task.at(0.0).pose([0, 0], velocity=0)
    task.at(1.0).pose([1, 0], velocity=0)
    task.minimize(st.effort(), name="fuel")

    for rep in ("fd", "bspline"):
        m = task.solve(representation=rep)
        print(f"P1 {rep:8s} {m.status}: fuel {m.objective:.6f} (exact 108.2361)")

    task.at(0.5).position(x=0.5, z=0.5)  # P1b
    m = task.solve()
    print(f"P1b        {m.status}: fuel {m.objective:.6f}, at t = 0.5 the particle is at {m.q[50].round(6)}")
    m.save(out / "p1b")
    print(task.check_derivatives())
    fig = task.jacobian_sparsity().plot()
    fig.savefig(out / "p1b_jacobian.png", dpi=120)
    print(f"wrote {out}/p1b and {out}/p1b_jacobian.png")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/examples"))
