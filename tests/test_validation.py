"""One validation for every value: spec, --set, sweep values, the design block and the
Python API check a value alike; YAML 1.1 surprises and non-ASCII digits are refused;
semantic refusals of inputs no read-out has (issue 21, item 4 and 6)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import gyrocalc
from gyrocalc.checks import check_design, design_from_document
from gyrocalc.cli import main
from gyrocalc.errors import SpecError, UnitError
from gyrocalc.spec import load_spec, parse_value, validate_spec
from gyrocalc.sweep import sweep_from_document
from gyrocalc.units import parse_level, parse_quantity

from conftest import CONFIGS

BASELINE = str(CONFIGS / "hrg-baseline.yaml")

SPEC = {
    "target": {"angle_error": "0.01 deg"},
    "amplitude": {"min": "200 mV", "max": "2 V"},
    "noise_floor": "-100 dB",
    "correlation": 0.2,
    "adc": {"full_scale": "2.5 V"},
    "front_end": {"gain": 1, "bandwidth": "100 Hz"},
}


def run(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input)


def one_line_error(r, *parts):
    """Exit 2 with exactly one `error:` line on stderr that contains ``parts``."""
    assert r.exit_code == 2, (r.stdout, r.stderr)
    err = r.stderr
    assert err.startswith("error: ") and err.count("\n") == 1, err
    for p in parts:
        assert p in err, err
    return err


# ---------------------------------------------------------------------------------------
# YAML 1.1 numbers that do not read as they look


@pytest.mark.parametrize("text,message", [
    ("010", r"sensor.mode_number: write 10, got 010 \(a leading zero made YAML 1.1 read it as the octal number 8\)"),
    ("-07", r"sensor.mode_number: write -7, got -07"),
    ("1:30", r"sensor.mode_number: write the number itself, got 1:30 \(YAML 1.1 reads it as the base-60 number 90\)"),
    ("1:30.0", r"sensor.mode_number: write the number itself, got 1:30.0 \(YAML 1.1 reads it as the base-60 "
               r"number 90.0\)"),
])
def test_leading_zero_and_sexagesimal_integers_are_refused_with_a_hint(tmp_path, text, message):
    p = tmp_path / "s.yaml"
    p.write_text(Path(BASELINE).read_text() + f"sensor:\n  mode_number: {text}\n")
    with pytest.raises(SpecError, match=rf"s.yaml:\d+: {message}"):
        load_spec(p)


def test_leading_zero_in_set_is_refused_and_plain_forms_still_read():
    r = run("solve", BASELINE, "--set", "sensor.mode_number=010")
    one_line_error(r, "error: --set sensor.mode_number=010: sensor.mode_number: write 10, got 010")
    assert parse_value("0") == 0 and parse_value("10") == 10 and parse_value("0x10") == 16
    assert parse_value("0.25") == 0.25 and parse_value("010.5") == 10.5
    assert parse_value("'010'") == "010"                   # quoted: text, as written


# ---------------------------------------------------------------------------------------
# only ASCII digits are numbers


@pytest.mark.parametrize("text", ["１０ mV", "١٠ mV", "۱۰ mV", "१० mV", "10 mV".replace("1", "𝟏")])
def test_non_ascii_digits_are_not_numbers_in_quantities(text):
    with pytest.raises(UnitError, match="only the ASCII digits 0-9 make a number"):
        parse_quantity(text, "amplitude")
    assert parse_quantity("10 mV", "amplitude") == pytest.approx(0.01)


@pytest.mark.parametrize("text", ["０.９", "３ sigma", "٣ sigma"])
def test_non_ascii_digits_are_not_numbers_in_levels(text):
    with pytest.raises(UnitError, match="only the ASCII digits 0-9 make a number"):
        parse_level(text)
    assert parse_level("3 sigma").k == 3.0


def test_non_ascii_digits_in_a_spec_file_and_in_set_are_refused(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(Path(BASELINE).read_text().replace("min: 200 mV", "min: ２００ mV"), encoding="utf-8")
    with pytest.raises(SpecError, match=r"amplitude.min: only the ASCII digits 0-9 make a number.*got '２００ mV'"):
        load_spec(p)
    r = run("solve", BASELINE, "--set", "correlation=０.２")
    one_line_error(r, "correlation: expected a number, got '０.２'")
    r = run("solve", BASELINE, "--set", "sensor.mode_number=１２")
    one_line_error(r, "sensor.mode_number: expected a whole number >= 1, got '１２'")


# ---------------------------------------------------------------------------------------
# numpy scalars and arrays in a spec given as a mapping


def test_numpy_scalars_and_arrays_are_accepted_where_numbers_and_lists_go():
    plain = validate_spec({**SPEC, "noise_floor": [-90.0, -100.0], "sensor": {"mode_number": 2}})
    spec = validate_spec({**SPEC, "noise_floor": np.array([-90.0, -100.0]), "correlation": np.float32(0.2),
                          "sensor": {"mode_number": np.int64(2), "angular_gain": np.float64(0.277)},
                          "front_end": {"gain": np.int32(1), "bandwidth": "100 Hz"}})
    assert spec.noise_floor == plain.noise_floor
    assert spec.correlation == pytest.approx(0.2) and spec.sensor.mode_number == 2
    sol = gyrocalc.solve({**SPEC, "noise_floor": np.linspace(-90, -100, 3)})
    assert [c.noise_floor_db for c in sol.cases] == pytest.approx([-90, -95, -100])


def test_bad_numpy_values_raise_spec_error():
    with pytest.raises(SpecError, match=r"correlation: must satisfy -1 < r < 1, got 1.5"):
        validate_spec({**SPEC, "correlation": np.float64(1.5)})
    with pytest.raises(SpecError, match=r"noise_floor\[1\]: a noise floor in dBFS must be 0 dB or below, got 5 dB"):
        validate_spec({**SPEC, "noise_floor": np.array([-90.0, 5.0])})
    with pytest.raises(SpecError, match=r"sensor.mode_number: must be at most 100"):
        validate_spec({**SPEC, "sensor": {"mode_number": np.int64(1000)}})
    with pytest.raises(ValueError):                          # SpecError is a ValueError
        validate_spec({**SPEC, "correlation": np.float64(np.nan)})


# ---------------------------------------------------------------------------------------
# a full scale below the signal


def test_full_scale_below_the_signal_is_refused():
    msg = (r"adc.full_scale: adc.full_scale \(2.5 V\) is below the largest signal at the ADC, front_end.gain x "
           r"amplitude.max = 2 x 2 V = 4 V: the signal.s peaks would clip at the largest amplitude.*got 2.5 V")
    with pytest.raises(SpecError, match=msg):
        validate_spec({**SPEC, "front_end": {"gain": 2, "bandwidth": "100 Hz"}})
    validate_spec({**SPEC, "adc": {"full_scale": "2 V"}})    # the signal at full scale: accepted


def test_a_clipping_design_fails_its_check_rather_than_being_refused():
    """check judges a design whose gain makes the signal clip (exit 1, the clipping check
    fails): refusing it as bad input (exit 2) would turn a design failure into an input
    error in CI."""
    design = Path(__file__).parent.parent / "configs" / "design-pass.yaml"
    r = CliRunner().invoke(main, ["check", str(design), "--set", "design.gain=1.3", "--format", "json"])
    assert r.exit_code == 1, r.output
    import json

    checks = {c["name"]: c for c in json.loads(r.stdout)["designs"][0]["checks"]}
    assert checks["clipping"]["passed"] is False


@pytest.mark.parametrize("override,key,value", [("adc.full_scale=1 V", "adc.full_scale", "1 V"),
                                                ("amplitude.max=3 V", "amplitude.max", "3 V"),
                                                ("amplitude.max=1e300", "amplitude.max", "1e+300 V")])
def test_full_scale_below_the_signal_names_the_key_set_on_the_command_line(override, key, value):
    r = run("solve", BASELINE, "--set", override)
    one_line_error(r, f"error: --set {override}: {key}: adc.full_scale (", "is below the largest signal at the ADC",
                   f"got {value}")
    one_line_error(run("solve", BASELINE, "--gain", "2"), "error: --gain: front_end.gain: ", "= 2 x 2 V = 4 V",
                   "got 2")


# ---------------------------------------------------------------------------------------
# a sweep's values: every value, the key's own check, the rules across keys


def _sweep(block: dict, spec: dict = SPEC):
    return sweep_from_document({**copy.deepcopy(spec), "sweep": block})


@pytest.mark.parametrize("key,values,message", [
    ("front_end.gain", [1, 1e300, 2], r"sweep.front_end.gain\[1\]: must be between 1e-06 and 1e\+06 V/V .*got 1e\+300$"),
    ("adc.enob_loss", [0, 40, 1], r"sweep.adc.enob_loss\[1\]: must be below 32 .*got 40$"),
    ("sensor.mode_number", [2, 100000, 3], r"sweep.sensor.mode_number\[1\]: must be at most 100 .*got 100000$"),
    ("adc.samples_per_estimate", [1, 10**12, 2],
     r"sweep.adc.samples_per_estimate\[1\]: must be at most 1e\+09 .*got 1000000000000$"),
    ("channel_noise_ratio", [1, 1e7], r"sweep.channel_noise_ratio\[1\]: must be between 1e-6 and 1e6 .*got 10000000$"),
    ("systematics.share", [0.5, 1.0], r"sweep.systematics.share\[1\]: must be a fraction between 0 and 1"),
    ("readout.carrier_phase", ["0 deg", "900 deg"], r"sweep.readout.carrier_phase\[1\]: must be within \+-720 deg"),
])
def test_a_swept_middle_value_gets_the_keys_own_check(key, values, message):
    with pytest.raises(SpecError, match=message):
        _sweep({key: values})


def test_the_same_message_as_the_key_in_a_spec():
    with pytest.raises(SpecError) as in_spec:
        validate_spec({**SPEC, "front_end": {"gain": 1e300}})
    with pytest.raises(SpecError) as in_sweep:
        _sweep({"front_end.gain": [1, 1e300]})
    assert in_sweep.value.message == in_spec.value.message
    assert in_sweep.value.key == "sweep.front_end.gain[1]"


@pytest.mark.parametrize("block,message", [
    ({"front_end.gain": {"from": 1, "to": 1e300, "num": 5, "scale": "log"}},
     r"sweep.front_end.gain: must be between 1e-06 and 1e\+06 V/V .*got 1e\+300 \(value 5 of 5\)"),
    ({"sensor.mode_number": {"from": 2, "to": 100000, "num": 3}},
     r"sweep.sensor.mode_number: must be at most 100 .*got 100000 \(value 3 of 3\)"),
    ({"adc.enob_loss": {"from": 40, "to": 0, "step": 10}}, r"sweep.adc.enob_loss: must be below 32 .*\(value 1 of 5\)"),
    ({"amplitude.min": {"from": "1e-320 V", "to": "1 mV", "num": 3}}, r"sweep.amplitude.min.from: is subnormal"),
])
def test_every_value_of_a_range_is_checked(block, message):
    with pytest.raises(SpecError, match=message):
        _sweep(block)


def test_a_200_degree_target_in_the_middle_of_a_list_is_refused():
    with pytest.raises(SpecError, match=r"target.angle_error: must be below 180 deg .*got 200 deg "
                                        r"\(at the sweep point target.angle_error = 200 deg\)"):
        _sweep({"target.angle_error": ["0.01 deg", "200 deg", "0.02 deg"]})


def test_rules_across_keys_hold_at_every_corner_of_a_grid():
    # first point (1.2, 2 V) and last point (1, 2.2 V) fit the 2.5 V full scale; the
    # corner (1.2, 2.2 V) puts 2.64 V on the ADC
    block = {"front_end.gain": [1.2, 1], "amplitude.max": ["2 V", "2.2 V"]}
    with pytest.raises(SpecError, match=r"adc.full_scale: adc.full_scale \(2.5 V\) is below the largest signal at the "
                                        r"ADC, front_end.gain x amplitude.max = 1.2 x 2.2 V = 2.64 V.*\(at the sweep point front_end.gain "
                                        r"= 1.2, amplitude.max = 2.2 V\)"):
        _sweep(block)
    sw = _sweep({"front_end.gain": [1.1, 1], "amplitude.max": ["2 V", "2.2 V"]})    # 2.42 V: fits
    assert sw.size == 4
    # the electrical target n K psi* of a rotation target: largest at the largest n and psi*
    rot = {**SPEC, "target": {"angle_error": "10 deg", "angle": "rotation"}}
    with pytest.raises(SpecError, match=r"the electrical target per estimate must be below 180 deg"):
        _sweep({"sensor.mode_number": [40, 2], "target.angle_error": ["1 deg", "20 deg"]}, rot)


def test_rules_across_keys_hold_at_every_extreme_of_a_zip_sweep():
    block = {"mode": "zip", "sensor.angular_gain": [0.3, 5, 0.2], "correlation": [0, 0.1, 0.2]}
    with pytest.raises(SpecError, match=r"sensor.angular_gain: Bryan's factor is at most 1 .*got 5 "
                                        r"\(at the sweep point sensor.angular_gain = 5, correlation = 0.1\)"):
        _sweep(block)
    # zip pairs amplitude.min < amplitude.max point by point: not a grid's corners
    sw = _sweep({"mode": "zip", "amplitude.min": ["0.1 V", "1 V"], "amplitude.max": ["0.5 V", "2 V"]})
    assert sw.size == 2


def test_a_sweep_of_a_huge_m_is_refused_before_any_work():
    with pytest.raises(SpecError, match=r"sweep.adc.samples_per_estimate: must be at most 1e\+09"):
        _sweep({"adc.samples_per_estimate": {"from": 1, "to": 1e12, "num": 2}})


# ---------------------------------------------------------------------------------------
# the design block: the spec's checks for the keys it stands for, and refusals of parts
# no read-out has


def _design(design: dict, spec: dict = SPEC):
    return design_from_document({**copy.deepcopy(spec), "design": {"adc_bits": 18, **design}})


@pytest.mark.parametrize("design,message", [
    ({"gain": 1e300}, r"design.gain: must be between 1e-06 and 1e\+06 V/V .*got 1e\+300"),
    ({"gain": 1e-9}, r"design.gain: must be between 1e-06 and 1e\+06 V/V"),
    ({"noise_floor": "5 dB"}, r"design.noise_floor: a noise floor in dBFS must be 0 dB or below, got 5 dB"),
    ({"adc_bits": 40}, r"design.adc_bits: must be at most 32 \(no ADC has more bits\), got 40"),
    ({"noise_density": "1e400 V/sqrt(Hz)"}, r"design.noise_density: is beyond the float range"),
])
def test_design_keys_take_the_spec_keys_checks(design, message):
    with pytest.raises(SpecError, match=message):
        _design(design)


def test_design_gain_has_the_message_of_front_end_gain():
    with pytest.raises(SpecError) as in_spec:
        validate_spec({**SPEC, "front_end": {"gain": 1e300}})
    with pytest.raises(SpecError) as in_design:
        _design({"gain": 1e300})
    assert in_design.value.message == in_spec.value.message and in_design.value.key == "design.gain"


@pytest.mark.parametrize("design,message", [
    ({"gain_mismatch": "-100 %"}, r"design.gain_mismatch: value: a gain mismatch must be above -100 %"),
    ({"gain_mismatch": "-200 %"}, r"design.gain_mismatch: value: a gain mismatch must be above -100 %.*got '-200 %'"),
    ({"gain_mismatch": "150 %"}, r"and at most \+100 %, got '150 %'"),
    ({"gain_mismatch": {"value": "1 %", "calibrated_to": "-100 %"}}, r"calibrated_to: a gain mismatch must be above"),
    ({"phase_error": {"value": "1 mrad", "quadrature": "-5 %"}},
     r"design.phase_error: quadrature: must be a ratio between 0 and 1 such as '1 %', got '-5 %'"),
    ({"phase_error": {"value": "1 mrad", "quadrature": "200 %"}}, r"quadrature: must be a ratio between 0 and 1"),
    ({"gain_mismatch": {"value": "100 ppm", "calibrated_to": "200 ppm"}},
     r"design.gain_mismatch: calibrated_to: the residual after calibration \(200 ppm\) must not exceed the value "
     r"it calibrates \(100 ppm\)"),
    ({"inl": {"value": "1 LSB", "calibrated_to": "-2 LSB"}}, r"design.inl: calibrated_to: the residual"),
    ({"offset": {"channel_1": "3 V"}},
     r"design.offset.channel_1: an offset at the ADC must be below its full scale \(2.5 V\).*got 3 V"),
    ({"offset": {"channel_2": "-2.5 V"}}, r"design.offset.channel_2: an offset at the ADC must be below"),
])
def test_design_parts_no_read_out_has_are_refused(design, message):
    with pytest.raises(SpecError, match=message):
        _design(design)


def test_design_parts_within_their_limits_are_accepted():
    spec, d = _design({"gain_mismatch": {"value": "-99 %", "calibrated_to": "1 %"},
                       "phase_error": {"value": "1 mrad", "quadrature": "1 %"},
                       "offset": {"channel_1": "2 V", "channel_2": "-1 mV"}})
    assert d.gain_mismatch.effective == pytest.approx(0.01) and d.offset.channel_1 == pytest.approx(2.0)


SNR_SPEC = {**SPEC, "adc": {"full_scale": "2.5 V", "snr": "98 dB"}}


def test_an_snr_better_than_the_bits_allow_is_refused_as_contradictory():
    with pytest.raises(SpecError, match=r"adc.snr: contradicts design.adc_bits = 15: the ideal SNR of a 15-bit "
                                        r"converter is 6.02 x 15 \+ 1.76 = 92.06 dB, .*got 98 dB"):
        _design({"adc_bits": 15, "noise_floor": "-110 dB"}, SNR_SPEC)
    # 16 bits: ideal 98.08 dB, so 98 dB is a datasheet figure such a converter can have
    rep = check_design(*_design({"adc_bits": 16, "noise_floor": "-110 dB"}, SNR_SPEC))
    assert {c.name for c in rep.checks} >= {"angle_error", "clipping"}
    # the enob loss lowers what the converter can reach
    lossy = {**SPEC, "adc": {"full_scale": "2.5 V", "snr": "98 dB", "enob_loss": 1}}
    with pytest.raises(SpecError, match=r"adc.snr: contradicts design.adc_bits = 16: .*less adc.enob_loss 1"):
        _design({"adc_bits": 16, "noise_floor": "-110 dB"}, lossy)


def test_an_adc_noise_density_better_than_the_bits_allow_is_refused():
    timed = {**SPEC, "sensor": {"frequency": "5 kHz"}, "readout": {"bandwidth": "50 Hz"},
             "front_end": {"gain": 1},
             "adc": {"full_scale": "2.5 V", "sample_rate": "100 kHz", "noise_density": "-160 dBFS/Hz"}}
    # -160 dBFS/Hz over 50 kHz is an SNR of 113 dB: more than 16 bits' 98.08 dB
    with pytest.raises(SpecError, match=r"adc.noise_density: contradicts design.adc_bits = 16: .*an SNR of 113.01 dB"):
        _design({"adc_bits": 16, "noise_floor": "-110 dB"}, timed)


def test_check_and_simulate_refuse_the_contradiction_on_the_command_line(tmp_path):
    p = tmp_path / "d.yaml"
    p.write_text(Path(BASELINE).read_text().replace("enob_loss: 0", "enob_loss: 0\n  snr: 98 dB")
                 + "design:\n  adc_bits: 15\n  noise_floor: -110 dB\n")
    one_line_error(run("check", p), "adc.snr: contradicts design.adc_bits = 15", "92.06 dB", "got 98 dB")
    r = run("simulate", BASELINE, "--set", "adc.snr=98 dB", "--adc-bits", "15", "--trials", "10", "--angles", "4")
    one_line_error(r, "adc.snr: contradicts --adc-bits = 15")


@pytest.mark.parametrize("args", [("solve", BASELINE, "--gain", "１"), ("solve", BASELINE, "--correlation", "０.３"),
                                  ("solve", BASELINE, "--samples", "٢"),
                                  ("simulate", BASELINE, "--trials", "２０", "--angles", "4"),
                                  ("error", "--u1", "0", "--u2", "1 V", "--sigma", "1 mV", "--seed", "７")])
def test_number_flags_take_only_ascii_digits(args):
    r = run(*args)
    assert r.exit_code == 2 and "only the ASCII digits 0-9 make a number" in r.stderr, (r.stdout, r.stderr)


def test_quantity_flags_take_only_ascii_digits():
    one_line_error(run("solve", BASELINE, "--target", "１ deg"),
                   "error: --target: target.angle_error: only the ASCII digits 0-9 make a number")
