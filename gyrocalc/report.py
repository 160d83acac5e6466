"""Formatting of results: rich tables, JSON, YAML, CSV, atomic file output.

This module formats; it does not compute. ``rich`` is imported only by the table
renderers, so machine-readable output starts faster.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

from .units import ZERO_BELOW, format_angle, format_quantity

__all__ = [
    "FORMATS",
    "dumps",
    "rows_to_csv",
    "error_rows",
    "simulate_rows",
    "sweep_table",
    "write_atomic",
    "solution_table",
    "fmt_db",
]

FORMATS = ("table", "json", "yaml", "csv")
DB_LABEL = {"full_scale": "dBFS", "full_scale_sine": "dB re FS sine", "max_amplitude": "dB re A_max",
            "min_amplitude": "dB re A_min", "1 V": "dBV"}


def _clean(v):
    """Replace non-finite floats by None so JSON/YAML stay valid."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return v


def dumps(data: dict, fmt: str) -> str:
    """Serialise a result mapping as ``json`` or ``yaml`` (stable key order)."""
    data = _clean(data)
    if fmt == "json":
        return json.dumps(data, indent=2, allow_nan=False) + "\n"
    if fmt == "yaml":
        import yaml

        return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    raise ValueError(f"unknown format {fmt!r}")


def _csv_cell(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    return v


def rows_to_csv(rows, keys) -> str:
    """CSV text with a header of ``keys`` and one line per mapping in ``rows``."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys)
    for row in rows:
        w.writerow([_csv_cell(row.get(k)) for k in keys])
    return buf.getvalue()


def write_atomic(path: str | Path, text: str | None = None, *, writer=None, binary: bool = False,
                 option: str = "-o", inputs=()) -> list[str]:
    """Write an output file safely: atomically, through symlinks, keeping its mode.

    Give either ``text`` or ``writer``, a callable taking the open file (text, or
    bytes when ``binary``). On any exception (including KeyboardInterrupt) the
    temporary file is removed and the target is left untouched. The rules (devices,
    fifos, hard links, the input file ``inputs``, leftover ``.part`` files) are those
    of :mod:`gyrocalc._io`; returns its notes on leftovers removed.
    """
    from ._io import write_atomic as _write

    return _write(path, text, writer=writer, binary=binary, option=option, inputs=inputs)


def wrap_message(prefix: str, message: str, stream) -> str:
    """``prefix: message`` for ``stream`` (stderr): on a terminal, or when COLUMNS is set,
    wrapped at words to that width with continuation lines indented (never inside a word
    or a number); one line when piped without COLUMNS (grep, logs)."""
    import shutil
    import textwrap

    from ._terminal import MIN_COLUMNS, terminal_columns

    width = terminal_columns()  # None when unset or unusable (0, abc, a non-ASCII digit)
    if width is None:
        if not getattr(stream, "isatty", lambda: False)():
            return f"{prefix}: {message}"
        width = shutil.get_terminal_size().columns
    return textwrap.fill(message, width=max(width, MIN_COLUMNS), initial_indent=f"{prefix}: ", subsequent_indent="  ",
                         break_long_words=False, break_on_hyphens=False)


def fmt_db(x, digits=1) -> str:
    if x is None or not math.isfinite(x):
        return "—"
    return f"{x:+.{digits}f} dB"


def _angle_unit(x: float) -> tuple[str, float]:
    """A readable angle unit for values near ``x`` [rad]: (name, radians per unit)."""
    deg = math.degrees(abs(x))
    if deg >= 0.01:
        return "deg", math.pi / 180.0
    if deg * 3600 >= 0.01:
        return "arcsec", math.pi / 180.0 / 3600.0
    return "µrad", 1e-6


def render_text(render, data) -> str:
    """A rich renderer's output as plain text (no colours, no wrapping), for ``-o FILE``."""
    import io

    from rich.console import Console

    buf = io.StringIO()
    render(data, Console(file=buf, width=200, color_system=None, highlight=False, soft_wrap=True))
    return "\n".join(line.rstrip() for line in buf.getvalue().splitlines()) + "\n"


#: a value below this fraction of its context's scale (the target, the largest RMS error
#: of the table) is numerically zero: it prints as 0 (JSON keeps the number)
REL_ZERO = 1e-12


def _is_zero(x: float, scale: float | None) -> bool:
    """Numerically zero: below :data:`ZERO_BELOW` or :data:`REL_ZERO` of ``scale``."""
    bound = ZERO_BELOW if scale is None or not math.isfinite(scale) else max(ZERO_BELOW, REL_ZERO * abs(scale))
    return abs(x) < bound


def _n(x, spec: str, per: float = 1.0, scale: float | None = None) -> str:
    """A number for a table cell; a dash where there is none (None, inf, NaN).

    With ``scale`` (the context's scale, same unit as ``x``) a numerically zero ``x``
    (:func:`_is_zero`) prints as ``0``.
    """
    if x is None or not math.isfinite(x):
        return "—"
    if scale is not None and _is_zero(x, scale):
        return "0"
    return format(x / per, spec)


def _col(t, header: str, justify: str = "right", wrap: bool = False) -> None:
    """Add a column to table ``t``: a number column by default, never wrapped, never cut
    ("…"): see :func:`_print_table`. ``wrap``: a text column, wrapped at words."""
    t.add_column(header, justify=justify, no_wrap=not wrap, overflow="fold")


def _encodable(t, console, drop=()) -> list:
    """Table ``t``'s headers and text cells in what ``console``'s stream can encode (ASCII
    stand-ins, see :func:`gyrocalc._terminal.to_ascii`), before the columns are measured,
    so that a table on a non-UTF-8 terminal stays aligned; returns ``drop`` likewise."""
    from ._terminal import to_ascii

    enc = console.encoding
    if enc.startswith("utf"):
        return list(drop)
    for c in t.columns:
        if isinstance(c.header, str):
            c.header = to_ascii(c.header, enc)
        c._cells = [to_ascii(x, enc) if isinstance(x, str) else x for x in c._cells]
    return [to_ascii(h, enc) if isinstance(h, str) else h for h in drop]


def _print_table(t, console, drop=()) -> None:
    """Print table ``t`` within the console's width without cutting or splitting a number.

    A cell of a column that does not wrap (numbers, names) keeps its full width; a
    wrapping column keeps at least its longest word. When that is more than the width,
    the columns with the headers ``drop`` go, least important first, and a dim note names
    them. If even then the table is too wide, rich folds it (no "…", nothing lost).
    """
    drop = _encodable(t, console, drop)
    width = console.width
    opts = console.options.update_width(max(width, 10_000))
    need, full = _column_widths(t, console, opts)
    dropped = []
    for header in drop:
        if sum(need) <= width:
            break
        i = next((i for i, c in enumerate(t.columns) if c.header == header), None)
        if i is None:
            continue
        del t.columns[i]
        for j, c in enumerate(t.columns):
            c._index = j
        dropped.append(" ".join(str(header).split()))
        need, full = _column_widths(t, console, opts)
    if sum(need) <= width < sum(full):
        # the wrapping columns share what the others leave, each at least its longest word
        spare = width - sum(need)
        short = {i: full[i] - need[i] for i, c in enumerate(t.columns) if not c.no_wrap and full[i] > need[i]}
        total = sum(short.values())
        for i, d in short.items():
            t.columns[i].width = need[i] + min(d, spare * d // total) - t._get_padding_width(i)
    console.print(t)
    if dropped:
        console.print(f"[dim]not shown at this width: {'; '.join(dropped)} (a wider terminal or --format json "
                      "has them)[/]")


def _column_widths(t, console, opts) -> tuple[list[int], list[int]]:
    """Each column's needed and full width [cells] on ``console`` with render options ``opts``.

    Needed: the widest cell of a column that does not wrap, the longest word of one that
    does; full: the widest cell; both with the column's padding.
    """
    from rich.measure import Measurement

    need, full = [], []
    for i, c in enumerate(t.columns):
        pad = t._get_padding_width(i)
        sizes = [Measurement.get(console, opts, r) for r in [c.header, *c._cells]]
        lo, hi = max(m.minimum for m in sizes), max(m.maximum for m in sizes)
        need.append((hi if c.no_wrap else lo) + pad)
        full.append(hi + pad)
    return need, full


def floor_needed(case, ref: str, density: bool = False) -> str:
    """Why an infeasible case is and what makes it feasible, in words (:func:`gyrocalc.levers.why`).

    ``ref`` is the noise reference's label and ``density`` whether the spec gives the
    front end as a density (the lever is then a density). A case without the lever
    columns (``--method exact``'s own verdict) says what the exact statistics need.
    """
    from .levers import Terms, why

    text = why(case, Terms(ref, density))
    if text is not None:
        return text
    if case.noise_floor_required_db is not None:
        return (f"the exact statistics need the noise floor below {_n(case.noise_floor_required_db, '.1f')} {ref} "
                "with an ideal ADC")
    return "the exact statistics miss the target at this floor"


def solution_table(sol, console) -> None:
    """Render a :class:`gyrocalc.budget.Solution` on a rich console."""
    view = _SolutionView.of(sol)
    console.print("\n".join(_summary_lines(sol, view)))
    t, notes = _cases_table(sol, view)
    # narrow terminals: the density (sensitivity over the bandwidth) first, then the
    # ideal SNR (from the bits) and the floor needed (the floor less the margin)
    _print_table(t, console, drop=("density\ninput", "SNR\ndB", f"needed\n{view.ref}"))
    _print_case_notes(sol, console, view, notes)
    allocation_table(sol, console, view)
    _adc_and_gyro(sol, console, view.ref, view.ang)
    if sol.systematics is not None:
        (systematics_table if sol.systematics.allocated else effects_table)(sol, console, view.ang)


@dataclass(frozen=True)
class _SolutionView:
    """How a solution's figures are shown: the noise reference, the angle unit, the frame.

    Attributes
    ----------
    req : Requirements
        The solution's requirements.
    ref : str
        Label of the noise-floor reference (``dBFS``, ``dBV``, ...).
    unit : str
        Angle unit of the table (from the electrical target).
    per : float
        Size of ``unit``. [rad]
    rotation : bool
        Whether the target is stated in rotation (a column for the rotation angle).
    to_rot : float
        Rotation angle per electrical angle (1 when ``rotation`` is false). [-]
    has_density : bool
        Whether some case has an input noise density (a column for it).
    """

    req: object
    ref: str
    unit: str
    per: float
    rotation: bool
    to_rot: float
    has_density: bool

    @classmethod
    def of(cls, sol) -> "_SolutionView":
        """The view of :class:`gyrocalc.budget.Solution` ``sol``."""
        req = sol.requirements
        unit, per = _angle_unit(req.target_electrical_rad)
        rotation = req.target_electrical_rad != req.target_angle_error_rad
        to_rot = req.target_angle_error_rad / req.target_electrical_rad if rotation else 1.0
        return cls(req=req, ref=DB_LABEL[req.noise_reference], unit=unit, per=per, rotation=rotation,
                   to_rot=to_rot, has_density=any(c.sensitivity_v_per_sqrt_hz is not None for c in sol.cases))

    def ang(self, x) -> str:
        """An angle [rad] in the view's unit; ``0`` when numerically zero."""
        return "0" if _is_zero(x, None) else f"{x / self.per:.4g} {self.unit}"


def _summary_lines(sol, view) -> list[str]:
    """The lines above a solution's table: the answer, the target, the worst case, the limits."""
    from .levers import floor_limit_text, noiseless_text

    req, ang, ref = view.req, view.ang, view.ref
    lines = [
        f"[bold]target[/] {ang(req.target_angle_error_rad)} ({req.target_level})"
        + (f" of rotation = {ang(req.target_electrical_rad)} electrical" if view.rotation else "")
        + f"  →  σα* = {ang(req.target_sigma_rad)} (1 sigma)",
        f"[bold]worst case[/] A_min = {format_quantity(req.worst_case_amplitude_v, 'V')} at "
        f"α = {math.degrees(req.worst_case_angle_rad):.0f} deg;  ADC ±{format_quantity(req.full_scale_v, 'V')}",
        f"[bold]allowed noise[/] {format_quantity(req.allowed_noise_v, 'V')} rms per channel at the ADC",
        f"[bold]noise-floor limit[/] {floor_limit_text(req, ref)}",
        (f"[bold]noiseless front end[/] needs {req.adc_bits_noiseless_front_end} bits"
         if req.adc_bits_noiseless_front_end is not None else
         f"[bold]noiseless front end[/] no resolution meets the target: {noiseless_text(req)}"),
    ]
    lines[1:1] = _chain_lines(req, ang)
    if sol.method == "exact":
        lines.append("[bold]method[/] exact statistics, seed (3), (4): worst-case RMS error, bias included"
                     + ("; coverage from the exact distribution" if req.target_level[0].isdigit()
                        and "sigma" not in req.target_level else ""))
    best = next((c for c in sol.cases if c.feasible), None)
    if best is not None and len(sol.cases) == 1:
        lines.insert(0, _answer_line(best, req))
    if sol.source:
        lines.insert(0, f"[dim]{sol.source}[/]")
    return lines


def _answer_line(best, req) -> str:
    """The one-line answer of a single-floor solution: the bits and what decides them, then
    the requirement set that holds together."""
    answer = f"[bold]answer[/] {best.adc_bits} bits, " + bits_reason(best)
    if best.limit_bits is None:
        return answer
    return answer + "\n[bold]requirements[/] met together: " + ", ".join(_limit_items(best, req))


def bits_reason(c) -> str:
    """Why a feasible case has its bits: the target's need or the datasheet SNR's."""
    if c.adc_bits_snr is None or c.adc_bits_target is None or c.adc_enob is None:
        return "what the target needs"
    snr = 6.02 * c.adc_enob + 1.76
    if c.adc_bits > c.adc_bits_target:
        fewer = "bit" if c.adc_bits - 1 == 1 else "bits"
        return (f"set by the ADC's {snr:.1f} dB SNR (ENOB {c.adc_enob:.2f}: {c.adc_bits - 1} {fewer} cannot have "
                f"it); the target alone needs {c.adc_bits_target}")
    return f"what the target needs (the ADC's {snr:.1f} dB SNR allows {c.adc_bits_snr} or more)"


def _limit_items(c, req) -> list[str]:
    """The requirement set of a case as phrases: bits, input noise, converter noise."""
    v = _LimitTexts.of(c, req)
    items = [f"≥ {c.limit_bits} bits", f"input noise ≤ {v.input} rms" + (f" = {v.density}" if v.density else "")]
    items.append(f"{v.adc_name} {v.adc}{v.adc_unit}" if v.adc else "an ADC without noise of its own")
    margin = 20.0 * math.log10(c.limit_scale)
    items[-1] += (f"; equal margin {margin:+.1f} dB on the noise" if req.allocation_rule == "equal_margin"
                  else "; by the allocation's shares")
    return items


@dataclass(frozen=True)
class _LimitTexts:
    """A requirement set's limits as printed, each rounded to the side that meets the target
    (a limit typed in as shown still holds): upper limits down, an SNR up.

    Attributes
    ----------
    input, density, floor, own : str
        Input noise rms and per root hertz ('' without a density), the noise floor [dB], the
        converter's own noise per sample ('' where it has none).
    adc_name, adc, adc_unit : str
        The converter's limit in the form the spec gives its noise: "ADC SNR ≥", "ADC NSD ≤"
        or "ADC transition noise ≤", its number ('' where none) and unit.
    """

    input: str
    density: str
    floor: str
    own: str
    adc_name: str
    adc: str
    adc_unit: str

    @classmethod
    def of(cls, c, req) -> "_LimitTexts":
        """The texts of case ``c`` (a :class:`gyrocalc.budget.Case` with its set) under ``req``."""
        from .levers import _db_out, round_out

        def volts(x, unit="V"):
            return format_quantity(round_out(x, False), unit)

        has = bool(c.limit_adc_noise_v)
        if req.adc_noise_key == "noise_density":
            name, unit, adc = "ADC NSD ≤", " dBFS/Hz (full-scale sine)", _db_out(c.limit_adc_noise_density_db, False)
        elif req.adc_noise_key == "transition_noise":
            name, unit, adc = "ADC transition noise ≤", " LSB rms", f"{round_out(c.limit_adc_noise_lsb, False, 3):.3g}"
        else:
            name, unit, adc = "ADC SNR ≥", " dBFS (full-scale sine)", _db_out(c.limit_adc_snr_db, True)
        return cls(volts(c.limit_sensitivity_v),
                   volts(c.limit_sensitivity_v_per_sqrt_hz, "V/√Hz") if c.limit_sensitivity_v_per_sqrt_hz else "",
                   _db_out(c.limit_noise_floor_db, False), volts(c.limit_adc_noise_v) if has else "",
                   name, adc if has else "", unit)


def allocation_table(sol, console, view) -> None:
    """The requirement set that holds together, one row per feasible case: every item at its
    limit meets the target (the table above gives each item's sensitivity alone)."""
    from rich.table import Table

    rows = [c for c in sol.cases if c.feasible and c.limit_bits is not None]
    if sol.method == "exact" and any(c.feasible for c in sol.cases):
        console.print("[dim]requirement set: given by the default method (the real quantiser's worst case); "
                      "--method exact gives each item's sensitivity[/]")
    if not rows:
        return
    req = view.req
    rule = ("equal margin: the front end's and the ADC's noise as given, raised together until the target is just "
            "met" if req.allocation_rule == "equal_margin" else
            "by the allocation's shares of the noise's variance, the resolution's slack shared out in proportion")
    console.print(f"[bold]requirement set[/] every item at its limit meets the target together ({rule})")
    t = Table(show_header=True, header_style="bold", box=None, pad_edge=False, padding=(0, 1))
    adc_head = {"noise_density": "ADC NSD\n≤ dBFS/Hz", "transition_noise": "ADC noise\n≤ LSB"}.get(
        req.adc_noise_key, "ADC SNR\n≥ dBFS")
    heads = [f"floor\n{view.ref}", "bits\n≥", f"floor\n≤ {view.ref}", "input\n≤ rms"]
    if view.has_density:
        heads.append("density\n≤")
    heads += ["ADC noise\n≤ rms", adc_head, "margin\ndB", "front end\nshare", "ADC\nshare", "quant.\nshare"]
    for h in heads:
        _col(t, h)
    for c in rows:
        v = _LimitTexts.of(c, req)
        cells = [f"{c.noise_floor_db:.1f}", str(c.limit_bits), v.floor, v.input]
        if view.has_density:
            cells.append(v.density or "—")
        cells += [v.own or "0", v.adc or "—", _n(20.0 * math.log10(c.limit_scale), "+.1f"),
                  f"{100 * c.limit_share_front_end:.1f} %", f"{100 * c.limit_share_adc_noise:.1f} %",
                  f"{100 * max(c.limit_share_quantisation, 0.0):.1f} %"]
        t.add_row(*cells)
    # narrow terminals: the converter's noise in volts (its SNR stays), the floor (the
    # input noise stays), the density, the margin go first
    _print_table(t, console, drop=("ADC noise\n≤ rms", f"floor\n≤ {view.ref}", "density\n≤", "margin\ndB"))
    notes = ["ADC noise: its own, per sample; shares: of the noise's variance at the limits (the quantisation's: "
             "what the real quantiser adds)"]
    if not any(c.limit_adc_noise_v for c in rows):
        notes.append("the spec gives the ADC no noise of its own, so it gets none: give it a share with "
                     "allocation.adc_noise")
    console.print("[dim]" + "; ".join(notes) + "[/]")


@dataclass(frozen=True)
class _CaseNotes:
    """What the notes under a solution's table name, per noise floor (floor text, case).

    Attributes
    ----------
    decided : list of tuple
        Feasible cases where the real quantiser asked for more bits than LSB/sqrt(12).
    dithers : list of tuple
        Feasible cases that meet the target with fewer bits and added dither.
    fixes : list of str
        What each infeasible case needs, in words.
    """

    decided: list
    dithers: list
    fixes: list


def _quantiser_decided(c) -> bool:
    """Whether the real quantiser asked for more bits than the LSB/sqrt(12) model (case ``c``)."""
    return c.adc_bits_classical is not None and c.adc_bits > c.adc_bits_classical


def _cases_table(sol, view):
    """The table of a solution's cases, one row per noise floor, and the notes it needs.

    Returns
    -------
    tuple
        ``(table, _CaseNotes)``.
    """
    from rich.table import Table

    t = Table(show_header=True, header_style="bold", box=None, pad_edge=False, padding=(0, 1))
    _case_columns(t, view)
    notes = _CaseNotes(decided=[], dithers=[], fixes=[])
    for c in sol.cases:
        nf = f"{round(c.noise_floor_db, 1):g}"
        if c.feasible:
            cells = _feasible_cells(c, nf, view)
            if _quantiser_decided(c):
                notes.decided.append((nf, c))
            if c.adc_bits_with_dither is not None:
                notes.dithers.append((nf, c))
        else:
            notes.fixes.append(_fix_text(c, nf, view))
            cells = _infeasible_cells(c, nf, view)
        t.add_row(*cells)
    return t, notes


def _case_columns(t, view) -> None:
    """The columns of a solution's table (density and rotation only when they apply)."""
    ref, unit = view.ref, view.unit
    _col(t, f"floor\n{ref}")
    _col(t, "ADC\nbits")
    _col(t, "SNR\ndB")
    _col(t, "sensitivity\nrms, input")
    if view.has_density:
        _col(t, "density\ninput")
    _col(t, f"needed\n{ref}")
    _col(t, "margin\ndB")
    _col(t, f"achieved\n{unit}" + (" el." if view.rotation else ""))
    if view.rotation:
        _col(t, f"achieved\n{unit} rot.")


def _feasible_cells(c, nf, view) -> list[str]:
    """The row of a feasible case ``c`` at floor text ``nf``."""
    req, per = view.req, view.per
    cells = [nf, f"[bold green]{c.adc_bits}[/]" + ("[yellow]*[/]" if _quantiser_decided(c) else " "),
             _n(c.ideal_snr_db, ".1f"), format_quantity(c.sensitivity_v, "V")]
    if view.has_density:
        cells.append(format_quantity(c.sensitivity_v_per_sqrt_hz, "V/√Hz"))
    cells += [_n(c.noise_floor_required_db, ".1f"), _n(c.margin_db, "+.1f"),
              _n(c.achieved_angle_error_rad, ".4g", per, req.target_electrical_rad)]
    if view.rotation:
        cells.append(_n(c.achieved_angle_error_rad * view.to_rot, ".4g", per, req.target_angle_error_rad))
    return cells


def _infeasible_cells(c, nf, view) -> list[str]:
    """The row of an infeasible case ``c`` at floor text ``nf``: the floor needed and the margin."""
    cells = [nf, "[red]✗[/]", "", ""] + [""] * view.has_density
    cells += [_n(c.noise_floor_required_db, ".1f"), f"[red]{_n(c.margin_db, '+.1f')}[/]", ""]
    cells += [""] * view.rotation
    return cells


def _fix_text(c, nf, view) -> str:
    """Why the infeasible case ``c`` is, and its levers (:func:`floor_needed`), at floor text ``nf``."""
    return f"{nf} {view.ref}: {floor_needed(c, view.ref, view.req.noise_density_input_v_per_sqrt_hz is not None)}"


def _print_case_notes(sol, console, view, notes) -> None:
    """The notes under a solution's table: the quantiser, the dither, the fixes."""
    ref, req = view.ref, view.req
    console.print("[dim]achieved: the worst case over every angle and A_min..A_max through the real "
                  "quantiser; sensitivity: the largest input noise with every other item as given[/]")
    if notes.decided:
        console.print("[yellow]*[/] the real quantiser decided (the noise does not dither it): LSB/sqrt(12) "
                      "alone would ask for "
                      + ", ".join(f"{c.adc_bits_classical} at {nf}" for nf, c in notes.decided) + f" {ref}")
    for c in sol.cases:
        if not (c.feasible and c.noise_floor_lowest_db is not None):
            continue
        nf = f"{round(c.noise_floor_db, 1):g}"
        console.print(f"  {nf} {ref}: the {c.adc_bits} bits need the front end's noise as dither: they miss "
                      f"the target below {c.noise_floor_lowest_db:.1f} {ref}")
    for nf, c in notes.dithers:
        console.print(
            f"  {nf} {ref}: {c.adc_bits_with_dither} bits meet the target with dither added before the ADC: "
            f"{format_quantity(c.dither_v, 'V')} rms = {c.dither_lsb:.2f} LSB per sample, independent "
            f"per channel (achieved {_n(c.achieved_with_dither_rad, '.4g', view.per, req.target_electrical_rad)} "
            f"{view.unit})")
    if notes.fixes:
        console.print("[red]✗[/] infeasible: no ADC resolution meets the target")
        for f in notes.fixes:
            console.print(f"  {f}")


def _requirement_text(t) -> str:
    if not math.isfinite(t.requirement):
        return "any (no effect)" if t.requirement > 0 else "—"
    from .levers import round_out

    # rounded down: a requirement typed in as printed still holds
    if t.unit in ("µV", "ns", "ps"):
        return "≤ " + format_quantity(round_out(t.requirement, False), "V" if t.unit == "µV" else "s")
    return f"≤ {round_out(t.requirement / t.per_unit, False):.4g} {t.unit}"


def systematics_table(sol, console, ang) -> None:
    """The error budget: the noise's and each systematic term's share and requirement."""
    from rich.table import Table

    b = sol.systematics
    req = sol.requirements
    first = next((c for c in sol.cases if c.feasible), None)
    rule = ("in quadrature with the noise (the ADC is dithered)" if b.noise_rad ** 2 + b.systematic_rad ** 2
            >= req.target_sigma_rad ** 2 * (1 - 1e-9) else
            "linearly with the noise (at fewer bits the ADC would not be dithered: its own error adds linearly)")
    console.print(f"[bold]error budget[/] {100 * b.share:.0f} % of the target's variance to the systematic terms: "
                  f"S* = {ang(b.systematic_rad)}, combined {rule}; the noise gets {ang(b.noise_rad)} (1 sigma)")
    t = Table(show_header=True, header_style="bold", box=None, pad_edge=False, padding=(0, 1))
    _col(t, "term", "left")
    _col(t, "requirement", wrap=True)
    _col(t, "share")
    _col(t, "worst case")
    _col(t, "bounds", "left", wrap=True)
    if first is not None:
        if first.limit_bits is not None:
            v = _LimitTexts.of(first, req)
            t.add_row("noise", f"{first.limit_bits} bits, ≤ {v.input} rms input"
                      + (f", {v.adc_name} {v.adc}{v.adc_unit.split(' (')[0]}" if v.adc else ""),
                      "", f"{ang(first.limit_sigma_rad)}", "analog + ADC noise + quantisation at their limits, "
                      "1 sigma (the requirement set)")
        else:
            t.add_row("noise", f"{first.adc_bits} bits", "", f"{ang(first.achieved_sigma_rad)}",
                      "analog + ADC noise + quantisation, 1 sigma (achieved)")
    for row in b.terms:
        t.add_row(row.name, _requirement_text(row) + (" residual" if row.calibrated else ""),
                  f"{100 * row.share_fraction:.1f} %", ang(row.share_rad), row.bounds)
    _print_table(t, console, drop=("bounds",))  # narrow terminals: what each term's bound is on
    console.print(f"[dim]the systematic terms at their requirements: worst case {ang(b.worst_rad)}, RMS over angles "
                  f"{ang(b.rms_rad)} at A_min (each term's share is its worst case; they add at most to S*)"
                  + (f"; not budgeted: {', '.join(b.not_budgeted)}" if b.not_budgeted else "") + "[/]")


def _frame_angle(req, ang):
    """Angles in the target's frame: rotation figures say so."""
    return (lambda x: ang(x) + " rot.") if req.target_frame == "rotation" else ang


def _chain_lines(req, ang) -> list[str]:
    """The read-out timing and the target in gyro terms, when the spec gives them."""
    out = []
    if req.sample_rate_hz is not None:
        out.append(f"[bold]read-out[/] {req.demodulation} demodulation, f_s {format_quantity(req.sample_rate_hz, 'Hz')}, "
                   f"carrier {format_quantity(req.carrier_hz, 'Hz')}: M = {req.samples_per_estimate} samples per "
                   f"estimate at {format_quantity(req.estimate_rate_hz, 'Hz')} (B = "
                   f"{format_quantity(req.bandwidth_hz, 'Hz')}), processing gain {req.processing_gain_db:.1f} dB, "
                   f"noise gain {req.noise_gain * req.samples_per_estimate:.4g}/M")
    if req.noise_density_input_v_per_sqrt_hz is not None:
        out.append(f"[bold]front end[/] {format_quantity(req.noise_density_input_v_per_sqrt_hz, 'V/√Hz')} at the input")
    fa = _frame_angle(req, ang)
    if req.target_kind != "angle_error" or req.estimate_rate_hz is not None:
        parts = []
        if req.target_noise_sigma_rad is not None:
            parts.append(f"σ = {fa(req.target_noise_sigma_rad)} per estimate")
        if req.target_angle_noise_density_rad_per_sqrt_hz is not None:
            parts.append(f"{_density(req.target_angle_noise_density_rad_per_sqrt_hz)}")
        parts.append(f"Q = {fa(req.target_angle_white_noise_rad)}")
        parts.append(f"ADEV({req.allan_tau_s:g} s) = {_rate(req.target_allan_deviation_rad_per_s)}")
        parts.append(f"ARW {_arw(req.target_angle_random_walk_rad_per_sqrt_s)} from τ_min = {req.tau_min_s:g} s "
                     f"(rate noise density {_rate_density(req.target_rate_noise_density_rad_per_s_per_sqrt_hz)})")
        out.append("[bold]target as white angle noise[/] " + ", ".join(parts)
                   + (" (rotation)" if req.target_frame == "rotation" else " (electrical)"))
    if req.target_noise_kind is not None and req.target_angle_error_rad != req.target_noise_sigma_rad:
        # an angle_error beside the noise target: each on its own contributors, the tighter decides
        out.append(f"[bold]two targets[/] angle_error {fa(req.target_angle_error_rad)} ({req.target_level}) on the "
                   f"noise and the systematic terms, {req.target_noise_kind} on the noise alone: the "
                   f"{req.target_decided_by} target decides the noise's σ")
    return out


def _arw(x) -> str:
    """An angle random walk [rad/sqrt(s)] in deg/√h."""
    if x is None or not math.isfinite(x):
        return "—"
    return f"{math.degrees(x) * 60.0:.4g} deg/√h"


def _rate_density(x) -> str:
    """A rate noise density [rad/s/sqrt(Hz)] in deg/h/√Hz."""
    if x is None or not math.isfinite(x):
        return "—"
    return f"{math.degrees(x) * 3600.0:.4g} deg/h/√Hz"


def _rate(x) -> str:
    """A rate [rad/s] in deg/h (deg/s above 1 deg/s)."""
    if x is None or not math.isfinite(x):
        return "—"
    if _is_zero(x, None):
        return "0"
    dph = math.degrees(x) * 3600.0
    return f"{dph / 3600:.4g} deg/s" if abs(dph) >= 3600 else f"{dph:.4g} deg/h"


def _density(x) -> str:
    """An angle density [rad/sqrt(Hz)] in deg/√Hz or arcsec/√Hz."""
    if x is None or not math.isfinite(x):
        return "—"
    if _is_zero(x, None):
        return "0"
    deg = math.degrees(x)
    return f"{deg:.4g} deg/√Hz" if abs(deg) >= 0.1 else f"{deg * 3600:.4g} arcsec/√Hz"


def _adc_and_gyro(sol, console, ref, ang) -> None:
    """Per feasible case: the ADC noise allowed and the achieved figures in gyro terms."""
    from rich.table import Table

    req = sol.requirements
    feasible = [c for c in sol.cases if c.feasible]
    timed = req.estimate_rate_hz is not None
    if not feasible or not (timed or any(c.adc_noise_v for c in feasible)):
        return
    fa = _frame_angle(req, ang)
    t = Table(show_header=True, header_style="bold", box=None, pad_edge=False, padding=(0, 1))
    arw = f"ARW from\n{req.tau_min_s:g} s"
    for h in (f"floor\n{ref}", "per sample\nanalog", "ADC noise\ngiven", "ADC noise\nallowed",
              "ADC SNR\n≥ dBFS", "ADC NSD\n≤ dBFS/Hz", "angle noise\ndensity", "Q", f"ADEV\n{req.allan_tau_s:g} s", arw):
        _col(t, h)
    for c in feasible:
        t.add_row(f"{c.noise_floor_db:.1f}", format_quantity(c.sample_noise_v, "V"),
                  format_quantity(c.adc_noise_v, "V") if c.adc_noise_v else "0",
                  format_quantity(c.adc_noise_allowed_v, "V"), _n(c.adc_snr_required_db, ".1f"),
                  _n(c.adc_noise_density_allowed_db, ".1f"), _density(c.achieved_angle_noise_density_rad_per_sqrt_hz),
                  fa(c.achieved_angle_white_noise_rad) if c.achieved_angle_white_noise_rad is not None else "—",
                  _rate(c.achieved_allan_deviation_rad_per_s), _arw(c.achieved_angle_random_walk_rad_per_sqrt_s))
    # narrow terminals: the NSD (the SNR per hertz), the ARW (the ADEV at tau_min), the
    # angle noise density (Q per root hertz), the ADC noise given (an input) and the
    # analog noise per sample go first
    _print_table(t, console, drop=("ADC NSD\n≤ dBFS/Hz", arw, "angle noise\ndensity", "ADC noise\ngiven",
                                   "per sample\nanalog"))
    console.print("[dim]ADC noise: per sample at the ADC input, beside the quantisation (SNR and NSD against a "
                  "full-scale sine); allowed, SNR, NSD: sensitivities, each with every other item as given; gyro figures: the achieved worst case as white angle noise at the estimate "
                  "rate" + (", rotation" if req.target_frame == "rotation" else ", electrical")
                  + f"; ARW: the line N/√τ it stays below for every τ ≥ {req.tau_min_s:g} s (white angle noise "
                  "falls as 1/τ, an ARW as 1/√τ)[/]")


def effects_table(sol, console, ang) -> None:
    """The systematic terms under a pure noise target: reported, not allocated."""
    from rich.table import Table

    b = sol.systematics
    req = sol.requirements
    kind = req.target_kind.replace("_", " ")
    console.print(f"[bold]systematic terms[/] not allocated: a static angle error does not enter "
                  f"{'an' if kind[0] in 'aeiou' else 'a'} {kind} target (it cancels in the rate's differences); "
                  "each term at one unit:")
    t = Table(show_header=True, header_style="bold", box=None, pad_edge=False, padding=(0, 1))
    _col(t, "term", "left")
    _col(t, "at")
    _col(t, "angle error\nelectrical")
    _col(t, "scale factor\nppm, peak")
    for e in b.effects:
        t.add_row(e.name, f"{e.magnitude / e.per_unit:g} {e.unit}", ang(e.angle_error_rad)
                  + (" rms" if e.random else ""), "random" if e.random else f"{e.scale_factor * 1e6:.4g}")
    _print_table(t, console)
    console.print("[dim]angle error: the peak over every angle and A_min..A_max; under a constant rate a term "
                  "e(α) is a scale-factor error de/dα (peak shown) that averages out over a turn; aperture jitter "
                  "is random and adds to the noise"
                  + ("; the INL (in LSB) needs the bits: no case is feasible"
                     if "inl" not in b.not_budgeted and all(e.name != "inl" for e in b.effects) else "") + "[/]")


_METHOD_LABEL = {
    "linear": "linear (13)",
    "second-order": "2nd order (12)*",
    "exact": "exact (3), (4)",
    "mc": "Monte Carlo",
    "crb": "CRB, A unknown",
    "crb-known-amplitude": "CRB, A known",
}


def error_table(data: dict, methods, console) -> None:
    """Render ``gyrocalc error`` results side by side."""
    from rich.table import Table

    inp = data["inputs"]
    scale = max(data[m.replace("-", "_")]["rms_rad"] for m in methods)
    unit, per = _angle_unit(scale)
    sig = (f"σ1 = σ2 = {format_quantity(inp['sigma1_v'], 'V')}" if inp["sigma1_v"] == inp["sigma2_v"] else
           f"σ1 = {format_quantity(inp['sigma1_v'], 'V')}, σ2 = {format_quantity(inp['sigma2_v'], 'V')}")
    console.print(
        f"U1 = {format_quantity(inp['u1_v'], 'V')}, U2 = {format_quantity(inp['u2_v'], 'V')} "
        f"(A = {format_quantity(inp['amplitude_v'], 'V')}, α = {math.degrees(inp['angle_rad']):.4g}°), "
        f"{sig}, r = {inp['correlation']:g}")
    t = Table(box=None, header_style="bold", pad_edge=False, padding=(0, 1))
    _col(t, "method", "left")
    for col in ("mean (bias)", "std", "rms"):
        _col(t, f"{col}\n{unit}")
    for m in methods:
        d = data[m.replace("-", "_")]
        t.add_row(_METHOD_LABEL[m], *(_n(d[k + '_rad'], ".6g", per, scale) for k in ("mean", "std", "rms")))
    _print_table(t, console, drop=(f"std\n{unit}",))  # narrow terminals: the std (from the rms and the bias)
    if "mc" in methods:
        d = data["mc"]
        console.print(f"[dim]Monte Carlo: {d['trials']} trials; standard errors: mean "
                      f"{_n(d['mean_se_rad'], '.2g', per, scale)}, std {_n(d['std_se_rad'], '.2g', per, scale)}, "
                      f"rms {_n(d['rms_se_rad'], '.2g', per, scale)} {unit}[/]")
    if "second-order" in methods:
        console.print("[dim]* seed (10)-(12) corrected: bias = [(s2²-s1²)/2 sin 2α - r s1 s2 cos 2α]/A²[/]")


def error_rows(data: dict, methods) -> tuple[list, list]:
    """``gyrocalc error`` as flat CSV rows, one per method: ``method`` (its JSON key), the
    results (``mean_rad``, ...; Monte Carlo's standard errors and trials), then the inputs."""
    keys = ["method", "mean_rad", "std_rad", "rms_rad", "mean_se_rad", "std_se_rad", "rms_se_rad", "trials"]
    keys += list(data["inputs"])
    rows = []
    for m in methods:
        name = m.replace("-", "_")
        rows.append({"method": name, **data[name], **data["inputs"]})
    return rows, keys


def simulate_rows(data: dict) -> tuple[list, list]:
    """``gyrocalc simulate`` as flat CSV rows, one per amplitude: the ADC bits and noise
    floor simulated, then the amplitude's keys as in JSON's ``amplitudes``."""
    rows = [{"adc_bits": data["adc_bits"], "noise_floor_db": data["noise_floor_db"], **r}
            for r in data["amplitudes"]]
    keys = ["adc_bits", "noise_floor_db"] + [k for k in (rows[0] if rows else {}) if k not in
                                              ("adc_bits", "noise_floor_db")]
    return rows, keys


def simulate_table(data: dict, console) -> None:
    """Render ``gyrocalc simulate`` results: simulated against the exact prediction, per amplitude."""
    from rich.table import Table

    rows = data["amplitudes"]
    unit, per = _angle_unit(max(r["worst_rms_rad"] for r in rows))
    console.print(
        f"[dim]{data['source']}[/]\n"
        f"{data['adc_bits']}-bit ADC, LSB {format_quantity(data['lsb_v'], 'V')}; noise floor "
        f"{round(data['noise_floor_db'], 1):g} dB = {format_quantity(data['noise_v'], 'V')} rms per estimate "
        + (f"+ ADC {format_quantity(data['adc_noise_v'], 'V')} per sample " if data.get("adc_noise_v") else "")
        + f"({data['noise_per_sample_lsb']:.2g} LSB per sample"
        + ("" if data["dithered"] else ", not dithering the quantiser") + "); "
        + (f"{data['demodulation']} demodulation, M = {data['samples_per_estimate']}; "
           if data.get("demodulation") == "sine" or data.get("samples_per_estimate", 1) > 1 else "")
        + (f"injected: {', '.join(data['systematics'])}; " if data.get("systematics") else "")
        + f"{data['angles']} angles + the worst x {data['trials']} trials, seed {data['seed']}")
    t = Table(box=None, header_style="bold", pad_edge=False, padding=(0, 1))
    scale = max(r["worst_rms_rad"] for r in rows)
    over = (f"rms over angles\nsimulated {unit}", f"rms over angles\npredicted {unit}")
    for h in ("amplitude\ninput", "worst\nangle deg", f"rms there\nsimulated {unit}",
              f"rms there\npredicted {unit}", *over, "angles within\n3 std errors"):
        _col(t, h)
    for r in rows:
        w = r["within_3_se"]
        t.add_row(format_quantity(r["amplitude_v"], "V"), f"{math.degrees(r['worst_angle_rad']):.3f}",
                  f"{_n(r['worst_rms_rad'], '.4g', per, scale)} ± {_n(r['worst_rms_se_rad'], '.2g', per, scale)}",
                  _n(r['predicted_worst_rad'], ".4g", per, scale), _n(r['rms_over_angles_rad'], ".4g", per, scale),
                  _n(r['predicted_rms_over_angles_rad'], ".4g", per, scale),
                  "—" if w is None else ("[green]" if w >= 0.95 else "[yellow]") + f"{100 * w:.1f} %[/]")
    # narrow terminals: the RMS over angles (predicted, then simulated), then the worst angle
    _print_table(t, console, drop=(over[1], over[0], "worst\nangle deg"))
    colour = {"meets": "green", "misses": "red", "inconclusive": "yellow"}
    # "meets the target", "misses the target", "inconclusive against the target"
    said = {"meets": "meets", "misses": "misses", "inconclusive": "inconclusive against"}
    more = " (within 2 standard errors: run more --trials)"
    noise = data.get("noise_target")
    accuracy = data.get("accuracy_verdict", data["verdict"] if noise is None else None)
    if accuracy is not None:
        tu, tp = _angle_unit(data["target_angle_error_rad"])
        console.print(
            f"[{colour[accuracy]}]{said[accuracy]}[/] the target {data['target_angle_error_rad'] / tp:.4g} {tu} "
            f"({data['target_level']}, electrical): simulated worst case "
            f"{_n(data['achieved_angle_error_rad'], '.4g', tp, scale)} ± {_n(data['achieved_se_rad'], '.2g', tp, scale)}"
            f" {tu}" + (more if accuracy == "inconclusive" else ""))
    if noise is not None:
        v, unit = data["noise_verdict"], data["noise_target_unit"]
        console.print(
            f"[{colour[v]}]{said[v]}[/] the {noise} target {data['noise_target_value']:.4g} {unit} "
            f"({data.get('noise_target_frame') or 'electrical'}): simulated worst-case white angle noise "
            f"{data['achieved_noise_value']:.4g} ± {data['achieved_noise_se_value']:.2g} {unit}"
            + (" (the injected terms' static error left out: it does not enter a noise target)"
               if data.get("systematics") else "") + (more if v == "inconclusive" else ""))
        if accuracy is not None:
            console.print(f"[{colour[data['verdict']]}]{said[data['verdict']]}[/] both targets")
    if data["clipped_fraction"] > 0:
        console.print(f"[red]clipping[/] in {100 * data['clipped_fraction']:.3g} % of samples")


# ---------------------------------------------------------------------------------------
# sweep plot and table, check table, JUnit XML


def _sweep_cell(name: str, x) -> str:
    """A sweep table cell, its unit from the column's suffix; a dash where there is none."""
    if name == "limited_by":
        return x or ""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—" if name != "adc_bits" else "[red]✗[/]"
    if name == "adc_bits":
        return f"{int(x)}"
    if name.endswith("_rad"):
        return format_angle(x)
    for suffix, unit in (("_v_per_sqrt_hz", "V/√Hz"), ("_v", "V"), ("_hz", "Hz")):
        if name.endswith(suffix):
            return format_quantity(x, unit)
    if name.endswith("_db"):
        return f"{x:+.1f}" if name == "margin_db" else f"{x:g}"
    return f"{x:.4g}"


def sweep_table(columns: dict, console) -> None:
    """Render a sweep's main columns (name -> list of values, one per point) as a table;
    headers are the CSV/JSON column names."""
    from rich.table import Table

    t = Table(box=None, header_style="bold", pad_edge=False, padding=(0, 1))
    for name in columns:
        _col(t, name)
    for row in zip(*columns.values()):
        t.add_row(*(_sweep_cell(name, x) for name, x in zip(columns, row)))
    # narrow terminals: the achieved error, then the margin, then what limits (never a swept input)
    _print_table(t, console, drop=[c for c in ("achieved_angle_error_rad", "margin_db", "limited_by") if c in columns])


def _fmt_value(value: float, unit: str) -> str:
    if unit == "rad":
        return format_angle(value)
    if unit == "%":
        return f"{value:.3g} %"
    return format_quantity(value, unit)


def _said(c, method: str) -> bool:
    """Whether a passing check's line is printed under the table: the exact statistics'
    angle error, a noise target's forms, a systematic term reported under a noise target."""
    from .gyro import TARGET_FIGURES

    return ((c.name == "angle_error" and method != "linear") or c.name in TARGET_FIGURES
            or (c.name.startswith("term_") and not math.isfinite(c.limit)
                and "not budgeted in the spec" not in c.message))


def check_table(reports, console) -> None:
    """Render design reports on a rich console: one row per check."""
    from rich.table import Table

    from .report import fmt_db

    for rep in reports:
        status = "[bold green]PASS[/]" if rep.passed else "[bold red]FAIL[/]"
        console.print(f"{status} {rep.source}")
        t = Table(box=None, header_style="bold", pad_edge=False, padding=(0, 1))
        for col, just in (("check", "left"), ("", "left"), ("value", "right"), ("limit", "right"),
                          ("margin", "right")):
            _col(t, col, just)
        for c in rep.checks:
            mark = "[green]✓[/]" if c.passed else "[red]✗[/]"
            t.add_row(c.name, mark, _fmt_value(c.value, c.unit), _fmt_value(c.limit, c.unit),
                      fmt_db(c.margin_db))
        _print_table(t, console, drop=("margin",))  # narrow terminals: the margin (from value and limit)
        for c in rep.checks:
            if not c.passed or _said(c, rep.method):
                # wrapped at words on a terminal; one line when piped (the console soft-wraps)
                console.print(f"  [red]✗[/] {c.name}: {c.message}" if not c.passed else f"  {c.name}: {c.message}")
    failed = sum(not r.passed for r in reports)
    if len(reports) > 1:
        console.print(f"{len(reports) - failed} of {len(reports)} designs pass")


@dataclass(frozen=True)
class LoadError:
    """A design file that could not be loaded: ``check`` reports it as a JUnit error.

    Attributes
    ----------
    source : str
        The file as given on the command line.
    type : str
        The exception's class name, e.g. ``SpecError``.
    message : str
        The one-line error text (as printed after ``error:`` on stderr).
    """

    source: str
    type: str
    message: str


def _xml_safe(text) -> str:
    """``text`` with every character XML 1.0 does not allow written as a backslash escape.

    Control characters (``\\x01``, ``\\x1b``) become ``\\x01``, ``\\x1b``; a lone
    surrogate that stands for an undecodable byte of a file name (Python's
    surrogateescape, ``b'\\xff'`` -> ``'\\udcff'``) becomes that byte's ``\\xff``; any other
    lone surrogate and U+FFFE/U+FFFF become ``\\uHHHH``. Tab, newline and carriage return
    are kept.
    """
    from ._io import escape_characters

    return escape_characters(str(text), _XML_FORBIDDEN)


#: the characters XML 1.0 forbids: the complement of tab, LF, CR, U+0020-U+D7FF,
#: U+E000-U+FFFD and U+10000-U+10FFFF, written as the few ranges it is (the negated
#: class of the allowed ranges takes 16 ms to compile, at every start of the program)
_XML_FORBIDDEN = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def junit_xml(reports) -> str:
    """JUnit XML: one ``testsuite`` per design file, one ``testcase`` per check.

    A failed check is a ``failure`` element whose message holds the value, limit and
    margin; GitLab, Jenkins and GitHub test reporters read this format. A
    :class:`LoadError` among ``reports`` (a file that did not load) is a suite of its
    own with one ``load`` test case holding an ``error`` element. Suites keep the order
    of ``reports``. The XML is well-formed for any file name and message: characters
    XML 1.0 does not allow are backslash escapes (see :func:`_xml_safe`).
    """
    import xml.etree.ElementTree as ET

    x = _xml_safe
    checked = [r for r in reports if not isinstance(r, LoadError)]
    total = sum(len(r.checks) for r in checked) + (len(reports) - len(checked))
    failures = sum(not c.passed for r in checked for c in r.checks)
    root = ET.Element("testsuites", name="gyrocalc check", tests=str(total), failures=str(failures),
                      errors=str(len(reports) - len(checked)), time="0")

    for rep in reports:
        source = x(rep.source)
        stem = x(Path(rep.source).stem.replace(".", "_"))
        if isinstance(rep, LoadError):
            suite = ET.SubElement(root, "testsuite", name=source, tests="1", failures="0", errors="1",
                                  skipped="0", time="0")
            case = ET.SubElement(suite, "testcase", classname=f"gyrocalc.check.{stem}", name="load",
                                 time="0", file=source)
            ET.SubElement(case, "error", message=x(rep.message), type=x(rep.type)).text = x(rep.message)
            continue
        suite = ET.SubElement(root, "testsuite", name=source, tests=str(len(rep.checks)),
                              failures=str(sum(not c.passed for c in rep.checks)), errors="0",
                              skipped="0", time="0")
        for c in rep.checks:
            case = ET.SubElement(suite, "testcase", classname=f"gyrocalc.check.{stem}", name=x(c.name),
                                 time="0", file=source)
            numbers = (f"value {c.value:.6g} {c.unit}, limit {c.limit:.6g} {c.unit}, "
                       f"margin {c.margin_db:+.2f} dB")
            if c.passed:
                ET.SubElement(case, "system-out").text = x(f"{numbers}: {c.message}")
            else:
                fail = ET.SubElement(case, "failure", message=x(f"{c.name} failed: {numbers}"), type="CheckFailed")
                fail.text = x(c.message)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


_MAX_CURVES = 8


def _axis_scale(axis):
    """(label unit, divisor) for showing an axis' values."""
    import numpy as np

    v = np.abs(np.asarray(axis.values))
    top = v.max() if v.size else 1.0
    if axis.kind == "voltage":
        return ("mV", 1e-3) if top < 1 else ("V", 1.0)
    if axis.kind == "angle":
        deg = np.degrees(top)
        return ("deg", np.pi / 180) if deg >= 0.1 else ("arcsec", np.pi / 180 / 3600)
    if axis.kind == "frequency":
        return ("Hz", 1.0) if top < 1e3 else ("kHz", 1e3)
    if axis.kind == "level":
        return ("dB", 1.0)
    return ("", 1.0)


def _axis_label(axis, spec) -> str:
    from .report import DB_LABEL

    unit, _ = _axis_scale(axis)
    if axis.kind == "level":
        unit = DB_LABEL[spec.noise_reference]
    return f"{axis.key} [{unit}]" if unit else axis.key


def plot_sweep(sw, path, fh=None) -> None:
    """Draw ADC bits (top) and input-stage sensitivity (bottom) against the first swept key,
    one curve per value of the second (at most 8, evenly picked), the other keys at their
    first value; infeasible points are marked ✗ along the top of the bits panel. Written
    atomically, or into the open binary file ``fh`` (the format from ``path``'s suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c_axis, curves = _sweep_curves(sw)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(9, 6.5), constrained_layout=True)
    data = _PlotData.of(sw, c_axis, curves, plt.get_cmap("viridis"))
    top = (data.bits.max() if data.bits.size else 16) + 1.5
    any_undith, any_bad = _draw_curves(ax1, ax2, data, top)
    top += 0.3 * max(0, len(curves) - 3)
    all_bad = _shade_infeasible(ax1, ax2, data)
    _label_panels(ax1, ax2, data, top)
    _legend(fig, ax1, data, (any_bad, all_bad.any(), any_undith))
    ax1.set_title(_plot_title(sw, c_axis), fontsize=10)
    try:
        save = lambda f: fig.savefig(f, dpi=130, format=Path(path).suffix.lstrip(".").lower())  # noqa: E731
        if fh is not None:
            save(fh)
        else:
            write_atomic(path, writer=save, binary=True, option="--plot")
    finally:
        plt.close(fig)


def _sweep_curves(sw):
    """The curves of a sweep plot: ``(c_axis, [(axis, value, flat point indices), ...])``.

    A grid of two or more keys: one curve per picked value of the second key (at most
    :data:`_MAX_CURVES`, evenly picked), the other keys at their first value; else one
    curve (a zip's points in order, or a grid's first key alone).
    """
    import numpy as np

    xs = np.asarray(sw.axes[0].values)
    if sw.mode == "grid" and len(sw.axes) > 1:
        c_axis = sw.axes[1]
        n2 = len(c_axis.values)
        picks = np.unique(np.round(np.linspace(0, n2 - 1, min(n2, _MAX_CURVES))).astype(int))
        idx = []
        for j in picks:
            sub = [np.arange(len(xs)), np.full(len(xs), j)] + [np.zeros(len(xs), int) for _ in sw.axes[2:]]
            idx.append(np.ravel_multi_index(sub, sw.shape))
        return c_axis, [(c_axis, c_axis.values[j], ix) for j, ix in zip(picks, idx)]
    curves = [(None, None, np.arange(sw.size))]       # zip: the points in order
    if sw.mode == "grid":
        rest = [np.arange(len(xs))] + [np.zeros(len(xs), int) for _ in sw.axes[1:]]
        curves = [(None, None, np.ravel_multi_index(rest, sw.shape))]
    return None, curves


@dataclass(frozen=True)
class _PlotData:
    """The evaluated curves of a sweep plot and their scales.

    Attributes
    ----------
    x_axis : SweepAxis
        The first swept key (the abscissa).
    xdiv : float
        Size of the abscissa's display unit (in the key's SI unit).
    c_axis : SweepAxis or None
        The key that tells the curves apart (none for one curve).
    curves : list of tuple
        ``(axis, value, flat point indices)`` per curve.
    rows : list of dict
        The evaluated sweep rows of each curve.
    colors : numpy.ndarray
        One RGBA colour per curve.
    bits : numpy.ndarray
        The finite ADC bits of all curves. [bits]
    sens : numpy.ndarray
        The finite sensitivities of all curves. [V]
    sunit : str
        Display unit of the sensitivity (``nV``, ``µV`` or ``mV``).
    sdiv : float
        Size of ``sunit``. [V]
    spec : Spec
        The sweep's base spec (for the noise reference of level axes).
    """

    x_axis: object
    xdiv: float
    c_axis: object
    curves: list
    rows: list
    colors: object
    bits: object
    sens: object
    sunit: str
    sdiv: float
    spec: object

    @classmethod
    def of(cls, sw, c_axis, curves, cmap) -> "_PlotData":
        """Evaluate the ``curves`` of sweep ``sw``; colours from the colormap ``cmap``."""
        import numpy as np

        colors = cmap(np.linspace(0, 0.9, len(curves)))
        rows = [sw.evaluate(inputs=_inputs_at(sw, ix)) for (_, _, ix) in curves]
        all_bits = [r["adc_bits"] for r in rows]
        bits = np.concatenate([b[np.isfinite(b)] for b in all_bits]) if all_bits else np.array([])
        sens = np.concatenate([r["sensitivity_v"] for r in rows])
        sens = sens[np.isfinite(sens)]
        sunit, sdiv = "µV", 1e-6
        if sens.size and sens.max() < 1e-6:
            sunit, sdiv = "nV", 1e-9
        elif sens.size and sens.min() >= 1e-3:
            sunit, sdiv = "mV", 1e-3
        x_axis = sw.axes[0]
        return cls(x_axis=x_axis, xdiv=_axis_scale(x_axis)[1], c_axis=c_axis, curves=curves, rows=rows,
                   colors=colors, bits=bits, sens=sens, sunit=sunit, sdiv=sdiv, spec=sw.spec)


def _draw_curves(ax1, ax2, data, top):
    """Draw each curve: bits (steps, open circles where not dithered) and sensitivity.

    Infeasible points are a row of ✗ per curve below ``top`` [bits]. Returns
    ``(any not dithered, any infeasible)``.
    """
    import numpy as np

    any_undith = any_bad = False
    for i, ((cax, cval, _), rows, color) in enumerate(zip(data.curves, data.rows, data.colors)):
        x = np.asarray(rows[data.x_axis.column]) / data.xdiv
        label = None
        if cax is not None:
            cu, cd = _axis_scale(cax)
            label = f"{cval / cd:.4g} {cu}".strip()
        bits = rows["adc_bits"]
        ax1.plot(x, bits, drawstyle="steps-mid", color=color, label=label, lw=1.6)
        undith = rows["dithered"] == 0
        if undith.any():
            any_undith = True
            ax1.plot(x[undith], bits[undith], "o", mfc="none", color=color, ms=4)
        ax2.plot(x, rows["sensitivity_v"] / data.sdiv, color=color, lw=1.6)
        bad = ~rows["feasible"]
        if bad.any():
            any_bad = True       # one row of markers per curve along the top of the panel
            ax1.plot(x[bad], np.full(bad.sum(), top - 0.35 - 0.3 * i), "x", color=color, ms=3.5, mew=1)
    return any_undith, any_bad


def _shade_infeasible(ax1, ax2, data):
    """Shade, on both panels, the points infeasible for every curve; returns their mask."""
    import numpy as np

    all_bad = np.logical_and.reduce([~r["feasible"] for r in data.rows])
    if all_bad.any():
        x = np.asarray(data.rows[0][data.x_axis.column]) / data.xdiv
        half = np.abs(np.diff(x)).min() / 2 if x.size > 1 else 0.5
        for a in (ax1, ax2):
            for xi in x[all_bad]:
                a.axvspan(xi - half, xi + half, color="0.88", lw=0, zorder=0)
    return all_bad


def _label_panels(ax1, ax2, data, top) -> None:
    """Limits, scales, labels and grids of the bits (``ax1``, up to ``top``) and sensitivity panels."""
    ax1.set_ylim(bottom=max(0, (data.bits.min() if data.bits.size else 0) - 1.5), top=top)
    ax1.set_ylabel("required ADC resolution [bits]")
    ax1.grid(True, alpha=0.3)
    sens = data.sens / data.sdiv
    if sens.size and sens.max() > 10 * sens.min():
        ax2.set_yscale("log")
    ax2.set_ylabel(f"input-stage sensitivity [{data.sunit} rms, input]")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.set_xlabel(_axis_label(data.x_axis, data.spec))
    if data.x_axis.log:
        ax2.set_xscale("log")


def _legend(fig, ax1, data, marks) -> None:
    """The figure's legend: the curves, then the markers in use.

    ``marks`` is ``(any infeasible, any infeasible for every curve, any not dithered)``.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    any_bad, all_bad, any_undith = marks
    handles, labels = ax1.get_legend_handles_labels()
    if any_bad:
        handles.append(Line2D([], [], ls="none", marker="x", color="0.3", ms=4))
        labels.append("infeasible (no ADC meets the target)")
        if all_bad:
            handles.append(plt.Rectangle((0, 0), 1, 1, color="0.88"))
            labels.append("infeasible for every curve")
    if any_undith:
        handles.append(Line2D([], [], ls="none", marker="o", mfc="none", color="0.3", ms=4))
        labels.append("not dithered (check with gyrocalc simulate)")
    if handles:
        title = _axis_label(data.c_axis, data.spec) if data.c_axis is not None else None
        fig.legend(handles, labels, fontsize=8, title=title, title_fontsize=8, loc="outside right upper")


def _plot_title(sw, c_axis) -> str:
    """The plot's title: the sweep file, and in a grid the keys held at their first value."""
    fixed = [a for a in sw.axes[2:]] if c_axis is not None else list(sw.axes[1:])
    note = ", ".join(f"{a.key} = {a.values[0] / _axis_scale(a)[1]:.4g} {_axis_scale(a)[0]}".strip() for a in fixed)
    return f"{Path(sw.source).name}: ADC bits and sensitivity" + (f" ({note})" if note and sw.mode == "grid" else "")


def _inputs_at(sw, ix):
    """Swept values at flat point indices ``ix``."""
    import numpy as np

    ix = np.asarray(ix)
    if sw.mode == "zip":
        return {a.key: np.asarray(a.values)[ix] for a in sw.axes}
    sub = np.unravel_index(ix, sw.shape)
    return {a.key: np.asarray(a.values)[i] for a, i in zip(sw.axes, sub)}
