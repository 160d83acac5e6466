"""Design checks: evaluate a chosen design forward and say whether it meets its spec.

A design file is a spec plus a ``design:`` block with the chosen parts::

    design:
      adc_bits: 18
      noise_floor: -104 dB           # dB re the spec's noise_reference, at the ADC input
      # noise_density: 2 uV/sqrt(Hz) #   or: input-referred density (needs front_end.bandwidth)
      gain: 1                        # optional: overrides front_end.gain
      full_scale: 2.5 V              # optional: overrides adc.full_scale
      margin: 3 dB                   # optional: required margin on the angle error (default 0 dB)

The design's noise (``noise_floor`` or ``noise_density``) replaces the spec's
``noise_floor``, which a design file still has (the spec part must validate on its own;
when the design gives no noise, the spec's noise floor is used if it is a single value).
``gain`` and ``full_scale`` replace the spec's values before the spec is re-validated, so
a ``full_scale`` noise reference means the design's full scale.

Per channel the envelope estimate carries analog noise n at the ADC input (channel 2:
c n, correlation r) and quantisation noise q = LSB / sqrt(12) / sqrt(M),
LSB = 2 FS / 2^(N - enob_loss), independent per channel: S = q^2 I + n^2 R,
R = [[1, r c], [r c, c^2]] (see :mod:`gyrocalc.budget`). The checks:

``angle_error``
    The worst-case error k sigma over every angle and every amplitude in
    [A_min, A_max] through the real N-bit quantiser (:func:`gyrocalc.quantiser.worst_case_rms`:
    exact in every noise regime, the deterministic quantisation error included where the
    noise does not dither the quantiser) must not exceed target / 10^(margin/20). When
    the ``linear_model`` check fails, the exact statistics' RMS (seed (3), (4)) times
    the real quantiser's factor over LSB/sqrt(12) is used.
a noise target's check (``allan_deviation``, ``angle_random_walk``, ...)
    Named after the target's key, in its own unit (rotation where the target is): the
    same worst case of the noise alone (k = 1), a random term (aperture jitter) counted,
    as that figure of white angle noise (:mod:`gyrocalc.gyro`), against the target less
    the margin. A static term does not enter it: with a noise target alone each of the
    design's terms is reported (its angle error and scale-factor error) and passes; with
    ``angle_error`` beside the noise target the ``angle_error`` check is as above.
``clipping``
    G A_max + 4.5 n sqrt(M) <= FS: the largest signal plus 4.5 standard deviations of
    the per-sample analog noise (exceeded with probability 7e-6 per sample on one side)
    fits the ADC.
``linear_model``
    At A_min and the worst angle the exact standard deviation and RMS (seed (3), (4),
    :func:`gyrocalc.errormodel.angle_error` ``method="exact"``) are within 1 % of the
    linear standard deviation.

This module is pure: no printing, no files beyond reading the design file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from typing import Annotated

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, WithJsonSchema, model_validator

from .errors import SpecError, UnitError
from .budget import CLIP_SIGMAS
from .spec import (
    MAX_ADC_BITS,
    KeyedValueError,
    SourceMap,
    Spec,
    apply_overrides,
    key_check,
    load_document,
    plain_data,
    validate_spec,
)
from .spec.fields import _int_at_most, _positive_ratio
from .spec.models import translate_error
from .units import check_level_db, format_angle, format_quantity, parse_quantity

__all__ = ["Design", "CheckResult", "DesignReport", "CHECKS", "CLIP_SIGMAS", "LINEAR_TOLERANCE",
           "load_design", "check_design", "design_from_mapping"]

#: checks in report order (a noise target's check, named after its key, follows angle_error)
CHECKS = ("angle_error", "clipping", "linear_model")
#: largest relative departure of the exact statistics from the linear model
LINEAR_TOLERANCE = 0.01


def _level_db(v: object) -> float:
    return check_level_db(parse_quantity(v, "level"), v)


def _margin_db(v: object) -> float:
    x = check_level_db(parse_quantity(v, "level"), v)
    if x < 0:
        raise UnitError(f"must be 0 dB or more, got {v!r}")
    return x


#: the design's keys that stand for spec keys: the same check (and message) as there
_SPEC_KEY_OF = {"gain": "front_end.gain", "full_scale": "adc.full_scale", "noise_density": "front_end.noise_density"}


def _as_spec_key(name: str):
    """The field type of design key ``name``: the check of the spec key it stands for."""
    return Annotated[float, BeforeValidator(key_check(_SPEC_KEY_OF[name])),
                     WithJsonSchema({"anyOf": [{"type": "number"}, {"type": "string"}]})]


_adc_bits = _int_at_most(MAX_ADC_BITS, "no ADC has more bits")


def _gain_mismatch(x: float, v: object, key: str) -> None:
    if not -1.0 < x <= 1.0:
        raise UnitError(f"{key}: a gain mismatch must be above -100 % (at -100 % a channel has no gain, below it a "
                        f"negative one) and at most +100 %, got {v!r}")


@dataclass(frozen=True)
class Measured:
    """A design's measured or datasheet value of a systematic term, optionally calibrated.

    ``effective`` is the residual after calibration where one is given, else the value.
    """

    value: float
    calibrated_to: float | None = None
    quadrature: float = 0.0

    @property
    def effective(self) -> float:
        return self.value if self.calibrated_to is None else self.calibrated_to


@dataclass(frozen=True)
class Offsets:
    """Coherent offsets on the two envelope estimates at the ADC (signed). [V]"""

    channel_1: float = 0.0
    channel_2: float = 0.0


def _signed(kind: str):
    def check(v):
        return parse_quantity(v, kind)

    return check


def _measured(kind: str, *, signed: bool = True, phase: bool = False, limit=None):
    """A scalar value, or ``{value, calibrated_to}`` (and ``quadrature`` for the phase error).

    ``limit(x, v, key)`` refuses values no part has (a gain mismatch of -100 %). A
    residual after calibration must not exceed the value (in magnitude); the quadrature
    takes the check of ``systematics.phase_error.quadrature`` (0 < q < 1).
    """
    keys = ("value", "calibrated_to") + (("quadrature",) if phase else ())

    def parse(v, key):
        x = parse_quantity(v, kind)
        if not signed and x < 0:
            raise UnitError(f"{key}: must be zero or positive, got {v!r}")
        if limit is not None:
            limit(x, v, key)
        return x

    def check(v):
        if isinstance(v, Measured):
            return v
        if isinstance(v, dict):
            unknown = [k for k in v if k not in keys]
            if unknown or "value" not in v:
                raise UnitError(f"expected a value or a mapping with keys {', '.join(keys)} ('value' required), "
                                f"got {v!r}")
            q = 0.0
            if phase:
                if "quadrature" not in v:
                    raise UnitError(f"a phase error needs the quadrature wave's size: {{value: ..., quadrature: "
                                    f"1 %}}, got {v!r}")
                try:
                    q = _positive_ratio(v["quadrature"])
                except UnitError as exc:
                    raise UnitError(f"quadrature: {exc} (the quadrature wave's amplitude over the main wave's)") \
                        from None
            value = parse(v["value"], "value")
            cal = None if v.get("calibrated_to") is None else parse(v["calibrated_to"], "calibrated_to")
            if cal is not None and abs(cal) > abs(value):
                raise UnitError(f"calibrated_to: the residual after calibration ({v['calibrated_to']}) must not "
                                f"exceed the value it calibrates ({v['value']}), got {v!r}")
            return Measured(value, cal, q)
        if phase:
            raise UnitError(f"a phase error needs the quadrature wave's size: {{value: 1 mrad, quadrature: 1 %}}, "
                            f"got {v!r}")
        return Measured(parse(v, "value"))

    return check


def _offsets(v):
    if isinstance(v, Offsets):
        return v
    if not isinstance(v, dict) or not set(v) <= {"channel_1", "channel_2"} or not v:
        raise UnitError(f"expected {{channel_1: 20 uV, channel_2: -5 uV}} (coherent offsets at the ADC), got {v!r}")
    return Offsets(*(parse_quantity(v.get(k, 0.0), "voltage") for k in ("channel_1", "channel_2")))


_ANY = WithJsonSchema({"anyOf": [{"type": "number"}, {"type": "string"}, {"type": "object"}]})


class Design(BaseModel):
    """The ``design:`` block: the chosen parts (SI units inside)."""

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)

    adc_bits: Annotated[int, BeforeValidator(_adc_bits),
                        WithJsonSchema({"type": "integer", "minimum": 1, "maximum": MAX_ADC_BITS})] = Field(
        description="ADC resolution N [bit]")
    noise_floor: Annotated[float, BeforeValidator(_level_db)] | None = Field(
        default=None, description="front-end noise at the ADC input, dB re noise_reference [dB]")
    noise_density: _as_spec_key("noise_density") | None = Field(
        default=None, description="input-referred noise density [V/sqrt(Hz)]; needs front_end.bandwidth")
    gain: _as_spec_key("gain") | None = Field(
        default=None, description="front-end gain, overrides front_end.gain")
    full_scale: _as_spec_key("full_scale") | None = Field(
        default=None, description="ADC full scale, overrides adc.full_scale")
    margin: Annotated[float, BeforeValidator(_margin_db)] = Field(
        default=0.0, description="required margin on the angle error [dB]")
    gain_mismatch: Annotated[Measured, BeforeValidator(_measured("ratio", limit=_gain_mismatch)), _ANY] | None = Field(
        default=None, description="channel-1 gain / channel-2 gain - 1 ('250 ppm'), or {value, calibrated_to}")
    offset: Annotated[Offsets, BeforeValidator(_offsets), _ANY] | None = Field(
        default=None, description="coherent offsets on the estimates at the ADC: {channel_1, channel_2} [V]")
    skew: Annotated[Measured, BeforeValidator(_measured("time")), _ANY] | None = Field(
        default=None, description="channel-1 sampling instant after channel 2's [s], or {value, calibrated_to}")
    phase_error: Annotated[Measured, BeforeValidator(_measured("angle", phase=True)), _ANY] | None = Field(
        default=None, description="demodulation phase error and quadrature: {value: 1 mrad, quadrature: 1 %}")
    inl: Annotated[Measured, BeforeValidator(_measured("lsb", signed=True)), _ANY] | None = Field(
        default=None, description="peak INL of a pure cubic against the endpoint line [LSB] (sign: of c3)")
    aperture_jitter: Annotated[Measured, BeforeValidator(_measured("time", signed=False)), _ANY] | None = Field(
        default=None, description="differential aperture jitter between the channels [s rms]")

    @model_validator(mode="after")
    def _one_noise(self):
        if self.noise_floor is not None and self.noise_density is not None:
            raise KeyedValueError("noise_density", "give noise_floor or noise_density, not both")
        return self


@dataclass(frozen=True)
class CheckResult:
    """One check of a design.

    Attributes
    ----------
    name : str
        One of :data:`CHECKS`.
    passed : bool
    value : float
        The design's value, in ``unit``.
    limit : float
        The limit it is compared with, in ``unit``.
    margin_db : float
        How far the value is inside the limit, 20 log10 of the ratio; negative when the
        check fails. [dB]
    unit : str
        ``rad``, ``V`` or ``%``.
    message : str
        One line with the numbers.
    """

    name: str
    passed: bool
    value: float
    limit: float
    margin_db: float
    unit: str
    message: str


@dataclass(frozen=True)
class DesignReport:
    """All checks of one design file."""

    source: str
    checks: tuple[CheckResult, ...]
    noise_v: float
    method: str = "linear"

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def as_dict(self) -> dict:
        """JSON-ready mapping, stable key order."""
        return {"source": self.source, "passed": self.passed, "noise_v": self.noise_v,
                "method": self.method,
                "checks": [{k: getattr(c, k) for k in ("name", "passed", "value", "limit", "margin_db",
                                                      "unit", "message")} for c in self.checks]}


def _ratio_db(num: float, den: float) -> float:
    if den == 0 or num == 0:
        return math.inf if num >= den else -math.inf
    return 20.0 * math.log10(num / den)


def design_from_mapping(data: dict, where: SourceMap | None = None) -> tuple[Spec, Design]:
    """Validate a design document (a spec mapping with a ``design`` block).

    Returns
    -------
    (Spec, Design)
        The spec with the design's gain and full scale applied and its noise floor set
        to the design's noise (as a level against the noise reference).
    """
    import copy

    where = where or SourceMap("<design>", {(): ("<design>", None)})
    data = copy.deepcopy(plain_data(data))
    design = _design_block(data.pop("design", None), where)
    # the spec part on its own, as written; a clipping design is judged, not refused
    spec = validate_spec(data, where, allow_clipping=True)
    lines = _apply_design(spec, design, data, where)
    spec = _validate_designed(data, SourceMap(where.file, lines), design)
    _check_offsets(spec, design, where)
    return spec, design


def _design_block(block, where: SourceMap) -> Design:
    """The ``design`` block, validated (a SpecError at its line)."""
    if block is None:
        raise SpecError("no design: block; a design file is a spec plus e.g. "
                        "'design: {adc_bits: 18, noise_floor: -104 dB}'", file=where.file, line=1)
    if not isinstance(block, dict):
        file, line = where.locate(("design",))
        raise SpecError(f"expected a mapping with keys {', '.join(Design.model_fields)}, got {block!r}",
                        file=file, line=line, key="design")
    try:
        return Design.model_validate(block)
    except ValidationError as exc:
        raise translate_error(exc, block, where, root=Design, prefix=("design",)) from None


def _apply_design(spec: Spec, design: Design, data: dict, where: SourceMap) -> dict:
    """Set the design's gain, full scale and noise in the spec mapping ``data`` (in place);
    the line map with the design's lines for the keys it set."""
    lines = dict(where.lines)
    if design.gain is not None:
        data.setdefault("front_end", {})["gain"] = design.gain
        lines[("front_end", "gain")] = where.locate(("design", "gain"))
    if design.full_scale is not None:
        data.setdefault("adc", {})["full_scale"] = design.full_scale
        lines[("adc", "full_scale")] = where.locate(("design", "full_scale"))
    if design.noise_density is not None:
        if spec.front_end.bandwidth is None and not spec.timing.timed:
            file, line = where.locate(("design", "noise_density"))
            raise SpecError("a noise density needs the read-out timing (adc.sample_rate, sensor.frequency, "
                            "readout.bandwidth) or front_end.bandwidth in the spec", file=file, line=line,
                            key="design.noise_density")
        if spec.timing.timed:
            data.setdefault("front_end", {})["noise_density"] = design.noise_density
            data.pop("noise_floor", None)
            lines[("front_end", "noise_density")] = where.locate(("design", "noise_density"))
    elif design.noise_floor is not None:
        data["noise_floor"] = design.noise_floor
        if isinstance(data.get("front_end"), dict):
            data["front_end"].pop("noise_density", None)
        lines[("noise_floor",)] = where.locate(("design", "noise_floor"))
    elif len(spec.noise_floor) != 1:
        file, line = where.locate(("noise_floor",))
        raise SpecError(f"the spec gives {len(spec.noise_floor)} noise floors; a design needs one: set "
                        "design.noise_floor (or design.noise_density)", file=file, line=line, key="noise_floor")
    return lines


