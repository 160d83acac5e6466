"""Sample-by-sample simulation of the two-channel read-out chain.

Pure core module: numbers and numpy arrays in, frozen dataclasses out.  No
printing, no I/O.  Every random number comes from
``numpy.random.default_rng(seed)``, so the same inputs and the same seed give
bit-identical results.

Each pick-off channel's carrier is sampled, noise is added, the samples go
through a real N-bit quantiser and are demodulated into envelope estimates
``U_hat_1``, ``U_hat_2``; the angle is ``atan2(U_hat_1, U_hat_2)``.  The exact
statistics of the same chain are in :mod:`gyrocalc.quantiser`.

:func:`simulate_readout` checks its inputs and resolves them into the records of the
stages of :mod:`gyrocalc.stages` (sensor, front end, converter, demodulator, estimator);
:func:`_run_chain` then passes every batch down the chain, each stage's ``apply`` in
turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ._arrays import _check_int, _readonly
from .stages._samples import Buffers, Samples
from .stages.converter import Converter, SampleInstants
from .stages.demodulator import Demodulator
from .stages.estimator import ErrorStatistics, Estimator
from .stages.front_end import FrontEnd, Terms
from .stages.sensor import Sensor

__all__ = ["SimulationResult", "Systematics", "simulate_readout"]


@dataclass(frozen=True)
class Systematics:
    """Deterministic (and timing-jitter) imperfections injected by :func:`simulate_readout`.

    The first-order angle errors they cause are derived in :mod:`gyrocalc.contributors`;
    this is the sample-by-sample model those formulas are checked against. All default
    to none.

    Attributes
    ----------
    gain_mismatch : float
        epsilon: channel 1's signal gain relative to channel 2's, minus 1. Sample k of
        channel 1 carries ``(1 + epsilon)`` times its signal (the noise is as given, at
        the ADC). [-]
    offset_v : (float, float)
        Coherent offsets (o1, o2): carrier-synchronous pick-ups in phase with the
        demodulation reference, ``o_i c_k`` added to the samples, so the envelope
        estimates move by ``o_i`` (times ``sum w c``). [V]
    dc_offset_v : (float, float)
        DC offsets (d1, d2) at the ADC input, ``d_i`` added to every sample: the
        estimates move by ``d_i sum_k w_k`` (zero for the crest scheme with M even and
        for the sine scheme over whole carrier periods). [V]
    skew_s : float
        dt: channel 1 is sampled dt later than channel 2 (its signal phase at sample k
        is ``theta_k + 2 pi f0 dt``). Needs ``carrier_hz``. [s]
    phase_error_rad : float
        phi_e: the wave's carrier phase leads the demodulation reference's by phi_e on
        both channels (signal ``U_i cos(theta_k + phi_e) + Q_i sin(theta_k + phi_e)``
        while the weights assume ``cos theta_k``). [rad]
    quadrature : float
        q: the quadrature standing wave's amplitude over A. The quadrature wave stands
        at 90 degrees of electrical angle from the main wave, in time quadrature:
        channel 1 carries ``Q1 sin(theta)`` with ``Q1 = q A cos(alpha)``, channel 2
        ``Q2 = -q A sin(alpha)``. [-]
    inl_c3 : float
        c3 of a cubic ADC transfer ``y = x + c3 x^3`` (x in V at the ADC input, noise
        included), applied to both channels before the quantiser. [1/V^2]
    aperture_jitter_s : float
        Differential aperture jitter: channel 1's sampling instant moves by an
        independent Gaussian ``j_k`` of this standard deviation at every sample (a
        jitter common to both channels cancels in the ratio and is not modelled). [s rms]
    carrier_hz : float, optional
        f0, needed for skew and jitter (and, with ``sample_rate_hz``, to rebuild the
        sample phases of a sine scheme). [Hz]
    sample_rate_hz : float, optional
        f_s: with ``carrier_hz`` the sine scheme's ``theta_k = 2 pi (f0/f_s) k + phi``;
        for the default crest scheme it must be 2 f0 (or is implied). [Hz]
    carrier_phase_rad : float
        phi of the sine scheme's phases (the ``carrier_phase_rad`` given to
        :func:`gyrocalc.stages.demodulator.sine_phases`); the crest default takes
        ``simulate_readout``'s own ``carrier_phase_rad``. [rad]
    """

    gain_mismatch: float = 0.0
    offset_v: tuple = (0.0, 0.0)
    dc_offset_v: tuple = (0.0, 0.0)
    skew_s: float = 0.0
    phase_error_rad: float = 0.0
    quadrature: float = 0.0
    inl_c3: float = 0.0
    aperture_jitter_s: float = 0.0
    carrier_hz: float | None = None
    sample_rate_hz: float | None = None
    carrier_phase_rad: float = 0.0

    @property
    def needs_instants(self) -> bool:
        """True when the sample phases theta_k (not only c_k) enter."""
        return bool(self.skew_s or self.phase_error_rad or self.quadrature or self.aperture_jitter_s)


def _resolve_systematics(sysm, c_k, m_s, crest_phase):
    """Check a :class:`Systematics` against the scheme; the sample phases theta_k [rad].

    ``c_k`` is the scheme's signal value per unit envelope; ``crest_phase`` the crest
    default's carrier phase, or None when phases were given. Returns
    ``(systematics, theta, omega0)`` with theta None when it is not needed and cannot be
    built; omega0 = 2 pi f0 or NaN.
    """
    if isinstance(sysm, dict):
        sysm = Systematics(**sysm)
    if not isinstance(sysm, Systematics):
        raise TypeError("systematics must be a gyrocalc.readout.Systematics or a mapping of its fields")
    vals = [sysm.gain_mismatch, *sysm.offset_v, *sysm.dc_offset_v, sysm.skew_s, sysm.phase_error_rad,
            sysm.quadrature, sysm.inl_c3, sysm.aperture_jitter_s, sysm.carrier_phase_rad]
    if len(sysm.offset_v) != 2 or len(sysm.dc_offset_v) != 2:
        raise ValueError("offset_v and dc_offset_v are pairs (channel 1, channel 2)")
    if not all(math.isfinite(float(v)) for v in vals):
        raise ValueError("systematics must be finite")
    if sysm.aperture_jitter_s < 0:
        raise ValueError("aperture_jitter_s is a standard deviation: >= 0")
    if not sysm.gain_mismatch > -1.0:
        raise ValueError("gain_mismatch must be > -1")
    f0, fs = sysm.carrier_hz, sysm.sample_rate_hz
    for name, v in (("carrier_hz", f0), ("sample_rate_hz", fs)):
        if v is not None and not (float(v) > 0 and math.isfinite(float(v))):
            raise ValueError(f"systematics.{name} must be finite and > 0")
    if (sysm.skew_s or sysm.aperture_jitter_s) and f0 is None:
        raise ValueError("skew_s and aperture_jitter_s need systematics.carrier_hz")
    omega0 = 2.0 * math.pi * float(f0) if f0 is not None else math.nan
    k = np.arange(m_s, dtype=float)
    if crest_phase is not None:
        if f0 is not None and fs is not None and not math.isclose(fs, 2.0 * f0, rel_tol=1e-9):
            raise ValueError("the crest scheme samples at 2 f0: systematics.sample_rate_hz must be 2 carrier_hz")
        if sysm.carrier_phase_rad != 0.0:
            raise ValueError("for the crest default the carrier phase is simulate_readout's carrier_phase_rad")
        return sysm, math.pi * k + crest_phase, omega0
    if f0 is None or fs is None:
        if sysm.needs_instants:
            raise ValueError("with phases given, skew, phase error, quadrature and jitter need "
                             "systematics.carrier_hz and sample_rate_hz (and carrier_phase_rad) to rebuild "
                             "the sample phases")
        return sysm, None, omega0
    theta = 2.0 * math.pi * np.mod(float(f0) / float(fs) * k, 1.0) + float(sysm.carrier_phase_rad)
    if not np.max(np.abs(np.cos(theta) - c_k)) <= 1e-9:
        raise ValueError("systematics' carrier_hz, sample_rate_hz and carrier_phase_rad do not give the "
                         "phases' signal values c_k")
    return sysm, theta, omega0


@dataclass(frozen=True)
class SimulationResult:
    """Result of :func:`simulate_readout` (arrays are read-only).

    Attributes
    ----------
    amplitude_v : numpy.ndarray
        ``(n_amp,)`` envelope amplitudes ``A`` simulated, at the ADC input [V].
    angle_rad : numpy.ndarray
        ``(n_ang,)`` true electrical angles [rad].
    mean_rad, std_rad, rms_rad : numpy.ndarray
        ``(n_amp, n_ang)`` mean, standard deviation (``ddof=1``) and rms of
        the wrapped angle error over the trials [rad].
    rms_se_rad : numpy.ndarray
        ``(n_amp, n_ang)`` standard error of ``rms_rad`` (from the spread of the
        squared errors) [rad].
    worst_rms_rad : float
        Maximum of ``rms_rad`` over the grid [rad]. A maximum over noisy estimates is
        biased upward; to estimate the worst angle's RMS, pick the angle by other
        means (the exact prediction) and read ``rms_rad`` there.
    rms_over_angles_rad : numpy.ndarray
        ``(n_amp,)`` ``sqrt(mean over angles of rms_rad**2)`` [rad].
    clipped_fraction : float
        Fraction of all ADC samples (both channels) for which the quantiser
        saturated [1].
    trials : int
        Independent estimates per grid point.
    est_mean_v : numpy.ndarray
        ``(2, n_amp, n_ang)`` mean over the trials of the envelope estimates
        ``U_hat_1`` (index 0) and ``U_hat_2`` (index 1) [V].
    est_var_v : numpy.ndarray
        ``(2, n_amp, n_ang)`` their variance over the trials (``ddof=1``) [V^2].
    """

    amplitude_v: np.ndarray
    angle_rad: np.ndarray
    mean_rad: np.ndarray
    std_rad: np.ndarray
    rms_rad: np.ndarray
    rms_se_rad: np.ndarray
    worst_rms_rad: float
    rms_over_angles_rad: np.ndarray
    clipped_fraction: float
    trials: int
    est_mean_v: np.ndarray
    est_var_v: np.ndarray


def _check_phases(phases, samples_per_estimate):
    """``(c, w)`` as float arrays of one length M, and M."""
    try:
        c, w = phases
    except (TypeError, ValueError):
        raise ValueError("phases must be a pair (c, w) of 1-D arrays, as gyrocalc.stages.demodulator returns") from None
    c = np.asarray(c, dtype=float)
    w = np.asarray(w, dtype=float)
    if c.ndim != 1 or c.shape != w.shape or c.size == 0:
        raise ValueError("phases (c, w) must be 1-D arrays of the same non-zero length")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(w))):
        raise ValueError("phases (c, w) must be finite")
    if not np.any(w != 0.0):
        raise ValueError("the demodulation weights w are all zero")
    m = c.size
    if samples_per_estimate is not None and _check_int("samples_per_estimate", samples_per_estimate, 1) != m:
        raise ValueError(f"samples_per_estimate = {samples_per_estimate} differs from the {m} samples of phases")
    return c, w, m


def _check_noise(name, value):
    value = float(value)
    if not (value >= 0 and math.isfinite(value)):
        raise ValueError(f"{name} must be finite and >= 0")
    return value


def simulate_readout(
    amplitude_v,
    angles_rad,
    *,
    noise_v=None,
    correlation,
    channel_noise_ratio=1.0,
    adc_bits,
    full_scale_v,
    enob_loss=0.0,
    samples_per_estimate=None,
    trials=1000,
    seed=0,
    carrier_phase_rad=0.0,
    phases=None,
    sample_noise_v=None,
    adc_noise_v=0.0,
    systematics: Systematics | dict | None = None,
    progress: Callable[[int, int], object] | None = None,
    chunk=2**20,
) -> SimulationResult:
    """Sample-by-sample simulation of the two-channel ADC read-out.

    Parameters
    ----------
    amplitude_v : float or array_like
        Envelope amplitude(s) ``A`` at the ADC input [V], 1-D.
    angles_rad : float or array_like
        True electrical angle(s) ``alpha`` [rad], 1-D.
    noise_v : float, optional
        Analog noise standard deviation on the channel-1 envelope *estimate*
        (after demodulating the ``M`` samples), the tool's noise floor [V].
        The per-sample noise is ``noise_v / sqrt(g)`` with the noise gain
        ``g = sum_k w_k^2`` (:func:`gyrocalc.stages.demodulator.noise_gain`): ``noise_v sqrt(M)``
        for the crest scheme.  Give exactly one of ``noise_v`` and
        ``sample_noise_v``.
    correlation : float
        Correlation ``r`` between the analog noises of the two channels at
        the same sample instant, ``|r| < 1`` [1].
    channel_noise_ratio : float, optional
        Channel-2 / channel-1 analog noise ratio ``c`` [1].
    adc_bits : int
        ADC resolution ``N`` [bit].
    full_scale_v : float
        Bipolar full scale ``FS``; the ADC spans ``-FS .. +FS`` [V].
    enob_loss : float, optional
        Bits lost to non-idealities: the quantiser is that of the effective
        resolution ``N - enob_loss``, LSB = 2 FS / 2^(N - enob_loss) [bit].
    samples_per_estimate : int, optional
        Number ``M`` of ADC samples per channel demodulated into one estimate;
        1 by default, and the length of ``phases`` when they are given (a
        different value is an error).
    trials : int, optional
        Independent estimates per (amplitude, angle) grid point (``>= 2``).
    seed : int, optional
        Seed for ``numpy.random.default_rng``.
    carrier_phase_rad : float, optional
        For the default crest scheme only: deterministic offset [rad] of the
        sampling instants from the carrier crests.  It scales both signal
        samples by ``cos(carrier_phase_rad)`` (equal on both channels, so it
        only lowers the SNR); 0 is the modelled crest sampling.  With
        ``phases`` given the carrier phase is already in them (the
        ``carrier_phase_rad`` of :func:`gyrocalc.stages.demodulator.sine_phases`), and a
        non-zero value here is an error.
    phases : (c, w), optional
        The demodulation scheme from :mod:`gyrocalc.stages.demodulator`: the signal value
        ``c_k`` per unit envelope at each of the M sampling instants and the
        demodulation weight ``w_k`` [1].  Default ``crest_phases(M)``.
    sample_noise_v : float, optional
        Per-sample analog noise standard deviation of channel 1 [V] (channel 2:
        ``c`` times it), instead of ``noise_v``.
    adc_noise_v : float, optional
        Per-sample Gaussian ADC noise (thermal and transition noise) standard
        deviation [V], added before the quantiser, independent between the
        channels and between samples.  Default 0.
    systematics : Systematics or mapping, optional
        Deterministic imperfections (gain mismatch, coherent and DC offsets, skew,
        demodulation phase error with a quadrature wave, cubic INL) and differential
        aperture jitter; see :class:`Systematics` and the Notes.  None (the default)
        leaves the simulation, and its random stream, exactly as without it.
    progress : callable, optional
        ``progress(done, total)`` called after every chunk with the number
        of estimates completed and the total ``n_amp * n_ang * trials``.
    chunk : int, optional
        Maximum number of samples per channel processed at once (memory
        bound: about ``25 * chunk`` bytes).

    Returns
    -------
    SimulationResult
        Error statistics over the grid [rad], the envelope estimates' mean [V]
        and variance [V^2], and the clipped fraction.

    Raises
    ------
    ValueError
        Unless exactly one of ``noise_v`` and ``sample_noise_v`` is given; for
        a non-zero ``carrier_phase_rad`` with ``phases``; for inputs out of range.
    SpecError
        For more samples per estimate than
        :data:`gyrocalc.limits.MAX_SIM_SAMPLES_PER_ESTIMATE` (one estimate's samples are
        held at once, so they bound the working memory: about 25 bytes each).

    Notes
    -----
    **Sampling scheme.**  Each channel carries ``x_i(t) = U_i cos(2 pi f0 t + phi)``
    with signed envelopes ``U1 = A sin(alpha)``, ``U2 = A cos(alpha)``.  Sample
    ``k`` of channel ``i`` is ``x_ik = U_i c_k + n_ik + d_ik``, quantised, and the
    estimate is ``U_hat_i = sum_k w_k q(x_ik)``.  The default crest scheme samples
    at the carrier crests, two samples per period, ``c_k = +1, -1, +1, ...`` (times
    ``cos(carrier_phase_rad)``) and ``w_k = c_k / M``: the quantisation noise of
    the estimate is ``LSB / sqrt(12) / sqrt(M)`` when the noise dithers the
    quantiser -- the tool's budget model.  The sine scheme
    (:func:`gyrocalc.stages.demodulator.sine_phases`, any ``f0 / f_s``, coherent or not)
    demodulates with the carrier reference, ``c_k = cos(2 pi f0 k / f_s + phi)``,
    ``w_k = c_k / sum c^2``; over whole carrier periods its noise gain is ``2 / M``,
    which doubles the quantisation (and per-sample noise) variance of the
    estimate relative to the crest scheme.

    **Noise.**  Per-sample Gaussian analog noise ``n_ik``, white in time, with
    standard deviation ``s`` (``sample_noise_v``, or ``noise_v / sqrt(g)``) on
    channel 1 and ``c s`` on channel 2, correlated with ``r`` between the
    channels at the same instant.  ADC noise ``d_ik`` of standard deviation
    ``adc_noise_v``, independent of everything.  When the noise dithers the
    quantiser, the estimates' variances are ``g (s_i^2 + LSB^2/12 + adc^2)`` and
    their covariance ``g r s1 s2``.

    **Quantiser.**  Real ``N``-bit bipolar *mid-tread* quantiser,
    ``LSB = 2 FS / 2**N``, ``q(x) = LSB * clip(round(x / LSB), -2**(N-1),
    2**(N-1) - 1)`` (round half to even): zero is an output level, the
    output spans ``-FS .. FS - LSB`` and codes saturate at the ends.  A
    sample counts as clipped when saturation changed its code.

    **Estimate.**  ``alpha_hat = atan2(U1_hat, U2_hat)``, error
    ``wrap(alpha_hat - alpha)`` in ``(-pi, pi]``.  The grid is every
    amplitude x every angle, ``trials`` independent estimates each,
    vectorised over (points, trials, samples) in chunks of at most
    ``chunk`` samples per channel; statistics are accumulated per grid point
    with Chan's pairwise update.

    **Systematics.**  With ``systematics``, sample k of channel i is, before the noise,
    ``g_i [U_i cos(theta_k + b_i) + Q_i sin(theta_k + b_i)] + o_i c_k + d_i`` with
    ``g_1 = 1 + epsilon``, ``g_2 = 1``, ``b_2 = phi_e``,
    ``b_1 = phi_e + 2 pi f0 (dt + j_k)``, the quadrature wave ``Q1 = q U2``,
    ``Q2 = -q U1`` and ``theta_k`` the sample phases (``pi k + carrier_phase_rad`` for the
    crest default, ``2 pi (f0/f_s) k + phi`` for the sine scheme, checked against
    ``c_k``).  The noise is added, then the cubic INL ``x + c3 x^3`` acts on the whole
    sample, then the quantiser.  The demodulation weights are unchanged.

    **Random stream.**  Per chunk: the channel-1 and channel-2 analog normals,
    then (only when ``adc_noise_v > 0``) the channel-1 and channel-2 ADC
    normals, then (only with aperture jitter) channel 1's jitter normals.
    Without ADC noise and systematics, with the default crest scheme, the stream
    and the arithmetic are those of the simulator before ``phases``,
    ``sample_noise_v``, ``adc_noise_v`` and ``systematics`` existed: the same seed
    gives the same numbers bit for bit.
    """
    sensor = _check_grid(amplitude_v, angles_rad)
    inputs = _check_inputs(noise_v=noise_v, sample_noise_v=sample_noise_v, correlation=correlation,
                           channel_noise_ratio=channel_noise_ratio, full_scale_v=full_scale_v,
                           carrier_phase_rad=carrier_phase_rad, adc_noise_v=adc_noise_v, adc_bits=adc_bits)
    scheme = _check_scheme(phases, samples_per_estimate, inputs.carrier_phase_rad)
    run = _Run(_check_int("trials", trials, 2), _check_int("chunk", chunk, 1), seed, progress)
    _check_memory(scheme.samples_per_estimate)
    if systematics is not None:
        systematics, theta, omega0 = _resolve_systematics(systematics, scheme.signal, scheme.samples_per_estimate,
                                                          scheme.crest_phase)
    loss = float(enob_loss)
    if not (0.0 <= loss < inputs.bits and math.isfinite(loss)):
        raise ValueError("enob_loss must satisfy 0 <= enob_loss < adc_bits")
    converter = Converter.of(inputs.bits, inputs.full_scale_v, loss, inputs.adc_noise_v)
    demodulator = scheme.demodulator(converter.lsb_v)
    front_end = _front_end(inputs, demodulator, converter.lsb_v)
    chain = _Chain(replace(sensor, carrier_lsb=demodulator.signal_lsb), front_end, converter, demodulator,
                   Estimator(sensor.alpha))
    if systematics is not None:
        chain = _with_systematics(chain, systematics, theta, omega0)
    return _simulate(chain, run)


def _check_grid(amplitude_v, angles_rad) -> Sensor:
    """The grid of amplitudes [V] x angles [rad], checked 1-D and finite."""
    amps = np.atleast_1d(np.asarray(amplitude_v, dtype=float))
    angs = np.atleast_1d(np.asarray(angles_rad, dtype=float))
    if amps.ndim != 1 or angs.ndim != 1:
        raise ValueError("amplitude_v and angles_rad must be scalars or 1-D")
    if not (np.all(np.isfinite(amps)) and np.all(np.isfinite(angs))):
        raise ValueError("amplitudes and angles must be finite")
    return Sensor.grid(amps, angs)


@dataclass(frozen=True)
class _Inputs:
    """:func:`simulate_readout`'s scalar inputs, checked (noises [V], phase [rad], bits)."""

    noise_v: float | None
    sample_noise_v: float | None
    correlation: float
    channel_noise_ratio: float
    full_scale_v: float
    carrier_phase_rad: float
    adc_noise_v: float
    bits: int


