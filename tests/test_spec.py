"""Spec validation: every malformed spec is one located, explained SpecError."""

import json
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from mutations import apply, key_paths, mutations

from gyrocalc.errors import SpecError
from gyrocalc.spec import load_spec, spec_json_schema

CONFIGS = Path(__file__).resolve().parent.parent / "configs"

GOOD = """\
target:
  angle_error: 0.01 deg
amplitude:
  min: 200 mV
  max: 2 V
noise_floor: -100 dB
correlation: 0.2
"""


def write(tmp_path, text, name="spec.yaml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_defaults(tmp_path):
    s = load_spec(write(tmp_path, GOOD))
    assert s.target.level.k == 1 and s.target.angle == "electrical"
    assert s.sensor.mode_number == 2 and s.sensor.angular_gain == 0.277
    assert s.noise_reference == "full_scale" and s.channel_noise_ratio == 1
    assert s.full_scale_v == pytest.approx(2.0 * 10 ** (2 / 20), rel=1e-15)  # default: gain * amplitude.max + 2 dB
    assert s.adc.enob_loss == 0 and s.adc.samples_per_estimate == 1
    assert s.front_end.gain == 1 and s.front_end.bandwidth is None
    assert s.noise_floor == (-100.0,)


def test_noise_floor_forms(tmp_path):
    s = load_spec(write(tmp_path, GOOD.replace("-100 dB", "{from: -70 dB, to: -110 dB, step: 5 dB}")))
    assert s.noise_floor == tuple(float(x) for x in range(-70, -111, -5))
    s = load_spec(write(tmp_path, GOOD.replace("-100 dB", "[-80 dB, -100 dB]")))
    assert s.noise_floor == (-80.0, -100.0)


CASES = [
    # (replace this, with that, line, key, message regex)
    ("  min: 200 mV", "  min: 5 V", 4, "amplitude.min", r"must be below amplitude.max \(2 V\), got 5 V"),
    ("  min: 200 mV", "  min: 3 deg", 4, "amplitude.min", r"'deg' is a unit of angle, expected an amplitude"),
    ("  min: 200 mV", "  min: -1 V", 4, "amplitude.min", r"must be positive, got '-1 V'"),
    ("  min: 200 mV", "  min: 0 V", 4, "amplitude.min", r"must be positive"),
    ("  min: 200 mV", "  min: .nan", 4, "amplitude.min", r"must be finite"),
    ("  min: 200 mV", "  min: .inf", 4, "amplitude.min", r"must be finite"),
    ("  max: 2 V", "  max: 2 furlongs", 5, "amplitude.max", r"unknown unit 'furlongs'.*units: V, mV"),
    ("correlation: 0.2", "correlation: 1", 7, "correlation", r"-1 < r < 1, got 1"),
    ("correlation: 0.2", "correlation: -1.5", 7, "correlation", r"-1 < r < 1, got -1.5"),
    # the exact statistics' series in r would need more than 200,000 terms (a crash before)
    ("correlation: 0.2", "correlation: 0.9999", 7, "correlation", r"\|r\| <= 0.9998: .* series in r .*got 0.9999"),
    ("correlation: 0.2", "correlation: high", 7, "correlation", r"expected a number, got 'high'"),
    ("noise_floor: -100 dB", "noise_floor: 3 dB", 6, "noise_floor", r"in dBFS must be 0 dB or below, got 3 dB"),
    ("noise_floor: -100 dB", "noise_floor: [-80 dB, 5 dB]", 6, "noise_floor[1]", r"0 dB or below, got 5 dB"),
    ("noise_floor: -100 dB", "noise_floor: -100 V", 6, "noise_floor", r"'V' is a unit of voltage"),
    ("noise_floor: -100 dB", "noise_floor: {from: -70 dB, to: -110 dB}", 6, "noise_floor",
     r"exactly one of 'step' or 'num'"),
    ("noise_floor: -100 dB", "noise_floor: {from: -70 dB, to: -110 dB, stp: 5 dB}", 6, "noise_floor.stp",
     r"did you mean 'step'"),
    ("noise_floor: -100 dB", "noise_floor: []", 6, "noise_floor", r"empty list"),
    ("  angle_error: 0.01 deg", "  angle_error: 0.01 mV", 2, "target.angle_error", r"unit of voltage"),
    ("  angle_error: 0.01 deg", "  angle_eror: 0.01 deg", 2, "target.angle_eror",
     r"unknown key; did you mean 'angle_error'\?"),
    ("correlation: 0.2", "corelation: 0.2", 7, "corelation", r"unknown key; did you mean 'correlation'\?"),
    ("correlation: 0.2", "correlation: 0.2\nlevel: 3 sigma", 8, "level", r"unknown key"),
    ("target:\n  angle_error: 0.01 deg\n", "", 1, "target", r"required key is missing"),
    ("  angle_error: 0.01 deg", "  angle_error: 0.01 deg\n  level: 1.5", 3, "target.level",
     r"coverage probability must be in \(0, 1\), got 1.5"),
    ("  angle_error: 0.01 deg", "  angle_error: 0.01 deg\n  level: 0", 3, "target.level", r"\(0, 1\)"),
    ("  angle_error: 0.01 deg", "  angle_error: 0.01 deg\n  angle: mechanical", 3, "target.angle",
     r"expected 'electrical' or 'rotation', got 'mechanical'"),
    ("correlation: 0.2", "correlation: 0.2\nnoise_reference: 2 V", 8, "noise_reference",
     r"expected one of 'full_scale'"),
    ("correlation: 0.2", "correlation: 0.2\nadc:\n  samples_per_estimate: 2.5", 9,
     "adc.samples_per_estimate", r"whole number >= 1, got 2.5"),
    ("correlation: 0.2", "correlation: 0.2\nadc:\n  enob_loss: -1", 9, "adc.enob_loss", r"zero or positive"),
    ("correlation: 0.2", "correlation: 0.2\nfront_end:\n  gain: 0", 9, "front_end.gain", r"must be positive"),
    ("correlation: 0.2", "correlation: 0.2\nfront_end:\n  bandwidth: 3 V", 9, "front_end.bandwidth",
     r"unit of voltage, expected a frequency"),
    ("correlation: 0.2", "correlation: 0.2\nadc: 16", 8, "adc", r"expected a mapping with keys full_scale"),
    ("correlation: 0.2", "correlation: 0.2\ncorrelation: 0.3", 8, "correlation", r"duplicate key"),
]


@pytest.mark.parametrize("old,new,line,key,msg", CASES)
def test_bad_spec(tmp_path, old, new, line, key, msg):
    text = GOOD.replace(old, new)
    assert text != GOOD
    p = write(tmp_path, text)
    with pytest.raises(SpecError, match=msg) as ei:
        load_spec(p)
    e = ei.value
    assert (e.file, e.line, e.key) == (str(p), line, key), str(e)
    assert str(e).startswith(f"{p}:{line}: {key}: ")


@pytest.mark.parametrize("text,msg", [
    ("", r":1: the file is empty"),
    ("# only a comment\n", r":1: the file is empty"),
    ("- 1\n- 2\n", r":1: the document is a list; expected a mapping"),
    ("42\n", r":1: the document is a int"),
    ("target: [1\n", r":2: invalid YAML"),
    ("target:\n\tx: 1\n", r"invalid YAML"),
])
def test_bad_documents(tmp_path, text, msg):
    with pytest.raises(SpecError, match=msg):
        load_spec(write(tmp_path, text))


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(SpecError, match=r"nope.yaml: no such file"):
        load_spec(tmp_path / "nope.yaml")
    with pytest.raises(SpecError, match=r"is a directory"):
        load_spec(tmp_path)


def test_overrides(tmp_path):
    p = write(tmp_path, GOOD)
    s = load_spec(p, ["correlation=0.5", "noise_floor=[-80 dB, -100 dB]", "adc.full_scale=2.5 V"])
    assert s.correlation == 0.5 and s.noise_floor == (-80.0, -100.0) and s.full_scale_v == 2.5
    with pytest.raises(SpecError, match=r"^--set correlation=2: correlation: must satisfy -1 < r < 1, got 2$"):
        load_spec(p, ["correlation=2"])
    with pytest.raises(SpecError, match=r"^--set: expected key=value"):
        load_spec(p, ["correlation"])


def test_json_schema_describes_the_keys():
    schema = spec_json_schema()
    json.dumps(schema)
    assert set(schema["required"]) == {"target", "amplitude", "correlation"}  # noise: floor or density
    assert schema["additionalProperties"] is False
    assert "angle_error" in schema["$defs"]["Target"]["properties"]


# ---------------------------------------------------------------------------------------
# The fast path (no pydantic import) and the pydantic models must agree


FAST_BASE = yaml.safe_load(GOOD + "adc:\n  full_scale: 2.5 V\nfront_end:\n  bandwidth: 100 Hz\n")


@settings(max_examples=300, deadline=None)
@given(muts=mutations([*key_paths(FAST_BASE), ("sensor", "mode_number"), ("sensor", "angular_gain"),
                       ("target", "level"), ("target", "angle"), ("noise_reference",), ("channel_noise_ratio",),
                       ("adc", "enob_loss"), ("adc", "samples_per_estimate"), ("front_end", "gain")]))
def test_fast_path_agrees_with_the_pydantic_models(muts):
    from gyrocalc.spec.models import validate_with_pydantic
    from gyrocalc.spec import SourceMap, Spec
    from gyrocalc.spec.validate import _build_fast, _NotFast

    data = apply(FAST_BASE, muts)
    try:
        fast = _build_fast(Spec, data)
    except _NotFast:
        fast = None
    try:
        slow = validate_with_pydantic(data, SourceMap("<t>", {(): ("<t>", 1)}))
    except SpecError:
        slow = None
    if fast is not None:
        # the fast path never accepts what the models reject, and builds the same spec
        assert slow == fast
    elif slow is not None:
        # the models accept a spec the fast path declined: allowed (it is only slower), but
        # only for the forms the fast path leaves to pydantic (none are known today)
        raise AssertionError(f"fast path declined a valid spec: {data}")


def test_valid_specs_do_not_import_pydantic():
    import subprocess
    import sys

    code = ("import sys; from gyrocalc.spec import load_spec; from gyrocalc.budget import solve; "
            f"solve(load_spec({str(CONFIGS / 'hrg-baseline.yaml')!r})); print('pydantic' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
