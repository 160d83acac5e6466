"""Nothing lost: the clean-up removes only the tool's own leftovers, temporary names fit
NAME_MAX, ``-o -`` is standard output, two outputs (or an output and an input) that are
one file are refused, and any file name gives well-formed reports."""

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from gyrocalc._io import Outputs, part_stem, resolve_output, stale_parts, write_atomic
from gyrocalc.errors import GyrocalcError
from gyrocalc.report import LoadError, junit_xml
from test_outputs import one_line, run  # the in-process CLI and its one-line-error check

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
BASELINE = CONFIGS / "hrg-baseline.yaml"
SWEEP = CONFIGS / "sweep-noise-floor.yaml"
PASS = CONFIGS / "design-pass.yaml"
FAIL = CONFIGS / "design-fail.yaml"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
#: the quick sweep of tests/test_outputs.py: 4 points
SMALL_SWEEP = ["--set", "sweep.noise_floor=[-100 dB, -110 dB]", "--set", "sweep.correlation=[0, 0.3]"]


def gyrocalc(*args, env=None):
    """The CLI of this tree in a subprocess; ``args`` may be bytes (non-UTF-8 file names)."""
    argv = [a if isinstance(a, bytes) else str(a) for a in args]
    return subprocess.run([sys.executable, "-m", "gyrocalc", *argv], env={**ENV, **(env or {})},
                          capture_output=True, timeout=120)


def dead_pid() -> int:
    """The PID of a process that has exited (and been reaped)."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def own_part(target: Path, pid: int, token: str = "0123456789abcdef") -> Path:
    """A part's name as this tool makes it for ``target`` (``.STEM.gyrocalc-PID-TOKEN.part``)."""
    return target.parent / f".{part_stem(target.name)}.gyrocalc-{pid}-{token}.part"


# ---------------------------------------------------------------------------------------
# the clean-up removes only its own leftovers


def test_cleanup_leaves_look_alike_files_alone(tmp_path):
    out = tmp_path / "out.json"
    pid = dead_pid()
    keep = {
        ".out.json.999999.my-notes.part": "notes",               # the user's file of the report
        f".out.json.{pid}.abcd1234.part": "old format",           # not the exact pattern
        f".out.json.gyrocalc-{pid}-0123abcd.part": "short token",
        f".out.json.gyrocalc-{pid}-0123456789ABCDEF.part": "upper-case token",
        f".out.json.bak.gyrocalc-{pid}-0123456789abcdef.part": "another target's part",
        f".out.json.gyrocalc-{pid}-0123456789abcdef.part.txt": "another suffix",
        f".out.json.gyrocalc-{os.getpid()}-0123456789abcdef.part": "a live process's part",
        ".out.json.gyrocalc-9999999999-0123456789abcdef.part": "a PID beyond any system's range",
    }
    for name, text in keep.items():
        (tmp_path / name).write_text(text)
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    link = own_part(out, pid, "fedcba9876543210")
    link.symlink_to(victim)                                        # the pattern, but a symlink
    folder = own_part(out, pid, "00000000ffffffff")
    folder.mkdir()                                                 # the pattern, but a folder
    leftover = own_part(out, pid)
    leftover.write_text("partial")                                 # a real leftover of a killed run

    r = run("solve", BASELINE, "-o", out)
    assert r.exit_code == 0, r.output
    assert f"note: removed {leftover}, left by an interrupted run" in r.stderr
    assert not leftover.exists()
    for name, text in keep.items():
        assert (tmp_path / name).read_text() == text, name
    assert link.is_symlink() and victim.read_text() == "keep me" and folder.is_dir()
    assert r.stderr.count("note: removed") == 1, r.stderr
    assert json.loads(out.read_text())["cases"]


