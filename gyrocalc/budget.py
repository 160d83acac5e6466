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
classical N (:func:`_exact_quantiser`).

The functions are vectorised: every argument broadcasts, so a sweep is one call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .errormodel import noise_eigen_max, worst_case_angle
from .stages.converter import adc_sample_noise, ideal_snr_db, lsb, quantisation_noise

__all__ = [
    "ideal_snr_db",
    "channel_totals",
    "quantisation_noise",
    "lsb",
    "budget_arrays",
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


def budget_arrays(*, sigma_target_rad, amplitude_min_v, amplitude_max_v=None, noise_floor_db, reference_v,
                  correlation, channel_noise_ratio=1.0, full_scale_v, enob_loss=0.0,
                  samples_per_estimate=1, gain=1.0, bandwidth_hz=np.nan, level_k=1.0,
                  reference_scales_with_amplitude=False, dither_search=True, table=False,
                  noise_gain=None, frequency_ratio=np.nan, carrier_phase_rad=0.0, adc_noise_v=0.0,
                  adc_noise_lsb=0.0, adc_snr_db=np.nan, density_bandwidth_hz=np.nan, sample_rate_hz=np.nan):
    """Solve the budget for arrays of design points (all arguments broadcast).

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
    table : bool
        Take the real quantiser's worst-case coefficient from an interpolated table
        (:func:`gyrocalc.quantiser.torus_coefficient`, conservative by at most
        :data:`gyrocalc.quantiser.TABLE_RTOL`) instead of a search per point: for sweeps.
    noise_gain : array_like, optional
        g = sum w_k^2 of the demodulation (:class:`gyrocalc.chain.Timing`); default 1/M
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
        The :data:`CASE_KEYS` columns plus ``allowed_noise_v``, ``noise_floor_limit_db``
        and ``adc_bits_noiseless_front_end``; ``adc_bits`` and the quantities that
        depend on it are NaN where infeasible.
    """
    # extreme but valid inputs (a 1e300 V full scale) may overflow to inf: such results
    # come out as "no finite answer" (None in JSON), never as a warning
    with np.errstate(all="ignore"):
        if noise_gain is None:
            noise_gain = 1.0 / np.asarray(samples_per_estimate, dtype=float)
        chain = _ChainArgs(np.asarray(noise_gain, dtype=float), np.asarray(frequency_ratio, dtype=float),
                           np.asarray(carrier_phase_rad, dtype=float), np.asarray(adc_noise_v, dtype=float),
                           np.asarray(adc_noise_lsb, dtype=float), np.asarray(adc_snr_db, dtype=float),
                           np.asarray(density_bandwidth_hz, dtype=float), np.asarray(sample_rate_hz, dtype=float))
        return _budget_arrays(sigma_target_rad, amplitude_min_v, amplitude_max_v, noise_floor_db, reference_v,
                              correlation,
                              channel_noise_ratio, full_scale_v, enob_loss, samples_per_estimate, gain,
                              bandwidth_hz, level_k, reference_scales_with_amplitude, dither_search, table, chain)


@dataclass(frozen=True)
class _ChainArgs:
    """The read-out chain's arrays that the budget needs beside the simple form's."""

    g: np.ndarray
    ratio: np.ndarray
    phase: np.ndarray
    adc_v: np.ndarray
    adc_lsb: np.ndarray
    adc_snr: np.ndarray
    bd: np.ndarray
    fsr: np.ndarray


def _budget_arrays(sigma_target_rad, amplitude_min_v, amplitude_max_v, noise_floor_db, reference_v, correlation,
                   channel_noise_ratio, full_scale_v, enob_loss, samples_per_estimate, gain,
                   bandwidth_hz, level_k, reference_scales_with_amplitude, dither_search, table, chain):
    sig = np.asarray(sigma_target_rad, dtype=float)
    g = np.asarray(gain, dtype=float)
    a_adc = g * np.asarray(amplitude_min_v, dtype=float)
    c = np.asarray(channel_noise_ratio, dtype=float)
    r = np.asarray(correlation, dtype=float)
    fs = np.asarray(full_scale_v, dtype=float)
    loss = np.asarray(enob_loss, dtype=float)
    m = np.asarray(samples_per_estimate, dtype=float)
    nf = np.asarray(noise_floor_db, dtype=float)
    ref = np.asarray(reference_v, dtype=float)

    g_n = chain.g                                   # noise gain sum w_k^2 (1/M crest)
    m_eff = 1.0 / g_n
    snr_given = np.isfinite(chain.adc_snr)
    lam_r = noise_eigen_max(1.0, c, r)              # lambda_max(R), R = [[1, rc], [rc, c^2]]
    budget = sig * a_adc                            # B: allowed sqrt(lambda_max(S)) [V]
    allowed = budget / np.sqrt(lam_r)               # sigma_tot*: all noise correlated r
    limit_db = _db(allowed / ref)
    noise = ref * 10.0 ** (nf / 20.0)               # analog noise n at the ADC [V]
    q_room2 = budget * budget - noise * noise * lam_r   # room left for the independent noise
    # the ADC's own noise, per estimate: fixed (density) or, with an SNR, quantisation
    # and ADC noise together (the SNR's total)
    snr_total = np.where(snr_given, fs / np.sqrt(2.0) * 10.0 ** (-np.where(snr_given, chain.adc_snr, 0.0) / 20.0),
                         0.0)
    fixed2 = g_n * np.where(snr_given, snr_total * snr_total, chain.adc_v * chain.adc_v)
    feasible_fe = q_room2 > 0.0                     # some ADC would do
    feasible = q_room2 - fixed2 > 0.0               # this ADC's noise leaves room

    # smallest integer N with q(N) <= q_max; q(N) = 2 FS 2^-(N - loss) sqrt(g k2), k2 =
    # 1/12 plus the transition noise's share (LSB^2 units); with an SNR, the smallest N
    # whose ideal quantiser is within that SNR's total
    k2 = 1.0 / 12.0 + chain.adc_lsb ** 2

    def bits_for(q_max, kk=k2):
        with np.errstate(divide="ignore", invalid="ignore"):
            x = loss + np.log2(2.0 * fs * np.sqrt(kk * g_n) / q_max)
        n_min = np.floor(loss) + 1.0
        return np.maximum(np.ceil(x - _BITS_EPS), n_min)

    with np.errstate(invalid="ignore"):
        q_max = np.sqrt(np.where(feasible, q_room2 - fixed2, np.nan))
        bits_snr = bits_for(np.sqrt(g_n) * snr_total, 1.0 / 12.0)
    bits_classical = np.where(snr_given, np.where(feasible, bits_snr, np.nan), bits_for(q_max))
    bits_noiseless_classical = np.where(snr_given, np.where(budget ** 2 > fixed2, bits_snr, np.nan),
                                        bits_for(np.where(fixed2 > 0, np.sqrt(np.maximum(budget * budget - fixed2,
                                                                                         0.0)), budget)))
    a_max_adc = g * np.asarray(amplitude_min_v if amplitude_max_v is None else amplitude_max_v, dtype=float)
    shape = np.broadcast_shapes(*(np.shape(x) for x in (sig, a_adc, a_max_adc, c, r, fs, loss, m, nf, ref, g)))
    shape = np.broadcast_shapes(shape, *(np.shape(x) for x in (chain.g, chain.ratio, chain.phase, chain.adc_v,
                                                                chain.adc_lsb, chain.adc_snr)))
    ex = _exact_quantiser(*(np.broadcast_to(x, shape) for x in (
        sig, a_adc, a_max_adc, noise, c, r, fs, loss, m, lam_r, bits_classical, bits_noiseless_classical)),
        np.broadcast_to(feasible, shape), dither_search, table,
        chain=_ChainArgs(*(np.broadcast_to(x, shape) for x in (chain.g, chain.ratio, chain.phase, chain.adc_v,
                                                              chain.adc_lsb, chain.adc_snr, chain.bd, chain.fsr))))
    bits = ex["bits"]
    # the real quantiser may miss the target at any resolution (a clipping read-out)
    feasible = feasible & np.isfinite(bits)
    q = 2.0 * fs / np.exp2(bits - loss) * np.sqrt(g_n / 12.0)
    adc_now = adc_sample_noise(bits, fs, loss, chain.adc_v, chain.adc_lsb, chain.adc_snr)
    n_max = ex["n_max"]
    achieved = ex["achieved"]
    with np.errstate(invalid="ignore"):
        limit_adc_db = _db(np.sqrt(np.maximum(budget * budget - fixed2, 0.0) / lam_r) / ref)
    required_db = np.where(feasible, _db(n_max / ref), np.where(feasible_fe, limit_adc_db, limit_db))
    sens = n_max / g
    dens_bw = np.where(np.isfinite(chain.bd), chain.bd, np.asarray(bandwidth_hz, dtype=float))
    floor_sigma = noise * np.sqrt(lam_r) / a_adc
    # the largest ADC noise per sample (beside the quantisation) that still meets the
    # target with these bits and this analog noise
    from .chain import nsd_of_noise, snr_of_noise

    step_ = lsb(bits, fs, loss)
    adc_allowed = ex["adc_allowed"]
    # where the front end alone leaves no room: the SNR any ADC would need
    with np.errstate(invalid="ignore", divide="ignore"):
        total_allowed = np.sqrt(np.maximum(q_room2, 0.0) / g_n)
        snr_required = np.where(feasible, snr_of_noise(adc_allowed, step_, fs),
                                np.where(feasible_fe, 20.0 * np.log10(fs / np.sqrt(2.0) / total_allowed), np.nan))
    a_needed = np.where(reference_scales_with_amplitude, np.nan,
                        noise * np.sqrt(lam_r) / (sig * g))
    step = lsb(bits, fs, loss)
    return {
        "noise_floor_db": nf,
        "noise_v": noise,
        "feasible": feasible,
        "adc_bits": bits,
        # NaN where no bits meet the target (the classical count may exist: a clipping read-out)
        "adc_bits_classical": np.where(feasible, bits_classical, np.nan),
        "ideal_snr_db": np.round(ideal_snr_db(bits), 2),
        "lsb_v": step,
        "quantisation_noise_v": q,
        "sensitivity_v": sens,
        "sensitivity_v_per_sqrt_hz": sens / np.sqrt(dens_bw),
        "noise_floor_required_db": required_db,
        "margin_db": required_db - nf,
        "noise_floor_lowest_db": _db(ex["n_min"] / ref),
        "achieved_sigma_rad": achieved,
        "achieved_angle_error_rad": np.asarray(level_k, dtype=float) * achieved,
        "floor_sigma_rad": floor_sigma,
        "amplitude_min_required_v": a_needed,
        # the quantiser sees the per-sample noise n sqrt(M) (n is the noise of the
        # M-sample estimate); 1.0 / 0.0, NaN where infeasible (no ADC, so no question)
        "dithered": np.where(feasible, (np.sqrt(noise * noise * m_eff + adc_now * adc_now) >= 0.5 * step)
                             .astype(float), np.nan),
        "sample_noise_v": noise * np.sqrt(m_eff),
        "adc_noise_v": np.where(feasible, adc_now, np.nan),
        "adc_noise_allowed_v": np.where(feasible, adc_allowed, np.nan),
        "adc_snr_required_db": snr_required,
        "adc_noise_density_allowed_db": np.where(feasible, nsd_of_noise(adc_allowed, fs, chain.fsr), np.nan),
        "adc_bits_with_dither": ex["dither_bits"],
        "dither_v": ex["dither_v"],
        "dither_lsb": ex["dither_v"] / lsb(ex["dither_bits"], fs, loss),
        "achieved_with_dither_rad": np.asarray(level_k, dtype=float) * ex["dither_achieved"],
        "allowed_noise_v": allowed,
        "noise_floor_limit_db": limit_db,
        "adc_bits_noiseless_front_end": ex["bits_noiseless"],
    }


#: relative slack on the target when comparing the exact worst case with it (round-off)
_TARGET_RTOL = 1e-12
#: the largest resolution searched for [bit]
_MAX_BITS = 64
#: dither levels tried, per sample, in LSB of the reduced resolution
_DITHER_GRID_LSB = np.geomspace(0.03, 2.0, 8)


def _bracketed_root(f, lo, hi, iterations=60):
    """Root of f(k, n) between lo (f <= 0) and hi (f >= 0), per point, on a log scale (Illinois).

    ``f(k, n)`` evaluates the points ``k`` (indices into lo/hi) at noises ``n``.

    Returns
    -------
    below, above : ndarray
        The final bracket: f <= 0 at ``below``, f > 0 at ``above`` (1e-7 apart in log,
        i.e. 1e-7 relative in the noise, far below the printed digits).
    """
    k_all = np.arange(lo.size)
    x_lo, x_hi = np.log(np.maximum(lo, 1e-300)), np.log(hi)
    f_lo, f_hi = f(k_all, np.exp(x_lo)), f(k_all, np.exp(x_hi))
    done = (f_hi <= 0) | (x_hi - x_lo < 1e-12)
    side = np.zeros(lo.size)
    for _ in range(iterations):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        den = f_hi[act] - f_lo[act]
        x = np.where(den != 0, (x_lo[act] * f_hi[act] - x_hi[act] * f_lo[act]) / np.where(den != 0, den, 1.0),
                     0.5 * (x_lo[act] + x_hi[act]))
        x = np.clip(x, x_lo[act], x_hi[act])
        fx = f(act, np.exp(x))
        below = fx <= 0
        a, b = act[below], act[~below]
        x_lo[a], f_lo[a] = x[below], fx[below]
        x_hi[b], f_hi[b] = x[~below], fx[~below]
        # Illinois: halve the stale end's value when the same end moves twice
        f_hi[a] = np.where(side[a] == 1, 0.5 * f_hi[a], f_hi[a])
        f_lo[b] = np.where(side[b] == -1, 0.5 * f_lo[b], f_lo[b])
        side[a], side[b] = 1, -1
        conv = act[(x_hi[act] - x_lo[act]) < 1e-7]
        done[conv] = True
    return np.where(f_hi <= 0, hi, np.exp(x_lo)), np.exp(x_hi)


def _exact_quantiser(sig, a_min, a_max, noise, c, r, fs, loss, m, lam_r, bits_c, bits0_c, feasible, dither=True,
                     table=False, chain=None):
    """Bits, sensitivity and dither from the exact statistics of the real quantiser.

    The classical bits are a lower bound (the exact worst case over the torus of
    fractional positions is at least the classical one: lambda_max is convex and the
    torus average of the error's mean-square matrix is the classical covariance), so
    the search climbs from them. Vectorised over the points; every evaluation is one
    batched :func:`gyrocalc.quantiser.worst_case_rms` call.

    Returns
    -------
    dict of ndarray
        ``bits``, ``achieved`` (worst-case 1-sigma RMS at those bits) and ``n_max``
        (the largest analog noise that still meets the target with them), NaN where
        infeasible; ``bits_noiseless`` (no analog noise at all); ``dither_bits``,
        ``dither_v``, ``dither_achieved``: fewer bits that meet the target with added
        dither (independent per channel, per sample), NaN where dither does not help.
    """
    from .quantiser import worst_case_rms

    shape = sig.shape
    flat = [np.ravel(x) for x in (sig, a_min, a_max, noise, c, r, fs, loss, m, lam_r, bits_c, bits0_c, feasible)]
    sig, a_min, a_max, noise, c, r, fs, loss, m, lam_r, bits_c, bits0_c, feasible = flat
    if chain is None:
        ones = np.ones(sig.shape)
        chain = _ChainArgs(1.0 / m, np.nan * ones, 0 * ones, 0 * ones, 0 * ones, np.nan * ones, np.nan * ones,
                           np.nan * ones)
    g_n, ratio, phase, adc_v, adc_lsb, adc_snr = (np.ravel(x) for x in (chain.g, chain.ratio, chain.phase,
                                                                         chain.adc_v, chain.adc_lsb, chain.adc_snr))
    m_eff = 1.0 / g_n
    out = {k: np.full(sig.shape, np.nan) for k in ("bits", "achieved", "n_max", "n_min", "bits_noiseless",
                                                   "dither_bits", "dither_v", "dither_achieved", "adc_allowed")}

    def err(i, nn, bb, dith=0.0, coarse=False, adc=True):
        ix = (slice(None),) + (None,) * (np.ndim(nn) - 1) if np.ndim(nn) > 1 else slice(None)
        sel = lambda x: x[i][ix]  # noqa: E731
        # the ADC's own noise is a dither, independent per channel, at these bits
        impossible = False
        if adc:
            own = adc_sample_noise(bb, sel(fs), sel(loss), sel(adc_v), sel(adc_lsb), sel(adc_snr))
            # an SNR better than the resolution allows: that ADC does not exist
            impossible = np.isnan(own) & np.isfinite(bb)
            dith = np.sqrt(np.asarray(dith, dtype=float) ** 2 + np.nan_to_num(own) ** 2)
        # with the table every evaluation is cheap: no quick screening needed
        e = worst_case_rms(sel(a_min), sel(a_max), nn, sel(r), sel(c), bb, sel(fs), sel(loss), sel(m),
                           dith, sel(ratio), sel(phase), table=table, coarse=coarse and not table)
        return np.where(impossible, np.inf, e)

    def climb(i, nn, start):
        """Smallest bits >= start meeting the target at analog noise nn (points i).

        Four candidates at a time are screened with the quick search (a lower bound:
        a candidate it rejects is rejected), then searched fully from the smallest."""
        bits = np.full(i.size, np.nan)
        achieved = np.full(i.size, np.nan)
        todo = np.arange(i.size)
        base = start.copy()
        while todo.size:
            cand = base[todo][:, None] + np.arange(4.0)
            screen = err(i[todo], np.broadcast_to(nn[todo][:, None], cand.shape), cand, coarse=True)
            maybe = screen <= sig[i[todo]][:, None] * (1.0 + _TARGET_RTOL)
            open_ = np.ones(todo.size, dtype=bool)
            for j in range(4):
                k = np.flatnonzero(open_ & maybe[:, j])
                if k.size == 0:
                    continue
                e = err(i[todo[k]], nn[todo[k]], cand[k, j])
                hit = e <= sig[i[todo[k]]] * (1.0 + _TARGET_RTOL)
                bits[todo[k[hit]]] = cand[k[hit], j]
                achieved[todo[k[hit]]] = e[hit]
                open_[k[hit]] = False
            base[todo] += 4.0
            todo = todo[open_ & (base[todo] <= _MAX_BITS)]
        return bits, achieved

    # beyond _MAX_BITS (or for inputs with no finite answer) the exact model is not
    # evaluated: such designs are reported with the classical numbers
    ok0 = np.isfinite(bits0_c) & (bits0_c <= _MAX_BITS) & np.isfinite(a_min) & (a_min > 0)
    out["bits_noiseless"] = np.where(ok0, np.nan, bits0_c)
    if ok0.any():
        # without analog noise the answer does not depend on the noise floor: solve each
        # distinct design once
        k0 = np.flatnonzero(ok0)
        rows = np.stack([sig, a_min, a_max, c, r, fs, loss, m, bits0_c], axis=1)[k0]
        _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        b0, _ = climb(k0[first], np.zeros(first.size), bits0_c[k0[first]])
        out["bits_noiseless"][k0] = b0[np.ravel(inverse)]
    def q_total(bb, k):
        """Independent noise of an estimate: quantisation plus the ADC's own. [V]"""
        step = 2.0 * fs[k] / np.exp2(bb - loss[k])
        own = adc_sample_noise(bb, fs[k], loss[k], adc_v[k], adc_lsb[k], adc_snr[k])
        return np.sqrt(g_n[k] * (step * step / 12.0 + own * own))

    every = np.arange(sig.size)
    qc = q_total(bits_c, every)
    classical = feasible & ~(np.isfinite(bits_c) & (bits_c <= _MAX_BITS) & ok0)
    out["bits"][classical] = bits_c[classical]
    out["achieved"][classical] = (np.sqrt(qc * qc + noise * noise * lam_r) / a_min)[classical]
    out["n_max"][classical] = (np.sqrt(np.maximum((sig * a_min) ** 2 - qc * qc, 0.0) / lam_r))[classical]
    i = np.flatnonzero(feasible & ~classical)
    if i.size:
        _exact_points(i, out, err, climb, sig, a_min, noise, fs, loss, m_eff, lam_r, bits_c, q_total, dither)
    # the ADC noise allowed with the chosen bits: the classical room, checked with the
    # exact worst case and lowered to its root where the real quantiser asks for less
    j = np.flatnonzero(np.isfinite(out["bits"]))
    if j.size:
        bj = out["bits"][j]
        step = 2.0 * fs[j] / np.exp2(bj - loss[j])
        room = (sig[j] * a_min[j]) ** 2 - noise[j] ** 2 * lam_r[j]
        hi = np.sqrt(np.maximum(room / g_n[j] - step * step / 12.0, 0.0))
        # where that much noise dithers the quantiser the classical room is exact
        from .quantiser import is_classical

        sp = noise[j] / np.sqrt(g_n[j]) / step
        s1, s2 = np.hypot(sp, hi / step), np.hypot(c[j] * sp, hi / step)
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = np.where((s1 > 0) & (s2 > 0), r[j] * c[j] * sp * sp / (s1 * s2), 0.0)
        exact_room = is_classical(s1, s2, rho)
        if table:
            # a large sweep: the real quantiser's answer varies with the dither's correlation,
            # which its table does not cover; left empty there (solve gives it)
            hi = np.where(exact_room, hi, np.nan)
            over = np.zeros(0, dtype=int)
        else:
            e_hi = np.where(exact_room, 0.0, err(j, noise[j], bj, hi, adc=False))
            over = np.flatnonzero(e_hi > sig[j] * (1.0 + _TARGET_RTOL))
        if over.size:
            k = j[over]
            lo = np.nan_to_num(adc_sample_noise(bj[over], fs[k], loss[k], adc_v[k], adc_lsb[k], adc_snr[k]))
            lo_ok = err(k, noise[k], bj[over], lo, adc=False) <= sig[k] * (1.0 + _TARGET_RTOL)
            below, _ = _bracketed_root(lambda kk, d: err(k[kk], noise[k[kk]], bj[over][kk], d, adc=False) - sig[k[kk]],
                                       np.maximum(lo, 1e-300), hi[over])
            hi[over] = np.where(lo_ok, below, np.nan)
        out["adc_allowed"][j] = hi
    return {k: v.reshape(shape) for k, v in out.items()}


def _exact_points(i, out, err, climb, sig, a_min, noise, fs, loss, m_eff, lam_r, bits_c, q_total, dither):
    """Bits, sensitivity, lowest noise and dither at the points ``i`` the classical model does not settle."""
    bits, achieved = climb(i, noise[i], bits_c[i])
    out["bits"][i], out["achieved"][i] = bits, achieved
    # sensitivity: the largest analog noise meeting the target with these bits. The
    # classical one is an upper end (exact >= classical). The real quantiser's worst case
    # is the classical one times a factor that varies slowly with the noise once the
    # noise approaches dithering, so the classical inverse of the target divided by that
    # factor converges in a few steps; a bracketed root (Illinois) finishes what does not.
    q = q_total(bits, i)
    lam = lam_r[i]

    def classical_inverse(target_rms):
        return np.sqrt(np.maximum((target_rms * a_min[i]) ** 2 - q * q, 0.0) / lam)

    def classical_err(nn):
        return np.sqrt(q * q + nn * nn * lam) / a_min[i]

    hi = classical_inverse(sig[i])
    lo = np.minimum(noise[i], hi)
    # x0 = the classical answer, x1 = one fixed-point step, then secant steps in log(n)
    e0 = err(i, hi, bits)
    x0, g0 = np.log(hi), e0 / sig[i] - 1.0
    x1 = np.log(np.maximum(classical_inverse(sig[i] * classical_err(hi) / e0), lo))
    n_max = np.where(np.abs(g0) <= 1e-10, hi, np.nan)
    todo = np.isnan(n_max)
    for _ in range(6):
        k = np.flatnonzero(todo)
        if k.size == 0:
            break
        g1 = err(i[k], np.exp(x1[k]), bits[k]) / sig[i[k]] - 1.0
        conv = np.abs(g1) <= 1e-10
        # the answer must meet the target: a residual excess g shrinks n by ~g
        n_max[k[conv]] = np.exp(x1[k[conv]]) * (1.0 - np.maximum(g1[conv], 0.0))
        todo[k[conv]] = False
        den = g1 - g0[k]
        step = np.where(den != 0, g1 * (x1[k] - x0[k]) / np.where(den != 0, den, 1.0), 0.0)
        x0[k], g0[k] = x1[k], g1
        x1[k] = np.clip(x1[k] - step, np.log(np.maximum(lo[k], 1e-300)), np.log(hi[k]))
    if todo.any():
        k = np.flatnonzero(todo)
        n_max[k], _ = _bracketed_root(lambda kk, nn: err(i[k[kk]], nn, bits[k[kk]]) - sig[i[k[kk]]], lo[k], hi[k])
    out["n_max"][i] = n_max
    # below the design's noise the quantiser may need the noise as dither: the lowest
    # analog noise with which these bits still meet the target (none if noiseless works)
    e_zero = err(i, np.zeros(i.size), bits)
    need = np.flatnonzero(e_zero > sig[i] * (1.0 + _TARGET_RTOL))
    if need.size:
        k = i[need]
        tiny = 1e-4 * 2.0 * fs[k] / np.exp2(bits[need] - loss[k]) / np.sqrt(m_eff[k])   # 1e-4 LSB per sample
        _, out["n_min"][k] = _bracketed_root(lambda kk, nn: sig[k[kk]] - err(k[kk], nn, bits[need][kk]),
                                             np.minimum(tiny, noise[k]), noise[k])
    # dither: fewer bits (down to the classical count) that meet the target with noise
    # added before the quantiser, independent per channel
    j = np.flatnonzero(bits > bits_c[i]) if dither else np.zeros(0, dtype=int)
    if j.size:
        ii = i[j]
        found = np.full(j.size, np.nan)
        d_best = np.full(j.size, np.nan)
        e_best = np.full(j.size, np.nan)
        for extra in range(int(np.max(bits[j] - bits_c[ii]))):
            nb = bits_c[ii] + extra
            act = np.isnan(found) & (nb < bits[j])
            if not act.any():
                break
            ia = ii[act]
            step = 2.0 * fs[ia] / np.exp2(nb[act] - loss[ia])
            dgrid = step[:, None] * _DITHER_GRID_LSB
            # the quick search is a lower bound: where even it misses at every dither, no
            # dither helps at these bits
            e = err(ia, np.broadcast_to(noise[ia][:, None], dgrid.shape),
                    np.broadcast_to(nb[act][:, None], dgrid.shape), dgrid, coarse=True)
            k = np.argmin(e, axis=1)
            live = e[np.arange(ia.size), k] <= sig[ia] * (1.0 + _TARGET_RTOL)
            if not live.any():
                continue
            # golden-section refinement of log(dither) between the neighbours of the best,
            # with the quick search, for the points not ruled out; the result is then
            # evaluated fully
            ia, k, dgrid, nb_l, at = ia[live], k[live], dgrid[live], nb[act][live], np.flatnonzero(act)[live]
            rows_ = np.arange(ia.size)
            lo_d = np.log(dgrid[rows_, np.maximum(k - 1, 0)])
            hi_d = np.log(dgrid[rows_, np.minimum(k + 1, dgrid.shape[1] - 1)])
            gr = 0.5 * (math.sqrt(5.0) - 1.0)
            n2, b2 = np.stack([noise[ia]] * 2, axis=1), np.stack([nb_l] * 2, axis=1)
            for _ in range(10):
                x1 = hi_d - gr * (hi_d - lo_d)
                x2 = lo_d + gr * (hi_d - lo_d)
                e12 = err(ia, n2, b2, np.exp(np.stack([x1, x2], axis=1)), coarse=True)
                left = e12[:, 0] <= e12[:, 1]
                hi_d = np.where(left, x2, hi_d)
                lo_d = np.where(left, lo_d, x1)
            cand_d = np.stack([np.exp(0.5 * (lo_d + hi_d)), dgrid[rows_, k]], axis=1)
            e_full = err(ia, n2, b2, cand_d)
            pick = np.argmin(e_full, axis=1)
            d = cand_d[rows_, pick]
            e_min = e_full[rows_, pick]
            good = e_min <= sig[ia] * (1.0 + _TARGET_RTOL)
            pos = at[good]
            found[pos] = nb_l[good]
            d_best[pos] = d[good]
            e_best[pos] = e_min[good]
        out["dither_bits"][ii] = found
        out["dither_v"][ii] = d_best
        out["dither_achieved"][ii] = e_best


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
)

