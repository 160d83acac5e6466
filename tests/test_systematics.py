"""The whole error budget: allocation, requirements, design checks per term, combination.

The contributors' formulas are pinned against the simulator in test_contributors.py; here
the budget built on them: hand-derived allocations, requirement -> design value -> check
round trips at the boundary for every term, and the combined judgement.
"""

import math

import numpy as np
import pytest

from gyrocalc.budget import solve
from gyrocalc.checks import check_design, design_from_mapping
from gyrocalc.errors import SpecError
from gyrocalc.spec import validate_spec
from gyrocalc.systematics import TERMS, allocate

BASE = {
    "target": {"angle_error": "0.01 deg"},
    "amplitude": {"min": "0.2 V", "max": "2 V"},
    "correlation": 0.2,
    "noise_floor": "-110 dB",
    "adc": {"full_scale": "2.5 V"},
    "sensor": {"frequency": "6 kHz"},
}
SIG = math.radians(0.01)


def _with(systematics, **extra):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    d["systematics"] = systematics
    d.update(extra)
    return d


def test_allocation_by_hand():
    spec = validate_spec(_with({"gain_mismatch": {}, "offset": {}}))
    b = allocate(spec, adc_bits=18)
    # half the variance: S* = sigma* / sqrt(2) = 1.234134e-4 rad; two terms, equal linear shares
    s_star = SIG / math.sqrt(2)
    assert b.systematic_rad == pytest.approx(s_star, rel=1e-12)
    assert b.noise_rad == pytest.approx(SIG / math.sqrt(2), rel=1e-12)
    gain, off = b.terms
    # (eps/2) sin 2a has worst case eps/2: eps <= 2 (S*/2) = S* = 123.4 ppm
    assert gain.requirement == pytest.approx(s_star, rel=1e-12)
    # |o| / A_min: o <= (S*/2) * 0.2 V = 12.34 uV
    assert off.requirement == pytest.approx(s_star / 2 * 0.2, rel=1e-12)
    assert b.not_budgeted == ("skew", "phase_error", "inl", "aperture_jitter")


def test_explicit_shares_and_the_rest_split_equally():
    spec = validate_spec(_with({"share": 0.3, "gain_mismatch": {"share": 0.6}, "offset": {}, "skew": {}}))
    b = allocate(spec)
    fr = {t.name: t.share_fraction for t in b.terms}
    assert fr == pytest.approx({"gain_mismatch": 0.6, "offset": 0.2, "skew": 0.2})
    assert b.systematic_rad == pytest.approx(SIG * math.sqrt(0.3), rel=1e-12)
    with pytest.raises(SpecError, match="add up to 1.2"):
        validate_spec(_with({"gain_mismatch": {"share": 0.6}, "offset": {"share": 0.6}}))


def test_spec_refusals():
    with pytest.raises(SpecError, match="quadrature"):
        validate_spec(_with({"phase_error": {}}))
    d = _with({"skew": {}})
    d.pop("sensor")
    with pytest.raises(SpecError, match="sensor.frequency"):
        validate_spec(d)
    with pytest.raises(SpecError, match="lists no term"):
        validate_spec(_with({"share": 0.5}))


def test_the_noise_gets_its_share_only():
    # dithered (2 LSB of ADC noise per sample): the noise's target is sigma* sqrt(1 - f)
    d = _with({"gain_mismatch": {}})
    d["adc"] = {"full_scale": "2.5 V", "transition_noise": "2 LSB"}
    sol = solve(validate_spec(d))
    assert sol.systematics.noise_rad == pytest.approx(SIG / math.sqrt(2), rel=1e-12)
    assert sol.cases[0].dithered and sol.cases[0].achieved_sigma_rad <= SIG / math.sqrt(2) * (1 + 1e-9)
    # a quiet front end and no ADC noise: the bits the quadrature rule would give are not
    # dithered, so the quantiser's own error adds linearly and the noise gets sigma* (1 - sqrt f)
    quiet = solve(validate_spec(_with({"gain_mismatch": {}}, noise_floor="-125 dB")))
    plain = solve(validate_spec({**BASE, "noise_floor": "-125 dB"}))
    assert quiet.systematics.noise_rad == pytest.approx(SIG * (1 - math.sqrt(0.5)), rel=1e-12)
    assert quiet.cases[0].achieved_sigma_rad <= SIG * (1 - math.sqrt(0.5)) * (1 + 1e-9)
    assert quiet.cases[0].adc_bits > plain.cases[0].adc_bits


def _design(spec_sys, design):
    d = _with(spec_sys)
    d["design"] = design
    return design_from_mapping(d)


# term -> (spec entry, design value at a given requirement r [SI])
ROUND_TRIPS = {
    "gain_mismatch": ({}, lambda r: r),
    "offset": ({}, lambda r: {"channel_1": r, "channel_2": 0.0}),
    "skew": ({}, lambda r: r),
    "phase_error": ({"quadrature": 0.01}, lambda r: {"value": r, "quadrature": 0.01}),
    "inl": ({}, lambda r: f"{r} LSB"),
    "aperture_jitter": ({}, lambda r: r),
}


@pytest.mark.parametrize("term", TERMS)
def test_requirement_to_design_to_check_at_the_boundary(term):
    entry, value_at = ROUND_TRIPS[term]
    spec_sys = {term: entry}
    spec = validate_spec(_with(spec_sys))
    req = {t.name: t for t in allocate(spec, adc_bits=18).terms}[term]
    assert math.isfinite(req.requirement) and req.requirement > 0
    for factor, passes in ((1.0, True), (1.01, False)):
        spec_d, design = _design(spec_sys, {"adc_bits": 18, term: value_at(req.requirement * factor)})
        rows = {c.name: c for c in check_design(spec_d, design).checks}
        assert rows[f"term_{term}"].passed is passes, (term, factor, rows[f"term_{term}"].message)


