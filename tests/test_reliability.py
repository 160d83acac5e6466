"""Hostile input, output faults and resource bounds: never a crash, a hang or a lost file.

Subprocess tests run ``python -m gyrocalc`` from this tree (PYTHONPATH is the repo
root) with generous timeouts; the timeouts only catch hangs, no test asserts a time.
"""

import math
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
from closed_pipe import into_closed_pipe

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
BASELINE = str(CONFIGS / "hrg-baseline.yaml")
SWEEP = str(CONFIGS / "sweep-noise-floor.yaml")
#: a sweep of 36 points that needs no search of the real quantiser (about 1 s): for the
#: tests of files, pipes and streams, which need a sweep's output, not its numbers
QUICK_SWEEP = str(Path(__file__).parent / "data" / "sweep-quick.yaml")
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
    # nodes after expansion: the first list is 1 + 9 strings, each next one 1 + 9 x the
    # previous; plus the document's mapping and its 9 keys
    sizes = [10]
    for _ in range(8):
        sizes.append(1 + 9 * sizes[-1])
    expected = 1 + 9 + sum(sizes)
    one_line_error(r, f"{p}:1: the document has {expected:.3g} values (aliases expanded)", "MAX_YAML_NODES")


def test_alias_expansion_within_the_limit():
    # 9^5 = 59,049 strings expand within MAX_YAML_NODES (100,000): read, then refused as
    # what it is (an unknown key), not as a bomb
    text = "".join([f"x0: &x0 [{', '.join(['lol'] * 9)}]\n"]
                   + [f"x{i}: &x{i} [{', '.join([f'*x{i - 1}'] * 9)}]\n" for i in range(1, 5)])
    data, _ = _parse(text)
    assert len(data["x4"]) == 9 and data["x4"][8][8][8][8] == ["lol"] * 9


def test_aliases_inside_aliases_cannot_nest_past_the_limit():
    # each line nests the previous anchor 25 levels deeper: written depth 26, expanded 26 x 60
    text = "".join(f"a{i}: &a{i} " + "[" * 25 + (f"*a{i - 1}" if i else "1") + "]" * 25 + "\n" for i in range(60))
    with pytest.raises(SpecError, match="nested deeper than 32 levels with its aliases expanded"):
        _parse(text)


def test_alias_budget_and_recursive_alias():
    text = "x: &x 1\n" + "".join(f"k{i}: *x\n" for i in range(limits.MAX_YAML_ALIASES + 1))
    with pytest.raises(SpecError, match=r"^t.yaml:\d+: more than 100 aliases"):
        _parse(text)
    with pytest.raises(SpecError, match="recursive structure"):
        _parse("y: &y [1, *y]\n")


def _parse(text, file="t.yaml"):
    from gyrocalc.spec.document import _parse_yaml

    return _parse_yaml(text, file)


@pytest.mark.parametrize("depth", [limits.MAX_YAML_DEPTH + 1, 600, 100_000])
def test_deep_nesting_is_one_line(tmp_path, depth):
    p = tmp_path / "deep.yaml"
    p.write_text("a: " + "[" * depth + "]" * depth + "\n")
    r = gyrocalc("solve", p)
    one_line_error(r, "nested deeper than 32 levels", "MAX_YAML_DEPTH")


def test_deep_nesting_in_set_and_mappings():
    r = run("solve", BASELINE, "--set", "correlation=" + "[" * 500 + "]" * 500)
    one_line_error(r, "error: --set correlation=[[[", "...: correlation: nested deeper than")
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
    one_line_error(r, f"error: --set {key}={value[:20]}", f": {key}: ", message)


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
    one_line_error(r, f"error: --set amplitude.min={quantity}: amplitude.min:", message)


@pytest.mark.parametrize("override,message", [
    ("noise_floor={from: -70 dB, to: -110 dB, step: 1e-310 dB}", "noise_floor.step: is subnormal"),
    ("noise_floor={from: -70 dB, to: -110 dB, num: 10000000}", "MAX_NOISE_FLOORS"),
    ("noise_floor={from: -70 dB, to: -110 dB, step: 1e-6 dB}", "MAX_NOISE_FLOORS"),
    ("noise_floor={from: -1e308 dB, to: 1e308 dB, step: 1 dB}", "MAX_NOISE_FLOORS"),
])
def test_range_limits_refuse_before_allocating(override, message):
    r = run("solve", BASELINE, "--set", override)
    one_line_error(r, message)