# keys that are meaningless where the case is infeasible
_NEEDS_BITS = {"adc_bits", "ideal_snr_db", "lsb_v", "quantisation_noise_v", "sensitivity_v",
               "sensitivity_v_per_sqrt_hz", "achieved_sigma_rad", "achieved_angle_error_rad", "dithered",
               "adc_bits_classical", "adc_bits_with_dither", "dither_v", "dither_lsb", "achieved_with_dither_rad",
               "noise_floor_lowest_db", "adc_noise_v", "adc_noise_allowed_v", "adc_noise_density_allowed_db"}
#: integer-valued columns (None where there is no number)
INT_KEYS = {"adc_bits", "adc_bits_classical", "adc_bits_with_dither", "adc_bits_noiseless_front_end"}


def _scalar(key, value, feasible):
    v = value.item() if isinstance(value, np.ndarray) else value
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


#: gyro-level figures of each case, in the target's frame (Requirements.target_frame)
GYRO_KEYS = ("achieved_angle_noise_density_rad_per_sqrt_hz", "achieved_angle_white_noise_rad",
             "achieved_allan_deviation_rad_per_s")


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
    achieved_angle_noise_density_rad_per_sqrt_hz: float | None = None
    achieved_angle_white_noise_rad: float | None = None
    achieved_allan_deviation_rad_per_s: float | None = None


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
            "cases": [{k: getattr(c, k) for k in CASE_KEYS + GYRO_KEYS} for c in self.cases],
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
        return out


