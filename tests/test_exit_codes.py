"""Exit statuses that gate CI: 1 is the design's verdict only, 3 an internal error.

* ``solve --fail-if-infeasible``: 1 when any noise floor is infeasible, the output
  written in full first;
* ``simulate``: 0 "meets", 1 "misses", "inconclusive" 0 (1 with ``--strict``);
* an exception none of the handled failures (a bug): 3, one line on stderr, never 1, and
  no output file half-written.
"""

from __future__ import annotations

import json
import math
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from gyrocalc.cli import main
from gyrocalc.cli.simulate import verdict_status
from gyrocalc.errors import ExitStatus
from closed_pipe import into_closed_pipe

ROOT = Path(__file__).resolve().parent.parent
BASELINE = str(ROOT / "configs" / "hrg-baseline.yaml")
QUICK_SWEEP = str(ROOT / "tests" / "data" / "sweep-quick.yaml")
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}

HINT = "(a bug in gyrocalc; rerun with --traceback for the details)"

#: 12 bits at -70 dB (dithered: a quick worst-angle search), a small run: 0.26 deg (README)
DITHERED = ["simulate", BASELINE, "--adc-bits", "12", "--noise-floor", "-70 dB", "--angles", "4", "--trials", "50"]
#: against the baseline's 0.01 deg: missed by far
MISSES = DITHERED
#: against 1 deg: met by far
MEETS = DITHERED + ["--target", "1 deg"]
#: a floor the baseline's target cannot reach (above the -97.9 dBFS limit) beside one it can
INFEASIBLE = ["solve", BASELINE, "--noise-floor", "-110 dB", "--noise-floor", "-20 dB"]


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_exit_status_values():
    # the table of README and docs/ci.md
    assert [int(s) for s in (ExitStatus.OK, ExitStatus.CHECK_FAILED, ExitStatus.BAD_INPUT, ExitStatus.INTERNAL,
                             ExitStatus.HANGUP, ExitStatus.INTERRUPTED, ExitStatus.TERMINATED)] == \
        [0, 1, 2, 3, 129, 130, 143]


# ---------------------------------------------------------------------------------------
# solve --fail-if-infeasible


def test_solve_fail_if_infeasible_exits_1_after_the_whole_output():
    plain = run(*INFEASIBLE)
    gated = run(*INFEASIBLE, "--fail-if-infeasible")
    assert plain.exit_code == 0, plain.stderr
    assert gated.exit_code == 1, gated.stderr
    # the output is the same, in full: the table ends with the infeasible floor's reason
    assert gated.stdout == plain.stdout and gated.stderr == plain.stderr
    assert "-20 dBFS: limited by the front-end noise" in gated.stdout


def test_solve_fail_if_infeasible_json_and_file(tmp_path):
    gated = run(*INFEASIBLE, "--fail-if-infeasible", "--format", "json")
    assert gated.exit_code == 1
    cases = json.loads(gated.stdout)["cases"]
    assert [c["feasible"] for c in cases] == [True, False]
    out = tmp_path / "cases.json"
    gated = run(*INFEASIBLE, "--fail-if-infeasible", "-o", out)
    assert gated.exit_code == 1 and json.loads(out.read_text())["cases"] == cases


def test_solve_fail_if_infeasible_passes_a_feasible_spec():
    r = run("solve", BASELINE, "--noise-floor", "-110 dB", "--fail-if-infeasible")
    assert r.exit_code == 0, r.stderr
    assert "infeasible" not in r.stdout


# ---------------------------------------------------------------------------------------
# simulate: the verdict is the status


@pytest.mark.parametrize("verdict, strict, status", [
    ("meets", False, 0), ("meets", True, 0), ("misses", False, 1), ("misses", True, 1),
    ("inconclusive", False, 0), ("inconclusive", True, 1),
])
def test_verdict_status(verdict, strict, status):
    assert verdict_status(verdict, strict) == status


