"""The inversion of the seed's eq. (13): from an angle target to ADC bits and sensitivity.

Every voltage here is referred to the ADC input unless its name says ``input`` (the
pick-off side of the front-end gain G). Per channel, the envelope estimate carries analog
noise n (channel 1; channel 2 has c n, c = channel_noise_ratio) with correlation r
between the channels, plus the quantisation error of its own ADC conversion. Where the
noise dithers the quantiser that error is LSB/sqrt(12 M), independent between channels,
and the covariance is

    S = q^2 I + n^2 R,   R = [[1, r c], [r c, c^2]],

with largest eigenvalue q^2 + n^2 lambda_R, lambda_R = lambda_max(R) (= 1 + |r| for
c = 1). The worst-case linear variance (13) over the angle is lambda_max(S) / (G A_min)^2,
so the classical budget meets a 1-sigma target sigma* when

    q^2 + n^2 lambda_R <= B^2,   B = sigma* G A_min.

The quantisation noise is not multiplied by (1 + |r|): it is independent per channel
(treating it as correlated would ask for up to half a bit more). ``allowed_noise_v`` =
B / sqrt(lambda_R) is the total per-channel noise allowed if all of it had correlation r,
and the noise-floor limit above which no ADC helps.

The classical answer is a lower bound. The bits, sensitivity and achieved error come from
the real quantiser's exact statistics (:mod:`gyrocalc.quantiser`): the smallest N whose
exact worst case over every angle and amplitude meets the target, climbing from the
classical N (:func:`gyrocalc.search.exact`, asking :class:`QuantiserErrors`).

The design point comes resolved from the spec once (:func:`gyrocalc.point.resolve`):
:func:`budget` takes that record; :func:`budget_arrays` is its keyword front.

The functions are vectorised: every argument broadcasts, so a sweep is one call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .errormodel import noise_eigen_max, worst_case_angle
from .search import MAX_BITS, fewest_bits, root_between, root_log
from .stages.converter import adc_sample_noise, ideal_snr_db, lsb

__all__ = [
    "channel_totals",
    "budget_arrays",
    "budget",
    "QuantiserErrors",
    "CASE_KEYS",
    "Requirements",
    "Case",
    "Solution",
    "solve",
]

#: headroom for noise peaks above the largest signal, in per-sample noise standard
#: deviations (solve's warning and check's clipping test)
CLIP_SIGMAS = 4.5
#: more bits than any converter offers: solve warns
MAX_PRACTICAL_BITS = 32

# bits are found by a ceiling of a real number; allow for floating-point round-off so an
# exactly sufficient resolution is not bumped by one.
_BITS_EPS = 1e-9


def _db(x):
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(x)


def budget_arrays(*, dither_search=True, **point):
    """Solve the budget for arrays of design points (all arguments broadcast).

    A keyword front of :func:`budget` over :func:`gyrocalc.point.design_point`.

    Parameters
    ----------
    sigma_target_rad : array_like
        Allowed 1-sigma electrical-angle error sigma*. [rad]
    amplitude_min_v, amplitude_max_v : array_like
        Envelope amplitude range at the input stage, A_min and A_max (default A_min). [V]
    noise_floor_db : array_like
        Analog noise of channel 1's envelope estimate against ``reference_v``. [dB]
    reference_v : array_like
        The voltage 0 dB means, at the ADC input. [V]
    correlation : array_like
        Correlation r of the two channels' analog noise. [-]
    channel_noise_ratio : array_like
        c = s2 / s1 of the analog noise. [-]
    full_scale_v : array_like
        ADC peak input FS (bipolar). [V]
    enob_loss : array_like
        Bits lost to non-idealities. [bit]
    samples_per_estimate : array_like
        Samples M per envelope estimate. [-]
    gain : array_like
        Front-end gain G from pick-off to ADC input. [V/V]
    bandwidth_hz : array_like
        Noise bandwidth for the sensitivity density; NaN for none. [Hz]
    level_k : array_like
        Coverage factor of the target, to state the achieved error at the same level. [-]
    reference_scales_with_amplitude : bool
        True when the noise reference is the minimum amplitude (then no amplitude makes
        an infeasible case feasible).
    dither_search : bool
        Search for fewer bits with added dither where the real quantiser asks for more
        than the classical model (about 25 worst-case evaluations per such point);
        False leaves the dither columns NaN.
    noise_gain : array_like, optional
        g = sum w_k^2 of the demodulation (:class:`gyrocalc.stages.demodulator.Timing`); default 1/M
        (crest). The quantisation noise of an estimate is LSB sqrt(g / 12). [-]
    frequency_ratio, carrier_phase_rad : array_like
        f0/f_s and the carrier phase [rad] of the sine scheme; NaN ratio: crest. [-]
    adc_noise_v, adc_noise_lsb, adc_snr_db : array_like
        The ADC's own per-sample noise, independent between the channels (a dither):
        fixed [V rms] (from a density), in LSB of the resolution [LSB rms] (transition
        noise), or from a datasheet SNR [dB, full-scale sine], whose total includes the
        quantisation (NaN: none). At most one is non-zero per point.
    density_bandwidth_hz : array_like
        B_d: a white density e gives the estimate e sqrt(B_d) (NaN without timing: the
        sensitivity density then uses ``bandwidth_hz``). [Hz]
    sample_rate_hz : array_like
        f_s, for the ADC noise density allowed (NaN: not known). [Hz]

    Returns
    -------
    dict of ndarray
        As :func:`budget`.
    """
    from .point import design_point

    with np.errstate(all="ignore"):
        return budget(design_point(**point), dither_search=dither_search)


def budget(point, *, dither_search=True, allocation=None) -> dict:
    """Solve the budget at a resolved design point (:class:`gyrocalc.point.DesignPoint`).

    The classical inversion of (13) first (:func:`_classical`), then the exact search
    from it (:func:`gyrocalc.search.exact`, asking :class:`QuantiserErrors`), then the
    figures of each point (:func:`_columns`).

    Parameters
    ----------
    point : gyrocalc.point.DesignPoint
        The design points (arrays that broadcast).
    dither_search : bool
        As :func:`budget_arrays`.
    allocation : tuple of float, optional
        ``(front_end, adc_noise)`` shares of the noise's variance (NaN front end: equal
        margin): adds the requirement set that holds together (:data:`ALLOCATION_KEYS`,
        :mod:`gyrocalc.allocation`) and the bits the target needs apart from those a
        datasheet SNR implies. None: not computed (a sweep).

    Returns
    -------
    dict of ndarray
        The :data:`CASE_KEYS` columns plus ``allowed_noise_v``, ``noise_floor_limit_db``
        and ``adc_bits_noiseless_front_end``; ``adc_bits`` and the quantities that
        depend on it are NaN where infeasible.
    """
    from .search import Problem, exact

    # extreme but valid inputs (a 1e300 V full scale) may overflow to inf: such results
    # come out as "no finite answer" (None in JSON), never as a warning
    with np.errstate(all="ignore"):
        cl = _classical(point)
        shape = point.shape
        flat = lambda x: np.ravel(np.broadcast_to(x, shape))  # noqa: E731
        problem = Problem(QuantiserErrors.of(point, cl.lam_r, shape), flat(point.target.sigma_rad),
                          flat(cl.noise), flat(cl.bits), flat(cl.bits_noiseless), flat(cl.feasible))
        ex = {k: v.reshape(shape) for k, v in exact(problem, dither_search).items()}
        out = _columns(point, cl, ex)
        if allocation is not None:
            out.update(_limit_columns(point, cl, problem, out, allocation))
        return out


@dataclass(frozen=True)
class _Classical:
    """The classical budget of a design point: the LSB/sqrt(12) model's inversion of (13).

    Attributes
    ----------
    lam_r : ndarray
        lambda_max(R) of the analog noise's correlation matrix. [-]
    budget : ndarray
        B = sigma* G A_min, the allowed sqrt(lambda_max(S)). [V]
    allowed : ndarray
        B / sqrt(lambda_R): all noise correlated r. [V]
    noise : ndarray
        Analog noise n of the estimate at the ADC. [V]
    q_room2 : ndarray
        B^2 - n^2 lambda_R, room left for the independent noise. [V^2]
    snr_total, fixed2 : ndarray
        The datasheet SNR's total noise per sample [V] and the ADC's own noise per estimate squared [V^2].
    feasible_fe, feasible : ndarray of bool
        Some ADC would do; this ADC's own noise leaves room.
    bits, bits_noiseless : ndarray
        The classical bits with the design's noise and with a noiseless front end. [bit]
    bits_snr : ndarray
        The fewest bits whose ideal quantiser fits in a datasheet SNR (NaN: none given). [bit]
    """

    lam_r: np.ndarray
    budget: np.ndarray
    allowed: np.ndarray
    noise: np.ndarray
    q_room2: np.ndarray
    snr_total: np.ndarray
    fixed2: np.ndarray
    feasible_fe: np.ndarray
    feasible: np.ndarray
    bits: np.ndarray
    bits_noiseless: np.ndarray
    bits_snr: np.ndarray


def _bits_for(q_max, fs, loss, g_n, kk):
    """Smallest integer N with q(N) <= q_max; q(N) = 2 FS 2^-(N - loss) sqrt(g kk). [bit]

    ``kk`` is 1/12 plus the transition noise's share (LSB^2 units).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        x = loss + np.log2(2.0 * fs * np.sqrt(kk * g_n) / q_max)
    n_min = np.floor(loss) + 1.0
    return np.maximum(np.ceil(x - _BITS_EPS), n_min)