def spec_arrays(spec, values: dict | None = None, *, dithered: bool = True) -> dict:
    """The keyword arguments of :func:`budget_arrays` for a spec.

    Parameters
    ----------
    spec : gyrocalc.spec.Spec
    values : dict, optional
        Arrays of values that replace spec keys (dotted names, SI units), as a sweep
        gives them; the derived quantities (electrical target, default full scale, noise
        reference) follow them with the rules of :class:`~gyrocalc.spec.Spec`.
    """
    from .spec import electrical_target, full_scale, reference

    values = values or {}

    def get(key, default):
        return np.asarray(values[key], dtype=float) if key in values else default

    timing = _timing_arrays(spec, values)
    per_estimate = _target_arrays(spec, values, timing["estimate_rate_hz"])
    angle = electrical_target(per_estimate, spec.target.angle,
                              get("sensor.mode_number", spec.sensor.mode_number),
                              get("sensor.angular_gain", spec.sensor.angular_gain))
    amin = get("amplitude.min", spec.amplitude.min)
    amax = get("amplitude.max", spec.amplitude.max)
    g = get("front_end.gain", spec.front_end.gain)
    fs = full_scale(get("adc.full_scale", spec.adc.full_scale), g, amax)
    bw = spec.front_end.bandwidth
    ref = reference(spec.noise_reference, fs, g, amin, amax)
    if "front_end.noise_density" in values or (spec.front_end.noise_density is not None and "noise_floor" not in values):
        density = get("front_end.noise_density", spec.front_end.noise_density)
        with np.errstate(divide="ignore"):
            nf = 20.0 * np.log10(g * density * np.sqrt(timing["density_bandwidth_hz"]) / ref)
    else:
        nf = get("noise_floor", np.asarray(spec.noise_floor, dtype=float))
    adc_snr = get("adc.snr", np.nan if spec.adc.snr is None else spec.adc.snr)
    nsd = get("adc.noise_density", np.nan if spec.adc.noise_density is None else spec.adc.noise_density)
    from .chain import adc_noise_from_density

    adc_v = np.where(np.isfinite(nsd), adc_noise_from_density(np.nan_to_num(nsd), fs, timing["sample_rate_hz"]), 0.0)
    trans = get("adc.transition_noise", 0.0 if spec.adc.transition_noise is None else spec.adc.transition_noise)
    return dict(
        # with systematic terms listed the noise gets its share of the target only
        sigma_target_rad=angle / spec.target.level.k * _noise_factor(spec, dithered,
                                                                     values.get("systematics.share")),
        amplitude_min_v=amin,
        amplitude_max_v=amax,
        noise_floor_db=nf,
        reference_v=ref,
        noise_gain=timing["noise_gain"],
        frequency_ratio=timing["frequency_ratio"],
        carrier_phase_rad=timing["carrier_phase_rad"],
        density_bandwidth_hz=timing["density_bandwidth_hz"],
        sample_rate_hz=timing["sample_rate_hz"],
        adc_noise_v=adc_v,
        adc_noise_lsb=trans,
        adc_snr_db=adc_snr,
        correlation=get("correlation", spec.correlation),
        channel_noise_ratio=get("channel_noise_ratio", spec.channel_noise_ratio),
        full_scale_v=fs,
        enob_loss=get("adc.enob_loss", spec.adc.enob_loss),
        samples_per_estimate=timing["samples_per_estimate"],
        gain=g,
        bandwidth_hz=get("front_end.bandwidth", np.nan if bw is None else bw),
        level_k=spec.target.level.k,
        reference_scales_with_amplitude=spec.noise_reference == "min_amplitude",
    )