@pytest.mark.skipif(not hasattr(os, "getuid") or os.getuid() != 0, reason="chown to another user needs root")
def test_cleanup_leaves_another_users_part_alone(tmp_path):
    out = tmp_path / "out.json"
    theirs = own_part(out, dead_pid())
    theirs.write_text("theirs")
    os.chown(theirs, 54321, 54321)
    assert stale_parts(out) == []
    write_atomic(out, "{}\n")
    assert theirs.read_text() == "theirs"


def test_a_live_writers_part_is_not_stale(tmp_path):
    out = tmp_path / "out.json"
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = own_part(out, p.pid)
        live.write_text("being written")
        assert stale_parts(out) == []
    finally:
        p.kill()
        p.wait()
    assert stale_parts(out) == [live]


def test_parts_are_named_by_the_exact_pattern_the_cleanup_owns(tmp_path):
    out = tmp_path / "out.json"
    seen = []

    def writer(fh):
        seen.extend(p.name for p in tmp_path.iterdir() if p.name.endswith(".part"))
        fh.write("{}\n")

    with Outputs() as o:
        o.write(resolve_output(out), writer)
    assert len(seen) == 1
    name = seen[0]
    assert name.startswith(f".out.json.gyrocalc-{os.getpid()}-") and name.endswith(".part")
    token = name[len(f".out.json.gyrocalc-{os.getpid()}-"):-len(".part")]
    assert len(token) == 16 and all(c in "0123456789abcdef" for c in token)
    assert out.read_text() == "{}\n" and not list(tmp_path.glob(".*.part"))


# ---------------------------------------------------------------------------------------
# the temporary name fits NAME_MAX for any valid output name


@pytest.mark.parametrize("name", ["a" * 250 + ".json",            # 255 bytes, the longest valid name
                                  "\u00e9" * 125 + ".json",         # 255 bytes of UTF-8, 130 characters
                                  "b" * 200 + ".json"])
def test_longest_valid_output_names_are_written(tmp_path, name):
    assert len(os.fsencode(name)) <= 255
    out = tmp_path / name
    r = run("schema", "-o", out)
    assert r.exit_code == 0, r.output
    assert json.loads(out.read_text())["properties"]
    assert not list(tmp_path.glob(".*.part"))


def test_a_long_names_leftover_is_found_and_removed(tmp_path):
    out = tmp_path / ("c" * 240 + ".json")
    stem = part_stem(out.name)
    assert len(os.fsencode(stem)) <= 200 and stem != out.name and stem == part_stem(out.name)
    assert part_stem("d" * 240 + ".json") != stem                 # the hash tells long names apart
    leftover = own_part(out, dead_pid())
    assert len(os.fsencode(leftover.name)) <= 255
    leftover.write_text("partial")
    notes = write_atomic(out, "{}\n")
    assert notes == [f"removed {leftover}, left by an interrupted run"]
    assert not leftover.exists() and out.read_text() == "{}\n"


# ---------------------------------------------------------------------------------------
# -o NAME/ and -o '' are errors; -o - is standard output


@pytest.mark.parametrize("bad,says", [("new.json/", "ends with a slash"), ("", "an empty file name"),
                                      ("new.json/.", "names a folder")])
@pytest.mark.parametrize("argv", [["solve", BASELINE], ["schema"], ["sweep", SWEEP], ["check", PASS],
                                  ["error", "--u1", "0.3", "--u2", "1", "--sigma", "0.05"]])
def test_output_name_that_is_no_file_name_is_an_error(tmp_path, monkeypatch, argv, bad, says):
    monkeypatch.chdir(tmp_path)
    r = run(*argv, "-o", bad)
    one_line(r, f"-o {bad}" if bad else "-o ''", says)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("option,argv", [("--junit-xml", ["check", PASS]), ("--plot", ["sweep", SWEEP])])
def test_other_output_options_refuse_a_trailing_slash(tmp_path, monkeypatch, option, argv):
    monkeypatch.chdir(tmp_path)
    name = "report.xml/" if option == "--junit-xml" else "bits.png/"
    one_line(run(*argv, option, name), f"{option} {name}", "ends with a slash")
    assert list(tmp_path.iterdir()) == []


