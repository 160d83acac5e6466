"""The resolved design point: a spec (and swept values) read once into named arrays.

:func:`resolve` turns a :class:`~gyrocalc.spec.Spec`, and optionally arrays of swept
values that replace some of its keys, into a :class:`DesignPoint`: four small frozen
records of broadcastable numpy arrays, one per link of the read-out chain that the budget
needs,

- :class:`Target`: the allowed 1-sigma electrical-angle error (the noise's share of it
  where systematic terms are listed), its coverage factor and frame;
- :class:`Channels`: the amplitude range, the front-end gain, the analog noise of each
  channel's envelope estimate (the noise floor against its reference, the channel
  noise ratio c and the correlation r);
- :class:`Sampling`: the read-out timing (M, the noise gain g = sum w_k^2, the sine
  scheme's frequency ratio and carrier phase, the bandwidths and the sample rate);
- :class:`Converter`: the ADC's full scale, bits lost, own noise and architecture.

Everything downstream (the budget, the exact search, ``check``, ``sweep`` and
``simulate``'s prediction) takes the record, so the spec's rules (electrical target,
default full scale, noise reference, timing) are applied in one place.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Target", "Channels", "Sampling", "Converter", "DesignPoint", "resolve", "design_point", "noise_factor",
           "TIMING_KEYS"]


def _f(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


@dataclass(frozen=True)
class Target:
    """What the angle error must meet.

    Attributes
    ----------
    sigma_rad : ndarray
        Allowed 1-sigma electrical-angle error sigma* of the noise (its share of an
        angle_error target where systematic terms are listed; a noise target whole;
        the tighter of the two where both are given). [rad]
    level_k : ndarray
        Coverage factor k of the target's level (the achieved error is stated at it). [-]
    frame : str
        The frame the target was given in: ``electrical``, ``rotation`` or ``gyro``.
    """

    sigma_rad: np.ndarray
    level_k: np.ndarray
    frame: str = "electrical"


@dataclass(frozen=True)
class Channels:
    """The two channels' signal and analog noise, at the input stage and the ADC.

    Attributes
    ----------
    amplitude_min_v, amplitude_max_v : ndarray
        Envelope amplitude range at the input stage, A_min and A_max. [V]
    gain : ndarray
        Front-end gain G from pick-off to ADC input. [V/V]
    noise_floor_db : ndarray
        Analog noise of channel 1's envelope estimate against ``reference_v``. [dB]
    reference_v : ndarray
        The voltage 0 dB of noise floor means, at the ADC input. [V]
    correlation : ndarray
        Correlation r of the two channels' analog noise. [-]
    noise_ratio : ndarray
        c = s2 / s1 of the analog noise. [-]
    reference_scales_with_amplitude : bool
        True when the noise reference is the minimum amplitude.
    """

    amplitude_min_v: np.ndarray
    amplitude_max_v: np.ndarray
    gain: np.ndarray
    noise_floor_db: np.ndarray
    reference_v: np.ndarray
    correlation: np.ndarray
    noise_ratio: np.ndarray
    reference_scales_with_amplitude: bool = False

    @property
    def noise_v(self) -> np.ndarray:
        """Analog noise n of channel 1's envelope estimate at the ADC (channel 2: c n). [V rms]"""
        return self.reference_v * 10.0 ** (self.noise_floor_db / 20.0)

    @property
    def amplitude_min_adc_v(self) -> np.ndarray:
        """G A_min, the smallest envelope at the ADC input. [V]"""
        return self.gain * self.amplitude_min_v

    @property
    def amplitude_max_adc_v(self) -> np.ndarray:
        """G A_max, the largest envelope at the ADC input. [V]"""
        return self.gain * self.amplitude_max_v

    @property
    def eigen_max(self) -> np.ndarray:
        """lambda_max(R), R = [[1, r c], [r c, c^2]]: the worst direction's noise share. [-]"""
        from .errormodel import noise_eigen_max

        return noise_eigen_max(1.0, self.noise_ratio, self.correlation)


