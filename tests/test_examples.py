"""Every example script runs and does what its first line says."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_p1_particle_script(tmp_path):
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "p1_particle.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env={"MPLBACKEND": "Agg", "PATH": ""},
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("solved") == 3
    assert "108.236" in r.stdout and "ok" in r.stdout
    assert (tmp_path / "p1b" / "motion.npz").exists()
    assert (tmp_path / "p1b_jacobian.png").stat().st_size > 1000
    assert (ROOT / "examples" / "p1_particle.py").read_text().startswith('"""P1 from Python')