# ---------------------------------------------------------------------------------------
# 3. safe output


def _csv(tmp_path, name="s.yaml"):
    """A copy of the quick sweep (the tests of output files need its rows, not its numbers)."""
    p = tmp_path / name
    p.write_text(Path(QUICK_SWEEP).read_text())
    return p


def test_output_through_a_symlink_writes_its_target(tmp_path):
    sw = _csv(tmp_path)
    real = tmp_path / "data" / "rows.csv"
    real.parent.mkdir()
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    r = run("sweep", sw, "-o", link)
    assert r.exit_code == 0, r.stderr
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert real.read_text().startswith("noise_floor_db,correlation,")
    assert not list(tmp_path.rglob("*.part"))
    dangling = tmp_path / "dangling.csv"
    dangling.symlink_to(tmp_path / "data" / "new.csv")
    assert run("sweep", sw, "-o", dangling).exit_code == 0
    assert dangling.is_symlink() and (tmp_path / "data" / "new.csv").read_text().startswith("noise_floor_db")


def test_output_keeps_mode_and_hard_links(tmp_path):
    sw = _csv(tmp_path)
    out = tmp_path / "rows.csv"
    out.write_text("old\n")
    out.chmod(0o600)
    twin = tmp_path / "twin.csv"
    os.link(out, twin)
    r = run("sweep", sw, "-o", out)
    assert r.exit_code == 0, r.stderr
    assert (out.stat().st_mode & 0o777) == 0o600
    assert os.path.samefile(out, twin) and twin.read_text() == out.read_text() != "old\n"
    single = tmp_path / "single.csv"
    single.write_text("old\n")
    single.chmod(0o640)
    assert run("solve", BASELINE, "--format", "csv", "-o", single).exit_code == 0
    assert (single.stat().st_mode & 0o777) == 0o640 and single.read_text().startswith("noise_floor_db")


def test_output_refuses_the_input_file(tmp_path):
    sw = _csv(tmp_path)
    before = sw.read_text()
    one_line_error(run("sweep", sw, "-o", sw), f"-o {sw}: is the input file")
    link = tmp_path / "alias.yaml"
    link.symlink_to(sw)
    one_line_error(run("sweep", sw, "--plot", tmp_path / "x.png", "-o", link), "is the input file")
    spec = tmp_path / "spec.yaml"
    spec.write_text(Path(BASELINE).read_text())
    one_line_error(run("solve", spec, "--format", "csv", "-o", spec), "is the input file")
    design = tmp_path / "d.yaml"
    design.write_text(Path(DESIGN_PASS).read_text())
    one_line_error(run("check", design, "--junit-xml", design), "--junit-xml", "is the input file")
    one_line_error(run("sweep", sw, "-o", tmp_path / "x.png", "--plot", tmp_path / "x.png"), "are the same file")
    assert sw.read_text() == before and spec.read_text() == Path(BASELINE).read_text()
    assert design.read_text() == Path(DESIGN_PASS).read_text()