@dataclass(frozen=True)
class Sampling:
    """The read-out timing (:class:`gyrocalc.stages.demodulator.Timing` as arrays).

    Attributes
    ----------
    samples_per_estimate : ndarray
        Samples M per envelope estimate. [-]
    noise_gain : ndarray
        g = sum w_k^2 of the demodulation (1/M crest). [-]
    frequency_ratio, carrier_phase_rad : ndarray
        f0/f_s [-] and the carrier phase [rad] of the sine scheme; NaN ratio: crest.
    density_bandwidth_hz : ndarray
        B_d: a white density e gives the estimate e sqrt(B_d); NaN without timing. [Hz]
    sample_rate_hz : ndarray
        f_s; NaN where not known. [Hz]
    bandwidth_hz : ndarray
        The front end's noise bandwidth (the sensitivity density without timing); NaN: none. [Hz]
    """

    samples_per_estimate: np.ndarray
    noise_gain: np.ndarray
    frequency_ratio: np.ndarray
    carrier_phase_rad: np.ndarray
    density_bandwidth_hz: np.ndarray
    sample_rate_hz: np.ndarray
    bandwidth_hz: np.ndarray


@dataclass(frozen=True)
class Converter:
    """The ADC beside its resolution (the resolution is what the budget searches).

    Attributes
    ----------
    full_scale_v : ndarray
        Peak input FS of the bipolar ADC. [V]
    enob_loss : ndarray
        Bits lost to non-idealities. [bit]
    noise_v, noise_lsb, snr_db : ndarray
        The ADC's own per-sample noise: fixed [V rms] (from a density), in LSB of the
        resolution [LSB rms], or from a datasheet SNR [dB] (NaN: none).
    architecture : str
        The converter model: ``ideal`` (a uniform mid-tread quantiser).
    """

    full_scale_v: np.ndarray
    enob_loss: np.ndarray
    noise_v: np.ndarray
    noise_lsb: np.ndarray
    snr_db: np.ndarray
    architecture: str = "ideal"


@dataclass(frozen=True)
class DesignPoint:
    """A design point (or an array of them) resolved from a spec: every field broadcasts."""

    target: Target
    channels: Channels
    sampling: Sampling
    converter: Converter

    @property
    def shape(self) -> tuple:
        """The broadcast shape of the arrays the budget depends on."""
        ch, sa, cv = self.channels, self.sampling, self.converter
        return np.broadcast_shapes(*(np.shape(x) for x in (
            self.target.sigma_rad, ch.amplitude_min_v, ch.amplitude_max_v, ch.noise_ratio, ch.correlation,
            cv.full_scale_v, cv.enob_loss, sa.samples_per_estimate, ch.noise_floor_db, ch.reference_v, ch.gain,
            sa.noise_gain, sa.frequency_ratio, sa.carrier_phase_rad, cv.noise_v, cv.noise_lsb, cv.snr_db)))

    @property
    def sample_noise_v(self) -> np.ndarray:
        """Per-sample analog noise of channel 1 at the ADC, n / sqrt(g). [V rms]"""
        return self.channels.noise_v * np.sqrt(1.0 / self.sampling.noise_gain)

    def keywords(self) -> dict:
        """The point as the keyword arguments of :func:`gyrocalc.budget.budget_arrays`."""
        t, ch, sa, cv = self.target, self.channels, self.sampling, self.converter
        return dict(
            sigma_target_rad=t.sigma_rad, amplitude_min_v=ch.amplitude_min_v, amplitude_max_v=ch.amplitude_max_v,
            noise_floor_db=ch.noise_floor_db, reference_v=ch.reference_v, noise_gain=sa.noise_gain,
            frequency_ratio=sa.frequency_ratio, carrier_phase_rad=sa.carrier_phase_rad,
            density_bandwidth_hz=sa.density_bandwidth_hz, sample_rate_hz=sa.sample_rate_hz,
            adc_noise_v=cv.noise_v, adc_noise_lsb=cv.noise_lsb, adc_snr_db=cv.snr_db,
            correlation=ch.correlation, channel_noise_ratio=ch.noise_ratio, full_scale_v=cv.full_scale_v,
            enob_loss=cv.enob_loss, samples_per_estimate=sa.samples_per_estimate, gain=ch.gain,
            bandwidth_hz=sa.bandwidth_hz, level_k=t.level_k,
            reference_scales_with_amplitude=ch.reference_scales_with_amplitude,
        )