def _check_inputs(*, noise_v, sample_noise_v, correlation, channel_noise_ratio, full_scale_v, carrier_phase_rad,
                  adc_noise_v, adc_bits) -> _Inputs:
    """The noises, correlation, full scale, carrier phase and bits, checked in this order."""
    if (noise_v is None) == (sample_noise_v is None):
        raise ValueError("give exactly one of noise_v (the estimate's analog noise) and sample_noise_v "
                         "(the per-sample analog noise)")
    r = float(correlation)
    ratio = float(channel_noise_ratio)
    fs = float(full_scale_v)
    phase = float(carrier_phase_rad)
    if noise_v is not None:
        noise_v = _check_noise("noise_v", noise_v)
    else:
        sample_noise_v = _check_noise("sample_noise_v", sample_noise_v)
    adc_noise_v = _check_noise("adc_noise_v", adc_noise_v)
    if not abs(r) < 1:
        raise ValueError("correlation must satisfy |r| < 1")
    if not (ratio >= 0 and math.isfinite(ratio)):
        raise ValueError("channel_noise_ratio must be finite and >= 0")
    if not (fs > 0 and math.isfinite(fs)):
        raise ValueError("full_scale_v must be finite and > 0")
    if not math.isfinite(phase):
        raise ValueError("carrier_phase_rad must be finite")
    nbits = _check_int("adc_bits", adc_bits, 1)
    if nbits > 52:
        raise ValueError("adc_bits must be <= 52")
    return _Inputs(noise_v, sample_noise_v, r, ratio, fs, phase, adc_noise_v, nbits)