def test_output_to_a_fifo_is_written_not_replaced(tmp_path):
    import threading

    fifo = tmp_path / "rows.fifo"
    os.mkfifo(fifo)
    got = []
    def read():
        with open(fifo) as fh:
            got.append(fh.read())

    reader = threading.Thread(target=read)
    reader.start()
    try:
        r = gyrocalc("sweep", QUICK_SWEEP, "-o", fifo, timeout=60)
    finally:
        if reader.is_alive():  # unblock the reader if the writer never opened the fifo
            with open(fifo, "w"):
                pass
        reader.join(10)
    assert r.returncode == 0, r.stderr
    assert got and got[0].startswith("noise_floor_db,correlation,")
    import stat

    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_output_to_devices(tmp_path):
    import stat

    before = os.stat("/dev/null")
    r = gyrocalc("solve", BASELINE, "--format", "csv", "-o", "/dev/null")
    assert r.returncode == 0, r.stderr
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino
    r = gyrocalc("solve", BASELINE, "--format", "csv", "-o", "/dev/stdout")
    assert r.returncode == 0 and r.stdout.startswith("noise_floor_db,")
    r = run("solve", BASELINE, "-o", tmp_path)  # click's usage error
    assert r.exit_code == 2 and "is a directory" in r.stderr
    one_line_error(run("sweep", SWEEP, "-o", tmp_path / "nope" / "x.csv"), "no such folder")


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
def test_full_disk_is_one_line_exit_2(tmp_path):
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "gyrocalc", "solve", BASELINE], env=ENV, stdout=full,
                           stderr=subprocess.PIPE, text=True, timeout=60)
    one_line_error(r, "error: cannot write the output: No space left on device")
    one_line_error(gyrocalc("solve", BASELINE, "--format", "csv", "-o", "/dev/full"),
                   "error: -o /dev/full: cannot write: No space left on device")
    # rows and plot commit together: the plot fails, so the rows are not written either
    pytest.importorskip("matplotlib")
    out = tmp_path / "rows.csv"
    png = tmp_path / "bits.png"
    png.symlink_to("/dev/full")  # a plot name that is a full disk
    r = gyrocalc("sweep", QUICK_SWEEP, "-o", out, "--plot", png, timeout=120)
    assert r.stderr == f"error: --plot {png}: cannot write: No space left on device\n"
    # three full disks at once (-o, --plot and stdout): still one line, exit 2
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "gyrocalc", "sweep", QUICK_SWEEP, "-o", "/dev/full", "--plot", png],
                           env=ENV, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    one_line_error(r, "error: -o /dev/full: cannot write: No space left on device")
    assert r.returncode == 2 and not out.exists() and not list(tmp_path.glob("*.part"))


class _FullStream:
    """A text stream on a full disk: every write fails with ENOSPC."""

    encoding = "utf-8"

    def write(self, text):
        import errno

        raise OSError(errno.ENOSPC, "No space left on device")

    def flush(self):
        pass

    def isatty(self):
        return False


@pytest.mark.parametrize("args", [["solve", BASELINE], ["solve", BASELINE, "--format", "json"],
                                  ["sweep", QUICK_SWEEP], ["check", DESIGN_PASS], ["schema"]])
def test_enospc_on_stdout_via_a_fake_stream(monkeypatch, capsys, args):
    monkeypatch.setattr(sys, "stdout", _FullStream())
    code = main.main(args, standalone_mode=False)
    err = capsys.readouterr().err
    assert code == 2
    assert err == "error: cannot write the output: No space left on device\n", err


def test_plot_failure_writes_no_rows(tmp_path, monkeypatch):
    from gyrocalc import report
    from gyrocalc.errors import GyrocalcError

    pytest.importorskip("matplotlib")

    def broken(sw, path, fh=None):
        fh.write(b"partial")
        raise GyrocalcError("--plot: the plot failed")

    monkeypatch.setattr(report, "plot_sweep", broken)
    out, png = tmp_path / "rows.csv", tmp_path / "bits.png"
    out.write_text("previous\n")
    r = run("sweep", QUICK_SWEEP, "-o", out, "--plot", png)
    one_line_error(r, "the plot failed")
    assert out.read_text() == "previous\n" and not png.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rows.csv"]


def _big_sweep(tmp_path):
    """10^8 points of the quick sweep's floors (no search of the real quantiser): its first
    chunk is on disk within a second, and the rest runs for minutes."""
    p = tmp_path / "big.yaml"
    p.write_text(Path(QUICK_SWEEP).read_text().replace(
        "noise_floor: {from: -90 dB, to: -98 dB, step: 1 dB}",
        "noise_floor: {from: -90 dB, to: -98 dB, num: 1000000}").replace(
        "correlation: [0, 0.3, 0.6, 0.9]", "correlation: {from: 0, to: 0.9, num: 100}"))
    return p