def test_init_refuses_a_trailing_slash(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line(run("init", "new.yaml/"), "new.yaml/", "ends with a slash")
    assert list(tmp_path.iterdir()) == []


def test_the_api_refuses_dash_and_empty_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name, says in [("-", "standard output"), ("", "empty file name"), ("x.json/", "ends with a slash")]:
        with pytest.raises(GyrocalcError, match=says):
            write_atomic(name, "text")
        with pytest.raises(GyrocalcError, match=says):
            resolve_output(name)
    assert list(tmp_path.iterdir()) == []


# each command with quick inputs and the JSON keys its output has
DASH_COMMANDS = {
    "solve": (["solve", BASELINE, "--format", "json"], {"requirements", "cases"}),
    "error": (["error", "--u1", "0.3", "--u2", "1", "--sigma", "0.05", "--format", "json"], {"inputs"}),
    "simulate": (["simulate", BASELINE, "--adc-bits", "12", "--noise-floor", "-70 dB", "--angles", "4",
                  "--trials", "20", "--target", "1 deg", "--format", "json"], {"adc_bits", "verdict"}),
    "sweep": (["sweep", SWEEP, *SMALL_SWEEP, "--format", "json"], None),
    "check": (["check", PASS, "--format", "json"], {"passed", "designs"}),
    "schema": (["schema"], {"$schema", "properties"}),
}


@pytest.mark.parametrize("command", sorted(DASH_COMMANDS))
def test_dash_output_is_standard_output(tmp_path, monkeypatch, command):
    monkeypatch.chdir(tmp_path)
    argv, keys = DASH_COMMANDS[command]
    r = run(*argv, "-o", "-")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    if keys is None:
        assert isinstance(data, list) and len(data) == 4
    else:
        assert keys <= set(data)
    assert not (tmp_path / "-").exists() and list(tmp_path.iterdir()) == []
    if command in ("schema", "check", "error"):                     # quick ones: the same as without -o
        assert run(*argv).stdout == r.stdout


def test_dash_output_without_format_is_the_default_format(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = run("sweep", SWEEP, *SMALL_SWEEP, "-o", "-")
    assert r.exit_code == 0 and r.stdout.startswith("noise_floor_db,")  # csv, as on stdout
    assert list(tmp_path.iterdir()) == []


def test_junit_xml_dash_prints_the_xml(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = run("check", PASS, "--junit-xml", "-")
    assert r.exit_code == 0, r.output
    root = ET.fromstring(r.stdout)
    assert root.tag == "testsuites" and root.get("failures") == "0"
    assert list(tmp_path.iterdir()) == []
    # with -o FILE, the report goes to the file and the XML to stdout
    r = run("check", PASS, FAIL, "--junit-xml", "-", "-o", "report.json")
    assert r.exit_code == 1, r.output
    assert ET.fromstring(r.stdout).get("failures") != "0"
    assert json.loads((tmp_path / "report.json").read_text())["passed"] is False
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]


@pytest.mark.parametrize("output", ["-", "/dev/stdout"])
def test_both_reports_on_standard_output_is_an_error(tmp_path, monkeypatch, output):
    monkeypatch.chdir(tmp_path)
    one_line(run("check", PASS, "-o", output, "--junit-xml", "-"), f"-o {output}", "--junit-xml -",
             "standard output")
    assert list(tmp_path.iterdir()) == []


def test_sweep_plot_dash_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line(run("sweep", SWEEP, *SMALL_SWEEP, "--plot", "-"), "--plot -", "file name")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------
# two outputs, or an output and an input, that are one file


def _same_file_forms(tmp_path: Path):
    """(report, junit) name pairs that are one existing file: hard link, symlink, another path."""
    r = tmp_path / "r.yaml"
    r.write_text("old report\n")
    os.link(r, tmp_path / "hard.xml")
    (tmp_path / "soft.xml").symlink_to(r)
    (tmp_path / "sub").mkdir()
    return {"hard link": "hard.xml", "symlink": "soft.xml", "another path": "sub/../r.yaml"}


@pytest.mark.parametrize("form", ["hard link", "symlink", "another path"])
def test_check_report_and_junit_that_are_one_file_are_refused(tmp_path, monkeypatch, form):
    monkeypatch.chdir(tmp_path)
    junit = _same_file_forms(tmp_path)[form]
    r = run("check", PASS, "-o", "r.yaml", "--junit-xml", junit)
    one_line(r, "-o r.yaml", f"--junit-xml {junit}", "same file")
    assert (tmp_path / "r.yaml").read_text() == "old report\n"
    assert not list(tmp_path.glob(".*.part"))


def test_check_report_and_junit_new_files_by_two_paths_are_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    one_line(run("check", PASS, "-o", "new.yaml", "--junit-xml", "sub/../new.yaml"), "same file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sub"]


def test_sweep_rows_and_plot_hard_links_are_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "rows.csv").write_text("old\n")
    os.link(tmp_path / "rows.csv", tmp_path / "bits.png")
    one_line(run("sweep", SWEEP, *SMALL_SWEEP, "-o", "rows.csv", "--plot", "bits.png"), "same file")
    assert (tmp_path / "rows.csv").read_text() == "old\n"


@pytest.mark.parametrize("option", ["-o", "--junit-xml"])
def test_an_output_that_is_a_hard_link_of_the_input_is_refused(tmp_path, monkeypatch, option):
    monkeypatch.chdir(tmp_path)
    design = tmp_path / "d.yaml"
    design.write_text(PASS.read_text())
    os.link(design, tmp_path / "d-link.yaml")
    one_line(run("check", design, option, "d-link.yaml"), f"{option} d-link.yaml", "is the input file")
    assert design.read_text() == PASS.read_text()


def test_same_file_compares_identity_not_names(tmp_path):
    a = tmp_path / "a.txt"
    a.write_text("x")
    os.link(a, tmp_path / "b.txt")
    (tmp_path / "c.txt").write_text("x")
    ta, tb, tc = (resolve_output(tmp_path / n) for n in ("a.txt", "b.txt", "c.txt"))
    assert ta.same_file(tb) and not ta.same_file(tc)
    assert not ta.same_file(resolve_output(tmp_path / "new.txt"))
    assert resolve_output(tmp_path / "new.txt").same_file(resolve_output(tmp_path / "." / "new.txt"))


# ---------------------------------------------------------------------------------------
# reports for file names with control characters or non-UTF-8 bytes


def test_junit_xml_is_well_formed_for_any_name_and_message():
    names = ["ctl\x01\x1b.yaml", "bad-\udcff.yaml", "lone-\ud800.yaml", "nul\x00.yaml", "ok-\u00e9.yaml"]
    reports = [LoadError(n, "SpecError\x07", f"{n}:1: broken \x0b value \ufffe") for n in names]
    root = ET.fromstring(junit_xml(reports))
    got = [s.get("name") for s in root]
    assert got == ["ctl\\x01\\x1b.yaml", "bad-\\xff.yaml", "lone-\\ud800.yaml", "nul\\x00.yaml", "ok-\u00e9.yaml"]
    errors = root.findall(".//error")
    assert errors[0].get("message") == "ctl\\x01\\x1b.yaml:1: broken \\x0b value \\ufffe"
    assert errors[0].get("type") == "SpecError\\x07"
    assert "\ttab\nline" in ET.fromstring(junit_xml([LoadError("t.yaml", "E", "\ttab\nline")])).find(
        ".//error").text


def test_check_reports_for_a_name_with_control_characters(tmp_path):
    design = tmp_path / "ctl\x01\x1b.yaml"
    design.write_text(FAIL.read_text())
    broken = tmp_path / "broken\x02.yaml"
    broken.write_text("x: [\n")
    r = gyrocalc("check", design, broken, "--junit-xml", tmp_path / "j.xml", "-o", tmp_path / "r.yaml")
    assert r.returncode == 2, r.stderr                              # a file that does not load: bad input
    assert b"Traceback" not in r.stderr
    root = ET.parse(tmp_path / "j.xml").getroot()
    assert [s.get("name") for s in root] == [str(tmp_path / "ctl\\x01\\x1b.yaml"),
                                             str(tmp_path / "broken\\x02.yaml")]
    assert root.get("failures") != "0" and root.get("errors") == "1"
    shown = str(tmp_path / "ctl\\x01\\x1b.yaml")                  # the name as reports show it
    assert yaml.safe_load((tmp_path / "r.yaml").read_text())["designs"][0]["source"] == shown
    r = gyrocalc("check", design)                                   # the table: no raw escape to the terminal
    assert r.returncode == 1 and shown.encode() in r.stdout and b"\x1b" not in r.stdout, r.stdout


@pytest.mark.skipif(sys.platform != "linux", reason="file names of arbitrary bytes: Linux file systems")
def test_check_reports_for_a_name_that_is_not_utf8(tmp_path):
    raw = os.fsencode(tmp_path) + b"/design-\xff.yaml"
    try:
        with open(raw, "wb") as fh:
            fh.write(PASS.read_bytes())
    except OSError:  # pragma: no cover - a file system that wants UTF-8 names
        pytest.skip("the file system refuses non-UTF-8 names")
    shown = str(tmp_path / "design-\\xff.yaml")
    name = os.fsdecode(raw)                                         # 'design-\udcff.yaml', as argv gives it
    r = run("check", name, "--junit-xml", tmp_path / "j.xml", "-o", tmp_path / "r.json")
    assert r.exit_code == 0, r.output
    root = ET.parse(tmp_path / "j.xml").getroot()
    assert [s.get("name") for s in root] == [shown] and root.get("failures") == "0"
    assert json.loads((tmp_path / "r.json").read_text())["designs"][0]["source"] == shown
    for out in ("r.yaml", "r.txt"):
        r = run("check", name, "-o", tmp_path / out)
        assert r.exit_code == 0, (out, r.output)
        (tmp_path / out).read_text(encoding="utf-8")               # valid UTF-8
    assert shown in (tmp_path / "r.txt").read_text(encoding="utf-8")
    broken = os.fsencode(tmp_path) + b"/broken-\xff.yaml"
    with open(broken, "wb") as fh:
        fh.write(b"x: [\n")
    r = run("check", os.fsdecode(broken), "--junit-xml", tmp_path / "j2.xml")
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and len(r.stderr.splitlines()) == 1, r.output
    assert ET.parse(tmp_path / "j2.xml").getroot().find(".//error") is not None
    # a real process: the name as bytes in argv, the reports on a strict UTF-8 stdout
    strict = {"PYTHONIOENCODING": "utf-8"}
    r = gyrocalc("check", raw, "--junit-xml", "-", env=strict)
    assert r.returncode == 0 and b"Traceback" not in r.stderr, r.stderr
    assert [s.get("name") for s in ET.fromstring(r.stdout)] == [shown]
    r = gyrocalc("check", raw, env=strict)
    assert r.returncode == 0 and b"Traceback" not in r.stderr and shown.encode() in r.stdout, r.stderr


def test_an_error_naming_a_file_with_esc_does_not_drive_the_terminal(tmp_path):
    """The file name of an error message is shown with its control characters escaped:
    an ESC in it would otherwise reach a terminal raw (click strips ANSI sequences only
    when it believes the stream is not a terminal: color=True is a terminal's case)."""
    bad = tmp_path / "e\x1b[31m.yaml"
    bad.write_text("target: [\n")
    r = run("solve", bad, color=True)
    assert r.exit_code == 2 and "\x1b" not in r.stderr, repr(r.stderr)
    assert "e\\x1b[31m.yaml" in r.stderr and len(r.stderr.splitlines()) == 1