@dataclass(frozen=True)
class _Scheme:
    """The demodulation scheme as given: the crest default or phases ``(c, w)``."""

    samples_per_estimate: int
    carrier_phase_rad: float
    c: np.ndarray | None = None
    w: np.ndarray | None = None

    @property
    def crest_phase(self):
        """The crest default's carrier phase [rad], None when phases were given."""
        return self.carrier_phase_rad if self.c is None else None

    @property
    def signal(self) -> np.ndarray:
        """c_k, the signal value per unit envelope at each instant [-]."""
        if self.c is not None:
            return self.c
        m_s = self.samples_per_estimate
        return np.where(np.arange(m_s) % 2 == 0, 1.0, -1.0) * math.cos(self.carrier_phase_rad)

    def demodulator(self, lsb_v) -> Demodulator:
        """The :class:`~gyrocalc.stages.demodulator.Demodulator` at LSB ``lsb_v`` [V]."""
        if self.c is None:
            return Demodulator.crest(self.samples_per_estimate, self.carrier_phase_rad, lsb_v)
        return Demodulator.of_phases(self.c, self.w, lsb_v)


def _check_scheme(phases, samples_per_estimate, carrier_phase_rad) -> _Scheme:
    """The crest default of M samples, or the given phases (then no carrier phase here)."""
    if phases is None:
        m_s = 1 if samples_per_estimate is None else _check_int("samples_per_estimate", samples_per_estimate, 1)
        return _Scheme(m_s, carrier_phase_rad)
    if carrier_phase_rad != 0.0:
        raise ValueError("carrier_phase_rad applies to the default crest scheme only: with phases given, "
                         "the carrier phase is in them (gyrocalc.stages.demodulator.sine_phases' carrier_phase_rad)")
    c_k, w_k, m_s = _check_phases(phases, samples_per_estimate)
    return _Scheme(m_s, carrier_phase_rad, c_k, w_k)


