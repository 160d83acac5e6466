"""What reaches a terminal: non-UTF-8 streams, closed streams, COLUMNS, one-line errors, long values.

* a stream whose encoding cannot encode µ, °, ≤, →, ✓ ... gets ASCII stand-ins (u, deg,
  <=, ->, OK), decided per character by the codec; the exit status is the normal one;
* a closed stdout (``>&-``) is exit 2 with one line on stderr, a closed stderr drops the
  notes and keeps the command's status; never a traceback;
* an unusable COLUMNS (0, -5, abc, ², ...) is ignored, a tiny one raised to MIN_COLUMNS;
* click's usage errors are one line ``error: ...``; long values in messages are cut.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from gyrocalc._terminal import (ASCII, MAX_COLUMNS, MIN_COLUMNS, ClosedStream, TextFilter, shorten,
                                shorten_message, terminal_columns, terminal_environ, to_ascii)
from gyrocalc.cli import main

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
BASELINE = str(CONFIGS / "hrg-baseline.yaml")
DATASHEET = str(CONFIGS / "hrg-datasheet.yaml")
DESIGN_PASS = str(CONFIGS / "design-pass.yaml")
DESIGN_FAIL = str(CONFIGS / "design-fail.yaml")
SWEEP = str(CONFIGS / "sweep-noise-floor.yaml")
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
ENV.pop("COLUMNS", None)
ENV.pop("LINES", None)


def _package_characters() -> set:
    """Every non-ASCII character in the package's sources and data (what it can print)."""
    chars = set()
    for p in (ROOT / "gyrocalc").rglob("*"):
        if p.is_file() and p.suffix in (".py", ".yaml", ".json"):
            chars |= {c for c in p.read_text(encoding="utf-8") if not c.isascii()}
    return chars


# ---------------------------------------------------------------------------------------
# the stand-ins


def test_every_character_the_package_prints_has_a_readable_stand_in():
    chars = _package_characters()
    assert {"µ", "°", "≤", "→", "✓", "✗", "√", "±", "σ", "α"} <= chars  # the grep finds them
    for c in sorted(chars):
        s = to_ascii(c, "ascii")
        assert s.isascii() and s.isprintable() and s, (c, s)
        assert "\\u" not in s and "\\x" not in s, f"{c!r} ({hex(ord(c))}) has no stand-in, got {s}"


@pytest.mark.parametrize("text, ascii_", [
    ("σ ≤ 3 µV/√Hz", "sigma <= 3 uV/sqrt(Hz)"),
    ("α = 30°, 5 ″, 2 ′", "alpha = 30 deg, 5 \", 2 '"),
    ("✓ pass ✗ fail", "OK pass FAIL fail"),
    ("± 2 × 3 … a → b ≥ c — d − e", "+/- 2 x 3 ... a -> b >= c - d - e"),
    ("σα*", "sigma_alpha*"),
    ("s2²", "s2^2"),
    ("Δφ", "Delta_phi"),
    ("━━┃┏", "--|+"),
])
def test_stand_ins(text, ascii_):
    assert to_ascii(text, "ascii") == ascii_


def test_a_users_characters_are_escaped_not_look_alikes():
    # a file name's é or a full-width digit must not print as the ASCII it resembles
    assert to_ascii("spéc.yaml", "ascii") == "sp\\xe9c.yaml"
    assert to_ascii("\uff11", "ascii") == "\\uff11"
    assert to_ascii("bad\udcffname", "utf-8") == "bad\\xffname"  # a non-UTF-8 byte (surrogateescape)


def test_the_codec_decides_not_the_locale():
    # cp1252 (Windows consoles) has µ, ° and ±, not ≤ or ✓
    assert to_ascii("µ ° ± ≤ ✓", "cp1252") == "µ ° ± <= OK"
    assert to_ascii("µ ° ± ≤ ✓", "utf-8") == "µ ° ± ≤ ✓"
    assert to_ascii("µ ≤", "latin-1") == "µ <="
    assert to_ascii("µ ≤", "no-such-codec") == "u <="
    assert all(to_ascii(c, "ascii") == s for c, s in ASCII.items() if c not in "°√")


