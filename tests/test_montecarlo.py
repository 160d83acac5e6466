"""Tests of gyrocalc.montecarlo (Monte Carlo of the angle error, read-out simulator).

Every random test is seeded, so each is deterministic; the statistical
tolerances (4 standard errors unless stated) are chosen so that a correct
implementation fails with probability < 1e-4 per compared number for a
random seed.
"""

import math

import numpy as np
import pytest

from gyrocalc.montecarlo import (
    MCResult,
    SimulationResult,
    _combine,
    _moments_lastaxis,
    monte_carlo,
    simulate_readout,
    wrap_angle,
)

DEG = math.pi / 180.0


def linear_var(s1, s2, r, u1, u2):
    """First-order (delta-method) variance of atan2(U1, U2) [rad^2].

    Source: derived here.  With a = atan2(U1, U2), da/dU1 = U2/A^2 and
    da/dU2 = -U1/A^2, so var = (s1^2 U2^2 + s2^2 U1^2 - 2 r s1 s2 U1 U2)/A^4.
    """
    a2 = u1 * u1 + u2 * u2
    return (s1**2 * u2**2 + s2**2 * u1**2 - 2.0 * r * s1 * s2 * u1 * u2) / a2**2


# ---------------------------------------------------------------- wrap_angle
def test_wrap_angle_interval_and_edges():
    # Source: definition, (-pi, pi] with -pi -> +pi.
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(0.25) == 0.25
    assert wrap_angle(-3.5) == pytest.approx(-3.5 + 2 * math.pi)
    x = np.random.default_rng(1).uniform(-50, 50, 10_000)
    y = wrap_angle(x)
    assert np.all(y > -math.pi) and np.all(y <= math.pi)
    k = (x - y) / (2 * math.pi)
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    # rounding edge: a tiny negative number must not come back as -pi
    assert wrap_angle(-1e-300) == -1e-300
    assert wrap_angle(np.nextafter(-math.pi, 0.0)) > -math.pi


# ---------------------------------------------------------- accumulation
def test_pebay_combination_matches_direct_moments():
    # Source: central moments computed directly by numpy on the union.
    rng = np.random.default_rng(2)
    x = 1e-9 * rng.standard_normal(30_001) + 3e-7  # tiny errors, non-zero mean
    parts = np.split(x, [1, 7_000, 20_000])
    acc = None
    for p in parts:
        e = p.copy()[None, :]
        mom = _moments_lastaxis(e, np.empty_like(e))
        acc = mom if acc is None else _combine(acc, mom)
    n, mean, m2, m3, m4 = acc
    d = x - x.mean()
    assert n == x.size
    np.testing.assert_allclose(mean, x.mean(), rtol=1e-14)
    np.testing.assert_allclose(m2, np.sum(d**2), rtol=1e-10)
    np.testing.assert_allclose(m3, np.sum(d**3), rtol=1e-6, atol=1e-10 * np.sum(np.abs(d) ** 3))
    np.testing.assert_allclose(m4, np.sum(d**4), rtol=1e-10)


def test_result_types_and_shapes():
    res = monte_carlo(0.6, 0.8, 1e-3, 1e-3, 0.0, trials=1000)
    assert isinstance(res, MCResult)
    assert res.std_rad.shape == () and res.trials.shape == ()
    res = monte_carlo(np.ones((3, 1)), np.ones((1, 4)), 1e-3, 1e-3, 0.0, trials=100)
    assert res.mean_rad.shape == (3, 4) and res.converged.shape == (3, 4)
    assert np.all(res.trials == 100) and res.trials.dtype == np.int64
    with pytest.raises(ValueError):
        res.std_rad[0, 0] = 1.0  # read-only
    with pytest.raises(ValueError):
        monte_carlo(1, 1, 1e-3, 1e-3, 1.0, trials=10)
    with pytest.raises(ValueError):
        monte_carlo(1, 1, 1e-3, 1e-3, 0.0, trials=10, digits=2)


def test_noiseless_points_are_exact():
    # Source: no noise -> the estimate equals alpha0 (up to atan2 rounding).
    res = monte_carlo([0.0, 1.0, -1.0], [-1.0, 0.0, 0.3], 0.0, 0.0, 0.0, digits=2)
    assert np.all(res.converged)
    assert np.all(np.abs(res.rms_rad) < 1e-15)
    assert np.all(res.trials == 20_000)  # two batches of 10^4 (JCGM 7.9.4 f)


