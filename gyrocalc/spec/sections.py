"""The spec's sections as frozen dataclasses: keys, defaults, checks, the derived quantities.

Each field carries its check and JSON Schema (:func:`gyrocalc.spec.fields._f`); a
section's ``_check`` holds the rules across its fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from ..units import Level, format_quantity, parse_level
from .fields import (
    MAX_CORRELATION,
    KeyedValueError,
    NOISE_REFERENCES,
    _NUMBER,
    _angle_any,
    _boolean,
    _choice,
    _correlation,
    _enob_loss,
    _f,
    _fraction,
    _gain,
    _int_at_most,
    _level,
    _level_of,
    _noise_floors,
    _noise_ratio,
    _noise_reference,
    _noise_share,
    _nonnegative,
    _positive,
    _positive_number,
    _positive_ratio,
    _quantity,
    _section,
    _share,
)


_ONE_SIGMA = parse_level("1 sigma")
#: rms error of an angle drawn uniformly on (-pi, pi]: pi/sqrt(3) (its standard deviation)
UNIFORM_ANGLE_RMS = math.pi / math.sqrt(3.0)


# Each section is a frozen dataclass; its fields carry their checks. `_check` methods
# hold the rules across fields; they raise KeyedValueError naming the key.


@dataclass(frozen=True, kw_only=True)
class AllanTarget:
    """An Allan deviation of rate at an averaging time."""

    value: float = _f(_positive("rate"), "allowed Allan deviation of rate [rad/s]",
                      schema=_quantity("rate", "a rate"))
    tau: float = _f(_positive("time"), "averaging time [s]", schema=_quantity("time", "a time"))


#: the noise targets: figures of the read-out's white angle noise (at most one)
NOISE_KEYS = ("angle_noise_density", "angle_white_noise", "allan_deviation", "angle_random_walk",
              "rate_noise_density")
#: the ways a target may be given: angle_error, one noise target, or angle_error and one noise target
TARGET_KEYS = ("angle_error",) + NOISE_KEYS


@dataclass(frozen=True, kw_only=True)
class Target:
    """The angle-accuracy target (angle_error), a noise target, or both."""

    angle_error: float | None = _f(_positive("angle"), "allowed angle error per estimate at `level` [rad]: "
                                   "noise and systematic terms", default=None, nullable=True,
                                   schema=_quantity("angle", "allowed angle error"))
    angle_noise_density: float | None = _f(_positive("angle_density"), "allowed white angle noise density "
                                           "(one-sided) [rad/sqrt(Hz)]; needs the estimate rate", default=None,
                                           nullable=True, schema=_quantity("angle_density", "a density"))
    angle_white_noise: float | None = _f(_positive("angle"), "allowed IEEE 952 angle white noise coefficient Q "
                                         "(sigma_Omega(tau) = sqrt(3) Q / tau) [rad]", default=None, nullable=True,
                                         schema=_quantity("angle", "an angle"))
    allan_deviation: AllanTarget | None = field(default=None, metadata={"section": AllanTarget, "nullable": True})
    angle_random_walk: float | None = _f(_positive("arw"), "allowed angle random walk N [rad/sqrt(s)]: the "
                                         "read-out's white angle noise must stay below N / sqrt(tau) for every "
                                         "tau >= tau_min, sigma <= N sqrt(tau_min) / sqrt(3)", default=None,
                                         nullable=True, schema=_quantity("arw", "an angle random walk"))
    rate_noise_density: float | None = _f(_positive("rate_density"), "allowed rate noise density "
                                          "[rad/s/sqrt(Hz)], the same figure as an angle random walk "
                                          "(1 deg/h/sqrt(Hz) = 1/60 deg/sqrt(h))", default=None, nullable=True,
                                          schema=_quantity("rate_density", "a rate noise density"))
    tau_min: float | None = _f(_positive("time"), "shortest averaging time an angle random walk or rate noise "
                               "density target holds from, at least 1/f_e [s] (default 1 s)", default=None,
                               nullable=True, schema=_quantity("time", "a time"))
    level: Level = _f(_level, "'k sigma' or a two-sided coverage probability such as 0.9973",
                      default=_ONE_SIGMA, schema={"default": "1 sigma", "anyOf": [
                          {"type": "string", "pattern": r"^\s*[0-9.eE+-]+\s*(sigma|σ)\s*$"},
                          {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1}]})
    angle: str = _f(_choice("electrical", "rotation"),
                    "electrical: the seed's alpha; rotation: the case rotation psi, alpha = n K psi",
                    default="electrical", schema={"type": "string", "enum": ["electrical", "rotation"]})
    #: the target keys as written (filled in by :func:`gyrocalc.spec.validate.resolve`,
    #: which then puts a pure noise target's per-estimate sigma in ``angle_error``); not a key
    given: tuple = field(default=(), repr=False, metadata={"internal": True})

    def _check(self):
        given = [k for k in TARGET_KEYS if getattr(self, k) is not None]
        noise = [k for k in given if k != "angle_error"]
        if not given:
            raise KeyedValueError("angle_error", "give a target: angle_error, a noise target ("
                                  + ", ".join(NOISE_KEYS) + ") or angle_error and one noise target (none given)")
        if len(noise) > 1:
            raise KeyedValueError(noise[1], "give one noise target beside angle_error: " + ", ".join(NOISE_KEYS)
                                  + f"; got {' and '.join(noise)}")
        if not target_accuracy(self) and self.level.k != 1.0:
            raise KeyedValueError("level", f"{'an' if noise[0][0] in 'aeiou' else 'a'} {noise[0]} target is a "
                                  "1-sigma figure; the level belongs to target.angle_error", self.level.text)
        if self.tau_min is not None and self.allan_deviation is not None:
            raise KeyedValueError("tau_min", "an allan_deviation target keeps its own tau; tau_min is for an "
                                  "angle_random_walk or rate_noise_density target",
                                  format_quantity(self.tau_min, "s"))
        if self.angle_error is not None and self.angle_error >= math.pi:
            raise KeyedValueError("angle_error", f"must be below 180 deg (any angle is within 180 deg; "
                                  f"a bare number is in rad), got {math.degrees(self.angle_error):g} deg")

    @property
    def kind(self) -> str:
        """The noise target given, else ``angle_error``: one of :data:`TARGET_KEYS` (a noise
        target stays one after :func:`resolve` has filled in its per-estimate ``angle_error``)."""
        return target_kind(self)

    @property
    def noise_kind(self) -> str | None:
        """The noise target given (one of :data:`NOISE_KEYS`), or None."""
        k = target_kind(self)
        return None if k == "angle_error" else k

    @property
    def accuracy(self) -> bool:
        """Whether an angle_error (accuracy) target was written, alone or beside a noise target."""
        return target_accuracy(self)

    @property
    def tau_min_s(self) -> float:
        """The shortest averaging time of an ARW line: ``tau_min``, default 1 s. [s]"""
        return target_tau_min(self)

    def per_estimate(self, estimate_rate_hz: float = math.nan) -> float:
        """The target as an angle error per estimate at ``level``, in the target's frame. [rad]"""
        return target_per_estimate(self, estimate_rate_hz)


