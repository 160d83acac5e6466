"""Gyro noise targets: angle random walk and rate noise density, the ARW rule, a noise
target beside an angle_error target, and the systematic terms under a noise target."""

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

from gyrocalc.budget import GYRO_KEYS, Requirements, solve
from gyrocalc.checks import check_design, design_from_mapping
from gyrocalc.errors import SpecError, UnitError
from gyrocalc.gyro import (
    allan_deviation,
    arw_from_sigma,
    gyro_figures,
    sigma_from_arw,
    target_sigma,
)
from gyrocalc.point import resolve
from gyrocalc.report import junit_xml
from gyrocalc.simulation import SimulateOptions, simulate
from gyrocalc.spec import validate_spec
from gyrocalc.systematics import allocate
from gyrocalc.units import parse_quantity

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
DEG = math.pi / 180.0
ARCSEC = DEG / 3600.0


def _config(name: str) -> dict:
    return yaml.safe_load((CONFIGS / name).read_text())


def _with_target(name: str, target: dict) -> dict:
    data = _config(name)
    data["target"] = target
    return data


# ---------------------------------------------------------------------------------------
# units


@pytest.mark.parametrize("text, si", [
    # 1 deg/sqrt(h) = (pi/180) rad / sqrt(3600 s) = pi / 180 / 60 rad/sqrt(s)
    ("1 deg/sqrt(h)", math.pi / 180 / 60),
    ("1 deg/√h", math.pi / 180 / 60),
    ("1 deg/rt(h)", math.pi / 180 / 60),
    ("0.005 °/sqrt(h)", 0.005 * math.pi / 180 / 60),
    # 60 arcsec/sqrt(h) = 1 arcmin/sqrt(h) = 1/60 deg/sqrt(h)
    ("60 arcsec/sqrt(h)", math.pi / 180 / 60 / 60),
    ("2 urad/sqrt(s)", 2e-6),
    ("3 rad/sqrt(s)", 3.0),
])
def test_arw_units_by_hand(text, si):
    assert parse_quantity(text, "arw") == pytest.approx(si, rel=1e-15)


@pytest.mark.parametrize("text, si", [
    ("1 deg/h/sqrt(Hz)", math.pi / 180 / 3600),
    ("1 deg/s/√Hz", math.pi / 180),
    ("2 rad/s/rtHz", 2.0),
    ("1 arcsec/h/sqrt(Hz)", math.pi / 180 / 3600 / 3600),
])
def test_rate_density_units_by_hand(text, si):
    assert parse_quantity(text, "rate_density") == pytest.approx(si, rel=1e-15)


def test_the_datasheet_rule_one_deg_per_h_per_root_hz_is_a_sixtieth_deg_per_root_h():
    # a rate density in rad/s/sqrt(Hz) is an ARW in rad/sqrt(s): 1/sqrt(Hz) = sqrt(s)
    assert parse_quantity("1 deg/h/sqrt(Hz)", "rate_density") == pytest.approx(
        parse_quantity(f"{1 / 60!r} deg/sqrt(h)", "arw"), rel=1e-15)


def test_the_arw_unit_refused_as_an_angle_names_it():
    with pytest.raises(UnitError, match=r"'deg/sqrt\(h\)' is a unit of angle random walk, expected an angle"):
        parse_quantity("0.01 deg/sqrt(h)", "angle")


# ---------------------------------------------------------------------------------------
# the ARW rule, derived


