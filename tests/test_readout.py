"""Tests of gyrocalc.readout, the sample-by-sample simulator of the read-out chain.

Every tolerance is stated where it is used and follows from the trial count.
"""

import math

import numpy as np
import pytest

import gyrocalc.montecarlo
from gyrocalc.readout import SimulationResult, simulate_readout

# ---------------------------------------------------------------------------------------
# 1. The crest default is pinned to the implementation before the move to
#    gyrocalc.readout (montecarlo.simulate_readout at commit 6041fea), same seeds. The
#    random stream (PCG64, numpy's normal generator) is the same on every platform; the
#    sines, cosines and arctangents are not bit for bit (SIMD or libm variants differ in
#    the last ulp), so the pins hold within the round-off those can cause: each estimate
#    is an angle of at most pi computed to a few ulps, and a mean or a standard deviation
#    over the trials moves by about that much, a few eps * pi absolute (atol below is
#    ~140 eps pi). A code flip (a sample within an ulp of a threshold) would move a
#    result by ~LSB/trials, far beyond the tolerance: it is as improbable as it is on the
#    machine that made the pins (~1e-13 per sample).

_PINNED_CASES = {
    # dithered, M = 1, correlated noise, unequal channels
    "m1": dict(amplitude_v=[0.2, 2.0], angles_rad=[0.05, 1.0, 2.5, -2.0], noise_v=1e-4, correlation=0.5,
               channel_noise_ratio=1.5, adc_bits=14, full_scale_v=2.5, samples_per_estimate=1, trials=200,
               seed=7),
    # undithered, M = 6, enob loss, carrier phase offset, clipping at 3 V, small chunks
    "m6": dict(amplitude_v=[0.01, 3.0], angles_rad=[0.3, 1.2], noise_v=3e-5, correlation=-0.3,
               channel_noise_ratio=0.8, adc_bits=10, full_scale_v=2.5, enob_loss=0.5, samples_per_estimate=6,
               trials=150, seed=11, carrier_phase_rad=0.4, chunk=1000),
}

_PINNED = {
    "m1": dict(
        mean_rad=['0x1.14482d69217c3p-15', '-0x1.43358c5b87d71p-14', '0x1.4d4bb2d454c29p-13',
                  '-0x1.3650a1258fae1p-18', '0x1.efd9c02c5935cp-18', '0x1.33820adabdeb8p-18',
                  '-0x1.787cbcc5c28f6p-25', '0x1.1f91a09f2ae14p-18'],
        std_rad=['0x1.4b2b576660f93p-11', '0x1.69f8a73b31349p-11', '0x1.8fc5853d63a94p-11',
                 '0x1.9cc221cd5f3ffp-11', '0x1.3434e88f24656p-14', '0x1.1a139ab646990p-14',
                 '0x1.7a6d2a321fe86p-14', '0x1.277d49c930c4ap-14'],
        rms_rad=['0x1.4aca95664bba3p-11', '0x1.6b518baf65b98p-11', '0x1.97621b273c232p-11',
                 '0x1.9bbb767e7de15p-11', '0x1.34fe44830cfbcp-14', '0x1.1a06b0b692822p-14',
                 '0x1.797aae0c3c334p-14', '0x1.274c16dd51577p-14'],
        rms_se_rad=['0x1.b90c03dc9332cp-16', '0x1.27fcabe3e6c9fp-15', '0x1.6c1b7c21e4e4ep-15',
                    '0x1.233e4f6e0ccf1p-15', '0x1.2fba4fcb4629cp-21', '0x1.e03200fd2f444p-19',
                    '0x1.72777c149c475p-18', '0x1.0deba4e54a0f7p-18'],
        clipped=0.0, worst='0x1.9bbb767e7de15p-11'),
    "m6": dict(
        mean_rad=['-0x1.3333333333333p-2', '0x1.6413fc6bfcf0ep-2', '0x1.eeff6f8c2b03dp-7',
                  '-0x1.4dc8617630800p-7'],
        std_rad=['0x0.0p+0', '0x1.ee0d3c4d43937p-5', '0x1.814953daafb56p-58', '0x0.0p+0'],
        rms_rad=['0x1.3333333333333p-2', '0x1.695bcc3ee9421p-2', '0x1.eeff6f8c2b041p-7',
                 '0x1.4dc8617630800p-7'],
        rms_se_rad=['0x1.8b754b6b3bd8ap-33', '0x1.f8fb1727710cap-9', '0x0.0p+0', '0x0.0p+0'],
        clipped=0.25, worst='0x1.695bcc3ee9421p-2'),
}