def _classical(point) -> _Classical:
    """The classical inversion at a design point (:class:`_Classical`)."""
    ch, cv = point.channels, point.converter
    g_n = point.sampling.noise_gain                 # noise gain sum w_k^2 (1/M crest)
    fs, loss = cv.full_scale_v, cv.enob_loss
    snr_given = np.isfinite(cv.snr_db)
    lam_r = ch.eigen_max                            # lambda_max(R), R = [[1, rc], [rc, c^2]]
    budget = point.target.sigma_rad * ch.amplitude_min_adc_v   # B: allowed sqrt(lambda_max(S)) [V]
    allowed = budget / np.sqrt(lam_r)               # sigma_tot*: all noise correlated r
    noise = ch.noise_v                              # analog noise n at the ADC [V]
    q_room2 = budget * budget - noise * noise * lam_r   # room left for the independent noise
    # the ADC's own noise, per estimate: fixed (density) or, with an SNR, quantisation
    # and ADC noise together (the SNR's total)
    snr_total = np.where(snr_given, fs / np.sqrt(2.0) * 10.0 ** (-np.where(snr_given, cv.snr_db, 0.0) / 20.0),
                         0.0)
    fixed2 = g_n * np.where(snr_given, snr_total * snr_total, cv.noise_v * cv.noise_v)
    feasible = q_room2 - fixed2 > 0.0               # this ADC's noise leaves room
    # with an SNR, the smallest N whose ideal quantiser is within that SNR's total
    k2 = 1.0 / 12.0 + cv.noise_lsb ** 2
    with np.errstate(invalid="ignore"):
        q_max = np.sqrt(np.where(feasible, q_room2 - fixed2, np.nan))
        bits_snr = _bits_for(np.sqrt(g_n) * snr_total, fs, loss, g_n, 1.0 / 12.0)
    bits = np.where(snr_given, np.where(feasible, bits_snr, np.nan), _bits_for(q_max, fs, loss, g_n, k2))
    noiseless_room = np.where(fixed2 > 0, np.sqrt(np.maximum(budget * budget - fixed2, 0.0)), budget)
    bits_noiseless = np.where(snr_given, np.where(budget ** 2 > fixed2, bits_snr, np.nan),
                              _bits_for(noiseless_room, fs, loss, g_n, k2))
    return _Classical(lam_r, budget, allowed, noise, q_room2, snr_total, fixed2, q_room2 > 0.0, feasible, bits,
                      bits_noiseless, np.where(snr_given, bits_snr, np.nan))


@dataclass(frozen=True)
class QuantiserErrors:
    """The real quantiser's exact worst case as the error model of :mod:`gyrocalc.search`.

    Flat arrays, one entry per design point, referred to the ADC input; the methods are
    the face the searches ask (see :mod:`gyrocalc.search`).
    """

    a_min: np.ndarray
    a_max: np.ndarray
    c: np.ndarray
    r: np.ndarray
    fs: np.ndarray
    loss: np.ndarray
    m: np.ndarray
    lam_r: np.ndarray
    noise_gain: np.ndarray
    ratio: np.ndarray
    phase: np.ndarray
    adc_v: np.ndarray
    adc_lsb: np.ndarray
    adc_snr: np.ndarray

    @classmethod
    def of(cls, point, lam_r, shape) -> "QuantiserErrors":
        """The model of a :class:`~gyrocalc.point.DesignPoint` over ``shape``, flattened."""
        ch, sa, cv = point.channels, point.sampling, point.converter
        cols = (ch.amplitude_min_adc_v, ch.amplitude_max_adc_v, ch.noise_ratio, ch.correlation, cv.full_scale_v,
                cv.enob_loss, sa.samples_per_estimate, lam_r, sa.noise_gain, sa.frequency_ratio,
                sa.carrier_phase_rad, cv.noise_v, cv.noise_lsb, cv.snr_db)
        return cls(*(np.ravel(np.broadcast_to(x, shape)) for x in cols))

    def design_rows(self) -> tuple:
        """The columns that identify a design apart from its noise (and target)."""
        return self.a_min, self.a_max, self.c, self.r, self.fs, self.loss, self.m

    def quick_is_exact(self, i):
        """Where the quick evaluation is the full one: the coefficient of these points comes
        from the shipped table (equal channels' noise, |r| within it) whatever the noise,
        bits and dither."""
        from .torus_table import RHO_MAX

        return (self.c[i] == 1.0) & (np.abs(self.r[i]) <= RHO_MAX)

    def lsb(self, bits, i, scale=1.0):
        """``scale`` times the step of the points ``i`` at ``bits``. [V]"""
        return scale * 2.0 * self.fs[i] / np.exp2(bits - self.loss[i])

    def own_noise(self, bits, i):
        """The ADC's own per-sample noise at ``bits`` (NaN: no such ADC). [V rms]"""
        return adc_sample_noise(bits, self.fs[i], self.loss[i], adc_noise_v=self.adc_v[i], adc_noise_lsb=self.adc_lsb[i],
                                adc_snr_db=self.adc_snr[i])

    def independent_noise(self, bits, i):
        """Independent noise of an estimate: quantisation plus the ADC's own. [V]"""
        step = self.lsb(bits, i)
        own = self.own_noise(bits, i)
        return np.sqrt(self.noise_gain[i] * (step * step / 12.0 + own * own))

    def classical_error(self, i, noise, q):
        """The classical worst case (13) with independent noise ``q``. [rad]"""
        return np.sqrt(q * q + noise * noise * self.lam_r[i]) / self.a_min[i]

    def classical_noise(self, i, target, q):
        """The classical inverse: the analog noise that gives ``target`` with ``q``. [V]"""
        return np.sqrt(np.maximum((target * self.a_min[i]) ** 2 - q * q, 0.0) / self.lam_r[i])

    def exactly_classical(self, j, noise, bits, dither):
        """Where the per-sample noise with ``dither`` makes the classical moments exact."""
        from .quantiser import is_classical

        step = self.lsb(bits, j)
        sp = noise / np.sqrt(self.noise_gain[j]) / step
        s1, s2 = np.hypot(sp, dither / step), np.hypot(self.c[j] * sp, dither / step)
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = np.where((s1 > 0) & (s2 > 0), self.r[j] * self.c[j] * sp * sp / (s1 * s2), 0.0)
        return is_classical(s1, s2, rho)

    def error(self, i, noise, bits, dither=0.0, *, coarse=False, adc=True, clipping=True):
        """Exact worst-case 1-sigma RMS error of the points ``i`` (inf: no such ADC). [rad]

        ``noise`` and ``bits`` may be 2-D (points, candidates); ``adc`` adds the ADC's
        own noise (a dither, independent per channel, at these bits) to ``dither``;
        ``clipping`` False leaves out the clipped arc's raise (a lower bound, for screening).
        """
        from .quantiser import Readout, worst_case

        ix = (slice(None),) + (None,) * (np.ndim(noise) - 1) if np.ndim(noise) > 1 else slice(None)
        sel = lambda x: x[i][ix]  # noqa: E731
        impossible = False
        if adc:
            own = adc_sample_noise(bits, sel(self.fs), sel(self.loss), adc_noise_v=sel(self.adc_v),
                                   adc_noise_lsb=sel(self.adc_lsb), adc_snr_db=sel(self.adc_snr))
            # an SNR better than the resolution allows: that ADC does not exist
            impossible = np.isnan(own) & np.isfinite(bits)
            dither = np.sqrt(np.asarray(dither, dtype=float) ** 2 + np.nan_to_num(own) ** 2)
        readout = Readout(sel(self.a_min), sel(self.a_max), noise, sel(self.r), sel(self.c), bits, sel(self.fs),
                          sel(self.loss), sel(self.m), dither, sel(self.ratio), sel(self.phase))
        e = worst_case(readout, coarse=coarse, clipping=clipping)
        return np.where(impossible, np.inf, e)


