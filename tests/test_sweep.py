"""gyrocalc sweep: rows equal solve on the same points; shapes; validation; atomic output."""

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gyrocalc.budget import CASE_KEYS, solve
from gyrocalc.cli import main
from gyrocalc.errors import SpecError
from gyrocalc.spec import load_document, validate_spec
from gyrocalc.sweep import Sweep, _g_bytes, _G_WIDTH, format_chunk, load_sweep

ROOT = Path(__file__).resolve().parent.parent
SWEEP = ROOT / "configs" / "sweep-noise-floor.yaml"

SPEC = """\
target: {angle_error: 0.01 deg, level: 3 sigma}
amplitude: {min: 200 mV, max: 2 V}
noise_floor: -100 dB
correlation: 0.2
adc: {full_scale: 2.5 V}
front_end: {bandwidth: 100 Hz}
"""


def write(tmp_path, sweep_block, spec=SPEC, name="s.yaml"):
    p = tmp_path / name
    p.write_text(spec + "sweep:\n" + sweep_block)
    return p


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


GRID = """\
  amplitude.min: {from: 20 mV, to: 1 V, num: 3, scale: log}
  noise_floor: {from: -85 dB, to: -115 dB, step: 10 dB}
  correlation: [-0.5, 0, 0.6]
  adc.samples_per_estimate: [1, 4]
  front_end.gain: [1, 1.2]   # G A_max within the 2.5 V full scale
  adc.enob_loss: [0, 1.5]
"""


def _spec_at(path, row, sw: Sweep):
    data, where = load_document(path)
    data.pop("sweep")
    for a in sw.axes:
        node = data
        parts = a.key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        v = row[a.column]
        node[parts[-1]] = int(v) if a.kind == "count" else float(v)
    return validate_spec(data, where)


def _agrees(got, want):
    """A sweep cell against solve's value: one rule (the same coefficient table, the same
    searches), so equal to round-off whatever the sweep's size."""
    return got == pytest.approx(want, rel=1e-11, abs=0)


@pytest.mark.slow
def test_rows_equal_solve_on_the_same_points(tmp_path):
    path = write(tmp_path, GRID)
    sw = load_sweep(path)
    assert sw.size == 3 * 4 * 3 * 2 * 2 * 2
    rows = sw.evaluate()
    rng = np.random.default_rng(7)
    picks = rng.choice(sw.size, 8, replace=False)
    feasible_seen = set()
    for i in picks:
        row = {k: rows[k][i] for k in sw.columns}
        case = solve(_spec_at(path, row, sw)).cases[0]
        feasible_seen.add(case.feasible)
        for k in CASE_KEYS:
            want = getattr(case, k)
            got = row[k]
            if want is None:
                assert got in (None, '') if isinstance(got, str) or got is None else np.isnan(got), (k, got)
            elif isinstance(want, str):                  # limited_by
                assert got == want, (k, got, want)
            elif isinstance(want, bool):
                assert bool(got) is want, k
            else:
                assert _agrees(got, want), (k, got, want)
    assert feasible_seen == {True, False}  # the picks cover both kinds of rows


@pytest.mark.slow
def test_csv_rows_equal_solve(tmp_path):
    """The same through the command and its CSV text (12 significant digits)."""
    path = write(tmp_path, GRID)
    out = tmp_path / "rows.csv"
    r = run("sweep", path, "-o", out)
    assert r.exit_code == 0, r.output
    lines = out.read_text().splitlines()
    header = lines[0].split(",")
    sw = load_sweep(path)
    assert header == list(sw.columns)
    assert header[:6] == ["amplitude_min_v", "noise_floor_db", "correlation", "adc_samples_per_estimate",
                          "front_end_gain", "adc_enob_loss"]
    assert header.count("noise_floor_db") == 1
    assert len(lines) == sw.size + 1
    for i in (1, 77, 200, len(lines) - 1):
        cells = dict(zip(header, lines[i].split(",")))
        row = {k: (float(v) if v not in ("", "true", "false") and k != "limited_by" else v) for k, v in cells.items()}
        case = solve(_spec_at(path, row, sw)).cases[0]
        for k in CASE_KEYS:
            want = getattr(case, k)
            if want is None:
                assert cells[k] == "", (k, cells[k])
            elif isinstance(want, bool):
                assert cells[k] == ("true" if want else "false")
            elif k == "adc_bits" or isinstance(want, str):      # the bits; limited_by
                assert cells[k] == str(want), (k, cells[k], want)
            else:
                assert _agrees(float(cells[k]), want), (k, cells[k], want)


