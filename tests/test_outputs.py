"""One output model for every command: --format (any case), -o FILE and its extension,
atomic writes; and the CI glue (.pre-commit-hooks.yaml, the workflow in docs/ci.md)."""

import csv
import glob
import io
import json
import os
import re
import shlex
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from gyrocalc.cli import main

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
BASELINE = CONFIGS / "hrg-baseline.yaml"
SWEEP = CONFIGS / "sweep-noise-floor.yaml"
PASS = CONFIGS / "design-pass.yaml"
FAIL = CONFIGS / "design-fail.yaml"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}

# each command with small, quick inputs; the JSON's top-level keys it must have
COMMANDS = {
    "solve": (["solve", BASELINE], {"requirements", "cases"}),
    "error": (["error", "--u1", "0.3", "--u2", "1", "--sigma", "0.05", "-r", "0.5", "--method", "exact"],
              {"inputs", "exact"}),
    # (a target of 1 deg, which 12 bits at -70 dB meet: exit 0; the 0.01 deg of the spec, missed, is exit 1)
    "simulate": (["simulate", BASELINE, "--adc-bits", "12", "--noise-floor", "-70 dB", "--angles", "8",
                  "--trials", "50", "--target", "1 deg"], {"adc_bits", "amplitudes", "verdict"}),
    "sweep": (["sweep", SWEEP, "--set", "sweep.noise_floor=[-100 dB, -110 dB]", "--set", "sweep.correlation=[0, 0.3]"], None),
    "check": (["check", PASS], {"passed", "designs"}),
    "schema": (["schema"], {"$schema", "properties"}),
}
# what each command writes besides json (for the mismatch test: -o x.json --format OTHER)
OTHER_FORMAT = {"solve": "csv", "error": "csv", "simulate": "csv", "sweep": "csv", "check": "yaml"}


def run(*args, **kw):
    return CliRunner().invoke(main, [str(a) for a in args], **kw)


def one_line(r, *parts):
    assert r.exit_code == 2, (r.exit_code, r.output)
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    for p in parts:
        assert p in lines[0], (p, lines[0])
    assert r.stdout == ""
    return lines[0]


def no_parts(folder: Path):
    return not list(folder.glob(".*.part"))


# --------------------------------------------------------------------------------- -o and --format


@pytest.mark.parametrize("name", list(COMMANDS))
def test_o_json_without_format_writes_json(tmp_path, name):
    args, keys = COMMANDS[name]
    out = tmp_path / "x.json"
    r = run(*args, "-o", out)
    assert r.exit_code == 0, r.output
    assert r.stdout == ""
    data = json.loads(out.read_text())
    if keys is None:  # sweep: an array of rows, the CSV's columns as keys
        assert isinstance(data, list) and len(data) == 4          # 2 floors x 2 correlations
        assert data[0]["noise_floor_db"] == -100 and "adc_bits" in data[0]
    else:
        assert keys <= set(data)
    assert no_parts(tmp_path)


@pytest.mark.parametrize("name", list(COMMANDS))
def test_format_is_case_insensitive(name):
    args, _ = COMMANDS[name]
    r = run(*args, "--format", "JSON")
    assert r.exit_code == 0, r.output
    json.loads(r.stdout)


@pytest.mark.parametrize("name", list(OTHER_FORMAT))
def test_mismatch_exits_2_with_one_line_and_writes_nothing(tmp_path, name):
    args, _ = COMMANDS[name]
    other = OTHER_FORMAT[name]
    out = tmp_path / "x.json"
    line = one_line(run(*args, "-o", out, "--format", other), f"--format {other}", f"-o {out}", ".json", "json")
    assert "disagrees" in line
    assert not out.exists() and list(tmp_path.iterdir()) == []
    # an existing file is left as it was
    out.write_text("old\n")
    one_line(run(*args, "-o", out, "--format", other.upper()))
    assert out.read_text() == "old\n" and no_parts(tmp_path)


def test_schema_mismatch(tmp_path):
    out = tmp_path / "s.yaml"
    one_line(run("schema", "-o", out), "-o", "does not write yaml", "json")
    one_line(run("schema", "-o", out, "--format", "json"), "disagrees")
    assert not out.exists()