def _validate_designed(data: dict, where: SourceMap, design: Design) -> Spec:
    """The spec with the design applied; an error in a value the design set names the design's key."""
    try:
        return validate_spec(data, where, allow_clipping=True)
    except SpecError as exc:
        moved = {key: name for name, key in _SPEC_KEY_OF.items()} | {"noise_floor": "noise_floor"}
        name = moved.get(exc.key or "")
        if name is not None and getattr(design, name) is not None:
            raise SpecError(exc.message, file=exc.file, line=exc.line, key=f"design.{name}", value=exc.value) \
                from None
        raise


def _check_offsets(spec: Spec, design: Design, where: SourceMap) -> None:
    """An offset at the ADC below its full scale in each channel."""
    if design.offset is None:
        return
    for ch in ("channel_1", "channel_2"):
        o = getattr(design.offset, ch)
        if abs(o) >= spec.full_scale_v:
            file, line = where.locate(("design", "offset", ch))
            raise SpecError(f"an offset at the ADC must be below its full scale "
                            f"({format_quantity(spec.full_scale_v, 'V')}): the converter would sit at one end, "
                            f"got {format_quantity(o, 'V')}", file=file, line=line,
                            key=f"design.offset.{ch}")


def load_design(path: str | Path, overrides=()) -> tuple[Spec, Design]:
    """Load and validate a design file (``--set`` overrides may target ``design.*`` too)."""
    data, where = load_document(path)
    data = apply_overrides(data, where, overrides)
    return design_from_document(data, where)


