"""Issue 21, the Python API and simulate: argument types and values checked in one place,
the simulate crash on an ADC whose own noise exceeds the budget, and simulate on a design
file taking the design's noise as `check` does."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import yaml

import gyrocalc
from gyrocalc.errormodel import METHODS
from gyrocalc.errors import GyrocalcError, InputTypeError, SpecError

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


def run(*args, stdin=None):
    return subprocess.run([sys.executable, "-m", "gyrocalc", *args], capture_output=True, text=True,
                          input=stdin, cwd=ROOT, env={**os.environ, "COLUMNS": "200"}, timeout=600)


# ---------------------------------------------------------------------------------------
# entry points: a path, a mapping or None; never an int taken as a file descriptor


@pytest.mark.parametrize("call", [
    lambda x: gyrocalc.solve(x),
    lambda x: gyrocalc.check(x),
    lambda x: gyrocalc.sweep(x),
    lambda x: gyrocalc.load_spec(x),
], ids=["solve", "check", "sweep", "load_spec"])
@pytest.mark.parametrize("bad", [0, 1, 2.5, b"configs/hrg-baseline.yaml", ["a.yaml"]],
                         ids=["fd0", "fd1", "float", "bytes", "list"])
def test_entry_points_refuse_other_types_and_leave_stdio_open(call, bad):
    with pytest.raises(InputTypeError, match=r"expected a path \(str or os.PathLike\)"):
        call(bad)
    # the caller's stdin and stdout are still open (solve(1) used to close fd 1)
    os.fstat(0)
    os.fstat(1)


def test_input_type_error_is_caught_as_type_value_and_package_error():
    for cls in (TypeError, ValueError, GyrocalcError, SpecError):
        with pytest.raises(cls, match=r"spec: expected .* got int 1"):
            gyrocalc.solve(1)
    assert gyrocalc.InputTypeError is InputTypeError


def test_check_and_sweep_refuse_none_solve_takes_the_default():
    with pytest.raises(InputTypeError, match=r"design: expected a path .* or a mapping, got NoneType"):
        gyrocalc.check(None)
    with pytest.raises(InputTypeError, match=r"sweep_file: expected a path .* or a mapping, got NoneType"):
        gyrocalc.sweep(None)
    assert gyrocalc.solve(None).cases == gyrocalc.solve().cases


def test_a_read_only_mapping_is_a_document():
    data = yaml.safe_load((CONFIGS / "design-pass.yaml").read_text())
    report = gyrocalc.check(types.MappingProxyType(data))
    assert report.passed
    assert report.noise_v == pytest.approx(gyrocalc.check(CONFIGS / "design-pass.yaml").noise_v, rel=1e-12)
    spec = {k: v for k, v in data.items() if k != "design"}
    a = gyrocalc.solve(types.MappingProxyType(spec)).cases[0]
    b = gyrocalc.solve(spec).cases[0]
    assert a.adc_bits == b.adc_bits
    assert a.margin_db == pytest.approx(b.margin_db, abs=1e-9)


# ---------------------------------------------------------------------------------------
# angle_error: one validation for every method


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("kw, message", [
    (dict(r=2.0), r"correlation must satisfy \|r\| < 1, got r = 2"),
    (dict(r=-1.0), r"correlation must satisfy \|r\| < 1, got r = -1"),
    (dict(s1=-1e-3), r"noise standard deviations must be >= 0, got s1 = -0.001"),
    (dict(s2=-1e-3), r"noise standard deviations must be >= 0, got s2 = -0.001"),
    (dict(s1=np.array([1e-3, np.nan])), r"inputs must be finite, got s1\[1\] = nan"),
    (dict(u1=np.inf), r"inputs must be finite, got u1 = inf"),
], ids=["r2", "r-1", "s1neg", "s2neg", "s1nan", "u1inf"])
def test_angle_error_refuses_bad_values_for_every_method(method, kw, message):
    args = dict(u1=0.5, u2=0.8, s1=1e-3, s2=None, r=0.0)
    args.update(kw)
    with pytest.raises(SpecError, match=message):
        gyrocalc.angle_error(args["u1"], args["u2"], args["s1"], args["s2"], args["r"], method=method,
                             trials=10)


def test_angle_error_refuses_non_numbers_and_unknown_methods():
    with pytest.raises(InputTypeError, match=r"u1 must be a number or an array of numbers, got 'x'"):
        gyrocalc.angle_error("x", 0.8, 1e-3)
    with pytest.raises(InputTypeError, match=r"do not broadcast together"):
        gyrocalc.angle_error(np.ones(2), np.ones(3), 1e-3)
    with pytest.raises(SpecError, match=r"unknown method 'bogus'"):
        gyrocalc.angle_error(0.5, 0.8, 1e-3, method="bogus")
    with pytest.raises(SpecError, match=r"max_trials must be >= 4, got 3"):
        gyrocalc.angle_error(0.5, 0.8, 1e-3, method="mc", max_trials=3)
    with pytest.raises(InputTypeError, match=r"trials must be an integer, got 10.0"):
        gyrocalc.angle_error(0.5, 0.8, 1e-3, method="mc", trials=10.0)


def test_angle_error_checks_numpy_scalars_and_arrays_and_takes_good_ones():
    with pytest.raises(SpecError, match=r"correlation must satisfy \|r\| < 1, got r\[1\] = 1.5"):
        gyrocalc.angle_error(np.float32(0.5), np.array([0.8, 0.9]), np.float64(1e-3), r=np.array([0.2, 1.5]),
                             method="exact")
    with pytest.raises(SpecError, match=r"noise standard deviations must be >= 0, got s1 = -0.5"):
        gyrocalc.angle_error(np.float32(0.5), 0.8, np.float16(-0.5), method="linear")
    a = gyrocalc.angle_error(np.float32(0.5), np.array([0.8, 0.9]), np.float64(1e-3), r=np.float32(0.25),
                             method="exact")
    b = gyrocalc.angle_error(0.5, [0.8, 0.9], 1e-3, r=0.25, method="exact")
    assert a.std_rad.shape == (2,)
    np.testing.assert_allclose(a.std_rad, b.std_rad, rtol=1e-6)
    m = gyrocalc.angle_error(0.5, 0.8, 1e-3, method="mc", trials=np.int64(100))
    assert int(m.trials) == 100


def test_error_command_max_trials_below_two_batches_is_a_usage_error():
    res = run("error", "--amplitude", "1 V", "--angle", "30 deg", "--sigma", "10 mV", "--max-trials", "3")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    assert "--max-trials" in res.stderr and "x>=4" in res.stderr
    ok = run("error", "--amplitude", "1 V", "--angle", "30 deg", "--sigma", "10 mV", "--max-trials", "4",
             "--method", "mc", "--format", "json")
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["mc"]["trials"] == 4


# ---------------------------------------------------------------------------------------
# the crash: an ADC whose own noise alone exceeds the budget (no floor limit exists)

_ADC_LIMITED = """\
target:
  allan_deviation: {value: 112.5 deg/h, tau: 1 s}
  angle: rotation