@pytest.mark.parametrize("ext, fmt", [(".json", "json"), (".yaml", "yaml"), (".yml", "yaml"), (".csv", "csv"),
                                      (".txt", "table"), (".table", "table"), (".CSV", "csv")])
def test_the_extension_decides(tmp_path, ext, fmt):
    out = tmp_path / f"cases{ext}"
    r = run("solve", BASELINE, "-o", out)
    assert r.exit_code == 0, r.output
    text = out.read_text()
    if fmt == "table":  # plain text: no colour codes, no trailing blanks
        assert "noise-floor limit -97.9 dBFS" in text and "\x1b" not in text
        assert all(line == line.rstrip() for line in text.splitlines())
    else:               # the same as --format on stdout
        assert text == run("solve", BASELINE, "--format", fmt).stdout


@pytest.mark.parametrize("name", ["cases.dat", "cases"])
def test_unknown_extension_lists_the_known_ones(tmp_path, name):
    out = tmp_path / name
    line = one_line(run("solve", BASELINE, "-o", out), f"-o {out}", "--format")
    assert ".json, .yaml, .yml, .csv, .txt, .table" in line
    assert not out.exists()
    # with --format, any name will do
    assert run("solve", BASELINE, "-o", out, "--format", "csv").exit_code == 0
    assert out.read_text().startswith("noise_floor_db,")


def test_unknown_extension_of_a_stream_takes_the_default():
    r = run("solve", BASELINE, "-o", "/dev/null")
    assert r.exit_code == 0 and r.stdout == "" and r.stderr == ""


def test_a_format_the_command_does_not_write(tmp_path):
    one_line(run("check", PASS, "-o", tmp_path / "r.csv"), "gyrocalc check` does not write csv",
             "table, json, yaml")
    line = one_line(run("sweep", SWEEP, "-o", tmp_path / "r.dat"))
    assert ".jsonl" in line and "jsonl" in line


def test_failed_run_keeps_the_existing_file(tmp_path):
    out = tmp_path / "x.json"
    out.write_text("old\n")
    one_line(run("solve", BASELINE, "--set", "correlation=1", "-o", out), "correlation")
    assert out.read_text() == "old\n" and no_parts(tmp_path)