def design_from_document(data: dict, where: SourceMap | None = None) -> tuple[Spec, Design]:
    """A design document (overrides applied) validated as `gyrocalc check` does: the spec,
    the design, and the refusals of unphysical designs (:func:`gyrocalc.sanity.validate_design`).

    Returns
    -------
    (Spec, Design)
        As :func:`design_from_mapping`.
    """
    from .sanity import validate_design

    where = where or SourceMap("<design>", {(): ("<design>", None)})
    spec, design = design_from_mapping(data, where)
    validate_design(spec, design, data, where)
    return spec, design


def design_noise_v(spec: Spec, design: Design) -> float:
    """Analog noise n of channel 1's envelope estimate at the ADC input. [V rms]

    The design's ``noise_density`` times the square root of the noise bandwidth (the
    read-out timing's, else ``front_end.bandwidth``) and the gain; else its noise floor
    (the spec's, which :func:`design_from_mapping` set to ``design.noise_floor``). The
    one rule of `gyrocalc check` and `gyrocalc simulate` on a design file.
    """
    if design.noise_density is not None:
        t = spec.timing
        bw = t.density_bandwidth_hz if t.timed else spec.front_end.bandwidth
        return design.noise_density * math.sqrt(bw) * spec.front_end.gain
    return spec.reference_v * 10.0 ** (spec.noise_floor[0] / 20.0)