def test_arw_rule_by_hand():
    # N = 0.01 deg/sqrt(h) = 0.01 * 3600 arcsec / 60 sqrt(s) = 0.6 arcsec/sqrt(s); from
    # tau_min = 1 s: sigma = 0.6 / sqrt(3) arcsec = 0.34641 arcsec; from 4 s: twice that
    n = parse_quantity("0.01 deg/sqrt(h)", "arw")
    assert sigma_from_arw(n, 1.0) == pytest.approx(0.6 / math.sqrt(3) * ARCSEC, rel=1e-14)
    assert sigma_from_arw(n, 4.0) == pytest.approx(1.2 / math.sqrt(3) * ARCSEC, rel=1e-14)
    assert arw_from_sigma(sigma_from_arw(n, 4.0), 4.0) == pytest.approx(n, rel=1e-14)
    # at tau_min the white angle noise's ADEV sqrt(3) sigma / tau touches the ARW line N / sqrt(tau)
    s = sigma_from_arw(n, 4.0)
    assert allan_deviation(s, 4.0) == pytest.approx(n / math.sqrt(4.0), rel=1e-14)
    for tau in (8.0, 100.0, 1e4):
        assert allan_deviation(s, tau) < n / math.sqrt(tau)
    # a rate noise density is the same N
    assert target_sigma("rate_noise_density", "0.6 deg/h/sqrt(Hz)", tau_min_s=1.0) == pytest.approx(
        target_sigma("angle_random_walk", "0.01 deg/sqrt(h)", tau_min_s=1.0), rel=1e-14)


def _overlapping_adev(theta, m, tau0):
    """Overlapping Allan deviation of rate from angle samples at tau = m tau0."""
    d = theta[2 * m:] - 2.0 * theta[m:-m] + theta[:-2 * m]
    return math.sqrt(np.mean(d * d) / 2.0) / (m * tau0), (theta.size - 2 * m) // m


def test_the_arw_rule_on_simulated_white_angle_noise():
    # white angle estimates at f_e = 100 Hz with sigma from the rule for N and tau_min = 0.1 s
    f_e, tau_min = 100.0, 0.1
    tau0 = 1.0 / f_e
    n = parse_quantity("0.5 deg/sqrt(h)", "arw")
    sigma = float(sigma_from_arw(n, tau_min, estimate_rate_hz=f_e))
    rng = np.random.default_rng(952)
    theta = DEG * 3.0 * np.arange(200_000) * tau0 + rng.normal(0.0, sigma, 200_000)  # a constant rate drops out
    taus, adevs = [], []
    for m in (10, 30, 100, 300, 1000):
        adev, k = _overlapping_adev(theta, m, tau0)
        tau = m * tau0
        # the non-overlapping estimate's relative SE sqrt(35 / (36 K)) (tests/test_gyro.py) with
        # its K blocks bounds the overlapping one's: 4 SE
        se = math.sqrt(35.0 / (36.0 * k))
        assert adev == pytest.approx(math.sqrt(3) * sigma / tau, rel=4 * se)
        if m == 10:   # tau = tau_min: on the ARW line
            assert adev == pytest.approx(n / math.sqrt(tau), rel=4 * se)
        else:         # beyond: below it, by sqrt(tau_min / tau) <= 0.58
            assert adev * (1 - 4 * se) < n / math.sqrt(tau)
        taus.append(tau)
        adevs.append(adev)
    slope = np.polyfit(np.log(taus), np.log(adevs), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.05)     # white angle noise, not an ARW's -1/2


def test_gyro_figures_carry_the_arw_line_and_the_rate_density():
    f = gyro_figures(2 * ARCSEC, estimate_rate_hz=200.0, tau_s=1.0, frame="rotation", tau_min_s=4.0)
    sigma_rot = 2 * ARCSEC / (2 * 0.277)
    assert float(f.angle_random_walk_rad_per_sqrt_s) == pytest.approx(math.sqrt(3) * sigma_rot / 2.0, rel=1e-14)
    assert float(f.rate_noise_density_rad_per_s_per_sqrt_hz) == float(f.angle_random_walk_rad_per_sqrt_s)
    assert float(f.tau_min_s) == 4.0
    with pytest.raises(ValueError, match=r"tau_min must be at least one estimate interval"):
        gyro_figures(1e-5, estimate_rate_hz=200.0, tau_min_s=1e-3)


# ---------------------------------------------------------------------------------------
# the spec


