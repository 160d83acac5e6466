"""Why a point is infeasible: the binding contributor, its lever and value (gyrocalc.levers).

Every lever is held to a hand computation of the classical budget (docs/model.md 4.4-4.5:
a point is feasible when F + D < B^2, F = n^2 lambda_R the front end, D = g s_adc^2 the
converter's own noise, B = sigma* G A_min), then applied a hair beyond its printed value:
the point must then be feasible. No lever may name a value the point already has.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from gyrocalc.budget import budget, solve
from gyrocalc.levers import CAUSES, LEVER_KEYS, Terms, round_out, why
from gyrocalc.point import design_point
from gyrocalc.spec import validate_spec
from gyrocalc.sweep import format_chunk

SIG_BASE = math.radians(0.01)          # the baseline's 1-sigma target [rad]
LAM = 1.2                              # lambda_R = 1 + |r| for r = 0.2, c = 1

BASELINE = {"target": {"angle_error": "0.01 deg"}, "amplitude": {"min": "200 mV", "max": "2 V"},
            "noise_floor": "-90 dB", "noise_reference": "full_scale", "correlation": 0.2,
            "adc": {"full_scale": "2.5 V"}, "front_end": {"gain": 1, "bandwidth": "100 Hz"}}

# the HRG front end: 3 nV/sqrt(Hz) behind a gain of 20, a 5 kHz carrier sampled at 200 kSPS,
# a 105 dB ADC, B = 200 Hz, sine demodulation; targets of a fraction of an arcsecond
HRG = {"target": {"angle_error": "0.5 arcsec", "angle": "rotation"},
       "sensor": {"mode_number": 2, "angular_gain": 0.277, "frequency": "5 kHz"},
       "amplitude": {"min": "50 mV", "max": "100 mV"}, "correlation": 0.2,
       "front_end": {"gain": 20, "noise_density": "3 nV/sqrt(Hz)"},
       "adc": {"full_scale": "2.5 V", "sample_rate": "200 kHz", "snr": "105 dB"},
       "readout": {"bandwidth": "200 Hz", "demodulation": "sine"}}


def _spec(base, **changes):
    import copy

    d = copy.deepcopy(base)
    for key, v in changes.items():
        node = d
        parts = key.split("__")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        if v is None:
            node.pop(parts[-1], None)
        else:
            node[parts[-1]] = v
    return validate_spec(d)


def _case(base, **changes):
    return solve(_spec(base, **changes)).cases[0]


def _hrg_terms(spec):
    """B, F, D, g, n and the density bandwidth of an HRG spec, by hand from its figures."""
    t = spec.timing
    g = t.noise_gain
    n = 20 * 3e-9 * math.sqrt(t.density_bandwidth_hz)
    big_b = spec.target_sigma_rad * 20 * 0.05
    d = g * (2.5 / math.sqrt(2) * 10 ** (-105 / 20)) ** 2
    return big_b, n, d, g, t.density_bandwidth_hz


def _never_satisfied(case, spec):
    """No lever names a value the point already has (the issue's 'floor below -131.3 dBFS when
    it is already -132.4' and 'A_min above 44.12 mV when it is 50 mV')."""
    if case.lever_noise_floor_db is not None:
        assert case.lever_noise_floor_db < case.noise_floor_db
    if case.lever_noise_density_v_per_sqrt_hz is not None and spec.front_end.noise_density is not None:
        assert case.lever_noise_density_v_per_sqrt_hz < spec.front_end.noise_density
    if case.lever_adc_snr_db is not None and spec.adc.snr is not None:
        assert case.lever_adc_snr_db > spec.adc.snr
    if case.lever_amplitude_min_v is not None:
        assert spec.amplitude.min < case.lever_amplitude_min_v <= spec.amplitude.max


# ---------------------------------------------------------------------------------------
# one test per cause


def test_front_end_noise_names_the_floor_and_a_min():
    spec = _spec(BASELINE)
    c = solve(spec).cases[0]
    assert not c.feasible and c.limited_by == "front_end_noise"
    # B = sigma* A_min = 3.4907e-5 V; n_max = B / sqrt(1.2) = 3.18655e-5 V = -97.8925 dBFS
    b = SIG_BASE * 0.2
    assert c.lever_noise_floor_db == pytest.approx(20 * math.log10(b / math.sqrt(LAM) / 2.5), abs=1e-9)
    assert c.lever_noise_floor_db == pytest.approx(-97.8925, abs=1e-4)
    # n = 2.5 x 10^-4.5 = 7.9057e-5 V: A_min = n sqrt(1.2) / sigma* = 0.496198 V
    assert c.lever_amplitude_min_v == pytest.approx(2.5 * 10 ** -4.5 * math.sqrt(LAM) / SIG_BASE, rel=1e-12)
    assert c.lever_adc_snr_db is None and c.lever_full_scale_v is None
    _never_satisfied(c, spec)
    text = why(c, Terms("dBFS"))
    assert text == ("limited by the front-end noise: feasible with the noise floor below -97.9 dBFS or "
                    "A_min above 496.2 mV")
    # the printed values, a hair beyond the limits, make it feasible
    assert _case(BASELINE, noise_floor="-97.9 dB").feasible
    assert _case(BASELINE, amplitude__min="496.2 mV").feasible
    assert not _case(BASELINE, amplitude__min="496.1 mV").feasible


def test_front_end_noise_beyond_a_max_leaves_a_min_out():
    # -70 dBFS needs A_min above 4.96 V: above A_max (2 V) and the 2.5 V full scale: not offered
    c = _case(BASELINE, noise_floor="-70 dB")
    assert c.limited_by == "front_end_noise" and c.lever_amplitude_min_v is None
    assert "A_min" not in why(c, Terms("dBFS"))


def test_front_end_lever_leaves_room_for_the_adc():
    # the first wrong message: at 0.5 arcsec the 105 dB ADC takes 22 % of the budget;
    # the lever said "A_min above 48.94 mV" (an ideal ADC's) while A_min is 50 mV, and a
    # floor that left no room for the ADC's own noise
    spec = _spec(HRG)
    c = solve(spec).cases[0]
    big_b, n, d, g, bd = _hrg_terms(spec)
    f = LAM * n * n
    assert f < big_b ** 2 < f + d                   # neither alone fills it: both together do
    assert c.limited_by == "front_end_noise"        # the larger part
    n_max = math.sqrt((big_b ** 2 - d) / LAM)
    assert c.lever_noise_density_v_per_sqrt_hz == pytest.approx(n_max / (20 * math.sqrt(bd)), rel=1e-9)
    assert c.lever_noise_floor_db == pytest.approx(20 * math.log10(n_max / 2.5), abs=1e-9)
    a_need = math.sqrt(f + d) / (spec.target_sigma_rad * 20)
    assert c.lever_amplitude_min_v == pytest.approx(a_need, rel=1e-9)
    assert c.lever_amplitude_min_v > 0.05 > c.amplitude_min_required_v   # the ideal ADC's is below A_min
    _never_satisfied(c, spec)
    text = why(c, Terms("dBFS", density=True))
    dens = round_out(c.lever_noise_density_v_per_sqrt_hz, False)
    amp = round_out(c.lever_amplitude_min_v, True)
    assert text == (f"limited by the front-end noise: feasible with a front-end noise density below "
                    f"{dens * 1e9:.4g} nV/√Hz or A_min above {amp * 1e3:.4g} mV")
    assert _case(HRG, front_end__noise_density=f"{dens * 1e9:.4g} nV/sqrt(Hz)").feasible
    assert _case(HRG, amplitude__min=f"{amp * 1e3:.4g} mV").feasible
    # the ideal ADC's A_min was never a fix
    assert not _case(HRG, amplitude__min=f"{c.amplitude_min_required_v * 1e3 * 1.001:.6g} mV").feasible


def test_adc_noise_alone_names_the_snr_and_no_floor():
    # the baseline with a 60 dB ADC at -110 dBFS: the SNR's noise, 1.768 mV per sample,
    # is 50 times the allowed 34.9 uV: no floor helps; the SNR that leaves room beside the
    # front end's F = 1.2 (2.5 x 10^-5.5)^2 = 7.5e-11 V^2: s < sqrt(B^2 - F) = 33.815 uV,
    # SNR > 20 log10(2.5 / sqrt 2 / s) = 94.37 dB
    spec = _spec(BASELINE, noise_floor="-110 dB", adc__snr="60 dB")
    c = solve(spec).cases[0]
    assert not c.feasible and c.limited_by == "adc_noise"
    s = math.sqrt((SIG_BASE * 0.2) ** 2 - LAM * (2.5 * 10 ** -5.5) ** 2)
    assert c.lever_adc_snr_db == pytest.approx(20 * math.log10(2.5 / math.sqrt(2) / s), abs=1e-9)
    assert c.lever_adc_snr_db == pytest.approx(94.37, abs=0.01)
    # raising A_min would need 10 V, beyond A_max: not offered; no floor is a lever
    assert c.lever_amplitude_min_v is None and c.lever_noise_floor_db is None
    assert c.noise_floor_required_db is None
    _never_satisfied(c, spec)
    text = why(c, Terms("dBFS"))
    assert text == ("limited by the ADC's own noise (alone beyond the allowed noise: no noise floor helps): "
                    "feasible with an ADC SNR (full-scale sine) of at least 94.4 dBFS")
    assert _case(BASELINE, noise_floor="-110 dB", adc__snr="94.4 dB").feasible
    assert not _case(BASELINE, noise_floor="-110 dB", adc__snr="94.3 dB").feasible


def test_adc_noise_density_lever_is_a_density():
    # the HRG front end with an ADC given by its noise density, -110 dBFS/Hz: its own noise
    # per sample 2.5 x 10^-5.5 x sqrt(100 kHz) = 2.5 mV, beyond the 1.53 mV per sample that
    # B = 96.7 uV allows at g = 2/500; the lever is the density s_max / FS over f_s / 2 with
    # s_max = sqrt((B^2 - F) / g)
    spec = _spec(HRG, adc__snr=None, adc__noise_density="-110 dBFS/Hz", target__angle_error="36 arcsec")
    c = solve(spec).cases[0]
    big_b, n, _, g, _ = _hrg_terms(spec)
    assert c.limited_by == "adc_noise" and c.lever_adc_snr_db is None
    s_max = math.sqrt((big_b ** 2 - LAM * n * n) / g)
    nsd = 20 * math.log10(s_max / 2.5) - 10 * math.log10(100e3)
    assert c.lever_adc_noise_density_db == pytest.approx(nsd, abs=1e-9)
    text = why(c, Terms("dBFS", density=True))
    shown = math.floor(nsd * 10) / 10
    assert f"an ADC noise density below {shown:.1f} dBFS/Hz" in text and "floor below" not in text
    assert _case(HRG, adc__snr=None, adc__noise_density=f"{shown:.1f} dBFS/Hz",
                 target__angle_error="36 arcsec").feasible


def test_front_end_and_adc_each_alone_need_both():
    # the 0.1 arcsec: the ADC alone and the front end alone each exceed B^2; the
    # levers are given together, each at half the budget
    spec = _spec(HRG, target__angle_error="0.1 arcsec")
    c = solve(spec).cases[0]
    big_b, n, d, g, bd = _hrg_terms(spec)
    assert LAM * n * n > big_b ** 2 and d > big_b ** 2
    assert c.limited_by in ("front_end_noise", "adc_noise")
    n_half = math.sqrt(big_b ** 2 / 2 / LAM)
    s_half = math.sqrt(big_b ** 2 / 2 / g)
    assert c.lever_noise_density_v_per_sqrt_hz == pytest.approx(n_half / (20 * math.sqrt(bd)), rel=1e-9)
    assert c.lever_adc_snr_db == pytest.approx(20 * math.log10(2.5 / math.sqrt(2) / s_half), abs=1e-9)
    text = why(c, Terms("dBFS", density=True))
    assert "each alone beyond the allowed noise" in text and " together with an ADC SNR" in text
    dens = round_out(c.lever_noise_density_v_per_sqrt_hz, False)
    assert f"a front-end noise density below {dens * 1e9:.4g} nV/√Hz together" in text   # 0.4334: in nV
    snr = math.ceil(c.lever_adc_snr_db * 10) / 10
    assert _case(HRG, target__angle_error="0.1 arcsec", front_end__noise_density=f"{dens * 1e9:.4g} nV/sqrt(Hz)",
                 adc__snr=f"{snr:.1f} dB").feasible
    # either alone does not do
    assert not _case(HRG, target__angle_error="0.1 arcsec", adc__snr=f"{snr:.1f} dB").feasible
    assert not _case(HRG, target__angle_error="0.1 arcsec",
                     front_end__noise_density=f"{dens * 1e9:.4g} nV/sqrt(Hz)").feasible


def test_clipping_names_the_full_scale_and_the_gain():
    # a 2 V signal on a 1.9 V full scale (the budget's own arrays; a spec refuses it): the
    # classical budget has room, the real quantiser misses at every resolution. With n =
    # 2.5 x 10^-6.5 = 0.79 uV per sample (M = 1): FS > 2 V + 4.5 n, G < (1.9 V - 4.5 n) / 2 V
    kw = dict(sigma_target_rad=1e-4, amplitude_min_v=0.2, amplitude_max_v=2.0, noise_floor_db=-130.0,
              reference_v=2.5, correlation=0.2, full_scale_v=1.9)
    out = budget(design_point(**kw), dither_search=False)
    n = 2.5 * 10 ** -6.5
    assert not out["feasible"] and str(out["limited_by"]) == "clipping"
    assert float(out["lever_full_scale_v"]) == pytest.approx(2.0 + 4.5 * n, rel=1e-8)
    assert float(out["lever_gain"]) == pytest.approx((1.9 - 4.5 * n) / 2.0, rel=1e-12)
    # the floor is already low enough: no floor is named (it was "needs a floor below -102.7 dBFS")
    assert np.isnan(out["lever_noise_floor_db"]) and np.isnan(out["noise_floor_required_db"])
    row = {k: out[k].item() for k in LEVER_KEYS}
    text = why(row, Terms("dBFS"))
    assert text == ("limited by clipping (the largest signal and its noise peaks exceed the full scale): feasible "
                    "with the full scale above 2.001 V or the gain below 0.9499")
    assert budget(design_point(**{**kw, "full_scale_v": 2.001}), dither_search=False)["feasible"]
    assert budget(design_point(**{**kw, "gain": 0.9499}), dither_search=False)["feasible"]


def test_amplitude_where_no_floor_a_spec_accepts_would_do():
    # the "beyond the float range": A_min = 1e-300 V against a 1e300 V full scale.
    # The allowed noise is sigma* A_min / sqrt(1.2) = 1.5933e-304 V, 12076 dB below the
    # full scale: the limit is a number, beyond the +-1000 dB a floor is given in
    spec = _spec(BASELINE, adc__full_scale=1e300, amplitude__min=1e-300)
    sol = solve(spec)
    for c in sol.cases:
        assert c.limited_by == "amplitude" and c.lever_noise_floor_db is None
    allowed = SIG_BASE * 1e-300 / math.sqrt(LAM)
    limit = 20 * (math.log10(allowed) - 300)
    assert limit == pytest.approx(-12075.95, abs=0.01)
    from gyrocalc.levers import floor_limit_text, noiseless_text

    assert floor_limit_text(sol.requirements, "dBFS").startswith(f"{limit:.1f} dBFS: no ADC meets the target")
    assert noiseless_text(sol.requirements) == f"the full scale is {-limit:.0f} dB above the allowed noise"
    assert why(sol.cases[0], Terms("dBFS")) == (
        "limited by the amplitude (the signal at the ADC is so small against the noise reference that no noise "
        "floor within ±1000 dB meets the target), nor does A_min within A_max: raise the gain or lower the full "
        "scale")


def test_quantisation_and_feasible_texts():
    # the real quantiser missing at every resolution with room and no clipping: said so
    row = {k: None for k in LEVER_KEYS}
    assert why(row, Terms("dBFS")) is None
    row["limited_by"] = "quantisation"
    assert why(row, Terms("dBFS")) == ("limited by the quantisation: no resolution up to 64 bits meets the target "
                                       "through the real quantiser")
    assert set(CAUSES) >= {"front_end_noise", "adc_noise", "quantisation", "systematics", "clipping", "amplitude"}


def test_round_out_keeps_the_printed_value_feasible():
    # an upper bound is printed rounded down, a lower bound rounded up (4 digits)
    assert round_out(0.4961981, True) == pytest.approx(0.4962)
    assert round_out(0.4961981, False) == pytest.approx(0.4961)
    assert round_out(2.0000035, True) == pytest.approx(2.001)
    assert round_out(1.5, True) == 1.5


# ---------------------------------------------------------------------------------------
# the wrong messages, as they were found


def test_regression_no_float_range_and_no_finite_bits(capsys):
    from gyrocalc.report import solution_table
    from rich.console import Console

    for spec in (_spec(BASELINE, adc__full_scale=1e300, amplitude__min=1e-300),
                 _spec(HRG, target__angle_error="0.1 arcsec")):
        sol = solve(spec)
        solution_table(sol, Console(width=300, color_system=None))
        out = capsys.readouterr().out
        assert "float range" not in out and "no finite number" not in out
        assert "noiseless front end no resolution meets the target:" in out
        from gyrocalc.sanity import solve_warnings

        warns = " ".join(solve_warnings(sol))
        assert "float range" not in warns and "no resolution meets the target, even with a noiseless" in warns
    # the ADC's noise alone (0.1 arcsec): said as such
    sol = solve(_spec(HRG, target__angle_error="0.1 arcsec"))
    from gyrocalc.levers import noiseless_text

    assert noiseless_text(sol.requirements) == "the ADC's own noise alone exceeds the allowed noise"


def test_regression_floor_needed_leaves_room_for_the_adc():
    # 0.3 arcsec: the table's "needed" said -130.6 dBFS (an ideal ADC's limit); at -131 dBFS
    # the point is still infeasible. The floor needed is now the one with the ADC's noise.
    spec = _spec(HRG, target__angle_error="0.3 arcsec")
    c = solve(spec).cases[0]
    big_b, n, d, g, bd = _hrg_terms(spec)
    n_max = math.sqrt((big_b ** 2 - d) / LAM)
    assert c.noise_floor_required_db == pytest.approx(20 * math.log10(n_max / 2.5), abs=1e-9)
    assert c.noise_floor_required_db == pytest.approx(c.lever_noise_floor_db, abs=1e-12)
    ideal = solve(spec).requirements.noise_floor_limit_db
    dens_ideal = 10 ** ((ideal - 0.05) / 20) * 2.5 / (20 * math.sqrt(bd))
    assert not _case(HRG, target__angle_error="0.3 arcsec",
                     front_end__noise_density=f"{dens_ideal * 1e9:.6g} nV/sqrt(Hz)").feasible


def test_cli_solve_sweep_and_check_say_the_same(tmp_path):
    import subprocess
    import sys

    import yaml

    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(BASELINE))
    env_run = lambda *a: subprocess.run([sys.executable, "-m", "gyrocalc", *a], capture_output=True,  # noqa: E731
                                        text=True, env={"PYTHONPATH": str(__import__("pathlib").Path(__file__)
                                                                          .resolve().parents[1]), "PATH": ""})
    r = env_run("solve", str(p))
    assert r.returncode == 0, r.stderr
    line = ("-90 dBFS: limited by the front-end noise: feasible with the noise floor below -97.9 dBFS or "
            "A_min above 496.2 mV")
    assert line in " ".join(r.stdout.split())
    # the sweep: a limited_by column in CSV, JSON and the table
    s = tmp_path / "sw.yaml"
    s.write_text(yaml.safe_dump({**BASELINE, "sweep": {"noise_floor": ["-90 dB", "-100 dB"]}}))
    r = env_run("sweep", str(s))
    head, first, second = r.stdout.splitlines()[:3]
    cols = head.split(",")
    assert first.split(",")[cols.index("limited_by")] == "front_end_noise"
    assert second.split(",")[cols.index("limited_by")] == ""
    assert float(first.split(",")[cols.index("lever_noise_floor_db")]) == pytest.approx(-97.8925, abs=1e-4)
    r = env_run("sweep", str(s), "--format", "table")
    assert re.search(r"-90 .*front_end_noise", r.stdout)
    # check: a design at -90 dBFS misses, and says the same lever
    d = tmp_path / "d.yaml"
    d.write_text(yaml.safe_dump({**BASELINE, "design": {"adc_bits": 18, "noise_floor": "-90 dB"}}))
    r = env_run("check", str(d))
    assert r.returncode == 1
    assert ("limited by the front-end noise: feasible with the noise floor below -97.9 dBFS or A_min above "
            "496.2 mV") in " ".join(r.stdout.split())
    assert _case(BASELINE, noise_floor="-97.9 dB").feasible


