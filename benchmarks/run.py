"""`make bench`: the benchmark suite of spacetime.cli.bench (also `spacetime bench`), run from the
repository so that results land in benchmarks/results/."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from spacetime.cli.bench import main  # noqa: E402

if __name__ == "__main__":
    main(sys.argv[1:])