def test_simulate_misses_exits_1_meets_0():
    r = run(*MISSES, "--format", "json")
    assert r.exit_code == 1, r.stderr
    assert json.loads(r.stdout)["verdict"] == "misses"
    r = run(*MEETS, "--format", "json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["verdict"] == "meets"


def test_simulate_inconclusive_exits_0_unless_strict():
    # the same run (same seed and counts) against a target at its own simulated worst
    # case: within 2 standard errors of it by construction, so inconclusive
    first = run(*DITHERED, "--format", "json")
    data = json.loads(first.stdout)
    target = f"{math.degrees(data['achieved_angle_error_rad']):.9g} deg"
    r = run(*DITHERED, "--target", target)
    assert r.exit_code == 0, r.stderr
    assert "(within 2 standard errors: run more --trials)" in r.stdout  # the text it always had
    strict = run(*DITHERED, "--target", target, "--strict")
    assert strict.exit_code == 1
    assert strict.stdout == r.stdout


def test_simulate_writes_its_file_before_the_status(tmp_path):
    out = tmp_path / "sim.json"
    r = run(*MISSES, "-o", out)
    assert r.exit_code == 1 and json.loads(out.read_text())["verdict"] == "misses"


@pytest.mark.parametrize("args, status", [
    (MISSES, 1), (INFEASIBLE + ["--fail-if-infeasible"], 1), (INFEASIBLE, 0),
])
def test_closed_pipe_keeps_the_verdict(args, status):
    r = into_closed_pipe(args, ENV)
    assert r.returncode == status, r.stderr
    assert "Traceback" not in r.stderr


# ---------------------------------------------------------------------------------------
# an internal error: exit 3, one line


def _boom(message="float division by zero", kind=ZeroDivisionError):
    def raising(*args, **kwargs):
        raise kind(message)

    return raising


def test_internal_error_is_one_line_and_exit_3(monkeypatch):
    monkeypatch.setattr("gyrocalc.budget.solve", _boom())
    r = run("solve", BASELINE)
    assert r.exit_code == 3
    assert r.stderr == f"internal error: ZeroDivisionError: float division by zero {HINT}\n"
    assert r.stdout == ""


def test_internal_error_through_the_groups_main(monkeypatch, capsys):
    monkeypatch.setattr("gyrocalc.budget.solve", _boom())
    assert main.main(["solve", BASELINE], standalone_mode=False) == ExitStatus.INTERNAL
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.parametrize("kind, message, shown", [
    (RuntimeError, "", "RuntimeError"),  # no text: the type alone
    (KeyError, "adc_bits", "KeyError: 'adc_bits'"),
    (ValueError, "first line\n  second line", "ValueError: first line second line"),  # one line
    (AssertionError, "x" * 5000, None),  # cut, still one line
])
def test_internal_error_message_forms(monkeypatch, kind, message, shown):
    monkeypatch.setattr("gyrocalc.budget.solve", _boom(message, kind))
    r = run("solve", BASELINE)
    assert r.exit_code == 3
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("internal error: ") and r.stderr.endswith(HINT + "\n")
    if shown is not None:
        assert r.stderr == f"internal error: {shown} {HINT}\n"
    else:
        assert len(r.stderr) < 1000


@pytest.mark.parametrize("command, target", [
    (["check", str(ROOT / "configs" / "design-pass.yaml")], "gyrocalc.checks.check_design"),
    (MISSES, "gyrocalc.readout.simulate_readout"),
    (["sweep", QUICK_SWEEP], "gyrocalc.sweep.format_chunk"),
    (["error", "--u1", "1 V", "--u2", "1 V", "--sigma", "1 mV", "--method", "linear"],
     "gyrocalc.forward.forward_errors"),
])
def test_internal_error_in_every_command(monkeypatch, command, target):
    monkeypatch.setattr(target, _boom("bug", IndexError))
    r = run(*command)
    assert r.exit_code == 3, (r.exit_code, r.stderr)
    assert r.stderr.splitlines()[-1] == f"internal error: IndexError: bug {HINT}"


def test_traceback_shows_the_traceback_and_exits_3(monkeypatch):
    monkeypatch.setattr("gyrocalc.budget.solve", _boom())
    r = run("--traceback", "solve", BASELINE)
    assert r.exit_code == 3
    assert r.stderr.startswith("Traceback (most recent call last):")
    assert r.stderr.rstrip().endswith("ZeroDivisionError: float division by zero")


def test_internal_error_in_a_subprocess_exits_3():
    # a real process: the status the shell sees, with a core function made to fail
    code = ("import sys, gyrocalc.budget as b\n"
            "b.solve = lambda *a, **k: 1 / 0\n"
            "from gyrocalc.cli import main\n"
            "main()\n")
    r = subprocess.run([sys.executable, "-c", code, "solve", BASELINE], env=ENV, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 3
    assert r.stderr == f"internal error: ZeroDivisionError: division by zero {HINT}\n"


# ---------------------------------------------------------------------------------------
# nothing half-written


def test_internal_error_while_a_file_is_written_leaves_it_as_it_was(monkeypatch, tmp_path):
    # the sweep's rows stream into the file chunk by chunk: the second chunk fails
    import gyrocalc.sweep as sweep

    real, calls = sweep.format_chunk, []

    def failing_second(*args, **kwargs):
        calls.append(1)
        if len(calls) > 1:
            raise ZeroDivisionError("float division by zero")
        return real(*args, **kwargs)

    monkeypatch.setattr(sweep, "CHUNK_SIZE", 1)
    monkeypatch.setattr(sweep, "format_chunk", failing_second)
    new = tmp_path / "rows.csv"
    r = run("sweep", QUICK_SWEEP, "-o", new)
    assert r.exit_code == 3 and len(calls) == 2, r.stderr
    assert not new.exists()
    old = tmp_path / "old.csv"
    old.write_text("what was there\n", encoding="utf-8")
    calls.clear()
    r = run("sweep", QUICK_SWEEP, "-o", old)
    assert r.exit_code == 3
    assert old.read_text(encoding="utf-8") == "what was there\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.csv"]  # no .part left


def test_internal_error_before_a_file_leaves_none(monkeypatch, tmp_path):
    monkeypatch.setattr("gyrocalc.report.rows_to_csv", _boom())
    out = tmp_path / "cases.csv"
    r = run("solve", BASELINE, "-o", out)
    assert r.exit_code == 3
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------
# docs/ci.md: the gating steps, on the shipped files


def _gating_steps():
    doc = (ROOT / "docs" / "ci.md").read_text(encoding="utf-8")
    blocks = [yaml.safe_load(b) for b in re.findall(r"^```yaml\n(.*?)^```", doc, re.M | re.S)]
    (steps,) = [b for b in blocks if isinstance(b, list) and any("--fail-if-infeasible" in s.get("run", "")
                                                                   for s in b)]
    return steps


@pytest.mark.parametrize("spec, design, status", [
    pytest.param("hrg-datasheet", "design-pass", (0, 0), marks=pytest.mark.slow),  # design-pass: 20 s
    # the baseline's floors above -97.9 dBFS are infeasible; design-fail misses its target
    ("hrg-baseline", "design-fail", (1, 1)),
])
def test_ci_gating_steps_run(tmp_path, spec, design, status):
    steps = _gating_steps()
    runs = [s["run"] for s in steps if "run" in s]
    assert [shlex.split(r)[:2] for r in runs] == [["gyrocalc", "solve"], ["gyrocalc", "simulate"]]
    upload = next(s for s in steps if s.get("uses", "").startswith("actions/upload-artifact@"))
    assert upload["if"] == "always()"
    outputs = set(upload["with"]["path"].split())
    files = {"specs/readout.yaml": str(ROOT / "configs" / f"{spec}.yaml"),
             "designs/readout.yaml": str(ROOT / "configs" / f"{design}.yaml")}
    for cmd, expected in zip(runs, status):
        argv = [files.get(a, str(tmp_path / a) if a in outputs else a) for a in shlex.split(cmd)[1:]]
        r = run(*argv)
        assert r.exit_code == expected, (cmd, r.stderr)
        written = [a for a in argv if a.startswith(str(tmp_path))]
        assert written and all(json.loads(Path(w).read_text()) for w in written)
