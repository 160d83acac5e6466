"""Formatting of results: rich tables, JSON, YAML, CSV, atomic file output.

This module formats; it does not compute. ``rich`` is imported only by the table
renderers, so machine-readable output starts faster.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from pathlib import Path

from .units import format_angle, format_quantity

__all__ = [
    "FORMATS",
    "dumps",
    "rows_to_csv",
    "write_atomic",
    "solution_table",
    "fmt_db",
]

FORMATS = ("table", "json", "yaml", "csv")
DB_LABEL = {"full_scale": "dBFS", "max_amplitude": "dB re A_max", "min_amplitude": "dB re A_min",
            "1 V": "dBV"}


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
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys)
    for row in rows:
        w.writerow([_csv_cell(row.get(k)) for k in keys])
    return buf.getvalue()


def write_atomic(path: str | Path, text: str | None = None, *, writer=None) -> None:
    """Write a file through a temporary name in the same folder, renamed when complete.

    Give either ``text`` or ``writer``, a callable taking the open text file. On any
    exception (including KeyboardInterrupt) the temporary file is removed and the
    target is left untouched.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            if writer is not None:
                writer(fh)
            else:
                fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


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


def solution_table(sol, console) -> None:
    """Render a :class:`gyrocalc.budget.Solution` on a rich console."""
    from rich.table import Table

    req = sol.requirements
    ref = DB_LABEL[req.noise_reference]
    unit, per = _angle_unit(req.target_electrical_rad)
    ang = lambda x: f"{x / per:.4g} {unit}"  # noqa: E731
    rotation = req.target_electrical_rad != req.target_angle_error_rad
    lines = [
        f"[bold]target[/] {ang(req.target_angle_error_rad)} ({req.target_level})"
        + (f" of rotation = {ang(req.target_electrical_rad)} electrical" if rotation else "")
        + f"  →  σα* = {ang(req.target_sigma_rad)} (1 sigma)",
        f"[bold]worst case[/] A_min = {format_quantity(req.worst_case_amplitude_v, 'V')} at "
        f"α = {math.degrees(req.worst_case_angle_rad):.0f} deg;  ADC ±{format_quantity(req.full_scale_v, 'V')}",
        f"[bold]allowed noise[/] {format_quantity(req.allowed_noise_v, 'V')} rms per channel at the ADC",
        f"[bold]noise-floor limit[/] {req.noise_floor_limit_db:.1f} {ref}: no ADC meets the target above it",
        f"[bold]noiseless front end[/] needs {req.adc_bits_noiseless_front_end} bits",
    ]
    if sol.source:
        lines.insert(0, f"[dim]{sol.source}[/]")
    console.print("\n".join(lines))
    has_density = any(c.sensitivity_v_per_sqrt_hz is not None for c in sol.cases)
    t = Table(show_header=True, header_style="bold", box=None, pad_edge=False, padding=(0, 1))
    t.add_column(f"floor\n{ref}", justify="right")
    t.add_column("ADC\nbits", justify="right")
    t.add_column("SNR\ndB", justify="right")
    t.add_column("sensitivity\nrms, input", justify="right")
    if has_density:
        t.add_column("density\ninput", justify="right")
    t.add_column(f"needed\n{ref}", justify="right")
    t.add_column("margin\ndB", justify="right")
    t.add_column(f"achieved\n{unit}", justify="right")
    fixes = []
    for c in sol.cases:
        nf = f"{c.noise_floor_db:g}"
        if c.feasible:
            cells = [nf, f"[bold green]{c.adc_bits}[/]" + ("" if c.dithered else "[yellow]![/]"),
                     f"{c.ideal_snr_db:.1f}", format_quantity(c.sensitivity_v, "V")]
            if has_density:
                cells.append(format_quantity(c.sensitivity_v_per_sqrt_hz, "V/√Hz"))
            cells += [f"{c.noise_floor_required_db:.1f}", f"{c.margin_db:+.1f}",
                      f"{c.achieved_angle_error_rad / per:.4g}"]
        else:
            fix = f"{nf} {ref}: needs a floor ≤ {c.noise_floor_required_db:.1f} {ref}"
            if c.amplitude_min_required_v is not None:
                fix += f" or A_min ≥ {format_quantity(c.amplitude_min_required_v, 'V')}"
            fixes.append(fix)
            cells = [nf, "[red]✗[/]", "", ""] + [""] * has_density
            cells += [f"{c.noise_floor_required_db:.1f}", f"[red]{c.margin_db:+.1f}[/]", ""]
        t.add_row(*cells)
    console.print(t)
    if fixes:
        console.print("[red]✗[/] infeasible: no ADC resolution meets the target")
        for f in fixes:
            console.print(f"  {f}")
    if any(c.feasible and not c.dithered for c in sol.cases):
        console.print("[yellow]![/] the analog noise does not dither the quantiser (see warnings)")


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
    t.add_column("method")
    for col in ("mean (bias)", "std", "rms"):
        t.add_column(f"{col}\n{unit}", justify="right")
    for m in methods:
        d = data[m.replace("-", "_")]
        t.add_row(_METHOD_LABEL[m], *(f"{d[k + '_rad'] / per:.6g}" for k in ("mean", "std", "rms")))
    console.print(t)
    if "mc" in methods:
        d = data["mc"]
        console.print(f"[dim]Monte Carlo: {d['trials']} trials; standard errors: mean "
                      f"{d['mean_se_rad'] / per:.2g}, std {d['std_se_rad'] / per:.2g}, "
                      f"rms {d['rms_se_rad'] / per:.2g} {unit}[/]")
    if "second-order" in methods:
        console.print("[dim]* seed (10)-(12) corrected: bias = [(s2²-s1²)/2 sin 2α - r s1 s2 cos 2α]/A²[/]")