def _check_memory(samples_per_estimate) -> None:
    """SpecError beyond MAX_SIM_SAMPLES_PER_ESTIMATE: the working arrays hold one estimate's samples."""
    from .limits import MAX_SIM_SAMPLES_PER_ESTIMATE

    m_s = samples_per_estimate
    if m_s > MAX_SIM_SAMPLES_PER_ESTIMATE:   # the working arrays hold one estimate's samples
        from .errors import SpecError

        raise SpecError(f"simulate holds the samples of one estimate in memory: at most "
                        f"{MAX_SIM_SAMPLES_PER_ESTIMATE:,} (limit MAX_SIM_SAMPLES_PER_ESTIMATE), got {m_s:,}",
                        key="samples_per_estimate", value=m_s)


def _front_end(inputs: _Inputs, demodulator: Demodulator, lsb_v) -> FrontEnd:
    """The front end's per-sample noises: as given, or the estimate's through the noise gain."""
    if inputs.noise_v is not None:
        noise = demodulator.sample_noise(inputs.noise_v, inputs.channel_noise_ratio)
    else:
        noise = (inputs.sample_noise_v, inputs.channel_noise_ratio * inputs.sample_noise_v)
    return FrontEnd(noise, inputs.correlation, lsb_v)


@dataclass(frozen=True)
class _Chain:
    """The stages' records, in the order the samples pass through them."""

    sensor: Sensor
    front_end: FrontEnd
    converter: Converter
    demodulator: Demodulator
    estimator: Estimator

    @property
    def stages(self) -> tuple:
        """The records in :data:`gyrocalc.stages.CHAIN` order."""
        return (self.sensor, self.front_end, self.converter, self.demodulator, self.estimator)


