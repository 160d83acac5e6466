"""The requirement set that holds together (gyrocalc.allocation): every item at its limit
meets the target, one item 5 % beyond fails; the bits the target needs apart from those a
datasheet SNR implies."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import gyrocalc
from gyrocalc.allocation import WRITE_INSIDE, limits_design
from gyrocalc.cli import main
from gyrocalc.quantiser import Readout, worst_case
from gyrocalc.spec import load_spec, validate_spec
from gyrocalc.stages.converter import adc_noise_from_snr, lsb

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
BEYOND = 1.05
DB_BEYOND = 20 * math.log10(BEYOND)

#: a single-floor form of the baseline (no read-out timing, an ideal ADC) with a 105 dB ADC
BASELINE_ADC = {"target": {"angle_error": "0.01 deg"}, "amplitude": {"min": "200 mV", "max": "2 V"},
                "noise_floor": "-100 dB", "correlation": 0.2, "adc": {"full_scale": "2.5 V", "snr": "104 dB"}}


def _document(name):
    return yaml.safe_load((CONFIGS / name).read_text())


def _limits(document):
    spec = validate_spec(copy.deepcopy(document))
    sol = gyrocalc.solve(spec)
    assert len(sol.cases) == 1 and sol.cases[0].feasible
    return spec, sol, limits_design(document, spec, sol.cases[0], sol.systematics)


def _noise_line(spec):
    """The check that a noise item beyond its limit fails: a noise target's own line, the
    noise's share of an error budget, or the angle error."""
    if not spec.target.accuracy:
        return spec.target.noise_kind
    return "noise" if spec.systematics is not None else "angle_error"


def _failed(design):
    report = gyrocalc.check(design)
    return {c.name for c in report.checks if not c.passed}


EXAMPLES = {
    "datasheet (an Allan-deviation target)": _document("hrg-datasheet.yaml"),
    "error budget": _document("hrg-error-budget.yaml"),
    "simple form with an SNR": BASELINE_ADC,
}


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_every_item_at_its_limit_passes_and_each_5_percent_beyond_fails(name):
    document = EXAMPLES[name]
    spec, sol, design = _limits(document)
    case = sol.cases[0]
    assert _failed(design) == set(), name
    # the analog noise 5 % beyond its limit
    d = copy.deepcopy(design)
    if "noise_density" in d["design"]:
        d["design"]["noise_density"] *= BEYOND
    else:
        d["design"]["noise_floor"] = f"{case.limit_noise_floor_db + DB_BEYOND} dB"
    noise_check = _noise_line(spec)
    assert noise_check in _failed(d)
    # the converter's own noise 5 % beyond its limit (as its SNR)
    step = float(lsb(case.limit_bits, spec.full_scale_v))
    own = float(adc_noise_from_snr(case.limit_adc_snr_db, spec.full_scale_v, step))
    assert own == pytest.approx(case.limit_adc_noise_v, rel=1e-9)
    total = math.hypot(BEYOND * own, step / math.sqrt(12))
    d = copy.deepcopy(design)
    d["adc"]["snr"] = f"{20 * math.log10(spec.full_scale_v / math.sqrt(2) / total)} dB"
    assert noise_check in _failed(d)
    # one bit fewer (its SNR kept: the converter's own noise grows with the quantisation)
    d = copy.deepcopy(design)
    d["design"]["adc_bits"] -= 1
    d["adc"]["snr"] = f"{20 * math.log10(spec.full_scale_v / math.sqrt(2) / total) - 6.1} dB"
    assert noise_check in _failed(d)
    # each systematic term 5 % beyond its requirement fails its own line
    for term in (sol.systematics.terms if sol.systematics is not None else ()):
        d = copy.deepcopy(design)
        v = d["design"][term.name]
        if term.name == "offset":
            v["channel_1"] *= BEYOND
        elif isinstance(v, dict):
            v["value"] *= BEYOND
            if "calibrated_to" in v:
                v["calibrated_to"] *= BEYOND
        else:
            d["design"][term.name] = v * BEYOND
        assert f"term_{term.name}" in _failed(d), term.name