@dataclass(frozen=True)
class _Forward:
    """A design evaluated forward: the noise it gives and the angle error's models at it.

    Attributes
    ----------
    noise_v : float
        Analog noise of channel 1's estimate at the ADC. [V]
    q_v, own_v, lsb_v : float
        The estimate's independent noise (quantisation and the ADC's own) [V], the ADC's
        own noise per sample [V rms], and the step [V].
    per_sample_v : float
        Per-sample noise at the quantiser, analog and the ADC's own. [V rms]
    sigma_linear_rad, std_exact_rad, rms_exact_rad : float
        (13) at the worst angle, and the exact std and RMS there (seed (3), (4)). [rad]
    departure : float
        Relative departure of the exact statistics from (13). [-]
    quantiser_rad : float
        The real quantiser's worst case over every angle and amplitude. [rad]
    """

    noise_v: float
    q_v: float
    own_v: float
    lsb_v: float
    per_sample_v: float
    sigma_linear_rad: float
    std_exact_rad: float
    rms_exact_rad: float
    departure: float
    quantiser_rad: float

    @property
    def linear_ok(self) -> bool:
        """The linear model (13) is within :data:`LINEAR_TOLERANCE` of the exact statistics."""
        return self.departure <= LINEAR_TOLERANCE

    @property
    def factor(self) -> float:
        """The real quantiser's worst case over the LSB/sqrt(12) model's. [-]"""
        return self.quantiser_rad / self.sigma_linear_rad

    @property
    def dithered(self) -> bool:
        """The per-sample noise dithers the quantiser (at least half an LSB)."""
        return self.per_sample_v >= 0.5 * self.lsb_v


