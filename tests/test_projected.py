"""Tests of gyrocalc._projected.exact_moments (seed eqs. (3), (4), projected normal).

References used here:

* ``_mp_moments``: the general projected-normal density (Wang & Gelfand 2013, eq. for
  the angle of N(mu, Sigma)) written directly in the error e (no whitening, no Moebius
  map, unlike the code under test), integrated with mpmath.quad at 30 digits over
  (-pi, pi), split at the peak e = 0, at +-sigma_lin 4^k and at the principal-axis
  directions of the noise covariance.
* ``_mp_density_radial``: the same density obtained by doing the radial integral of the
  bivariate normal in polar coordinates numerically (mpmath.quad), which checks the
  closed form itself.
* Seeded Monte Carlo of atan2 on simulated noisy vectors (4 standard errors).
* Asymptotics: linear (delta-method) variance and the second-order bias
  [(s2^2 - s1^2) u1 u2 + r s1 s2 (u1^2 - u2^2)] / A^4 for s/A -> 0 (errormodel module
  docstring, seed eqs. (10)-(12) corrected); uniform error, std pi/sqrt(3), for s/A -> inf.
"""

from __future__ import annotations

import functools
import math

import mpmath as mp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gyrocalc import _projected as P
from gyrocalc._projected import exact_moments

PI = math.pi


# ---------------------------------------------------------------------------------------
# references


def _mp_setup(u1, u2, s1, s2, r):
    u1, u2, s1, s2, r = (mp.mpf(float(v)) for v in (u1, u2, s1, s2, r))
    a0 = mp.atan2(u1, u2)
    s11, s22, s12 = s1 ** 2, s2 ** 2, r * s1 * s2
    det = s11 * s22 - s12 ** 2
    p11, p22, p12 = s22 / det, s11 / det, -s12 / det
    return u1, u2, a0, (s11, s22, s12), det, (p11, p22, p12)


def _mp_density_closed(u1, u2, s1, s2, r):
    """Closed-form projected-normal density of e = alpha_hat - alpha0, as mpmath callable.

    Set up at 30 digits; evaluate it inside ``mp.workdps(30)``.
    """
    with mp.workdps(30):
        u1, u2, a0, _, det, (p11, p22, p12) = _mp_setup(u1, u2, s1, s2, r)
        c = p11 * u1 ** 2 + 2 * p12 * u1 * u2 + p22 * u2 ** 2
        sq2pi = mp.sqrt(2 * mp.pi)

    def f(e):
        th = a0 + e
        x, y = mp.sin(th), mp.cos(th)  # direction (U1, U2): alpha measured from U2 axis
        a = p11 * x * x + 2 * p12 * x * y + p22 * y * y
        b = p11 * x * u1 + p12 * (x * u2 + y * u1) + p22 * y * u2
        m = b / mp.sqrt(a)
        # exp(-c/2) [1 + m Phi(m)/phi(m)] written without overflow
        return (mp.exp(-c / 2) + m * mp.ncdf(m) * sq2pi * mp.exp((m * m - c) / 2)) / (
            2 * mp.pi * mp.sqrt(det) * a)

    return f


def _mp_density_radial(u1, u2, s1, s2, r, e):
    """Density of e by numerical radial integration of the bivariate normal pdf."""
    with mp.workdps(30):
        u1, u2, a0, _, det, (p11, p22, p12) = _mp_setup(u1, u2, s1, s2, r)
        th = a0 + mp.mpf(float(e))
        x, y = mp.sin(th), mp.cos(th)

        def g(rho):
            d1, d2 = rho * x - u1, rho * y - u2
            q = p11 * d1 * d1 + 2 * p12 * d1 * d2 + p22 * d2 * d2
            return rho * mp.exp(-q / 2) / (2 * mp.pi * mp.sqrt(det))

        # split points around the maximum of the integrand along the ray (scale only)
        a = p11 * x * x + 2 * p12 * x * y + p22 * y * y
        b = p11 * x * u1 + p12 * (x * u2 + y * u1) + p22 * y * u2
        rho0 = (b + mp.sqrt(b * b + 4 * a)) / (2 * a)  # maximiser of the integrand
        w = min(1 / mp.sqrt(a), rho0)
        pts = mp.linspace(0, rho0 + 20 * w, 60) + [mp.inf]
        return float(mp.quad(g, pts))