def test_an_arw_target_solves_as_the_equivalent_angle_white_noise():
    arw = solve(validate_spec(_config("hrg-arw.yaml")))
    t = _config("hrg-arw.yaml")["target"]
    # 0.01 deg/sqrt(h) from tau_min = 1 s: Q = sigma = 0.6 / sqrt(3) arcsec (rotation)
    q = solve(validate_spec(_with_target("hrg-arw.yaml", {"angle_white_noise": f"{0.6 / math.sqrt(3)!r} arcsec",
                                                          "angle": t["angle"]})))
    assert [c.adc_bits for c in arw.cases] == [c.adc_bits for c in q.cases] and arw.cases[0].feasible
    assert arw.requirements.allowed_noise_v == pytest.approx(q.requirements.allowed_noise_v, rel=1e-12)
    assert arw.requirements.target_noise_sigma_rad == pytest.approx(0.6 / math.sqrt(3) * ARCSEC, rel=1e-12)
    # tau_min = 4 s: twice the sigma
    four = validate_spec(_with_target("hrg-arw.yaml", dict(t, tau_min="4 s")))
    assert four.noise_target_electrical_rad == pytest.approx(
        2 * validate_spec(_config("hrg-arw.yaml")).noise_target_electrical_rad, rel=1e-14)


def test_a_rate_noise_density_target_is_the_same_arw():
    t = _config("hrg-arw.yaml")["target"]
    rate = solve(validate_spec(_with_target("hrg-arw.yaml", {"rate_noise_density": "0.6 deg/h/sqrt(Hz)",
                                                             "angle": t["angle"]})))
    arw = solve(validate_spec(_config("hrg-arw.yaml")))
    assert rate.requirements.allowed_noise_v == pytest.approx(arw.requirements.allowed_noise_v, rel=1e-12)
    assert [c.adc_bits for c in rate.cases] == [c.adc_bits for c in arw.cases]


@pytest.mark.parametrize("target, message", [
    ({"angle_random_walk": "0.01 deg/sqrt(h)", "allan_deviation": {"value": "1 deg/h", "tau": "1 s"}},
     r"target.angle_random_walk: give one noise target beside angle_error: .*; got allan_deviation and "
     r"angle_random_walk"),
    ({"allan_deviation": {"value": "1 deg/h", "tau": "1 s"}, "tau_min": "2 s"},
     r"target.tau_min: an allan_deviation target keeps its own tau"),
    ({"angle_random_walk": "0.01 deg/sqrt(h)", "tau_min": "1 ms"},
     r"target.tau_min: tau_min must be at least one estimate interval 1/f_e = 0.0025 s"),
    ({"angle_random_walk": "0.01 deg/sqrt(h)", "level": "3 sigma"},
     r"target.level: an angle_random_walk target is a 1-sigma figure; the level belongs to target.angle_error"),
    ({"angle_random_walk": "0.01 deg"}, r"target.angle_random_walk: .*is a unit of angle"),
    ({}, r"give a target"),
])
def test_bad_noise_targets_are_refused(target, message):
    with pytest.raises(SpecError, match=message):
        validate_spec(_with_target("hrg-arw.yaml", target))


def test_a_level_is_allowed_beside_an_angle_error():
    spec = validate_spec(_with_target("hrg-error-budget.yaml", {
        "angle_error": "0.03 deg", "level": "3 sigma", "allan_deviation": {"value": "200 deg/h", "tau": "1 s"}}))
    assert spec.target.accuracy and spec.target.noise_kind == "allan_deviation"
    assert spec.target_sigma_rad == pytest.approx(0.01 * DEG, rel=1e-14)


# ---------------------------------------------------------------------------------------
# an angle_error beside a noise target; the systematic terms under a noise target


def _combined(adev_deg_h):
    return validate_spec(_with_target("hrg-error-budget.yaml", {
        "angle_error": "0.01 deg", "allan_deviation": {"value": f"{adev_deg_h} deg/h", "tau": "1 s"}}))


@pytest.mark.parametrize("adev_deg_h, decides", [(2.0, "allan_deviation"), (200.0, "angle_error")])
def test_combined_targets_the_tighter_decides(adev_deg_h, decides):
    spec = _combined(adev_deg_h)
    # angle_error 0.01 deg with half the variance to the terms: the noise's share 0.01 deg / sqrt(2);
    # the Allan target's sigma = ADEV tau / sqrt(3), ADEV in deg/s
    share = 0.01 * DEG / math.sqrt(2.0)
    noise = adev_deg_h / 3600.0 * DEG / math.sqrt(3.0)
    sigma = float(resolve(spec).target.sigma_rad)
    assert sigma == pytest.approx(min(share, noise), rel=1e-12)
    sol = solve(spec)
    assert sol.requirements.target_decided_by == decides
    # the terms are budgeted against the angle_error as alone
    alone = allocate(validate_spec(_config("hrg-error-budget.yaml")), adc_bits=16)
    both = allocate(spec, adc_bits=16)
    assert both.allocated and [t.requirement for t in both.terms] == pytest.approx(
        [t.requirement for t in alone.terms], rel=1e-12)