def target_kind(target) -> str:
    """The noise target a target gives (one of :data:`NOISE_KEYS`), else ``angle_error``."""
    return next((k for k in NOISE_KEYS if getattr(target, k) is not None), "angle_error")


def target_accuracy(target) -> bool:
    """Whether a target (a section or its pydantic model) has an angle_error written."""
    given = getattr(target, "given", ()) or tuple(k for k in TARGET_KEYS if getattr(target, k) is not None)
    return "angle_error" in given


def target_tau_min(target) -> float:
    """A target's ``tau_min``, default 1 s. [s]"""
    from ..gyro import DEFAULT_TAU_MIN

    return DEFAULT_TAU_MIN if target.tau_min is None else target.tau_min


def target_per_estimate(target, estimate_rate_hz: float = math.nan) -> float:
    """A target as an angle error per estimate at its level, in its frame. [rad]

    The angle_error where one is written (beside a noise target too); a pure noise
    target becomes the 1-sigma error of one estimate for white angle noise at the
    estimate rate (:func:`noise_per_estimate`).
    """
    if target_accuracy(target) or target_kind(target) == "angle_error":
        return target.angle_error
    return noise_per_estimate(target, estimate_rate_hz)


def noise_per_estimate(target, estimate_rate_hz: float = math.nan) -> float | None:
    """A noise target as the 1-sigma error of one estimate, in its frame (None without one). [rad]

    :func:`gyrocalc.gyro.target_sigma`: N_theta sqrt(f_e / 2), Q, sigma_Omega(tau) tau / sqrt(3),
    or N sqrt(tau_min) / sqrt(3) for an angle random walk or rate noise density.
    """
    kind = target_kind(target)
    if kind == "angle_error":
        return None
    from ..gyro import target_sigma

    if kind == "allan_deviation":
        return float(target_sigma("allan_deviation", target.allan_deviation.value,
                                  estimate_rate_hz=estimate_rate_hz, tau_s=target.allan_deviation.tau))
    return float(target_sigma(kind, getattr(target, kind), estimate_rate_hz=estimate_rate_hz,
                              tau_min_s=target_tau_min(target)))


