"""Forward statistics of the electrical angle alpha = atan2(U1, U2).

The two pick-off envelope amplitudes are U1 = A sin(alpha), U2 = A cos(alpha), each
estimated with Gaussian noise: standard deviations s1 (on U1) and s2 (on U2),
correlation r (seed eq. (2)). This module gives, for arrays of (u1, u2, s1, s2, r)
broadcast like numpy:

* the first-order (delta-method) variance, seed eqs. (5)-(9), (13), for s1 != s2 and
  any r, and its worst case over the angle;
* the second-order bias, seed eqs. (10)-(12) *corrected* (see :func:`second_order_bias`);
* the Cramer-Rao bounds with the amplitude unknown and known;
* the exact mean and variance of the wrapped error, seed eqs. (3)-(4), and a seeded
  Monte Carlo estimate, through :func:`angle_error`.

All functions are pure and vectorised. Angles are in radians, voltages in volts (any
consistent unit works: only the ratios s/A enter).

Seed erratum
------------
The seed's eq. (10) writes the cross term of the second-order Taylor expansion as
dU1 dU2 (da/dU1)(da/dU2), the product of first derivatives, where Taylor's theorem has
the mixed second derivative d2a/dU1dU2; and eq. (12) takes that mixed derivative of
arctan(U1/U2) to be 1/(U1^2 + U2^2). It is (U1^2 - U2^2)/(U1^2 + U2^2)^2. The printed
result M_alpha = r s1 s2 / A^2 is therefore wrong in sign and angle dependence; the
correct bias is

    M_alpha = [(s2^2 - s1^2) U1 U2 + r s1 s2 (U1^2 - U2^2)] / A^4
            = [(s2^2 - s1^2)/2 sin 2alpha - r s1 s2 cos 2alpha] / A^2.

The seed's eq. (8) pairs D[U1] with U1^2; the derivative da/dU1 = U2/A^2 pairs it with
U2^2 (the two agree only for s1 = s2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SpecError

__all__ = [
    "AngleError",
    "METHODS",
    "wrap_angle",
    "noise_eigen_max",
    "linear_variance",
    "worst_case_variance",
    "worst_case_angle",
    "second_order_bias",
    "crb_variance",
    "crb_variance_known_amplitude",
    "angle_error",
]

METHODS = ("linear", "second-order", "exact", "mc", "crb", "crb-known-amplitude")


from ._angles import wrap_angle  # noqa: E402  (re-exported: one wrap for the package)


def _arrays(u1, u2, s1, s2, r):
    return np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (u1, u2, s1, s2, r)))


def noise_eigen_max(s1, s2, r):
    """Largest eigenvalue of the noise covariance S = [[s1^2, r s1 s2], [r s1 s2, s2^2]].

    lambda_max = (s1^2 + s2^2)/2 + sqrt(((s1^2 - s2^2)/2)^2 + r^2 s1^2 s2^2); for
    s1 = s2 = s it is s^2 (1 + |r|). [V^2]
    """
    s1 = np.asarray(s1, dtype=float)
    s2 = np.asarray(s2, dtype=float)
    r = np.asarray(r, dtype=float)
    a, b = s1 * s1, s2 * s2
    return 0.5 * (a + b) + np.hypot(0.5 * (a - b), r * s1 * s2)


def linear_variance(u1, u2, s1, s2, r):
    """First-order variance of alpha, seed eqs. (7)-(9), (13), general s1 != s2. [rad^2]

    D_alpha = (s1^2 U2^2 + s2^2 U1^2 - 2 r s1 s2 U1 U2) / A^4, with A^2 = U1^2 + U2^2.
    For s1 = s2 = s this is (13): sigma_alpha = (s/A) sqrt(1 - r sin 2alpha). The seed's
    (8) as printed pairs D[U1] with U1^2; the derivative pairs it with U2^2.

    Parameters
    ----------
    u1, u2 : array_like
        Noiseless envelope amplitudes of the two channels. [V]
    s1, s2 : array_like
        Noise standard deviations on U1 and U2. [V]
    r : array_like
        Correlation of the two channels' noise, |r| < 1. [-]
    """
    u1, u2, s1, s2, r = _arrays(u1, u2, s1, s2, r)
    a2 = u1 * u1 + u2 * u2
    return (s1 * s1 * u2 * u2 + s2 * s2 * u1 * u1 - 2.0 * r * s1 * s2 * u1 * u2) / (a2 * a2)


def worst_case_variance(amplitude, s1, s2, r):
    """Linear variance of alpha at the worst angle: max over alpha of (13). [rad^2]

    With U = A (sin a, cos a), D_alpha = v' S v / A^2 for the unit vector
    v = (cos a, -sin a), whose maximum over a is lambda_max(S) / A^2; for s1 = s2 = s,
    s^2 (1 + |r|) / A^2.

    Parameters
    ----------
    amplitude : array_like
        Envelope amplitude A. [V]
    s1, s2 : array_like
        Noise standard deviations. [V]
    r : array_like
        Noise correlation. [-]
    """
    amplitude = np.asarray(amplitude, dtype=float)
    return noise_eigen_max(s1, s2, r) / (amplitude * amplitude)


def worst_case_angle(s1, s2, r):
    """Electrical angle in [0, pi) at which the linear variance (13) is largest. [rad]

    The maximiser of v' S v with v = (cos a, -sin a) is the principal eigenvector of S;
    for s1 = s2 and r > 0 it is a = 3 pi/4 (sin 2a = -1), for r < 0, a = pi/4.
    """
    s1 = np.asarray(s1, dtype=float)
    s2 = np.asarray(s2, dtype=float)
    r = np.asarray(r, dtype=float)
    # v' S v = s1^2 cos^2 a + s2^2 sin^2 a - r s1 s2 sin 2a
    #        = (s1^2+s2^2)/2 + (s1^2-s2^2)/2 cos 2a - r s1 s2 sin 2a, maximal at
    # 2a = atan2(-r s1 s2, (s1^2-s2^2)/2).
    scale = np.maximum(s1, s2)            # only the ratio matters; keeps s^2 finite
    s1, s2 = s1 / scale, s2 / scale
    two_a = np.arctan2(-r * s1 * s2, 0.5 * (s1 * s1 - s2 * s2))
    return np.remainder(0.5 * two_a, np.pi)


def second_order_bias(u1, u2, s1, s2, r):
    """Second-order bias of alpha, seed eqs. (10)-(12) corrected. [rad]

    Taylor's theorem to second order gives
    M_alpha = s1^2/2 a_11 + s2^2/2 a_22 + r s1 s2 a_12 with a_11 = -2 U1 U2 / A^4,
    a_22 = 2 U1 U2 / A^4 and the mixed derivative a_12 = (U1^2 - U2^2) / A^4, so

        M_alpha = [(s2^2 - s1^2) U1 U2 + r s1 s2 (U1^2 - U2^2)] / A^4.

    **Seed erratum**: the printed (10) uses the product of first derivatives for the
    cross term and (12) takes a_12 = 1/A^2, giving M_alpha = r s1 s2 / A^2, which is
    wrong in sign and angle dependence (for s1 = s2 = s the correct bias is
    -r s^2 cos(2 alpha) / A^2). The neglected terms are O((s/A)^4).
    """
    u1, u2, s1, s2, r = _arrays(u1, u2, s1, s2, r)
    a2 = u1 * u1 + u2 * u2
    return ((s2 * s2 - s1 * s1) * u1 * u2 + r * s1 * s2 * (u1 * u1 - u2 * u2)) / (a2 * a2)


def crb_variance(u1, u2, s1, s2, r):
    """Cramer-Rao bound on var(alpha) with both A and alpha unknown. [rad^2]

    The mean mu(A, alpha) = A (sin alpha, cos alpha) is a one-to-one map of the two
    parameters, so the bound is g' S g with g = d alpha / dU = (U2, -U1) / A^2: exactly
    the linear variance (13). The maximum-likelihood estimate atan2(U1, U2) attains it
    as the SNR grows.
    """
    return linear_variance(u1, u2, s1, s2, r)


def crb_variance_known_amplitude(u1, u2, s1, s2, r):
    """Cramer-Rao bound on var(alpha) when the amplitude A is known. [rad^2]

    Fisher information I = d' S^-1 d with d = d mu / d alpha = A (cos alpha, -sin alpha):

        CRB = s1^2 s2^2 (1 - r^2) / (A^2 (s2^2 cos^2 a + s1^2 sin^2 a + r s1 s2 sin 2a)),

    for s1 = s2 = s: s^2 (1 - r^2) / (A^2 (1 + r sin 2a)).
    """
    u1, u2, s1, s2, r = _arrays(u1, u2, s1, s2, r)
    # A^2 cos^2 a = U2^2, A^2 sin^2 a = U1^2, A^2 sin 2a = 2 U1 U2
    denom = s2 * s2 * u2 * u2 + s1 * s1 * u1 * u1 + 2.0 * r * s1 * s2 * u1 * u2
    return (s1 * s1) * (s2 * s2) * (1.0 - r * r) / denom


@dataclass(frozen=True)
class AngleError:
    """Statistics of the wrapped angle error relative to the noiseless angle.

    Attributes
    ----------
    method : str
        One of :data:`METHODS`.
    mean_rad : ndarray
        Mean error (bias). [rad]
    std_rad : ndarray
        Standard deviation of the error. [rad]
    rms_rad : ndarray
        Root mean square of the error, sqrt(mean^2 + std^2). [rad]
    mean_se_rad, std_se_rad, rms_se_rad : ndarray or None
        Standard errors of the three, Monte Carlo only. [rad]
    trials : ndarray or None
        Monte Carlo trials used per point.
    """

    method: str
    mean_rad: np.ndarray
    std_rad: np.ndarray
    rms_rad: np.ndarray
    mean_se_rad: np.ndarray | None = None
    std_se_rad: np.ndarray | None = None
    rms_se_rad: np.ndarray | None = None
    trials: np.ndarray | None = None


def _from_moments(method, mean, var, **extra):
    mean = np.asarray(mean, dtype=float)
    var = np.maximum(np.asarray(var, dtype=float), 0.0)
    std = np.sqrt(var)
    return AngleError(method, mean, std, np.sqrt(mean * mean + var), **extra)


def angle_error(u1, u2, s1, s2=None, r=0.0, method="linear", *, seed=0, digits=2,
                trials=None, max_trials=10_000_000):
    """Mean, standard deviation and RMS of the angle error by one method.

    Parameters
    ----------
    u1, u2 : array_like
        Noiseless envelope amplitudes. [V]
    s1 : array_like
        Noise standard deviation on U1. [V]
    s2 : array_like, optional
        Noise standard deviation on U2; default ``s1``. [V]
    r : array_like
        Noise correlation, |r| < 1. [-]
    method : str, keyword-only
        ``linear`` (seed (8), (9), (13)), ``second-order`` (corrected (10)-(12) bias
        with the linear spread), ``exact`` (seed (3), (4) through the projected-normal
        density), ``mc`` (seeded Monte Carlo), ``crb`` (Cramer-Rao bound, A unknown) or
        ``crb-known-amplitude``.
    seed, digits, trials, max_trials
        Monte Carlo controls: RNG seed, significant digits for adaptive stopping
        (JCGM 101 section 7.9), a fixed trial count instead, and the cap.

    Returns
    -------
    AngleError
        Arrays of the broadcast shape of the inputs.

    Raises
    ------
    SpecError
        (a ValueError) for an unknown method, non-finite envelopes or deviations,
        a negative deviation or |r| >= 1, for every method alike.
    InputTypeError
        (a TypeError too) for arguments that are not numbers or do not broadcast.
    """
    from ._arrays import check_noise_args

    if method not in METHODS:
        raise SpecError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if s2 is None:
        s2 = s1
    args = check_noise_args(u1, u2, s1, s2, r)
    if method == "mc":
        return _monte_carlo_error(args, seed=seed, digits=digits, trials=trials,
                                  max_trials=max_trials)
    return _from_moments(method, *_MOMENTS[method](*args))


def _linear_moments(u1, u2, s1, s2, r):
    """Zero bias and the first-order variance, seed eqs. (8), (9), (13). [rad], [rad^2]"""
    return np.zeros_like(u1), linear_variance(u1, u2, s1, s2, r)


def _second_order_moments(u1, u2, s1, s2, r):
    """The corrected second-order bias, seed eqs. (10)-(12), and the linear variance. [rad], [rad^2]"""
    return second_order_bias(u1, u2, s1, s2, r), linear_variance(u1, u2, s1, s2, r)


def _crb_moments(u1, u2, s1, s2, r):
    """Zero bias and the Cramer-Rao bound with the amplitude unknown. [rad], [rad^2]"""
    return np.zeros_like(u1), crb_variance(u1, u2, s1, s2, r)


def _crb_known_amplitude_moments(u1, u2, s1, s2, r):
    """Zero bias and the Cramer-Rao bound with the amplitude known. [rad], [rad^2]"""
    return np.zeros_like(u1), crb_variance_known_amplitude(u1, u2, s1, s2, r)


def _exact_moments(u1, u2, s1, s2, r):
    """Exact mean and variance of the wrapped error, seed eqs. (3), (4). [rad], [rad^2]"""
    from ._projected import exact_moments

    return exact_moments(u1, u2, s1, s2, r)


#: The analytic methods of :func:`angle_error`: (u1, u2, s1, s2, r) -> (mean, variance)
_MOMENTS = {
    "linear": _linear_moments,
    "second-order": _second_order_moments,
    "crb": _crb_moments,
    "crb-known-amplitude": _crb_known_amplitude_moments,
    "exact": _exact_moments,
}


def _monte_carlo_error(args, *, seed, digits, trials, max_trials):
    """The ``mc`` method of :func:`angle_error`: the seeded Monte Carlo of :func:`gyrocalc.montecarlo.monte_carlo`.

    Parameters
    ----------
    args : tuple of numpy.ndarray
        The checked ``(u1, u2, s1, s2, r)`` [V, V, V, V, 1].
    seed, digits, trials, max_trials
        As in :func:`angle_error` (``digits`` is ignored for a fixed ``trials``).

    Returns
    -------
    AngleError
        Mean, std and rms [rad], their standard errors [rad] and the trials used.
    """
    from .montecarlo import monte_carlo

    res = monte_carlo(*args, seed=seed, digits=None if trials else digits,
                      trials=trials, max_trials=max_trials)
    return AngleError("mc", res.mean_rad, res.std_rad, res.rms_rad, res.mean_se_rad,
                      res.std_se_rad, res.rms_se_rad, np.asarray(res.trials))