def _columns(point, cl: _Classical, ex: dict) -> dict:
    """The output columns of :func:`budget` from the classical budget and the exact search."""
    # the real quantiser may miss the target at any resolution (a clipping read-out)
    feasible = cl.feasible & np.isfinite(ex["bits"])
    from .levers import lever_columns

    return {**_angle_columns(point, cl, ex, feasible), **_converter_columns(point, cl, ex, feasible),
            **lever_columns(point, cl.feasible, feasible, clip_sigmas=CLIP_SIGMAS)}


def _angle_columns(point, cl: _Classical, ex: dict, feasible) -> dict:
    """The bits, sensitivity, noise floors and achieved errors of each point."""
    ch, sa, cv, t = point.channels, point.sampling, point.converter, point.target
    fs, loss, g_n, noise, lam_r = cv.full_scale_v, cv.enob_loss, sa.noise_gain, cl.noise, cl.lam_r
    bits = ex["bits"]
    q = 2.0 * fs / np.exp2(bits - loss) * np.sqrt(g_n / 12.0)
    achieved = ex["achieved"]
    ref = ch.reference_v
    with np.errstate(invalid="ignore"):
        limit_adc_db = _db(np.sqrt(np.maximum(cl.budget * cl.budget - cl.fixed2, 0.0) / lam_r) / ref)
    # where infeasible: the floor that leaves room for this ADC's own noise (none where it alone fills the
    # budget, nor where the noise is not what misses: gyrocalc.levers)
    required_db = np.where(feasible, _db(ex["n_max"] / ref), np.where(cl.feasible, np.nan, limit_adc_db))
    sens = ex["n_max"] / ch.gain
    dens_bw = np.where(np.isfinite(sa.density_bandwidth_hz), sa.density_bandwidth_hz, sa.bandwidth_hz)
    a_needed = np.where(ch.reference_scales_with_amplitude, np.nan,
                        noise * np.sqrt(lam_r) / (t.sigma_rad * ch.gain))
    return {
        "noise_floor_db": ch.noise_floor_db,
        "noise_v": noise,
        "feasible": feasible,
        "adc_bits": bits,
        # NaN where no bits meet the target (the classical count may exist: a clipping read-out)
        "adc_bits_classical": np.where(feasible, cl.bits, np.nan),
        "ideal_snr_db": np.round(ideal_snr_db(bits), 2),
        "lsb_v": lsb(bits, fs, loss),
        "quantisation_noise_v": q,
        "sensitivity_v": sens,
        "sensitivity_v_per_sqrt_hz": sens / np.sqrt(dens_bw),
        "noise_floor_required_db": required_db,
        "margin_db": required_db - ch.noise_floor_db,
        "noise_floor_lowest_db": _db(ex["n_min"] / ref),
        "achieved_sigma_rad": achieved,
        "achieved_angle_error_rad": t.level_k * achieved,
        "floor_sigma_rad": noise * np.sqrt(lam_r) / ch.amplitude_min_adc_v,
        "amplitude_min_required_v": a_needed,
    }


def _converter_columns(point, cl: _Classical, ex: dict, feasible) -> dict:
    """Dithering, the ADC's own noise (as it is and as allowed), the dither found, the limits."""
    from .stages.converter import nsd_of_noise, snr_of_noise

    ch, sa, cv, t = point.channels, point.sampling, point.converter, point.target
    fs, loss, g_n, noise = cv.full_scale_v, cv.enob_loss, sa.noise_gain, cl.noise
    m_eff = 1.0 / g_n
    bits = ex["bits"]
    adc_now = adc_sample_noise(bits, fs, loss, adc_noise_v=cv.noise_v, adc_noise_lsb=cv.noise_lsb, adc_snr_db=cv.snr_db)
    # the largest ADC noise per sample (beside the quantisation) that still meets the
    # target with these bits and this analog noise
    step = lsb(bits, fs, loss)
    adc_allowed = ex["adc_allowed"]
    # where the front end alone leaves no room: the SNR any ADC would need
    with np.errstate(invalid="ignore", divide="ignore"):
        total_allowed = np.sqrt(np.maximum(cl.q_room2, 0.0) / g_n)
        snr_required = np.where(feasible, snr_of_noise(adc_allowed, step, fs),
                                np.where(cl.feasible_fe, 20.0 * np.log10(fs / np.sqrt(2.0) / total_allowed), np.nan))
    return {
        # the quantiser sees the per-sample noise n sqrt(M) (n is the noise of the
        # M-sample estimate); 1.0 / 0.0, NaN where infeasible (no ADC, so no question)
        "dithered": np.where(feasible, (np.sqrt(noise * noise * m_eff + adc_now * adc_now) >= 0.5 * step)
                             .astype(float), np.nan),
        "sample_noise_v": noise * np.sqrt(m_eff),
        "adc_noise_v": np.where(feasible, adc_now, np.nan),
        "adc_noise_allowed_v": np.where(feasible, adc_allowed, np.nan),
        "adc_snr_required_db": snr_required,
        "adc_noise_density_allowed_db": np.where(feasible, nsd_of_noise(adc_allowed, fs, sa.sample_rate_hz), np.nan),
        "adc_bits_with_dither": ex["dither_bits"],
        "dither_v": ex["dither_v"],
        "dither_lsb": ex["dither_v"] / lsb(ex["dither_bits"], fs, loss),
        "achieved_with_dither_rad": t.level_k * ex["dither_achieved"],
        "allowed_noise_v": cl.allowed,
        "noise_floor_limit_db": _db(cl.allowed / ch.reference_v),
        "adc_bits_noiseless_front_end": ex["bits_noiseless"],
    }




def _limit_columns(point, cl: _Classical, problem, out: dict, shares) -> dict:
    """The requirement set that holds together and the bits apart, in the spec's terms
    (:mod:`gyrocalc.allocation`)."""
    from .allocation import joint_limits, target_bits
    from .stages.converter import nsd_of_noise, snr_of_noise

    ch, sa, cv = point.channels, point.sampling, point.converter
    shape = np.shape(out["adc_bits"])
    flat = lambda x: np.ravel(np.broadcast_to(x, shape))  # noqa: E731
    bits, adc_now = flat(out["adc_bits"]), flat(out["adc_noise_v"])
    bits_snr = np.where(np.isfinite(bits), flat(cl.bits_snr), np.nan)
    lim = joint_limits(problem, bits, adc_now, *shares)
    cols = {k: v.reshape(shape) for k, v in lim.items()}
    cols["adc_bits_target"] = target_bits(problem, bits, adc_now, bits_snr).reshape(shape)
    cols["adc_bits_snr"] = bits_snr.reshape(shape)
    cols["adc_enob"] = np.broadcast_to(np.where(np.isfinite(cv.snr_db) & np.isfinite(bits.reshape(shape)),
                                                (cv.snr_db - 1.76) / 6.02, np.nan), shape)
    n_l, a_l, n_bits = cols["limit_noise_v"], cols["limit_adc_noise_v"], cols["limit_bits"]
    step = lsb(n_bits, cv.full_scale_v, cv.enob_loss)
    dens_bw = np.where(np.isfinite(sa.density_bandwidth_hz), sa.density_bandwidth_hz, sa.bandwidth_hz)
    cols["limit_noise_floor_db"] = _db(n_l / ch.reference_v)
    cols["limit_sensitivity_v"] = n_l / ch.gain
    cols["limit_sensitivity_v_per_sqrt_hz"] = n_l / ch.gain / np.sqrt(dens_bw)
    cols["limit_adc_noise_lsb"] = a_l / step
    cols["limit_adc_snr_db"] = snr_of_noise(a_l, step, cv.full_scale_v)
    cols["limit_adc_noise_density_db"] = np.where(a_l > 0, nsd_of_noise(a_l, cv.full_scale_v, sa.sample_rate_hz),
                                                  -np.inf)
    return cols


