"""``gyrocalc sweep``: solve a spec over a grid of swept keys, the rows streamed chunk by chunk."""

from __future__ import annotations

import sys

import click

from ..errors import ExitStatus, GyrocalcError
from .inputs import document
from .options import query_options, set_option
from .outputs import check_output, console, notes, output_format, warn, write_rows

_PLOT_SUFFIXES = (".png", ".svg", ".pdf")
_SWEEP_FORMATS = ("csv", "json", "jsonl", "yaml", "table")
#: a sweep's table (--format table, or the rows beside --plot) shows at most this many points
_SWEEP_TABLE_MAX_POINTS = 10_000
# progress bar only for sweeps of more than this many points (and only on a terminal)
_PROGRESS_MIN_POINTS = 200_000


@click.command("sweep")
@click.argument("sweep_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
              help="Write the rows to this file (atomically) instead of stdout (`-`: stdout).")
@click.option("--format", "fmt", type=click.Choice(_SWEEP_FORMATS, case_sensitive=False), default=None,
              help="Row format (any case): CSV with a header, a JSON array, one JSON object per line, a "
                   "YAML list, or a table of the main columns (at most 10000 points). Default: from -o FILE's "
                   "extension, else csv; the table with --plot and no -o.")
@click.option("--plot", "plot_file", type=click.Path(dir_okay=False, writable=True),
              help="Also draw ADC bits and sensitivity against the first swept key (.png, .svg, .pdf).")
@set_option("--set correlation=0.5 or --set 'sweep.correlation=[0, 0.5]'")
@query_options
def command(sweep_file, output, fmt, plot_file, overrides, **flags):
    """Solve a spec over a grid (or zip) of swept keys: one row per point.

    SWEEP_FILE is a spec plus a `sweep:` block mapping dotted spec keys to a list or a
    range ({from, to, step} or {from, to, num, scale: log}); `mode: zip` pairs equal-
    length lists instead of taking their cartesian product. Rows are the swept inputs,
    then the columns of a `gyrocalc solve` case. `-` reads SWEEP_FILE from standard
    input; the query flags patch its spec.
    """
    from ..sweep import sweep_from_document

    targets, fmt, implicit_table = _targets(output, plot_file, fmt)
    data, where, source = document(sweep_file, overrides, flags, query=False)
    sw = sweep_from_document(data, where, source=source)
    msgs = []
    if fmt == "table" and sw.size > _SWEEP_TABLE_MAX_POINTS:
        if not implicit_table:
            raise GyrocalcError(f"--format table: {sw.size} points are more than a table shows "
                                f"({_SWEEP_TABLE_MAX_POINTS}); write the rows with -o rows.csv (or .json, .jsonl)")
        fmt = None  # the plot alone; a note says where the rows are
        msgs.append(f"{sw.size} points: too many for a table, the rows are not printed; "
                    "write them with -o rows.csv (or --format csv)")
    feasible = _write(sw, fmt, targets, plot_file)
    warn(msgs + _notes(sw, feasible))
    return ExitStatus.OK


def _targets(output, plot_file, fmt):
    """The rows' and the plot's targets and the rows' format, all checked before any work;
    and whether the format is the table implied by --plot alone."""
    if plot_file == "-":  # a PNG, SVG or PDF is no use on a terminal or in a pipe of rows
        raise GyrocalcError("--plot -: a plot is not written to standard output; give a .png, .svg or .pdf "
                            "file name")
    targets = [check_output(output, "-o"), check_output(plot_file, "--plot")]
    if all(targets) and targets[0].kind != "stream" and targets[0].same_file(targets[1]):
        raise GyrocalcError(f"-o {output} and --plot {plot_file} are the same file; give two names")
    # rows on the terminal beside a plot: the table, not pages of CSV
    implicit_table = plot_file is not None and output is None and fmt is None
    fmt = output_format("sweep", fmt, output, _SWEEP_FORMATS, "table" if implicit_table else "csv")
    if plot_file:
        from pathlib import Path

        if Path(plot_file).suffix.lower() not in _PLOT_SUFFIXES:
            raise GyrocalcError(f"--plot {plot_file}: expected a .png, .svg or .pdf file name")
        _require_matplotlib()
    return targets, fmt, implicit_table


def _require_matplotlib():
    from importlib.util import find_spec

    if find_spec("matplotlib") is None:  # checked before any work, without importing it
        raise GyrocalcError('--plot needs matplotlib: pip install "gyrocalc[plot]"')


