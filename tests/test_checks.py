"""gyrocalc check: forward evaluation of designs, exit codes, JUnit XML."""

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from click.testing import CliRunner

from gyrocalc.budget import solve
from gyrocalc.checks import CHECKS, check_design, design_from_mapping, load_design
from gyrocalc.cli import main
from gyrocalc.errors import SpecError

ROOT = Path(__file__).resolve().parent.parent
PASS = ROOT / "configs" / "design-pass.yaml"
FAIL = ROOT / "configs" / "design-fail.yaml"

SPEC = {
    "target": {"angle_error": "0.01 deg"},
    "amplitude": {"min": "200 mV", "max": "2 V"},
    "noise_floor": "-100 dB",
    "correlation": 0.2,
    "adc": {"full_scale": "2.5 V"},
    "front_end": {"bandwidth": "100 Hz"},
}


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def checks_of(report):
    return {c.name: c for c in report.checks}


def test_round_trip_with_solve():
    """solve's bits meet the target at its noise floor and one bit fewer does not."""
    sol = solve(design_from_mapping({**SPEC, "design": {"adc_bits": 1}})[0])
    case = sol.cases[0]
    assert case.feasible and case.adc_bits == 17
    for bits, ok in ((case.adc_bits, True), (case.adc_bits - 1, False)):
        spec, design = design_from_mapping({**SPEC, "design": {"adc_bits": bits, "noise_floor": "-100 dB"}})
        c = checks_of(check_design(spec, design))["angle_error"]
        assert c.passed is ok
        if ok:
            assert c.value == pytest.approx(case.achieved_angle_error_rad, rel=1e-12)


def test_design_pass():
    spec, design = load_design(PASS)
    rep = check_design(spec, design, source=str(PASS))
    assert rep.passed and [c.name for c in rep.checks] == list(CHECKS)
    a = checks_of(rep)["angle_error"]
    assert a.limit == pytest.approx(math.radians(0.01) / 10 ** (1 / 20))  # 1 dB margin
    assert a.margin_db == pytest.approx(20 * math.log10(a.limit / a.value))


def test_design_fail_fails_the_right_checks():
    rep = check_design(*load_design(FAIL))
    assert not rep.passed
    failed = {c.name for c in rep.checks if not c.passed}
    assert failed == {"angle_error"}
    a = checks_of(rep)["angle_error"]
    # 2 uV/sqrt(Hz) * sqrt(100 Hz) = 20 uV = 0.066 LSB of 14 bits over +-2.5 V: undithered.
    # LSB/sqrt(12) would say sqrt(q^2 + 1.2 n^2)/A = 4.539e-4 rad; the real quantiser is
    # worse, and a seeded simulation at its worst angle agrees with the check's value
    assert a.value > 1.5 * 4.539e-4
    assert "does not dither" in a.message
    from gyrocalc.montecarlo import simulate_readout
    from gyrocalc.quantiser import search_worst_angle

    alpha, _, _ = search_worst_angle(0.2, noise_v=20e-6, correlation=0.2, adc_bits=14, full_scale_v=2.5)
    res = simulate_readout(0.2, alpha, noise_v=20e-6, correlation=0.2, adc_bits=14, full_scale_v=2.5,
                           trials=20_000, seed=5)
    assert abs(float(res.rms_rad[0, 0]) - a.value) <= 4.5 * float(res.rms_se_rad[0, 0]) + 2e-3 * a.value


def test_undithered_design_is_judged_on_its_real_error():
    """The baseline at -110 dBFS (0.21 LSB of noise per sample with 17 bits): 17 bits pass
    with a note that the quantiser is not dithered, 16 bits fail (LSB/sqrt(12) would have
    passed them: sqrt(q^2 + 1.2 n^2)/A = 1.18e-4 rad < 1.745e-4)."""
    for bits, ok in ((17, True), (16, False)):
        spec, design = design_from_mapping({**SPEC, "design": {"adc_bits": bits, "noise_floor": "-110 dB"}})
        a = checks_of(check_design(spec, design))["angle_error"]
        assert a.passed is ok
        assert "does not dither" in a.message


def test_noise_density_equals_noise_floor():
    """5 uV/sqrt(Hz) over 100 Hz with gain 2 is 100 uV at the ADC = -88 dB re 2.5 V."""
    base = {**SPEC, "front_end": {"bandwidth": "100 Hz", "gain": 1},
            "amplitude": {"min": "200 mV", "max": "1 V"}}          # G A_max = 2 V within the 2.5 V full scale
    a = check_design(*design_from_mapping({**base, "design": {"adc_bits": 16, "noise_density": "5 uV/sqrt(Hz)",
                                                               "gain": 2}}))
    nf = 20 * math.log10(100e-6 / 2.5)
    b = check_design(*design_from_mapping({**base, "design": {"adc_bits": 16, "noise_floor": nf, "gain": 2}}))
    assert a.noise_v == pytest.approx(100e-6) and b.noise_v == pytest.approx(100e-6)
    assert checks_of(a)["angle_error"].value == pytest.approx(checks_of(b)["angle_error"].value)


