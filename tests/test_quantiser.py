"""The exact statistics of the real quantiser (gyrocalc.quantiser), pinned from outside.

Sources of the numbers: math.erfc; a seeded sample-by-sample simulation of the quantiser
written here independently (numpy rint + clip, the convention of the module docstring),
with tolerances of 4.5 standard errors from its sample count; the classical results of
Widrow's quantisation theory (mean u, variance s^2 + 1/12 once the noise dithers); the
noiseless limit (pure rounding); brute-force grids and dense angle scans for the worst
case; and the baseline spec's answers checked against simulate_readout.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrocalc import quantiser as Q
from gyrocalc.montecarlo import simulate_readout

SE = 4.5   # standard errors allowed for seeded Monte Carlo comparisons


def sample_quantiser(u, s, n, rng, cmin=-np.inf, cmax=np.inf):
    """Independent sampler: codes of clip(rint(u + s z)) for n draws. [code]"""
    return np.clip(np.rint(u + s * rng.standard_normal(n)), cmin, cmax)


def test_ndtr_against_math_erfc():
    x = np.concatenate([np.linspace(-37, 37, 40001), [0.0, -1e-300, 1e-300]])
    ref = np.array([0.5 * math.erfc(-v / math.sqrt(2)) for v in x])
    got = Q.ndtr(x)
    ok = ref > 1e-300                                  # normal (not subnormal) results
    assert np.max(np.abs(got[ok] / ref[ok] - 1)) < 2e-13
    assert Q.ndtr(-np.inf) == 0 and Q.ndtr(np.inf) == 1
    # the vectorised Chebyshev form (large arrays) agrees with the element-wise one
    big = np.linspace(-30, 30, Q._SMALL + 1)
    small = np.concatenate([Q.ndtr(c) for c in np.array_split(big, 3)])
    assert np.max(np.abs(Q.ndtr(big) - small) / np.maximum(small, 1e-300)) < 2e-13


def test_one_sample_against_simulation_over_the_noise_range():
    """Mean and variance of Q(u + s z) at 24 inputs, s/LSB from 0.02 to 2."""
    rng = np.random.default_rng(20261214)
    n = 400_000
    cases = [(u, s) for s in (0.02, 0.05, 0.1, 0.2, 0.3, 0.45, 0.7, 1.0, 1.5, 2.0)
             for u in (0.13, 0.47)] + [(1234.49, 0.15), (-7.31, 0.4), (0.5, 0.08), (-0.5, 0.3)]
    assert len(cases) >= 20
    for u, s in cases:
        x = sample_quantiser(u, s, n, rng)
        mean, var = Q.sample_moments(u, s)
        se_mean = x.std() / math.sqrt(n)
        se_var = np.std((x - x.mean()) ** 2) / math.sqrt(n)
        assert abs(float(mean) - x.mean()) <= SE * se_mean + 1e-12, (u, s)
        assert abs(float(var) - x.var()) <= SE * se_var + 1e-12, (u, s)


def test_one_sample_with_clipping_against_simulation():
    """An 8-bit quantiser (codes -128..127) near its top: the clipped tail is summed."""
    rng = np.random.default_rng(7)
    n = 400_000
    cmin, cmax = Q.quantiser_levels(8)
    assert (cmin, cmax) == (-128, 127)
    for u, s in [(126.8, 0.3), (127.6, 0.5), (-128.3, 0.6), (127.0, 2.5), (129.0, 1.0)]:
        x = sample_quantiser(u, s, n, rng, cmin, cmax)
        mean, var = Q.sample_moments(u, s, cmin, cmax)
        assert abs(float(mean) - x.mean()) <= SE * x.std() / math.sqrt(n) + 1e-12, (u, s)
        assert abs(float(var) - x.var()) <= SE * np.std((x - x.mean()) ** 2) / math.sqrt(n) + 1e-12, (u, s)


def test_classical_limit_to_1e9():
    """Where the noise dithers, the level sums give mean u and variance s^2 + 1/12.

    Widrow & Kollar: the k-th harmonic of the conditional mean error is damped by
    exp(-2 pi^2 k^2 s^2); at s = 1.2 that is 4.6e-13, far below 1e-9.
    """
    u = np.linspace(-3.0, 3.0, 61)
    for s in (1.2, 1.35, 1.49):
        mean, var = Q._level_sums(u, np.full(u.shape, s), np.full(u.shape, -np.inf), np.full(u.shape, np.inf))
        assert np.max(np.abs(mean - u)) < 1e-9
        assert np.max(np.abs(var / (s * s + 1 / 12) - 1)) < 1e-9
    # and below that it departs, by about the first harmonic: at s = 0.4 the bias
    # amplitude is (1/pi) exp(-2 pi^2 0.16) = 0.0136 LSB
    mean, _ = Q.sample_moments(np.linspace(-0.5, 0.5, 1001), 0.4)
    assert np.max(np.abs(mean - np.linspace(-0.5, 0.5, 1001))) == pytest.approx(
        math.exp(-2 * math.pi**2 * 0.16) / math.pi, rel=0.02)


def test_noiseless_limit_is_rounding():
    u = np.array([-2.5, -1.49, -0.5, 0.0, 0.3, 0.5, 0.51, 7.5, 130.2])
    mean, var = Q.sample_moments(u, 0.0, -128, 127)
    assert np.array_equal(mean, np.clip(np.rint(u), -128, 127))      # half to even, as numpy
    assert np.all(var == 0)
    # a vanishing noise tends to it away from the thresholds
    mean, var = Q.sample_moments(u[u != np.rint(u) + 0.5], 1e-7)
    away = u[u != np.rint(u) + 0.5]
    mask = np.abs(away - np.rint(away)) < 0.49
    assert np.allclose(mean[mask], np.rint(away[mask]), atol=1e-15)


def test_cross_covariance_against_simulation():
    rng = np.random.default_rng(11)
    n = 2_000_000
    for u1, u2, s1, s2, r in [(0.45, 0.4, 0.1, 0.1, 0.8), (0.2, -0.3, 0.5, 0.3, -0.6),
                               (0.5, 0.5, 0.05, 0.05, 0.95), (3.3, -1.45, 0.8, 1.1, 0.4),
                               (0.49, -0.49, 0.02, 0.03, -0.9)]:
        z1 = rng.standard_normal(n)
        z2 = r * z1 + math.sqrt(1 - r * r) * rng.standard_normal(n)
        q1, q2 = np.rint(u1 + s1 * z1), np.rint(u2 + s2 * z2)
        prod = (q1 - q1.mean()) * (q2 - q2.mean())
        got = float(Q.sample_covariance(u1, u2, s1, s2, r))
        assert abs(got - prod.mean()) <= SE * prod.std() / math.sqrt(n) + 1e-12, (u1, u2, s1, s2, r)
    # dithered: exactly the analog covariance
    assert float(Q.sample_covariance(0.3, 0.1, 3.0, 2.0, 0.2)) == pytest.approx(0.2 * 3 * 2, rel=1e-15)


def test_estimate_moments_any_sample_phases():
    """A sine-reference demodulation: 8 samples per carrier period, weights 2 sin / M."""
    rng = np.random.default_rng(3)
    m, trials = 16, 200_000
    c = np.sin(2 * np.pi * (np.arange(m) + 0.3) / 8)
    w = 2 * c / m
    u1, u2, s, r = 37.3, -12.8, 0.25, 0.5
    mu1, mu2, v1, v2, cv = Q.estimate_moments(u1, u2, s, s, r, phases=(c, w))
    z1 = rng.standard_normal((trials, m))
    z2 = r * z1 + math.sqrt(1 - r * r) * rng.standard_normal((trials, m))
    e1 = (np.rint(u1 * c + s * z1) * w).sum(axis=1)
    e2 = (np.rint(u2 * c + s * z2) * w).sum(axis=1)
    for got, x in ((mu1, e1), (mu2, e2)):
        assert abs(float(got) - x.mean()) <= SE * x.std() / math.sqrt(trials)
    for got, x in ((v1, e1), (v2, e2)):
        assert abs(float(got) - x.var()) <= SE * np.std((x - x.mean()) ** 2) / math.sqrt(trials)
    prod = (e1 - e1.mean()) * (e2 - e2.mean())
    assert abs(float(cv) - prod.mean()) <= SE * prod.std() / math.sqrt(trials)


def test_crest_estimate_keeps_the_bias():
    """The quantiser is odd, so E[U_hat] - U = b(U) for every M with crest sampling."""
    u, s = 0.41, 0.05
    b1 = Q.estimate_moments(u, 0.0, s, s, 0.0, phases=Q.crest_phases(1))[0] - u
    b16 = Q.estimate_moments(u, 0.0, s, s, 0.0, phases=Q.crest_phases(16))[0] - u
    assert float(b16) == pytest.approx(float(b1), rel=1e-12)
    # rounding gives -0.41; the code flips up with P(z > 0.09 / 0.05) = Phi(-1.8)
    assert float(b1) == pytest.approx(-0.41 + 0.5 * math.erfc(1.8 / math.sqrt(2)), rel=1e-12)


def _brute_w(s1, s2, rho, m, g=1500):
    """sqrt(max lambda_max(K)) on a uniform g x g torus grid, computed from the parts."""
    phi = np.linspace(-0.5, 0.5, g, endpoint=False)
    mu1, v1 = Q.sample_moments(phi, s1)
    mu2, v2 = Q.sample_moments(phi, s2)
    b1, b2 = mu1 - phi, mu2 - phi
    k11 = (b1 * b1 + v1 / m)[:, None]
    k22 = (b2 * b2 + v2 / m)[None, :]
    cov = np.array([[0.0]])
    if rho:
        # the covariance from the tetrachoric series directly
        cov = np.array([Q.sample_covariance(p, phi, s1, s2, rho) for p in phi])
    k12 = b1[:, None] * b2[None, :] + cov / m
    lam = 0.5 * (k11 + k22) + np.sqrt(0.25 * (k11 - k22) ** 2 + k12 * k12)
    return math.sqrt(lam.max())


@pytest.mark.parametrize("s1,c,rho,m", [
    (0.003, 1.0, 0.2, 1), pytest.param(0.03, 1.0, 0.2, 16, marks=pytest.mark.slow), (0.1, 1.0, 0.0, 1),
    pytest.param(0.15, 1.5, -0.6, 4, marks=pytest.mark.slow), pytest.param(0.3, 0.7, 0.9, 1, marks=pytest.mark.slow),
    pytest.param(0.45, 1.0, 0.2, 64, marks=pytest.mark.slow), pytest.param(0.8, 1.0, 0.5, 1, marks=pytest.mark.slow),
])
def test_torus_search_is_not_beaten_by_a_brute_grid(s1, c, rho, m):
    w = float(Q.torus_worst(s1, c * s1, rho, m).w[0])
    brute = _brute_w(s1, c * s1, rho, m, g=600 if rho else 1500)
    assert brute <= w * (1 + 1e-12)
    assert brute >= w * (1 - 0.02)    # the brute grid's own spacing costs it a little


def test_noiseless_and_classical_ends_of_the_coefficient():
    # no noise: both channels half an LSB off at 45 deg, w = sqrt(1/4 + 1/4)
    assert float(Q.torus_worst(0.0).w[0]) == pytest.approx(math.sqrt(0.5), rel=1e-12)
    # dithered: sqrt((lambda_max(S) + 1/12) / M) with S = s^2 [[1, r], [r, 1]]
    s, r, m = 2.0, 0.2, 4
    assert float(Q.classical_w(s, s, r, m)) == pytest.approx(math.sqrt((s * s * 1.2 + 1 / 12) / m))
    assert Q.is_classical(s, s, r) and not Q.is_classical(1.2, 1.2, r)
    # the torus search meets the classical value where the two regimes join
    assert float(Q.torus_worst(1.45, 1.45, 0.2, 2).w[0]) == pytest.approx(
        float(Q.classical_w(1.45, 1.45, 0.2, 2)), rel=1e-9)


@pytest.mark.parametrize("bits,nf,m,r", [(17, -110, 1, 0.2), (16, -110, 1, 0.2), (15, -110, 16, 0.2),
                                         (16, -120, 1, 0.0)])
def test_dense_angle_scan_never_beats_the_bound_and_comes_close(bits, nf, m, r):
    """At A_min of the baseline (A/LSB = 650..5000), 400 000 angles around the worst
    direction and the golden refinement: never above the bound (to first order in
    LSB/A), within 0.2 % of it."""
    fs, a = 2.5, 0.2
    n = fs * 10 ** (nf / 20)
    lsb = 2 * fs / 2**bits
    alpha, rms, bound = Q.search_worst_angle(a, noise_v=n, correlation=r, adc_bits=bits, full_scale_v=fs,
                                             samples_per_estimate=m, max_points=400_000)
    assert rms <= bound * (1 + 2 * lsb / a)
    assert rms >= bound * (1 - 2e-3)
    # a uniform 3600-angle grid can be well below the worst case
    grid = Q.angle_error_quantised(a, np.linspace(0, 2 * np.pi, 3600, endpoint=False), noise_v=n, correlation=r,
                                   adc_bits=bits, full_scale_v=fs, samples_per_estimate=m).rms_rad
    assert grid.max() <= bound * (1 + 2 * lsb / a)


def test_worst_case_is_largest_at_a_min_and_clipping_raises_it():
    fs, n = 2.5, 2.5 * 10 ** (-110 / 20)
    base = float(Q.worst_case_rms(0.2, 2.0, n, 0.2, 1.0, 17, fs))
    assert base == pytest.approx(float(Q.worst_case_rms(0.2, 0.2, n, 0.2, 1.0, 17, fs)), rel=1e-12)
    # the signal itself beyond the last level: much worse at A_max, and the bound says so
    clipped = float(Q.worst_case_rms(2.4, 2.6, n, 0.2, 1.0, 17, fs))
    unclipped = float(Q.worst_case_rms(2.4, 2.4, n, 0.2, 1.0, 17, fs))
    assert clipped > 10 * unclipped


@pytest.mark.slow
def test_baseline_quiet_floors_simulate_meets_and_agrees():
    """At -105 and -110 dBFS the baseline needs 17 bits (LSB/sqrt(12) says 16); the
    read-out simulated sample by sample at the predicted worst angle meets 0.01 deg with
    17 bits, agrees with solve's achieved error within its standard errors, and misses
    with 16."""
    from gyrocalc.budget import solve
    from gyrocalc.spec import load_spec
    from conftest import CONFIGS

    spec = load_spec(CONFIGS / "hrg-baseline.yaml", overrides=["noise_floor=[-105 dB, -110 dB]"])
    sol = solve(spec)
    target = spec.target_electrical_rad
    for case in sol.cases:
        assert case.adc_bits == 17 and case.adc_bits_classical == 16
        n = spec.reference_v * 10 ** (case.noise_floor_db / 20)
        for bits, meets in ((17, True), (16, False)):
            alpha, pred, bound = Q.search_worst_angle(0.2, noise_v=n, correlation=0.2, adc_bits=bits,
                                                      full_scale_v=2.5)
            res = simulate_readout(0.2, alpha, noise_v=n, correlation=0.2, adc_bits=bits, full_scale_v=2.5,
                                   trials=20_000, seed=bits)
            sim, se = float(res.rms_rad[0, 0]), float(res.rms_se_rad[0, 0])
            assert abs(sim - pred) <= SE * se
            assert (sim + SE * se <= target) if meets else (sim - SE * se > target)
            if bits == 17:
                assert abs(sim - case.achieved_sigma_rad) <= SE * se + 2e-3 * case.achieved_sigma_rad


# ---------------------------------------------------------------------------------------
# The worst of scanned angles does not hinge on a last-digit tie


def test_worst_index_breaks_round_off_ties_by_the_smallest_angle():
    from gyrocalc.quantiser import worst_index

    angles = np.radians([315.0, 45.0, 135.0, 225.0])
    base = np.array([2.0, 1.0, 2.0, 1.0])  # 135 and 315 deg equally bad, as for r > 0
    for eps in (-4e-16, 0.0, 4e-16):  # either one larger by round-off
        rms = base * np.array([1.0 + eps, 1.0, 1.0, 1.0])
        assert worst_index(angles, rms) == 2  # 135 deg, whichever round-off made larger
    # a real difference (1e-6 relative, far above the 1e-9 tie tolerance) decides
    assert worst_index(angles, base * np.array([1.0 + 1e-6, 1, 1, 1])) == 0
    # angles are compared mod 2 pi: -45 deg is 315 deg
    assert worst_index(np.radians([-45.0, 135.0]), [1.0, 1.0]) == 1


def test_scan_worst_angle_takes_the_smaller_of_two_equally_bad_angles():
    """The README's sine example has two equally bad angles (135 and 315 deg); the scan
    returns the smaller however the last digits of their RMS errors fall (this CPU's
    round-off made it 315 deg before the tie-break)."""
    from gyrocalc.stages.demodulator import sine_phases
    from gyrocalc.quantiser import scan_worst_angle

    ph = sine_phases(32, 1.0 / 32, 0.0)  # 32 samples per carrier period
    # 1.6 LSB of noise per sample: dithered, the error is (s/A) sqrt(1 - r sin 2 alpha)
    kw = dict(phases=ph, adc_bits=12, full_scale_v=2.5, noise_v=2e-3, correlation=0.2, channel_noise_ratio=1.0)
    alpha, _ = scan_worst_angle(0.2, **kw)
    assert math.degrees(alpha) == pytest.approx(135.0, abs=0.01)