def _with_systematics(chain: _Chain, sy: Systematics, theta, omega0) -> _Chain:
    """The chain with each systematic term in its stage: the quadrature wave in the sensor,
    gain mismatch and offsets in the front end, skew, jitter and INL in the converter."""
    lsb = chain.converter.lsb_v
    c_lsb = chain.demodulator.signal / lsb
    skew = omega0 * float(sy.skew_s) if sy.skew_s else 0.0
    phase_rad = (float(sy.phase_error_rad) + skew, float(sy.phase_error_rad))
    jit = float(sy.aperture_jitter_s) * omega0 if sy.aperture_jitter_s else 0.0  # [rad rms]
    sampling = SampleInstants.of(theta, signal_lsb=c_lsb, lsb_v=lsb, phase_rad=phase_rad, jitter_rad=jit)
    (o1, o2), (d1, d2) = (float(v) for v in sy.offset_v), (float(v) for v in sy.dc_offset_v)
    terms = Terms(float(sy.gain_mismatch), (o1 * c_lsb, o2 * c_lsb), (d1 / lsb, d2 / lsb))
    return replace(chain, sensor=replace(chain.sensor, carrier_lsb=None, quadrature=float(sy.quadrature)),
                   front_end=replace(chain.front_end, terms=terms),
                   converter=replace(chain.converter, inl_lsb=float(sy.inl_c3) * lsb * lsb, sampling=sampling))