def test_clipping_counts_noise_headroom():
    spec, design = design_from_mapping({**SPEC, "design": {"adc_bits": 16, "noise_floor": "-60 dB",
                                                           "full_scale": "2.005 V"}})
    c = checks_of(check_design(spec, design))["clipping"]
    # G A_max + 4.5 n = 2 V + 4.5 * 2.005 mV > 2.005 V (but 2 V alone fits)
    assert not c.passed and c.value == pytest.approx(2 + 4.5 * 2.005e-3)


def test_linear_model_fails_at_low_snr_and_exact_is_used():
    spec, design = design_from_mapping({**SPEC, "target": {"angle_error": "20 deg"},
                                        "amplitude": {"min": "5 mV", "max": "2 V"},
                                        "design": {"adc_bits": 16, "noise_floor": "-60 dB"}})
    rep = check_design(spec, design)
    lin, ang = checks_of(rep)["linear_model"], checks_of(rep)["angle_error"]
    assert not lin.passed and lin.value > 1
    assert "exact statistics" in ang.message and rep.method == "exact"


@pytest.mark.parametrize("design, match", [
    ({"adc_bits": 16, "noise_flor": "-100 dB"}, r"d\.yaml:\d+: design\.noise_flor: unknown key; did you mean 'noise_floor'\?"),
    ({"noise_floor": "-100 dB"}, r"design\.adc_bits: required key is missing"),
    ({"adc_bits": 0}, r"design\.adc_bits: expected a whole number >= 1, got 0"),
    ({"adc_bits": 16, "noise_floor": "-100 mV"}, r"design\.noise_floor: 'mV' is a unit of voltage"),
    ({"adc_bits": 16, "noise_floor": "-100 dB", "noise_density": "1 nV/sqrt(Hz)"}, r"design\.noise_density: give noise_floor or noise_density, not both"),
    ({"adc_bits": 16, "margin": "-1 dB"}, r"design\.margin: must be 0 dB or more"),
])
def test_bad_design_block(tmp_path, design, match):
    import yaml

    p = tmp_path / "d.yaml"
    p.write_text(yaml.safe_dump({**SPEC, "design": design}, sort_keys=False))
    with pytest.raises(SpecError, match=match):
        load_design(p)
    r = run("check", p)
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and r.stderr.count("\n") == 1


def test_density_needs_bandwidth(tmp_path):
    data = {**SPEC, "front_end": {"gain": 1}, "design": {"adc_bits": 16, "noise_density": "1 nV/sqrt(Hz)"}}
    with pytest.raises(SpecError, match=r"design\.noise_density: a noise density needs the read-out timing .* "
                                        r"or front_end\.bandwidth"):
        design_from_mapping(data)


def test_cli_exit_codes_and_json():
    assert run("check", PASS).exit_code == 0
    r = run("check", FAIL, "--format", "json")
    assert r.exit_code == 1
    d = json.loads(r.stdout)
    assert d["passed"] is False
    checks = {c["name"]: c for c in d["designs"][0]["checks"]}
    assert list(checks) == list(CHECKS)
    assert not checks["angle_error"]["passed"] and checks["clipping"]["passed"]
    assert set(checks["angle_error"]) == {"name", "passed", "value", "limit", "margin_db", "unit", "message"}


def test_several_files_and_junit_xml(tmp_path):
    xml = tmp_path / "report.xml"
    r = run("check", PASS, FAIL, "--junit-xml", xml)
    assert r.exit_code == 1
    assert "PASS" in r.stdout and "FAIL" in r.stdout and "1 of 2 designs pass" in r.stdout
    root = ET.parse(xml).getroot()
    assert root.tag == "testsuites" and root.get("tests") == "6" and root.get("failures") == "1"
    suites = root.findall("testsuite")
    assert [s.get("name") for s in suites] == [str(PASS), str(FAIL)]
    assert [len(s.findall("testcase")) for s in suites] == [3, 3]
    assert suites[0].findall(".//failure") == []
    failures = {tc.get("name"): tc.find("failure") for tc in suites[1].findall("testcase")
                if tc.find("failure") is not None}
    assert set(failures) == {"angle_error"}
    msg = failures["angle_error"].get("message")
    rep = check_design(*load_design(FAIL))
    a = checks_of(rep)["angle_error"]
    import re

    shown = re.search(r"value (\S+) rad", msg)
    assert shown and float(shown.group(1)) == pytest.approx(a.value, rel=1e-5)      # 6 significant digits
    assert "limit 0.000174533 rad" in msg and f"margin {a.margin_db:.2f} dB" in msg
    assert not list(tmp_path.glob(".*"))


def test_bad_file_among_several_is_exit_2(tmp_path):
    r = run("check", PASS, tmp_path / "missing.yaml")
    assert r.exit_code == 2 and "no such file" in r.stderr
