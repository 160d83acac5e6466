"""The forward model, each formula against a number obtained another way."""

import math

import numpy as np
import pytest

from gyrocalc.errormodel import (
    angle_error,
    crb_variance,
    crb_variance_known_amplitude,
    linear_variance,
    noise_eigen_max,
    second_order_bias,
    worst_case_angle,
    worst_case_variance,
    wrap_angle,
)


def test_wrap_angle_half_open_interval():
    x = np.array([0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 2 * math.pi + 0.1, -0.1])
    w = wrap_angle(x)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    np.testing.assert_allclose(w, [0, math.pi, math.pi, math.pi, math.pi, 0.1, -0.1], atol=1e-12)


def test_linear_variance_by_hand():
    # U1 = 0.3, U2 = 1.0, s1 = 0.05, s2 = 0.08, r = -0.3:
    # A^2 = 1.09, numerator = 0.0025*1 + 0.0064*0.09 - 2*(-0.3)*0.05*0.08*0.3
    #     = 0.0025 + 0.000576 + 0.00072 = 0.003796; D = 0.003796 / 1.09^2 = 0.0031950...
    assert linear_variance(0.3, 1.0, 0.05, 0.08, -0.3) == pytest.approx(0.003796 / 1.1881, rel=1e-14)


def test_seed_eq13_isotropic_form():
    # (13): sigma = (s/A) sqrt(1 - r sin 2a); at a = 30 deg, r = 0.2: sin 60 = 0.8660254,
    # sigma = 1e-3 * sqrt(1 - 0.17320508) = 0.000909282...
    a = math.radians(30)
    s = linear_variance(math.sin(a), math.cos(a), 1e-3, 1e-3, 0.2)
    assert math.sqrt(s) == pytest.approx(1e-3 * math.sqrt(1 - 0.2 * math.sin(2 * a)), rel=1e-14)
    assert math.sqrt(s) == pytest.approx(0.000909282, rel=1e-6)


def test_seed_eq9_no_correlation_is_s_over_a():
    # (9): r = 0, s1 = s2 -> sigma = s / A whatever the angle
    a = np.linspace(-3, 3, 13)
    np.testing.assert_allclose(np.sqrt(linear_variance(2 * np.sin(a), 2 * np.cos(a), 0.01, 0.01, 0.0)), 0.005,
                               rtol=1e-14)


def test_linear_variance_against_numerical_gradient():
    # the delta method is g' S g with g the gradient of atan2; take g by central differences
    rng = np.random.default_rng(3)
    for _ in range(20):
        u1, u2 = rng.normal(size=2)
        s1, s2 = rng.uniform(0.1, 2, size=2)
        r = rng.uniform(-0.95, 0.95)
        h = 1e-6
        g = np.array([(math.atan2(u1 + h, u2) - math.atan2(u1 - h, u2)) / (2 * h),
                      (math.atan2(u1, u2 + h) - math.atan2(u1, u2 - h)) / (2 * h)])
        S = np.array([[s1 * s1, r * s1 * s2], [r * s1 * s2, s2 * s2]])
        assert linear_variance(u1, u2, s1, s2, r) == pytest.approx(g @ S @ g, rel=1e-7)


def test_worst_case_is_the_max_over_a_dense_angle_grid():
    a = np.linspace(0, 2 * np.pi, 200_001)
    for s1, s2, r in [(1.0, 1.0, 0.2), (1.0, 2.0, -0.6), (0.3, 0.1, 0.9), (1.0, 1.0, 0.0)]:
        dense = linear_variance(np.sin(a), np.cos(a), s1, s2, r)
        assert worst_case_variance(1.0, s1, s2, r) == pytest.approx(dense.max(), rel=1e-9)
        wa = worst_case_angle(s1, s2, r)
        # the worst angle attains the closed-form maximum (the grid max is just below it)
        at = linear_variance(np.sin(wa), np.cos(wa), s1, s2, r)
        assert at == pytest.approx(worst_case_variance(1.0, s1, s2, r), rel=1e-12)
        assert at >= dense.max() * (1 - 1e-15)