def test_check_quantisation_and_systematics(tmp_path):
    from gyrocalc.checks import check_design, design_from_document

    spec, design = design_from_document({**BASELINE, "design": {"adc_bits": 14, "noise_floor": "-104 dB"}})
    rep = check_design(spec, design)
    angle = rep.checks[0]
    assert not angle.passed
    m = re.search(r"limited by the quantisation: feasible with at least (\d+) bits", angle.message)
    assert m, angle.message
    bits = int(m.group(1))
    # the budget's answer at -104 dBFS is 17 bits (README's table: -100 to -110 dBFS)
    assert bits == solve(_spec(BASELINE, noise_floor="-104 dB")).cases[0].adc_bits == 17
    spec, design = design_from_document({**BASELINE, "design": {"adc_bits": bits, "noise_floor": "-104 dB"}})
    assert check_design(spec, design).checks[0].passed
    # a gain mismatch of 1 % (worst case 0.5 % of a radian) with a quiet 18-bit design:
    # the systematic term binds; within the room it names, it passes
    doc = {**BASELINE, "design": {"adc_bits": 18, "noise_floor": "-110 dB", "gain_mismatch": "1 %"}}
    spec, design = design_from_document(doc)
    angle = check_design(spec, design).checks[0]
    assert not angle.passed
    m = re.search(r"limited by the systematic terms: feasible with their worst case within ([\d.]+) arcsec",
                  angle.message)
    assert m, angle.message
    room = math.radians(float(m.group(1)) / 3600)
    # a gain mismatch e gives an angle error of at most e / 2 [rad]: e = 2 room, less a hair
    doc["design"]["gain_mismatch"] = f"{2 * room * 0.999 * 1e6:.6g} ppm"
    spec, design = design_from_document(doc)
    assert check_design(spec, design).checks[0].passed


def test_sweep_text_column_in_json_lines():
    cols = {"limited_by": np.array(["front_end_noise", ""]), "adc_bits": np.array([np.nan, 17.0])}
    text = format_chunk(cols, ["limited_by", "adc_bits"], "jsonl")
    assert text == '{"limited_by": "front_end_noise", "adc_bits": null}\n{"limited_by": null, "adc_bits": 17}\n'
    assert format_chunk(cols, ["limited_by", "adc_bits"], "csv") == "front_end_noise,\n,17\n"
