"""The benchmark script's quick mode runs, agrees with its peers and prints its table."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "run.py"


@pytest.mark.slow
def test_benchmarks_quick(tmp_path):
    pytest.importorskip("uncertainties")
    out = tmp_path / "bench.json"
    p = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--repeat", "1", "--json", str(out)],
                       capture_output=True, text=True, cwd=ROOT, timeout=180)
    assert p.returncode == 0, p.stdout + p.stderr
    for name in ("1 linear std vs uncertainties", "2 exact mean/std vs dblquad",
                 "3 monte_carlo vs numpy draws", "4 solve (python -m gyrocalc)",
                 "5 quiet sweep to CSV vs time budget", "6 exact worst case, one design point"):
        assert name in p.stdout
    assert "ratio" in p.stdout and "target" in p.stdout
    res = json.loads(out.read_text())
    assert res["quick"] is True and not res["failures"]
    timed = [r for r in res["results"] if r["ratio"] is not None]
    assert len(timed) >= 4
    assert all(r["gyro_s"] > 0 and r["peer_s"] > 0 for r in timed)