def _forward(spec: Spec, design: Design) -> _Forward:
    """Evaluate the design forward at the worst angle and through the real quantiser."""
    from .budget import channel_totals
    from .stages.converter import adc_sample_noise, lsb as lsb_of
    from .errormodel import angle_error, noise_eigen_max, worst_case_angle
    from .point import resolve
    from .quantiser import Readout, worst_case

    point = resolve(spec)
    cv = point.converter
    g, fs, loss = spec.front_end.gain, spec.full_scale_v, spec.adc.enob_loss
    c, r = spec.channel_noise_ratio, spec.correlation
    bits = design.adc_bits
    n = design_noise_v(spec, design)
    timing = spec.timing
    gain_n = timing.noise_gain
    own = float(np.nan_to_num(adc_sample_noise(bits, fs, loss, adc_noise_v=cv.noise_v, adc_noise_lsb=cv.noise_lsb,
                                                adc_snr_db=cv.snr_db)))
    step = float(lsb_of(bits, fs, loss))
    # the independent noise of an estimate: quantisation and the ADC's own noise
    q = math.sqrt(gain_n * (step * step / 12.0 + own * own))
    a_adc = g * spec.amplitude.min
    s1, s2, rho = (float(x) for x in channel_totals(n, q, c, r))
    lam = q * q + float(noise_eigen_max(n, c * n, r))        # lambda_max(S) = q^2 + n^2 lambda_R
    sigma_lin = math.sqrt(lam) / a_adc                       # (13) at the worst angle
    worst = float(worst_case_angle(1.0, c, r))
    exact = angle_error(a_adc * math.sin(worst), a_adc * math.cos(worst), s1, s2, rho, method="exact")
    std_e, rms_e = float(exact.std_rad), float(exact.rms_rad)
    departure = max(abs(std_e / sigma_lin - 1.0), abs(rms_e / sigma_lin - 1.0))
    quant = float(worst_case(Readout(a_adc, g * spec.amplitude.max, n, r, c, bits, fs, loss,
                                     spec.adc.samples_per_estimate, own, timing.frequency_ratio,
                                     timing.carrier_phase_rad)))
    return _Forward(n, q, own, step, math.sqrt(n * n / gain_n + own * own), sigma_lin, std_e, rms_e, departure,
                    quant)


def check_design(spec: Spec, design: Design, *, source: str = "") -> DesignReport:
    """Evaluate a design forward and run :data:`CHECKS`.

    Parameters
    ----------
    spec : Spec
        The spec with the design applied (from :func:`load_design`).
    design : Design
        The chosen parts.
    source : str
        The design file, echoed in the report.

    Returns
    -------
    DesignReport
    """
    fw = _forward(spec, design)
    results = [*_target_checks(spec, design, fw)]
    if spec.systematics is not None and spec.target.accuracy:
        results.append(_noise_share_check(spec, fw))
    results += [_clipping_check(spec, fw), _linear_check(fw)]
    results.extend(_term_checks(spec, design, design.adc_bits))
    return DesignReport(source, tuple(results), fw.noise_v, "linear" if fw.linear_ok else "exact")


@dataclass(frozen=True)
class _NoiseVariance:
    """The noise's variance (13) at an angle and amplitude: analog n (c n, correlated r)
    plus the independent q per channel. [rad^2]"""

    n: float
    q: float
    c: float
    r: float

    def __call__(self, alpha, amp):
        n, q, c, r = self.n, self.q, self.c, self.r
        s1q, s2q = n * n + q * q, c * c * n * n + q * q
        u1, u2 = amp * np.sin(alpha), amp * np.cos(alpha)
        return (s1q * u2 * u2 + s2q * u1 * u1 - 2.0 * r * c * n * n * u1 * u2) / amp ** 4


def _noise_part(fw: _Forward) -> tuple:
    """The noise's worst-case 1-sigma error [rad] and how it was computed (text)."""
    noise_part = fw.quantiser_rad if fw.linear_ok else fw.rms_exact_rad * fw.factor
    how = "" if fw.linear_ok else (f" (exact statistics: the linear model is off by "
                                   f"{100 * fw.departure:.3g} %, so the exact RMS is used)")
    if not fw.dithered:
        how += (f"; the noise ({fw.per_sample_v / fw.lsb_v:.2g} LSB per sample) does not dither the quantiser, so "
                f"the error is that of the real quantiser, {fw.factor:.3g} times the LSB/sqrt(12) model's")
    return noise_part, how