#: absolute tolerance of the pins: ~140 eps * pi, round-off of angles up to pi [rad]
_PIN_ATOL = 1e-13


def test_crest_default_reproduces_pinned_numbers():
    for name, kw in _PINNED_CASES.items():
        kw = dict(kw)
        res = simulate_readout(kw.pop("amplitude_v"), kw.pop("angles_rad"), **kw)
        pin = _PINNED[name]
        for field in ("mean_rad", "std_rad", "rms_rad", "rms_se_rad"):
            got = np.asarray(getattr(res, field)).ravel()
            want = np.array([float.fromhex(x) for x in pin[field]])
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=_PIN_ATOL, err_msg=f"{name} {field}")
        # a fraction of whole samples: counts, the same on every machine
        assert res.clipped_fraction == pin["clipped"]
        np.testing.assert_allclose(res.worst_rms_rad, float.fromhex(pin["worst"]), rtol=1e-9, atol=_PIN_ATOL)


def test_montecarlo_reexports_the_simulator():
    assert gyrocalc.montecarlo.simulate_readout is simulate_readout
    assert gyrocalc.montecarlo.SimulationResult is SimulationResult


# ---------------------------------------------------------------------------------------
# The API: which noise, which scheme

from gyrocalc.quantiser import angle_error_quantised, estimate_moments, quantiser_levels  # noqa: E402
from gyrocalc.stages.demodulator import crest_phases, noise_gain, sine_phases  # noqa: E402

FS = 2.5  # bipolar full scale [V]


def _lsb(bits):
    return 2 * FS / 2**bits


def test_exactly_one_noise_and_the_scheme_checks():
    kw = dict(correlation=0.0, adc_bits=12, full_scale_v=FS, trials=10)
    with pytest.raises(ValueError, match="exactly one"):
        simulate_readout(0.5, 0.3, **kw)
    with pytest.raises(ValueError, match="exactly one"):
        simulate_readout(0.5, 0.3, noise_v=1e-4, sample_noise_v=1e-4, **kw)
    with pytest.raises(ValueError, match="adc_noise_v"):
        simulate_readout(0.5, 0.3, noise_v=1e-4, adc_noise_v=-1e-4, **kw)
    ph = sine_phases(64, 1 / 32)
    with pytest.raises(ValueError, match="carrier_phase_rad"):
        simulate_readout(0.5, 0.3, noise_v=1e-4, phases=ph, carrier_phase_rad=0.2, **kw)
    with pytest.raises(ValueError, match="differs"):
        simulate_readout(0.5, 0.3, noise_v=1e-4, phases=ph, samples_per_estimate=32, **kw)
    with pytest.raises(ValueError, match="same non-zero length"):
        simulate_readout(0.5, 0.3, noise_v=1e-4, phases=(ph[0], ph[1][:-1]), **kw)
    with pytest.raises(ValueError, match="exactly one"):
        angle_error_quantised(0.5, 0.3, **{k: v for k, v in kw.items() if k != "trials"})
    with pytest.raises(ValueError, match="differs"):
        angle_error_quantised(0.5, 0.3, noise_v=1e-4, phases=ph, samples_per_estimate=32,
                              **{k: v for k, v in kw.items() if k != "trials"})


def test_noise_v_is_the_estimates_noise_for_any_scheme():
    kw = dict(correlation=0.3, channel_noise_ratio=1.2, adc_bits=12, full_scale_v=FS)
    n = 2e-4
    for ph in (sine_phases(64, 1 / 32), sine_phases(100, 0.0311, 0.3), crest_phases(8)):
        per_sample = n / math.sqrt(noise_gain(ph))
        a = simulate_readout(0.5, [0.3, 2.0], noise_v=n, phases=ph, trials=50, seed=2, **kw)
        b = simulate_readout(0.5, [0.3, 2.0], sample_noise_v=per_sample, phases=ph, trials=50, seed=2, **kw)
        assert np.array_equal(a.rms_rad, b.rms_rad) and np.array_equal(a.est_var_v, b.est_var_v)
        # the exact model converts alike (before, it took noise_v sqrt(M) whatever the phases)
        qa = angle_error_quantised(0.5, [0.3, 2.0], noise_v=n, phases=ph, **kw)
        qb = angle_error_quantised(0.5, [0.3, 2.0], sample_noise_v=per_sample, phases=ph, **kw)
        assert np.array_equal(qa.rms_rad, qb.rms_rad)
    # the crest default: noise_v sqrt(M) per sample, as before, bit for bit
    qa = angle_error_quantised(0.5, [0.3, 2.0], noise_v=n, samples_per_estimate=8, **kw)
    qb = angle_error_quantised(0.5, [0.3, 2.0], sample_noise_v=n * math.sqrt(8), samples_per_estimate=8, **kw)
    assert np.array_equal(qa.rms_rad, qb.rms_rad)