#: The per-case output keys, in output order (JSON, CSV columns, sweep rows).
CASE_KEYS = (
    "noise_floor_db",
    "feasible",
    "adc_bits",
    "ideal_snr_db",
    "lsb_v",
    "quantisation_noise_v",
    "sensitivity_v",
    "sensitivity_v_per_sqrt_hz",
    "noise_floor_required_db",
    "margin_db",
    "noise_floor_lowest_db",
    "achieved_sigma_rad",
    "achieved_angle_error_rad",
    "floor_sigma_rad",
    "amplitude_min_required_v",
    "dithered",
    "adc_bits_classical",
    "adc_bits_with_dither",
    "dither_v",
    "dither_lsb",
    "achieved_with_dither_rad",
    "sample_noise_v",
    "adc_noise_v",
    "adc_noise_allowed_v",
    "adc_snr_required_db",
    "adc_noise_density_allowed_db",
    # why an infeasible point is, and what would make it feasible (gyrocalc.levers)
    "limited_by",
    "lever_noise_floor_db",
    "lever_noise_density_v_per_sqrt_hz",
    "lever_adc_snr_db",
    "lever_adc_noise_density_db",
    "lever_amplitude_min_v",
    "lever_full_scale_v",
    "lever_gain",
)

#: The requirement set that holds together (:mod:`gyrocalc.allocation`) and the bits the
#: target needs apart from those the datasheet SNR implies: solve's cases (not a sweep's).
ALLOCATION_KEYS = (
    "adc_bits_target",
    "adc_bits_snr",
    "adc_enob",
    "limit_bits",
    "limit_scale",
    "limit_noise_v",
    "limit_noise_floor_db",
    "limit_sensitivity_v",
    "limit_sensitivity_v_per_sqrt_hz",
    "limit_adc_noise_v",
    "limit_adc_noise_lsb",
    "limit_adc_snr_db",
    "limit_adc_noise_density_db",
    "limit_sigma_rad",
    "limit_share_front_end",
    "limit_share_adc_noise",
    "limit_share_quantisation",
)

# keys that are meaningless where the case is infeasible
_NEEDS_BITS = {"adc_bits", "ideal_snr_db", "lsb_v", "quantisation_noise_v", "sensitivity_v",
               "sensitivity_v_per_sqrt_hz", "achieved_sigma_rad", "achieved_angle_error_rad", "dithered",
               "adc_bits_classical", "adc_bits_with_dither", "dither_v", "dither_lsb", "achieved_with_dither_rad",
               "noise_floor_lowest_db", "adc_noise_v", "adc_noise_allowed_v", "adc_noise_density_allowed_db",
               *ALLOCATION_KEYS}
#: integer-valued columns (None where there is no number)
INT_KEYS = {"adc_bits", "adc_bits_classical", "adc_bits_with_dither", "adc_bits_noiseless_front_end",
            "adc_bits_target", "adc_bits_snr", "limit_bits"}


def _scalar(key, value, feasible):
    v = value.item() if isinstance(value, np.ndarray) else value
    if isinstance(v, str):
        return str(v) or None
    if key in _NEEDS_BITS and not feasible:
        return None
    if key in ("feasible", "dithered"):
        return bool(v)
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if key in INT_KEYS:
        return int(v)
    return float(v)


@dataclass(frozen=True)
class Requirements:
    """What the target demands, independent of the noise floor.

    Attributes
    ----------
    target_angle_error_rad : float
        The target as given (rotation or electrical angle), at ``level``. [rad]
    target_level : str
        ``"1 sigma"``, ``"3 sigma"`` or the coverage probability.
    level_k : float
        Coverage factor k. [-]
    target_electrical_rad : float
        Allowed electrical-angle error at the level, alpha* = n K psi* for rotation. [rad]
    target_sigma_rad : float
        Allowed 1-sigma electrical-angle error, alpha*/k. [rad]
    worst_case_amplitude_v : float
        A_min at the input stage. [V]
    worst_case_angle_rad : float
        Electrical angle in [0, pi) where (13) is largest. [rad]
    full_scale_v : float
        ADC full scale. [V]
    noise_reference : str
        What the noise floors are relative to: full_scale, max_amplitude, min_amplitude, 1 V.
    reference_v : float
        What 0 dB of noise floor means, at the ADC input. [V]
    allowed_noise_v : float
        Allowed total noise per channel at the ADC input, sigma_tot*. [V rms]
    noise_floor_limit_db : float
        Noise floor above which no ADC resolution meets the target. [dB]
    adc_bits_noiseless_front_end : int or None
        Bits needed if the front end added no noise (None if no finite number). [bit]
    allocation_rule : str
        How the requirement set (the cases' ``limit_*``) splits the noise's share of the
        target: ``equal_margin`` or ``shares`` (:mod:`gyrocalc.allocation`).
    adc_noise_key : str or None
        How the spec gives the converter's own noise (``snr``, ``noise_density``,
        ``transition_noise``; None: not at all), the form its limit is stated in.

    The gyro-level fields (``target_kind`` on) state the target as white angle noise in
    the target's frame; ``target_decided_by`` says which target sets the noise's sigma
    (``angle_error`` or the noise target), ``target_noise_sigma_rad`` is the noise
    target per estimate, and ``target_angle_random_walk_rad_per_sqrt_s`` (and the same
    as a rate noise density) the ARW line the target's white angle noise touches at
    ``tau_min_s``.
    """

    target_angle_error_rad: float
    target_level: str
    level_k: float
    target_electrical_rad: float
    target_sigma_rad: float
    worst_case_amplitude_v: float
    worst_case_angle_rad: float
    full_scale_v: float
    noise_reference: str
    reference_v: float
    allowed_noise_v: float
    noise_floor_limit_db: float
    adc_bits_noiseless_front_end: int | None
    target_kind: str = "angle_error"
    target_frame: str = "electrical"
    demodulation: str = "crest"
    samples_per_estimate: int = 1
    noise_gain: float = 1.0
    sample_rate_hz: float | None = None
    carrier_hz: float | None = None
    estimate_rate_hz: float | None = None
    bandwidth_hz: float | None = None
    processing_gain_db: float | None = None
    noise_density_input_v_per_sqrt_hz: float | None = None
    allan_tau_s: float = 1.0
    target_angle_noise_density_rad_per_sqrt_hz: float | None = None
    target_angle_white_noise_rad: float | None = None
    target_allan_deviation_rad_per_s: float | None = None
    allocation_rule: str = "equal_margin"
    adc_noise_key: str | None = None
    target_noise_kind: str | None = None
    target_decided_by: str = "angle_error"
    target_noise_sigma_rad: float | None = None
    tau_min_s: float = 1.0
    target_angle_random_walk_rad_per_sqrt_s: float | None = None
    target_rate_noise_density_rad_per_s_per_sqrt_hz: float | None = None


#: gyro-level figures of each case, in the target's frame (Requirements.target_frame)
GYRO_KEYS = ("achieved_angle_noise_density_rad_per_sqrt_hz", "achieved_angle_white_noise_rad",
             "achieved_allan_deviation_rad_per_s", "achieved_angle_random_walk_rad_per_sqrt_s",
             "achieved_rate_noise_density_rad_per_s_per_sqrt_hz")


