"""The whole error budget: the systematic terms allocated, inverted and combined with the noise.

The target sigma* is shared between the random part (analog noise, ADC noise,
quantisation: :mod:`gyrocalc.budget`) and the systematic terms of
:mod:`gyrocalc.contributors` that the spec lists under ``systematics``:

- a fraction ``f`` of the target's *variance* (``systematics.share``, default
  :data:`DEFAULT_SHARE`) goes to the systematic terms, ``S* = sigma* sqrt(f)``, and the
  rest to the noise, ``R* = sigma* sqrt(1 - f)``. At any angle the total RMS error is
  ``sqrt((sum_i delta_i + b)^2 + v)`` with the terms' deterministic errors delta_i, the
  quantiser's bias b and the variance v. Where the chosen ADC is dithered (b = 0) this
  is at most ``sqrt(S*^2 + R*^2) = sigma*``. Where it is not, the quantiser's own error
  adds linearly, ``|S| + sqrt(b^2 + v)``, and the noise gets ``R* = sigma* - S*``
  (:func:`noise_target`).
- ``S*`` is split between the terms linearly (their worst cases add): a term's
  ``share`` is its fraction of ``S*``; the terms without one split the rest equally.
  Aperture jitter (random) takes its share as an RMS, which is on the safe side.
- Each term's requirement is its unit's inverse: the largest parameter magnitude whose
  worst case over every angle and amplitude stays within its share.

With a pure noise target (an angle noise density, Q, an Allan deviation, an angle random
walk or a rate noise density) nothing is allocated: a static angle error e(alpha) does
not enter an Allan deviation or an ARW (it cancels in the rate's differences while the
angle stands still). The terms are reported instead (:func:`effects`): each one's peak
angle error, and what it does under rotation: at a constant rate Omega the angle error
changes as e'(alpha) d alpha/dt, a scale-factor error de/dalpha that averages out over
a turn (the integral of e' over a period is zero); both are reported at their peaks.
An angle_error target beside a noise target is budgeted as alone (this module), and the
noise target is checked on the noise alone (:mod:`gyrocalc.point`: the tighter decides).

A term marked ``calibrated`` states the requirement on the residual after calibration
(gain and phase trimming); in a design block ``{value: ..., calibrated_to: ...}`` uses
the residual.

Pure: numbers in, frozen dataclasses out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import contributors as ct

__all__ = ["TERMS", "DEFAULT_SHARE", "TermRequirement", "TermEffect", "SystematicBudget", "window_of", "noise_share",
           "noise_target", "allocate", "effects", "unit_effect", "design_units", "injected", "combined_worst"]

#: the systematic terms in report order (spec keys under ``systematics``, design keys)
TERMS = ("gain_mismatch", "offset", "skew", "phase_error", "inl", "aperture_jitter")
#: default fraction of the target's variance reserved for the systematic terms listed
DEFAULT_SHARE = 0.5

#: term -> (what the requirement bounds, display unit, SI per display unit)
_SHOWN = {
    "gain_mismatch": ("|epsilon|, channel-1 gain / channel-2 gain - 1", "ppm", 1e-6),
    "offset": ("hypot(o1, o2), coherent offsets on the estimates at the ADC", "µV", 1e-6),
    "skew": ("|dt|, channel-to-channel sampling skew", "ns", 1e-9),
    "phase_error": ("|phi_e|, demodulation reference phase error", "mrad", 1e-3),
    "inl": ("peak INL (pure cubic, endpoint line) at the chosen resolution", "LSB", 1.0),
    "aperture_jitter": ("differential aperture jitter, rms", "ps", 1e-12),
}


@dataclass(frozen=True)
class TermRequirement:
    """One row of the requirements table.

    Attributes
    ----------
    name : str
        The term (:data:`TERMS`).
    bounds : str
        What the requirement bounds.
    requirement : float
        The largest allowed magnitude, SI (INL: peak LSB at the chosen bits; NaN when the
        bits are unknown; inf: the term cannot reach its share). [ratio, V, s, rad, LSB]
    unit : str
        Display unit; ``per_unit`` SI per display unit.
    share_fraction : float
        The term's fraction of the systematic budget S*. [-]
    share_rad : float
        Its share of the target as a worst-case angle error. [rad]
    calibrated : bool
        The requirement is on the residual after calibration.
    inl_c3_per_v2 : float or None
        For ``inl``: the cubic coefficient the requirement corresponds to. [1/V^2]
    """

    name: str
    bounds: str
    requirement: float
    unit: str
    per_unit: float
    share_fraction: float
    share_rad: float
    calibrated: bool
    inl_c3_per_v2: float | None = None


@dataclass(frozen=True)
class TermEffect:
    """What a systematic term does to the angle, where it is not allocated (a noise target).

    Attributes
    ----------
    name : str
        The term (:data:`TERMS`).
    magnitude : float
        The parameter the effect is evaluated at, SI (a design's value, or one display
        unit: 1 ppm, 1 µV, 1 ns, 1 mrad, 1 LSB, 1 ps). [ratio, V, s, rad, LSB]
    unit : str
        Display unit; ``per_unit`` SI per display unit.
    angle_error_rad : float
        Peak |e(alpha)| over every angle and amplitude A_min..A_max: a static angle error
        (aperture jitter: its worst RMS, a random term). [rad, electrical]
    scale_factor : float
        Peak |de/dalpha|: under a constant rate the term is a scale-factor error of this
        size at the worst angle, averaging to zero over a turn (NaN for aperture jitter,
        whose error is random). [-]
    random : bool
        The term is random (aperture jitter): it adds to the read-out's noise.
    """

    name: str
    magnitude: float
    unit: str
    per_unit: float
    angle_error_rad: float
    scale_factor: float
    random: bool = False


@dataclass(frozen=True)
class SystematicBudget:
    """The allocation of a spec's target between the noise and the systematic terms.

    Attributes
    ----------
    share : float
        f, the fraction of the target's variance for the systematic terms. [-]
    systematic_rad : float
        S* = sigma* sqrt(f): the systematic terms' total worst case. [rad]
    noise_rad : float
        The noise part's 1-sigma target (``R*``, see :func:`noise_target`). [rad]
    terms : tuple of TermRequirement
    not_budgeted : tuple of str
        The terms the spec does not list (not budgeted).
    worst_rad, rms_rad : float
        Worst case and RMS over the angle of the terms together at their requirements
        (all signs +), at A_min; the worst case over signs is at most S*. [rad]
    allocated : bool
        False for a pure noise target: nothing is allocated (``terms`` is empty) and
        ``effects`` reports each listed term.
    effects : tuple of TermEffect
        Each listed term's angle error and scale-factor error at one display unit.
    """

    share: float
    systematic_rad: float
    noise_rad: float
    terms: tuple
    not_budgeted: tuple
    worst_rad: float
    rms_rad: float
    allocated: bool = True
    effects: tuple = ()


def window_of(timing) -> ct.Window:
    """The demodulation window's sums for a :class:`gyrocalc.stages.demodulator.Timing`."""
    if timing.scheme == "sine":
        return ct.Window.sine(timing.samples_per_estimate, timing.frequency_ratio, timing.carrier_phase_rad)
    m = int(timing.samples_per_estimate)
    # the crest window's sums depend on M only through its parity
    return ct.Window.crest(m if m <= 4096 else 4096 + m % 2)