def test_the_sensitivities_together_fail_where_the_requirement_set_passes():
    # the trap the requirement set replaces: each sensitivity assumes the rest as given
    document = _document("hrg-datasheet.yaml")
    spec, sol, design = _limits(document)
    case = sol.cases[0]
    d = copy.deepcopy(design)
    d["design"]["noise_density"] = case.sensitivity_v_per_sqrt_hz
    d["adc"]["snr"] = f"{case.adc_snr_required_db} dB"
    assert _noise_line(spec) in _failed(d)
    assert case.limit_sensitivity_v < case.sensitivity_v
    assert case.limit_adc_snr_db > case.adc_snr_required_db


def test_equal_margin_is_the_classical_scale_where_the_noise_dithers():
    # error budget: 62 uV of analog noise per sample dithers 16 bits (76 uV LSB); then
    # q^2 + t^2 (n^2 lambda_R + g a^2) = B^2 by hand, B = sigma_n* G A_min
    spec, sol, _ = _limits(_document("hrg-error-budget.yaml"))
    c = sol.cases[0]
    g = 2.0 / 960.0
    b = sol.systematics.noise_rad * 10 * 0.020
    n0 = 20e-9 * math.sqrt(200.0) * 10              # 20 nV/sqrt(Hz), B_d = 2 B = 200 Hz, gain 10
    a0 = c.adc_noise_v
    step = 2 * 2.5 / 2 ** 16
    t = math.sqrt((b * b - g * step * step / 12) / (n0 * n0 * 1.2 + g * a0 * a0))
    # the real quantiser's worst case is within 2e-4 of the classical one here (the
    # torus coefficient's margin and round-off)
    assert c.limit_scale == pytest.approx(t, rel=5e-4)
    assert c.limit_sensitivity_v == pytest.approx(t * n0 / 10, rel=5e-4)
    assert c.limit_adc_noise_v == pytest.approx(t * a0, rel=5e-4)
    assert c.limit_sigma_rad == pytest.approx(sol.systematics.noise_rad, rel=1e-6)
    assert c.limit_sigma_rad <= sol.systematics.noise_rad
    shares = c.limit_share_front_end + c.limit_share_adc_noise + c.limit_share_quantisation
    assert shares == pytest.approx(1.0, rel=1e-6)
    assert c.limit_share_front_end == pytest.approx((c.limit_scale * n0) ** 2 * 1.2 / (b * b), rel=1e-9)


def test_shares_set_the_split_and_the_bits():
    doc = copy.deepcopy(BASELINE_ADC)
    del doc["adc"]["snr"]
    doc["allocation"] = {"front_end": 0.6, "adc_noise": 0.3}
    spec, sol, design = _limits(doc)
    c = sol.cases[0]
    # the bits: the fewest with which the asked shares meet the target; the slack of the
    # integer bits shared out in proportion (each share at least what was asked, ratio 2)
    assert c.limit_share_front_end >= 0.6 and c.limit_share_adc_noise >= 0.3
    assert c.limit_share_front_end / c.limit_share_adc_noise == pytest.approx(2.0, rel=1e-9)
    assert c.limit_sigma_rad == pytest.approx(sol.requirements.target_sigma_rad, rel=1e-6)
    a_min, b = 0.2, sol.requirements.target_sigma_rad * 0.2
    n6, a3 = math.sqrt(0.6 / 1.2) * b, math.sqrt(0.3) * b      # M = 1: g = 1

    def worst(bits, n, a):
        return float(worst_case(Readout(a_min, 2.0, n, 0.2, 1.0, bits, 2.5, 0.0, 1, a, math.nan, 0.0)))

    sig = sol.requirements.target_sigma_rad
    assert worst(c.limit_bits, n6, a3) <= sig
    assert worst(c.limit_bits - 1, n6, a3) > sig
    # a spec without noise of its own for the ADC gets an SNR written for it
    assert "snr" in design["adc"] and _failed(design) == set()


def test_the_bits_the_target_needs_apart_from_the_snr():
    # the datasheet: 98 dB needs 16 bits (ENOB 15.99), the target is met by 15 with that
    # converter's own noise (3.196 uV per sample) as dither, and not by 14
    sol = gyrocalc.solve(str(CONFIGS / "hrg-datasheet.yaml"))
    c = sol.cases[0]
    assert (c.adc_bits, c.adc_bits_target, c.adc_bits_snr) == (16, 15, 16)
    assert c.adc_enob == pytest.approx((98 - 1.76) / 6.02, rel=1e-12)
    own = c.adc_noise_v
    assert own == pytest.approx(3.196e-6, rel=1e-3)
    n = 20e-9 * math.sqrt(200.0) * 10
    sig = sol.requirements.target_sigma_rad

    def worst(bits):
        return float(worst_case(Readout(0.2, 2.0, n, 0.2, 1.0, bits, 2.5, 0.0, 960, own, 6.0 / 192.0, 0.0)))

    assert worst(15) <= sig < worst(14)
    # where the target decides, the two agree and the SNR's bits are fewer or equal
    base = gyrocalc.solve(BASELINE_ADC).cases[0]
    assert base.adc_bits == base.adc_bits_target and base.adc_bits_snr <= base.adc_bits


