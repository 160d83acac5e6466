"""Sample-by-sample simulation of the two-channel read-out chain.

Pure core module: numbers and numpy arrays in, frozen dataclasses out.  No
printing, no I/O.  Every random number comes from
``numpy.random.default_rng(seed)``, so the same inputs and the same seed give
bit-identical results.

Each pick-off channel's carrier is sampled, noise is added, the samples go
through a real N-bit quantiser and are demodulated into envelope estimates
``U_hat_1``, ``U_hat_2``; the angle is ``atan2(U_hat_1, U_hat_2)``.  The exact
statistics of the same chain are in :mod:`gyrocalc.quantiser`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ._arrays import _check_int, _readonly, _rowdot
from ._angles import wrap_angle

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
        :func:`gyrocalc.chain.sine_phases`); the crest default takes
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
        raise ValueError("phases must be a pair (c, w) of 1-D arrays, as gyrocalc.chain returns") from None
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
        ``g = sum_k w_k^2`` (:func:`gyrocalc.chain.noise_gain`): ``noise_v sqrt(M)``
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
        ``carrier_phase_rad`` of :func:`gyrocalc.chain.sine_phases`), and a
        non-zero value here is an error.
    phases : (c, w), optional
        The demodulation scheme from :mod:`gyrocalc.chain`: the signal value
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
    (:func:`gyrocalc.chain.sine_phases`, any ``f0 / f_s``, coherent or not)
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
    amps = np.atleast_1d(np.asarray(amplitude_v, dtype=float))
    angs = np.atleast_1d(np.asarray(angles_rad, dtype=float))
    if amps.ndim != 1 or angs.ndim != 1:
        raise ValueError("amplitude_v and angles_rad must be scalars or 1-D")
    if not (np.all(np.isfinite(amps)) and np.all(np.isfinite(angs))):
        raise ValueError("amplitudes and angles must be finite")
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
    if phases is None:
        m_s = 1 if samples_per_estimate is None else _check_int("samples_per_estimate", samples_per_estimate, 1)
    else:
        if phase != 0.0:
            raise ValueError("carrier_phase_rad applies to the default crest scheme only: with phases given, "
                             "the carrier phase is in them (gyrocalc.chain.sine_phases' carrier_phase_rad)")
        c_k, w_k, m_s = _check_phases(phases, samples_per_estimate)
    trials = _check_int("trials", trials, 2)
    chunk = _check_int("chunk", chunk, 1)
    from .limits import MAX_SIM_SAMPLES_PER_ESTIMATE

    if m_s > MAX_SIM_SAMPLES_PER_ESTIMATE:   # the working arrays hold one estimate's samples
        from .errors import SpecError

        raise SpecError(f"simulate holds the samples of one estimate in memory: at most "
                        f"{MAX_SIM_SAMPLES_PER_ESTIMATE:,} (limit MAX_SIM_SAMPLES_PER_ESTIMATE), got {m_s:,}",
                        key="samples_per_estimate", value=m_s)
    if systematics is not None:
        c_sig = (np.where(np.arange(m_s) % 2 == 0, 1.0, -1.0) * math.cos(phase)) if phases is None else c_k
        systematics, theta, omega0 = _resolve_systematics(systematics, c_sig, m_s,
                                                          phase if phases is None else None)

    loss = float(enob_loss)
    if not (0.0 <= loss < nbits and math.isfinite(loss)):
        raise ValueError("enob_loss must satisfy 0 <= enob_loss < adc_bits")
    # bits lost to non-idealities are simulated as the budget models them: an ideal
    # quantiser of the effective resolution N - enob_loss over the same full scale
    levels = 2.0 ** (nbits - loss)
    lsb = 2.0 * fs / levels
    cmin = -math.floor(levels / 2.0)
    cmax = math.ceil(levels / 2.0) - 1.0
    if phases is None:
        ref = np.where(np.arange(m_s) % 2 == 0, 1.0, -1.0)  # c_k of the crest scheme
        # signal samples in LSB units: U_i cos(phase) c_k / LSB
        sig_ref = ref * (math.cos(phase) / lsb)
        demod = ref * (lsb / m_s)  # U_hat = sum_k code_k * c_k * LSB / M
        if noise_v is not None:
            # noise_v / sqrt(g) with g = 1/M, in the arithmetic of the original crest simulator
            sn1 = noise_v * math.sqrt(m_s)
            sn2 = ratio * noise_v * math.sqrt(m_s)
    else:
        sig_ref = c_k / lsb
        demod = w_k * lsb  # U_hat = sum_k code_k * w_k * LSB
        if noise_v is not None:
            sn1 = noise_v / math.sqrt(float(np.dot(w_k, w_k)))  # noise_v / sqrt(noise_gain(phases))
            sn2 = ratio * sn1
    if noise_v is None:
        sn1 = sample_noise_v
        sn2 = ratio * sample_noise_v
    c21 = sn2 * r
    c22 = sn2 * math.sqrt(1.0 - r * r)
    adc = adc_noise_v / lsb

    n_amp, n_ang = amps.size, angs.size
    aa, gg = np.meshgrid(amps, angs, indexing="ij")
    alpha = gg.reshape(-1)
    u1 = (aa * np.sin(gg)).reshape(-1)
    u2 = (aa * np.cos(gg)).reshape(-1)
    npts = alpha.size
    total = npts * trials

    if trials * m_s <= chunk:
        tb = trials
        gb = max(1, min(npts, chunk // (trials * m_s)))
    else:
        tb = max(1, chunk // m_s)
        gb = 1
    cap = gb * tb * m_s
    z1b = np.empty(cap)
    z2b = np.empty(cap)
    wb = np.empty(cap)
    maskb = np.empty(cap, dtype=bool)
    rng = np.random.default_rng(seed)
    if systematics is not None:
        sy = systematics
        jit = float(sy.aperture_jitter_s) * omega0 if sy.aperture_jitter_s else 0.0  # [rad rms]
        jb = np.empty(cap) if jit else None
        inl = float(sy.inl_c3) * lsb * lsb  # the cubic in LSB units: z + c3 LSB^2 z^3
        c_lsb = c_sig / lsb
        if theta is not None:
            b1 = float(sy.phase_error_rad) + (omega0 * float(sy.skew_s) if sy.skew_s else 0.0)
            b2 = float(sy.phase_error_rad)
            ts1, tc1 = np.sin(theta + b1) / lsb, np.cos(theta + b1) / lsb
            ts2, tc2 = np.sin(theta + b2) / lsb, np.cos(theta + b2) / lsb
        else:  # gain, offsets and INL only: the signal values c_k suffice
            ts1 = ts2 = np.zeros(m_s)
            tc1 = tc2 = c_lsb
        g1 = 1.0 + float(sy.gain_mismatch)
        q = float(sy.quadrature)
        (o1, o2), (d1, d2) = (float(v) for v in sy.offset_v), (float(v) for v in sy.dc_offset_v)

    acc_n = np.zeros(npts)
    acc_mean = np.zeros(npts)
    acc_m2 = np.zeros(npts)
    acc_e2 = np.zeros(npts)          # sums of e^2 and e^4 for the RMS and its standard error
    acc_e4 = np.zeros(npts)
    est_mean = np.zeros((2, npts))   # the envelope estimates' mean and sum of squared deviations
    est_m2 = np.zeros((2, npts))
    clipped = 0
    done = 0
    for p0 in range(0, npts, gb):
        rows = slice(p0, min(npts, p0 + gb))
        g = rows.stop - rows.start
        t0 = 0
        while t0 < trials:
            m = min(tb, trials - t0)
            size = g * m * m_s
            z1 = z1b[:size].reshape(g, m, m_s)
            z2 = z2b[:size].reshape(g, m, m_s)
            w = wb[:size].reshape(g, m, m_s)
            mask = maskb[:size].reshape(g, m, m_s)
            rng.standard_normal(out=z1)
            rng.standard_normal(out=z2)
            # analog noise in LSB units, correlated r between channels
            z2 *= c22 / lsb
            np.multiply(z1, c21 / lsb, out=w)
            z2 += w
            z1 *= sn1 / lsb
            if systematics is None:
                z1 += (u1[rows][:, None] * sig_ref)[:, None, :]
                z2 += (u2[rows][:, None] * sig_ref)[:, None, :]
            if adc > 0.0:
                # ADC noise, independent between the channels and the samples
                for z in (z1, z2):
                    rng.standard_normal(out=w)
                    w *= adc
                    z += w
            if systematics is not None:
                uu1, uu2 = u1[rows][:, None], u2[rows][:, None]   # (g, 1)
                # quadrature wave Q1 = q U2, Q2 = -q U1; coherent and DC offsets [LSB]
                z2 += (uu2 * tc2 - q * uu1 * ts2 + o2 * c_lsb + d2 / lsb)[:, None, :]
                if jit:
                    j = jb[:size].reshape(g, m, m_s)
                    rng.standard_normal(out=j)
                    j *= jit
                    # channel 1 at theta_k + b1 + omega0 j_k: rotate the (cos, sin) pair by j
                    cj, sj = np.cos(j), np.sin(j)
                    a_cos = (g1 * uu1)[:, None, :] * tc1 + (g1 * q * uu2)[:, None, :] * ts1   # x at j = 0
                    a_sin = (g1 * q * uu2)[:, None, :] * tc1 - (g1 * uu1)[:, None, :] * ts1   # its d/dj
                    z1 += a_cos * cj + a_sin * sj
                    z1 += (o1 * c_lsb + d1 / lsb)[None, None, :]
                else:
                    z1 += (g1 * (uu1 * tc1 + q * uu2 * ts1) + o1 * c_lsb + d1 / lsb)[:, None, :]
                if inl:
                    for z in (z1, z2):
                        np.multiply(z, z, out=w)
                        w *= z
                        w *= inl
                        z += w
            est = []
            for z in (z1, z2):
                np.rint(z, out=z)
                np.greater(z, cmax, out=mask)
                clipped += int(np.count_nonzero(mask))
                np.less(z, cmin, out=mask)
                clipped += int(np.count_nonzero(mask))
                np.clip(z, cmin, cmax, out=z)
                est.append(_rowdot(z, demod))  # (g, m): U_hat_i [V]
            e = np.arctan2(est[0], est[1])
            e -= alpha[rows][:, None]
            e = wrap_angle(e)
            e2 = e * e
            acc_e2[rows] += e2.sum(axis=1)
            acc_e4[rows] += np.einsum("ij,ij->i", e2, e2)
            n_old = acc_n[rows]
            n_new = n_old + m
            for i, u_hat in enumerate(est):
                mean = u_hat.mean(axis=1)
                d = u_hat - mean[:, None]
                delta = mean - est_mean[i, rows]
                est_mean[i, rows] += delta * (m / n_new)
                est_m2[i, rows] += np.einsum("ij,ij->i", d, d) + delta * delta * (n_old * m / n_new)
            mean = e.mean(axis=1)
            d = e - mean[:, None]
            m2 = np.einsum("ij,ij->i", d, d)
            delta = mean - acc_mean[rows]
            acc_mean[rows] += delta * (m / n_new)
            acc_m2[rows] += m2 + delta * delta * (n_old * m / n_new)
            acc_n[rows] = n_new
            t0 += m
            done += g * m
            if progress is not None:
                progress(done, total)

    std = np.sqrt(acc_m2 / (acc_n - 1.0))
    ms = acc_e2 / acc_n
    rms = np.sqrt(ms)
    # the standard error of a mean of e^2, carried to its square root
    with np.errstate(invalid="ignore", divide="ignore"):
        rms_se = np.where(rms > 0, np.sqrt(np.maximum(acc_e4 / acc_n - ms * ms, 0.0) / (acc_n - 1.0)) / (2.0 * rms),
                          0.0)
    shape = (n_amp, n_ang)
    rms2 = rms.reshape(shape)
    return SimulationResult(
        amplitude_v=_readonly(amps),
        angle_rad=_readonly(angs),
        mean_rad=_readonly(acc_mean.reshape(shape)),
        std_rad=_readonly(std.reshape(shape)),
        rms_rad=_readonly(rms2),
        rms_se_rad=_readonly(rms_se.reshape(shape)),
        worst_rms_rad=float(rms2.max()),
        rms_over_angles_rad=_readonly(np.sqrt(np.mean(rms2 * rms2, axis=1))),
        clipped_fraction=clipped / (2.0 * npts * trials * m_s),
        trials=trials,
        est_mean_v=_readonly(est_mean.reshape((2,) + shape)),
        est_var_v=_readonly((est_m2 / (acc_n - 1.0)).reshape((2,) + shape)),
    )
