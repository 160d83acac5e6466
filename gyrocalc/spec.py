"""The YAML spec: strict models, defaults, line-accurate errors and the JSON Schema.

A spec is read with :func:`load_spec` (a file, the packaged default, or a mapping),
optionally patched by ``--set key=value`` overrides, and validated into the frozen
dataclass :class:`Spec`. The section dataclasses here declare the keys, defaults and
checks; :mod:`gyrocalc._models` builds strict pydantic v2 models from them (unknown keys
forbidden) that decide anything the pydantic-free fast path declines and give the JSON
Schema. Every failure becomes a :class:`SpecError` naming file, line, dotted key, the
value as written and what was expected::

    error: design.yaml:7: amplitude.min: must be below amplitude.max (2 V), got 5 V

Quantities are parsed by :mod:`gyrocalc.units`; the dataclasses hold SI floats.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from .errors import SpecError, UnitError
from .units import Level, _in_float_range, check_level_db, expected_text, format_quantity, parse_level, parse_quantity

__all__ = [
    "Spec",
    "Target",
    "Sensor",
    "Amplitude",
    "Adc",
    "FrontEnd",
    "Readout",
    "SourceMap",
    "load_spec",
    "load_document",
    "validate_spec",
    "spec_json_schema",
    "parse_range",
    "DEFAULT_SPEC",
    "NOISE_REFERENCES",
]

NOISE_REFERENCES = ("full_scale", "full_scale_sine", "max_amplitude", "min_amplitude", "1 V")


class KeyedValueError(ValueError):
    """A validation failure that belongs to a sub-key of the model that raised it."""

    def __init__(self, key: str, message: str, value: object = None):
        super().__init__(message)
        self.key = key
        self.value = value


# ---------------------------------------------------------------------------------------
# Field checks: values as written in, SI values out. The same functions serve the fast
# path below and, through gyrocalc._models, the pydantic models.


def _positive(kind: str):
    def check(v: object) -> float:
        x = parse_quantity(v, kind)
        if not x > 0:
            raise UnitError(f"must be positive, got {v!r}" if isinstance(v, str) else f"must be positive, got {v}")
        return x

    return check


def _plain_number(v: object) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UnitError(f"expected a number, got {v!r}")
    try:
        x = float(v)
    except OverflowError:
        raise UnitError(f"is beyond the float range (about 1.8e308), got {str(v)[:12]}...") from None
    if not math.isfinite(x):
        raise UnitError(f"must be finite, got {v}")
    return _in_float_range(x, x, v)


def _correlation(v: object) -> float:
    x = _plain_number(v)
    if not -1.0 < x < 1.0:
        raise UnitError(f"must satisfy -1 < r < 1, got {v}")
    return x


def _positive_number(v: object) -> float:
    x = _plain_number(v)
    if not x > 0:
        raise UnitError(f"must be positive, got {v}")
    return x


def _noise_ratio(v: object) -> float:
    x = _positive_number(v)
    if not 1e-6 <= x <= 1e6:
        raise UnitError(f"must be between 1e-6 and 1e6 (s2/s1: beyond that one channel is noiseless), got {v}")
    return x


def _nonnegative_number(v: object) -> float:
    x = _plain_number(v)
    if x < 0:
        raise UnitError(f"must be zero or positive, got {v}")
    return x


#: front-end gains beyond +-120 dB: no amplifier chain, and the products with amplitudes
#: and noise would leave the float range (a 1e300 gain made the sensitivity 0)
GAIN_RANGE = (1e-6, 1e6)
#: bits no ADC has (solve warns above 32 bits): an ADC cannot lose more than it has
MAX_ADC_BITS = 32


def _gain(v: object) -> float:
    x = _positive_number(v)
    lo, hi = GAIN_RANGE
    if not lo <= x <= hi:
        raise UnitError(f"must be between {lo:g} and {hi:g} V/V (+-120 dB; beyond that no front end), got {v}")
    return x


def _enob_loss(v: object) -> float:
    x = _nonnegative_number(v)
    if not x < MAX_ADC_BITS:
        raise UnitError(f"must be below {MAX_ADC_BITS} (an ADC cannot lose more bits than it has, and none has "
                        f"more than {MAX_ADC_BITS}), got {v}")
    return x


def _nonnegative(kind: str):
    def check(v: object) -> float:
        x = parse_quantity(v, kind)
        if x < 0:
            raise UnitError(f"must be zero or positive, got {v!r}" if isinstance(v, str) else
                            f"must be zero or positive, got {v}")
        return x

    return check


def _level_of(kind: str):
    def check(v: object) -> float:
        return check_level_db(parse_quantity(v, kind), v)

    return check


def _angle_any(v: object) -> float:
    x = parse_quantity(v, "angle")
    if not -4 * math.pi <= x <= 4 * math.pi:
        raise UnitError(f"must be within +-720 deg, got {v!r}")
    return x


def _positive_int(v: object) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise UnitError(f"expected a whole number >= 1, got {v!r}")
    return v


def _int_at_most(limit: int, why: str):
    def check(v: object) -> int:
        n = _positive_int(v)
        if n > limit:
            raise UnitError(f"must be at most {limit:g} ({why}), got {v!r}")
        return n

    return check


def parse_range(v: object, kind: str, *, allow_log: bool = False, max_values: int | None = None,
                why: str = "limit MAX_RANGE_VALUES") -> tuple[float, ...]:
    """Expand one value, a list, or a range mapping into a tuple of SI values.

    A range is ``{from: X, to: Y, step: S}`` (S's sign is taken from the direction, the
    end is included when it falls on the grid) or ``{from: X, to: Y, num: N}``
    (N points, ends included), with ``scale: log`` for geometric spacing when
    ``allow_log``. More than ``max_values`` values (default
    :data:`~gyrocalc.limits.MAX_RANGE_VALUES`) are refused before any is made, the
    error naming ``why``. Raises :class:`KeyedValueError` or :class:`UnitError`.
    """
    if max_values is None:
        from .limits import MAX_RANGE_VALUES as max_values
    if isinstance(v, dict):
        allowed = {"from", "to", "step", "num"} | ({"scale"} if allow_log else set())
        for k in v:
            if k not in allowed:
                raise KeyedValueError(str(k), f"unknown key in a range{_did_you_mean(str(k), allowed)}; "
                                      f"expected {', '.join(sorted(allowed))}", v[k])
        for k in ("from", "to"):
            if k not in v:
                raise KeyedValueError(k, "a range needs 'from' and 'to'")
        lo = _keyed(k := "from", v[k], kind)
        hi = _keyed(k := "to", v[k], kind)
        scale = v.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise KeyedValueError("scale", f"expected 'linear' or 'log', got {scale!r}", scale)
        if ("step" in v) == ("num" in v):
            raise KeyedValueError("", f"a range needs exactly one of 'step' or 'num', got {v!r}")
        if "num" in v:
            num = v["num"]
            if isinstance(num, bool) or not isinstance(num, int) or num < 1:
                raise KeyedValueError("num", f"expected a whole number >= 1, got {num!r}", num)
            if num > max_values:
                raise KeyedValueError("num", f"must be at most {max_values:,} ({why}), got {num:,}", num)
            if scale == "log":
                if not (lo > 0 and hi > 0):
                    raise KeyedValueError("from", f"a log range needs positive ends, got {v['from']!r}..{v['to']!r}")
                return tuple(lo * (hi / lo) ** (i / (num - 1)) if num > 1 else lo for i in range(num))
            return tuple(lo + (hi - lo) * i / (num - 1) if num > 1 else lo for i in range(num))
        if scale == "log":
            raise KeyedValueError("scale", "a log range takes 'num', not 'step'")
        step = abs(_keyed("step", v["step"], kind))
        if step == 0:
            raise KeyedValueError("step", f"must be non-zero, got {v['step']!r}", v["step"])
        if step < sys.float_info.min:
            raise KeyedValueError("step", f"is subnormal (below 2.2e-308): the range cannot be stepped, "
                                  f"got {v['step']!r}", v["step"])
        span = abs(hi - lo) / step
        if not span < max_values:  # also inf (overflow of the division)
            raise KeyedValueError("step", f"gives {span + 1:.3g} values, more than {max_values:,} ({why})",
                                  v["step"])
        n = math.floor(span * (1 + 1e-12) + 1e-9)
        sign = 1.0 if hi >= lo else -1.0
        return tuple(lo + sign * step * i for i in range(n + 1))
    if isinstance(v, list):
        if not v:
            raise UnitError("expected at least one value, got an empty list")
        if len(v) > max_values:
            raise UnitError(f"{len(v):,} values, more than {max_values:,} ({why})")
        out = []
        for i, item in enumerate(v):
            try:
                out.append(parse_quantity(item, kind))
            except UnitError as exc:
                raise KeyedValueError(f"[{i}]", str(exc), item) from None
        return tuple(out)
    return (parse_quantity(v, kind),)


def range_count(v: object, kind: str) -> int | None:
    """How many values :func:`parse_range` would give for ``v``, without making them.

    None when that cannot be told cheaply (a malformed range: :func:`parse_range` says
    what is wrong). Lets a caller refuse a product of ranges before building any.
    """
    if isinstance(v, list):
        return len(v)
    if not isinstance(v, dict):
        return 1
    num = v.get("num")
    if isinstance(num, int) and not isinstance(num, bool) and "step" not in v:
        return num
    try:
        lo, hi = parse_quantity(v["from"], kind), parse_quantity(v["to"], kind)
        step = abs(parse_quantity(v["step"], kind))
    except (KeyError, TypeError, ValueError):
        return None
    if not step >= sys.float_info.min:
        return None
    span = abs(hi - lo) / step
    return math.floor(span * (1 + 1e-12) + 1e-9) + 1 if math.isfinite(span) and span < 2**62 else 2**62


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
        if "section" in f.metadata:
            cls = f.metadata["section"]
            continue
        return f.metadata["check"] if i == len(parts) - 1 else None
    return None


def plain_data(v: object) -> object:
    """``v`` with numpy scalars and arrays made Python numbers and lists (a spec given as a
    mapping from Python); anything else as it is."""
    if isinstance(v, dict):
        return {k: plain_data(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [plain_data(x) for x in v]
    mod = type(v).__module__
    if mod == "numpy" or mod.startswith("numpy."):
        import numpy as np

        if isinstance(v, np.ndarray):
            return plain_data(v.item() if v.ndim == 0 else v.tolist())
        if isinstance(v, np.generic):
            return v.item()
    return v


def _keyed(key: str, value: object, kind: str) -> float:
    try:
        return parse_quantity(value, kind)
    except UnitError as exc:
        raise KeyedValueError(key, str(exc), value) from None


def _noise_floors(v: object) -> tuple[float, ...]:
    from .limits import MAX_NOISE_FLOORS

    values = parse_range(v, "level", max_values=MAX_NOISE_FLOORS,
                         why="limit MAX_NOISE_FLOORS: one solve case each; sweep more with `gyrocalc sweep`")
    for i, x in enumerate(values):
        try:
            check_level_db(x, f"{x:g} dB")
        except UnitError as exc:
            if len(values) == 1:
                raise
            raise KeyedValueError(f"[{i}]" if isinstance(v, list) else "", str(exc), x) from None
    return values


def _level(v: object) -> Level:
    if isinstance(v, Level):
        return v
    return parse_level(v)


def _noise_reference(v: object) -> str:
    if v in NOISE_REFERENCES:
        return v
    if isinstance(v, str) and v.replace(" ", "").lower() in ("1v", "dbv"):
        return "1 V"
    raise UnitError(f"expected one of {', '.join(repr(x) for x in NOISE_REFERENCES)}, got {v!r}")


def _choice(*options: str):
    def check(v: object) -> str:
        if v in options:
            return v
        expected = " or ".join(repr(o) for o in options) if len(options) == 2 else \
            "one of " + ", ".join(repr(o) for o in options)
        raise UnitError(f"expected {expected}, got {v!r}")

    return check


_NUMBER = {"anyOf": [{"type": "number"}, {"type": "string"}]}


def _quantity(kind: str, description: str) -> dict:
    return {"anyOf": [{"type": "number"}, {"type": "string"}],
            "description": f"{description}; {expected_text(kind)}, a bare number is SI"}


def _f(check, description: str = "", *, schema: dict, default=MISSING, nullable: bool = False):
    """A spec field: its check, JSON Schema and default (MISSING: required)."""
    schema = dict(schema)
    if description:
        schema["description"] = description + (f" — {schema['description']}" if "description" in schema else "")
    meta = {"check": check, "schema": schema, "nullable": nullable}
    return field(default=default, metadata=meta)


def _section(cls, required: bool = False):
    """A nested section of the spec (a mapping in YAML)."""
    meta = {"section": cls}
    return field(metadata=meta) if required else field(default_factory=cls, metadata=meta)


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


#: the ways a target may be given (exactly one)
TARGET_KEYS = ("angle_error", "angle_noise_density", "angle_white_noise", "allan_deviation")


@dataclass(frozen=True, kw_only=True)
class Target:
    """The angle-accuracy target."""

    angle_error: float | None = _f(_positive("angle"), "allowed angle error per estimate at `level` [rad]",
                                   default=None, nullable=True, schema=_quantity("angle", "allowed angle error"))
    angle_noise_density: float | None = _f(_positive("angle_density"), "allowed white angle noise density "
                                           "(one-sided) [rad/sqrt(Hz)]; needs the estimate rate", default=None,
                                           nullable=True, schema=_quantity("angle_density", "a density"))
    angle_white_noise: float | None = _f(_positive("angle"), "allowed IEEE 952 angle white noise coefficient Q "
                                         "(sigma_Omega(tau) = sqrt(3) Q / tau) [rad]", default=None, nullable=True,
                                         schema=_quantity("angle", "an angle"))
    allan_deviation: AllanTarget | None = field(default=None, metadata={"section": AllanTarget, "nullable": True})
    level: Level = _f(_level, "'k sigma' or a two-sided coverage probability such as 0.9973",
                      default=_ONE_SIGMA, schema={"default": "1 sigma", "anyOf": [
                          {"type": "string", "pattern": r"^\s*[0-9.eE+-]+\s*(sigma|σ)\s*$"},
                          {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1}]})
    angle: str = _f(_choice("electrical", "rotation"),
                    "electrical: the seed's alpha; rotation: the case rotation psi, alpha = n K psi",
                    default="electrical", schema={"type": "string", "enum": ["electrical", "rotation"]})

    def _check(self):
        given = [k for k in TARGET_KEYS if getattr(self, k) is not None]
        if len(given) != 1:
            raise KeyedValueError(given[1] if given else "angle_error",
                                  "give one target: " + ", ".join(TARGET_KEYS) +
                                  (f"; got {' and '.join(given)}" if given else " (none given)"))
        if given[0] != "angle_error" and self.level.k != 1.0:
            raise KeyedValueError("level", f"a {given[0]} target is a 1-sigma figure; the level belongs to "
                                  "target.angle_error", self.level.text)
        if self.angle_error is not None and self.angle_error >= math.pi:
            raise KeyedValueError("angle_error", f"must be below 180 deg (any angle is within 180 deg; "
                                  f"a bare number is in rad), got {math.degrees(self.angle_error):g} deg")

    @property
    def kind(self) -> str:
        """Which target is given: one of :data:`TARGET_KEYS` (a noise target stays one after
        :func:`resolve` has filled in its per-estimate ``angle_error``)."""
        return target_kind(self)

    def per_estimate(self, estimate_rate_hz: float = math.nan) -> float:
        """The target as an angle error per estimate at ``level``, in the target's frame. [rad]"""
        return target_per_estimate(self, estimate_rate_hz)