def test_the_input_file_is_refused_before_the_extension_is_read(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(BASELINE.read_text())
    one_line(run("solve", spec, "--format", "csv", "-o", spec), "is the input file")
    assert spec.read_text() == BASELINE.read_text()


# ------------------------------------------------------------------------------------- per command


def test_error_csv_one_row_per_method(tmp_path):
    out = tmp_path / "e.csv"
    args = ["error", "--u1", "0.3", "--u2", "1", "--sigma", "0.05", "-r", "0.5", "--method", "all",
            "--trials", "2000"]
    assert run(*args, "-o", out).exit_code == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    data = json.loads(run(*args, "--format", "json").stdout)
    assert [r["method"] for r in rows] == ["linear", "second_order", "exact", "mc", "crb", "crb_known_amplitude"]
    for r in rows:                              # the JSON's keys and values, flat
        entry = data[r["method"]]
        for k, v in entry.items():
            assert float(r[k]) == pytest.approx(v, rel=1e-15, abs=0)
        for k, v in data["inputs"].items():
            assert float(r[k]) == v
    assert rows[0]["trials"] == "" and rows[3]["trials"] == "2000"


@pytest.mark.slow
def test_simulate_csv_one_row_per_amplitude(tmp_path):
    args, _ = COMMANDS["simulate"]
    out = tmp_path / "s.csv"
    assert run(*args, "--amplitudes", "3", "-o", out).exit_code == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    data = json.loads(run(*args, "--amplitudes", "3", "--format", "json").stdout)
    assert len(rows) == 3 == len(data["amplitudes"])
    for r, a in zip(rows, data["amplitudes"]):
        assert int(r["adc_bits"]) == data["adc_bits"] == 12
        assert float(r["noise_floor_db"]) == data["noise_floor_db"]
        assert set(a) <= set(r)
        assert float(r["worst_rms_rad"]) == a["worst_rms_rad"]


def test_check_o_yaml_writes_yaml(tmp_path):
    out = tmp_path / "r.yaml"
    r = run("check", PASS, FAIL, "-o", out)
    assert r.exit_code == 1                     # the verdict stands
    assert r.stdout == ""
    d = yaml.safe_load(out.read_text())
    assert d["passed"] is False
    assert [x["source"] for x in d["designs"]] == [str(PASS), str(FAIL)]
    assert [x["passed"] for x in d["designs"]] == [True, False]
    assert d == json.loads(run("check", PASS, FAIL, "--format", "json").stdout)


def test_check_o_table_and_junit_together(tmp_path):
    out, xml = tmp_path / "r.txt", tmp_path / "j.xml"
    r = run("check", PASS, "-o", out, "--junit-xml", xml)
    assert r.exit_code == 0 and r.stdout == ""
    assert out.read_text().startswith(f"PASS {PASS}\n") and "✓" in out.read_text()
    assert ET.parse(xml).getroot().get("tests") == "3"
    one_line(run("check", PASS, "-o", tmp_path / "same.xml", "--format", "json", "--junit-xml", tmp_path / "same.xml"),
             "are the same file")


def test_sweep_json_yaml_jsonl_agree(tmp_path):
    args = ["sweep", SWEEP, "--set", "sweep.noise_floor=[-100 dB, -110 dB]", "--set", "sweep.correlation=[0, 0.3]"]
    for ext in ("json", "yaml", "jsonl", "csv"):
        assert run(*args, "-o", tmp_path / f"r.{ext}").exit_code == 0
    as_json = json.loads((tmp_path / "r.json").read_text())
    assert yaml.safe_load((tmp_path / "r.yaml").read_text()) == as_json
    assert [json.loads(x) for x in (tmp_path / "r.jsonl").read_text().splitlines()] == as_json
    header = (tmp_path / "r.csv").read_text().splitlines()[0].split(",")
    assert list(as_json[0]) == header
    assert len(as_json) == 4                    # 2 floors x 2 correlations


@pytest.mark.slow
def test_sweep_plot_without_o_prints_the_table_not_csv(tmp_path):
    pytest.importorskip("matplotlib")
    args = ["sweep", SWEEP, "--set", "sweep.noise_floor=[-100 dB, -110 dB]", "--set", "sweep.correlation=[0, 0.3]", "--plot", tmp_path / "p.png"]
    r = run(*args)
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[0].split() == ["noise_floor_db", "correlation", "adc_bits", "sensitivity_v", "margin_db",
                                "achieved_angle_error_rad", "limited_by"]
    assert len(lines) == 5 and "," not in r.stdout
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    # asked for, CSV it is
    r = run(*args, "--format", "csv")
    assert r.stdout.startswith("noise_floor_db,correlation,feasible,")
    # and without --plot the default stays CSV on stdout
    assert run(*args[:6]).stdout.startswith("noise_floor_db,correlation,feasible,")


def test_sweep_table_is_refused_for_large_sweeps(tmp_path):
    one_line(run("sweep", SWEEP, "--format", "table", "--set",
                 "sweep.correlation={from: 0, to: 0.99, num: 1000}"), "--format table", "-o rows.csv")


# ------------------------------------------------------------------------------------- CI glue


def _hook():
    hooks = yaml.safe_load((ROOT / ".pre-commit-hooks.yaml").read_text())
    (hook,) = [h for h in hooks if h["id"] == "gyrocalc-check"]
    return hook


def _hook_command(hook, files):
    entry = shlex.split(hook["entry"])
    assert entry[0] == "gyrocalc"
    return [sys.executable, "-m", "gyrocalc", *entry[1:], *hook.get("args", []), *map(str, files)]


def test_pre_commit_hook_declaration():
    hook = _hook()
    assert hook["entry"] == "gyrocalc check" and hook["language"] == "python"
    assert hook.get("pass_filenames", True) is True
    files = re.compile(hook["files"])
    assert files.search("designs/readout.yaml") and files.search("designs/sub/readout.yml")
    assert not files.search("designs/readout.json") and not files.search("configs/readout.yaml")
    # documented, with an override of the path
    doc = (ROOT / "docs" / "ci.md").read_text()
    assert "gyrocalc-check" in doc and hook["files"] in doc
    blocks = [yaml.safe_load(b) for b in re.findall(r"^```yaml\n(.*?)^```", doc, re.M | re.S)]
    (config,) = [b for b in blocks if "repos" in b]
    (used,) = config["repos"][0]["hooks"]
    assert used["id"] == hook["id"] and re.search(used["files"], "hardware/readout/designs/a.yaml")


@pytest.mark.parametrize("design, code", [(PASS, 0), (FAIL, 1)])
def test_pre_commit_hook_runs_on_the_shipped_designs(design, code):
    r = subprocess.run(_hook_command(_hook(), [design.relative_to(ROOT)]), cwd=ROOT, env=ENV,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == code, r.stderr
    assert ("PASS " if code == 0 else "FAIL ") + str(design.relative_to(ROOT)) in r.stdout


def _workflow():
    doc = (ROOT / "docs" / "ci.md").read_text()
    blocks = [yaml.safe_load(b) for b in re.findall(r"^```yaml\n(.*?)^```", doc, re.M | re.S)]
    (wf,) = [b for b in blocks if "jobs" in b]
    return wf


def test_workflow_steps_name_the_command():
    wf = _workflow()
    assert (wf.get("on") or wf.get(True)) is not None        # PyYAML reads `on:` as True
    (job,) = wf["jobs"].values()
    steps = job["steps"]
    runs = [s.get("run", "") for s in steps]
    i = next(k for k, cmd in enumerate(runs) if "gyrocalc check" in cmd)
    assert runs[i] == "gyrocalc check configs/design-*.yaml --junit-xml report.xml"
    assert any("pip install" in cmd for cmd in runs[:i])      # installed before it runs
    after = steps[i + 1:]
    reporters = [s for s in after if s.get("uses", "").split("@")[0] in
                 ("mikepenz/action-junit-report", "dorny/test-reporter")]
    uploads = [s for s in after if s.get("uses", "").startswith("actions/upload-artifact@")]
    assert reporters and uploads
    for s in reporters + uploads:
        assert s["if"] == "always()"                          # a failed check is still published
    assert reporters[0]["with"].get("report_paths", reporters[0]["with"].get("path")) == "report.xml"
    assert uploads[0]["with"]["path"] == "report.xml"


def test_workflow_command_runs_and_its_junit_parses(tmp_path):
    wf = _workflow()
    (job,) = wf["jobs"].values()
    cmd = next(s["run"] for s in job["steps"] if "gyrocalc check" in s.get("run", ""))
    argv = shlex.split(cmd)
    assert argv[:2] == ["gyrocalc", "check"]
    xml = tmp_path / "report.xml"
    args = []
    for a in argv[2:]:                                        # the shell's part: globs and the path
        if a == "report.xml":
            args.append(str(xml))
        elif glob.has_magic(a):
            args += sorted(glob.glob(a, root_dir=ROOT))
        else:
            args.append(a)
    files = [a for a in args if a.endswith(".yaml")]
    assert {"configs/design-fail.yaml", "configs/design-pass.yaml"} <= set(files)
    r = subprocess.run([sys.executable, "-m", "gyrocalc", "check", *args], cwd=ROOT, env=ENV,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stderr                        # design-fail fails on purpose
    root = ET.parse(xml).getroot()
    assert root.tag == "testsuites"
    # one test case per check of each design (the error-budget design adds the noise and one per term)
    expected = sum(3 + (7 if "error-budget" in f else 0) for f in files)     # the noise and six terms
    assert (root.get("tests"), root.get("failures"), root.get("errors")) == (str(expected), "1", "0")
    assert [s.get("name") for s in root.findall("testsuite")] == files
    (failure,) = root.iter("failure")
    assert failure.get("message").startswith("angle_error failed: ")