def test_text_filter_hides_the_buffer_and_passes_the_rest():
    import io

    raw = io.TextIOWrapper(io.BytesIO(), encoding="ascii")
    f = TextFilter(raw)
    assert f.write("≤ 3 µV") == len("<= 3 uV")
    assert f.encoding == "ascii" and not hasattr(f, "buffer")  # click must not re-wrap it as UTF-8
    # bytes, as click >= 8.5 echoes its completion script, are UTF-8 text
    assert f.write("µ".encode() + b" V") == len("u V")
    with pytest.raises(TypeError, match="must be str"):
        f.write(3)
    f.flush()
    assert raw.buffer.getvalue() == b"<= 3 uVu V"


def test_closed_stream():
    out, err = ClosedStream("standard output"), ClosedStream("standard error", discard=True)
    assert out.write("") == 0 and not out.isatty()
    with pytest.raises(OSError, match="standard output is closed"):
        out.write("x")
    assert err.write("note: x\n") == 8


def test_a_failing_stderr_drops_the_text():
    class Gone:
        encoding = "utf-8"

        def write(self, text):
            raise OSError(9, "Bad file descriptor")

        def flush(self):
            raise OSError(9, "Bad file descriptor")

    err = TextFilter(Gone(), drop_on_error=True)
    assert err.write("warning: x\n") == 11
    err.flush()
    with pytest.raises(OSError, match="Bad file descriptor"):
        TextFilter(Gone()).write("rows\n")  # stdout: the error is the command's


# ---------------------------------------------------------------------------------------
# non-UTF-8 streams, in process (click's runner with the stream's charset)

COMMANDS = [
    (["solve", DATASHEET], 0),
    (["solve", BASELINE, "--format", "yaml"], 0),
    (["solve", BASELINE, "--format", "json"], 0),
    (["solve", str(CONFIGS / "hrg-error-budget.yaml")], 0),
    (["error", "--u1", "30 mV", "--u2", "1 V", "--sigma", "5 mV", "--trials", "200"], 0),
    (["check", DESIGN_PASS], 0),
    (["check", DESIGN_FAIL], 1),
    (["check", str(CONFIGS / "design-error-budget.yaml")], 0),
    (["schema"], 0),
    (["init", "-"], 0),
    (["--help"], 0),
    *[([c, "--help"], 0) for c in ("solve", "error", "simulate", "sweep", "check", "schema", "init")],
    (["solve", BASELINE, "--target", "5 µrad≤"], 2),
]
#: heavier commands, in the slow tier
SLOW_COMMANDS = [(["simulate", BASELINE, "--trials", "20", "--angles", "8"], 0), (["sweep", SWEEP], 0),
                 (["sweep", SWEEP, "--format", "table"], 0)]


#: the in-process matrix: every command in ASCII, a few in cp1252 (the full matrix in real
#: processes is test_every_command_on_non_utf8_terminals, marked slow)
MATRIX = [("ascii", *c) for c in COMMANDS] + [("cp1252", *c) for c in COMMANDS if c[0][0] in ("check", "init")]


@pytest.mark.parametrize("charset, args, status", MATRIX,
                         ids=[f"{m[0]}-" + " ".join(Path(a).name for a in m[1]) for m in MATRIX])
def test_a_non_utf8_stream_gets_ascii(charset, args, status):
    r = CliRunner(charset=charset).invoke(main, args, catch_exceptions=False)
    assert r.exit_code == status, r.output
    assert r.stdout_bytes or r.stderr_bytes
    # everything written is in the stream's encoding (click's runner decodes it with it)
    (r.stdout_bytes + r.stderr_bytes).decode(charset)
    if charset == "ascii":
        assert (r.stdout_bytes + r.stderr_bytes).isascii()