def _listed(spec) -> dict:
    sy = spec.systematics
    return {} if sy is None else {t: getattr(sy, t) for t in TERMS if getattr(sy, t) is not None}


def noise_share(f, dithered: bool = True):
    """The noise part's fraction of the 1-sigma target when the terms get a fraction ``f`` of
    its variance: sqrt(1 - f) where the ADC is dithered (quadrature), 1 - sqrt(f) where it is
    not (the quantiser's own error adds linearly). Vectorised. [-]"""
    f = np.asarray(f, dtype=float)
    return np.sqrt(1.0 - f) if dithered else 1.0 - np.sqrt(f)


def noise_target(spec, dithered: bool = True) -> float:
    """The noise part's 1-sigma target: sigma* :func:`noise_share` of an angle_error target
    (sigma* itself for a pure noise target, against which nothing is allocated). [rad]"""
    sig = spec.target_sigma_rad
    if not _listed(spec) or not spec.target.accuracy:
        return sig
    return sig * float(noise_share(spec.systematics.share, dithered))


def _unit(name, spec, window, magnitude=1.0):
    """The contributor unit of a term (parameter ``magnitude``) in the spec's read-out."""
    f0 = spec.sensor.frequency
    terms = _listed(spec)
    q = 0.0
    if "phase_error" in terms:
        q = terms["phase_error"].quadrature
    if name == "gain_mismatch":
        return ct.GainMismatch(magnitude)
    if name == "offset":
        return ct.Offset(magnitude, 0.0)
    if name in ("skew", "aperture_jitter") and f0 is None:
        raise ValueError(f"systematics.{name} needs sensor.frequency (the carrier)")
    if name == "skew":
        return ct.Skew(magnitude, f0, q, 0.0, window)
    if name == "phase_error":
        return ct.PhaseError(magnitude, q, window)
    if name == "inl":
        return ct.CubicINL(magnitude, window)
    if name == "aperture_jitter":
        return ct.ApertureJitter(magnitude, f0, window)
    raise ValueError(f"unknown term {name!r}")