# ------------------------------------------------------- high-SNR std
def test_std_matches_delta_method_at_high_snr():
    # Source: delta-method variance linear_var (written above, derived in its
    # docstring).  Model error: the next term of var is O((s/A)^2) relative;
    # allow 10 (s/A)^2 relative on the std (= 4e-5 here), plus 4 SE.
    ang = np.array([0.0, 17.0, 45.0, 100.0, -135.0, 179.0])[:, None, None] * DEG
    r = np.array([-0.7, 0.0, 0.5])[None, :, None]
    ratio = np.array([1.0, 2.0])[None, None, :]
    a = 1.0
    s1 = 1e-3 * a
    s2 = s1 * ratio
    u1, u2 = a * np.sin(ang), a * np.cos(ang)
    res = monte_carlo(u1, u2, s1, s2, r, trials=100_000, seed=11)
    pred = np.sqrt(linear_var(s1, s2, r, u1, u2))
    tol = 4 * res.std_se_rad + 10 * (np.maximum(s1, s2) / a) ** 2 * pred
    assert res.std_rad.shape == (6, 3, 2)
    assert np.all(np.abs(res.std_rad - pred) <= tol)
    # and the rms agrees as well (the bias is O(s^2/A^2) = 1e-6 of the std)
    assert np.all(np.abs(res.rms_rad - pred) <= 4 * res.rms_se_rad + 1e-5 * pred)


def test_tiny_errors_keep_their_digits():
    # Source: linear_var; s/A = 1e-9, where a naive sum of squares of
    # alpha_hat would lose everything.  4 SE.
    a0 = 0.7
    res = monte_carlo(math.sin(a0), math.cos(a0), 1e-9, 2e-9, 0.3, trials=1_000_000, seed=5)
    pred = math.sqrt(linear_var(1e-9, 2e-9, 0.3, math.sin(a0), math.cos(a0)))
    assert abs(res.std_rad - pred) <= 4 * res.std_se_rad
    assert abs(res.mean_rad) <= 4 * res.mean_se_rad


# ------------------------------------------------------- second-order bias
def corrected_bias(s1, s2, r, a0, a):
    """Second-order bias of atan2(U1 + n1, U2 + n2) [rad].

    Source: derived here (the seed paper's printed eq. (12), M = r s1 s2/A^2,
    is wrong).  With a(U1, U2) = atan2(U1, U2), A^2 = U1^2 + U2^2:
        d2a/dU1^2   = -2 U1 U2 / A^4
        d2a/dU2^2   = +2 U1 U2 / A^4
        d2a/dU1dU2  = (U1^2 - U2^2) / A^4
    so E[e] ~ 1/2 s1^2 a11 + 1/2 s2^2 a22 + r s1 s2 a12
            = [(s2^2 - s1^2) U1 U2 + r s1 s2 (U1^2 - U2^2)] / A^4
            = [(s2^2 - s1^2)/2 sin(2 a0) - r s1 s2 cos(2 a0)] / A^2.
    The next term is O((s/A)^4).
    """
    return ((s2**2 - s1**2) / 2 * np.sin(2 * a0) - r * s1 * s2 * np.cos(2 * a0)) / a**2


def seed_eq12_bias(s1, s2, r, a):
    """The seed paper's printed eq. (12): M = r s1 s2 / A^2 (rejected below)."""
    return r * s1 * s2 / a**2


def test_bias_matches_corrected_formula_and_rejects_seed_eq12():
    # Points chosen where the two formulas differ (sign or size):
    #   a0 = 0,    r = .5, s1 = s2 = .03: corrected -4.5e-4, seed +4.5e-4
    #   a0 = 180,  r = .5, s1 = s2 = .03: corrected -4.5e-4, seed +4.5e-4
    #   a0 = 45,   r =-.5, s1=.02, s2=.04: corrected +6.0e-4, seed -4.0e-4
    #   a0 = 120,  r = .6, s1 = s2 = .03: corrected +2.7e-4, seed +5.4e-4
    a = 1.0
    a0 = np.array([0.0, 180.0, 45.0, 120.0]) * DEG
    r = np.array([0.5, 0.5, -0.5, 0.6])
    s1 = np.array([0.03, 0.03, 0.02, 0.03])
    s2 = np.array([0.03, 0.03, 0.04, 0.03])
    u1, u2 = a * np.sin(a0), a * np.cos(a0)
    u1[1] = 0.0  # exactly 180 deg
    res = monte_carlo(u1, u2, s1, s2, r, trials=2_000_000, seed=3)
    se = res.mean_se_rad  # ~2.1e-5 .. 2.6e-5
    # O((s/A)^4) allowance: 5 (s_max/A)^4 <= 1.3e-5
    model = 5 * (np.maximum(s1, s2) / a) ** 4
    corr = corrected_bias(s1, s2, r, a0, a)
    seed = seed_eq12_bias(s1, s2, r, a)
    assert np.all(np.abs(res.mean_rad - corr) <= 4 * se + model)
    assert np.all(np.abs(res.mean_rad - seed) > 4 * se + model)
    # the bias itself is resolved: many SE away from zero
    assert np.all(np.abs(res.mean_rad) > 8 * se)