sensor: {mode_number: 2, angular_gain: 0.277, frequency: 6 kHz}
amplitude: {min: 20 mV, max: 200 mV}
correlation: 0.2
front_end: {gain: 10, noise_density: 20 nV/sqrt(Hz)}
adc: {full_scale: 2.5 V, sample_rate: 192 kHz, snr: 70 dB}
readout: {bandwidth: 1 kHz, demodulation: sine}
"""


@pytest.mark.parametrize("fmt", ["table", "json", "yaml", "csv"])
def test_simulate_on_an_adc_limited_spec_is_a_one_line_error(tmp_path, fmt):
    spec = tmp_path / "adc-limited.yaml"
    spec.write_text(_ADC_LIMITED)
    res = run("simulate", str(spec), "--trials", "100", "--angles", "12", "--format", fmt)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1
    assert "limited by the ADC's own noise (alone beyond the allowed noise: no noise floor helps)" in lines[0]
    assert "an ADC SNR (full-scale sine) of at least" in lines[0] and "give --adc-bits" in lines[0]


def test_solve_says_what_an_adc_limited_case_needs(tmp_path):
    spec = tmp_path / "adc-limited.yaml"
    spec.write_text(_ADC_LIMITED)
    sol = gyrocalc.solve(spec)
    case = sol.cases[0]
    assert not case.feasible and case.noise_floor_required_db is None
    assert case.adc_snr_required_db > 70.0
    res = run("solve", str(spec))
    assert res.returncode == 0, res.stderr
    assert "floor below" not in res.stdout
    # the SNR that makes it feasible beside the front end's noise, rounded up
    snr = math.ceil(case.adc_snr_required_db * 10) / 10
    assert case.lever_adc_snr_db == pytest.approx(case.adc_snr_required_db, rel=1e-12)
    assert (f"limited by the ADC's own noise (alone beyond the allowed noise: no noise floor helps): feasible with "
            f"an ADC SNR (full-scale sine) of at least {snr:.1f} dBFS") in res.stdout


# ---------------------------------------------------------------------------------------
# simulate on a design file: the design's noise, as check takes it


def _density_design(tmp_path) -> Path:
    text = (CONFIGS / "design-pass.yaml").read_text()
    text = text.replace("noise_floor: -104 dB          #", "noise_floor: -80 dB          #")
    text = text.replace("  noise_floor: -104 dB\n", "  noise_density: 2 uV/sqrt(Hz)\n")
    assert "noise_density: 2 uV/sqrt(Hz)" in text and "noise_floor: -80 dB" in text
    path = tmp_path / "design-density.yaml"
    path.write_text(text)
    return path


class _Captured(BaseException):
    """Ends the command where it is raised (an Exception would be an internal error, exit 3)."""


@pytest.mark.parametrize("which", ["design-pass", "density"])
def test_simulate_uses_the_design_noise_that_check_uses(tmp_path, monkeypatch, which):
    # the noise simulate hands its worst-angle search (the first use of it), captured
    # in-process and stopped there: the search and the simulation take minutes here
    from click.testing import CliRunner

    import gyrocalc.quantiser
    from gyrocalc.cli import main

    path = CONFIGS / "design-pass.yaml" if which == "design-pass" else _density_design(tmp_path)
    report = gyrocalc.check(path)
    assert report.passed
    seen = {}

    def capture(amplitude_v, **kw):
        seen.update(kw)
        raise _Captured

    monkeypatch.setattr(gyrocalc.quantiser, "search_worst_angle", capture)
    with pytest.raises(_Captured):
        CliRunner().invoke(main, ["simulate", str(path), "--trials", "20", "--angles", "4"],
                           catch_exceptions=False)
    assert seen["adc_bits"] == 18
    assert seen["noise_v"] == pytest.approx(report.noise_v, rel=1e-12)
    # 2 uV/sqrt(Hz) over 100 Hz at gain 1: 20 uV, not the spec's -80 dBFS (250 uV)
    assert report.noise_v == pytest.approx(2.5 * 10 ** (-104 / 20) if which == "design-pass" else 20e-6,
                                           rel=1e-12)


@pytest.mark.slow
def test_simulate_reports_the_design_noise_and_its_level(tmp_path):
    path = _density_design(tmp_path)
    report = gyrocalc.check(path)
    res = run("simulate", str(path), "--trials", "20", "--angles", "4", "--adc-bits", "10", "--format", "json")
    data = json.loads(res.stdout)
    assert data["verdict"] == "misses" and res.returncode == 1, res.stderr  # 10 bits miss: the verdict's exit 1
    assert data["noise_v"] == pytest.approx(report.noise_v, rel=1e-12)
    # 20 uV against the 2.5 V full scale: -101.9 dBFS, as check evaluates the design
    assert data["noise_floor_db"] == pytest.approx(20 * np.log10(20e-6 / 2.5), abs=1e-9)