def test_eigenvalue_closed_form():
    # s1 = s2 = s: s^2 (1 + |r|) (DESIGN.md section 2)
    assert noise_eigen_max(2.0, 2.0, -0.3) == pytest.approx(4 * 1.3)
    S = np.array([[1.0, 0.5 * 1 * 3], [0.5 * 3, 9.0]])
    assert noise_eigen_max(1.0, 3.0, 0.5) == pytest.approx(np.linalg.eigvalsh(S).max(), rel=1e-14)


def _fisher(u1, u2, s1, s2, r, known_amplitude):
    # numerical Fisher information of (A, alpha) for N(mu(A, alpha), S), mu = A (sin, cos)
    A, a = math.hypot(u1, u2), math.atan2(u1, u2)
    S = np.array([[s1 * s1, r * s1 * s2], [r * s1 * s2, s2 * s2]])
    mu = lambda A, a: np.array([A * math.sin(a), A * math.cos(a)])  # noqa: E731
    h = 1e-6
    J = np.column_stack([(mu(A + h, a) - mu(A - h, a)) / (2 * h), (mu(A, a + h) - mu(A, a - h)) / (2 * h)])
    info = J.T @ np.linalg.inv(S) @ J
    if known_amplitude:
        return 1.0 / info[1, 1]
    return np.linalg.inv(info)[1, 1]


@pytest.mark.parametrize("u1,u2,s1,s2,r", [(0.3, 1.0, 0.05, 0.05, 0.5), (0.03, 1.0, 0.005, 0.008, -0.3),
                                           (-0.7, -0.2, 0.1, 0.02, 0.9), (1.0, 0.0, 0.01, 0.01, 0.0)])
def test_crb_amplitude_unknown_equals_linear_variance(u1, u2, s1, s2, r):
    num = _fisher(u1, u2, s1, s2, r, known_amplitude=False)
    assert crb_variance(u1, u2, s1, s2, r) == pytest.approx(num, rel=1e-7)
    assert linear_variance(u1, u2, s1, s2, r) == pytest.approx(num, rel=1e-7)


@pytest.mark.parametrize("u1,u2,s1,s2,r", [(0.3, 1.0, 0.05, 0.05, 0.5), (0.03, 1.0, 0.005, 0.008, -0.3),
                                           (-0.7, -0.2, 0.1, 0.02, 0.9)])
def test_crb_amplitude_known(u1, u2, s1, s2, r):
    num = _fisher(u1, u2, s1, s2, r, known_amplitude=True)
    assert crb_variance_known_amplitude(u1, u2, s1, s2, r) == pytest.approx(num, rel=1e-7)
    # DESIGN.md: s^2 (1 - r^2) / (A^2 (1 + r sin 2a)) for s1 = s2
    if s1 == s2:
        A2, a = u1 * u1 + u2 * u2, math.atan2(u1, u2)
        assert num == pytest.approx(s1 * s1 * (1 - r * r) / (A2 * (1 + r * math.sin(2 * a))), rel=1e-7)
    # knowing A can only help
    assert crb_variance_known_amplitude(u1, u2, s1, s2, r) <= crb_variance(u1, u2, s1, s2, r)


def test_second_order_bias_against_numerical_hessian():
    # bias = 1/2 tr(H S) with H the Hessian of atan2; H by central differences
    rng = np.random.default_rng(5)
    for _ in range(20):
        u1, u2 = rng.normal(size=2)
        s1, s2 = rng.uniform(0.1, 2, size=2)
        r = rng.uniform(-0.95, 0.95)
        h = 1e-4
        f = lambda x, y: math.atan2(x, y)  # noqa: E731
        h11 = (f(u1 + h, u2) - 2 * f(u1, u2) + f(u1 - h, u2)) / h**2
        h22 = (f(u1, u2 + h) - 2 * f(u1, u2) + f(u1, u2 - h)) / h**2
        h12 = (f(u1 + h, u2 + h) - f(u1 + h, u2 - h) - f(u1 - h, u2 + h) + f(u1 - h, u2 - h)) / (4 * h * h)
        expect = 0.5 * s1 * s1 * h11 + 0.5 * s2 * s2 * h22 + r * s1 * s2 * h12
        assert second_order_bias(u1, u2, s1, s2, r) == pytest.approx(expect, rel=1e-5, abs=1e-9)