def test_adc_noise_joins_the_analog_noise_in_the_exact_model():
    lsb = _lsb(10)
    kw = dict(channel_noise_ratio=1.5, adc_bits=10, full_scale_v=FS, phases=sine_phases(64, 1 / 32))
    ang = np.linspace(0.0, 1.5, 7)
    # no analog noise: the ADC noise alone, independent between the channels, whatever r
    a = angle_error_quantised(0.3, ang, sample_noise_v=0.0, adc_noise_v=0.5 * lsb, correlation=0.7, **kw)
    b = angle_error_quantised(0.3, ang, sample_noise_v=0.5 * lsb, correlation=0.0,
                              **{**kw, "channel_noise_ratio": 1.0})
    assert np.array_equal(a.rms_rad, b.rms_rad) and np.array_equal(a.mean_rad, b.mean_rad)
    # both: one Gaussian per sample, sqrt(s^2 + d^2), correlation r s1 s2 / (t1 t2)
    s, d, r = 0.3 * lsb, 0.4 * lsb, 0.6
    t1, t2 = math.hypot(s, d), math.hypot(1.5 * s, d)
    a = angle_error_quantised(0.3, ang, sample_noise_v=s, adc_noise_v=d, correlation=r, **kw)
    cmin, cmax = quantiser_levels(10)
    y, x, vy, vx, cv = estimate_moments(0.3 * np.sin(ang) / lsb, 0.3 * np.cos(ang) / lsb, t1 / lsb, t2 / lsb,
                                        r * 1.5 * s * s / (t1 * t2), cmin=cmin, cmax=cmax, phases=kw["phases"])
    assert np.allclose(a.mean_rad, np.arctan2(y, x) - ang, rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------------
# 2. The dithered regime: the linear prediction with the scheme's noise gain

#: the schemes compared: crest, sine over two whole carrier periods (f0/fs = 1/32),
#: and sine at a non-coherent ratio (0.0311: 3.11 periods in 100 samples) with a phase
SCHEMES = {
    "crest M=16": crest_phases(16),
    "sine M=64, 1/32": sine_phases(64, 1 / 32),
    "sine M=100, 0.0311": sine_phases(100, 0.0311, 0.3),
}


def _linear_prediction(amps, angles, g, s1, s2, r, lsb, adc):
    """Per-channel estimate variances, covariance and the angle variance D (seed's formula). [V^2, rad^2]"""
    v1 = g * (s1**2 + lsb**2 / 12 + adc**2)
    v2 = g * (s2**2 + lsb**2 / 12 + adc**2)
    cov = g * r * s1 * s2  # the analog part only: quantisation and ADC noise are independent
    u1 = amps[:, None] * np.sin(angles)[None, :]
    u2 = amps[:, None] * np.cos(angles)[None, :]
    d = (v1 * u2**2 + v2 * u1**2 - 2 * cov * u1 * u2) / amps[:, None] ** 4
    return v1, v2, cov, d


def test_dithered_regime_matches_linear_prediction_with_noise_gain():
    bits = 16
    lsb = _lsb(bits)                                   # 76 uV
    s, r, c, adc = 2.5 * lsb, 0.5, 1.5, 0.5 * lsb      # per-sample: 2.5 and 3.75 LSB analog, 0.5 LSB ADC
    angles = np.arange(8) * (2 * math.pi / 8) + 0.1
    amps = np.array([0.2, 2.0])
    trials = 4000
    for name, ph in SCHEMES.items():
        g = noise_gain(ph)
        res = simulate_readout(amps, angles, sample_noise_v=s, correlation=r, channel_noise_ratio=c,
                               adc_bits=bits, full_scale_v=FS, phases=ph, adc_noise_v=adc, trials=trials, seed=3)
        assert res.clipped_fraction == 0.0
        v1, v2, cov, d = _linear_prediction(amps, angles, g, s, c * s, r, lsb, adc)
        pred = np.sqrt(d)
        # e is Gaussian to first order (estimate noise / A <= 2e-4; the second-order bias
        # is ~1e-8 of the rms): rms^2 is a mean of T values of e^2 with variance 2 D^2, so
        # se(rms) = sqrt(D) / sqrt(2 T) (1.1 %); 4 se per point
        se = pred / math.sqrt(2 * trials)
        assert np.all(np.abs(res.rms_rad - pred) <= 4 * se), name
        # the estimates: unbiased (sum w c = 1), variance g (s_i^2 + LSB^2/12 + adc^2);
        # a sample variance has relative se sqrt(2 / (T - 1)) (2.2 %); 4 se
        u = np.stack([amps[:, None] * np.sin(angles), amps[:, None] * np.cos(angles)])
        var = np.array([v1, v2])[:, None, None]
        assert np.all(np.abs(res.est_mean_v - u) <= 4 * np.sqrt(var / trials)), name
        assert np.all(np.abs(res.est_var_v / var - 1) <= 4 * math.sqrt(2 / (trials - 1))), name
        if name.startswith("sine"):
            # the crest scheme's gain 1/M would predict 0.71 times the rms: rejected by > 20 se
            wrong = np.sqrt(_linear_prediction(amps, angles, 1 / len(ph[0]), s, c * s, r, lsb, adc)[3])
            assert np.all(np.abs(res.rms_rad - wrong) > 20 * se), name


def test_sine_doubles_the_quantisation_variance_of_the_estimate():
    # analog noise 0.7 LSB per sample, r = 0: it dithers the quantiser (the exact
    # per-sample variance departs from s^2 + LSB^2/12 by at most 1.3e-4 LSB^2, 0.16 % of
    # LSB^2/12, by sample_moments), so each sample's quantisation error adds LSB^2/12, and the estimate's
    # quantisation variance is g LSB^2/12 = (LSB^2/12)(1/M) crest, (LSB^2/12)(2/M) sine.
    bits, m = 16, 64
    lsb = _lsb(bits)
    s = 0.7 * lsb
    angles = np.array([0.3, 1.1, 2.2, 4.0])
    trials = 20_000
    q = {}
    for name, ph in (("crest", crest_phases(m)), ("sine", sine_phases(m, 1 / 32))):
        res = simulate_readout(0.2, angles, sample_noise_v=s, correlation=0.0, adc_bits=bits, full_scale_v=FS,
                               phases=ph, trials=trials, seed=17)
        g = noise_gain(ph)
        # the estimate's variance less its analog part, pooled over 2 channels x 4 angles
        # (independent, r = 0) [V^2]
        q[name] = float(np.mean(res.est_var_v - g * s**2))
        # se: each sample variance of g (s^2 + LSB^2/12) has relative se sqrt(2/(T-1)),
        # pooled over 8: se(q) = g (s^2 + LSB^2/12) sqrt(2/(T-1)) / sqrt(8) (2.5 % of q); 4 se
        se = g * (s**2 + lsb**2 / 12) * math.sqrt(2 / (trials - 1)) / math.sqrt(8)
        expected = lsb**2 / 12 * (1 / m if name == "crest" else 2 / m)
        assert abs(q[name] - expected) <= 4 * se, (name, q[name] / expected)
    # ratio 2 within the two 2.5 % errors combined (4 se: 0.29)
    assert abs(q["sine"] / q["crest"] - 2) <= 4 * 2 * math.hypot(0.025, 0.025)


# ---------------------------------------------------------------------------------------
# 3. The quiet regime: the exact model for any phases


def _exact_moments(amps, angles, s1, s2, rho, lsb, bits, ph):
    """The estimates' exact means, variances and covariance [LSB, LSB^2] (U1, U2 order)."""
    cmin, cmax = quantiser_levels(bits)
    return estimate_moments(amps[:, None] * np.sin(angles) / lsb, amps[:, None] * np.cos(angles) / lsb,
                            s1 / lsb, s2 / lsb, rho, cmin=cmin, cmax=cmax, phases=ph)


def _second_order_bias(amps, angles, s1, s2, rho, lsb, bits, ph):
    """The atan2's second-order bias from the estimates' exact moments [rad].

    angle_error_quantised's mean is atan2 of the estimates' means; the simulated mean
    of atan2 adds half the Hessian contracted with their covariance (a few tenths of a
    standard error of the simulated mean for the crest scheme's larger noise here).
    """
    y, x, vy, vx, cv = _exact_moments(amps, angles, s1, s2, rho, lsb, bits, ph)
    return (x * y * (vx - vy) + (y * y - x * x) * cv) / (x * x + y * y) ** 2


def _check_against_exact(res, ex, bias, trials):
    """Mean and rms of the simulation against the exact model, each within 4 standard errors.

    Mean: se = std / sqrt(T) with the model's std. RMS: the simulation's own se of the
    rms (from the spread of e^2; the errors are far from Gaussian here), floored by the
    Gaussian one sqrt(4 mu^2 sd^2 + 2 sd^4) / sqrt(T) / (2 rms) for points where no
    code flipped in T trials.
    """
    mu, sd = ex.mean_rad + bias, ex.std_rad
    rms = np.sqrt(mu * mu + sd * sd)
    se_mean = sd / math.sqrt(trials)
    se_rms = np.maximum(res.rms_se_rad, np.sqrt((4 * mu**2 * sd**2 + 2 * sd**4) / trials) / (2 * rms))
    zm = np.abs(res.mean_rad - mu) / se_mean
    zr = np.abs(res.rms_rad - rms) / se_rms
    assert np.all(zm <= 4) and np.all(zr <= 4), (zm.max(), zr.max())
    return zm.max(), zr.max()


@pytest.mark.slow
def test_quiet_regime_matches_exact_model_for_any_phases():
    bits = 8
    lsb = _lsb(bits)                                   # 19.5 mV: 15 and 87 LSB amplitudes
    angles = np.array([0.05, 0.7, 1.9, 3.3, 4.4, 5.8])
    amps = np.array([0.3, 1.7])
    r, c, trials = 0.5, 1.5, 4000
    schemes = {"crest M=8": crest_phases(8), **{k: v for k, v in SCHEMES.items() if k.startswith("sine")}}
    for s_lsb in (0.05, 0.2):                          # per-sample noise of channel 1 (channel 2: 1.5x)
        s = s_lsb * lsb
        for name, ph in schemes.items():
            res = simulate_readout(amps, angles, sample_noise_v=s, correlation=r, channel_noise_ratio=c,
                                   adc_bits=bits, full_scale_v=FS, phases=ph, trials=trials, seed=3)
            ex = angle_error_quantised(amps[:, None], angles[None, :], sample_noise_v=s, correlation=r,
                                       channel_noise_ratio=c, adc_bits=bits, full_scale_v=FS, phases=ph)
            # the deterministic error is what the comparison is about: up to 0.02 rad
            assert np.max(np.abs(ex.mean_rad)) > 10 * np.max(ex.std_rad) / math.sqrt(trials)
            _check_against_exact(res, ex, _second_order_bias(amps, angles, s, c * s, r, lsb, bits, ph), trials)


# ---------------------------------------------------------------------------------------
# 4. ADC noise is dither too


def test_adc_noise_alone_matches_exact_model_with_independent_noise():
    bits = 8
    lsb = _lsb(bits)
    adc = 0.5 * lsb
    angles = np.array([0.05, 0.7, 1.9, 3.3, 4.4, 5.8])
    amps = np.array([0.3, 1.7])
    trials = 4000
    for name, ph in (("crest M=8", crest_phases(8)), ("sine M=64, 1/32", sine_phases(64, 1 / 32))):
        # no analog noise; the correlation of the (absent) analog noise plays no part
        res = simulate_readout(amps, angles, sample_noise_v=0.0, correlation=0.7, adc_bits=bits, full_scale_v=FS,
                               phases=ph, adc_noise_v=adc, trials=trials, seed=23)
        ex = angle_error_quantised(amps[:, None], angles[None, :], sample_noise_v=adc, correlation=0.0,
                                   adc_bits=bits, full_scale_v=FS, phases=ph)
        _check_against_exact(res, ex, _second_order_bias(amps, angles, adc, adc, 0.0, lsb, bits, ph), trials)
        # the estimates' variances against the exact ones (half an LSB of noise nearly
        # dithers: the per-sample variance departs from adc^2 + LSB^2/12 by up to 2.4 %,
        # which the exact model has); a sample variance's relative se is sqrt(2/(T-1)) (2.2 %); 4 se
        _, _, v1, v2, _ = _exact_moments(amps, angles, adc, adc, 0.0, lsb, bits, ph)
        var = np.stack([v1, v2]) * lsb**2
        assert np.all(np.abs(res.est_var_v / var - 1) <= 4 * math.sqrt(2 / (trials - 1))), name
