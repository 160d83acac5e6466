"""One input model for every command: query flags, ``-`` for stdin, ``--set`` errors,
amplitude units, ``gyrocalc init``, shell completion and the Python API."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from gyrocalc.cli import main
from gyrocalc.errors import SpecError, UnitError
from gyrocalc.spec import load_spec
from gyrocalc.units import parse_amplitude_range, parse_quantity

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
BASELINE = str(CONFIGS / "hrg-baseline.yaml")
SWEEP = str(CONFIGS / "sweep-noise-floor.yaml")
#: a 36-point sweep that needs no search of the real quantiser
QUICK_SWEEP = str(Path(__file__).resolve().parent / "data" / "sweep-quick.yaml")
DESIGN_PASS = str(CONFIGS / "design-pass.yaml")
DATASHEET = str(CONFIGS / "hrg-datasheet.yaml")


def run(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input, catch_exceptions=False)


def one_line_error(r, *parts):
    """Exit 2, one ``error:`` line on stderr containing ``parts``, no traceback."""
    assert r.exit_code == 2, (r.stdout, r.stderr)
    assert r.stderr.startswith("error: ") and r.stderr.count("\n") == 1, r.stderr
    assert "Traceback" not in r.output
    for p in parts:
        assert p in r.stderr, r.stderr
    return r.stderr


# ---------------------------------------------------------------------------------------
# 4. units: peak, rms and peak-to-peak amplitudes; more angle units


@pytest.mark.parametrize("text,peak", [
    ("2 V", 2.0), ("2 Vpk", 2.0), ("200 mVpk", 0.2), ("2 V pk", 2.0), ("1 Vpeak", 1.0),
    ("1 Vrms", math.sqrt(2)), ("100 mVrms", 0.1 * math.sqrt(2)), ("1 µVrms", 1e-6 * math.sqrt(2)),
    ("1 uVrms", 1e-6 * math.sqrt(2)), ("1 V rms", math.sqrt(2)),
    ("4 Vpp", 2.0), ("400 mVpp", 0.2), ("4 V pp", 2.0), ("4 Vp-p", 2.0), ("0.5", 0.5),
])
def test_amplitudes_are_peak_rms_converts_with_sqrt2_pp_halves(text, peak):
    assert parse_quantity(text, "amplitude") == pytest.approx(peak, rel=1e-15)


@pytest.mark.parametrize("text", ["1 Vrms", "2 mVpp", "1 Vpk", "3 uVrms"])
def test_plain_voltages_refuse_the_suffixes_and_say_where_they_belong(text):
    with pytest.raises(UnitError, match=r"accepted only for the carrier's amplitudes \(amplitude.min, "
                                        r"amplitude.max, --amplitude"):
        parse_quantity(text, "voltage")


def test_amplitude_range_takes_the_suffixes():
    lo, hi = parse_amplitude_range("35.3553391 mVrms..4 Vpp")
    assert lo == pytest.approx(0.05, rel=1e-8) and hi == 2.0


@pytest.mark.parametrize("text,deg", [("1 degree", 1.0), ("2 degrees", 2.0), ("36″", 0.01), ("36 ″", 0.01),
                                      ("3′", 0.05), ("1 arcmin", 1 / 60)])
def test_more_angle_units(text, deg):
    assert math.degrees(parse_quantity(text, "angle")) == pytest.approx(deg, rel=1e-12)


def test_rms_amplitudes_in_a_spec_file_solve_as_their_peaks(tmp_path):
    text = Path(BASELINE).read_text()
    p = tmp_path / "rms.yaml"
    p.write_text(text.replace("min: 200 mV", f"min: {200 / math.sqrt(2)!r} mVrms").replace("max: 2 V", "max: 4 Vpp"))
    amp = load_spec(p).amplitude
    assert amp.min == pytest.approx(0.2, rel=1e-15) and amp.max == 2.0
    p.write_text(text.replace("min: 200 mV", "min: 200 mVpk").replace("max: 2 V", "max: 4 V pp"))
    assert run("solve", p, "--format", "csv").stdout == run("solve", BASELINE, "--format", "csv").stdout


def test_rms_amplitude_flag_and_sweep_values():
    r = run("solve", "--target", "10 arcsec", "--amplitude", "35.3553390593 mVrms..2 V", "--noise-floor", "-100 dB",
            "-r", "0.3", "--format", "json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["requirements"]["worst_case_amplitude_v"] == pytest.approx(0.05)
    r = run("sweep", SWEEP, "--set", "sweep={amplitude.min: [141.421356237 mVrms, 400 mVpp]}", "--format", "json")
    assert r.exit_code == 0, r.stderr
    rows = json.loads(r.stdout)
    assert len(rows) == 2 and all(row["amplitude_min_v"] == pytest.approx(0.2) for row in rows)


def test_an_rms_full_scale_is_a_one_line_error():
    one_line_error(run("solve", BASELINE, "--set", "adc.full_scale=2.5 Vrms"),
                   "error: --set adc.full_scale=2.5 Vrms: adc.full_scale: 'Vrms' (an rms, peak or peak-to-peak value) "
                   "is accepted only for the carrier's amplitudes")
    one_line_error(run("error", "--amplitude", "1 Vrms", "--angle", "30 degrees", "--sigma", "1 mVrms"),
                   "error: --sigma: 'mVrms'")


def test_error_command_amplitude_is_peak():
    a = json.loads(run("error", "--amplitude", "1 Vrms", "--angle", "30 deg", "--sigma", "1 mV", "--method", "linear",
                       "--format", "json").stdout)
    b = json.loads(run("error", "--amplitude", str(math.sqrt(2)), "--angle", "30 deg", "--sigma", "1 mV",
                       "--method", "linear", "--format", "json").stdout)
    assert a["inputs"]["amplitude_v"] == pytest.approx(b["inputs"]["amplitude_v"], rel=1e-15)


def test_schema_says_amplitudes_are_peak():
    from gyrocalc.spec import spec_json_schema

    props = spec_json_schema()["$defs"]["Amplitude"]["properties"]
    for k in ("min", "max"):
        assert "PEAK by default" in props[k]["description"] and "Vrms" in props[k]["description"]


# ---------------------------------------------------------------------------------------
# 3. --set errors name the option


def test_set_error_names_the_option_not_the_file(tmp_path):
    p = tmp_path / "q.yaml"
    p.write_text(Path(BASELINE).read_text())
    r = run("solve", p, "--set", "correlation=2")
    assert r.stderr == "error: --set correlation=2: correlation: must satisfy -1 < r < 1, got 2\n"
    with pytest.raises(SpecError, match=r"^--set correlation=2: correlation: "):
        load_spec(p, ["correlation=2"])


@pytest.mark.parametrize("args,expected", [
    (["sweep", SWEEP, "--set", "correlation=2"], "error: --set correlation=2: correlation:"),
    (["check", DESIGN_PASS, "--set", "design.adc_bits=99"], "error: --set design.adc_bits=99: design.adc_bits:"),
    # a block the override creates is located at the override too
    (["sweep", SWEEP, "--set", "design.adc_bits=16"], "error: --set design.adc_bits=16: design: unknown key"),
    (["solve", BASELINE, "--set", "adc.bogus.x=1"], "error: --set adc.bogus.x=1: adc.bogus: unknown key"),
    (["simulate", BASELINE, "--set", "amplitude.min=5 V"], "error: --set amplitude.min=5 V: amplitude.min: must be "
                                                            "below amplitude.max"),
])
def test_set_errors_in_every_command(args, expected):
    one_line_error(run(*args), expected)


def test_a_long_override_is_shortened_in_the_error():
    err = one_line_error(run("solve", BASELINE, "--set", "correlation=" + "[" * 100 + "]" * 100))
    assert err.startswith("error: --set correlation=[[[") and "...: correlation: nested deeper" in err
    assert len(err) < 200


# ---------------------------------------------------------------------------------------
# 1. query flags shared by solve, sweep, check and simulate

NEW_FLAGS = ("--rotation", "--mode-number", "--angular-gain", "--noise-density", "--bandwidth", "--sample-rate",
             "--carrier")


@pytest.mark.parametrize("command", ["solve", "sweep", "check", "simulate"])
def test_every_command_has_the_query_flags(command):
    text = run(command, "--help").stdout
    for flag in NEW_FLAGS + ("--target", "--amplitude", "--correlation", "--noise-floor", "--gain"):
        assert flag in text, (command, flag)


@pytest.mark.parametrize("command,offers", [("solve", False), ("sweep", False), ("simulate", True),
                                            ("check", True)])
def test_set_help_offers_only_what_the_command_accepts(command, offers):
    text = " ".join(run(command, "--help").stdout.split())
    assert ("--set design.adc_bits=16" in text) == offers
    if command == "simulate":
        assert "in a design file --set design.adc_bits=16" in text


def cases(*args):
    r = run("solve", *args, "--format", "json")
    assert r.exit_code == 0, r.stderr
    return json.loads(r.stdout)["cases"]


@pytest.mark.parametrize("spec,flags,sets", [
    (BASELINE, ["--rotation"], ["target.angle=rotation"]),
    (BASELINE, ["--rotation", "--mode-number", "3", "--angular-gain", "0.3"],
     ["target.angle=rotation", "sensor.mode_number=3", "sensor.angular_gain=0.3"]),
    (DATASHEET, ["--carrier", "5 kHz"], ["sensor.frequency=5 kHz"]),
    (DATASHEET, ["--sample-rate", "96 kHz"], ["adc.sample_rate=96 kHz"]),
    (DATASHEET, ["--bandwidth", "50 Hz"], ["readout.bandwidth=50 Hz"]),      # timed: the read-out's bandwidth
    (BASELINE, ["--bandwidth", "50 Hz"], ["front_end.bandwidth=50 Hz"]),     # untimed: the front end's
    (DATASHEET, ["--noise-density", "10 nV/sqrt(Hz)"], ["front_end.noise_density=10 nV/sqrt(Hz)"]),
    (DATASHEET, ["--noise-floor", "-120 dB"], ["noise_floor=-120 dB", "front_end.noise_density="]),
    (BASELINE, ["--noise-density", "20 nV/sqrt(Hz)", "--carrier", "6 kHz", "--sample-rate", "192 kHz",
                "--bandwidth", "100 Hz"],
     ["noise_floor=", "front_end.noise_density=20 nV/sqrt(Hz)", "sensor.frequency=6 kHz", "adc.sample_rate=192 kHz",
      "readout.bandwidth=100 Hz", "front_end.bandwidth=", "adc.samples_per_estimate="]),
])
def test_flags_are_the_keys_they_name(spec, flags, sets):
    by_set = cases(spec, *[a for s in sets for a in ("--set", s)])
    assert cases(spec, *flags) == by_set
    assert by_set != cases(spec)


def test_noise_flags_replace_each_other():
    (case,) = cases(DATASHEET, "--noise-floor", "-120 dB")          # drops front_end.noise_density
    assert case["noise_floor_db"] == -120
    (case,) = cases(BASELINE, "--noise-density", "20 nV/sqrt(Hz)", "--carrier", "6 kHz", "--sample-rate", "192 kHz",
                    "--bandwidth", "100 Hz")                       # drops the 9 noise floors
    assert case["noise_floor_db"] == pytest.approx(20 * math.log10(20e-9 * math.sqrt(200) / 2.5))
    one_line_error(run("solve", BASELINE, "--noise-floor", "-100 dB", "--noise-density", "2 nV/sqrt(Hz)"),
                   "error: --noise-density: give the front end's noise once: --noise-floor or --noise-density")


def test_a_rotation_query_without_a_file_is_the_rotation_config():
    flags = ["--target", "10 arcsec", "--level", "0.9973", "--rotation", "--mode-number", "2", "--angular-gain",
             "0.277", "--amplitude", "500 mV..1 V", "-r", "0.1", "--full-scale", "2.5 V", "--enob-loss", "1.5",
             "--samples", "16", "--gain", "2", "--bandwidth", "50 Hz"]
    for nf in (-100, -105, -110, -115, -120):
        flags += ["--noise-floor", f"{nf} dB"]
    assert cases(*flags) == cases(str(CONFIGS / "hrg-rotation.yaml"))


def test_a_query_with_a_noise_density():
    r = run("solve", "--target", "0.01 deg", "--amplitude", "20 mV..200 mV", "--noise-density", "20 nV/sqrt(Hz)",
            "-r", "0.2", "--carrier", "6 kHz", "--sample-rate", "192 kHz", "--bandwidth", "100 Hz", "--gain", "10",
            "--full-scale", "2.5 V", "--format", "json")
    assert r.exit_code == 0, r.stderr
    one_line_error(run("solve", "--target", "0.01 deg"), "needs --amplitude, --noise-floor (or --noise-density), "
                                                         "--correlation")


def test_flags_patch_a_sweep():
    # the quick sweep: what is checked is that a flag sets the key as --set does
    base = json.loads(run("sweep", QUICK_SWEEP, "--format", "json").stdout)
    flagged = json.loads(run("sweep", QUICK_SWEEP, "--target", "20 arcsec", "--format", "json").stdout)
    by_set = json.loads(run("sweep", QUICK_SWEEP, "--set", "target.angle_error=20 arcsec", "--format", "json").stdout)
    assert flagged == by_set != base


def check_json(*args):
    r = run("check", *args, "--format", "json")
    assert r.exit_code in (0, 1), r.stderr
    return json.loads(r.stdout)["designs"][0]


@pytest.mark.parametrize("flags,sets", [
    (["--noise-floor", "-80 dB"], ["design.noise_floor=-80 dB"]),          # the design's noise is checked
    (["--gain", "0.5"], ["design.gain=0.5"]),
    (["--full-scale", "5 V"], ["design.full_scale=5 V"]),
    (["--noise-density", "1 uV/sqrt(Hz)"], ["design.noise_density=1 uV/sqrt(Hz)", "design.noise_floor="]),
    (["--target", "5 arcsec"], ["target.angle_error=5 arcsec"]),
    (["--amplitude", "100 mV..2 V"], ["amplitude.min=100 mV"]),
])
def test_flags_in_check_set_the_design_or_the_spec(flags, sets):
    flagged = check_json(DESIGN_PASS, *flags)
    assert flagged == check_json(DESIGN_PASS, *[a for s in sets for a in ("--set", s)])
    assert flagged != check_json(DESIGN_PASS)
    one_line_error(run("check", DESIGN_PASS, "--noise-floor", "-80 dB", "--noise-floor", "-90 dB"),
                   "error: --noise-floor: a design has one noise floor")


SIM = ("--trials", "40", "--angles", "8")


def sim_json(*args):
    r = run("simulate", *args, *SIM, "--format", "json")
    data = json.loads(r.stdout)
    assert r.exit_code == (1 if data["verdict"] == "misses" else 0), r.stderr  # the verdict's exit status
    return data


@pytest.mark.slow
def test_flags_patch_simulate():
    flagged = sim_json(BASELINE, "--amplitude", "1 V..2 V", "--noise-floor", "-100 dB", "--correlation", "0.5")
    by_set = sim_json(BASELINE, "--set", "amplitude={min: 1 V, max: 2 V}", "--set", "correlation=0.5",
                      "--noise-floor", "-100 dB")
    assert flagged == by_set
    assert flagged["amplitudes"][0]["amplitude_v"] == 1.0


def test_simulate_noise_floor_sets_a_design_files_noise():
    d = sim_json(DESIGN_PASS, "--noise-floor", "-90 dB")
    assert d["noise_floor_db"] == -90 and d["adc_bits"] == 18
    # the design's other keys stay: its full scale and gain
    assert d == sim_json(DESIGN_PASS, "--set", "design.noise_floor=-90 dB")


# ---------------------------------------------------------------------------------------
# 2. `-` reads the spec or design file from standard input


@pytest.mark.parametrize("command,path,extra", [
    ("solve", BASELINE, ()), ("sweep", SWEEP, ()), ("check", DESIGN_PASS, ()),
    pytest.param("simulate", DESIGN_PASS, SIM, marks=pytest.mark.slow),
    pytest.param("simulate", BASELINE, SIM, marks=pytest.mark.slow),
])
def test_dash_reads_stdin_like_the_file(command, path, extra):
    from_file = run(command, path, *extra, "--format", "json")
    from_stdin = run(command, "-", *extra, "--format", "json", input=Path(path).read_text())
    assert from_stdin.exit_code == from_file.exit_code == 0, from_stdin.stderr
    assert from_stdin.stdout == from_file.stdout.replace(json.dumps(path), json.dumps("<stdin>"))


@pytest.mark.parametrize("command", ["solve", "sweep", "check", "simulate"])
def test_stdin_errors_name_stdin(command):
    one_line_error(run(command, "-", input="target: [\n"), "error: <stdin>:2: invalid YAML")
    text = Path(DESIGN_PASS if command in ("check", "simulate") else SWEEP if command == "sweep" else BASELINE)
    one_line_error(run(command, "-", input=text.read_text().replace("correlation: 0.2", "correlation: 2")),
                   "error: <stdin>:", ": correlation: must satisfy -1 < r < 1, got 2")


def test_sweep_without_a_block_on_stdin():
    one_line_error(run("sweep", "-", input=Path(BASELINE).read_text()), "error: <stdin>:1: no sweep: block")


def test_check_reads_stdin_once_for_every_dash():
    r = run("check", "-", "-", "--format", "json", input=Path(DESIGN_PASS).read_text())
    assert r.exit_code == 0, r.stderr
    assert [d["source"] for d in json.loads(r.stdout)["designs"]] == ["<stdin>", "<stdin>"]


# ---------------------------------------------------------------------------------------
# 5. gyrocalc init


def test_init_writes_a_starter_that_loads_and_solves(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = run("init")
    assert r.exit_code == 0, r.stderr
    assert "wrote gyrocalc.yaml" in r.stderr
    text = (tmp_path / "gyrocalc.yaml").read_text()
    spec = load_spec(tmp_path / "gyrocalc.yaml")
    assert spec.amplitude.min == 0.2 and len(spec.noise_floor) == 5
    r = run("solve", "gyrocalc.yaml", "--format", "json")
    assert r.exit_code == 0, r.stderr
    assert any(c["feasible"] for c in json.loads(r.stdout)["cases"])
    for key in ("# frequency:", "# sample_rate:", "# readout:", "#   bandwidth:", "# noise_density:", "# snr:",
                "# systematics:"):
        assert key in text, key
    assert run("init", "-").stdout == text


def test_init_refuses_to_overwrite_unless_forced(tmp_path):
    p = tmp_path / "spec.yaml"
    p.write_text("mine\n")
    one_line_error(run("init", p), f"error: {p}: exists; give --force")
    assert p.read_text() == "mine\n"
    assert run("init", p, "--force").exit_code == 0
    assert p.read_text() == run("init", "-").stdout
    one_line_error(run("init", tmp_path / "no" / "such" / "x.yaml"), "no such folder")


def uncomment(text: str) -> str:
    """The starter with its commented-out keys in, and the keys the read-out chain replaces out."""
    import re

    out = []
    for line in text.splitlines():
        m = re.match(r"^(\s*)# ( *[a-z_]+:(?: .*)?)$", line)
        if m and not m.group(2).lstrip().startswith("yaml-language-server"):
            line = m.group(1) + m.group(2)
        if line.startswith("noise_floor:") or line.startswith("  bandwidth: 100 Hz            # noise bandwidth of one"):
            line = "# " + line
        out.append(line)
    return "\n".join(out) + "\n"


def test_the_starters_commented_read_out_chain_and_systematics_solve(tmp_path):
    p = tmp_path / "full.yaml"
    p.write_text(uncomment(run("init", "-").stdout))
    spec = load_spec(p)
    assert spec.sensor.frequency == 6000 and spec.adc.sample_rate == 192000 and spec.readout.bandwidth == 100
    assert spec.front_end.noise_density == pytest.approx(20e-9) and spec.adc.snr == 98
    assert spec.systematics is not None and spec.systematics.phase_error.quadrature == pytest.approx(0.01)
    r = run("solve", p, "--format", "json")
    assert r.exit_code == 0, r.stderr


def test_init_via_stdin_pipe():
    r = run("solve", "-", "--format", "csv", input=run("init", "-").stdout)
    assert r.exit_code == 0, r.stderr
    assert r.stdout.startswith("noise_floor_db,")


# ---------------------------------------------------------------------------------------
# 6. shell completion


def _program(env_extra, *args):
    env = {**os.environ, **env_extra, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "gyrocalc", *args], capture_output=True, text=True, env=env,
                          timeout=60, cwd=ROOT)


def test_completion_env_var_prints_a_bash_completion_script():
    r = _program({"_GYROCALC_COMPLETE": "bash_source"})
    assert r.returncode == 0, r.stderr
    assert "_gyrocalc_completion()" in r.stdout
    assert "complete -o nosort -F _gyrocalc_completion gyrocalc" in r.stdout
    assert r.stderr == ""


def test_completion_completes_commands_and_the_new_flags():
    r = _program({"_GYROCALC_COMPLETE": "bash_complete", "COMP_WORDS": "gyrocalc ", "COMP_CWORD": "1"})
    assert r.returncode == 0, r.stderr
    words = {line.split(",", 1)[1] for line in r.stdout.splitlines()}
    assert {"solve", "sweep", "check", "simulate", "init", "error", "schema"} <= words
    r = _program({"_GYROCALC_COMPLETE": "bash_complete", "COMP_WORDS": "gyrocalc check --noise-d", "COMP_CWORD": "2"})
    assert r.stdout.splitlines() == ["plain,--noise-density"]


def test_readme_documents_completion_before_the_layout():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "_GYROCALC_COMPLETE=bash_source gyrocalc" in text
    assert text.index("## Shell completion") < text.index("## Layout")


# ---------------------------------------------------------------------------------------
# 7. the Python API: check, sweep, simulate


def test_import_gyrocalc_stays_cheap():
    # the API functions are there without importing their modules (gyrocalc.sweep, the
    # callable module, is imported when it is first looked up)
    code = ("import sys, gyrocalc; assert callable(gyrocalc.check) and callable(gyrocalc.simulate); "
            "print(sorted(m for m in ('numpy', 'pydantic', 'yaml', 'click', 'rich') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_api_names_are_exported():
    import gyrocalc

    for name in ("check", "sweep", "simulate", "simulate_readout", "DesignReport", "SimulationResult"):
        assert name in gyrocalc.__all__ and getattr(gyrocalc, name) is not None
        assert name in gyrocalc.__doc__ or name in ("DesignReport", "SimulationResult")
    from gyrocalc.readout import simulate_readout

    assert gyrocalc.simulate_readout is simulate_readout
    for f in (gyrocalc.check, gyrocalc.sweep.__call__, gyrocalc.simulate):
        assert "Parameters\n    ----------" in f.__doc__ and "Returns\n    -------" in f.__doc__
    # gyrocalc.sweep is the module too (callable): `import gyrocalc.sweep as m` keeps working
    import gyrocalc.sweep as sweep_module

    assert sweep_module is gyrocalc.sweep and callable(sweep_module) and sweep_module.load_sweep


def test_api_check_a_file_a_mapping_and_overrides():
    import gyrocalc

    report = gyrocalc.check(DESIGN_PASS)
    assert report.passed and report.source == DESIGN_PASS
    assert report.as_dict() == check_json(DESIGN_PASS)
    assert not gyrocalc.check(CONFIGS / "design-fail.yaml").passed
    doc = yaml.safe_load(Path(DESIGN_PASS).read_text())
    by_mapping = gyrocalc.check(doc)
    assert by_mapping.passed and by_mapping.source == "<design>"
    assert [c.value for c in by_mapping.checks] == [c.value for c in report.checks]
    assert not gyrocalc.check(doc, ["design.adc_bits=10"]).passed
    assert not gyrocalc.check(DESIGN_PASS, ["design.adc_bits=10"]).passed
    with pytest.raises(SpecError, match=r"^--set design.adc_bits=99: design.adc_bits: must be at most 32"):
        gyrocalc.check(doc, ["design.adc_bits=99"])


@pytest.mark.slow
def test_api_sweep_returns_the_rows_of_the_command():
    import numpy as np

    import gyrocalc

    rows = gyrocalc.sweep(SWEEP)
    assert list(rows)[:2] == ["noise_floor_db", "correlation"]
    assert all(len(v) == 49 * 4 for v in rows.values())
    cli = json.loads(run("sweep", SWEEP, "--format", "json").stdout)
    bits = np.array([np.nan if r["adc_bits"] is None else r["adc_bits"] for r in cli])
    np.testing.assert_array_equal(rows["adc_bits"], bits)
    small = gyrocalc.sweep(yaml.safe_load(Path(SWEEP).read_text()), ["sweep.correlation=[0.5]"])
    assert set(small["correlation"]) == {0.5} and len(small["correlation"]) == 49
    with pytest.raises(SpecError, match="no sweep: block"):
        gyrocalc.sweep(BASELINE)


def test_api_simulate_is_simulate_readout():
    import numpy as np

    import gyrocalc

    kw = dict(noise_v=1e-4, correlation=0.2, adc_bits=12, full_scale_v=2.5, trials=50, seed=3)
    a = gyrocalc.simulate([0.2, 2.0], np.linspace(0, 1, 4), **kw)
    b = gyrocalc.simulate_readout([0.2, 2.0], np.linspace(0, 1, 4), **kw)
    np.testing.assert_array_equal(a.rms_rad, b.rms_rad)
    assert a.rms_rad.shape == (2, 4)