@dataclass(frozen=True)
class Case:
    """The design for one noise floor. Attributes are :data:`CASE_KEYS` (SI, dB, rad).

    ``adc_bits`` is the smallest resolution whose exact worst-case error (the real
    quantiser's statistics, :mod:`gyrocalc.quantiser`) meets the target, and
    ``achieved_*`` that worst case; ``adc_bits_classical`` is what the LSB/sqrt(12)
    model alone would ask for (never more). Where added dither lets fewer bits meet the
    target, ``adc_bits_with_dither`` is the fewest, ``dither_v`` the dither to add (per
    sample, at the ADC input, independent between the channels; ``dither_lsb`` in LSB of
    that resolution) and ``achieved_with_dither_rad`` the worst case then; all None
    otherwise. ``sensitivity_v`` is the largest analog noise with which ``adc_bits`` still
    meet the target; ``noise_floor_lowest_db`` the lowest floor with which they still do,
    where less noise would leave the quantiser undithered enough to miss (None where even
    a noiseless front end meets the target with these bits).

    The requirement set that holds together (:mod:`gyrocalc.allocation`): ``limit_bits``
    and the analog noise (``limit_noise_v`` at the ADC, ``limit_noise_floor_db``,
    ``limit_sensitivity_v`` at the input and its density) and the converter's own noise
    (``limit_adc_noise_v`` per sample, as ``limit_adc_snr_db`` and
    ``limit_adc_noise_density_db``) that meet the target when all sit at their limits
    (``limit_sigma_rad``, the target less at most 1e-7 relative), each raised by
    ``limit_scale`` from its direction, and each item's share of the noise's variance.
    ``adc_bits_target`` is what the target needs with the converter's own noise held as
    it is, ``adc_bits_snr`` the fewest bits a datasheet SNR allows, ``adc_enob`` that
    SNR's (SNR - 1.76) / 6.02. These are None in a sweep.

    ``adc_bits`` and the quantities that depend on it are None when not feasible;
    ``noise_floor_required_db`` is then the noise-floor limit and ``margin_db`` how far
    the given floor is above it, and ``amplitude_min_required_v`` the smallest amplitude
    that an ideal ADC would make work.
    """

    noise_floor_db: float
    feasible: bool
    adc_bits: int | None
    ideal_snr_db: float | None
    lsb_v: float | None
    quantisation_noise_v: float | None
    sensitivity_v: float | None
    sensitivity_v_per_sqrt_hz: float | None
    noise_floor_required_db: float
    margin_db: float
    noise_floor_lowest_db: float | None
    achieved_sigma_rad: float | None
    achieved_angle_error_rad: float | None
    floor_sigma_rad: float
    amplitude_min_required_v: float | None
    dithered: bool | None
    adc_bits_classical: int | None = None
    adc_bits_with_dither: int | None = None
    dither_v: float | None = None
    dither_lsb: float | None = None
    achieved_with_dither_rad: float | None = None
    sample_noise_v: float | None = None
    adc_noise_v: float | None = None
    adc_noise_allowed_v: float | None = None
    adc_snr_required_db: float | None = None
    adc_noise_density_allowed_db: float | None = None
    limited_by: str | None = None
    lever_noise_floor_db: float | None = None
    lever_noise_density_v_per_sqrt_hz: float | None = None
    lever_adc_snr_db: float | None = None
    lever_adc_noise_density_db: float | None = None
    lever_amplitude_min_v: float | None = None
    lever_full_scale_v: float | None = None
    lever_gain: float | None = None
    achieved_angle_noise_density_rad_per_sqrt_hz: float | None = None
    achieved_angle_white_noise_rad: float | None = None
    achieved_allan_deviation_rad_per_s: float | None = None
    adc_bits_target: int | None = None
    adc_bits_snr: int | None = None
    adc_enob: float | None = None
    limit_bits: int | None = None
    limit_scale: float | None = None
    limit_noise_v: float | None = None
    limit_noise_floor_db: float | None = None
    limit_sensitivity_v: float | None = None
    limit_sensitivity_v_per_sqrt_hz: float | None = None
    limit_adc_noise_v: float | None = None
    limit_adc_noise_lsb: float | None = None
    limit_adc_snr_db: float | None = None
    limit_adc_noise_density_db: float | None = None
    limit_sigma_rad: float | None = None
    limit_share_front_end: float | None = None
    limit_share_adc_noise: float | None = None
    limit_share_quantisation: float | None = None
    achieved_angle_random_walk_rad_per_sqrt_s: float | None = None
    achieved_rate_noise_density_rad_per_s_per_sqrt_hz: float | None = None


@dataclass(frozen=True)
class Solution:
    """Result of :func:`solve`: the requirements, one case per noise floor, warnings."""

    requirements: Requirements
    cases: tuple[Case, ...]
    warnings: tuple[str, ...] = ()
    source: str = ""
    method: str = "linear"
    amplitude_max_v: float = float("inf")
    systematics: object = None

    def as_dict(self) -> dict:
        """JSON-ready mapping with stable key order."""
        out = {
            "source": self.source,
            "method": self.method,
            "requirements": {f.name: getattr(self.requirements, f.name) for f in fields(Requirements)},
            "cases": [{k: getattr(c, k) for k in CASE_KEYS + GYRO_KEYS + ALLOCATION_KEYS} for c in self.cases],
            "warnings": list(self.warnings),
        }
        if self.systematics is not None:
            b = self.systematics
            out["systematics"] = {
                "share": b.share, "systematic_rad": b.systematic_rad, "noise_rad": b.noise_rad,
                "worst_at_requirements_rad": b.worst_rad, "rms_at_requirements_rad": b.rms_rad,
                "not_budgeted": list(b.not_budgeted),
                "terms": [{"name": t.name, "bounds": t.bounds, "requirement": t.requirement, "unit_si_per": t.per_unit,
                           "unit": t.unit, "share_fraction": t.share_fraction, "share_rad": t.share_rad,
                           "calibrated": t.calibrated, "inl_c3_per_v2": t.inl_c3_per_v2} for t in b.terms],
            }
            if not b.allocated:      # a pure noise target: the terms reported, not allocated
                out["systematics"]["allocated"] = False
                out["systematics"]["effects"] = [
                    {"name": e.name, "magnitude": e.magnitude, "unit": e.unit, "unit_si_per": e.per_unit,
                     "angle_error_rad": e.angle_error_rad, "scale_factor": e.scale_factor, "random": e.random}
                    for e in b.effects]
        return out


def spec_arrays(spec, values: dict | None = None, *, dithered: bool = True) -> dict:
    """The keyword arguments of :func:`budget_arrays` for a spec: :func:`gyrocalc.point.resolve`'s
    point as keywords (:meth:`~gyrocalc.point.DesignPoint.keywords`).

    Parameters
    ----------
    spec : gyrocalc.spec.Spec
    values : dict, optional
        Arrays of values that replace spec keys (dotted names, SI units), as a sweep
        gives them; the derived quantities (electrical target, default full scale, noise
        reference) follow them with the rules of :class:`~gyrocalc.spec.Spec`.
    dithered : bool
        As :func:`gyrocalc.point.resolve`.
    """
    from .point import resolve

    return resolve(spec, values, dithered=dithered).keywords()


def spec_budget(spec, values=None, *, dither_search=True, allocation=False):
    """:func:`budget_arrays` of a spec (and swept ``values``), the systematic terms' rule applied.

    With terms listed under ``systematics`` the noise gets its share of the target: in
    quadrature where the chosen ADC is dithered, and linearly where it is not (its own
    error then adds to the terms'; :mod:`gyrocalc.systematics`), so those points are
    solved again with the linear rule. ``allocation`` adds the requirement set that
    holds together, by the spec's ``allocation`` shares or equal margin (``budget``'s
    ``allocation``).

    Returns
    -------
    out : dict of ndarray
        As :func:`budget_arrays`.
    linear_rule : ndarray of bool
        Where the linear rule applied.
    """
    from .point import resolve

    shares = None
    if allocation:
        a = spec.allocation
        shares = (np.nan, np.nan) if a is None else (a.front_end, a.adc_noise)
    out = budget(resolve(spec, values), dither_search=dither_search, allocation=shares)
    # the points' shape: a swept key the noise floor does not vary with (a correlation) shapes the rest
    shape = np.broadcast_shapes(np.shape(out["noise_floor_db"]), np.shape(out["dithered"]))
    linear_rule = np.zeros(shape, dtype=bool)
    if spec.systematics is not None:
        undithered = np.broadcast_to(np.asarray(out["dithered"]) == 0.0, shape)
        if undithered.any():
            lin = budget(resolve(spec, values, dithered=False), dither_search=dither_search, allocation=shares)
            out = {k: np.where(undithered, lin[k], v) if np.ndim(v) else v for k, v in out.items()}
            linear_rule = undithered
    return out, linear_rule