@dataclass(frozen=True, kw_only=True)
class Sensor:
    """Resonator data used to convert a rotation-angle target: alpha* = n K psi*."""

    mode_number: int = _f(_int_at_most(100, "the resonator's wave mode n; 2 for a hemisphere"), default=2,
                          schema={"type": "integer", "minimum": 1, "maximum": 100})
    angular_gain: float = _f(_positive_number, "Bryan's angular gain K, 0 < K <= 1", default=0.277,
                             schema={"type": "number", "exclusiveMinimum": 0})
    frequency: float | None = _f(_positive("frequency"), "carrier frequency f0 of the resonator [Hz]",
                                 default=None, nullable=True, schema=_quantity("frequency", "a frequency"))

    def _check(self):
        if self.angular_gain > 1:
            raise KeyedValueError("angular_gain", f"Bryan's factor is at most 1 (0.277 for a hemisphere at n = 2), "
                                  f"got {self.angular_gain:g}")


_AMPLITUDE_DOC = "{} envelope amplitude of the carrier at the input stage [V], PEAK by default (a plain '200 mV')"


@dataclass(frozen=True, kw_only=True)
class Amplitude:
    """Envelope amplitude range at the input stage (pick-off), peak by default (Vrms x sqrt(2), Vpp / 2). [V]"""

    min: float = _f(_positive("amplitude"), _AMPLITUDE_DOC.format("smallest"),
                    schema=_quantity("amplitude", "an amplitude"))
    max: float = _f(_positive("amplitude"), _AMPLITUDE_DOC.format("largest"),
                    schema=_quantity("amplitude", "an amplitude"))

    def _check(self):
        if self.min > self.max:
            raise KeyedValueError("min", f"must be below amplitude.max ({format_quantity(self.max, 'V')}), "
                                  f"got {format_quantity(self.min, 'V')}")


@dataclass(frozen=True, kw_only=True)
class Adc:
    """The ADC: bipolar, spanning -full_scale..+full_scale."""

    full_scale: float | None = _f(_positive("voltage"), "peak input [V]; default front_end.gain * amplitude.max + 2 dB",
                                  default=None, nullable=True, schema=_quantity("voltage", "a voltage"))
    enob_loss: float = _f(_enob_loss, "bits lost to non-idealities, below 32", default=0.0,
                          schema={"type": "number", "minimum": 0, "exclusiveMaximum": 32})
    samples_per_estimate: int | None = _f(_int_at_most(10**9, "samples averaged per envelope estimate"),
                                          "M samples per envelope estimate (default 1, or from the rates)",
                                          default=None, nullable=True,
                                          schema={"type": "integer", "minimum": 1, "maximum": 1000000000})
    sample_rate: float | None = _f(_positive("frequency"), "sample rate f_s [Hz]", default=None, nullable=True,
                                   schema=_quantity("frequency", "a sample rate"))
    snr: float | None = _f(_level_of("level"), "datasheet SNR, dBFS against a full-scale sine, all noise "
                           "(quantisation included)", default=None, nullable=True,
                           schema=_quantity("level", "an SNR such as '98 dB'"))
    noise_density: float | None = _f(_level_of("level_density"), "datasheet noise spectral density, dBFS/Hz "
                                     "against a full-scale sine", default=None, nullable=True,
                                     schema=_quantity("level_density", "a density such as '-150 dBFS/Hz'"))
    transition_noise: float | None = _f(_nonnegative("lsb"), "datasheet transition noise [LSB rms]",
                                        default=None, nullable=True, schema=_quantity("lsb", "'0.5 LSB'"))

    def _check(self):
        given = [k for k in ("snr", "noise_density", "transition_noise") if getattr(self, k) is not None]
        if len(given) > 1:
            raise KeyedValueError(given[1], f"give the ADC's noise once: adc.{given[0]} or adc.{given[1]}, "
                                  "not both")


