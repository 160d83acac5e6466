"""The options the commands share: number types, ``--format``, ``-o``, ``--set`` and the query flags."""

from __future__ import annotations

import click

__all__ = ["FLOAT", "INT", "IntRange", "FORMAT", "OUTPUT", "SET", "QUERY_FLAGS", "DESIGN_FLAG_KEYS",
           "flag", "format_option", "set_option", "query_options"]


class _AsciiNumber:
    """A click number type that takes only ASCII digits (Python's int() and float() also
    read full-width and other Unicode digits: ``--trials`` in full-width digits (U+FF10..U+FF19) is not a number here)."""

    def convert(self, value, param, ctx):
        if isinstance(value, str) and not value.isascii():
            from ..units import _ascii_hint

            self.fail(f"{_ascii_hint(value) or 'a number is ASCII text; '}got {value!r}", param, ctx)
        return super().convert(value, param, ctx)


class _Float(_AsciiNumber, click.types.FloatParamType):
    pass


class _Int(_AsciiNumber, click.types.IntParamType):
    pass


class IntRange(_AsciiNumber, click.IntRange):
    """click's IntRange of ASCII digits only."""


FLOAT, INT = _Float(), _Int()


def format_option(formats, default: str, what: str = "Output format"):
    """``--format`` with ``formats`` (case-insensitive); the default is resolved by
    :func:`gyrocalc.cli.outputs.output_format`."""
    return click.option("--format", "fmt", type=click.Choice(formats, case_sensitive=False), default=None,
                        help=f"{what} (any case). Default: from -o FILE's extension, else {default}.")


FORMAT = format_option(["table", "json", "yaml", "csv"], "table")


def set_option(example: str):
    """``--set KEY=VALUE`` (repeatable), its help with an example the command accepts."""
    return click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                        help=f"Override a key, e.g. {example} (repeatable; errors name the override).")


SET = set_option("--set correlation=0.5 or --set design.adc_bits=16")
OUTPUT = click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
                      help="Write to this file (atomically) instead of stdout (`-`: stdout).")

# quick-query flags: (option name, spec path, help). The same flags patch the spec of
# solve, sweep, check and simulate (see gyrocalc.cli.inputs.document); order: as in the help.
QUERY_FLAGS = (
    ("target", ("target", "angle_error"), "Allowed angle error, e.g. '10 arcsec' (electrical, or with --rotation "
     "of the case rotation)."),
    ("rotation", ("target", "angle"), "The target is a rotation angle psi of the case (alpha = n K psi)."),
    ("level", ("target", "level"), "Target level: '1 sigma', '3 sigma' or a coverage such as 0.9973."),
    ("mode_number", ("sensor", "mode_number"), "Wave mode number n of the resonator (2 for a hemisphere)."),
    ("angular_gain", ("sensor", "angular_gain"), "Bryan's angular gain K, 0 < K <= 1 (0.277 for a hemisphere)."),
    ("carrier", ("sensor", "frequency"), "Carrier (resonator) frequency f0, e.g. '5 kHz'."),
    ("amplitude", ("amplitude",), "Amplitude range at the input stage, peak unless written "
     "Vrms or Vpp, e.g. '50 mV..2 V' or '35 mVrms..1.4 Vrms'."),
    ("noise_floor", ("noise_floor",), "Noise floor(s), e.g. '-100 dB' (repeatable; replaces a "
     "front_end.noise_density)."),
    ("noise_density", ("front_end", "noise_density"), "Input-referred noise density, e.g. '20 nV/sqrt(Hz)' "
     "(replaces the spec's noise_floor; needs the read-out timing)."),
    ("correlation", ("correlation",), "Correlation r of the channels' noise."),
    ("full_scale", ("adc", "full_scale"), "ADC full scale (peak), e.g. '2.5 V'."),
    ("gain", ("front_end", "gain"), "Front-end gain [V/V]."),
    ("sample_rate", ("adc", "sample_rate"), "ADC sample rate f_s, e.g. '1 MHz'."),
    ("bandwidth", ("front_end", "bandwidth"), "Noise bandwidth of one estimate, e.g. '100 Hz' (readout.bandwidth "
     "when the spec has adc.sample_rate, else front_end.bandwidth)."),
    ("enob_loss", ("adc", "enob_loss"), "Bits lost to ADC non-idealities."),
    ("samples", ("adc", "samples_per_estimate"), "Samples averaged per envelope estimate."),
)

#: in a design file (check, simulate), these flags set the design block's keys: the
#: design's noise, gain and full scale are what is checked and simulated
DESIGN_FLAG_KEYS = {"noise_floor": ("design", "noise_floor"), "noise_density": ("design", "noise_density"),
                    "gain": ("design", "gain"), "full_scale": ("design", "full_scale")}


def flag(name: str) -> str:
    """The option of a query flag's name: ``noise_floor`` -> ``--noise-floor``."""
    return "--" + name.replace("_", "-")


def _query_option(name: str, help_: str):
    """One query flag of :data:`QUERY_FLAGS` as a click option."""
    opt = flag(name)
    if name == "noise_floor":
        return click.option(opt, name, multiple=True, help=help_)
    if name == "rotation":
        return click.option(opt, name, is_flag=True, default=False, help=help_)
    if name == "correlation":
        return click.option(opt, "-r", name, type=FLOAT, help=help_)
    if name in ("samples", "mode_number"):
        return click.option(opt, name, type=INT, help=help_)
    if name in ("gain", "enob_loss", "angular_gain"):
        return click.option(opt, name, type=FLOAT, help=help_)
    return click.option(opt, name, help=help_)


def query_options(f=None, *, exclude=()):
    """The query flags of :data:`QUERY_FLAGS` as click options (``exclude``: flags the
    command defines its own way)."""
    def decorate(f):
        for name, _, help_ in reversed(QUERY_FLAGS):
            if name not in exclude:
                f = _query_option(name, help_)(f)
        return f

    return decorate(f) if f is not None else decorate