def test_solve_says_which_decides_and_the_requirement_set():
    r = CliRunner().invoke(main, ["solve", str(CONFIGS / "hrg-datasheet.yaml")], catch_exceptions=False)
    assert r.exit_code == 0
    first, second = r.stdout.splitlines()[1:3]
    assert first.startswith("answer 16 bits, set by the ADC's 98.0 dB SNR (ENOB 15.99: 15 bits cannot have it)")
    assert first.endswith("the target alone needs 15")
    assert second.startswith("requirements met together: ≥ 16 bits, input noise ≤ ")
    assert "requirement set every item at its limit meets the target together" in r.stdout
    data = gyrocalc.solve(str(CONFIGS / "hrg-datasheet.yaml")).as_dict()
    case = data["cases"][0]
    for key in ("adc_bits_target", "adc_bits_snr", "adc_enob", "limit_bits", "limit_sensitivity_v",
                "limit_adc_snr_db", "limit_share_front_end"):
        assert case[key] is not None, key
    assert data["requirements"]["allocation_rule"] == "equal_margin"


def test_limits_design_file_round_trip(tmp_path):
    out = tmp_path / "limits.yaml"
    r = CliRunner().invoke(main, ["solve", str(CONFIGS / "hrg-error-budget.yaml"), "--limits-design", str(out)],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    report = gyrocalc.check(str(out))
    assert report.passed
    # the values written are inside their limits by WRITE_INSIDE, no more
    sol = gyrocalc.solve(str(CONFIGS / "hrg-error-budget.yaml"))
    design = yaml.safe_load(out.read_text())["design"]
    assert design["noise_density"] == pytest.approx(sol.cases[0].limit_sensitivity_v_per_sqrt_hz * (1 - WRITE_INSIDE),
                                                    rel=1e-15)
    r = CliRunner().invoke(main, ["check", str(out)], catch_exceptions=False)
    assert r.exit_code == 0 and "noise" in r.stdout


def test_limits_design_refusals(tmp_path):
    out = tmp_path / "limits.yaml"
    r = CliRunner().invoke(main, ["solve", str(CONFIGS / "hrg-baseline.yaml"), "--limits-design", str(out)])
    assert r.exit_code == 2 and "needs one noise floor; the spec gives 9" in r.stderr
    assert not out.exists()
    r = CliRunner().invoke(main, ["solve", str(CONFIGS / "hrg-baseline.yaml"), "--noise-floor", "-80 dB",
                                  "--limits-design", str(out)])
    assert r.exit_code == 1 and "infeasible" in r.stderr and not out.exists()


@pytest.mark.parametrize("shares, message", [
    ({"front_end": 0.7, "adc_noise": 0.3}, "allocation.adc_noise: the shares add up to 1"),
    ({"adc_noise": 0.3}, "allocation.front_end: give the front end's analog noise a share above 0"),
    ({"front_end": 1.2}, "allocation.front_end: must be a fraction of the noise's variance"),
])
def test_allocation_errors(tmp_path, shares, message):
    doc = copy.deepcopy(BASELINE_ADC)
    doc["allocation"] = shares
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(doc))
    r = CliRunner().invoke(main, ["solve", str(p)])
    assert r.exit_code == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_sweeps_leave_the_allocation_out():
    rows = gyrocalc.sweep(str(CONFIGS / "sweep-noise-floor.yaml"))
    assert "limit_bits" not in rows and np.size(rows["adc_bits"]) > 1


def test_load_spec_keeps_allocation(tmp_path):
    doc = copy.deepcopy(BASELINE_ADC)
    doc["allocation"] = {"front_end": 0.5}
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(doc))
    spec = load_spec(p)
    assert (spec.allocation.front_end, spec.allocation.adc_noise) == (0.5, 0.0)