@dataclass(frozen=True, kw_only=True)
class FrontEnd:
    """The analog front end between pick-off and ADC."""

    gain: float = _f(_gain, "V/V from pick-off to ADC input, 1e-6 to 1e6", default=1.0,
                     schema={"type": "number", "minimum": 1e-6, "maximum": 1e6})
    bandwidth: float | None = _f(_positive("frequency"), "noise bandwidth of one estimate without the "
                                 "read-out timing [Hz]; adds sensitivity as a density",
                                 default=None, nullable=True, schema=_quantity("frequency", "a bandwidth"))
    noise_density: float | None = _f(_positive("density"), "input-referred white noise density of the input "
                                     "stage [V/sqrt(Hz)] (instead of noise_floor; needs the read-out timing)",
                                     default=None, nullable=True, schema=_quantity("density", "a density"))


@dataclass(frozen=True, kw_only=True)
class Readout:
    """Demodulation and estimate timing."""

    bandwidth: float | None = _f(_positive("frequency"), "noise bandwidth B of one estimate, f_e = 2 B [Hz]",
                                 default=None, nullable=True, schema=_quantity("frequency", "a bandwidth"))
    estimate_rate: float | None = _f(_positive("frequency"), "envelope estimates per second f_e [Hz]",
                                     default=None, nullable=True, schema=_quantity("frequency", "a rate"))
    demodulation: str | None = _f(_choice("sine", "crest"), "sine: I demodulation with the carrier reference "
                                  "(default with adc.sample_rate); crest: two samples per period at the crests",
                                  default=None, nullable=True, schema={"type": "string", "enum": ["sine", "crest"]})
    carrier_phase: float = _f(_angle_any, "carrier phase at an estimate's first sample (sine) [rad]",
                              default=0.0, schema=_quantity("angle", "an angle"))


_SHARE_DOC = "fraction of the systematic budget for this term (default: an equal part of what is left)"
_CAL_DOC = "true: the requirement is on the residual after calibration (trimming)"


@dataclass(frozen=True, kw_only=True)
class Term:
    """A systematic term to budget: its share of the systematic budget."""

    share: float | None = _f(_share, _SHARE_DOC, default=None, nullable=True,
                             schema={"type": "number", "minimum": 0, "maximum": 1})
    calibrated: bool = _f(_boolean, _CAL_DOC, default=False, schema={"type": "boolean"})


@dataclass(frozen=True, kw_only=True)
class PhaseTerm:
    """The demodulation phase error: its effect needs the quadrature wave's size."""

    quadrature: float = _f(_positive_ratio, "the quadrature standing wave's amplitude over the main wave's",
                           schema=_quantity("ratio", "a ratio"))
    share: float | None = _f(_share, _SHARE_DOC, default=None, nullable=True,
                             schema={"type": "number", "minimum": 0, "maximum": 1})
    calibrated: bool = _f(_boolean, _CAL_DOC, default=False, schema={"type": "boolean"})


def _term(cls=Term):
    return field(default=None, metadata={"section": cls, "nullable": True})