# ------------------------------------------------------------ low SNR
def projected_normal_var(kappa):
    """Exact variance of the angle of N((A, 0), s^2 I), kappa = A^2/(2 s^2).

    Source: projected normal density, f(t) = exp(-kappa)/(2 pi) *
    [1 + sqrt(pi) b exp(b^2) (1 + erf b)], b = sqrt(kappa) cos t.
    The mean is 0 by symmetry.
    """
    from scipy.integrate import quad
    from scipy.special import erf

    def f(t):
        b = math.sqrt(kappa) * math.cos(t)
        return math.exp(-kappa) / (2 * math.pi) * (
            1 + math.sqrt(math.pi) * b * math.exp(b * b) * (1 + erf(b))
        )

    return quad(lambda t: t * t * f(t), -math.pi, math.pi, epsabs=1e-12)[0]


def test_low_snr_tends_to_uniform_angle():
    # Source: for s/A -> inf the angle is uniform on (-pi, pi], std pi/sqrt(3)
    # = 1.8138.  At s/A = 10 the first correction is -2 sqrt(pi kappa) on
    # the variance (4 % on the std), so compare with the exact projected
    # normal variance; at s/A = 1000 the correction is 7e-4 on the std.
    uniform = math.pi / math.sqrt(3)
    res = monte_carlo([0.0, 0.0], [1.0, 1.0], [10.0, 1000.0], [10.0, 1000.0], 0.0,
                      trials=400_000, seed=7)
    for i, ratio in enumerate((10.0, 1000.0)):
        kappa = 1.0 / (2 * ratio**2)
        exact = math.sqrt(projected_normal_var(kappa))
        assert abs(res.std_rad[i] - exact) <= 4 * res.std_se_rad[i]
        assert abs(res.mean_rad[i]) <= 4 * res.mean_se_rad[i]
    assert abs(res.std_rad[0] / uniform - 1) < 0.05
    first_order = 2 * math.sqrt(math.pi / (2 * 1000.0**2)) / (2 * uniform)
    assert abs(res.std_rad[1] - uniform) <= 4 * res.std_se_rad[1] + first_order


# --------------------------------------------------------- adaptive stopping
def jcgm_delta(u, digits):
    """JCGM 101 7.9.2: u = c 10^l with c of `digits` digits; delta = 10^l / 2."""
    ell = math.floor(math.log10(u)) - digits + 1
    return 0.5 * 10.0**ell


def test_adaptive_stops_and_agrees_with_long_run():
    a0 = 40 * DEG
    args = (math.sin(a0), math.cos(a0), 1e-3, 2e-3, 0.3)
    res = monte_carlo(*args, digits=2, seed=21)
    assert bool(res.converged)
    assert res.trials % 10_000 == 0 and 20_000 <= res.trials < 10_000_000
    long = monte_carlo(*args, trials=2_000_000, seed=22)
    delta = jcgm_delta(float(long.std_rad), 2)  # 5e-6 for u ~ 1.4e-3
    # Source: JCGM 101 7.9 -- the stabilised result is within delta (~95 %)
    # of the converged value; allow delta + 4 SE of the long run.
    assert abs(res.std_rad - long.std_rad) <= delta + 4 * long.std_se_rad
    assert abs(res.mean_rad - long.mean_rad) <= delta + 4 * long.mean_se_rad
    # same seed -> bit-identical result
    again = monte_carlo(*args, digits=2, seed=21)
    for name in MCResult.__dataclass_fields__:
        assert np.array_equal(getattr(res, name), getattr(again, name))
    other = monte_carlo(*args, digits=2, seed=23)
    assert other.std_rad != res.std_rad