def test_systematic_terms_are_not_allocated_against_a_noise_target():
    # ADEV(1 s) = sqrt(3) * 0.01 deg/s: sigma = 0.01 deg, the whole of it for the noise
    spec = validate_spec(_with_target("hrg-error-budget.yaml", {
        "allan_deviation": {"value": f"{math.sqrt(3) * 0.01 * 3600!r} deg/h", "tau": "1 s"}}))
    assert float(resolve(spec).target.sigma_rad) == pytest.approx(0.01 * DEG, rel=1e-12)
    b = allocate(spec, adc_bits=16)
    assert not b.allocated and b.terms == () and b.share == 0.0
    eff = {e.name: e for e in b.effects}
    assert set(eff) == {"gain_mismatch", "offset", "skew", "phase_error", "inl", "aperture_jitter"}
    # gain mismatch e = (eps / 2) sin 2 alpha: at 1 ppm a peak 0.5e-6 rad, slope eps cos 2 alpha: 1e-6
    assert eff["gain_mismatch"].angle_error_rad == pytest.approx(0.5e-6, rel=1e-12)
    assert eff["gain_mismatch"].scale_factor == pytest.approx(1e-6, rel=1e-5)
    # offset e = o cos(alpha) / A: 1 uV at A_min G = 20 mV x 10 = 0.2 V: 5e-6 rad, slope the same
    assert eff["offset"].angle_error_rad == pytest.approx(5e-6, rel=1e-9)
    assert eff["offset"].scale_factor == pytest.approx(5e-6, rel=1e-5)
    assert eff["aperture_jitter"].random and math.isnan(eff["aperture_jitter"].scale_factor)
    d = solve(spec).as_dict()["systematics"]
    assert d["allocated"] is False and d["terms"] == [] and {e["name"] for e in d["effects"]} == set(eff)


# ---------------------------------------------------------------------------------------
# what solve, check and simulate report


def test_solve_reports_every_form_of_the_noise_target():
    sol = solve(validate_spec(_config("hrg-arw.yaml")))
    r = sol.requirements
    n = parse_quantity("0.01 deg/sqrt(h)", "arw")
    sigma = 0.6 / math.sqrt(3) * ARCSEC                       # rotation, per estimate
    assert r.target_noise_kind == "angle_random_walk" and r.target_frame == "rotation"
    assert r.target_angle_random_walk_rad_per_sqrt_s == pytest.approx(n, rel=1e-12)
    assert r.target_rate_noise_density_rad_per_s_per_sqrt_hz == pytest.approx(n, rel=1e-12)
    assert r.target_angle_white_noise_rad == pytest.approx(sigma, rel=1e-12)
    assert r.target_allan_deviation_rad_per_s == pytest.approx(math.sqrt(3) * sigma / 1.0, rel=1e-12)
    assert r.target_angle_noise_density_rad_per_sqrt_hz == pytest.approx(sigma * math.sqrt(2 / 400.0), rel=1e-12)
    c = sol.cases[0]
    assert c.achieved_angle_random_walk_rad_per_sqrt_s == pytest.approx(
        math.sqrt(3) * c.achieved_sigma_rad / (2 * 0.277), rel=1e-12)
    d = sol.as_dict()
    assert list(d["requirements"])[-6:] == ["target_noise_kind", "target_decided_by", "target_noise_sigma_rad",
                                            "tau_min_s", "target_angle_random_walk_rad_per_sqrt_s",
                                            "target_rate_noise_density_rad_per_s_per_sqrt_hz"]
    assert list(d["requirements"]) == [f for f in Requirements.__dataclass_fields__]
    assert GYRO_KEYS[-2:] == ("achieved_angle_random_walk_rad_per_sqrt_s",
                              "achieved_rate_noise_density_rad_per_s_per_sqrt_hz")
    assert all(k in d["cases"][0] for k in GYRO_KEYS)