def solve(spec, *, source: str = "", method: str = "linear") -> Solution:
    """Invert the worst-case angle error for every noise floor of a spec.

    The spec is resolved into a design point and searched (:func:`spec_budget`), then
    its figures are gathered: the requirements, one case per noise floor, the read-out's
    and the gyro's figures, the exact statistics' pass or the linear model's check, the
    warnings and the systematic terms' allocation.

    Parameters
    ----------
    spec : gyrocalc.spec.Spec
        A validated spec.
    source : str
        Where the spec came from, echoed in the result.
    method : {'linear', 'exact'}
        ``linear`` inverts the worst case of (13) in closed form; ``exact`` inverts the
        exact worst-case RMS error (seed (3), (4), bias included) by root-finding in the
        allowed noise, starting from the linear answer.

    Returns
    -------
    Solution
    """
    if method == "exact":
        from .limits import check_exact_floors

        check_exact_floors(len(spec.noise_floor))      # before any work
    out, linear_rule = spec_budget(spec, None, allocation=True)
    req, cases = _chain_figures(spec, _requirements(spec, out), _cases(out))
    if method == "exact":
        req, cases = _exact_pass(spec, req, cases)
        warnings = []
    elif method == "linear":
        warnings = _departure_warnings(spec, cases)
    else:
        raise ValueError(f"unknown method {method!r}; expected 'linear' or 'exact'")
    warnings += _range_warnings(spec, cases)
    req = replace(req, allocation_rule="equal_margin" if spec.allocation is None else "shares",
                  adc_noise_key=next((k for k in ("snr", "noise_density", "transition_noise")
                                      if getattr(spec.adc, k) is not None), None))
    return Solution(req, tuple(cases), tuple(warnings), source, method, spec.amplitude.max,
                    _allocation(spec, cases, linear_rule))


def _cases(out: dict) -> list:
    """One :class:`Case` per design point of :func:`budget`'s columns."""
    shape = out["noise_floor_db"].shape
    keys = CASE_KEYS + tuple(k for k in ALLOCATION_KEYS if k in out)
    cols = {k: np.broadcast_to(out[k], shape).ravel() for k in keys}
    return [Case(**{k: _scalar(k, cols[k][i], bool(cols["feasible"][i])) for k in keys})
            for i in range(out["noise_floor_db"].size)]


def _requirements(spec, out: dict) -> Requirements:
    """What the target demands (it does not depend on the noise floor)."""
    first = {k: np.ravel(out[k])[0] for k in ("allowed_noise_v", "noise_floor_limit_db",
                                              "adc_bits_noiseless_front_end")}
    return Requirements(
        target_angle_error_rad=spec.target.angle_error,
        target_level=spec.target.level.text,
        level_k=spec.target.level.k,
        target_electrical_rad=spec.target_electrical_rad,
        target_sigma_rad=spec.target_sigma_rad,
        worst_case_amplitude_v=spec.amplitude.min,
        worst_case_angle_rad=float(worst_case_angle(1.0, spec.channel_noise_ratio, spec.correlation)),
        full_scale_v=spec.full_scale_v,
        noise_reference=spec.noise_reference,
        reference_v=spec.reference_v,
        allowed_noise_v=float(first["allowed_noise_v"]),
        noise_floor_limit_db=float(first["noise_floor_limit_db"]),
        adc_bits_noiseless_front_end=_scalar("adc_bits", first["adc_bits_noiseless_front_end"], True),
    )


def _exact_pass(spec, req: Requirements, cases: list) -> tuple:
    """``--method exact``: every case and the noise-floor limit redone with the exact statistics."""
    ex = _Exact(spec, req.allowed_noise_v)
    cases = [_exact_case(spec, c, ex) for c in cases]
    limit = ex.limit
    limit_db = 20 * np.log10(limit / spec.reference_v) if np.isfinite(limit) else np.inf
    req = replace(req, allowed_noise_v=float(limit), noise_floor_limit_db=float(limit_db),
                  adc_bits_noiseless_front_end=ex.noiseless_bits(), worst_case_angle_rad=ex.worst_angle())
    return req, cases


def _departure_warnings(spec, cases: list) -> list:
    """Where the linear model (13) is off by more than 1 % from the exact statistics."""
    warnings = []
    for c in cases:
        dep = linear_model_departure(spec, c)
        if dep is not None and abs(dep) > 0.01:
            warnings.append(
                f"noise floor {c.noise_floor_db:g} dB: the linear model (13) is off by {100 * dep:+.1f} % "
                "from the exact statistics at this design point; use --method exact")
    return warnings


def _range_warnings(spec, cases: list) -> list:
    """Bits beyond any converter, and an ADC that clips or leaves too little noise headroom."""
    warnings = []
    for c in cases:
        if c.feasible and c.adc_bits > MAX_PRACTICAL_BITS:
            warnings.append(
                f"noise floor {c.noise_floor_db:g} dB: {c.adc_bits} bits is beyond any ADC "
                f"(> {MAX_PRACTICAL_BITS}); raise the amplitude or relax the target")
    peak = spec.front_end.gain * spec.amplitude.max
    feasible_noise = [spec.reference_v * 10 ** (c.noise_floor_db / 20) for c in cases if c.feasible]
    headroom = CLIP_SIGMAS * max(feasible_noise, default=0.0) * np.sqrt(spec.adc.samples_per_estimate)
    if peak > spec.full_scale_v:
        warnings.append(f"the largest amplitude at the ADC ({peak:g} V) exceeds the full scale "
                        f"({spec.full_scale_v:g} V): the ADC clips")
    elif peak + headroom > spec.full_scale_v:
        warnings.append(
            f"the largest amplitude at the ADC ({peak:g} V) leaves less than {CLIP_SIGMAS:g} sigma of noise "
            f"headroom below the full scale ({spec.full_scale_v:g} V"
            + (", the default gain * amplitude.max + 2 dB" if spec.adc.full_scale is None else "")
            + "): noise peaks clip; set adc.full_scale with headroom (`gyrocalc check` fails on this)")
    return warnings


def _allocation(spec, cases: list, linear_rule):
    """The systematic terms' allocation at the first feasible case (None without terms)."""
    if spec.systematics is None:
        return None
    from .systematics import allocate

    idx = next((i for i, c in enumerate(cases) if c.feasible), None)
    # the terms at the requirement set's resolution (an INL in LSB is one at those bits)
    bits = None if idx is None else (cases[idx].limit_bits or cases[idx].adc_bits)
    return allocate(spec, adc_bits=bits,
                    dithered=True if idx is None else not bool(np.ravel(linear_rule)[idx]))