def test_grid_and_zip_shapes(tmp_path):
    g = load_sweep(write(tmp_path, "  correlation: [0, 0.3, 0.6]\n  noise_floor: [-90 dB, -100 dB]\n"))
    assert g.shape == (3, 2) and g.size == 6
    rows = g.evaluate()
    assert rows["correlation"].tolist() == [0, 0, 0.3, 0.3, 0.6, 0.6]  # first key slowest
    assert rows["noise_floor_db"].tolist() == [-90, -100] * 3
    z = load_sweep(write(tmp_path, "  mode: zip\n  correlation: [0, 0.3, 0.6]\n"
                                   "  noise_floor: [-90 dB, -100 dB, -110 dB]\n"))
    assert z.shape == (3,)
    assert z.evaluate()["noise_floor_db"].tolist() == [-90, -100, -110]
    with pytest.raises(SpecError, match=r"s\.yaml:10: sweep\.noise_floor: a zip sweep needs lists of equal length"):
        load_sweep(write(tmp_path, "  mode: zip\n  correlation: [0, 0.3, 0.6]\n  noise_floor: [-90 dB, -100 dB]\n"))


def test_spec_noise_floors_are_an_implicit_axis(tmp_path):
    spec = SPEC.replace("noise_floor: -100 dB", "noise_floor: [-90 dB, -100 dB, -110 dB]")
    sw = load_sweep(write(tmp_path, "  correlation: [0, 0.5]\n", spec=spec))
    assert sw.shape == (2, 3) and sw.columns[:2] == ("correlation", "noise_floor_db")


def test_log_range(tmp_path):
    sw = load_sweep(write(tmp_path, "  amplitude.min: {from: 10 mV, to: 1 V, num: 5, scale: log}\n"))
    assert np.allclose(sw.axes[0].values, [0.01, 0.0316227766, 0.1, 0.316227766, 1.0])
    assert sw.axes[0].log


@pytest.mark.parametrize("block, match", [
    ("  corelation: [0, 0.5]\n", r"s\.yaml:8: sweep\.corelation: unknown sweep key; did you mean 'correlation'\?"),
    ("  amplitude.mn: [1 V]\n", r"s\.yaml:8: sweep\.amplitude\.mn: unknown sweep key; did you mean 'amplitude\.min'\?"),
    ("  correlation: []\n", r"s\.yaml:8: sweep\.correlation: expected at least one value"),
    ("  noise_floor: {from: -80 dB, to: -90 dB, num: 0}\n", r"s\.yaml:8: sweep\.noise_floor\.num: expected a whole number >= 1"),
    ("  correlation: [0, 0.5, 1.2]\n", r"s\.yaml:8: sweep\.correlation\[2\]: must satisfy -1 < r < 1, got 1\.2"),
    ("  correlation: {from: 0, to: 1.2, step: 0.1}\n", r"sweep\.correlation: must satisfy -1 < r < 1, got 1 \(value 11 of 13\)"),
    ("  amplitude.min: [100 mV, 3 deg]\n", r"s\.yaml:8: sweep\.amplitude\.min\[1\]: 'deg' is a unit of angle"),
    ("  amplitude.min: [100 mV, -1 V]\n", r"sweep\.amplitude\.min\[1\]: must be positive, got -1 V"),
    ("  amplitude.min: [100 mV, 5 V]\n", r"sweep\.amplitude\.min: amplitude\.min must be below amplitude\.max at every point, got 5 V > 2 V"),
    ("  noise_floor: [-80 dB, 3 dB]\n", r"sweep\.noise_floor\[1\]: a noise floor in dBFS must be 0 dB or below"),
    ("  correlation: ['0.5']\n", r"sweep\.correlation\[0\]: expected a number, got '0\.5'"),
    ("  adc.samples_per_estimate: [1, 2.5]\n", r"sweep\.adc\.samples_per_estimate\[1\]: expected a whole number >= 1"),
    ("  target.level: [1 sigma, 3 sigma]\n", r"sweep\.target\.level: cannot be swept"),
    ("  mode: zipp\n  correlation: [0]\n", r"sweep\.mode: expected 'grid' or 'zip', got 'zipp'; did you mean 'zip'\?"),
    ("  mode: grid\n", r"sweep: a sweep needs at least one key"),
])
def test_errors_name_the_key_and_line(tmp_path, block, match):
    with pytest.raises(SpecError, match=match):
        load_sweep(write(tmp_path, block))


def test_error_before_any_work_via_cli(tmp_path):
    out = tmp_path / "rows.csv"
    r = CliRunner().invoke(main, ["sweep", str(write(tmp_path, "  corelation: [0, 0.5]\n")), "-o", str(out)])
    assert r.exit_code == 2
    assert r.stderr.count("\n") == 1 and "did you mean 'correlation'" in r.stderr
    assert not out.exists()


def test_set_overrides_spec_and_sweep(tmp_path):
    p = write(tmp_path, "  correlation: [0, 0.3]\n")
    r = run("sweep", p, "--set", "sweep.correlation=[0.1, 0.2, 0.4]", "--set", "adc.full_scale=5 V")
    assert r.exit_code == 0
    lines = r.stdout.splitlines()
    assert len(lines) == 4 and lines[1].startswith("0.1,")