def _noise_factor(spec, dithered: bool, share=None):
    """The noise part's share of the 1-sigma target (1 without systematic terms); ``share``
    (array) replaces ``systematics.share`` in a sweep."""
    if spec.systematics is None:
        return 1.0
    from .systematics import noise_share

    return noise_share(spec.systematics.share if share is None else share, dithered)


#: the spec keys that set the read-out timing, as (key, resolve_timing keyword, spec attribute)
TIMING_KEYS = (
    ("adc.samples_per_estimate", "samples_per_estimate", ("adc", "samples_per_estimate")),
    ("sensor.frequency", "carrier_hz", ("sensor", "frequency")),
    ("adc.sample_rate", "sample_rate_hz", ("adc", "sample_rate")),
    ("readout.bandwidth", "bandwidth_hz", ("readout", "bandwidth")),
    ("readout.estimate_rate", "estimate_rate_hz", ("readout", "estimate_rate")),
    ("readout.carrier_phase", "carrier_phase_rad", ("readout", "carrier_phase")),
)


def _timing_arrays(spec, values: dict) -> dict:
    """The :class:`gyrocalc.chain.Timing` fields as arrays over swept timing keys."""
    from .chain import ChainError, resolve_timing

    swept = [(k, kw, attr) for k, kw, attr in TIMING_KEYS if k in values]
    names = ("samples_per_estimate", "noise_gain", "frequency_ratio", "carrier_phase_rad", "density_bandwidth_hz",
             "sample_rate_hz", "estimate_rate_hz")
    base = spec.timing
    if not swept:
        return {n: np.asarray(getattr(base, n), dtype=float) for n in names}
    arrays = np.broadcast_arrays(*(np.asarray(values[k], dtype=float) for k, _, _ in swept))
    shape = arrays[0].shape
    rows = np.stack([a.ravel() for a in arrays], axis=1)
    uniq, inverse = np.unique(rows, axis=0, return_inverse=True)
    fixed = {kw: getattr(getattr(spec, a0), a1) for k, kw, (a0, a1) in TIMING_KEYS if k not in values}
    if "samples_per_estimate" in fixed and any(k != "readout.carrier_phase" for k, _, _ in swept):
        fixed["samples_per_estimate"] = None      # implied by the rates that are swept
    table = np.empty((uniq.shape[0], len(names)))
    for u, row in enumerate(uniq):
        kw = dict(fixed, **{kwn: (int(v) if kwn == "samples_per_estimate" else float(v))
                            for (_, kwn, _), v in zip(swept, row)})
        try:
            t = resolve_timing(demodulation=spec.readout.demodulation, **kw)
        except ChainError as exc:
            from .errors import SpecError

            raise SpecError(f"the swept values give an inconsistent read-out: {exc}", key=exc.key) from None
        table[u] = [getattr(t, n) for n in names]
    out = table[np.ravel(inverse)]
    return {n: out[:, j].reshape(shape) for j, n in enumerate(names)}


