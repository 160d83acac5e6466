"""The benchmark script's quick mode runs, agrees with its peers and prints its table."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "run.py"


def _load_script():
    spec = importlib.util.spec_from_file_location("gyrocalc_bench_run", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_benchmarks_quick(tmp_path):
    pytest.importorskip("uncertainties")
    out = tmp_path / "bench.json"
    p = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--repeat", "1", "--json", str(out)],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    for name in ("1 linear std vs uncertainties", "2 exact mean/std vs dblquad",
                 "3 monte_carlo vs numpy draws",
                 "4 solve, one quiet floor (python -m gyrocalc) vs import floor",
                 "4 solve, five quiet floors (python -m gyrocalc) vs import floor",
                 "5 quiet sweep to CSV vs numpy.savetxt", "6 exact worst case, one design point",
                 "7 solve, sine", "7 solve, crest", "8 exact moments vs time budget"):
        assert name in p.stdout
    # the suite row runs the whole default tier: only behind --suite
    assert "9 default test tier" not in p.stdout
    assert "ratio" in p.stdout and "target" in p.stdout
    res = json.loads(out.read_text())
    assert res["quick"] is True and not res["failures"]
    timed = [r for r in res["results"] if r["ratio"] is not None]
    assert len(timed) >= 10
    assert all(r["gyro_s"] > 0 and r["peer_s"] > 0 for r in timed)
    sweep = next(r for r in res["results"] if r["name"].startswith("5 "))
    assert "900 rows" in sweep["agreement"] and "12/12" in sweep["agreement"]


def test_refused_row_is_not_met():
    run = _load_script()
    row = run.Row("7 x", 0.5, 2.0, "<= 2 s", 1.0, status="refused")
    assert row.ratio == 0.25 and row.met is False
    assert "refused" in run.table([row]).splitlines()[-1]
    assert run.Row("7 y", 0.5, 2.0, "<= 2 s", 1.0).met is True


def test_csv_cells_against_solve_values(tmp_path):
    run = _load_script()
    csv = tmp_path / "x.csv"
    csv.write_text("a,adc_bits_with_dither\n1.5,\n2,12\n0.1,\n")
    header, n, got, n_filled = run._csv_rows(csv, [0, 2])
    assert header == ["a", "adc_bits_with_dither"] and n == 3 and n_filled == 1
    assert sorted(got) == [0, 2] and got[2]["a"] == "0.1"
    assert run._same("", None) and not run._same("12", None) and not run._same("", 12)
    assert run._same("0.000137279095582", 0.0001372790955818967)
    # the CSV's 12 digits of a solve value that differs in the 11th digit
    assert not run._same("0.000137279095582", 0.00013727909558460604)


def test_suite_row_is_opt_in():
    p = subprocess.run([sys.executable, str(SCRIPT), "--help"], capture_output=True, text=True,
                       cwd=ROOT, timeout=60)
    assert p.returncode == 0 and "--suite" in p.stdout
    run = _load_script()
    assert "suite" not in run.BENCHES and "suite" in run.EXTRA