def test_a_term_not_in_the_spec_is_counted_but_not_budgeted():
    spec_d, design = _design({"gain_mismatch": {}}, {"adc_bits": 18, "skew": 1e-8})
    rows = {c.name: c for c in check_design(spec_d, design).checks}
    assert rows["term_skew"].passed and "not budgeted" in rows["term_skew"].message


def test_calibration_uses_the_residual():
    spec = validate_spec(_with({"gain_mismatch": {"calibrated": True}}))
    req = allocate(spec).terms[0].requirement
    spec_d, design = _design({"gain_mismatch": {"calibrated": True}},
                             {"adc_bits": 18, "gain_mismatch": {"value": "0.1 %", "calibrated_to": req * 0.5}})
    rows = {c.name: c for c in check_design(spec_d, design).checks}
    assert rows["term_gain_mismatch"].passed                 # 0.1 % raw would fail: 1000 ppm > 123 ppm
    assert rows["term_gain_mismatch"].value == pytest.approx(req * 0.5 / 1e-6, rel=1e-12)


def test_angle_error_is_judged_on_the_total():
    # an 18-bit ADC with -130 dBFS analog noise (0.4 LSB per sample: a quiet front end)
    # and per-sample ADC noise of 2 LSB (dithered); a 250 ppm gain mismatch
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    d["adc"] = {"full_scale": "2.5 V", "transition_noise": "2 LSB"}
    d["design"] = {"adc_bits": 18, "noise_floor": "-130 dB", "gain_mismatch": "250 ppm"}
    spec_d, design = design_from_mapping(d)
    with_gain = {c.name: c for c in check_design(spec_d, design).checks}["angle_error"]
    d["design"] = {"adc_bits": 18, "noise_floor": "-130 dB"}
    spec_0, design_0 = design_from_mapping(d)
    alone = {c.name: c for c in check_design(spec_0, design_0).checks}["angle_error"]
    # by hand: at each angle sqrt(((eps/2) sin 2a)^2 + var(a)), var from (13) with the
    # analog noise n (r = 0.2) and the independent q^2 = LSB^2 (1/12 + 4) per estimate
    lsb = 5 / 2**18
    n = 2.5 * 10 ** (-130 / 20)
    q2 = lsb**2 * (1 / 12 + 4)
    worst = 0.0
    for amp in np.geomspace(0.2, 2.0, 9):
        a = np.arange(4096) * 2 * np.pi / 4096
        u1, u2 = amp * np.sin(a), amp * np.cos(a)
        var = ((n * n + q2) * u2**2 + (n * n + q2) * u1**2 - 2 * 0.2 * n * n * u1 * u2) / amp**4
        worst = max(worst, float(np.max(np.sqrt((125e-6 * np.sin(2 * a)) ** 2 + var))))
    assert with_gain.value == pytest.approx(worst, rel=1e-9)
    assert with_gain.value > alone.value


def test_simulate_injects_the_design_terms_and_predicts_them(tmp_path):
    import json

    import yaml
    from click.testing import CliRunner

    from gyrocalc.cli import main

    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    d["adc"] = {"full_scale": "2.5 V", "transition_noise": "1.5 LSB"}
    d["design"] = {"adc_bits": 16, "noise_floor": "-110 dB", "gain_mismatch": "400 ppm",
                   "offset": {"channel_1": "20 uV", "channel_2": "-10 uV"}, "inl": "4 LSB"}
    p = tmp_path / "d.yaml"
    p.write_text(yaml.safe_dump(d))
    r = CliRunner().invoke(main, ["simulate", str(p), "--trials", "3000", "--angles", "24", "--amplitudes", "2",
                                  "--format", "json"])
    out = json.loads(r.stdout)
    assert r.exit_code == (1 if out["verdict"] == "misses" else 0), r.output  # the verdict's exit status
    assert out["systematics"] == ["gain_mismatch", "offset", "inl"]
    for row in out["amplitudes"]:
        # the systematic error dominates the noise here: the simulated RMS at the worst
        # angle and over all the angles agree with the prediction within 4 standard errors
        assert abs(row["worst_rms_rad"] - row["predicted_worst_rad"]) <= 4 * row["worst_rms_se_rad"]
        assert row["within_3_se"] >= 0.9
        assert row["predicted_worst_rad"] > 0.5 * 400e-6        # the gain term alone: (eps/2) sin 2a


def test_sweeping_the_share_equals_solve_at_each_point():
    from gyrocalc.sweep import sweep_from_document

    d = _with({"gain_mismatch": {}}, noise_floor="-105 dB")
    d["adc"] = {"full_scale": "2.5 V", "transition_noise": "1 LSB"}
    shares = [0.1, 0.5, 0.8]
    sw = sweep_from_document({**d, "sweep": {"systematics.share": shares}})
    rows = sw.evaluate()
    for i, f in enumerate(shares):
        d2 = _with({"share": f, "gain_mismatch": {}}, noise_floor="-105 dB")
        d2["adc"] = d["adc"]
        case = solve(validate_spec(d2)).cases[0]
        assert rows["adc_bits"][i] == case.adc_bits
        assert rows["achieved_sigma_rad"][i] == pytest.approx(case.achieved_sigma_rad, rel=1e-12)