def target_kind(target) -> str:
    """Which of :data:`TARGET_KEYS` a target gives."""
    return next((k for k in TARGET_KEYS[1:] if getattr(target, k) is not None), "angle_error")


def target_per_estimate(target, estimate_rate_hz: float = math.nan) -> float:
    """A target as an angle error per estimate at its level, in its frame. [rad]

    A noise target becomes the 1-sigma error of one estimate for white angle noise at
    the estimate rate (:func:`gyrocalc.gyro.target_sigma`).
    """
    kind = target_kind(target)
    if kind == "angle_error":
        return target.angle_error
    from .gyro import target_sigma

    if kind == "allan_deviation":
        return float(target_sigma("allan_deviation", target.allan_deviation.value,
                                  estimate_rate_hz=estimate_rate_hz, tau_s=target.allan_deviation.tau))
    return float(target_sigma(kind, getattr(target, kind), estimate_rate_hz=estimate_rate_hz))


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


def _fraction(v: object) -> float:
    x = _plain_number(v)
    if not 0.0 < x < 1.0:
        raise UnitError(f"must be a fraction between 0 and 1 (exclusive), got {v}")
    return x


def _share(v: object) -> float:
    x = _plain_number(v)
    if not 0.0 <= x <= 1.0:
        raise UnitError(f"must be a fraction of the systematic budget, 0 to 1, got {v}")
    return x


