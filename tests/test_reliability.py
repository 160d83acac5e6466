"""Hostile input, output faults and resource bounds: never a crash, a hang or a lost file.

Subprocess tests run ``python -m gyrocalc`` from this tree (PYTHONPATH is the repo
root) with generous timeouts; the timeouts only catch hangs, no test asserts a time.
"""

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from gyrocalc import limits
from gyrocalc.cli import main
from gyrocalc.errors import SpecError
from gyrocalc.spec import load_document, load_spec

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
BASELINE = str(CONFIGS / "hrg-baseline.yaml")
SWEEP = str(CONFIGS / "sweep-noise-floor.yaml")
DESIGN_PASS = str(CONFIGS / "design-pass.yaml")
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}

#: memory cap of the hang tests' child processes: a parse or an allocation that grows
#: with the alias expansion or an accepted value fails well before this
CHILD_MEMORY = 1024 * 1024 * 1024


def _limit_memory():  # pragma: no cover - runs in the child
    resource.setrlimit(resource.RLIMIT_AS, (CHILD_MEMORY, CHILD_MEMORY))


def gyrocalc(*args, stdin=None, timeout=60, memory=True, **kw):
    """Run the CLI of this tree in a subprocess (memory-capped)."""
    return subprocess.run([sys.executable, "-m", "gyrocalc", *map(str, args)], env=ENV, capture_output=True,
                          text=True, timeout=timeout, input=stdin, preexec_fn=_limit_memory if memory else None,
                          **kw)


def run(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input)


def one_line_error(r, *parts):
    """Exit 2 with exactly one `error:` line on stderr that contains ``parts``."""
    assert r.exit_code == 2 if hasattr(r, "exit_code") else r.returncode == 2, (r.stdout, r.stderr)
    err = r.stderr
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for p in parts:
        assert p in err, err
    return err


# ---------------------------------------------------------------------------------------
# 1. bounded parsing