def test_adaptive_per_point_and_cap():
    # The JCGM criterion is relative to the decade of u: std 1.2e-3 gives
    # delta = 5e-5 (2 batches suffice: 2 * 1.2e-3 / sqrt(2e4) = 1.7e-5),
    # std 0.9e-3 gives delta = 5e-6, needing N >= (2 * 0.9e-3 / 5e-6)^2
    # = 1.3e5 trials.  Stopping is per point.
    # With only b = 2 batches s_y has one degree of freedom, so single
    # points sometimes stop early; compare 10 independent copies of each.
    s = np.repeat([1.2e-3, 0.9e-3], 10)
    res = monte_carlo(0.6, 0.8, s, s, 0.2, digits=2, seed=4)
    assert np.all(res.converged)
    assert np.all(res.trials[:10] == 20_000)
    assert np.median(res.trials[10:]) >= 50_000  # ~8e4 over 40 seeds
    assert np.all(res.trials % 10_000 == 0) and res.trials.max() <= 10_000_000
    # a low-SNR point converges too
    low = monte_carlo(0.6, 0.8, 0.5, 0.5, 0.2, digits=2, seed=4)
    assert bool(low.converged)
    # cap respected: 4 digits cannot be reached in 2e4 trials
    cap = monte_carlo(0.6, 0.8, 1e-3, 1e-3, 0.2, digits=4, max_trials=20_000, seed=4)
    assert not bool(cap.converged)
    assert cap.trials == 20_000
    # cap below two batches: batch shrinks to max_trials // 2
    small = monte_carlo(0.6, 0.8, 1e-3, 1e-3, 0.2, digits=4, max_trials=1_000, seed=4)
    assert small.trials == 1_000 and not bool(small.converged)


def test_adaptive_with_chunk_smaller_than_batch():
    # batch of 10^4 split into pieces of 4096 (Pebay combination inside the
    # batch); Source: linear_var, 4 SE + delta.
    a0 = 1.1
    res = monte_carlo(math.sin(a0), math.cos(a0), 1e-3, 1e-3, -0.4, digits=2,
                      chunk=4096, seed=8)
    assert bool(res.converged)
    pred = math.sqrt(linear_var(1e-3, 1e-3, -0.4, math.sin(a0), math.cos(a0)))
    assert abs(res.std_rad - pred) <= 4 * res.std_se_rad + jcgm_delta(pred, 2)


# ---------------------------------------------------------- standard errors
def test_standard_errors_match_spread_of_independent_runs():
    # 200 independent runs of 2000 trials, as 200 identical points of one
    # call (each point gets its own draws).  A non-Gaussian, biased case
    # (s/A = 0.3, s2 = 2 s1, r = 0.4) exercises the m3/m4 terms.
    # Source: the sample sd of 200 estimates has relative sd
    # ~ 1/sqrt(2 * 199) = 0.05, so the ratio must be 1 within 4 * 0.05 = 0.2.
    k = 200
    a0 = 30 * DEG
    res = monte_carlo(np.full(k, math.sin(a0)), math.cos(a0), 0.3, 0.6, 0.4,
                      trials=2000, seed=9)
    for est, se in ((res.mean_rad, res.mean_se_rad), (res.std_rad, res.std_se_rad),
                    (res.rms_rad, res.rms_se_rad)):
        ratio = np.std(est, ddof=1) / np.mean(se)
        assert abs(ratio - 1) < 0.2, ratio
    assert abs(np.mean(res.mean_rad)) > 5 * np.std(res.mean_rad) / math.sqrt(k)


# ------------------------------------------------------------- simulator
def _predicted_rms_over_angles(noise_v, r, c, lsb, m, amp, angles):
    """sqrt(angle average of the linear variance) with quantisation noise.

    Source: tool budget model.  Channel totals s1^2 = noise^2 + q^2,
    s2^2 = (c noise)^2 + q^2 with q^2 = (LSB/sqrt(12))^2 / M (independent on
    the two channels), covariance r c noise^2 (analog part only).
    Returns (rms, var per angle).
    """
    q2 = lsb**2 / 12.0 / m
    v1 = noise_v**2 + q2
    v2 = (c * noise_v) ** 2 + q2
    cov = r * c * noise_v**2
    u1, u2 = amp * np.sin(angles), amp * np.cos(angles)
    var = (v1 * u2**2 + v2 * u1**2 - 2 * cov * u1 * u2) / amp**4
    return math.sqrt(np.mean(var)), var