def _default_signals():
    """In the child, before it runs: SIGINT at its default, as under a terminal. A test
    run started in the background of a non-interactive shell inherits SIGINT ignored,
    and a Python started with SIGINT ignored keeps ignoring it (no KeyboardInterrupt)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_and_wait_for_part(tmp_path, out):
    import time

    proc = subprocess.Popen([sys.executable, "-m", "gyrocalc", "sweep", _big_sweep(tmp_path), "-o", out],
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_signals)
    for _ in range(600):  # until the first chunk is on disk (a hang guard, not a timing)
        parts = list(tmp_path.glob(".rows.csv.*.part"))
        if parts and parts[0].stat().st_size > 0:
            return proc, parts
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    proc.kill()
    raise AssertionError(f"no .part file appeared: {proc.communicate()}")


@pytest.mark.parametrize("signame,status", [("SIGTERM", 143), pytest.param("SIGHUP", 129, marks=pytest.mark.slow),
                                            pytest.param("SIGINT", 130, marks=pytest.mark.slow)])
def test_signal_mid_sweep_cleans_up(tmp_path, signame, status):
    import signal

    out = tmp_path / "rows.csv"
    proc, _ = _start_and_wait_for_part(tmp_path, out)
    proc.send_signal(getattr(signal, signame))
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:  # it did not stop: do not leave a 10^8-point sweep running
            proc.kill()
            proc.communicate()
    assert proc.returncode == status, err
    assert err == ("interrupted\n" if signame == "SIGINT" else f"terminated by {signame}\n"), err
    assert not out.exists() and not list(tmp_path.glob("*.part"))


def test_leftover_part_of_a_killed_run_is_removed_and_reported(tmp_path):
    out = tmp_path / "rows.csv"
    proc, parts = _start_and_wait_for_part(tmp_path, out)
    proc.kill()
    proc.communicate(timeout=60)
    assert parts[0].exists()  # SIGKILL cannot be caught
    r = run("sweep", QUICK_SWEEP, "-o", out)
    assert r.exit_code == 0
    assert f"note: removed {parts[0]}, left by an interrupted run" in r.stderr
    assert not list(tmp_path.glob("*.part")) and out.read_text().startswith("noise_floor_db")


# ---------------------------------------------------------------------------------------
# 5. exit codes: a closed pipe is not a failed check


@pytest.mark.parametrize("args,status", [
    (["solve", BASELINE], 0), (["solve", BASELINE, "--format", "json"], 0), (["solve", BASELINE, "--format", "csv"], 0),
    (["solve", BASELINE, "--format", "yaml"], 0), (["sweep", QUICK_SWEEP], 0), (["sweep", QUICK_SWEEP, "--format", "jsonl"], 0),
    (["check", DESIGN_PASS], 0), (["check", DESIGN_PASS, "--format", "json"], 0),
    (["check", str(CONFIGS / "design-fail.yaml")], 1), (["schema"], 0),
    (["error", "--u1", "1 V", "--u2", "1 V", "--sigma", "1 mV", "--method", "linear"], 0),
    pytest.param(["simulate", BASELINE, "--angles", "8", "--trials", "10"], 0, marks=pytest.mark.slow),
])
def test_closed_pipe_exits_with_the_commands_status(args, status):
    r = into_closed_pipe(args, ENV)
    assert r.returncode == status, r.stderr
    assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr


# ---------------------------------------------------------------------------------------
# 4. values that are not physical are refused with the reason; unbelievable results warn


@pytest.mark.parametrize("args,message", [
    (["solve", BASELINE, "--set", "target.level=1e-9 sigma"], "at least the error of a uniformly random angle"),
    (["solve", BASELINE, "--set", "front_end.gain=1e300"], "front_end.gain: must be between 1e-06 and 1e+06"),
    (["solve", BASELINE, "--set", "adc.enob_loss=40"], "adc.enob_loss: must be below 32"),
    (["solve", BASELINE, "--set", "noise_floor=-100 dBFS", "--set", "noise_reference=1 V"],
     "noise_floor: is in dBFS, but noise_reference is '1 V'"),
    (["solve", BASELINE, "--set", "noise_floor=[-90 dB, -100 dBFS]", "--set", "noise_reference=max_amplitude"],
     "noise_floor[1]: is in dBFS"),
    (["check", DESIGN_PASS, "--set", "design.adc_bits=100"], "design.adc_bits: must be at most 32"),
    (["check", DESIGN_PASS, "--set", "adc.enob_loss=18"], "adc.enob_loss: must be below the ADC's 18 bits"),
    (["check", DESIGN_PASS, "--set", "design.noise_floor=-104 dBFS", "--set", "noise_reference=1 V"],
     "design.noise_floor: is in dBFS"),
    (["simulate", BASELINE, "--adc-bits", "16", "--set", "adc.enob_loss=16"],
     "--adc-bits: adc.enob_loss must be below"),
    (["simulate", BASELINE, "--seed", "-1"], "Invalid value for '--seed'"),
    (["error", "--amplitude", "-1 V", "--angle", "30 deg", "--sigma", "1 mV"], "--amplitude: must be positive"),
    (["error", "--u1", "1 V", "--u2", "1 V", "--sigma", "1 mV", "--seed", "-3"], "Invalid value for '--seed'"),
    (["error", "--amplitude", "1 V", "--angle", "30 deg", "--sigma", "1e-170 V"], "--sigma: must be at least 1e-150 V"),
    (["error", "--amplitude", "1 V", "--angle", "30 deg", "--sigma", "1e-20 V"], "below double precision"),
])
def test_unphysical_values_are_refused(args, message):
    r = run(*args)
    assert r.exit_code == 2, r.output
    assert message in r.stderr and "Traceback" not in r.stderr


def test_the_design_file_line_of_a_refused_design(tmp_path):
    p = tmp_path / "d.yaml"
    p.write_text(Path(DESIGN_PASS).read_text().replace("adc_bits: 18", "adc_bits: 64"))
    line = p.read_text().splitlines().index("  adc_bits: 64") + 1
    one_line_error(run("check", p), f"error: {p}:{line}: design.adc_bits: must be at most 32 (no ADC has more bits), "
                                    "got 64")


def test_unbelievable_results_warn():
    import json
    import re

    # A_min = 1e-300 V against a 2.5 V full scale: even noiseless, log2(2.5 / 1e-300) ~ 1000
    # bits (the exact count is the model's; the warning is for anything above 32)
    r = run("solve", BASELINE, "--set", "amplitude.min=1e-300", "--format", "json")
    assert r.exit_code == 0
    bits = json.loads(r.stdout)["requirements"]["adc_bits_noiseless_front_end"]
    assert bits > 900
    assert re.search(rf"warning: even a noiseless front end needs {bits} bits, more than any ADC \(> 32\)", r.stderr)
    # a 0.5 rad target at A_min = A_max = 2 V, ADC +-2.5 V: through the real quantiser
    # the noiseless worst case is LSB / (sqrt(2) A), so LSB <= 1.41 V, 2^N >= 3.5: 2 bits
    r = run("solve", BASELINE, "--set", "target.angle_error=0.5", "--set", "noise_floor=-40 dB",
            "--set", "amplitude.min=2", "--format", "json")
    assert r.exit_code == 0
    bits = json.loads(r.stdout)["cases"][0]["adc_bits"]
    assert bits < 4 and f"{bits} bits is too few for the error model" in r.stderr
    # no resolution: said in words with the ratio in dB, not "None bits" and "-inf dBFS"
    r = run("solve", BASELINE, "--set", "adc.full_scale=1e300", "--set", "amplitude.min=1e-300")
    assert r.exit_code == 0
    assert "noiseless front end no resolution meets the target: the full scale is 12076 dB above" in r.stdout
    assert "warning: no resolution meets the target, even with a noiseless front end" in r.stderr
    assert not re.search(r"\bNone\b|\binf\b|\bnan\b", r.stdout), r.stdout


@pytest.mark.parametrize("method", ["linear", "second-order", "exact", "crb", "crb-known-amplitude"])
def test_tiny_noise_accepted_prints_numbers(method):
    # 1e-12 of the amplitude: still far above double precision's resolution of an angle
    r = run("error", "--amplitude", "1 V", "--angle", "30 deg", "--sigma", "1e-12 V", "--method", method,
            "--format", "json")
    assert r.exit_code == 0, r.stderr
    assert "null" not in r.stdout and "NaN" not in r.stdout


# ---------------------------------------------------------------------------------------
# 2. resource bounds: refused before any allocation, naming the limit and the knob


@pytest.mark.parametrize("args,message", [
    (["simulate", BASELINE, "--set", "adc.samples_per_estimate=100000000"], "MAX_SIM_SAMPLES_PER_ESTIMATE"),
    (["simulate", BASELINE, "--set", "adc.samples_per_estimate=1000000000"], "MAX_SIM_SAMPLES_PER_ESTIMATE"),
    (["simulate", BASELINE, "--amplitudes", "1000", "--angles", "100000"], "MAX_SIM_POINTS"),
    (["simulate", BASELINE, "--angles", "100000", "--trials", "100000"], "MAX_SIM_SAMPLES"),
    (["simulate", BASELINE, "--set", "adc.samples_per_estimate=1000000", "--trials", "1000"], "MAX_SIM_SAMPLES"),
    (["solve", BASELINE, "--set", "noise_floor={from: -70 dB, to: -110 dB, num: 10000000}"], "MAX_NOISE_FLOORS"),
    (["sweep", SWEEP, "--set", "sweep.noise_floor={from: -70 dB, to: -110 dB, num: 100000000}",
      "--set", "sweep.correlation=[0]"], "MAX_RANGE_VALUES"),
    # 10^6 x 10^6 x 10^6 = 10^18 points, refused from the ranges' lengths
    (["sweep", SWEEP, "--set", "sweep.noise_floor={from: -70 dB, to: -110 dB, num: 1000000}",
      "--set", "sweep.channel_noise_ratio={from: 1, to: 2, num: 1000000}",
      "--set", "sweep.correlation={from: 0, to: 0.9, num: 1000000}"], "sweep: 1e+18 points, more than the limit"),
])
def test_limits_refuse_instantly_in_bounded_memory(args, message):
    # the child has 1 GB of address space: building any of these first would fail with
    # MemoryError (a traceback) or be killed, not give the one-line error
    r = gyrocalc(*args, timeout=60)
    one_line_error(r, message)


# ---------------------------------------------------------------------------------------
# 6. the fuzzer: mutated spec, sweep and design files as YAML text, through the API
#    (parse, validate, solve / sweep / check); only GyrocalcError may come out, and as
#    warnings are errors in the test run, no numpy RuntimeWarning either

import copy  # noqa: E402

import yaml  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from mutations import apply, key_paths, mutations  # noqa: E402

BASES = {name: yaml.safe_load(Path(path).read_text())
         for name, path in (("spec", BASELINE), ("sweep", SWEEP), ("design", DESIGN_PASS))}
FUZZ_EXAMPLES = int(os.environ.get("GYROCALC_FUZZ_EXAMPLES", "2000"))


def _bomb(levels: int) -> str:
    return "".join([f"x0: &x0 [{', '.join(['lol'] * 9)}]\n"]
                   + [f"x{i}: &x{i} [{', '.join([f'*x{i - 1}'] * 9)}]\n" for i in range(1, levels)])


TEXT_TRANSFORMS = st.one_of(
    st.just(("plain", None)),
    st.tuples(st.just("merge"), st.sampled_from(["{correlation: 0.5}", "{amplitude: {min: 1 V, max: 2 V}}", "[]",
                                                "3", "[{target: {angle_error: 1 deg}}, {correlation: -0.1}]"])),
    st.tuples(st.just("share"), st.integers(0, 50)),   # one value aliased at another key
    # a billion-laughs prefix: 9^levels strings; 5 levels (59,049) are within MAX_YAML_NODES
    # and expanded, which is slow for a fuzzer (test_alias_expansion_within_the_limit has it)
    st.tuples(st.just("bomb"), st.sampled_from([1, 2, 3, 4, 6, 7, 9])),
    st.tuples(st.just("longint"), st.integers(300, 6000)),
    st.tuples(st.just("deep"), st.integers(20, 2000)),
)


_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml's, when there: 10x faster


def _render(base_name, muts, transform):
    d = apply(BASES[base_name], muts)
    kind, arg = transform
    if kind == "share":
        paths = [p for p in key_paths(d)]
        src, dst = paths[arg % len(paths)], paths[(arg * 7 + 3) % len(paths)]
        node = d
        for p in src[:-1]:
            node = node[p]
        value = node[src[-1]]
        node = d
        for p in dst[:-1]:
            node = node[p]
        if isinstance(node, dict):
            node[dst[-1]] = value if isinstance(value, (dict, list)) else copy.deepcopy(value)
    try:
        text = yaml.dump(d, Dumper=_DUMPER, sort_keys=False)
    except RecursionError:  # a shared value inside itself: not a YAML document we can write
        text = "a: 1\n"
    if kind == "merge":
        text = f"<<: {arg}\n" + text
    elif kind == "bomb":
        text = _bomb(arg) + text
    elif kind == "longint":
        text = text.replace("0.2", "2" * arg, 1)
    elif kind == "deep":
        text = text + "extra: " + "[" * arg + "]" * arg + "\n"
    return text


def _through_the_api(text: str) -> None:
    from gyrocalc.budget import solve
    from gyrocalc.checks import check_design, design_from_mapping
    from gyrocalc.sanity import solve_warnings, validate_design
    from gyrocalc.spec import apply_overrides, validate_spec
    from gyrocalc.spec.document import _parse_yaml
    from gyrocalc.sweep import build_sweep

    data, where = _parse_yaml(text, "fuzz.yaml")
    if not isinstance(data, dict):
        return
    data = apply_overrides(data, where, ())
    if "design" in data:
        spec, design = design_from_mapping(data, where)
        validate_design(spec, design, data, where)
        report = check_design(spec, design, source="fuzz.yaml")
        for c in report.checks:  # a report never shows nan or inf as a value
            assert math.isfinite(c.value) and math.isfinite(c.limit), (c, text)
    elif "sweep" in data:
        block = data.pop("sweep")
        spec = validate_spec(data, where)
        sw = build_sweep(spec, block, where, data, source="fuzz.yaml")
        sw.evaluate(0, 1)           # one point: the parse and validation are what is fuzzed here
    else:
        sol = solve(validate_spec(data, where))
        solve_warnings(sol)
        for c in sol.cases:  # a number or None (no answer), never nan or inf
            for k, v in c.__dict__.items():
                assert not (isinstance(v, float) and not math.isfinite(v)), (k, v, text)


FUZZ_COUNT = {"cases": 0, "refused": 0}
#: every key path of the three bases: a mutation of a spec may add a design's key
ALL_PATHS = sorted({p for b in BASES.values() for p in key_paths(b)})
#: documents per generated example: hypothesis' per-example overhead (~2 ms here) is
#: shared by a batch, so 5000 documents take seconds, not a minute
BATCH = 10
DOCUMENT = st.tuples(st.sampled_from(sorted(BASES)), mutations(ALL_PATHS), TEXT_TRANSFORMS)


@pytest.mark.slow
@settings(max_examples=FUZZ_EXAMPLES // BATCH, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(docs=st.lists(DOCUMENT, min_size=BATCH, max_size=BATCH))
def test_fuzz_hostile_documents_raise_only_gyrocalc_errors(docs):
    from gyrocalc.errors import GyrocalcError

    for doc in docs:
        text = _render(*doc)
        FUZZ_COUNT["cases"] += 1
        try:
            _through_the_api(text)
        except GyrocalcError as exc:
            FUZZ_COUNT["refused"] += 1
            assert "\n" not in str(exc), str(exc)


def test_fuzz_ran_its_cases():
    # runs after the fuzzer (file order); run alone, it only checks the setting (2000 by
    # default to keep the suite short; GYROCALC_FUZZ_EXAMPLES=20000 for a deeper run)
    assert FUZZ_EXAMPLES >= 2000
    if FUZZ_COUNT["cases"]:
        assert FUZZ_COUNT["cases"] >= FUZZ_EXAMPLES and 0 < FUZZ_COUNT["refused"] < FUZZ_COUNT["cases"]
        print(f"fuzzer: {FUZZ_COUNT['cases']} documents, {FUZZ_COUNT['refused']} refused with a GyrocalcError, "
              "no other exception")