def test_second_order_bias_is_not_the_seeds_eq12():
    # seed (12): M = r s1 s2 / A^2 for every angle. Corrected, for s1 = s2 = s:
    # -r s^2 cos(2a) / A^2: at a = 0 it is -r s^2/A^2, the seed's value with the sign flipped.
    assert second_order_bias(0.0, 1.0, 0.1, 0.1, 0.5) == pytest.approx(-0.5 * 0.01)
    assert second_order_bias(math.sin(math.pi / 4), math.cos(math.pi / 4), 0.1, 0.1, 0.5) == pytest.approx(0, abs=1e-15)


def test_linear_variance_against_seeded_monte_carlo():
    # N = 400000 draws; the sample variance has relative standard error sqrt(2/N) ~ 2.2e-3
    # (Gaussian-like error at this SNR), so 4 SE = 9e-3; the model error of the delta
    # method at s/A = 1e-3 is O((s/A)^2) = 1e-6, negligible.
    rng = np.random.default_rng(20131005)
    n = 400_000
    for a_deg, s1, s2, r in [(30, 1e-3, 1e-3, 0.5), (100, 1e-3, 2e-3, -0.7), (-45, 2e-3, 1e-3, 0.0)]:
        a = math.radians(a_deg)
        u1, u2 = math.sin(a), math.cos(a)
        z1, z2 = rng.standard_normal((2, n))
        e = np.arctan2(u1 + s1 * z1, u2 + s2 * (r * z1 + math.sqrt(1 - r * r) * z2)) - a
        e = wrap_angle(e)
        var = linear_variance(u1, u2, s1, s2, r)
        assert e.var() == pytest.approx(var, rel=4 * math.sqrt(2 / n))


def test_angle_error_broadcasts_and_methods():
    res = angle_error(np.array([0.1, 0.2, 0.3])[:, None], 1.0, np.array([1e-3, 2e-3]), None, 0.2, method="linear")
    assert res.std_rad.shape == (3, 2)
    np.testing.assert_allclose(res.rms_rad, res.std_rad)
    so = angle_error(0.3, 1.0, 0.05, 0.05, 0.5, method="second-order")
    assert so.mean_rad == pytest.approx(second_order_bias(0.3, 1.0, 0.05, 0.05, 0.5))
    assert so.rms_rad == pytest.approx(math.hypot(so.mean_rad, so.std_rad))
    with pytest.raises(ValueError, match="unknown method 'bogus'"):
        angle_error(0.3, 1.0, 0.05, method="bogus")


def test_angle_error_takes_the_method_by_position_or_name_and_every_method_has_a_model():
    # the public signature: (u1, u2, s1, s2, r, method), the Monte Carlo's options by name
    by_position = angle_error(0.3, 1.0, 0.05, 0.05, 0.5, "exact")
    assert by_position == angle_error(0.3, 1.0, 0.05, 0.05, 0.5, method="exact")
    with pytest.raises(TypeError):
        angle_error(0.3, 1.0, 0.05, 0.05, 0.5, "mc", 1)
    from gyrocalc.errormodel import _MOMENTS, METHODS

    assert set(_MOMENTS) | {"mc"} == set(METHODS)
    for method in METHODS:
        res = angle_error(0.3, 1.0, 0.05, 0.05, 0.5, method=method, trials=200)
        assert res.method == method and np.isfinite(res.rms_rad)
