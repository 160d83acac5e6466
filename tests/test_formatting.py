"""Output that reads right in any terminal.

* numerically zero values print as 0; prefixes stay within p..G (format_quantity) and
  deg / arcsec / µrad (format_angle);
* tables fit narrow terminals (COLUMNS): numeric cells are never cut ("…") nor split;
  columns that do not fit are dropped, least important first, and a note names them.
"""

import math

import pytest

from gyrocalc.units import ZERO_BELOW, format_angle, format_quantity

ARCSEC = math.pi / 180 / 3600


# ----------------------------------------------------------------------------- zero and prefixes


@pytest.mark.parametrize("x, unit, text", [
    (2e-4, "V", "200 µV"),
    (2.5, "V", "2.5 V"),
    (-2e-4, "V", "-200 µV"),
    (0.0, "V", "0 V"),
    (1e-300, "V", "0 V"),
    (-1e-300, "V", "0 V"),
    (5.7e-22, "V/√Hz", "0 V/√Hz"),
    (9.99e-16, "V", "0 V"),
    (5e-14, "V", "0.05 pV"),        # below p: clamped to p, never an odd prefix
    (3e-12, "s", "3 ps"),
    (192e3, "Hz", "192 kHz"),
    (15e6, "Hz", "15 MHz"),
    (2e9, "Hz", "2 GHz"),
])
def test_format_quantity(x, unit, text):
    assert format_quantity(x, unit) == text


def test_format_quantity_threshold_is_relative_to_unity():
    assert format_quantity(ZERO_BELOW, "V") != "0 V"
    assert format_quantity(ZERO_BELOW * 0.999, "V") == "0 V"


@pytest.mark.parametrize("x, text", [
    (1.25883e-17 * ARCSEC, "0"),
    (1e-294 * 1e-6, "0"),
    (5.7e-22, "0"),
    (-5.7e-22, "0"),
    (0.0, "0"),
    (math.radians(0.01), "36 arcsec"),
    (math.radians(0.5), "0.5 deg"),
    (18.7 * ARCSEC, "18.7 arcsec"),
    (0.02 * ARCSEC, "0.02 arcsec"),
    (1e-8, "0.01 µrad"),            # below 0.01 arcsec: µrad
    (1e-12, "1e-06 µrad"),
])
def test_format_angle(x, text):
    assert format_angle(x) == text


@pytest.mark.parametrize("x", [None, math.nan, math.inf, -math.inf])
def test_no_number_is_a_dash(x):
    assert format_quantity(x, "V") == "—" and format_angle(x) == "—"


# ----------------------------------------------------------------------------- narrow terminals

import json  # noqa: E402
import re  # noqa: E402

from click.testing import CliRunner  # noqa: E402
from rich.cells import cell_len  # noqa: E402

from gyrocalc.cli import main  # noqa: E402
from gyrocalc.report import _angle_unit, _fmt_value, fmt_db  # noqa: E402

CONFIGS = "configs/"
COMMANDS = [
    ["solve", CONFIGS + "hrg-baseline.yaml"],
    ["solve", CONFIGS + "hrg-datasheet.yaml"],
    ["solve", CONFIGS + "hrg-error-budget.yaml"],
    ["check", CONFIGS + "design-pass.yaml"],
]
_NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![\w.])")