def test_ascii_tables_stay_readable_and_aligned():
    r = CliRunner(charset="ascii").invoke(main, ["solve", DATASHEET], catch_exceptions=False)
    out = r.stdout
    assert "input noise <= 3.18 uV rms = 224.8 nV/sqrt(Hz)" in out and "ADC SNR >= 92.5 dBFS" in out
    assert "ADC +/-2.5 V" in out and "sigma_alpha* = " in out and "alpha = 135 deg" in out
    # the table was measured in ASCII: its header ends where its rows end
    lines = out.splitlines()
    i = next(i for i, line in enumerate(lines) if line.lstrip().startswith("floor") and "density" in line)
    assert len(lines[i]) == len(lines[i + 1]) == len(lines[i + 2]), lines[i:i + 3]
    r = CliRunner(charset="ascii").invoke(main, ["check", DESIGN_FAIL], catch_exceptions=False)
    assert r.stdout.startswith("FAIL ") and "OK" in r.stdout


def test_files_written_with_o_stay_utf8(tmp_path):
    out = tmp_path / "r.txt"
    r = CliRunner(charset="ascii").invoke(main, ["solve", DATASHEET, "-o", str(out)], catch_exceptions=False)
    assert r.exit_code == 0
    assert "≤" in out.read_text(encoding="utf-8") and "µV" in out.read_text(encoding="utf-8")


# ---------------------------------------------------------------------------------------
# the same through real processes and their environment


def gyrocalc_sh(command: str, env=None, timeout=300):
    """``command`` (with ``gyrocalc`` for ``python -m gyrocalc``) run by bash."""
    line = command.replace("gyrocalc", f"{sys.executable} -m gyrocalc", 1)
    return subprocess.run(["bash", "-c", line], env={**ENV, **(env or {})}, capture_output=True,
                          timeout=timeout, cwd=ROOT)


@pytest.mark.parametrize("env, encoding", [
    ({"PYTHONIOENCODING": "ascii"}, "ascii"),
    pytest.param({"LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0", "PYTHONIOENCODING": ""}, None,
                 marks=pytest.mark.slow),
    pytest.param({"PYTHONIOENCODING": "cp1252"}, "cp1252", marks=pytest.mark.slow),
])
def test_processes_on_non_utf8_terminals(env, encoding):
    if encoding is None:  # what Python makes of the C locale here (it may coerce it to UTF-8)
        probe = gyrocalc_sh("python -c 'import sys; print(sys.stdout.encoding)'".replace("python", sys.executable),
                            env)
        encoding = probe.stdout.decode().strip()
    r = gyrocalc_sh(f"gyrocalc check {DESIGN_FAIL}", env)
    assert r.returncode == 1 and b"Traceback" not in r.stderr, r.stderr
    text = r.stdout.decode(encoding)
    assert "angle_error" in text and ("FAIL" in text or "✗" in text)
    r = gyrocalc_sh(f"gyrocalc solve {BASELINE} --target '5 µrad≤ é'", env)
    assert r.returncode == 2 and r.stdout == b"", r.stderr
    err = r.stderr.decode(encoding)
    assert err.count("\n") == 1 and err.startswith("error: --target: target.angle_error: ") and "Traceback" not in err


@pytest.mark.slow
@pytest.mark.parametrize("charset, args, status", [("ascii", *c) for c in SLOW_COMMANDS],
                         ids=[" ".join(Path(a).name for a in c[0]) for c in SLOW_COMMANDS])
def test_heavier_commands_on_a_non_utf8_stream(charset, args, status):
    test_a_non_utf8_stream_gets_ascii(charset, args, status)


ALL = COMMANDS + SLOW_COMMANDS


@pytest.mark.slow
@pytest.mark.parametrize("env", [{"PYTHONIOENCODING": "ascii"}, {"PYTHONIOENCODING": "cp1252"},
                                 {"LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0", "PYTHONIOENCODING": ""}])
@pytest.mark.parametrize("args, status", ALL, ids=[" ".join(Path(a).name for a in c[0]) for c in ALL])
def test_every_command_on_non_utf8_terminals(env, args, status):
    import shlex

    r = gyrocalc_sh("gyrocalc " + " ".join(shlex.quote(a) for a in args), env)
    assert r.returncode == status and b"Traceback" not in r.stderr, r.stderr
    assert r.stdout or r.stderr