def _write(sw, fmt, targets, plot_file) -> int:
    """Write the rows (``fmt`` None: none) and the plot; the number of feasible points.

    Rows and plot are made in full before either is put in place: nothing is written
    when the command fails (an error, a signal, a full disk).
    """
    from .._io import Outputs

    with Outputs() as out:
        if sys.stderr.isatty() and sw.size > _PROGRESS_MIN_POINTS:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            with Progress(TextColumn("sweep"), BarColumn(), TextColumn("{task.completed:,}/{task.total:,}"),
                          TimeRemainingColumn(), console=console(stderr=True), transient=True) as bar:
                task = bar.add_task("sweep", total=sw.size)
                writer = _RowWriter(sw, fmt, lambda k: bar.advance(task, k))
                write_rows(out, targets[0], writer)
        else:
            writer = _RowWriter(sw, fmt)
            write_rows(out, targets[0], writer)
        if plot_file:
            from ..report import plot_sweep

            out.write(targets[1], lambda fh: plot_sweep(sw, plot_file, fh=fh), binary=True)
    notes(out.notes)
    return writer.feasible


class _RowWriter:
    """Writes a sweep's rows into a file, chunk by chunk, and counts its feasible points."""

    def __init__(self, sw, fmt, progress=None):
        self.sw, self.fmt, self.progress, self.feasible = sw, fmt, progress, 0

    def __call__(self, fh) -> None:
        from ..sweep import CHUNK_SIZE

        rows = _SweepRows(fh, self.fmt, self.sw)
        for cols in self.sw.chunks(CHUNK_SIZE):
            feasible = cols["feasible"]
            self.feasible += int(feasible.sum())
            rows.add(cols)
            if self.progress is not None:
                self.progress(len(feasible))
        rows.close()


def _notes(sw, feasible: int) -> list:
    """The warnings of a sweep: infeasible points."""
    msgs = []
    if feasible < sw.size:
        msgs.append(f"{sw.size - feasible} of {sw.size} points are infeasible "
                    "(no ADC resolution meets the target; adc_bits is empty)")
    return msgs


class _SweepRows:
    """A sweep's rows written chunk by chunk in one of :data:`_SWEEP_FORMATS` (``None``: not
    written). CSV, JSON and JSON lines stream; YAML is dumped per chunk; the table is
    rendered at the end (on the terminal's console when ``fh`` is stdout)."""

    def __init__(self, fh, fmt, sw):
        self.fh, self.fmt, self.columns, self.first = fh, fmt, sw.columns, True
        self.table = {c: [] for c in _sweep_table_columns(sw)} if fmt == "table" else None
        if fmt == "csv":
            from ..sweep import csv_header

            fh.write(csv_header(self.columns))
        elif fmt == "json":
            fh.write("[\n")

    def add(self, cols) -> None:
        from ..sweep import format_chunk

        if self.fmt in ("csv", "jsonl"):
            self.fh.write(format_chunk(cols, self.columns, self.fmt))
        elif self.fmt == "json":  # JSON lines of numbers only: a comma ends each but the last
            text = format_chunk(cols, self.columns, "jsonl")
            self.fh.write(("" if self.first else ",\n") + text[:-1].replace("\n", ",\n"))
        elif self.fmt == "yaml":
            import json

            import yaml

            rows = [json.loads(line) for line in format_chunk(cols, self.columns, "jsonl").splitlines()]
            self.fh.write(yaml.safe_dump(rows, sort_keys=False))
        elif self.fmt == "table":
            import numpy as np

            n = len(cols["feasible"])
            for c, values in self.table.items():
                values.extend(np.broadcast_to(cols[c], (n,)).tolist())
        self.first = False

    def close(self) -> None:
        if self.fmt == "json":
            self.fh.write("\n]\n")
        elif self.fmt == "table":
            from ..report import render_text, sweep_table

            if self.fh is sys.stdout:
                sweep_table(self.table, console())
            else:
                self.fh.write(render_text(sweep_table, self.table))


def _sweep_table_columns(sw) -> list:
    """The table's columns: the swept inputs, then the answer (bits, sensitivity, margin, achieved, what limits)."""
    inputs = [a.column for a in sw.axes]
    return inputs + [c for c in ("adc_bits", "sensitivity_v", "margin_db", "achieved_angle_error_rad", "limited_by")
                     if c not in inputs]