def _design(target: dict, terms: bool) -> tuple:
    data = _config("design-error-budget.yaml")
    data["target"] = target
    if not terms:
        data["design"] = {k: v for k, v in data["design"].items() if k in ("adc_bits", "noise_density")}
    else:   # the static terms only: the noise target's check is then the noise alone
        data["design"].pop("aperture_jitter")
    return design_from_mapping(data)


def test_check_reports_a_noise_target_in_its_own_unit_on_the_noise_alone():
    # the noise alone, as the angle_error check states it for a design without terms
    spec, design = _design({"angle_error": "0.01 deg"}, terms=False)
    noise = next(c for c in check_design(spec, design).checks if c.name == "angle_error").value   # [rad] el.
    target = {"allan_deviation": {"value": "10 deg/h", "tau": "1 s"}, "angle": "rotation"}
    spec, design = _design(target, terms=True)
    rep = check_design(spec, design, source="d.yaml")
    c = {c.name: c for c in rep.checks}
    assert "angle_error" not in c
    # ADEV(1 s) = sqrt(3) sigma_rot / 1 s in deg/h, sigma_rot = sigma_el / (n K)
    assert c["allan_deviation"].unit == "deg/h" and c["allan_deviation"].limit == pytest.approx(10.0, rel=1e-12)
    assert c["allan_deviation"].value == pytest.approx(
        math.degrees(math.sqrt(3) * noise / (2 * 0.277)) * 3600, rel=1e-9)
    # the static terms are reported, and pass
    for t in ("term_gain_mismatch", "term_offset", "term_skew", "term_phase_error", "term_inl"):
        assert c[t].passed and "not allocated against the allan deviation target" in c[t].message
    assert "scale-factor error up to 40 ppm" in c["term_gain_mismatch"].message    # eps cos 2 alpha: 40 ppm
    root = ET.fromstring(junit_xml([rep]))
    case = next(tc for tc in root.iter("testcase") if tc.get("name") == "allan_deviation")
    assert "deg/h" in case.find("system-out").text


def test_check_with_both_targets_has_both_checks():
    spec, design = _design({"angle_error": "0.01 deg", "angle_white_noise": "1 arcsec"}, terms=True)
    c = {c.name: c for c in check_design(spec, design).checks}
    assert c["angle_white_noise"].unit == "arcsec" and c["angle_white_noise"].limit == pytest.approx(1.0)
    assert "angle_error" in c and "term_gain_mismatch" in c
    assert c["term_gain_mismatch"].limit < math.inf       # allocated against the angle_error


def _simulate(target: dict):
    # a quick read-out: 12 bits behind a -80 dBFS front end, about 670 arcsec worst case
    data = _config("design-pass.yaml")
    data["target"] = target
    data["noise_floor"] = "-80 dB"
    data["design"].update(adc_bits=12, noise_floor="-80 dB")
    spec, design = design_from_mapping(data)
    return simulate(spec, design, SimulateOptions(angles=4, trials=200), source="d.yaml")


def test_simulate_reports_the_noise_target_in_its_own_unit():
    acc = _simulate({"angle_error": "0.01 deg"})
    q = _simulate({"angle_white_noise": "0.01 deg"})
    assert q.noise_target == "angle_white_noise" and q.noise_target_unit == "arcsec" and q.accuracy_verdict is None
    assert q.noise_target_value == pytest.approx(36.0, rel=1e-12)
    # the same run (same seed): the worst case, as Q in arcsec
    assert q.achieved_noise_value == pytest.approx(math.degrees(acc.achieved_angle_error_rad) * 3600, rel=1e-12)
    assert q.verdict == q.noise_verdict == acc.verdict


def test_simulate_with_both_targets_gives_a_verdict_on_each():
    both = _simulate({"angle_error": "0.25 deg", "angle_white_noise": "0.1 deg"})
    assert both.accuracy_verdict == "meets" and both.noise_verdict == "misses" and both.verdict == "misses"