def _boolean(v: object) -> bool:
    if isinstance(v, bool):
        return v
    raise UnitError(f"expected true or false, got {v!r}")


def _positive_ratio(v: object) -> float:
    x = parse_quantity(v, "ratio")
    if not 0.0 < x < 1.0:
        raise UnitError(f"must be a ratio between 0 and 1 such as '1 %', got {v!r}")
    return x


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
    correlation: float = _f(_correlation, schema={"type": "number", "exclusiveMinimum": -1, "exclusiveMaximum": 1})
    channel_noise_ratio: float = _f(_noise_ratio, "s2/s1", default=1.0,
                                    schema={"type": "number", "exclusiveMinimum": 0})
    adc: Adc = _section(Adc)
    front_end: FrontEnd = _section(FrontEnd)
    readout: Readout = _section(Readout)
    systematics: Systematics | None = field(default=None, metadata={"section": Systematics, "nullable": True})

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
            from .limits import MAX_SINE_SAMPLES

            if timing.samples_per_estimate > MAX_SINE_SAMPLES:
                raise KeyedValueError("readout.bandwidth" if self.readout.estimate_rate is None
                                      else "readout.estimate_rate",
                                      f"gives {timing.samples_per_estimate:,} samples per estimate; sine "
                                      f"demodulation is modelled up to {MAX_SINE_SAMPLES:,} (limit "
                                      "MAX_SINE_SAMPLES)")
        tkey = "target." + target_kind(self.target)
        try:
            per_estimate = target_per_estimate(self.target, timing.estimate_rate_hz)
        except ValueError as exc:
            raise KeyedValueError(tkey, str(exc)) from None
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
        """The resolved sampling and demodulation (:class:`gyrocalc.chain.Timing`)."""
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
    def reference_v(self) -> float:
        """The voltage that 0 dB of noise floor means, at the ADC input. [V]"""
        return reference(self.noise_reference, self.full_scale_v, self.front_end.gain,
                         self.amplitude.min, self.amplitude.max)