def allocate(spec, *, adc_bits=None, dithered: bool = True) -> SystematicBudget:
    """The requirements table of a spec's systematic terms.

    Parameters
    ----------
    spec : gyrocalc.spec.Spec
    adc_bits : int, optional
        The chosen resolution, for the INL requirement in LSB.
    dithered : bool
        Whether the chosen ADC is dithered (the combination rule, :func:`noise_target`).

    Returns
    -------
    SystematicBudget
    """
    terms = _listed(spec)
    sig = spec.target_sigma_rad
    noise = noise_target(spec, dithered)
    if terms and not spec.target.accuracy:
        return SystematicBudget(0.0, 0.0, noise, (), tuple(t for t in TERMS if t not in terms), 0.0, 0.0,
                                allocated=False, effects=effects(spec, adc_bits=adc_bits))
    if not terms:
        return SystematicBudget(0.0, 0.0, noise, (), TERMS, 0.0, 0.0)
    f = spec.systematics.share
    s_star = sig * math.sqrt(f)
    explicit = {t: v.share for t, v in terms.items() if v.share is not None}
    rest = [t for t in terms if t not in explicit]
    left = max(1.0 - sum(explicit.values()), 0.0)
    fractions = {t: explicit.get(t, left / len(rest) if rest else 0.0) for t in terms}
    window = window_of(spec.timing)
    g = spec.front_end.gain
    a_min, a_max = g * spec.amplitude.min, g * spec.amplitude.max
    rows, units = [], []
    for t in TERMS:
        if t not in terms:
            continue
        share = fractions[t] * s_star
        unit = _unit(t, spec, window)
        req = float(unit.inverse(share, a_min, a_max)) if share > 0 else 0.0
        bounds, shown, per = _SHOWN[t]
        c3 = None
        if t == "inl":
            c3 = req
            req = (float(ct.inl_peak_lsb(c3, spec.full_scale_v, adc_bits - spec.adc.enob_loss))
                   if adc_bits is not None else math.nan)
        rows.append(TermRequirement(t, bounds, req, shown, per, fractions[t], share, terms[t].calibrated, c3))
        if share > 0 and math.isfinite(c3 if c3 is not None else req):
            units.append(unit.scaled(c3 if c3 is not None else req))
    summary = ct.over_angles(units, a_min) if units else None
    worst = float(summary.worst_rad[0]) if summary is not None else 0.0
    rms = float(summary.total_rms_rad[0]) if summary is not None else 0.0
    return SystematicBudget(f, s_star, noise, tuple(rows), tuple(t for t in TERMS if t not in terms), worst, rms)


def unit_effect(unit, amplitudes_v, n: int = 4096) -> tuple:
    """Peak |e(alpha)| and peak |de/dalpha| of a contributor unit over every angle and amplitude.

    The slope is the central difference on ``n`` uniform angles of the period (its
    relative error is below (2 pi / n)^2 / 6 for the terms' harmonics 1 to 4). A random
    unit's angle error is its worst RMS, sqrt(mean^2 + variance), and its slope NaN.

    Parameters
    ----------
    unit : contributor unit (:mod:`gyrocalc.contributors`)
    amplitudes_v : array_like
        Amplitudes at the ADC input. [V]
    n : int
        Angles in [0, 2 pi).

    Returns
    -------
    angle_error_rad, scale_factor : float
        [rad], [-]
    """
    amps = np.atleast_1d(np.asarray(amplitudes_v, dtype=float))[:, None]
    step = 2.0 * math.pi / n
    a = (np.arange(n) * step)[None, :]
    e = np.broadcast_to(unit.error(a, amps), (amps.shape[0], n))
    if unit.kind == "random":
        return float(np.sqrt(np.max(e * e + unit.variance(a, amps)))), math.nan
    slope = (np.roll(e, -1, axis=1) - np.roll(e, 1, axis=1)) / (2.0 * step)
    return float(np.max(np.abs(e))), float(np.max(np.abs(slope)))


def _amplitudes(spec) -> np.ndarray:
    g = spec.front_end.gain
    return g * np.geomspace(spec.amplitude.min, spec.amplitude.max, 9)