def design_point(*, sigma_target_rad, amplitude_min_v, amplitude_max_v=None, noise_floor_db, reference_v,
                 correlation, channel_noise_ratio=1.0, full_scale_v, enob_loss=0.0, samples_per_estimate=1,
                 gain=1.0, bandwidth_hz=np.nan, level_k=1.0, reference_scales_with_amplitude=False,
                 noise_gain=None, frequency_ratio=np.nan, carrier_phase_rad=0.0, adc_noise_v=0.0,
                 adc_noise_lsb=0.0, adc_snr_db=np.nan, density_bandwidth_hz=np.nan, sample_rate_hz=np.nan,
                 frame="electrical") -> DesignPoint:
    """A :class:`DesignPoint` from plain arrays (the parameters of :func:`gyrocalc.budget.budget_arrays`).

    ``amplitude_max_v`` defaults to ``amplitude_min_v`` and ``noise_gain`` to 1/M (the
    crest scheme); every other parameter is described at :func:`~gyrocalc.budget.budget_arrays`.
    """
    if noise_gain is None:
        noise_gain = 1.0 / _f(samples_per_estimate)
    return DesignPoint(
        Target(_f(sigma_target_rad), _f(level_k), frame),
        Channels(_f(amplitude_min_v), _f(amplitude_min_v if amplitude_max_v is None else amplitude_max_v), _f(gain),
                 _f(noise_floor_db), _f(reference_v), _f(correlation), _f(channel_noise_ratio),
                 bool(reference_scales_with_amplitude)),
        Sampling(_f(samples_per_estimate), _f(noise_gain), _f(frequency_ratio), _f(carrier_phase_rad),
                 _f(density_bandwidth_hz), _f(sample_rate_hz), _f(bandwidth_hz)),
        Converter(_f(full_scale_v), _f(enob_loss), _f(adc_noise_v), _f(adc_noise_lsb), _f(adc_snr_db)),
    )


class _Swept:
    """A spec key's value: the swept array where ``values`` has it, else the spec's."""

    def __init__(self, values: dict):
        self.values = values

    def __call__(self, key, default):
        return np.asarray(self.values[key], dtype=float) if key in self.values else default


def resolve(spec, values: dict | None = None, *, dithered: bool = True) -> DesignPoint:
    """The design point of a spec, with swept ``values`` in place of some of its keys.

    Parameters
    ----------
    spec : gyrocalc.spec.Spec
        A validated spec.
    values : dict, optional
        Arrays of values that replace spec keys (dotted names, SI units), as a sweep
        gives them; the derived quantities (electrical target, default full scale, noise
        reference, timing) follow them with the rules of :class:`~gyrocalc.spec.Spec`.
    dithered : bool
        With systematic terms listed, the noise's share of the target in quadrature
        (True) or linearly (False, an undithered ADC: :mod:`gyrocalc.systematics`).

    Returns
    -------
    DesignPoint
        Arrays broadcasting over the swept values (0-d without any).
    """
    values = values or {}
    get = _Swept(values)
    timing = _timing_arrays(spec, values)
    channels = _channels(spec, get, timing)
    return DesignPoint(_target(spec, get, timing, dithered), channels,
                       Sampling(*(_f(timing[n]) for n in _TIMING_NAMES[:-1]),
                                _f(get("front_end.bandwidth", np.nan if spec.front_end.bandwidth is None
                                       else spec.front_end.bandwidth))),
                       _converter(spec, get, timing, _full_scale(spec, get)))


def _full_scale(spec, get):
    """The ADC full scale at the swept gain and amplitude (the spec's default rule). [V]"""
    from .spec import full_scale

    return full_scale(get("adc.full_scale", spec.adc.full_scale), get("front_end.gain", spec.front_end.gain),
                      get("amplitude.max", spec.amplitude.max))