@functools.lru_cache(maxsize=None)
def _mp_moments(u1, u2, s1, s2, r):
    """(I0, mean, var) of e by mpmath.quad of the closed-form density, 30 digits."""
    with mp.workdps(30):
        f0 = _mp_density_closed(u1, u2, s1, s2, r)
        cache = {}

        def f(e):
            if e not in cache:
                cache[e] = f0(e)
            return cache[e]

        _, _, a0, (s11, s22, s12), _, _ = _mp_setup(u1, u2, s1, s2, r)
        uu1, uu2 = mp.mpf(u1), mp.mpf(u2)
        amp2 = uu1 ** 2 + uu2 ** 2
        sig = mp.sqrt(s11 * uu2 ** 2 + s22 * uu1 ** 2 - 2 * s12 * uu1 * uu2) / amp2
        pts = {mp.mpf(0), -mp.pi, mp.pi}
        t = sig
        while t < mp.pi:  # graded split points around the peak
            pts.update((t, -t))
            t *= 4
        ang = mp.atan2(2 * s12, s22 - s11) / 2  # principal axes, angle from the U2 axis
        for k in range(-4, 5):
            d = ang + k * mp.pi / 2 - a0
            d -= 2 * mp.pi * mp.floor((d + mp.pi) / (2 * mp.pi))
            if -mp.pi < d < mp.pi:
                pts.add(d)
        pts = sorted(pts)
        i0 = mp.quad(f, pts)
        i1 = mp.quad(lambda e: e * f(e), pts)
        i2 = mp.quad(lambda e: e * e * f(e), pts)
        mean = i1 / i0
        return float(i0), float(mean), float(i2 / i0 - mean ** 2)


def _case(s_over_a, ratio, r, alpha0, amp=1.0):
    """(u1, u2, s1, s2, r) with s1 s2 = (s/A)^2 A^2 and s2/s1 = ratio."""
    s = s_over_a * amp
    if all(np.ndim(v) == 0 for v in (s_over_a, ratio, r, alpha0)):
        return (amp * math.sin(alpha0), amp * math.cos(alpha0), s / math.sqrt(ratio),
                s * math.sqrt(ratio), r)
    return (amp * np.sin(alpha0), amp * np.cos(alpha0), s / np.sqrt(ratio),
            s * np.sqrt(ratio), r)


def _linear_var(u1, u2, s1, s2, r):
    a2 = u1 * u1 + u2 * u2
    return (s1 ** 2 * u2 ** 2 + s2 ** 2 * u1 ** 2 - 2 * r * s1 * s2 * u1 * u2) / a2 ** 2


def _bias2(u1, u2, s1, s2, r):
    a2 = u1 * u1 + u2 * u2
    return ((s2 ** 2 - s1 ** 2) * u1 * u2 + r * s1 * s2 * (u1 ** 2 - u2 ** 2)) / a2 ** 2


def _check_against_mp(case, rtol_std=1e-8, tol_mean=1e-8):
    i0, m_ref, v_ref = _mp_moments(*case)
    assert abs(i0 - 1.0) < 1e-20 + 1e-12  # reference density integrates to 1
    m, v = exact_moments(*case)
    sd_ref = math.sqrt(v_ref)
    assert abs(math.sqrt(float(v)) / sd_ref - 1.0) < rtol_std, (case, float(v), v_ref)
    assert abs(float(m) - m_ref) < tol_mean * sd_ref, (case, float(m), m_ref)


# noise shapes (s2/s1, r): isotropic, strongly correlated, strongly anisotropic + corr.
_SHAPES = [(1.0, 0.0), (1.0, 0.99), (10.0, 0.99), (0.1, -0.99), (10.0, 0.0)]


# ---------------------------------------------------------------------------------------
# accuracy against the mpmath reference


@pytest.mark.parametrize("s_over_a", [1e-7, 1e-3, 0.15, 0.5, 2.0, 10.0])
@pytest.mark.parametrize("shape", _SHAPES[:4])
def test_against_mpmath_grid(s_over_a, shape):
    # alpha0 = 2.0 rad: no symmetry, non-zero bias for every shape
    _check_against_mp(_case(s_over_a, shape[0], shape[1], 2.0))