def _target_arrays(spec, values: dict, estimate_rate_hz):
    """The target per estimate (in its frame) as arrays over swept target keys. [rad]"""
    from .gyro import target_sigma

    kind = spec.target.kind
    if kind == "angle_error":
        return np.asarray(values.get("target.angle_error", spec.target.angle_error), dtype=float)
    if kind == "allan_deviation":
        v = values.get("target.allan_deviation.value", spec.target.allan_deviation.value)
        tau = values.get("target.allan_deviation.tau", spec.target.allan_deviation.tau)
        return np.asarray(target_sigma(kind, v, estimate_rate_hz=estimate_rate_hz, tau_s=tau), dtype=float)
    return np.asarray(target_sigma(kind, values.get("target." + kind, getattr(spec.target, kind)),
                                   estimate_rate_hz=estimate_rate_hz), dtype=float)


def spec_budget(spec, values=None, *, table=False, dither_search=True):
    """:func:`budget_arrays` of a spec (and swept ``values``), the systematic terms' rule applied.

    With terms listed under ``systematics`` the noise gets its share of the target: in
    quadrature where the chosen ADC is dithered, and linearly where it is not (its own
    error then adds to the terms'; :mod:`gyrocalc.systematics`), so those points are
    solved again with the linear rule.

    Returns
    -------
    out : dict of ndarray
        As :func:`budget_arrays`.
    linear_rule : ndarray of bool
        Where the linear rule applied.
    """
    out = budget_arrays(**spec_arrays(spec, values), table=table, dither_search=dither_search)
    linear_rule = np.zeros(np.shape(out["noise_floor_db"]), dtype=bool)
    if spec.systematics is not None:
        undithered = np.asarray(out["dithered"]) == 0.0
        if undithered.any():
            lin = budget_arrays(**spec_arrays(spec, values, dithered=False), table=table,
                                dither_search=dither_search)
            out = {k: np.where(np.broadcast_to(undithered, np.shape(v)), lin[k], v) if np.ndim(v) else v
                   for k, v in out.items()}
            linear_rule = np.broadcast_to(undithered, linear_rule.shape)
    return out, linear_rule