# ---------------------------------------------------------------------------------------
# closed streams


def test_closed_stdout_in_process(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdout", None)
    code = main.main(["solve", BASELINE], standalone_mode=False)
    assert code == 2
    assert capsys.readouterr().err == "error: cannot write the output: standard output is closed\n"
    assert sys.stdout is None  # put back as it was


def test_closed_stderr_in_process_keeps_the_status(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stderr", None)
    assert main.main(["check", DESIGN_FAIL], standalone_mode=False) == 1
    assert "angle_error" in capsys.readouterr().out
    assert main.main(["solve", "no-such-file.yaml"], standalone_mode=False) == 2


@pytest.mark.parametrize("command, status, out, err", [
    ("gyrocalc solve {BASELINE} >&-", 2, "", "error: cannot write the output: standard output is closed\n"),
    ("gyrocalc check {DESIGN_FAIL} >&-", 2, "", "error: cannot write the output: standard output is closed\n"),
    ("gyrocalc check {DESIGN_FAIL} 2>&-", 1, "angle_error", ""),
    ("gyrocalc solve 2>&-", 0, "noise-floor limit", ""),  # its note goes nowhere
    ("gyrocalc solve {BASELINE} >&- 2>&-", 2, "", ""),
    ("gyrocalc solve {BASELINE} -o {tmp}/r.json >&- 2>&-", 0, "", ""),
])
def test_closed_streams(tmp_path, command, status, out, err):
    r = gyrocalc_sh(command.format(BASELINE=BASELINE, DESIGN_FAIL=DESIGN_FAIL, SWEEP=SWEEP, tmp=tmp_path))
    assert r.returncode == status, r.stderr
    assert r.stderr.decode() == err
    assert out in r.stdout.decode() if out else r.stdout == b""
    assert not list(tmp_path.glob("*.part"))
    if "-o" in command:
        assert (tmp_path / "r.json").read_text().startswith("{")


# ---------------------------------------------------------------------------------------
# COLUMNS


@pytest.mark.parametrize("value, width", [("0", None), ("-5", None), ("abc", None), ("²", None), ("", None),
                                          ("٣", None), (" 80 ", 80), ("1", MIN_COLUMNS), ("39", MIN_COLUMNS),
                                          ("120", 120), ("99999999999", MAX_COLUMNS), ("9" * 5000, MAX_COLUMNS)])
def test_terminal_columns(value, width):
    assert terminal_columns({"COLUMNS": value}) == width
    env = terminal_environ({"COLUMNS": value, "LINES": value, "TERM": "xterm"})
    assert env.get("COLUMNS") == (None if width is None else str(width)) and env["TERM"] == "xterm"
    assert env.get("LINES", "1").isdigit()


@pytest.mark.parametrize("columns", ["0", "-5", "abc", "²", "99999999999", "1"])
@pytest.mark.parametrize("args, status", [(["check", DESIGN_FAIL], 1),
                                          (["error", "--u1", "30 mV", "--u2", "1 V", "--sigma", "5 mV",
                                            "--trials", "200", "--method", "linear"], 0)])
def test_any_columns_prints_the_table(columns, args, status):
    r = CliRunner().invoke(main, args, env={"COLUMNS": columns, "LINES": columns}, catch_exceptions=False)
    assert r.exit_code == status
    lines = r.stdout.splitlines()
    assert len(lines) > 3 and all(len(line) <= MAX_COLUMNS for line in lines)
    if columns == "1":  # raised to the minimum width: the tables fit it
        assert max(len(line) for line in lines) <= MIN_COLUMNS + 5
    unset = CliRunner().invoke(main, args, env={"COLUMNS": None}, catch_exceptions=False)
    if columns in ("0", "-5", "abc", "²"):  # ignored: as if unset
        assert r.stdout == unset.stdout


@pytest.mark.parametrize("columns", ["0", "²", "abc"])
def test_messages_with_an_unusable_columns_stay_one_line(monkeypatch, columns):
    import io

    from gyrocalc.report import wrap_message

    monkeypatch.setenv("COLUMNS", columns)
    assert wrap_message("note", "a b " * 40, io.StringIO()) == "note: " + "a b " * 40


# ---------------------------------------------------------------------------------------
# one-line errors


def one_line(r, start: str) -> str:
    assert r.exit_code == 2, r.output
    assert r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: "), r.stderr
    assert r.stderr.startswith(start), r.stderr
    return r.stderr


@pytest.mark.parametrize("args, start", [
    (["solve", "{tmp}"], "error: Invalid value for '[SPEC_FILE]': File '{tmp}' is a directory."),
    (["error", "--u1", "1 V", "--u2", "1 V", "--sigma", "1 mV", "--seed", "-1"],
     "error: Invalid value for '--seed': -1 is not in the range x>=0."),
    (["solve", BASELINE, "--formt", "json"], "error: No such option '--formt'. Did you mean '--format'?"),
    (["solve", BASELINE, "--format", "xml"], "error: Invalid value for '--format': 'xml' is not one of"),
    (["solve", BASELINE, "--method", "foo"], "error: Invalid value for '--method': 'foo' is not one of"),
    (["bogus"], "error: No such command 'bogus'."),
    (["check"], "error: Missing argument 'DESIGN_FILES...'."),
    (["error", "--u1", "1 V"], "error: Missing option '--sigma'."),
])
def test_usage_errors_are_one_line(tmp_path, args, start):
    args = [a.format(tmp=tmp_path) for a in args]
    err = one_line(CliRunner().invoke(main, args, catch_exceptions=False), start.format(tmp=tmp_path))
    assert "Usage:" not in err and "--help" not in err


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root reads any file")
def test_an_unreadable_spec_is_one_line(tmp_path):
    p = tmp_path / "spec.yaml"
    p.write_text("target: 1 deg\n")
    p.chmod(0)
    one_line(CliRunner().invoke(main, ["solve", str(p)], catch_exceptions=False), f"error: {p}")


def test_help_is_unchanged():
    r = CliRunner().invoke(main, ["solve", "--help"], catch_exceptions=False)
    assert r.exit_code == 0 and r.stderr == ""
    lines = r.stdout.splitlines()
    assert lines[0].startswith("Usage: ") and lines[0].endswith(" solve [OPTIONS] [SPEC_FILE]")
    assert "  -h, --help" in r.stdout


# ---------------------------------------------------------------------------------------
# long values cut


def test_shorten():
    assert shorten("abc") == "abc"
    assert shorten("a" * 100) == "a" * 100
    s = shorten("H" + "a" * 8000 + "T")
    assert s.startswith("H" + "a" * 59) and s.endswith("a" * 19 + "T") and "..." in s and len(s) == 83
    m = shorten_message("error: " + "x" * 8000 + ": no such file")
    assert m.startswith("error: xxx") and m.endswith("xxx: no such file") and len(m) < 120
    assert len(shorten_message(" ".join(["word"] * 2000))) <= 600


def test_a_long_path_is_cut(tmp_path):
    path = str(tmp_path / ("d" * 200)) + "/" + "p" * 7800 + "END.yaml"
    err = one_line(CliRunner().invoke(main, ["solve", path], catch_exceptions=False), "error: ")
    assert len(err) < 200 and "..." in err and "pEND.yaml" in err and err.startswith("error: " + str(tmp_path)[:20])


def test_a_long_value_is_cut():
    err = one_line(CliRunner().invoke(main, ["solve", BASELINE, "--target", "9" * 8000], catch_exceptions=False),
                   "error: --target: target.angle_error: ")
    assert len(err) < 250 and "..." in err


def test_a_long_option_value_from_click_is_cut():
    err = one_line(CliRunner().invoke(main, ["solve", BASELINE, "--format", "x" * 8000], catch_exceptions=False),
                   "error: Invalid value for '--format': ")
    assert len(err) < 250 and "..." in err


def test_a_long_unknown_option_is_cut():
    err = one_line(CliRunner().invoke(main, ["solve", "--" + "y" * 8000], catch_exceptions=False),
                   "error: No such option")
    assert len(err) < 250