@dataclass(frozen=True, kw_only=True)
class Systematics:
    """The systematic terms to budget beside the noise, and the share of the target they get."""

    share: float = _f(_fraction, "fraction of the target's variance for the terms listed here", default=0.5,
                      schema={"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1})
    gain_mismatch: Term | None = _term()
    offset: Term | None = _term()
    skew: Term | None = _term()
    phase_error: PhaseTerm | None = _term(PhaseTerm)
    inl: Term | None = _term()
    aperture_jitter: Term | None = _term()

    def _check(self):
        names = ("gain_mismatch", "offset", "skew", "phase_error", "inl", "aperture_jitter")
        given = [n for n in names if getattr(self, n) is not None]
        if not given:
            raise KeyedValueError("share", "lists no term to budget: give one or more of " + ", ".join(names))
        total = sum(getattr(self, n).share or 0.0 for n in given)
        if total > 1.0 + 1e-12:
            raise KeyedValueError(given[-1] + ".share", f"the terms' shares add up to {total:g}, more than the "
                                  "whole systematic budget (1)")


_ALLOCATION_DOC = ("fraction of the noise's variance (its share of the target) for {what}; the quantisation "
                   "takes the rest")


@dataclass(frozen=True, kw_only=True)
class Allocation:
    """How the noise's share of the target is split into limits that hold together.

    Without this section every noise item keeps its proportion as given and all are
    raised by one factor until the target is just met (equal margin).
    """

    front_end: float | None = _f(_noise_share, _ALLOCATION_DOC.format(what="the front end's analog noise"),
                                 default=None, nullable=True,
                                 schema={"type": "number", "minimum": 0, "exclusiveMaximum": 1})
    adc_noise: float = _f(_noise_share, _ALLOCATION_DOC.format(what="the converter's own noise") + " (default 0)",
                          default=0.0,
                                 schema={"type": "number", "minimum": 0, "exclusiveMaximum": 1})

    def _check(self):
        if not self.front_end:
            raise KeyedValueError("front_end", "give the front end's analog noise a share above 0 (no front end is "
                                  "noiseless); leave allocation out for equal margin", self.front_end)
        total = self.front_end + (self.adc_noise or 0.0)
        if total >= 1.0:
            raise KeyedValueError("adc_noise" if self.adc_noise else "front_end",
                                  f"the shares add up to {total:g}: the quantisation needs the rest of the noise's "
                                  "variance (below 1 in all)")


@dataclass(frozen=True, kw_only=True)
class Spec:
    """A gyrocalc spec: target, amplitudes, noise and read-out chain (SI units inside)."""

    # Built by validate_spec / load_spec; the fields mirror the YAML keys.

    target: Target = _section(Target, required=True)
    sensor: Sensor = _section(Sensor)
    amplitude: Amplitude = _section(Amplitude, required=True)
    noise_floor: tuple[float, ...] | None = _f(_noise_floors, default=None, nullable=True, schema={
        "description": "noise floor(s) of the envelope estimate in dB against noise_reference: one level "
                       "('-100 dB'), a list, or a range {from, to, step}; or give front_end.noise_density",
        "anyOf": [
            _NUMBER,
            {"type": "array", "items": _NUMBER, "minItems": 1},
            {"type": "object", "required": ["from", "to"], "additionalProperties": False,
             "properties": {"from": _NUMBER, "to": _NUMBER, "step": _NUMBER,
                            "num": {"type": "integer", "minimum": 1}}},
        ]})
    noise_reference: str = _f(_noise_reference, default="full_scale",
                              schema={"type": "string", "enum": list(NOISE_REFERENCES)})
    correlation: float = _f(_correlation, schema={"type": "number", "minimum": -MAX_CORRELATION,
                                                  "maximum": MAX_CORRELATION})
    channel_noise_ratio: float = _f(_noise_ratio, "s2/s1", default=1.0,
                                    schema={"type": "number", "exclusiveMinimum": 0})
    adc: Adc = _section(Adc)
    front_end: FrontEnd = _section(FrontEnd)
    readout: Readout = _section(Readout)
    systematics: Systematics | None = field(default=None, metadata={"section": Systematics, "nullable": True})
    allocation: Allocation | None = field(default=None, metadata={"section": Allocation, "nullable": True})

    def _check(self):
        if self.systematics is not None and self.sensor.frequency is None:
            for name in ("skew", "aperture_jitter"):
                if getattr(self.systematics, name) is not None:
                    raise KeyedValueError(f"systematics.{name}", "needs the carrier frequency: set sensor.frequency")
        if (self.noise_floor is None) == (self.front_end.noise_density is None):
            raise KeyedValueError("noise_floor", "give the front end's noise once: noise_floor (dB) or "
                                  "front_end.noise_density" + (", not both" if self.noise_floor is not None
                                                               else " is required"))
        timing = spec_timing(self)
        if self.front_end.noise_density is not None and not timing.timed:
            raise KeyedValueError("front_end.noise_density", "a noise density needs the read-out timing: "
                                  "adc.sample_rate, sensor.frequency and readout.bandwidth (or estimate_rate)")
        if self.adc.noise_density is not None and not timing.timed:
            raise KeyedValueError("adc.noise_density", "an ADC noise density needs adc.sample_rate")
        if timing.timed and self.front_end.bandwidth is not None:
            raise KeyedValueError("front_end.bandwidth", "with adc.sample_rate the estimate's bandwidth is "
                                  "readout.bandwidth; drop front_end.bandwidth")
        if timing.scheme == "sine":
            from ..limits import MAX_SINE_SAMPLES

            if timing.samples_per_estimate > MAX_SINE_SAMPLES:
                raise KeyedValueError("readout.bandwidth" if self.readout.estimate_rate is None
                                      else "readout.estimate_rate",
                                      f"gives {timing.samples_per_estimate:,} samples per estimate; sine "
                                      f"demodulation is modelled up to {MAX_SINE_SAMPLES:,} (limit "
                                      "MAX_SINE_SAMPLES)")
        kind = target_kind(self.target)
        tkey = "target." + kind
        if kind in ("angle_random_walk", "rate_noise_density") and self.target.tau_min is not None:
            tkey = "target.tau_min"
        try:
            noise = noise_per_estimate(self.target, timing.estimate_rate_hz)
        except ValueError as exc:
            raise KeyedValueError(tkey, str(exc)) from None
        accuracy = target_accuracy(self.target)
        if accuracy and noise is not None:
            noise_el = electrical_target(noise, self.target.angle, self.sensor.mode_number, self.sensor.angular_gain)
            if noise_el >= UNIFORM_ANGLE_RMS:
                raise KeyedValueError(tkey, f"makes the per-estimate noise target {math.degrees(noise_el):.4g} deg "
                                      f"electrical, at least the error of a uniformly random angle "
                                      f"({math.degrees(UNIFORM_ANGLE_RMS):.4g} deg rms): any reading meets it")
        if accuracy:
            tkey = "target.angle_error"
        per_estimate = self.target.angle_error if accuracy else noise
        electrical = electrical_target(per_estimate, self.target.angle, self.sensor.mode_number,
                                       self.sensor.angular_gain)
        if electrical >= math.pi:
            raise KeyedValueError(tkey, "the electrical target per estimate must be below 180 deg, got "
                                  f"{math.degrees(electrical):g} deg")
        sigma = electrical / self.target.level.k
        if sigma >= UNIFORM_ANGLE_RMS:
            raise KeyedValueError("target.level", f"makes the 1-sigma target {math.degrees(sigma):.4g} deg, at least "
                                  f"the error of a uniformly random angle ({math.degrees(UNIFORM_ANGLE_RMS):.4g} deg "
                                  "rms = 180 deg/sqrt(3)): any reading meets it; raise the level or lower "
                                  "target.angle_error", self.target.level.text)
        if self.noise_reference == "full_scale":
            for i, nf in enumerate(self.noise_floor or ()):
                if nf > 0:
                    key = "" if len(self.noise_floor) == 1 else f"[{i}]"
                    raise KeyedValueError(f"noise_floor{key}", f"a noise floor in dBFS must be 0 dB or below, "
                                          f"got {nf:g} dB", f"{nf:g} dB")

    # ---- derived values, SI, referred to the ADC input unless named otherwise -------------
    @property
    def timing(self):
        """The resolved sampling and demodulation (:class:`gyrocalc.stages.demodulator.Timing`)."""
        return spec_timing(self)

    @property
    def full_scale_v(self) -> float:
        """ADC full scale (peak). [V]"""
        return full_scale(self.adc.full_scale, self.front_end.gain, self.amplitude.max)

    @property
    def target_electrical_rad(self) -> float:
        """Allowed electrical-angle error at the target level, alpha* = n K psi*. [rad]"""
        return _electrical(self.target, self.sensor)

    @property
    def target_sigma_rad(self) -> float:
        """Allowed 1-sigma electrical-angle error, alpha* / k. [rad]"""
        return self.target_electrical_rad / self.target.level.k

    @property
    def noise_target_electrical_rad(self) -> float | None:
        """The noise target as the 1-sigma electrical error of one estimate (None without one). [rad]"""
        noise = noise_per_estimate(self.target, spec_timing(self).estimate_rate_hz)
        return None if noise is None else electrical_target(noise, self.target.angle, self.sensor.mode_number,
                                                            self.sensor.angular_gain)

    @property
    def reference_v(self) -> float:
        """The voltage that 0 dB of noise floor means, at the ADC input. [V]"""
        return reference(self.noise_reference, self.full_scale_v, self.front_end.gain,
                         self.amplitude.min, self.amplitude.max)


# The derived quantities as functions, so that a sweep can evaluate them on arrays of
# swept values (gyrocalc.point.resolve) with the same rules as the properties.


def spec_timing(spec):
    """:func:`gyrocalc.stages.demodulator.resolve_timing` of a spec's keys (KeyedValueError on a conflict)."""
    from ..stages.demodulator import ChainError, resolve_timing

    try:
        return resolve_timing(demodulation=spec.readout.demodulation,
                              samples_per_estimate=spec.adc.samples_per_estimate,
                              carrier_hz=spec.sensor.frequency, sample_rate_hz=spec.adc.sample_rate,
                              bandwidth_hz=spec.readout.bandwidth, estimate_rate_hz=spec.readout.estimate_rate,
                              carrier_phase_rad=spec.readout.carrier_phase)
    except ChainError as exc:
        raise KeyedValueError(exc.key, str(exc)) from None


def electrical_target(angle_error, angle: str, mode_number=2, angular_gain=0.277):
    """alpha* = n K psi* for a rotation target, else the target itself. [rad]"""
    return mode_number * angular_gain * angle_error if angle == "rotation" else angle_error


def _electrical(target, sensor) -> float:
    return electrical_target(target.angle_error, target.angle, sensor.mode_number, sensor.angular_gain)


#: headroom of the default full scale above the largest signal at the ADC: 2 dB (26 %),
#: room for 4.5 standard deviations of per-sample noise up to 5.7 % of G A_max (the
#: clipping check's condition), far beyond any useful read-out
DEFAULT_HEADROOM_DB = 2.0


def full_scale(full_scale_v, gain, amplitude_max_v):
    """The ADC full scale: as given, or by default gain * amplitude.max raised by
    :data:`DEFAULT_HEADROOM_DB` (2 dB). [V]"""
    if full_scale_v is None:
        return gain * amplitude_max_v * 10.0 ** (DEFAULT_HEADROOM_DB / 20.0)
    return full_scale_v


def reference(noise_reference: str, full_scale_v, gain, amplitude_min_v, amplitude_max_v):
    """What 0 dB of noise floor means at the ADC input, for each noise_reference. [V]"""
    if noise_reference == "full_scale":
        return full_scale_v
    if noise_reference == "full_scale_sine":
        return full_scale_v / math.sqrt(2.0)
    if noise_reference == "max_amplitude":
        return gain * amplitude_max_v
    if noise_reference == "min_amplitude":
        return gain * amplitude_min_v
    return 1.0


SECTIONS = (Term, PhaseTerm, Systematics, Allocation, AllanTarget, Target, Sensor, Amplitude, Adc, FrontEnd, Readout, Spec)


def key_check(key: str):
    """The check of the dotted spec key ``key`` (e.g. ``front_end.gain``), or None.

    The function that validates the key's value in a spec file (a value as written, or
    its SI float), so that a sweep, a flag or a design block checks a value exactly as
    the spec does. The checks across keys (``_check``) are not part of it.
    """
    cls = Spec
    parts = key.split(".")
    for i, name in enumerate(parts):
        f = next((f for f in fields(cls) if f.name == name), None)
        if f is None:
            return None
        if f.metadata.get("internal"):
            return None
        if "section" in f.metadata:
            cls = f.metadata["section"]
            continue
        return f.metadata["check"] if i == len(parts) - 1 else None
    return None