def test_simulator_dithered_matches_budget_model():
    fs, bits = 2.5, 16
    lsb = 2 * fs / 2**bits  # 7.63e-5 V
    angles = np.arange(16) * (2 * math.pi / 16) + 0.05
    amps = np.array([0.2, 2.0])
    trials = 4000
    for m, noise_v in ((1, lsb), (4, 1.5 * lsb)):
        res = simulate_readout(amps, angles, noise_v=noise_v, correlation=0.5,
                               channel_noise_ratio=1.5, adc_bits=bits,
                               full_scale_v=fs, samples_per_estimate=m,
                               trials=trials, seed=31 + m)
        assert isinstance(res, SimulationResult)
        assert res.mean_rad.shape == (2, 16) and res.clipped_fraction == 0.0
        for i, amp in enumerate(amps):
            pred, var = _predicted_rms_over_angles(noise_v, 0.5, 1.5, lsb, m, amp, angles)
            # SE: rms_j^2 is a mean of T values of e^2 with var(e^2) ~ 2 var_j^2
            # (near-Gaussian e, bias^2/var ~ 1e-6); R^2 = mean_j rms_j^2, so
            # se(R^2) = sqrt(sum_j 2 var_j^2 / T) / J and se(R) = se(R^2)/(2R).
            se = math.sqrt(np.sum(2 * var**2 / trials)) / len(angles) / (2 * pred)
            assert abs(res.rms_over_angles_rad[i] - pred) <= 4 * se
            if m == 1:
                # quantisation matters: the analog-only prediction is rejected
                pred0, _ = _predicted_rms_over_angles(noise_v, 0.5, 1.5, 0.0, m, amp, angles)
                assert abs(res.rms_over_angles_rad[i] - pred0) > 4 * se  # ~8 SE expected
        assert res.worst_rms_rad == res.rms_rad.max()


def test_simulator_undithered_error_is_deterministic():
    fs, bits = 2.5, 12
    lsb = 2 * fs / 2**bits
    angles = np.linspace(0.0, math.pi / 2, 37)
    res = simulate_readout(0.2, angles, noise_v=lsb / 50, correlation=0.0,
                           adc_bits=bits, full_scale_v=fs, trials=200, seed=41)
    # Without dither the error is a deterministic function of the angle:
    spread = np.std(res.mean_rad[0])
    assert np.median(res.std_rad[0]) < 0.1 * spread
    # ... and the rms departs from the LSB/sqrt(12) budget by large factors
    pred, _ = _predicted_rms_over_angles(lsb / 50, 0.0, 1.0, lsb, 1, 0.2, angles)
    ratio = res.rms_rad[0] / pred
    assert ratio.min() < 0.2  # e.g. alpha = 0: U1 codes are exactly 0
    assert ratio.max() > 1.3


def test_simulator_clipping():
    res = simulate_readout([1.0, 3.0], [0.3], noise_v=1e-4, correlation=0.0,
                           adc_bits=12, full_scale_v=2.5, trials=100, seed=1)
    # Source: at 3 V, channel 2 (3 cos 0.3 = 2.87 V > FS) clips on every
    # crest, channel 1 (0.89 V) never: 1/2 of that amplitude's samples.
    assert res.clipped_fraction == pytest.approx(0.25)
    assert res.rms_rad[1, 0] > 10 * res.rms_rad[0, 0]
    res = simulate_readout(1.0, [0.3], noise_v=1e-4, correlation=0.0,
                           adc_bits=12, full_scale_v=2.5, trials=100, seed=1)
    assert res.clipped_fraction == 0.0


def test_simulator_progress_and_reproducible():
    calls = []
    kw = dict(noise_v=1e-4, correlation=0.3, adc_bits=14, full_scale_v=2.5,
              samples_per_estimate=8, trials=300, seed=5)
    res = simulate_readout([0.5, 1.0], np.linspace(0, 1, 5), chunk=1000,
                           progress=lambda d, t: calls.append((d, t)), **kw)
    total = 2 * 5 * 300
    assert len(calls) > 1
    assert calls[-1] == (total, total)
    assert all(t == total for _, t in calls)
    assert all(b[0] > a[0] for a, b in zip(calls, calls[1:]))
    again = simulate_readout([0.5, 1.0], np.linspace(0, 1, 5), chunk=1000, **kw)
    assert np.array_equal(res.rms_rad, again.rms_rad)