@pytest.mark.parametrize("case", [
    # strongly correlated noise along the signal (radial) and across it
    _case(1.0, 1.0, 0.99, PI / 4), _case(1.0, 1.0, 0.99, -PI / 4),
    _case(10.0, 10.0, 0.99, PI / 4), _case(10.0, 0.1, -0.99, PI / 4),
    # regime boundaries of the quadrature, kappa = A/s for isotropic noise
    _case(PI / 12 * (1 + 1e-9), 1.0, 0.0, 0.3), _case(PI / 12 * (1 - 1e-9), 1.0, 0.0, 0.3),
    _case(1 / 9.5 * (1 + 1e-9), 2.0, 0.3, 0.3), _case(1 / 9.5 * (1 - 1e-9), 2.0, 0.3, 0.3),
    _case(1 / 12 * (1 + 1e-9), 3.0, -0.5, 1.0), _case(1 / 12 * (1 - 1e-9), 3.0, -0.5, 1.0),
    # large amplitude (only s/A matters), angle in the third quadrant
    _case(0.05, 10.0, 0.99, -2.7, amp=1e6),
])
def test_against_mpmath_special(case):
    _check_against_mp(case)


@pytest.mark.slow
def test_against_mpmath_random():
    rng = np.random.default_rng(20130101)
    for _ in range(30):
        case = _case(10 ** rng.uniform(-7, 1), 10 ** rng.uniform(-1, 1),
                     rng.uniform(-0.99, 0.99), rng.uniform(-PI, PI))
        _check_against_mp(case)


# ---------------------------------------------------------------------------------------
# the density formula itself and the whitening reduction


@pytest.mark.parametrize("case", [_case(0.7, 10.0, 0.9, 0.4), _case(2.0, 0.3, -0.6, -2.0),
                                  _case(0.05, 1.0, 0.0, 1.0)])
def test_density_closed_form_vs_radial_integral(case):
    f = _mp_density_closed(*case)
    sd = math.sqrt(_linear_var(*case))
    for e in (0.0, 0.5 * sd, -2.0 * sd, 1.0, -2.5, 3.0):
        with mp.workdps(30):
            closed = float(f(mp.mpf(e)))
        radial = _mp_density_radial(*case, e)
        # mpmath.quad of the radial integral is good to ~1e-11 here (far tails ~1e-91)
        assert closed == pytest.approx(radial, rel=1e-9, abs=1e-300)


@pytest.mark.parametrize("case", [_case(0.7, 10.0, 0.9, 0.4), _case(3.0, 0.1, -0.99, 2.5),
                                  _case(1e-3, 2.0, 0.5, -1.0)])
def test_reduction_pushforward_matches_general_density(case):
    # f(e) = f_kappa(phi(e)) dphi/de with phi(e) = atan2(sin e, beta cos e - gamma sin e)
    k, b, g = (float(v) for v in P._reduced_parameters(*(np.float64(v) for v in case)))
    f = _mp_density_closed(*case)
    sd = math.sqrt(_linear_var(*case))
    for e in (0.0, sd, -3.0 * sd, 0.8, -2.0, 3.1):
        x, y = b * math.cos(e) - g * math.sin(e), math.sin(e)
        phi = math.atan2(y, x)
        dphi = b / (x * x + y * y)
        red = float(P._weight(k, phi)) * dphi
        with mp.workdps(30):
            gen = float(f(mp.mpf(e)))
        assert red == pytest.approx(gen, rel=1e-10, abs=1e-300)


@pytest.mark.parametrize("case", [
    _case(0.7, 10.0, 0.9, 0.4),  # anisotropic, strongly correlated, low SNR
    _case(2.0, 1.0, 0.0, 1.0),  # isotropic, noise above signal
    _case(0.3, 0.2, -0.7, -2.2),
])
def test_against_monte_carlo(case):
    u1, u2, s1, s2, r = case
    n = 1_000_000
    rng = np.random.default_rng(1972)  # seeded
    z1 = rng.standard_normal(n)
    z2 = rng.standard_normal(n)
    n1 = s1 * z1
    n2 = s2 * (r * z1 + math.sqrt(1 - r * r) * z2)
    e = np.arctan2(u1 + n1, u2 + n2) - math.atan2(u1, u2)
    e = np.remainder(e + PI, 2 * PI) - PI
    m_mc, v_mc = e.mean(), e.var()
    se_m = math.sqrt(v_mc / n)
    se_v = math.sqrt(np.mean((e - m_mc) ** 4) - v_mc ** 2) / math.sqrt(n)
    m, v = exact_moments(*case)
    assert abs(float(m) - m_mc) < 4 * se_m
    assert abs(float(v) - v_mc) < 4 * se_v