@pytest.mark.slow
def test_simulate_at_the_limits_finds_the_target(tmp_path):
    # at the limits the true worst case is the target: the samples agree with the
    # prediction (= the target) within their standard error, 1/sqrt(2 x 400) relative
    import json

    out = tmp_path / "limits.yaml"
    r = CliRunner().invoke(main, ["solve", str(CONFIGS / "hrg-datasheet.yaml"), "--limits-design", str(out)],
                           catch_exceptions=False)
    assert r.exit_code == 0
    r = CliRunner().invoke(main, ["simulate", str(out), "--trials", "400", "--angles", "36", "--format", "json"],
                           catch_exceptions=False)
    data = json.loads(r.stdout)
    target = data["target_angle_error_rad"]
    worst = data["amplitudes"][0]
    assert worst["predicted_worst_rad"] == pytest.approx(target, rel=1e-6)
    assert abs(data["achieved_angle_error_rad"] - target) <= 3 * data["achieved_se_rad"]
    assert data["verdict"] != "misses"


def test_shares_with_an_inl_term_budget_the_terms_at_the_sets_bits():
    # the INL requirement is in LSB of the requirement set's resolution, not the answer's
    doc = _document("hrg-error-budget.yaml")
    doc["allocation"] = {"front_end": 0.4, "adc_noise": 0.4}
    spec, sol, design = _limits(doc)
    c = sol.cases[0]
    assert c.limit_bits < c.adc_bits
    assert _failed(design) == set()


def test_at_an_snr_limit_the_bits_are_the_fewest_that_still_meet():
    # a 2 MHz, 10 Hz read-out: the SNR's limit (83.7 dB) no longer needs the 16 bits 98 dB
    # forced; the set's resolution is the fewest that meet at that SNR, and one fewer fails
    doc = _document("hrg-datasheet.yaml")
    doc["adc"]["sample_rate"] = "2 MHz"
    doc["readout"]["bandwidth"] = "10 Hz"
    spec, sol, design = _limits(doc)
    c = sol.cases[0]
    assert c.adc_bits == 16 and c.limit_bits < 16
    assert _failed(design) == set()
    d = copy.deepcopy(design)
    d["design"]["adc_bits"] -= 1
    with pytest.raises(gyrocalc.errors.SpecError, match="SNR"):   # that SNR at one bit fewer: no such ADC
        gyrocalc.check(d)


@pytest.mark.parametrize("name", ["hrg-datasheet.yaml", "hrg-error-budget.yaml"])
def test_the_printed_limits_typed_in_as_printed_still_hold(name):
    # each printed limit is rounded to the side that meets the target
    r = CliRunner().invoke(main, ["solve", str(CONFIGS / name), "--format", "table"], catch_exceptions=False)
    line = r.stdout.splitlines()[2]
    import re

    density = re.search(r"= ([0-9.]+) nV/√Hz", line).group(1)
    snr = re.search(r"ADC SNR ≥ ([0-9.]+) dBFS", line).group(1)
    bits = int(re.search(r"≥ (\d+) bits", line).group(1))
    doc = _document(name)
    doc["adc"]["snr"] = f"{snr} dB"
    terms = {}
    if "systematics" in doc:
        for row in re.finditer(r"^(gain_mismatch|offset|skew|phase_error|inl|aperture_jitter) +≤ ([0-9.]+) (\S+)",
                               r.stdout, re.M):
            terms[row.group(1)] = (float(row.group(2)), row.group(3))
    design = {"adc_bits": bits, "noise_density": f"{density} nV/sqrt(Hz)"}
    for t, (v, unit) in terms.items():
        text = f"{v} {unit}"
        if t == "offset":
            design[t] = {"channel_1": text, "channel_2": 0}
        elif t == "phase_error":
            design[t] = {"value": text, "quadrature": "1 %"}
        elif t == "gain_mismatch":
            design[t] = {"value": text, "calibrated_to": text}
        else:
            design[t] = text
    doc["design"] = design
    assert _failed(doc) == set()


def test_a_design_clipping_at_every_amplitude_is_refused(tmp_path):
    doc = _document("design-pass.yaml")
    doc["design"]["full_scale"] = "1e-300 V"
    p = tmp_path / "d.yaml"
    p.write_text(yaml.safe_dump(doc))
    r = CliRunner().invoke(main, ["check", str(p)])
    assert r.exit_code == 2 and "design.full_scale: the full scale (1e-300 V) is below the smallest signal" in r.stderr