def _target_checks(spec: Spec, design: Design, fw: _Forward) -> list:
    """1. The angle_error target (noise and systematic terms) and the noise target (the noise alone)."""
    out = [_angle_check(spec, design, fw)] if spec.target.accuracy else []
    if spec.target.noise_kind is not None:
        out.append(_noise_check(spec, design, fw))
    return out


def _noise_check(spec: Spec, design: Design, fw: _Forward) -> CheckResult:
    """1. The noise target, on the read-out's white angle noise alone, in the target's own unit.

    A static angle error (the systematic terms) does not enter an Allan deviation or an
    ARW; a random term (aperture jitter) is noise and counts.
    """
    from .gyro import TARGET_FIGURES, gyro_figures

    t = spec.target
    kind = t.noise_kind
    noise_part, how = _noise_part(fw)
    random_units = [u for u in _design_terms(spec, design) if u.kind == "random"]
    if random_units:
        total, _, _ = _with_terms(spec, fw, random_units)
        noise_part = max(noise_part, total)
        how += f"; with the design's {', '.join(u.name for u in random_units)} (random: noise)"
    fe = spec.timing.estimate_rate_hz
    tau_min = t.tau_min_s
    tau = t.allan_deviation.tau if t.allan_deviation is not None else tau_min
    if math.isfinite(fe):
        tau, tau_min = max(tau, 1.0 / fe), max(tau_min, 1.0 / fe)
    kw = dict(estimate_rate_hz=fe, tau_s=tau, frame=t.angle, mode_number=spec.sensor.mode_number,
              angular_gain=spec.sensor.angular_gain, tau_min_s=tau_min)
    got = gyro_figures(noise_part, **kw)
    allowed = gyro_figures(spec.noise_target_electrical_rad, **kw)
    field_name, unit, per = TARGET_FIGURES[kind]
    scale = 10.0 ** (design.margin / 20.0)
    value = float(getattr(got, field_name)) / per
    limit = float(getattr(allowed, field_name)) / per / scale
    ok = value <= limit * (1 + 1e-12)
    rot = " rotation" if t.angle == "rotation" else " electrical"
    forms = (f"σ = Q = {format_angle(float(got.sigma_rad))} per estimate, "
             + (f"{float(got.angle_noise_density_rad_per_sqrt_hz) / (math.pi / 648000):.4g} arcsec/√Hz, "
                if math.isfinite(float(got.angle_noise_density_rad_per_sqrt_hz)) else "")
             + f"ADEV({tau:g} s) = {math.degrees(float(got.allan_deviation_rad_per_s)) * 3600:.4g} deg/h, "
             f"ARW {math.degrees(float(got.angle_random_walk_rad_per_sqrt_s)) * 60:.4g} deg/√h from "
             f"τ_min = {tau_min:g} s = {math.degrees(float(got.rate_noise_density_rad_per_s_per_sqrt_hz)) * 3600:.4g} "
             "deg/h/√Hz")
    req = (f"the {kind} target {limit * scale:.4g} {unit}"
           + (f" less {design.margin:g} dB margin = {limit:.4g} {unit}" if design.margin else ""))
    return CheckResult(
        kind, ok, value, limit, _ratio_db(limit, value), unit,
        f"worst-case white angle noise over every angle and A_min..A_max = "
        f"{format_quantity(spec.amplitude.min, 'V')}..{format_quantity(spec.amplitude.max, 'V')}: {value:.4g} {unit}"
        f"{rot} ({forms}) {'<=' if ok else '>'} {req}; the systematic terms do not enter it{how}")


def _angle_check(spec: Spec, design: Design, fw: _Forward) -> CheckResult:
    """1. The angle error, through the real quantiser (exact in every noise regime)."""
    k = spec.target.level.k
    target = spec.target_electrical_rad
    limit = target / 10.0 ** (design.margin / 20.0)
    noise_part, how = _noise_part(fw)
    how = how.replace("so the exact RMS", "so k times the exact RMS")
    achieved = k * noise_part
    units = _design_terms(spec, design)
    if units:
        total, total_rms, combined = _with_terms(spec, fw, units)
        achieved = k * max(total, noise_part)
        how += combined + (f" (RMS over angles {format_angle(k * total_rms)})" if math.isfinite(total_rms) else "")
    req = f"target {format_angle(target)}" + (f" less {design.margin:g} dB margin = {format_angle(limit)}"
                                              if design.margin else "")
    ok = achieved <= limit
    if not ok:   # which contributor binds, and what makes the design pass (gyrocalc.levers)
        why = _why_missed(spec, design, fw, limit / k, noise_part, units)
        how += f"; {why}" if why else ""
    return CheckResult(
        "angle_error", ok, achieved, limit, _ratio_db(limit, achieved), "rad",
        f"worst-case error {format_angle(achieved)} ({spec.target.level.text}) over every angle and A_min..A_max = "
        f"{format_quantity(spec.amplitude.min, 'V')}..{format_quantity(spec.amplitude.max, 'V')} "
        f"{'<=' if ok else '>'} {req}{how}")