def effects(spec, *, adc_bits=None, design=None) -> tuple:
    """Each systematic term's angle error and scale-factor error (:class:`TermEffect`).

    Parameters
    ----------
    spec : gyrocalc.spec.Spec
    adc_bits : int, optional
        The resolution, for the INL in LSB (without it the INL is left out).
    design : gyrocalc.checks.Design, optional
        A design block: its terms at their (measured or calibrated residual) values;
        without it the terms the spec lists, each at one display unit.

    Returns
    -------
    tuple of TermEffect
    """
    amps = _amplitudes(spec)
    out = []
    if design is not None:
        for u in design_units(spec, design):
            v = getattr(design, u.name)
            mag = (math.hypot(v.channel_1, v.channel_2) if u.name == "offset" else abs(v.effective))
            err, sf = unit_effect(u, amps)
            _, shown, per = _SHOWN[u.name]
            out.append(TermEffect(u.name, mag, shown, per, err, sf, u.kind == "random"))
        return tuple(out)
    window = window_of(spec.timing)
    for t in _listed(spec):
        _, shown, per = _SHOWN[t]
        if t == "inl":
            if adc_bits is None:
                continue
            magnitude = float(ct.inl_c3_from_peak_lsb(per, spec.full_scale_v, adc_bits - spec.adc.enob_loss))
        else:
            magnitude = per
        u = _unit(t, spec, window, magnitude)
        err, sf = unit_effect(u, amps)
        out.append(TermEffect(t, per, shown, per, err, sf, u.kind == "random"))
    return tuple(out)


def design_units(spec, design) -> tuple:
    """The contributor units of a design block's measured (or calibrated residual) values."""
    window = window_of(spec.timing)
    f0 = spec.sensor.frequency
    out = []
    vals = {t: getattr(design, t, None) for t in TERMS}
    q = vals["phase_error"].quadrature if vals["phase_error"] is not None else 0.0
    phi = vals["phase_error"].effective if vals["phase_error"] is not None else 0.0
    for t, v in vals.items():
        if v is None:
            continue
        if t in ("skew", "aperture_jitter") and f0 is None:
            raise ValueError(f"design.{t} needs sensor.frequency (the carrier)")
        if t == "gain_mismatch":
            out.append(ct.GainMismatch(v.effective))
        elif t == "offset":
            out.append(ct.Offset(v.channel_1, v.channel_2))
        elif t == "skew":
            out.append(ct.Skew(v.effective, f0, q, phi, window))
        elif t == "phase_error":
            out.append(ct.PhaseError(phi, q, window))
        elif t == "inl":
            c3 = float(ct.inl_c3_from_peak_lsb(v.effective, spec.full_scale_v, design.adc_bits - spec.adc.enob_loss))
            out.append(ct.CubicINL(c3, window))
        elif t == "aperture_jitter":
            out.append(ct.ApertureJitter(v.effective, f0, window))
    return tuple(out)


def injected(spec, design, units):
    """The :class:`gyrocalc.readout.Systematics` that injects a design's terms into the samples.

    None when the design gives none. The INL's c3 is the one of ``units`` (its peak LSB at
    the design's resolution, :func:`design_units`).
    """
    if not units:
        return None
    from .readout import Systematics

    def eff(name):
        v = getattr(design, name)
        return 0.0 if v is None else v.effective

    t = spec.timing
    off = design.offset
    return Systematics(
        gain_mismatch=eff("gain_mismatch"),
        offset_v=(0.0, 0.0) if off is None else (off.channel_1, off.channel_2),
        skew_s=eff("skew"), phase_error_rad=eff("phase_error"),
        quadrature=0.0 if design.phase_error is None else design.phase_error.quadrature,
        inl_c3=next((u.c3_per_v2 for u in units if u.name == "inl"), 0.0),
        aperture_jitter_s=eff("aperture_jitter"), carrier_hz=spec.sensor.frequency,
        sample_rate_hz=t.sample_rate_hz if t.timed else None, carrier_phase_rad=t.carrier_phase_rad)


def combined_worst(units, amplitudes_v, noise_var, n=4096):
    """Worst case and RMS over angles of the systematic errors combined with a random part.

    Parameters
    ----------
    units : sequence of contributor units
    amplitudes_v : array_like
        Amplitudes at the ADC input to evaluate. [V]
    noise_var : callable
        ``noise_var(alpha, A)``: the random part's variance at the angles [rad^2].
    n : int
        Uniform angles in [0, 2 pi).

    Returns
    -------
    worst_rad, worst_angle_rad, rms_rad : float
        The largest ``sqrt((sum delta)^2 + var)`` over the angles and amplitudes, where,
        and the RMS over the angles at the amplitude of the worst case. [rad]
    """
    amps = np.atleast_1d(np.asarray(amplitudes_v, dtype=float))
    a = np.arange(n) * (2.0 * math.pi / n)
    e = ct.combined_error(units, a[None, :], amps[:, None]) if units else np.zeros((amps.size, n))
    v = ct.combined_variance(units, a[None, :], amps[:, None]) if units else 0.0
    tot2 = e * e + v + noise_var(a[None, :], amps[:, None])
    i, j = np.unravel_index(int(np.argmax(tot2)), tot2.shape)
    return float(np.sqrt(tot2[i, j])), float(a[j]), float(np.sqrt(np.mean(tot2[i])))