@dataclass(frozen=True)
class _Run:
    """How the simulation runs: trials per point, samples per batch, seed, progress callback."""

    trials: int
    chunk: int
    seed: object
    progress: Callable[[int, int], object] | None


def _batches(points, trials, samples_per_estimate, chunk):
    """``(points, trials)`` per batch: whole points while a point's trials fit in ``chunk``
    samples per channel, else one point's trials in parts."""
    m_s = samples_per_estimate
    if trials * m_s <= chunk:
        return max(1, min(points, chunk // (trials * m_s))), trials
    return 1, max(1, chunk // m_s)


def _run_chain(chain: _Chain, samples: Samples, rng) -> None:
    """One batch down the chain: sensor -> front end -> converter -> demodulator -> estimator."""
    for stage in chain.stages:
        stage.apply(samples, rng)


def _simulate(chain: _Chain, run: _Run) -> SimulationResult:
    """Every batch of the grid's points x trials through the chain, and the statistics."""
    m_s = chain.demodulator.samples_per_estimate
    npts, trials = chain.sensor.points, run.trials
    gb, tb = _batches(npts, trials, m_s, run.chunk)
    sampling = chain.converter.sampling
    buffers = Buffers(gb * tb * m_s, jitter=sampling is not None and bool(sampling.jitter_rad))
    rng = np.random.default_rng(run.seed)
    stats = ErrorStatistics(npts)
    clipped = done = 0
    for p0 in range(0, npts, gb):
        rows = slice(p0, min(npts, p0 + gb))
        t0 = 0
        while t0 < trials:
            m = min(tb, trials - t0)
            samples = buffers.batch(rows, m, m_s)
            _run_chain(chain, samples, rng)
            stats.add(samples)
            clipped += samples.clipped
            t0 += m
            done += (rows.stop - rows.start) * m
            if run.progress is not None:
                run.progress(done, npts * trials)
    return _result(chain.sensor, stats, clipped / (2.0 * npts * trials * m_s), trials)


def _result(sensor: Sensor, stats: ErrorStatistics, clipped_fraction, trials) -> SimulationResult:
    """The :class:`SimulationResult` of the accumulated statistics (arrays read-only)."""
    summary = stats.summary(sensor.shape)
    worst = summary.pop("worst_rms_rad")
    return SimulationResult(amplitude_v=_readonly(sensor.amplitude_v), angle_rad=_readonly(sensor.angle_rad),
                            worst_rms_rad=worst, clipped_fraction=clipped_fraction, trials=trials,
                            **{k: _readonly(v) for k, v in summary.items()})
