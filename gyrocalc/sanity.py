"""Refusals of inputs that are not physical, and warnings for results a designer would not believe.

Kept apart from the models (budget, checks, montecarlo) so that they stay about the
physics; the CLI calls these at the top of a command (refusals) and after it
(warnings). Pure: raises :class:`~gyrocalc.errors.SpecError` or returns messages.
"""

from __future__ import annotations

import math

from .stages.converter import ideal_snr_db
from .errors import SpecError
from .spec import MAX_ADC_BITS, SourceMap, Spec, check_dbfs
from .units import format_quantity

__all__ = ["MIN_TRUSTED_BITS", "solve_warnings", "validate_design", "check_enob_loss", "check_adc_snr", "ideal_snr_db",
           "check_error_inputs"]

#: below this many bits the LSB/sqrt(12) quantisation model (uniform, independent error)
#: is a poor description: with 3 bits there are 8 levels over the full scale
MIN_TRUSTED_BITS = 4

#: noise below this fraction of the signal gives an angle error below double precision's
#: resolution of an angle (eps = 2.2e-16 per rad): the results would be round-off
MIN_NOISE_RATIO = 1e-15
#: noise below this [V] has a variance that underflows double precision (1e-300 V^2)
MIN_NOISE_V = 1e-150


def solve_warnings(sol) -> list[str]:
    """Warnings on a :class:`~gyrocalc.budget.Solution` beyond the model's own."""
    out = []
    bits = sol.requirements.adc_bits_noiseless_front_end
    if bits is None:
        from .levers import noiseless_text

        out.append("no resolution meets the target, even with a noiseless front end: "
                   + noiseless_text(sol.requirements, advice=True))
    elif bits > MAX_ADC_BITS:
        out.append(f"even a noiseless front end needs {bits} bits, more than any ADC (> {MAX_ADC_BITS}): "
                   "raise amplitude.min or the gain, lower the full scale, or relax the target")
    for c in sol.cases:
        if c.feasible and c.adc_bits is not None and c.adc_bits < MIN_TRUSTED_BITS:
            out.append(f"noise floor {c.noise_floor_db:g} dB: {c.adc_bits} bits is too few for the error model, "
                       f"which is first order in LSB/A (below {MIN_TRUSTED_BITS} bits); check the design with "
                       "`gyrocalc simulate`")
    return out


def check_enob_loss(enob_loss: float, adc_bits: int, *, file: str, line: int | None = None,
                    key: str = "adc.enob_loss") -> None:
    """An ADC cannot lose as many bits as it has."""
    if enob_loss >= adc_bits:
        raise SpecError(f"adc.enob_loss must be below the ADC's {adc_bits} bits (it cannot lose all of them), got "
                        f"{enob_loss:g}" if not key else f"must be below the ADC's {adc_bits} bits (it cannot lose "
                        f"all of them), got {enob_loss:g}", file=file, line=line, key=key or None, value=enob_loss)


def check_adc_snr(spec: Spec, adc_bits: int, *, file: str, line: int | None = None, bits_key: str = "design.adc_bits",
                  where: SourceMap | None = None) -> None:
    """A datasheet SNR (or noise density, over the Nyquist band) better than the ideal
    quantiser of the converter's bits (less adc.enob_loss) is a contradiction: no N-bit
    converter has it (the model would set the converter's own noise to 0)."""
    adc = spec.adc
    if adc.snr is not None:
        snr, key, shown = adc.snr, "adc.snr", f"{adc.snr:g} dB"
    elif adc.noise_density is not None and adc.sample_rate is not None:
        snr = -adc.noise_density - 10.0 * math.log10(0.5 * adc.sample_rate)
        key, shown = "adc.noise_density", f"{adc.noise_density:g} dBFS/Hz (an SNR of {snr:.2f} dB over f_s/2)"
    else:
        return
    effective = adc_bits - adc.enob_loss
    ideal = ideal_snr_db(effective)
    if snr > ideal + 1e-9:
        of = f"{adc_bits}-bit" if adc.enob_loss == 0 else f"{adc_bits}-bit (less adc.enob_loss {adc.enob_loss:g})"
        lfile, lline = where.locate(tuple(key.split("."))) if where is not None else (file, line)
        raise SpecError(f"contradicts {bits_key} = {adc_bits}: the ideal SNR of a {of} converter is "
                        f"6.02 x {effective:g} + 1.76 = {ideal:.2f} dB, and no {adc_bits}-bit converter has more; "
                        f"give the SNR of the converter chosen or its bits, got {shown}", file=lfile, line=lline,
                        key=key)


def validate_design(spec: Spec, design, data: dict, where: SourceMap) -> None:
    """Refuse a design no converter has: enob_loss >= bits, an SNR better than the bits
    allow, dBFS against a noise reference other than the full scale (more than 32 bits
    is refused by the design block's own field)."""
    file, line = where.locate(("adc", "enob_loss"))
    check_enob_loss(spec.adc.enob_loss, design.adc_bits, file=file, line=line)
    check_adc_snr(spec, design.adc_bits, file=file, where=where)
    smallest = spec.front_end.gain * spec.amplitude.min
    if spec.full_scale_v < smallest:
        key = ("design", "full_scale") if design.full_scale is not None else ("adc", "full_scale")
        file, line = where.locate(key)
        shown = format_quantity(spec.full_scale_v, "V") if spec.full_scale_v >= 1e-12 else f"{spec.full_scale_v:.4g} V"
        raise SpecError(f"the full scale ({shown}) is below the smallest signal at "
                        f"the ADC, front_end.gain x amplitude.min = {format_quantity(smallest, 'V')}: every sample "
                        "would clip at every amplitude and no angle is measured; raise the full scale",
                        file=file, line=line, key=".".join(key))
    block = data.get("design") if isinstance(data, dict) else None
    if isinstance(block, dict) and "noise_floor" in block:
        check_dbfs(block["noise_floor"], data.get("noise_reference", "full_scale"), where, ("design", "noise_floor"))


def check_error_inputs(amplitude_v: float | None, u1: float, u2: float, sigmas) -> None:
    """The forward query's inputs: a positive amplitude, noise the floats can carry."""
    import math

    if amplitude_v is not None and not amplitude_v > 0:
        raise SpecError(f"must be positive (an envelope's size; the direction is --angle: add 180 deg to it), "
                        f"got {amplitude_v:g} V", file="--amplitude")
    a = math.hypot(u1, u2)
    for flag, s in sigmas:
        if s < MIN_NOISE_V:
            raise SpecError(f"must be at least {MIN_NOISE_V:g} V (its square underflows the floats), got {s:g} V",
                            file=flag)
        if s < MIN_NOISE_RATIO * a:
            raise SpecError(f"is below {MIN_NOISE_RATIO:g} of the amplitude ({a:g} V): the angle error would be "
                            f"below double precision's resolution of an angle; got {s:g} V", file=flag)