def test_density_integrates_to_one():
    rng = np.random.default_rng(7)
    n = 3000
    case = _case(10 ** rng.uniform(-7, 1.5, n), 10 ** rng.uniform(-1, 1, n),
                 rng.uniform(-0.99, 0.99, n), rng.uniform(-PI, PI, n))
    i0, _, _ = P._raw_moments(*case)
    assert np.all(np.abs(i0 - 1.0) < 1e-12)


# ---------------------------------------------------------------------------------------
# known facts


@pytest.mark.parametrize("s_over_a", [1e-6, 0.01, 0.3, 1.0, 5.0])
def test_mean_zero_isotropic(s_over_a):
    alpha0 = np.linspace(-PI, PI, 13)
    m, v = exact_moments(np.sin(alpha0), np.cos(alpha0), s_over_a, s_over_a, 0.0)
    # symmetric density: mean 0 up to rounding
    assert np.all(np.abs(m) < 1e-12 * np.sqrt(v))


@pytest.mark.parametrize("shape", _SHAPES)
def test_small_noise_limit(shape):
    alpha0 = np.array([0.3, 1.2, 2.0, -2.7, -0.8])
    u1, u2, s1, s2, r = _case(1e-7, shape[0], shape[1], alpha0)
    m, v = exact_moments(u1, u2, s1, s2, r)
    # next term of var/var_lin is O((s/A)^2) = 1e-14
    np.testing.assert_allclose(v / _linear_var(u1, u2, s1, s2, r), 1.0, rtol=1e-10)
    u1, u2, s1, s2, r = _case(1e-3, shape[0], shape[1], alpha0)
    m, v = exact_moments(u1, u2, s1, s2, r)
    np.testing.assert_allclose(v / _linear_var(u1, u2, s1, s2, r), 1.0, rtol=1e-4)
    # mean -> second-order bias; next term relative O((s/A)^2) = 1e-6
    b2 = _bias2(u1, u2, s1, s2, r)
    big = np.abs(b2) > 1e-3 * _linear_var(u1, u2, s1, s2, r)
    np.testing.assert_allclose(m[big], b2[big], rtol=1e-4)
    assert np.all(np.abs(m - b2) < 1e-6 * np.sqrt(v))


def test_small_noise_bias_value():
    # s/A = 1e-3, s2/s1 = 3, r = 0.4, alpha0 = 1.0: bias from the errormodel formula
    case = _case(1e-3, 3.0, 0.4, 1.0)
    m, _ = exact_moments(*case)
    assert float(m) == pytest.approx(_bias2(*case), rel=1e-3)


def test_large_noise_uniform_limit():
    # s/A = 10, isotropic: kappa = 0.1, std close to pi/sqrt(3) (first-order correction
    # -kappa sqrt(2 pi) on the variance, here about -0.25 rad^2)
    m, v = exact_moments(0.6, 0.8, 10.0, 10.0, 0.0)
    assert abs(math.sqrt(float(v)) - PI / math.sqrt(3)) < 0.08
    assert float(v) == pytest.approx(PI ** 2 / 3 - 0.1 * math.sqrt(2 * PI), abs=0.01)
    m, v = exact_moments(0.6, 0.8, 1e4, 1e4, 0.0)
    assert math.sqrt(float(v)) == pytest.approx(PI / math.sqrt(3), rel=1e-4)
    assert abs(float(m)) < 1e-12


# ---------------------------------------------------------------------------------------
# shapes, invariances, extremes


def test_shapes_and_broadcasting():
    m, v = exact_moments(0.3, 0.9, 0.01, 0.02, 0.1)
    assert isinstance(m, np.ndarray) and m.shape == () and v.shape == ()
    u1 = np.array([[0.1], [0.5], [-0.7]])
    s1 = np.array([1e-6, 1e-3, 0.3, 3.0])
    m, v = exact_moments(u1, 0.4, s1, 0.05, -0.3)
    assert m.shape == (3, 4) and v.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            mi, vi = exact_moments(u1[i, 0], 0.4, s1[j], 0.05, -0.3)
            assert m[i, j] == pytest.approx(float(mi), rel=1e-12, abs=1e-300)
            assert v[i, j] == pytest.approx(float(vi), rel=1e-12)
    m, v = exact_moments([], [], [], [], [])
    assert m.shape == (0,)


