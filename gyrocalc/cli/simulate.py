"""``gyrocalc simulate``: the read-out chain, sample by sample (the run is :mod:`gyrocalc.simulation`'s)."""

from __future__ import annotations

import sys
from contextlib import contextmanager

import click

from ..errors import ExitStatus
from .inputs import load_spec_or_design, quantity
from .options import FORMAT, OUTPUT, IntRange, query_options, set_option
from .outputs import RESULT, console, notes, output_format, warn, write_result

#: a progress bar only for simulations of more than this many samples (and only on a terminal)
_PROGRESS_MIN_SAMPLES = 5e6


@click.command("simulate", short_help="Simulate the read-out chain sample by sample.")
@click.argument("spec_file", required=False, type=click.Path(dir_okay=False))
@set_option("--set correlation=0.5, or in a design file --set design.adc_bits=16")
@click.option("--adc-bits", type=IntRange(1, 32), help="ADC bits (default: what `solve` requires).")
@click.option("--noise-floor", help="Noise floor to simulate (default: the spec's first that meets the target; "
                                    "in a design file it replaces the design's noise).")
@query_options(exclude=("noise_floor",))
@click.option("--angles", type=IntRange(1, 100_000),
              help="Number of electrical angles over the full circle (default: 360, fewer where the "
                   "samples would pass the limit; see below).")
@click.option("--amplitudes", type=IntRange(2, 1000), default=2, show_default=True,
              help="Number of amplitudes from A_min to A_max (log-spaced).")
@click.option("--trials", type=IntRange(2, None),
              help="Independent estimates per (amplitude, angle) (default: 2000, fewer where the samples "
                   "would pass the limit; see below).")
@click.option("--seed", type=IntRange(0, None), default=0, show_default=True)
@FORMAT
@OUTPUT
@click.option("--strict", is_flag=True, help="Exit 1 on an inconclusive verdict too (else 0).")
def command(spec_file, overrides, noise_floor, fmt, output, strict, **flags):
    """Simulate the read-out: carriers, noise, N-bit quantiser, coherent demodulation, atan2.

    Reports, per amplitude, the simulated RMS error at the worst angle (found by the
    exact quantiser model, so the estimate is unbiased) with its standard error, the
    exact prediction angle by angle, and a verdict against the target. Without
    --adc-bits, the bits `solve` requires; without --noise-floor, the spec's first
    noise floor that meets the target. SPEC_FILE (`-`: standard input) may be a design
    file: its bits, noise and systematic terms are simulated; there --noise-floor,
    --noise-density, --gain and --full-scale set the design's keys.

    Without --angles and --trials, 360 angles and 2000 trials, where their samples
    (amplitudes x (angles + 2 worst) x trials x M) fit the limit of 2.5e8; else fewer
    angles first, down to 36 (the verdict is at the worst angles, searched apart), then
    fewer trials, down to 400 (they set the verdict's standard error), said in a note.

    Exit 0 when the verdict is "meets", 1 when it "misses"; "inconclusive" (within two
    standard errors of the target) exits 0, or 1 with --strict.
    """
    from ..simulation import SimulateOptions, counts_note, fit_counts, simulate

    fmt = output_format("simulate", fmt, output, ("table", "json", "yaml", "csv"), "table")
    if noise_floor:
        quantity("--noise-floor", noise_floor, "level")  # a bad value is the flag's error, not --set's
    options = SimulateOptions(floor_given=bool(noise_floor),
                              **{k: flags.pop(k) for k in ("adc_bits", "angles", "amplitudes", "trials", "seed")})
    flags["noise_floor"] = (noise_floor,) if noise_floor else ()
    spec, design, where, source = load_spec_or_design(spec_file, overrides, flags)
    fitted = fit_counts(spec, options)
    notes([n] if (n := counts_note(spec, options, fitted)) else [])
    data = simulate(spec, design, fitted, source=source, where=where, progress=_progress_bar).as_dict()
    from ..report import simulate_rows, simulate_table

    # the verdict's status, known before the output is written (a closed pipe keeps it)
    RESULT[0] = status = verdict_status(data["verdict"], strict)
    write_result(fmt, output, table=lambda console: simulate_table(data, console), data=data,
                 csv=lambda: simulate_rows(data))
    warn(data["warnings"])
    return status


def verdict_status(verdict: str, strict: bool = False) -> ExitStatus:
    """The exit status of a simulation's verdict: 0 ``meets``, 1 ``misses``; ``inconclusive``
    0, or 1 when ``strict``."""
    if verdict == "meets" or (verdict == "inconclusive" and not strict):
        return ExitStatus.OK
    return ExitStatus.CHECK_FAILED


@contextmanager
def _progress_bar(total):
    """A rich progress bar on a terminal's stderr for a simulation of ``total`` samples; the
    simulation's ``step(done, total)`` callback, or None (no terminal, or a short run)."""
    if not (sys.stderr.isatty() and total > _PROGRESS_MIN_SAMPLES):
        yield None
        return
    from rich.progress import Progress

    bar = Progress(transient=True, console=console(stderr=True))
    task = bar.add_task("simulating", total=1.0)
    bar.start()
    try:
        yield lambda done, tot: bar.update(task, completed=done / tot)
    finally:
        bar.stop()