def _run(args, columns):
    """stdout of ``gyrocalc ARGS`` with COLUMNS set to ``columns`` (None: unset; stdout is not a tty)."""
    r = CliRunner().invoke(main, args, env={"COLUMNS": None if columns is None else str(columns)},
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return r.stdout


def _shown(args) -> list[str]:
    """The numbers a table shows from the command's JSON, formatted as the table does."""
    data = json.loads(_run([*args, "--format", "json"], None))
    out = []
    if args[0] == "check":
        for d in data["designs"]:
            for c in d["checks"]:
                out += [_fmt_value(c["value"], c["unit"]), _fmt_value(c["limit"], c["unit"]),
                        fmt_db(c["margin_db"])]
        return [t.split()[0] for t in out]
    _, per = _angle_unit(data["requirements"]["target_electrical_rad"])
    for c in data["cases"]:
        out.append(f"{c['margin_db']:+.1f}")
        if c["feasible"]:
            out += [str(c["adc_bits"]), f"{c['achieved_angle_error_rad'] / per:.4g}",
                    format_quantity(c["sensitivity_v"], "V").split()[0]]
    return out


@pytest.fixture(scope="module", params=COMMANDS, ids=" ".join)
def outputs(request):
    args = request.param
    return args, _run(args, 60), _run(args, None)


def test_narrow_output_is_never_cut(outputs):
    args, narrow, _ = outputs
    assert "…" not in narrow
    long = [line for line in narrow.splitlines() if cell_len(line.rstrip()) > 60]
    assert long == [], "\n".join(long)


def test_narrow_output_keeps_every_number_whole(outputs):
    args, narrow, wide = outputs
    tokens = _NUMBER.findall(narrow)
    # a number split across lines leaves pieces the full-width output does not have
    assert sorted(set(tokens) - set(_NUMBER.findall(wide))) == []
    missing = [t for t in _shown(args) if t not in tokens]
    assert missing == []


def test_the_piped_default_is_200_wide():
    # COLUMNS unset and stdout not a tty: the README's outputs, one line per row
    wide = _run(["solve", CONFIGS + "hrg-error-budget.yaml"], None)
    assert "not shown at this width" not in wide
    assert max(cell_len(line) for line in wide.splitlines()) > 150
    assert re.search(r"^term +requirement +share +worst case +bounds", wide, re.M)


def test_narrow_columns_dropped_are_named():
    narrow = _run(["solve", CONFIGS + "hrg-error-budget.yaml"], 60)
    assert "not shown at this width: density input" in narrow
    assert "bounds (a wider terminal" in narrow
    assert "sensitivity" in narrow and "achieved" in narrow  # the answer's columns stay


@pytest.fixture(scope="module")
def simulated():
    args = ["simulate", CONFIGS + "hrg-baseline.yaml", "--noise-floor", "-110dB", "--trials", "50", "--angles", "4",
            "--format", "json"]
    return json.loads(_run(args, None))


def _render(render, width):
    import io

    from rich.console import Console

    buf = io.StringIO()
    render(Console(file=buf, width=width, highlight=False, color_system=None))
    return buf.getvalue()


@pytest.mark.parametrize("columns", [61, 64, 72, 80, 100, 132])
def test_every_width_fits(columns, simulated):
    from gyrocalc.report import simulate_table

    outs = [_run(COMMANDS[2], columns), _run(COMMANDS[3], columns),
            _run(["error", "--u1", "0.5", "--u2", "1", "--sigma", "1e-3", "-r", "0.2", "--method", "exact"], columns),
            _render(lambda console: simulate_table(simulated, console), columns)]
    for out in outs:
        assert "…" not in out
        assert max(cell_len(line.rstrip()) for line in out.splitlines()) <= columns, out


def test_numerically_zero_in_the_error_table():
    # the exact bias at alpha = 0 is ~5.6e-19 deg against an RMS of 0.057 deg: zero
    out = _run(["error", "--u1", "0", "--u2", "1", "--sigma", "1e-3", "--method", "exact"], None)
    assert "e-19" not in out and re.search(r"exact \(3\), \(4\)\s+0\s", out)
    data = json.loads(_run(["error", "--u1", "0", "--u2", "1", "--sigma", "1e-3", "--method", "exact",
                            "--format", "json"], None))
    assert data["exact"]["mean_rad"] != 0.0  # JSON keeps the number


# ----------------------------------------------------------------------------- warnings and notes


MESSAGE = ("196 points: the dither columns are left empty above 64 points and the real quantiser's worst "
           "case comes from its table (conservative by at most 3e-04); channel-to-channel skew -97.9 dBFS")


def test_messages_wrap_at_words(monkeypatch):
    import io

    from gyrocalc.report import wrap_message

    monkeypatch.setenv("COLUMNS", "40")
    text = wrap_message("warning", MESSAGE, io.StringIO())
    lines = text.splitlines()
    assert len(lines) > 1 and max(len(line) for line in lines) <= 40
    assert lines[0].startswith("warning: ") and all(line.startswith("  ") for line in lines[1:])
    assert " ".join(text.split()) == "warning: " + MESSAGE  # only spaces became line breaks


def test_messages_piped_stay_one_line(monkeypatch):
    import io

    from gyrocalc.report import wrap_message

    monkeypatch.delenv("COLUMNS", raising=False)
    assert wrap_message("note", MESSAGE, io.StringIO()) == "note: " + MESSAGE