def _noise_share_check(spec: Spec, fw: _Forward) -> CheckResult:
    """The noise alone against its share of the error budget (the requirement set's noise
    line, as each term is checked against its own requirement)."""
    from .systematics import noise_target

    k = spec.target.level.k
    limit = k * noise_target(spec, fw.dithered)
    achieved = k * (fw.quantiser_rad if fw.linear_ok else fw.rms_exact_rad * fw.factor)
    ok = achieved <= limit * (1.0 + 1e-12)
    return CheckResult(
        "noise", ok, achieved, limit, _ratio_db(limit, achieved), "rad",
        f"the noise alone (analog, ADC, quantisation) {format_angle(achieved)} {'<=' if ok else '>'} its share of "
        f"the error budget {format_angle(limit)} ({100 * (1 - spec.systematics.share):.0f} % of the target's "
        f"variance{'' if fw.dithered else ', linearly: the quantiser is not dithered'})")


def _why_missed(spec: Spec, design: Design, fw: _Forward, sigma: float, noise_part: float, units) -> str | None:
    """The binding contributor of a design that misses its 1-sigma limit ``sigma`` [rad], and its lever.

    Where the noise meets it, the systematic terms bind (within the target less the noise's
    worst case they pass); else the budget at the design's noise, against what the terms
    leave of the target, names the contributor and the value (:func:`gyrocalc.levers.design_lever`).
    """
    from dataclasses import replace

    from .budget import budget
    from .contributors import combined_error
    from .levers import Terms, design_lever, systematics_lever
    from .point import resolve
    from .report import DB_LABEL

    if units and noise_part <= sigma:
        return systematics_lever(sigma - noise_part)
    amps = spec.front_end.gain * np.geomspace(spec.amplitude.min, spec.amplitude.max, 9)
    grid = np.arange(4096) * (2 * math.pi / 4096)
    terms_worst = float(np.max(np.abs(combined_error(units, grid[None, :], amps[:, None])))) if units else 0.0
    if terms_worst >= sigma:
        return f"limited by the systematic terms: their worst case {format_angle(terms_worst)} alone fills the target"
    with np.errstate(divide="ignore"):
        point = resolve(spec, {"noise_floor": np.asarray(20.0 * np.log10(fw.noise_v / spec.reference_v))})
    point = replace(point, target=replace(point.target, sigma_rad=np.asarray(sigma - terms_worst)))
    row = {k: np.ravel(v)[0].item() for k, v in budget(point).items()}
    density = design.noise_density is not None or (design.noise_floor is None and spec.front_end.noise_density is not None)
    return design_lever(row, design.adc_bits, Terms(DB_LABEL[spec.noise_reference], density))


def _with_terms(spec: Spec, fw: _Forward, units) -> tuple:
    """The worst case with the design's systematic terms: (worst [rad], RMS over angles [rad], text)."""
    from .contributors import combined_error
    from .systematics import combined_worst

    g = spec.front_end.gain
    amps = g * np.geomspace(spec.amplitude.min, spec.amplitude.max, 9)
    names = ", ".join(u.name for u in units)
    if fw.dithered:
        # at each angle: the terms' errors plus the noise's (13), with q the
        # quantisation and ADC noise, combined before the worst case is taken
        noise_var = _NoiseVariance(fw.noise_v, fw.q_v, spec.channel_noise_ratio, spec.correlation)
        total, _, total_rms = combined_worst(units, amps, noise_var)
        return total, total_rms, f"; with the design's {names} combined at each angle"
    # an undithered quantiser's error adds linearly (Minkowski) to the terms'
    grid = np.arange(4096) * (2 * math.pi / 4096)
    sys_worst = float(np.max(np.abs(combined_error(units, grid[None, :], amps[:, None]))))
    return (sys_worst + fw.quantiser_rad, math.nan,
            f"; plus the design's {names}, added linearly (worst {format_angle(sys_worst)}) to the undithered "
            "quantiser's worst case")


def _clipping_check(spec: Spec, fw: _Forward) -> CheckResult:
    """2. The largest input with noise headroom against the full scale."""
    fs = spec.full_scale_v
    peak = spec.front_end.gain * spec.amplitude.max + CLIP_SIGMAS * fw.per_sample_v
    ok = peak <= fs
    return CheckResult(
        "clipping", ok, peak, fs, _ratio_db(fs, peak), "V",
        f"largest input G A_max + {CLIP_SIGMAS:g} sigma noise = {format_quantity(peak, 'V')} "
        f"{'<=' if ok else '>'} full scale {format_quantity(fs, 'V')}"
        + ("" if ok else ": the ADC clips at the largest amplitude"))