# The derived quantities as functions, so that a sweep can evaluate them on arrays of
# swept values (gyrocalc.budget.spec_arrays) with the same rules as the properties.


def spec_timing(spec):
    """:func:`gyrocalc.chain.resolve_timing` of a spec's keys (KeyedValueError on a conflict)."""
    from .chain import ChainError, resolve_timing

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


SECTIONS = (Term, PhaseTerm, Systematics, AllanTarget, Target, Sensor, Amplitude, Adc, FrontEnd, Readout, Spec)


class _NotFast(Exception):
    """The fast path declines: the pydantic models decide (and word the error)."""


def _build_fast(cls, data):
    """Validate a mapping against a section without pydantic; _NotFast on any doubt."""
    if not isinstance(data, dict):
        raise _NotFast
    known = {f.name: f for f in fields(cls)}
    if any(k not in known for k in data):
        raise _NotFast
    kwargs = {}
    for name, f in known.items():
        if name not in data:
            if f.default is MISSING and f.default_factory is MISSING:
                raise _NotFast
            continue
        v = data[name]
        md = f.metadata
        if "section" in md:
            kwargs[name] = _build_fast(md["section"], v)
        elif v is None and md["nullable"]:
            kwargs[name] = None
        else:
            try:
                kwargs[name] = md["check"](v)
            except ValueError:
                raise _NotFast from None
    obj = cls(**kwargs)
    check = getattr(obj, "_check", None)
    if check is not None:
        try:
            check()
        except ValueError:
            raise _NotFast from None
    return obj


# ---------------------------------------------------------------------------------------
# YAML with line numbers


@dataclass(frozen=True)
class SourceMap:
    """Where each key of a loaded document came from: path tuple -> (file, line)."""

    file: str
    lines: dict

    def locate(self, path: tuple) -> tuple[str, int | None]:
        path = tuple(path)
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return self.lines.get((), (self.file, None))


_MERGE_TAG = "tag:yaml.org,2002:merge"


def _expanded_size(node, memo: dict, active: set, depth: int = 1) -> int:
    """Nodes of ``node`` with every alias expanded (memoised: linear in the distinct nodes).

    Raises ``_YamlLimit`` on a recursive alias (a node that contains itself) and when
    the expanded document nests deeper than MAX_YAML_DEPTH (aliases inside aliases each
    add their depth; the composer only sees the written depth).
    """
    from .limits import MAX_YAML_DEPTH

    key = id(node)
    if key in memo:
        size, height = memo[key]
    else:
        if key in active:
            raise _YamlLimit("an alias refers to a node that contains it (a recursive structure)",
                             node.start_mark)
        if depth > MAX_YAML_DEPTH:
            raise _YamlLimit(f"nested deeper than {MAX_YAML_DEPTH} levels with its aliases expanded (limit "
                             "MAX_YAML_DEPTH)", node.start_mark)
        active.add(key)
        size, height = 1, 1
        children = ([c for pair in node.value for c in pair] if isinstance(node, yaml.MappingNode)
                    else node.value if isinstance(node, yaml.SequenceNode) else ())
        for child in children:
            n = _expanded_size(child, memo, active, depth + 1)
            size += n
            height = max(height, 1 + memo[id(child)][1])
        active.discard(key)
        memo[key] = (size, height)
    if depth - 1 + height > MAX_YAML_DEPTH:
        raise _YamlLimit(f"nested deeper than {MAX_YAML_DEPTH} levels with its aliases expanded (limit "
                         "MAX_YAML_DEPTH)", node.start_mark)
    return size