#: more design points than this (noise floors in a spec, points in a sweep) are solved
#: with the real quantiser's coefficient from its table and without the dither search
TABLE_ABOVE_POINTS = 64


def solve(spec, *, source: str = "", method: str = "linear") -> Solution:
    """Invert the worst-case angle error for every noise floor of a spec.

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
    big = len(spec.noise_floor) > TABLE_ABOVE_POINTS
    out, linear_rule = spec_budget(spec, None, table=big, dither_search=not big)
    shape = out["noise_floor_db"].shape
    cols = {k: np.broadcast_to(out[k], shape).ravel() for k in CASE_KEYS}
    cases = [Case(**{k: _scalar(k, cols[k][i], bool(cols["feasible"][i])) for k in CASE_KEYS})
             for i in range(out["noise_floor_db"].size)]
    # the requirements do not depend on the noise floor
    first = {k: np.ravel(out[k])[0] for k in ("allowed_noise_v", "noise_floor_limit_db",
                                              "adc_bits_noiseless_front_end")}
    req = Requirements(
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
    req, cases = _chain_figures(spec, req, cases)
    warnings = []
    if method == "exact":
        ex = _Exact(spec, req.allowed_noise_v)
        cases = [_exact_case(spec, c, ex) for c in cases]
        limit = ex.limit
        limit_db = 20 * np.log10(limit / spec.reference_v) if np.isfinite(limit) else np.inf
        req = replace(req, allowed_noise_v=float(limit), noise_floor_limit_db=float(limit_db),
                      adc_bits_noiseless_front_end=ex.noiseless_bits(), worst_case_angle_rad=ex.worst_angle())
    elif method == "linear":
        for c in cases:
            dep = linear_model_departure(spec, c)
            if dep is not None and abs(dep) > 0.01:
                warnings.append(
                    f"noise floor {c.noise_floor_db:g} dB: the linear model (13) is off by {100 * dep:+.1f} % "
                    "from the exact statistics at this design point; use --method exact")
    else:
        raise ValueError(f"unknown method {method!r}; expected 'linear' or 'exact'")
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
    budget = None
    if spec.systematics is not None:
        from .systematics import allocate

        idx = next((i for i, c in enumerate(cases) if c.feasible), None)
        budget = allocate(spec, adc_bits=None if idx is None else cases[idx].adc_bits,
                          dithered=True if idx is None else not bool(np.ravel(linear_rule)[idx]))
    return Solution(req, tuple(cases), tuple(warnings), source, method, spec.amplitude.max, budget)


def _finite(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _chain_figures(spec, req, cases):
    """The read-out timing and the gyro-level figures (target and achieved, target's frame)."""
    from .gyro import gyro_figures

    t = spec.timing
    frame = spec.target.angle
    tau = spec.target.allan_deviation.tau if spec.target.allan_deviation is not None else 1.0
    fe = t.estimate_rate_hz
    if math.isfinite(fe):
        tau = max(tau, 1.0 / fe)
    kw = dict(estimate_rate_hz=fe, tau_s=tau, frame=frame, mode_number=spec.sensor.mode_number,
              angular_gain=spec.sensor.angular_gain)

    def figures(sigma_el):
        f = gyro_figures(sigma_el, **kw)
        return (_finite(f.angle_noise_density_rad_per_sqrt_hz), _finite(f.angle_white_noise_rad),
                _finite(f.allan_deviation_rad_per_s))

    tg = figures(spec.target_sigma_rad)
    req = replace(req, target_kind=spec.target.kind, target_frame=frame, demodulation=t.scheme,
                  samples_per_estimate=t.samples_per_estimate, noise_gain=t.noise_gain,
                  sample_rate_hz=_finite(t.sample_rate_hz), carrier_hz=_finite(t.carrier_hz),
                  estimate_rate_hz=_finite(fe), bandwidth_hz=_finite(t.bandwidth_hz),
                  processing_gain_db=_finite(t.processing_gain_db),
                  noise_density_input_v_per_sqrt_hz=spec.front_end.noise_density, allan_tau_s=tau,
                  target_angle_noise_density_rad_per_sqrt_hz=tg[0], target_angle_white_noise_rad=tg[1],
                  target_allan_deviation_rad_per_s=tg[2])
    out = []
    for c in cases:
        if c.feasible and c.achieved_sigma_rad is not None:
            a = figures(c.achieved_sigma_rad)
            c = replace(c, achieved_angle_noise_density_rad_per_sqrt_hz=a[0], achieved_angle_white_noise_rad=a[1],
                        achieved_allan_deviation_rad_per_s=a[2])
        out.append(c)
    return req, out


# ---------------------------------------------------------------------------------------
# The exact statistics (seed (3), (4)) at the worst case, and their inversion.

#: below this 1-sigma error the linear model (13) is exact to far better than 1 %
#: (its relative error is O((s/A)^2) ~ 1e-4 here), so the exact statistics are skipped
LINEAR_SAFE_SIGMA_RAD = 0.01


def exact_worst_rms(amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, n_angles=90):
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

    res = angle_error(*_angle_grid(amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, n_angles),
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


def _angle_grid(amplitude_v, noise_v, q_v, c, r, n_angles):
    """(u1, u2, s1, s2, rho) over angles in [0, pi) plus the linear worst angle (last axis)."""
    s1, s2, rho = channel_totals(np.asarray(noise_v, dtype=float)[..., None],
                                 np.asarray(q_v, dtype=float)[..., None], c, r)
    a = np.append(np.linspace(0.0, np.pi, n_angles, endpoint=False), float(worst_case_angle(1.0, c, r)))
    return amplitude_v * np.sin(a), amplitude_v * np.cos(a), s1, s2, rho


def _root_log(f, lo, hi):
    """Root of an increasing f on a log scale, bracketing outward from [lo, hi]."""
    from scipy.optimize import brentq

    for _ in range(60):
        if f(lo) < 0:
            break
        lo /= 4.0
    for _ in range(60):
        if f(hi) > 0:
            break
        hi *= 4.0
    x = brentq(lambda t: f(np.exp(t)), np.log(lo), np.log(hi), xtol=1e-12, rtol=1e-12)
    return float(np.exp(x))


def _root_between(f, lo, hi):
    """Root of f between lo (f <= 0: the design meets) and hi (f >= 0), on a log scale.

    Unlike :func:`_root_log` it never leaves the bracket: with the real quantiser the
    excess is not monotone below the design's noise (less noise dithers less).
    """
    from scipy.optimize import brentq

    f_lo, f_hi = f(lo), f(hi)
    if f_lo > 0:
        return float(lo)
    if f_hi <= 0 or not np.isfinite(hi):
        return float(hi)
    x = brentq(lambda t: f(np.exp(t)), np.log(lo), np.log(hi), xtol=1e-12, rtol=1e-12)
    return float(np.exp(x))


def exact_worst_coverage(t_rad, amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, n_angles=48):
    """Worst-case (over the angle) probability that |error| <= t, exact distribution. [-]

    Same noise model and angle grid as :func:`exact_worst_rms`; the probability comes
    from the projected-normal distribution of the angle (:func:`gyrocalc._projected.exact_coverage`).
    """
    from ._projected import exact_coverage

    grid = _angle_grid(amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, n_angles)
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
        share = float(_noise_factor(spec, True))
        self.sig = spec.target_sigma_rad * share
        # the read-out's factors: noise gain and sine phases, the ADC's own noise
        sa = spec_arrays(spec)
        self._chain = {k: float(np.ravel(sa[k])[0]) for k in ("noise_gain", "frequency_ratio", "carrier_phase_rad",
                                                              "adc_noise_v", "adc_noise_lsb", "adc_snr_db")}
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
        self.limit = (_root_log(lambda nn: self.excess(nn, None), lin_limit_v / 2, lin_limit_v * 2)
                      if reachable else np.inf)

    def own(self, bits) -> float:
        """The ADC's own per-sample noise at ``bits`` (NaN: no such ADC). [V rms]"""
        ch, spec = self._chain, self.spec
        return float(adc_sample_noise(bits, spec.full_scale_v, spec.adc.enob_loss, ch["adc_noise_v"],
                                      ch["adc_noise_lsb"], ch["adc_snr_db"]))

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
        from .quantiser import worst_case_rms

        spec, ch = self.spec, self._chain
        q = self.q(bits)
        classical = np.sqrt(q * q + n * n * self.lam_r) / self.a_adc
        real = worst_case_rms(self.a_adc, self.a_max, n, self.r, self.c, bits, spec.full_scale_v,
                              spec.adc.enob_loss, spec.adc.samples_per_estimate, self.own(bits),
                              ch["frequency_ratio"], ch["carrier_phase_rad"])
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
        return f * _root_log(lambda t: float(exact_worst_coverage(t, self.a_adc, n, q, self.c, self.r))
                             - self.coverage, self.target / 2, self.target * 2)

    def worst_angle(self) -> float:
        """Angle in [0, pi) of the largest exact RMS at the noise-floor limit. [rad]"""
        n = self.limit if np.isfinite(self.limit) else 1.0
        u1, u2, s1, s2, rho = _angle_grid(self.a_adc, n, 0.0, self.c, self.r, 180)
        from .errormodel import angle_error

        rms = angle_error(u1, u2, s1, s2, rho, method="exact").rms_rad
        return float(np.arctan2(u1, u2)[np.argmax(rms)] % np.pi)

    def noiseless_bits(self) -> int:
        bits = int(np.floor(self.spec.adc.enob_loss)) + 1
        while self.excess(0.0, bits) > 0 and bits < _MAX_BITS:
            bits += 1
        return bits


def _exact_case(spec, case: Case, ex: _Exact) -> Case:
    """Redo one case with the exact statistics in place of (13)."""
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
                       achieved_with_dither_rad=None)
    bits = case.adc_bits if case.adc_bits is not None else int(np.floor(loss)) + 1
    while bits > np.floor(loss) + 1 and excess(n, bits - 1) <= 0:
        bits -= 1
    while excess(n, bits) > 0:
        bits += 1
    n_max = _root_between(lambda nn: excess(nn, bits), max(n, 1e-300), limit)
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