def _finite(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _chain_figures(spec, req, cases):
    """The read-out timing and the gyro-level figures (target and achieved, target's frame).

    The target's figures are those of the noise target where one is given (else of the
    angle_error target's sigma); ``target_decided_by`` names the target that sets the
    noise's 1-sigma error.
    """
    from .gyro import gyro_figures

    t = spec.timing
    frame = spec.target.angle
    fe = t.estimate_rate_hz
    tau_min = spec.target.tau_min_s
    tau = spec.target.allan_deviation.tau if spec.target.allan_deviation is not None else tau_min
    if math.isfinite(fe):
        tau, tau_min = max(tau, 1.0 / fe), max(tau_min, 1.0 / fe)
    kw = dict(estimate_rate_hz=fe, tau_s=tau, frame=frame, mode_number=spec.sensor.mode_number,
              angular_gain=spec.sensor.angular_gain, tau_min_s=tau_min)

    def figures(sigma_el):
        f = gyro_figures(sigma_el, **kw)
        return (_finite(f.angle_noise_density_rad_per_sqrt_hz), _finite(f.angle_white_noise_rad),
                _finite(f.allan_deviation_rad_per_s), _finite(f.angle_random_walk_rad_per_sqrt_s),
                _finite(f.rate_noise_density_rad_per_s_per_sqrt_hz))

    noise_el = spec.noise_target_electrical_rad
    decided = spec.target.noise_kind or "angle_error"
    if spec.target.accuracy and noise_el is not None:
        from .systematics import noise_target   # only here: its terms' models are a heavy import

        # the noise target decides where it asks less than the angle_error's share
        decided = spec.target.noise_kind if noise_el < noise_target(spec) else "angle_error"
    tg = figures(spec.target_sigma_rad if noise_el is None else noise_el)
    to_frame = (1.0 if frame != "rotation" else 1.0 / (spec.sensor.mode_number * spec.sensor.angular_gain))
    req = replace(req, target_kind=spec.target.kind, target_frame=frame, demodulation=t.scheme,
                  samples_per_estimate=t.samples_per_estimate, noise_gain=t.noise_gain,
                  sample_rate_hz=_finite(t.sample_rate_hz), carrier_hz=_finite(t.carrier_hz),
                  estimate_rate_hz=_finite(fe), bandwidth_hz=_finite(t.bandwidth_hz),
                  processing_gain_db=_finite(t.processing_gain_db),
                  noise_density_input_v_per_sqrt_hz=spec.front_end.noise_density, allan_tau_s=tau,
                  target_angle_noise_density_rad_per_sqrt_hz=tg[0], target_angle_white_noise_rad=tg[1],
                  target_allan_deviation_rad_per_s=tg[2], target_noise_kind=spec.target.noise_kind,
                  target_decided_by=decided,
                  target_noise_sigma_rad=None if noise_el is None else noise_el * to_frame, tau_min_s=tau_min,
                  target_angle_random_walk_rad_per_sqrt_s=tg[3], target_rate_noise_density_rad_per_s_per_sqrt_hz=tg[4])
    out = []
    for c in cases:
        if c.feasible and c.achieved_sigma_rad is not None:
            a = figures(c.achieved_sigma_rad)
            c = replace(c, achieved_angle_noise_density_rad_per_sqrt_hz=a[0], achieved_angle_white_noise_rad=a[1],
                        achieved_allan_deviation_rad_per_s=a[2], achieved_angle_random_walk_rad_per_sqrt_s=a[3],
                        achieved_rate_noise_density_rad_per_s_per_sqrt_hz=a[4])
        out.append(c)
    return req, out


# ---------------------------------------------------------------------------------------
# The exact statistics (seed (3), (4)) at the worst case, and their inversion.

#: below this 1-sigma error the linear model (13) is exact to far better than 1 %
#: (its relative error is O((s/A)^2) ~ 1e-4 here), so the exact statistics are skipped
LINEAR_SAFE_SIGMA_RAD = 0.01


def exact_worst_rms(amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, *, n_angles=90):
    """Worst-case RMS angle error over the angle from the exact statistics. [rad]

    Per channel: analog noise n (channel 2: c n) with correlation r, plus independent
    quantisation noise q; the totals are s1^2 = n^2 + q^2, s2^2 = c^2 n^2 + q^2 with
    correlation r c n^2 / (s1 s2). The RMS includes the bias, which the linear model
    neglects. The statistics have period pi in the angle (U -> -U); the maximum is taken
    over ``n_angles`` angles in [0, pi) plus the linear worst angle.

    Parameters
    ----------
    amplitude_v : float
        Envelope amplitude at the ADC. [V]
    noise_v, q_v : array_like
        Analog and quantisation noise of channel 1's envelope estimate. [V]
    channel_noise_ratio, correlation : float
        c and r of the analog noise. [-]
    """
    from .errormodel import angle_error

    res = angle_error(*_angle_grid(amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, n_angles=n_angles),
                      method="exact")
    return res.rms_rad.max(axis=-1)


def channel_totals(noise_v, q_v, channel_noise_ratio, correlation):
    """Total noise per channel and its correlation, quantisation independent per channel.

    s1^2 = n^2 + q^2, s2^2 = c^2 n^2 + q^2, correlation r c n^2 / (s1 s2). The covariance
    q^2 I + n^2 R has the eigenvectors of R, so its worst angle is the analog noise's.

    Returns
    -------
    s1, s2 : ndarray
        [V]
    rho : ndarray
        [-]
    """
    n = np.asarray(noise_v, dtype=float)
    q = np.asarray(q_v, dtype=float)
    c, r = channel_noise_ratio, correlation
    s1 = np.sqrt(n * n + q * q)
    s2 = np.sqrt((c * n) ** 2 + q * q)
    return s1, s2, r * c * n * n / (s1 * s2)


def _angle_grid(amplitude_v, noise_v, q_v, c, r, *, n_angles):
    """(u1, u2, s1, s2, rho) over angles in [0, pi) plus the linear worst angle (last axis)."""
    s1, s2, rho = channel_totals(np.asarray(noise_v, dtype=float)[..., None],
                                 np.asarray(q_v, dtype=float)[..., None], c, r)
    a = np.append(np.linspace(0.0, np.pi, n_angles, endpoint=False), float(worst_case_angle(1.0, c, r)))
    return amplitude_v * np.sin(a), amplitude_v * np.cos(a), s1, s2, rho


def exact_worst_coverage(t_rad, amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, *, n_angles=48):
    """Worst-case (over the angle) probability that |error| <= t, exact distribution. [-]

    Same noise model and angle grid as :func:`exact_worst_rms`; the probability comes
    from the projected-normal distribution of the angle (:func:`gyrocalc._projected.exact_coverage`).
    """
    from ._projected import exact_coverage

    grid = _angle_grid(amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, n_angles=n_angles)
    return exact_coverage(np.asarray(t_rad, dtype=float)[..., None], *grid).min(axis=-1)


class _Exact:
    """The exact criterion for a spec: excess(n, bits) > 0 where the design misses.

    The criterion is the exact worst-case RMS error <= sigma* (bias included), or, for
    a target stated as a coverage probability p, the exact worst-case probability of
    |error| <= alpha* at least p (the exact distribution's quantile instead of k sigma).

    The analog part is exact (seed (3), (4)) with the classical quantisation noise as a
    Gaussian term; the real quantiser enters as the factor by which its exact worst case
    (:func:`gyrocalc.quantiser.worst_case_rms`) exceeds the classical one, both to first
    order, applied to the error (for a coverage target, to the error's scale). Both
    limits are exact: where the noise dithers the quantiser the factor is 1, and where
    the noise is small against the amplitude the exact statistics are the linear ones.
    """

    def __init__(self, spec, lin_limit_v: float):
        self.spec = spec
        from .point import noise_factor, resolve

        share = float(noise_factor(spec, True))
        self.sig = spec.target_sigma_rad * share
        # the read-out's factors: noise gain and sine phases, the ADC's own noise
        p = resolve(spec)
        sa, cv = p.sampling, p.converter
        self._chain = {k: float(np.ravel(v)[0]) for k, v in (
            ("noise_gain", sa.noise_gain), ("frequency_ratio", sa.frequency_ratio),
            ("carrier_phase_rad", sa.carrier_phase_rad), ("adc_noise_v", cv.noise_v),
            ("adc_noise_lsb", cv.noise_lsb), ("adc_snr_db", cv.snr_db))}
        self.a_adc = spec.front_end.gain * spec.amplitude.min
        self.a_max = spec.front_end.gain * spec.amplitude.max
        self.c, self.r = spec.channel_noise_ratio, spec.correlation
        self.lam_r = float(noise_eigen_max(1.0, self.c, self.r))
        self.coverage = spec.target.level.coverage
        self.target = spec.target_electrical_rad * share
        if self.coverage is None:
            reachable = self.sig < np.pi / np.sqrt(3.0) * (1 - 1e-9)  # the RMS of a uniform angle is the most
        else:
            reachable = self.target < np.pi
        self.limit = (root_log(lambda nn: self.excess(nn, None), lin_limit_v / 2, lin_limit_v * 2)
                      if reachable else np.inf)

    def own(self, bits) -> float:
        """The ADC's own per-sample noise at ``bits`` (NaN: no such ADC). [V rms]"""
        ch, spec = self._chain, self.spec
        return float(adc_sample_noise(bits, spec.full_scale_v, spec.adc.enob_loss, adc_noise_v=ch["adc_noise_v"],
                                      adc_noise_lsb=ch["adc_noise_lsb"], adc_snr_db=ch["adc_snr_db"]))

    def q(self, bits):
        """The estimate's independent noise: quantisation and the ADC's own (times sqrt g). [V]"""
        if bits is None:
            return 0.0
        step = float(lsb(bits, self.spec.full_scale_v, self.spec.adc.enob_loss))
        return math.sqrt(self._chain["noise_gain"] * (step * step / 12.0 + self.own(bits) ** 2))

    def factor(self, n, bits) -> float:
        """Exact-quantiser worst case over the classical one (first order). [-]"""
        if bits is None:
            return 1.0
        from .quantiser import Readout, worst_case

        spec, ch = self.spec, self._chain
        q = self.q(bits)
        classical = np.sqrt(q * q + n * n * self.lam_r) / self.a_adc
        real = worst_case(Readout(self.a_adc, self.a_max, n, self.r, self.c, bits, spec.full_scale_v,
                                  spec.adc.enob_loss, spec.adc.samples_per_estimate, self.own(bits),
                                  ch["frequency_ratio"], ch["carrier_phase_rad"]))
        return float(real / classical)

    def rms(self, n, bits):
        return float(exact_worst_rms(self.a_adc, n, self.q(bits), self.c, self.r)) * self.factor(n, bits)

    def excess(self, n, bits):
        if bits is not None and math.isnan(self.own(bits)):
            return math.inf           # a datasheet SNR better than these bits allow: no such ADC
        if self.coverage is None:
            return self.rms(n, bits) - self.sig
        t = self.target / self.factor(n, bits)
        return self.coverage - float(exact_worst_coverage(t, self.a_adc, n, self.q(bits), self.c, self.r))

    def quantile(self, n, bits) -> float:
        """Half-width holding the error with the target's coverage at the worst angle. [rad]"""
        f = self.factor(n, bits)
        q = self.q(bits)
        # the coverage grows with the half-width t: its root is the quantile
        return f * root_log(lambda t: float(exact_worst_coverage(t, self.a_adc, n, q, self.c, self.r))
                             - self.coverage, self.target / 2, self.target * 2)

    def worst_angle(self) -> float:
        """Angle in [0, pi) of the largest exact RMS at the noise-floor limit. [rad]"""
        n = self.limit if np.isfinite(self.limit) else 1.0
        u1, u2, s1, s2, rho = _angle_grid(self.a_adc, n, 0.0, self.c, self.r, n_angles=180)
        from .errormodel import angle_error

        rms = angle_error(u1, u2, s1, s2, rho, method="exact").rms_rad
        return float(np.arctan2(u1, u2)[np.argmax(rms)] % np.pi)

    def noiseless_bits(self) -> int:
        bits = int(np.floor(self.spec.adc.enob_loss)) + 1
        while self.excess(0.0, bits) > 0 and bits < MAX_BITS:
            bits += 1
        return bits


def _exact_case(spec, case: Case, ex: _Exact) -> Case:
    """Redo one case with the exact statistics in place of (13).

    The requirement set and the bits apart (:data:`ALLOCATION_KEYS`) come from (13)'s
    searches and are left out here; an infeasible case's lever is the exact noise-floor
    limit of an ideal ADC.
    """
    from .levers import LEVER_KEYS

    case = replace(case, **dict.fromkeys(ALLOCATION_KEYS + LEVER_KEYS))
    g = spec.front_end.gain
    fs, loss = spec.full_scale_v, spec.adc.enob_loss
    ref = spec.reference_v
    n = ref * 10.0 ** (case.noise_floor_db / 20.0)
    coverage = ex.coverage
    rms, excess, limit = ex.rms, ex.excess, ex.limit
    limit_db = 20 * np.log10(limit / ref) if np.isfinite(limit) else np.inf
    # only s/A matters with an ideal ADC: the amplitude that brings n to the limit
    a_needed = (None if spec.noise_reference == "min_amplitude" or not np.isfinite(limit)
                else spec.amplitude.min * n / limit)
    if not excess(n, None) < 0:
        return replace(case, feasible=False, adc_bits=None, ideal_snr_db=None, lsb_v=None,
                       quantisation_noise_v=None, sensitivity_v=None, sensitivity_v_per_sqrt_hz=None,
                       noise_floor_required_db=float(limit_db), margin_db=float(limit_db - case.noise_floor_db),
                       achieved_sigma_rad=None, achieved_angle_error_rad=None,
                       floor_sigma_rad=rms(n, None), amplitude_min_required_v=a_needed, dithered=None,
                       adc_bits_classical=None, adc_bits_with_dither=None, dither_v=None, dither_lsb=None,
                       achieved_with_dither_rad=None, limited_by="front_end_noise",
                       lever_noise_floor_db=float(limit_db) if np.isfinite(limit_db) else None)
    bits = fewest_bits(excess, n, case.adc_bits if case.adc_bits is not None else int(np.floor(loss)) + 1,
                       np.floor(loss) + 1)
    n_max = root_between(lambda nn: excess(nn, bits), max(n, 1e-300), limit)
    achieved = rms(n, bits)
    if coverage is None:
        achieved_at_level = spec.target.level.k * achieved
    else:  # the exact quantile: the half-width that holds the error with probability p
        achieved_at_level = ex.quantile(n, bits)
    t = spec.timing
    bw = t.density_bandwidth_hz if t.timed else spec.front_end.bandwidth
    req_db = 20 * np.log10(n_max / ref)
    step = float(lsb(bits, fs, loss))
    keep_dither = case.adc_bits_with_dither is not None and case.adc_bits_with_dither < bits
    return replace(
        case, feasible=True, adc_bits=int(bits), ideal_snr_db=round(ideal_snr_db(bits), 2), lsb_v=step,
        quantisation_noise_v=ex.q(bits), sensitivity_v=n_max / g,
        sensitivity_v_per_sqrt_hz=None if bw is None else n_max / g / np.sqrt(bw),
        noise_floor_required_db=float(req_db), margin_db=float(req_db - case.noise_floor_db),
        achieved_sigma_rad=achieved, achieved_angle_error_rad=achieved_at_level,
        floor_sigma_rad=rms(n, None), amplitude_min_required_v=a_needed,
        dithered=bool(math.hypot(n / math.sqrt(ex._chain["noise_gain"]), ex.own(bits)) >= 0.5 * step),
        **({} if keep_dither else dict(adc_bits_with_dither=None, dither_v=None, dither_lsb=None,
                                       achieved_with_dither_rad=None)))


def linear_model_departure(spec, case: Case) -> float | None:
    """Relative difference of the linear and exact worst-case errors at a solved case.

    None when the case is infeasible or the error is so small that (13) is exact to far
    better than 1 % (below :data:`LINEAR_SAFE_SIGMA_RAD`), where the exact statistics
    are not computed.
    """
    if not case.feasible or case.achieved_sigma_rad < LINEAR_SAFE_SIGMA_RAD:
        return None
    n = spec.reference_v * 10.0 ** (case.noise_floor_db / 20.0)
    a_adc = spec.front_end.gain * spec.amplitude.min
    q = case.quantisation_noise_v
    lam_r = float(noise_eigen_max(1.0, spec.channel_noise_ratio, spec.correlation))
    linear = math.sqrt(q * q + n * n * lam_r) / a_adc          # (13) with LSB/sqrt(12): the analog part's model
    ex = float(exact_worst_rms(a_adc, n, q, spec.channel_noise_ratio, spec.correlation))
    return linear / ex - 1.0