def _construct(node, path, lines, file, loader):
    if isinstance(node, yaml.MappingNode):
        out = {}
        merged = []
        for knode, vnode in node.value:
            if knode.tag == _MERGE_TAG:  # `<<: *defaults` (YAML merge key)
                merged.append(vnode)
        # merged mappings first (earlier ones win), then the mapping's own keys override them
        for vnode in merged:
            sources = vnode.value if isinstance(vnode, yaml.SequenceNode) else [vnode]
            for src in sources:
                if not isinstance(src, yaml.MappingNode):
                    raise SpecError("a merge key (<<) takes a mapping or a list of mappings, got "
                                    f"{loader.construct_object(src, deep=True)!r}", file=file,
                                    line=src.start_mark.line + 1, key=".".join(map(str, path)) or None)
                sub_lines: dict = {}
                part = _construct(src, path, sub_lines, file, loader)
                for k, v in part.items():
                    if k not in out:
                        out[k] = v
                        lines.update({p: w for p, w in sub_lines.items() if p[:len(path) + 1] == path + (k,)})
        own = set()
        for knode, vnode in node.value:
            if knode.tag == _MERGE_TAG:
                continue
            if not isinstance(knode, yaml.ScalarNode):
                raise SpecError("a key must be a name, got a " + ("list" if isinstance(knode, yaml.SequenceNode)
                                                                  else "mapping"), file=file,
                                line=knode.start_mark.line + 1, key=".".join(map(str, path)) or None)
            key = loader.construct_object(knode, deep=True)
            if key is None:
                raise SpecError(f"a key must be a name, got {key!r}", file=file,
                                line=knode.start_mark.line + 1, key=".".join(map(str, path)) or None)
            key = str(key)
            if key in own:
                raise SpecError("duplicate key", file=file, line=knode.start_mark.line + 1,
                                key=".".join(map(str, path + (key,))))
            own.add(key)
            if key in out:  # overrides a merged key: forget the merged key's lines
                for p in [p for p in lines if p[:len(path) + 1] == path + (key,)]:
                    del lines[p]
            lines[path + (key,)] = (file, knode.start_mark.line + 1)
            out[key] = _construct(vnode, path + (key,), lines, file, loader)
        return out
    if isinstance(node, yaml.SequenceNode):
        out = []
        for i, item in enumerate(node.value):
            lines[path + (i,)] = (file, item.start_mark.line + 1)
            out.append(_construct(item, path + (i,), lines, file, loader))
        return out
    try:
        return loader.construct_object(node, deep=True)
    except _YamlLimit as exc:
        if exc.key is None and path:
            exc.key = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in path).replace(".[", "[")
        raise


class _YamlLimit(Exception):
    """A document beyond the parse limits (depth, aliases, expanded size), or a number
    YAML 1.1 reads otherwise than it looks; ``key``: where in the document, if known."""

    def __init__(self, message: str, mark, key: str | None = None):
        super().__init__(message)
        self.message = message
        self.mark = mark
        self.key = key