def _target(spec, get, timing, dithered) -> Target:
    """The 1-sigma electrical target of the noise: the spec's target in its frame, converted.

    An angle_error target gives the noise its share (with systematic terms listed); a
    noise target gives the noise all of itself (a static angle error does not enter an
    Allan deviation or an ARW); with both, the tighter of the two decides.
    """
    from .spec import electrical_target

    def electrical(per_estimate):
        return electrical_target(per_estimate, spec.target.angle, get("sensor.mode_number", spec.sensor.mode_number),
                                 get("sensor.angular_gain", spec.sensor.angular_gain))

    accuracy, noise = _target_arrays(spec, get.values, timing["estimate_rate_hz"])
    sigma = None
    if accuracy is not None:
        # with systematic terms listed the noise gets its share of the accuracy target only
        sigma = electrical(accuracy) / spec.target.level.k * noise_factor(
            spec, dithered, get.values.get("systematics.share"), accuracy_only=True)
    if noise is not None:
        sigma = electrical(noise) if sigma is None else np.minimum(sigma, electrical(noise))
    return Target(_f(sigma), _f(spec.target.level.k), spec.target.angle)


def _channels(spec, get, timing) -> Channels:
    """Amplitudes, gain and the analog noise (a floor, or a density over the timing's bandwidth)."""
    from .spec import reference

    amin = get("amplitude.min", spec.amplitude.min)
    amax = get("amplitude.max", spec.amplitude.max)
    g = get("front_end.gain", spec.front_end.gain)
    ref = reference(spec.noise_reference, _full_scale(spec, get), g, amin, amax)
    values = get.values
    if "front_end.noise_density" in values or (spec.front_end.noise_density is not None
                                               and "noise_floor" not in values):
        density = get("front_end.noise_density", spec.front_end.noise_density)
        with np.errstate(divide="ignore"):
            nf = 20.0 * np.log10(g * density * np.sqrt(timing["density_bandwidth_hz"]) / ref)
    else:
        nf = get("noise_floor", np.asarray(spec.noise_floor, dtype=float))
    return Channels(_f(amin), _f(amax), _f(g), _f(nf), _f(ref), _f(get("correlation", spec.correlation)),
                    _f(get("channel_noise_ratio", spec.channel_noise_ratio)),
                    spec.noise_reference == "min_amplitude")


def _converter(spec, get, timing, fs) -> Converter:
    """The ADC's full scale, bits lost and own noise (a density over the sample rate, LSB, or an SNR)."""
    from .stages.converter import adc_noise_from_density

    adc_snr = get("adc.snr", np.nan if spec.adc.snr is None else spec.adc.snr)
    nsd = get("adc.noise_density", np.nan if spec.adc.noise_density is None else spec.adc.noise_density)
    adc_v = np.where(np.isfinite(nsd), adc_noise_from_density(np.nan_to_num(nsd), fs, timing["sample_rate_hz"]), 0.0)
    trans = get("adc.transition_noise", 0.0 if spec.adc.transition_noise is None else spec.adc.transition_noise)
    return Converter(_f(fs), _f(get("adc.enob_loss", spec.adc.enob_loss)), _f(adc_v), _f(trans), _f(adc_snr))


def noise_factor(spec, dithered: bool, share=None, *, accuracy_only: bool = False):
    """The noise part's 1-sigma target over ``spec.target_sigma_rad``.

    With an angle_error target: its share (1 without systematic terms; ``share`` (array)
    replaces ``systematics.share`` in a sweep). A pure noise target: 1 (the systematic
    terms are not allocated against it). An angle_error beside a noise target: the
    smaller of the share and the noise target over ``target_sigma_rad`` (the tighter
    decides), unless ``accuracy_only``.
    """
    if spec.systematics is None or not spec.target.accuracy:
        factor = 1.0
    else:
        from .systematics import noise_share

        factor = noise_share(spec.systematics.share if share is None else share, dithered)
    if accuracy_only or not spec.target.accuracy or spec.target.noise_kind is None:
        return factor
    return np.minimum(factor, spec.noise_target_electrical_rad / spec.target_sigma_rad)