def _linear_check(fw: _Forward) -> CheckResult:
    """4. The linear model (13) against the exact statistics."""
    return CheckResult(
        "linear_model", fw.linear_ok, 100 * fw.departure, 100 * LINEAR_TOLERANCE,
        _ratio_db(LINEAR_TOLERANCE, fw.departure), "%",
        f"exact std {format_angle(fw.std_exact_rad)}, rms {format_angle(fw.rms_exact_rad)} vs linear "
        f"{format_angle(fw.sigma_linear_rad)}: off by {100 * fw.departure:.3g} % "
        f"{'<=' if fw.linear_ok else '>'} {100 * LINEAR_TOLERANCE:g} %"
        + ("" if fw.linear_ok else "; the angle_error check uses the exact statistics"))


def _design_terms(spec, design):
    from .systematics import design_units

    try:
        return design_units(spec, design)
    except ValueError as exc:
        raise SpecError(str(exc), key="design") from None


def _term_checks(spec, design, bits) -> list:
    """One check per systematic term the design gives: its value against the spec's requirement."""
    from .systematics import _SHOWN, TERMS, allocate

    given = [t for t in TERMS if getattr(design, t) is not None]
    if not given:
        return []
    if not spec.target.accuracy:
        return _term_effects(spec, design)
    budget = allocate(spec, adc_bits=bits) if spec.systematics is not None else None
    rows = {r.name: r for r in budget.terms} if budget is not None else {}
    out = []
    for t in given:
        v = getattr(design, t)
        _, unit, per = _SHOWN[t]
        if unit in ("µV", "ns", "ps"):          # SI with an engineering prefix chosen per value
            unit, per = ("V" if unit == "µV" else "s"), 1.0
        if t == "offset":
            value = math.hypot(v.channel_1, v.channel_2)
            shown = f"hypot({format_quantity(v.channel_1, 'V')}, {format_quantity(v.channel_2, 'V')})"
        else:
            value = abs(v.effective)
            shown = (f"{v.value / per:.4g} {unit}" if v.calibrated_to is None else
                     f"{v.value / per:.4g} {unit} calibrated to {v.calibrated_to / per:.4g} {unit}")
        row = rows.get(t)
        if row is None:
            out.append(CheckResult(f"term_{t}", True, value / per, math.inf, math.inf, unit,
                                   f"{t} {shown}: not budgeted in the spec (no systematics.{t}); counted in "
                                   "angle_error"))
            continue
        ok = value <= row.requirement * (1 + 1e-12)
        req = row.requirement / per
        shown_v = format_quantity(value, unit) if per == 1.0 and unit in ("V", "s") else f"{value / per:.4g} {unit}"
        shown_r = format_quantity(row.requirement, unit) if per == 1.0 and unit in ("V", "s") else f"{req:.4g} {unit}"
        out.append(CheckResult(
            f"term_{t}", ok, value / per, req, _ratio_db(req, value / per), unit,
            f"{t} {shown_v} {'<=' if ok else '>'} its requirement {shown_r} "
            f"({100 * row.share_fraction:.1f} % of the systematic budget)"
            + (" (a residual after calibration)" if row.calibrated else "")))
    return out


def _term_effects(spec, design) -> list:
    """Under a pure noise target: each design term's angle error and scale-factor error, reported (passing)."""
    from .systematics import effects

    out = []
    kind = spec.target.noise_kind.replace("_", " ")
    for e in effects(spec, design=design):
        if e.random:
            what = f"random, counted in the {spec.target.noise_kind} check (worst RMS {format_angle(e.angle_error_rad)})"
        else:
            what = (f"not allocated against the {kind} target (a static angle error does not enter it): angle "
                    f"error up to {format_angle(e.angle_error_rad)} electrical, "
                    + (f"under rotation a scale-factor error up to {e.scale_factor * 1e6:.4g} ppm that averages "
                       "out over a turn" if e.scale_factor > 1e-9 * max(e.angle_error_rad, 1e-300) else
                       "the same at every angle (no scale-factor error)"))
        shown = (format_quantity(e.magnitude, "V" if e.unit == "µV" else "s") if e.unit in ("µV", "ns", "ps")
                 else f"{e.magnitude / e.per_unit:.4g} {e.unit}")
        unit, per = (("V" if e.unit == "µV" else "s"), 1.0) if e.unit in ("µV", "ns", "ps") else (e.unit, e.per_unit)
        out.append(CheckResult(f"term_{e.name}", True, e.magnitude / per, math.inf, math.inf, unit,
                               f"{e.name} {shown}: {what}"))
    return out