# "billion laughs": nine anchors, each a list of nine aliases of the previous one, i.e.
# 9^9 = 3.9e8 strings after expansion from a 531-byte file (the adversarial run's form)
BOMB = "".join(
    [f"a: &a [{', '.join(['lol'] * 9)}]\n"]
    + [f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi")]
)


@pytest.mark.parametrize("command", ["solve", "check", "sweep"])
def test_alias_bomb_is_refused_quickly_in_bounded_memory(tmp_path, command):
    p = tmp_path / "bomb.yaml"
    p.write_text(BOMB)
    assert len(BOMB) < 600
    r = gyrocalc(command, p, timeout=60)
    one_line_error(r, f"{p}:1: the document expands to", "MAX_YAML_NODES")


def test_alias_budget_and_recursive_alias():
    text = "x: &x 1\n" + "".join(f"k{i}: *x\n" for i in range(limits.MAX_YAML_ALIASES + 1))
    with pytest.raises(SpecError, match=r"^t.yaml:\d+: more than 100 aliases"):
        _parse(text)
    with pytest.raises(SpecError, match="recursive structure"):
        _parse("y: &y [1, *y]\n")


def _parse(text, file="t.yaml"):
    from gyrocalc.spec import _parse_yaml

    return _parse_yaml(text, file)


@pytest.mark.parametrize("depth", [limits.MAX_YAML_DEPTH + 1, 600, 100_000])
def test_deep_nesting_is_one_line(tmp_path, depth):
    p = tmp_path / "deep.yaml"
    p.write_text("a: " + "[" * depth + "]" * depth + "\n")
    r = gyrocalc("solve", p)
    one_line_error(r, "nested deeper than 32 levels", "MAX_YAML_DEPTH")


def test_deep_nesting_in_set_and_mappings():
    r = run("solve", BASELINE, "--set", "correlation=" + "[" * 500 + "]" * 500)
    one_line_error(r, "--set: correlation: nested deeper than")
    with pytest.raises(SpecError, match="nested deeper"):
        _parse("".join("  " * i + f"k{i}:\n" for i in range(60)) + "  " * 60 + "v: 1\n")


def test_nesting_a_spec_needs_is_accepted():
    n = limits.MAX_YAML_DEPTH - 1  # the document's mapping is the first level
    _parse("a: " + "[" * n + "]" * n + "\n")


def test_big_file_is_refused_by_size(tmp_path):
    # 50 MB of comments: refused after reading MAX_SPEC_BYTES + 1 bytes, nothing parsed
    p = tmp_path / "big.yaml"
    with open(p, "w") as fh:
        line = "# " + "x" * 1021 + "\n"
        for _ in range(50 * 1024):
            fh.write(line)
    r = gyrocalc("solve", p, timeout=60)
    one_line_error(r, f"{p}: is larger than 4 MiB (limit MAX_SPEC_BYTES)")


def test_merge_keys(tmp_path):
    p = tmp_path / "merge.yaml"
    p.write_text("target: {angle_error: 0.01 deg}\n"
                 "amplitude: &amp {min: 200 mV, max: 2 V}\n"
                 "noise_floor: -100 dB\ncorrelation: 0.2\n"
                 "adc: {full_scale: 2.5 V}\n"
                 "front_end:\n  <<: [{gain: 3}, {gain: 5, bandwidth: 100 Hz}]\n  gain: 1\n")
    s = load_spec(p)
    assert s.front_end.gain == 1 and s.front_end.bandwidth == 100  # own key wins, list merged in order
    data, where = load_document(p)
    assert where.locate(("front_end", "bandwidth")) == (str(p), 7)
    p.write_text("base: &b {correlation: 0.2}\nx: {<<: 3}\n")
    with pytest.raises(SpecError, match=r":2: x: a merge key \(<<\) takes a mapping"):
        load_document(p)


def test_merge_key_spec_solves(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text("target: &t {angle_error: 0.01 deg}\namplitude: {min: 200 mV, max: 2 V}\nnoise_floor: -100 dB\n"
                 "correlation: 0.2\nadc: {full_scale: 2.5 V}\nsensor: {<<: {mode_number: 2}}\n")
    r = run("solve", p, "--format", "csv")
    assert r.exit_code == 0, r.stderr


def test_stdin_spec():
    text = Path(BASELINE).read_text()
    r = run("solve", "-", "--format", "csv", input=text)
    assert r.exit_code == 0, r.stderr
    assert r.stdout == run("solve", BASELINE, "--format", "csv").stdout
    r = run("solve", "-", input="target: [\n")
    one_line_error(r, "error: <stdin>:")


# ---------------------------------------------------------------------------------------
# 4. numbers at the parse: overflow, underflow, subnormals


@pytest.mark.parametrize("value,message", [
    ("1" + "0" * 400, "is beyond the float range"),
    ("-" + "9" * 5000, "is beyond the float range"),
    ("2" * 309 + "0", "is beyond the float range"),
    ("1e400", "is beyond the float range"),
    ("1e-400", "underflows to 0"),
    ("1e-320", "is subnormal"),
])
@pytest.mark.parametrize("key", ["correlation", "amplitude.min", "front_end.gain", "adc.samples_per_estimate"])
def test_numbers_beyond_float_range_are_one_line(tmp_path, key, value, message):
    r = run("solve", BASELINE, "--set", f"{key}={value}")
    one_line_error(r, f"error: --set: {key}: ", message)


@pytest.mark.parametrize("value,message", [("1" + "0" * 400, "is beyond the float range"),
                                           ("1e-400", "underflows to 0"), ("-4e-310", "is subnormal")])
def test_numbers_beyond_float_range_in_a_file_name_their_line(tmp_path, value, message):
    p = tmp_path / "s.yaml"
    text = Path(BASELINE).read_text()
    assert text.splitlines()[12] == "correlation: 0.2"
    p.write_text(text.replace("correlation: 0.2", f"correlation: {value}"))
    one_line_error(run("solve", p), f"error: {p}:13: ", message)


@pytest.mark.parametrize("quantity,message", [
    ("1e-320 V", "subnormal"), ("1e-400 V", "underflows"), ("1e400 V", "beyond the float range"),
    ("1e-300 nV", "subnormal"),
])
def test_quantities_beyond_float_range(quantity, message):
    r = run("solve", BASELINE, "--set", f"amplitude.min={quantity}")
    one_line_error(r, "--set: amplitude.min:", message)


@pytest.mark.parametrize("override,message", [
    ("noise_floor={from: -70 dB, to: -110 dB, step: 1e-310 dB}", "noise_floor.step: is subnormal"),
    ("noise_floor={from: -70 dB, to: -110 dB, num: 10000000}", "MAX_NOISE_FLOORS"),
    ("noise_floor={from: -70 dB, to: -110 dB, step: 1e-6 dB}", "MAX_NOISE_FLOORS"),
    ("noise_floor={from: -1e308 dB, to: 1e308 dB, step: 1 dB}", "MAX_NOISE_FLOORS"),
])
def test_range_limits_refuse_before_allocating(override, message):
    r = run("solve", BASELINE, "--set", override)
    one_line_error(r, message)