class _Loader(yaml.SafeLoader):
    """YAML's safe loader, reading numbers as YAML 1.2 does: ``2e-1`` is a float.

    (PyYAML follows YAML 1.1, where an exponent needs a dot, ``2.0e-1``, and ``2e-1``
    is a string.) The composer is bounded: nesting deeper than
    :data:`~gyrocalc.limits.MAX_YAML_DEPTH` and more than
    :data:`~gyrocalc.limits.MAX_YAML_ALIASES` alias uses are refused as they are read
    (before Python's stack or the expansion of an alias bomb), and numbers beyond the
    float range, or that underflow, are refused where they are written.
    """

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent, index):
        from .limits import MAX_YAML_ALIASES, MAX_YAML_DEPTH

        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_YAML_ALIASES:
                raise _YamlLimit(f"more than {MAX_YAML_ALIASES} aliases (*name) in one document "
                                 "(limit MAX_YAML_ALIASES)", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _YamlLimit(f"nested deeper than {MAX_YAML_DEPTH} levels (limit MAX_YAML_DEPTH; a spec "
                                 "is 3 levels deep)", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def fetch_flow_collection_start(self, TokenClass):
        # refuse deep [ [ [ ... and { { { ... in the scanner, before its look-ahead for
        # simple keys (quadratic in the nesting) and before the composer
        from .limits import MAX_YAML_DEPTH

        if self.flow_level >= MAX_YAML_DEPTH:
            raise _YamlLimit(f"nested deeper than {MAX_YAML_DEPTH} levels (limit MAX_YAML_DEPTH; a spec "
                             "is 3 levels deep)", self.get_mark())
        super().fetch_flow_collection_start(TokenClass)

    def construct_yaml_int(self, node):
        text = str(node.value).replace("_", "").lstrip("+-")
        if ":" in text:  # YAML 1.1 sexagesimal: 1:30 is 90
            raise _YamlLimit(f"write the number itself, got {node.value} (YAML 1.1 reads it as the base-60 "
                             f"number {super().construct_yaml_int(node)}); quote it if it is text", node.start_mark)
        if re.fullmatch(r"0[0-9]+", text):  # YAML 1.1 octal: 010 is 8 (YAML 1.2 would read 10)
            sign = "-" if str(node.value).startswith("-") else ""
            raise _YamlLimit(f"write {sign}{int(text)}, got {node.value} (a leading zero made YAML 1.1 read it as "
                             f"the octal number {super().construct_yaml_int(node)})", node.start_mark)
        if len(text) > 310 and text.isdigit():  # 1.8e308 has 309 digits; str->int is quadratic
            raise _YamlLimit(f"the integer {node.value[:12]}... ({len(text)} digits) is beyond the float range "
                             "(about 1.8e308)", node.start_mark)
        value = super().construct_yaml_int(node)
        if abs(value) > _FLOAT_MAX_INT:
            raise _YamlLimit(f"the integer {node.value[:12]}... is beyond the float range (about 1.8e308)",
                             node.start_mark)
        return value

    def construct_yaml_float(self, node):
        if ":" in str(node.value):  # YAML 1.1 sexagesimal: 1:30.0 is 90.0
            raise _YamlLimit(f"write the number itself, got {node.value} (YAML 1.1 reads it as the base-60 "
                             f"number {super().construct_yaml_float(node)}); quote it if it is text",
                             node.start_mark)
        value = super().construct_yaml_float(node)
        text = str(node.value).lower()
        written_inf = "inf" in text
        if math.isinf(value) and not written_inf:
            raise _YamlLimit(f"{node.value} is beyond the float range (about 1.8e308)", node.start_mark)
        if value == 0.0 and re.search(r"[1-9]", text.split("e")[0]):
            raise _YamlLimit(f"{node.value} underflows to 0 (below the smallest float, about 5e-324)",
                             node.start_mark)
        if value != 0.0 and abs(value) < sys.float_info.min:
            raise _YamlLimit(f"{node.value} is subnormal (below 2.2e-308, the smallest normal float): "
                             "it has lost precision", node.start_mark)
        return value


_FLOAT_MAX_INT = int(sys.float_info.max)
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_constructor("tag:yaml.org,2002:float", _Loader.construct_yaml_float)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def _compose(text: str, file: str, *, allow_empty: bool = False):
    """Parse ``text`` into (data, lines) with every parse limit applied."""
    from .limits import MAX_YAML_NODES

    lines: dict = {(): (file, 1)}
    loader = None
    try:
        loader = _Loader(text)
        node = loader.get_single_node()
        if node is None:
            if allow_empty:
                return None, lines
            raise SpecError("the file is empty; expected a mapping of spec keys (target, amplitude, ...)",
                            file=file, line=1)
        size = _expanded_size(node, {}, set())
        if size > MAX_YAML_NODES:
            raise SpecError(f"the document has {size:.3g} values (aliases expanded), more than the limit "
                            f"of {MAX_YAML_NODES:,} (MAX_YAML_NODES)", file=file, line=node.start_mark.line + 1)
        data = _construct(node, (), lines, file, loader)
    except _YamlLimit as exc:
        raise SpecError(exc.message, file=file, line=exc.mark.line + 1 if exc.mark else None,
                        key=exc.key) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SpecError(f"invalid YAML: {problem}", file=file,
                        line=mark.line + 1 if mark else None) from None
    finally:
        if loader is not None:
            loader.dispose()
    return data, lines


def _parse_yaml(text: str, file: str) -> tuple[Any, SourceMap]:
    data, lines = _compose(text, file)
    return data, SourceMap(file, lines)


def parse_value(text: str, file: str = "--set", key: str | None = None):
    """One YAML value (a ``--set`` value) with the parse limits of a spec file.

    Text that is not valid YAML is taken as a string; limits (depth, aliases, float
    range) are errors located at ``file``.
    """
    try:
        data, _ = _compose(text, file, allow_empty=True)
    except SpecError as exc:
        if exc.message.startswith("invalid YAML"):
            return text
        raise SpecError(exc.message, file=file, key=key) from None
    return data


STDIN = "-"

#: standard input as read: (the stream, its bytes); a stream is read once, so a
#: command that loads ``-`` twice (simulate's design file, ``check - -``) sees one document
_STDIN_READ: list = []


def _read_stdin(limit: int) -> bytes:
    stream = sys.stdin
    if _STDIN_READ and _STDIN_READ[0][0] is stream:
        return _STDIN_READ[0][1]
    raw = (stream.buffer if hasattr(stream, "buffer") else stream).read(limit)
    if isinstance(raw, str):
        raw = raw.encode("utf-8")
    _STDIN_READ[:] = [(stream, raw)]
    return raw


def read_spec_text(path: str | Path) -> tuple[str, str]:
    """The text of a spec file (``-`` for standard input, named ``<stdin>``) and its name
    for messages.

    At most :data:`~gyrocalc.limits.MAX_SPEC_BYTES` are read: a bigger file is refused by
    its size before anything is parsed. Standard input is read once per stream.
    """
    from .limits import MAX_SPEC_BYTES

    file = "<stdin>" if str(path) == STDIN else str(path)
    try:
        if str(path) == STDIN:
            if sys.stdin is None:
                raise SpecError("standard input is closed; pipe a spec into it, e.g. "
                                "`gyrocalc init - | gyrocalc solve -`", file=file)
            raw = _read_stdin(MAX_SPEC_BYTES + 1)
        else:
            with open(path, "rb") as fh:
                raw = fh.read(MAX_SPEC_BYTES + 1)
    except FileNotFoundError:
        raise SpecError("no such file", file=file) from None
    except IsADirectoryError:
        raise SpecError("is a directory, expected a YAML file", file=file) from None
    except OSError as exc:
        raise SpecError(f"cannot read: {exc.strerror}", file=file) from None
    if len(raw) > MAX_SPEC_BYTES:
        raise SpecError(f"is larger than {MAX_SPEC_BYTES // 1024 // 1024} MiB (limit MAX_SPEC_BYTES); a spec is a "
                        "few hundred bytes", file=file)
    try:
        return raw.decode("utf-8"), file
    except UnicodeDecodeError:
        raise SpecError("is not UTF-8 text, expected a YAML file", file=file) from None


def load_document(path: str | Path | None) -> tuple[dict, SourceMap]:
    """Read a YAML spec file (``-``: standard input; None: the packaged default) into a
    mapping and its line map. Any other type (an int, which ``open`` would take as a file
    descriptor) is an :class:`~gyrocalc.errors.InputTypeError`."""
    from ._api import document_source

    document_source(path, "path", mapping=False)
    if path is None:
        text = (Path(__file__).parent / "data" / "default.yaml").read_text(encoding="utf-8")
        file = DEFAULT_SPEC
    else:
        text, file = read_spec_text(path)
    data, where = _parse_yaml(text, file)
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"a {type(data).__name__} ({data!r})"
        raise SpecError(f"the document is {kind}; expected a mapping of spec keys (target, amplitude, ...)",
                        file=file, line=1)
    return data, where


DEFAULT_SPEC = "<packaged default spec>"


#: an override longer than this is shortened where an error names it
_SHOWN_OVERRIDE = 60


def override_source(item: str) -> str:
    """Where errors in a ``--set KEY=VALUE`` override point: ``--set KEY=VALUE`` itself
    (a long value shortened to :data:`_SHOWN_OVERRIDE` characters with ``...``)."""
    item = item.strip()
    if len(item) > _SHOWN_OVERRIDE:
        item = item[:_SHOWN_OVERRIDE - 3] + "..."
    return f"--set {item}"


def apply_overrides(data: dict, where: SourceMap, overrides: list[str] | tuple[str, ...]) -> dict:
    """Apply ``key.path=value`` overrides (values parsed as YAML) to a spec mapping.

    Each key set is located at ``--set KEY=VALUE`` in ``where`` (not at the file's
    line), so that an error in it names the option::

        error: --set correlation=2: correlation: must satisfy -1 < r < 1, got 2
    """
    data = _deep_copy(data)
    for item in overrides:
        if "=" not in item:
            raise SpecError(f"expected key=value, got {item!r}", file="--set")
        key, text = item.split("=", 1)
        key = key.strip()
        source = override_source(item)
        value = parse_value(text, source, key) if text.strip() else None
        parts = key.split(".")
        if not all(parts):
            raise SpecError(f"expected a dotted key such as amplitude.min, got {key!r}", file=source)
        set_key(data, where, tuple(parts), value, source)
    return data


def set_key(data: dict, where: SourceMap, path: tuple, value: object, source: str) -> None:
    """Set ``data[path]`` (creating mappings on the way) and record ``source`` for the key.

    ``source`` (``--set`` or a command-line flag) is where errors in the value will
    point. A key on the way that holds something else than a mapping is an error.
    """
    node = data
    for i, p in enumerate(path[:-1]):
        child = node.get(p)
        if child is None:
            child = node[p] = {}
            where.lines[path[:i + 1]] = (source, None)  # a mapping made here: its errors point at the source
        elif not isinstance(child, dict):
            file, line = where.locate(path[:i + 1])
            raise SpecError(f"is not a mapping (so {'.'.join(path)} cannot be set from {source}), got {child!r}",
                            file=file, line=line, key=".".join(path[:i + 1]))
        node = child
    node[path[-1]] = value
    _mark_subtree(where, path, value, source)


def _mark_subtree(where: SourceMap, path: tuple, value: object, source: str) -> None:
    where.lines[path] = (source, None)
    for k in [k for k in where.lines if len(k) > len(path) and k[: len(path)] == path]:
        del where.lines[k]
    if isinstance(value, dict):
        for k, v in value.items():
            _mark_subtree(where, path + (str(k),), v, source)


def _deep_copy(v):
    if isinstance(v, dict):
        return {k: _deep_copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_deep_copy(x) for x in v]
    return v


# ---------------------------------------------------------------------------------------
# Validation


def _did_you_mean(key: str, candidates) -> str:
    import difflib

    close = difflib.get_close_matches(key, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _dbfs_values(v, path):
    if isinstance(v, str):
        if v.strip().lower().endswith("dbfs"):
            yield path, v
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from _dbfs_values(x, path + (i,))
    elif isinstance(v, dict):
        for k in ("from", "to", "step"):
            if k in v:
                yield from _dbfs_values(v[k], path + (k,))


def check_dbfs(value, noise_reference, where: SourceMap, path: tuple) -> None:
    """A level written in dBFS must be against the full scale (noise_reference: full_scale)."""
    try:
        ref = _noise_reference(noise_reference)
    except UnitError:
        return  # the reference's own error is reported by the validation
    if ref == "full_scale":
        return
    for p, v in _dbfs_values(value, path):
        file, line = where.locate(p)
        raise SpecError(f"is in dBFS, but noise_reference is {ref!r}: write dB (re {ref}) or set noise_reference: "
                        f"full_scale, got {v!r}", file=file, line=line,
                        key=".".join(str(x) if not isinstance(x, int) else f"[{x}]" for x in p).replace(".[", "["),
                        value=v)


def validate_spec(data: dict, where: SourceMap | None = None, *, allow_clipping: bool = False) -> Spec:
    """Validate a spec mapping, raising :class:`SpecError` located in the source.

    The section dataclasses below define the keys, defaults and checks; the strict
    pydantic v2 models of :mod:`gyrocalc._models` are built from them. A spec is first
    tried on a fast path that applies the same checks without importing pydantic (its
    import and model build cost more start-up than all the rest of a terminal query);
    anything the fast path doubts goes to the pydantic models, which decide and word the
    error. A property test checks that the two agree on random and mutated specs.

    A full scale below the largest signal (G A_max > FS) is refused (:func:`check_full_scale`:
    no bits meet a target when the signal's peaks clip), unless ``allow_clipping``: a
    design under check is judged on it instead (its clipping check fails).
    """
    where = where or SourceMap("<spec>", {(): ("<spec>", None)})
    data = plain_data(data)
    check_dbfs(data.get("noise_floor") if isinstance(data, dict) else None,
               data.get("noise_reference", "full_scale") if isinstance(data, dict) else "full_scale",
               where, ("noise_floor",))
    try:
        spec = _build_fast(Spec, data)
    except _NotFast:
        from ._models import validate_with_pydantic

        spec = validate_with_pydantic(data, where)
    if not allow_clipping:
        check_full_scale(spec, where)
    return resolve(spec)


#: the keys whose values make the largest signal at the ADC and its full scale
_SIGNAL_KEYS = (("adc", "full_scale"), ("front_end", "gain"), ("amplitude", "max"))


def check_full_scale(spec: Spec, where: SourceMap) -> None:
    """Refuse a full scale below the largest signal, G A_max > FS: the signal's peaks
    clip at the largest amplitude, and no number of bits meets a target there (solve,
    sweep and simulate refuse it; ``check`` reports it as a failed clipping check).

    The error is located at whichever of adc.full_scale, front_end.gain and
    amplitude.max was set on the command line (``--set``, a flag), else at adc.full_scale.
    """
    fs = spec.adc.full_scale
    if fs is None:
        return
    g, a_max = spec.front_end.gain, spec.amplitude.max
    signal = g * a_max
    if not signal > fs * (1.0 + 1e-12):
        return

    def volts(x):
        return format_quantity(x, "V") if 1e-12 <= x < 1e12 else f"{x:g} V"

    located = [(k, where.locate(k)) for k in _SIGNAL_KEYS]
    key, (file, line) = next(((k, w) for k, w in located if k in where.lines and str(w[0]).startswith("--")),
                             located[0])
    shown = {"adc": volts(fs), "front_end": f"{g:g}", "amplitude": volts(a_max)}
    raise SpecError(f"adc.full_scale ({volts(fs)}) is below the largest signal at the ADC, "
                    f"front_end.gain x amplitude.max = {g:g} x {volts(a_max)} = "
                    f"{volts(signal)}: the signal's peaks would clip at the largest amplitude; "
                    f"raise adc.full_scale or lower the gain or amplitude.max, got {shown[key[0]]}",
                    file=file, line=line, key=".".join(key))


def resolve(spec: Spec) -> Spec:
    """Fill in what the read-out chain implies: M from the rates, the noise floor from a density.

    The result has ``adc.samples_per_estimate`` set (1 by default) and ``noise_floor``
    a tuple of levels: where ``front_end.noise_density`` e_n is given, the envelope
    estimate's noise at the ADC is ``G e_n sqrt(B_d)`` (:class:`gyrocalc.chain.Timing`),
    stated in dB against ``noise_reference``. Idempotent.
    """
    from dataclasses import replace

    t = spec_timing(spec)
    adc = replace(spec.adc, samples_per_estimate=t.samples_per_estimate)
    nf = spec.noise_floor
    if spec.front_end.noise_density is not None:
        sigma = spec.front_end.gain * spec.front_end.noise_density * math.sqrt(t.density_bandwidth_hz)
        ref = reference(spec.noise_reference, full_scale(spec.adc.full_scale, spec.front_end.gain, spec.amplitude.max),
                        spec.front_end.gain, spec.amplitude.min, spec.amplitude.max)
        nf = (20.0 * math.log10(sigma / ref),)
    target = spec.target
    if target_kind(target) != "angle_error":
        target = replace(target, angle_error=target_per_estimate(target, t.estimate_rate_hz))
    return replace(spec, adc=adc, noise_floor=nf, target=target)


def load_spec(path: str | Path | None = None, overrides=(), *, extra_blocks=()) -> Spec:
    """Load, override and validate a spec.

    Parameters
    ----------
    path : str or Path or None
        The YAML spec file; None for the packaged default.
    overrides : sequence of str
        ``key.path=value`` strings; the value is parsed as YAML.
    extra_blocks : sequence of str
        Top-level keys that are not part of a spec and are removed before validation
        (``sweep``, ``design``); use :func:`load_with_blocks` to get them back.
    """
    return load_with_blocks(path, overrides, extra_blocks=extra_blocks)[0]


def load_with_blocks(path, overrides=(), *, extra_blocks=()):
    """Like :func:`load_spec` but also return the extra blocks and the source map."""
    data, where = load_document(path)
    data = apply_overrides(data, where, overrides)
    blocks = {k: data.pop(k) for k in extra_blocks if k in data}
    return validate_spec(data, where), blocks, where


def spec_json_schema() -> dict:
    """JSON Schema of the spec file, for editors (yaml-language-server)."""
    from ._models import SpecModel

    schema = SpecModel.model_json_schema(mode="validation")
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "gyrocalc spec"
    # Sweep and design files are specs with one more block; accept them here so an
    # editor checks the spec part of all three kinds of file.
    schema.setdefault("properties", {})["sweep"] = {"type": "object", "description": "gyrocalc sweep block"}
    schema["properties"]["design"] = {"type": "object", "description": "gyrocalc design block"}
    return schema