def test_jsonl_and_nulls(tmp_path):
    r = run("sweep", write(tmp_path, "  noise_floor: [-70 dB, -110 dB]\n"), "--format", "jsonl")
    assert r.exit_code == 0
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    assert len(rows) == 2
    bad, good = rows
    assert bad["feasible"] is False and bad["adc_bits"] is None and bad["achieved_sigma_rad"] is None
    assert isinstance(good["adc_bits"], int) and good["feasible"] is True
    assert "warning: 1 of 2 points are infeasible" in r.stderr


def test_number_formatting_matches_percent_g():
    rng = np.random.default_rng(3)
    x = np.concatenate([[0.0, 1.0, -1.0, 17.0, -100.0, 0.1, 1e-5, 3.05e-6, 123456789012.0, 1e300, 5e-324,
                         1e-4, 0.00012345, -2.5e-300],
                        rng.normal(size=3000) * 10.0 ** rng.integers(-30, 30, 3000)])
    out = np.zeros((x.size, _G_WIDTH), dtype=np.uint8)
    _g_bytes(x, out)
    got = [row[row != 0].tobytes().decode() for row in out]
    # equal to %.12g, or (rare half-way cases) within one unit of the last digit
    for v, s in zip(x, got):
        assert s == "%.12g" % v or float(s) == pytest.approx(v, rel=2e-11)
    assert format_chunk({"a": np.array([np.nan, 2.0]), "feasible": np.array([False, True])},
                        ["a", "feasible"]) == ",false\n2,true\n"


def test_atomic_output_on_failure(tmp_path, monkeypatch):
    """A failure mid-write leaves neither the output nor a temporary file."""
    import gyrocalc.sweep as sweep_mod

    p = write(tmp_path, "  noise_floor: {from: -80 dB, to: -110 dB, num: 250000}\n")
    calls = {"n": 0}
    real = sweep_mod.format_chunk

    def failing(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(sweep_mod, "format_chunk", failing)
    out = tmp_path / "out" / "rows.csv"
    out.parent.mkdir()
    r = CliRunner().invoke(main, ["sweep", str(p), "-o", str(out)])
    assert r.exit_code == 130
    assert calls["n"] == 2
    assert list(out.parent.iterdir()) == []


def test_missing_output_folder_is_bad_input(tmp_path):
    r = CliRunner().invoke(main, ["sweep", str(SWEEP), "-o", str(tmp_path / "nope" / "x.csv")])
    assert r.exit_code == 2 and "no such folder" in r.stderr


def test_plot_png(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "bits.png"
    r = run("sweep", SWEEP, "-o", tmp_path / "rows.csv", "--plot", png)
    assert r.exit_code == 0, r.output
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert not list(tmp_path.glob(".*"))


def test_plot_without_matplotlib(tmp_path, monkeypatch):
    import importlib.util

    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "matplotlib" else real_find_spec(name, *a))
    out = tmp_path / "rows.csv"
    r = CliRunner().invoke(main, ["sweep", str(SWEEP), "-o", str(out), "--plot", str(tmp_path / "b.png")])
    assert r.exit_code == 2
    assert r.stderr == 'error: --plot needs matplotlib: pip install "gyrocalc[plot]"\n'
    assert not out.exists()  # before any work


def test_a_swept_correlation_with_systematic_terms_and_an_undithered_point():
    # the linear rule's mask takes the points' shape, not the (scalar) noise floor's: a
    # crash ("cannot broadcast a non-scalar to a scalar array") before
    import yaml as _yaml

    import gyrocalc

    doc = _yaml.safe_load((ROOT / "configs" / "hrg-error-budget.yaml").read_text())
    doc["adc"]["sample_rate"] = "12.001 kHz"
    doc["sweep"] = {"correlation": [0.1, 0.9]}
    rows = gyrocalc.sweep(doc)
    assert np.shape(rows["adc_bits"]) == (2,)


def test_noise_targets_sweep_as_solve_answers_them():
    # target.angle_random_walk and target.tau_min are sweepable: each row is solve's answer
    import yaml as _yaml

    import gyrocalc

    doc = _yaml.safe_load((ROOT / "configs" / "hrg-arw.yaml").read_text())
    doc["sweep"] = {"target.angle_random_walk": ["0.01 deg/sqrt(h)", "0.02 deg/sqrt(h)"], "target.tau_min": ["10 s"]}
    rows = gyrocalc.sweep(doc)
    for i, arw in enumerate(["0.01 deg/sqrt(h)", "0.02 deg/sqrt(h)"]):
        one = dict(doc)
        one.pop("sweep")
        one["target"] = {**doc["target"], "angle_random_walk": arw, "tau_min": "10 s"}
        case = gyrocalc.solve(one).cases[0]
        assert rows["adc_bits"][i] == case.adc_bits
        assert rows["sensitivity_v"][i] == pytest.approx(case.sensitivity_v, rel=1e-12)