#: the spec keys that set the read-out timing, as (key, resolve_timing keyword, spec attribute)
TIMING_KEYS = (
    ("adc.samples_per_estimate", "samples_per_estimate", ("adc", "samples_per_estimate")),
    ("sensor.frequency", "carrier_hz", ("sensor", "frequency")),
    ("adc.sample_rate", "sample_rate_hz", ("adc", "sample_rate")),
    ("readout.bandwidth", "bandwidth_hz", ("readout", "bandwidth")),
    ("readout.estimate_rate", "estimate_rate_hz", ("readout", "estimate_rate")),
    ("readout.carrier_phase", "carrier_phase_rad", ("readout", "carrier_phase")),
)

_TIMING_NAMES = ("samples_per_estimate", "noise_gain", "frequency_ratio", "carrier_phase_rad", "density_bandwidth_hz",
                 "sample_rate_hz", "estimate_rate_hz")


def _timing_arrays(spec, values: dict) -> dict:
    """The :class:`gyrocalc.stages.demodulator.Timing` fields as arrays over swept timing keys."""
    swept = [(k, kw, attr) for k, kw, attr in TIMING_KEYS if k in values]
    if not swept:
        return {n: np.asarray(getattr(spec.timing, n), dtype=float) for n in _TIMING_NAMES}
    arrays = np.broadcast_arrays(*(np.asarray(values[k], dtype=float) for k, _, _ in swept))
    shape = arrays[0].shape
    rows = np.stack([a.ravel() for a in arrays], axis=1)
    uniq, inverse = np.unique(rows, axis=0, return_inverse=True)
    fixed = {kw: getattr(getattr(spec, a0), a1) for k, kw, (a0, a1) in TIMING_KEYS if k not in values}
    if "samples_per_estimate" in fixed and any(k != "readout.carrier_phase" for k, _, _ in swept):
        fixed["samples_per_estimate"] = None      # implied by the rates that are swept
    table = np.empty((uniq.shape[0], len(_TIMING_NAMES)))
    for u, row in enumerate(uniq):
        kw = dict(fixed, **{kwn: (int(v) if kwn == "samples_per_estimate" else float(v))
                            for (_, kwn, _), v in zip(swept, row)})
        table[u] = _timing_row(spec, kw)
    out = table[np.ravel(inverse)]
    return {n: out[:, j].reshape(shape) for j, n in enumerate(_TIMING_NAMES)}


def _timing_row(spec, kw: dict) -> list:
    """One swept combination's timing fields (a SpecError where they conflict)."""
    from .stages.demodulator import ChainError, resolve_timing

    try:
        t = resolve_timing(demodulation=spec.readout.demodulation, **kw)
    except ChainError as exc:
        from .errors import SpecError

        raise SpecError(f"the swept values give an inconsistent read-out: {exc}", key=exc.key) from None
    return [getattr(t, n) for n in _TIMING_NAMES]


def _target_arrays(spec, values: dict, estimate_rate_hz):
    """The accuracy target and the noise target per estimate (in their frame) as arrays over
    swept target keys, each None where the spec does not give it. [rad]"""
    from .gyro import target_sigma

    t = spec.target
    accuracy = (np.asarray(values.get("target.angle_error", t.angle_error), dtype=float) if t.accuracy
                or t.noise_kind is None else None)
    kind = t.noise_kind
    if kind is None:
        return accuracy, None
    if kind == "allan_deviation":
        v = values.get("target.allan_deviation.value", t.allan_deviation.value)
        tau = values.get("target.allan_deviation.tau", t.allan_deviation.tau)
        noise = target_sigma(kind, v, estimate_rate_hz=estimate_rate_hz, tau_s=tau)
    else:
        noise = target_sigma(kind, values.get("target." + kind, getattr(t, kind)), estimate_rate_hz=estimate_rate_hz,
                             tau_min_s=values.get("target.tau_min", t.tau_min_s))
    return accuracy, np.asarray(noise, dtype=float)