def test_extremes_finite_no_warnings():
    # filterwarnings=error: any overflow/invalid RuntimeWarning fails the test
    sa = np.array([1e-12, 1e-7, 1e-3, 0.1, 1.0, 10.0, 1e3, 1e6])[:, None, None]
    ratio = np.array([0.01, 0.1, 1.0, 10.0, 100.0])[None, :, None]
    r = np.array([-0.999999, -0.99, 0.0, 0.99, 0.999999])[None, None, :]
    for alpha0 in (0.0, PI / 4, PI / 2, 2.0, PI, -1.0):
        for amp in (1e-150, 1.0, 1e150):
            u1, u2, s1, s2, rr = _case(sa, ratio, r, alpha0, amp=amp)
            m, v = exact_moments(u1, u2, s1, s2, rr)
            assert np.all(np.isfinite(m)) and np.all(np.isfinite(v))
            assert np.all(v > 0) and np.all(v <= PI ** 2) and np.all(np.abs(m) <= PI)
    m, v = exact_moments(0.0, -1.0, 0.1, 0.2, 0.5)  # on the axes
    assert np.isfinite(m) and np.isfinite(v)


_fin = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(alpha0=st.floats(-3.1, 3.1, **_fin), log_sa=st.floats(-7, 1, **_fin),
       log_q=st.floats(-1, 1, **_fin), r=st.floats(-0.99, 0.99, **_fin))
def test_symmetries(alpha0, log_sa, log_q, r):
    u1, u2, s1, s2, rr = _case(10 ** log_sa, 10 ** log_q, r, alpha0)
    m, v = exact_moments(u1, u2, s1, s2, rr)
    # U1 -> -U1: the error changes sign, the correlation too
    m1, v1 = exact_moments(-u1, u2, s1, s2, -rr)
    # U1 <-> U2: alpha -> pi/2 - alpha, the error changes sign
    m2, v2 = exact_moments(u2, u1, s2, s1, rr)
    sd = math.sqrt(float(v))
    for mm, vv in ((m1, v1), (m2, v2)):
        assert abs(float(mm) + float(m)) < 1e-9 * sd
        assert math.sqrt(float(vv)) == pytest.approx(sd, rel=1e-9)


# ---------------------------------------------------------------- coverage (the exact CDF)
def test_exact_coverage_high_snr_is_gaussian():
    from gyrocalc._projected import exact_coverage

    # s/A = 1e-4: e ~ N(0, s/A) to O(s/A); P(|e| <= k sigma) = erf(k / sqrt 2)
    # = 0.682689492, 0.954499736, 0.997300204 (normal tables)
    for k, p in [(1, 0.682689492), (2, 0.954499736), (3, 0.997300204)]:
        assert exact_coverage(k * 1e-4, math.sin(0.3), math.cos(0.3), 1e-4, 1e-4, 0.0) == pytest.approx(p, abs=1e-8)


def test_exact_coverage_against_direct_quadrature_and_monte_carlo():
    from scipy.integrate import quad
    from scipy.stats import norm

    from gyrocalc._projected import exact_coverage

    u1, u2, s1, s2, r = 0.3, 1.0, 0.5, 0.8, 0.4
    S = np.array([[s1 * s1, r * s1 * s2], [r * s1 * s2, s2 * s2]])
    Si, mu, a0 = np.linalg.inv(S), np.array([u1, u2]), math.atan2(u1, u2)
    c, det = mu @ Si @ mu, np.linalg.det(S)

    def f(e):  # general projected-normal density of the angle (Wang & Gelfand 2013), in e
        u = np.array([math.sin(a0 + e), math.cos(a0 + e)])
        a, b = u @ Si @ u, u @ Si @ mu
        m = b / math.sqrt(a)
        return math.exp(-c / 2) / (2 * math.pi * math.sqrt(det) * a) * (1 + m * norm.cdf(m) / norm.pdf(m))

    rng = np.random.default_rng(12345)
    n = 1_000_000
    z1, z2 = rng.standard_normal(n), rng.standard_normal(n)
    e = np.arctan2(u1 + s1 * z1, u2 + s2 * (r * z1 + math.sqrt(1 - r * r) * z2)) - a0
    e = (e + np.pi) % (2 * np.pi) - np.pi
    for t in (0.1, 0.5, 1.0, 3.0):
        p = exact_coverage(t, u1, u2, s1, s2, r)
        assert p == pytest.approx(quad(f, -t, t, epsabs=1e-13)[0], abs=1e-12)
        mc = np.mean(np.abs(e) <= t)
        assert abs(p - mc) < 4 * math.sqrt(mc * (1 - mc) / n)
    assert exact_coverage(math.pi, u1, u2, s1, s2, r) == 1.0
