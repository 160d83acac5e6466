"""``gyrocalc error``: the angle error (bias, std, RMS) of given noisy envelopes by each method."""

from __future__ import annotations

import click

from ..errors import ExitStatus
from .inputs import is_bare, quantity
from .options import FLOAT, FORMAT, OUTPUT, IntRange
from .outputs import output_format, warn, write_result

METHODS = ("linear", "second-order", "exact", "mc", "crb", "crb-known-amplitude")


@click.command("error", short_help="Angle error (bias, std, RMS) of noisy envelopes by each method.")
@click.option("--u1", help="Noiseless envelope of channel 1, e.g. '30 mV' (with --u2).")
@click.option("--u2", help="Noiseless envelope of channel 2, e.g. '1 V'.")
@click.option("--amplitude", "amplitude", help="Envelope amplitude A (with --angle) instead of --u1/--u2.")
@click.option("--angle", help="Electrical angle alpha, e.g. '30 deg'.")
@click.option("--sigma", required=True, help="Noise standard deviation on U1, e.g. '5 mV'.")
@click.option("--sigma2", help="Noise standard deviation on U2 (default: --sigma).")
@click.option("-r", "--correlation", type=FLOAT, default=0.0, show_default=True, help="Noise correlation r.")
@click.option("--method", type=click.Choice(METHODS + ("all",)), default="all", show_default=True)
@click.option("--seed", type=IntRange(0, None), default=0, show_default=True, help="Monte Carlo seed.")
@click.option("--digits", type=IntRange(1, 6), default=2, show_default=True,
              help="Monte Carlo: significant digits for adaptive stopping (JCGM 101 7.9).")
@click.option("--trials", type=IntRange(2, None), help="Monte Carlo: a fixed number of trials instead.")
@click.option("--max-trials", type=IntRange(4, None), default=10_000_000, show_default=True,
              help="Monte Carlo: the cap of the adaptive run (at least 4: two batches of two trials).")
@FORMAT
@OUTPUT
def command(**options):
    """Angle error of noisy envelopes: bias, std and RMS by each method.

    Give the envelopes as --u1/--u2 or as --amplitude/--angle. CSV has one row per method.
    """
    fmt = output_format("error", options["fmt"], options["output"], ("table", "json", "yaml", "csv"), "table")
    query = _query(options)
    from ..forward import forward_errors

    methods = METHODS if options["method"] == "all" else (options["method"],)
    res = forward_errors(query, methods)
    data = res.as_dict()
    from ..report import error_rows, error_table

    write_result(fmt, options["output"], table=lambda console: error_table(data, methods, console), data=data,
                 csv=lambda: error_rows(data, methods))
    warn(res.warnings)
    return ExitStatus.OK


def _query(options: dict):
    """The :class:`~gyrocalc.forward.ErrorQuery` of the options, each checked (errors name the flag)."""
    from ..errors import SpecError
    from ..forward import ErrorQuery

    v1, v2, amplitude = _envelopes(options)
    s1 = quantity("--sigma", options["sigma"], "voltage")
    s2 = s1 if options["sigma2"] is None else quantity("--sigma2", options["sigma2"], "voltage")
    for option, v in (("--sigma", s1), ("--sigma2", s2)):
        if not v > 0:
            raise SpecError(f"must be positive, got {v:g}", file=option)
    r, trials, max_trials = options["correlation"], options["trials"], options["max_trials"]
    if not -1 < r < 1:
        raise SpecError(f"must satisfy -1 < r < 1, got {r:g}", file="--correlation")
    from ..limits import check_trials
    from ..sanity import check_error_inputs

    check_trials("--trials", trials)
    check_trials("--max-trials", max_trials if trials is None and options["method"] in ("mc", "all") else None)
    check_error_inputs(amplitude, v1, v2, (("--sigma", s1), ("--sigma2", s2)))
    return ErrorQuery(v1, v2, s1, s2, r, seed=options["seed"], digits=options["digits"], trials=trials,
                      max_trials=max_trials)


def _envelopes(options: dict):
    """``(U1, U2, A or None)`` [V] from --u1/--u2 or --amplitude/--angle (a bare angle of
    more than a turn is read in radians, with a warning)."""
    import math

    from ..errors import SpecError

    u1, u2, amplitude, angle = (options[k] for k in ("u1", "u2", "amplitude", "angle"))
    if (u1 is None) != (u2 is None) or (amplitude is None) != (angle is None) or \
            (u1 is None) == (amplitude is None):
        raise SpecError("give either --u1 and --u2, or --amplitude and --angle", file="command line")
    a = None
    if u1 is not None:
        v1, v2 = quantity("--u1", u1, "amplitude"), quantity("--u2", u2, "amplitude")
    else:
        a = quantity("--amplitude", amplitude, "amplitude")
        th = quantity("--angle", angle, "angle")
        if abs(th) > 2 * math.pi and is_bare(angle):
            warn([f"--angle {angle} is read as {angle} rad = {math.degrees(th):.6g} deg; write '{angle} deg' "
                  "for degrees"])
        v1, v2 = a * math.sin(th), a * math.cos(th)
    if v1 == 0 and v2 == 0:
        raise SpecError("the envelopes are both zero: the angle is undefined", file="--u1")
    return v1, v2, a