def simulate_table(data: dict, console) -> None:
    """Render ``gyrocalc simulate`` results: simulated against predicted, per amplitude."""
    from rich.table import Table

    rows = data["amplitudes"]
    unit, per = _angle_unit(max(r["worst_rms_rad"] for r in rows))
    console.print(
        f"[dim]{data['source']}[/]\n"
        f"{data['adc_bits']}-bit ADC, LSB {format_quantity(data['lsb_v'], 'V')}; noise floor "
        f"{data['noise_floor_db']:g} dB = {format_quantity(data['noise_v'], 'V')} rms; "
        f"{data['angles']} angles x {data['trials']} trials, seed {data['seed']}"
        + ("" if data["dithered"] else "  [yellow](not dithered)[/]"))
    t = Table(box=None, header_style="bold", pad_edge=False, padding=(0, 1))
    t.add_column("amplitude\ninput", justify="right")
    t.add_column(f"worst rms\nsimulated {unit}", justify="right")
    t.add_column(f"worst\npredicted {unit}", justify="right")
    t.add_column(f"rms over angles\nsimulated {unit}", justify="right")
    t.add_column(f"rms over angles\npredicted {unit}", justify="right")
    t.add_column("sim/pred", justify="right")
    for r in rows:
        ratio = r["rms_over_angles_rad"] / r["predicted_rms_over_angles_rad"]
        t.add_row(format_quantity(r["amplitude_v"], "V"), f"{r['worst_rms_rad'] / per:.4g}",
                  f"{r['predicted_worst_rad'] / per:.4g}", f"{r['rms_over_angles_rad'] / per:.4g}",
                  f"{r['predicted_rms_over_angles_rad'] / per:.4g}",
                  ("[green]" if abs(ratio - 1) < 0.05 else "[yellow]") + f"{ratio:.3f}[/]")
    console.print(t)
    if data["clipped_fraction"] > 0:
        console.print(f"[red]clipping[/] in {100 * data['clipped_fraction']:.3g} % of samples")
