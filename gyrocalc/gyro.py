"""Gyro-level figures of white angle noise: density, angle white noise Q, Allan deviation, ARW.

The read-out of a whole-angle wave gyroscope produces angle estimates (the electrical
angle alpha = atan2(U1, U2), or the rotation angle psi = alpha / (n K)) at the estimate
rate f_e, one every tau0 = 1 / f_e. This module relates the per-estimate standard
deviation sigma that the rest of gyrocalc budgets to the figures a gyro specification
states: an angle noise density, the IEEE angle white noise ("quantization noise")
coefficient Q and the Allan deviation of rate at an averaging time tau.

This module is pure (no printing, no I/O) and uses numpy only; every function is
vectorised and broadcasts its array arguments.

The model and its assumptions
-----------------------------
The estimates are ``theta_k = theta(k tau0) + e_k`` with errors ``e_k`` that are white:
independent between estimates (non-overlapping boxcar estimates: each uses its own
block of samples), zero mean and of variance sigma^2. Nothing else is assumed about
their distribution. The relations below hold for this term alone; other gyro noise
terms (angle random walk, bias instability, rate random walk, drift) add to the Allan
variance and are not modelled here.

Angle noise density
-------------------
A white sequence sampled at f_e has its variance spread evenly over the band
|f| < f_e / 2: the two-sided power spectral density is ``S2(f) = sigma^2 / f_e`` and the
one-sided density (0 <= f < f_e / 2) is twice that, ``S1 = 2 sigma^2 / f_e``, so that
``integral_0^(f_e/2) S1 df = sigma^2``. The (one-sided) angle noise density is its root,

    N_theta = sqrt(S1) = sigma sqrt(2 / f_e)          [rad/sqrt(Hz)],

equivalently ``sigma = N_theta sqrt(B)`` with ``B = f_e / 2``, the one-sided noise
bandwidth of a boxcar average of length T = 1/f_e (B = 1 / (2T)): averaging a
continuous white angle noise of one-sided density N_theta over T leaves the variance
N_theta^2 / (2T).

Angle white noise Q (IEEE Std 952-1997, Annex C)
------------------------------------------------
The rate averaged over tau = m tau0 (m = 1, 2, ...) is
``Omega_k(tau) = (theta_(k+m) - theta_k) / tau``, and the Allan variance of rate is

    sigma_Omega^2(tau) = 1/2 < (Omega_(k+m)(tau) - Omega_k(tau))^2 >
                       = < (theta_(k+2m) - 2 theta_(k+m) + theta_k)^2 > / (2 tau^2).

The true angle's constant rate cancels in the second difference, and the three errors
are independent (their indices differ by m >= 1) with weights 1, -2, 1, so the mean
square is (1 + 4 + 1) sigma^2 and

    sigma_Omega^2(tau) = 3 sigma^2 / tau^2,     sigma_Omega(tau) = sqrt(3) sigma / tau   [rad/s].

IEEE Std 952-1997 Annex C (and IEEE Std 1431-2004, which uses the same Allan-variance
model for Coriolis vibratory gyros) writes the "quantization noise" term, the angle
white noise, as ``sigma_Omega^2(tau) = 3 Q^2 / tau^2``: for white angle estimates
therefore

    Q = sigma                                          [rad],

read off the Allan plot as the -1 slope line at tau = sqrt(3) (units of tau). Annex C
gives the same term's rate PSD as about (2 pi f)^2 tau0 Q^2 below 1/(2 tau0), an angle
PSD tau0 Q^2 = Q^2 / f_e: the two-sided S2 above (its Allan integral
sigma^2(tau) = 4 int_0^inf S(f) sin^4(pi f tau) / (pi f tau)^2 df is written for a
two-sided S), consistent with Q = sigma.

Assumptions of the Allan relations: white, independent estimates; tau a multiple of
tau0 = 1/f_e and at least tau0 (for a shorter tau there is no rate estimate; the
functions refuse tau < 1/f_e when f_e is given).

Angle random walk and rate noise density targets
------------------------------------------------
An angle random walk (ARW) N is white *rate* noise: its angle wanders as a random walk
and its Allan deviation falls as ``sigma_Omega(tau) = N / sqrt(tau)`` (slope -1/2 on a
log-log Allan plot; IEEE Std 952 writes the rate PSD as ``S_Omega = N^2``, two-sided).
The read-out's noise is white *angle* noise, ``sqrt(3) sigma / tau`` (slope -1): it is
not an ARW, and the two lines cross once. White angle noise stays below the ARW line for
every tau >= tau_min when it does at tau_min (its line is steeper),

    sqrt(3) sigma / tau_min <= N / sqrt(tau_min)   <=>   sigma <= N sqrt(tau_min) / sqrt(3),

so an ARW target is met by the per-estimate sigma of :func:`sigma_from_arw`; tau_min
(at least 1/f_e) is the shortest averaging time the ARW line is to hold from.

A rate noise density D [rad/s/sqrt(Hz)] is taken as the same figure, ``N = D``
(datasheets' 1 deg/h/sqrt(Hz) = 1/60 deg/sqrt(h), IEEE Std 952's ``S_Omega = N^2``):
the mean of white rate noise of two-sided PSD S over tau has variance S / tau, which is
its Allan variance, so ``N^2 = S``. A one-sided density (S1 = 2 S, as a spectrum analyser
shows it) is sqrt(2) larger: N = D1 / sqrt(2).

Frames
------
psi = alpha / (n K) (the Sensor section of the spec: mode number n, Bryan's angular
gain K), so each figure in the rotation frame is the electrical one divided by n K.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .units import parse_quantity

__all__ = [
    "GyroFigures",
    "sigma_from_density",
    "density_from_sigma",
    "allan_deviation",
    "sigma_from_allan",
    "sigma_from_arw",
    "arw_from_sigma",
    "frame_factor",
    "gyro_figures",
    "target_sigma",
    "TARGET_KINDS",
    "TARGET_FIGURES",
    "DEFAULT_TAU_MIN",
]

_SQRT3 = math.sqrt(3.0)

#: target kind -> the unit kind its value is parsed with when given as a string
TARGET_KINDS: dict[str, str] = {
    "angle_noise_density": "angle_density",
    "angle_white_noise": "angle",
    "allan_deviation": "rate",
    "angle_random_walk": "arw",
    "rate_noise_density": "rate_density",
}

_DEG = math.pi / 180.0
#: noise target kind -> (its GyroFigures field, display unit, SI per display unit)
TARGET_FIGURES: dict[str, tuple[str, str, float]] = {
    "angle_noise_density": ("angle_noise_density_rad_per_sqrt_hz", "arcsec/√Hz", _DEG / 3600.0),
    "angle_white_noise": ("angle_white_noise_rad", "arcsec", _DEG / 3600.0),
    "allan_deviation": ("allan_deviation_rad_per_s", "deg/h", _DEG / 3600.0),
    "angle_random_walk": ("angle_random_walk_rad_per_sqrt_s", "deg/√h", _DEG / 60.0),
    "rate_noise_density": ("rate_noise_density_rad_per_s_per_sqrt_hz", "deg/h/√Hz", _DEG / 3600.0),
}

#: the shortest averaging time an ARW line is to hold from, by default [s]
DEFAULT_TAU_MIN = 1.0


def _first_bad(x: np.ndarray, bad: np.ndarray) -> str:
    return f"{x[bad].flat[0]:g}" if x.ndim else f"{float(x):g}"


def _positive(x, name: str) -> np.ndarray:
    """``x`` as a float array, refused unless every element is positive and finite."""
    a = np.asarray(x, dtype=float)
    bad = ~(np.isfinite(a) & (a > 0))
    if bad.any():
        raise ValueError(f"{name} must be positive and finite, got {_first_bad(a, bad)}")
    return a


def _estimate_rate(x, name: str = "estimate_rate_hz", *, required: bool) -> np.ndarray:
    """The estimate rate [Hz]: positive and finite, or NaN (unknown) unless ``required``."""
    a = np.asarray(x, dtype=float)
    if np.isnan(a).any() and required:
        raise ValueError(f"{name} is needed here (the estimate rate f_e, e.g. 100 Hz), got nan")
    known = ~np.isnan(a)
    bad = known & ~(np.isfinite(a) & (a > 0))
    if bad.any():
        raise ValueError(f"{name} must be positive and finite (or nan when unknown), got {_first_bad(a, bad)}")
    return a


def _check_tau(tau: np.ndarray, f_e: np.ndarray, name: str = "tau_s") -> None:
    """Refuse tau < 1/f_e where f_e is known (a 1e-12 relative slack for rounding)."""
    with np.errstate(invalid="ignore"):
        short = ~np.isnan(f_e) & (tau * f_e < 1.0 - 1e-12)
    if short.any():
        t, f, b = np.broadcast_arrays(tau, f_e, short)
        i = np.flatnonzero(b)[0]
        tt, ff = t.flat[i], f.flat[i]
        raise ValueError(f"{name} must be at least one estimate interval 1/f_e = {1.0 / ff:g} s "
                         f"(f_e = {ff:g} Hz): no rate is estimated over a shorter time, got {name} = {tt:g} s")


def sigma_from_density(n_theta, estimate_rate_hz):
    """Per-estimate standard deviation from a one-sided angle noise density.

    sigma = N_theta sqrt(f_e / 2): white noise of one-sided density N_theta over the
    noise bandwidth B = f_e / 2 of a boxcar estimate of length 1/f_e.

    Parameters
    ----------
    n_theta : float or array_like
        One-sided angle noise density N_theta, positive. [rad/sqrt(Hz)]
    estimate_rate_hz : float or array_like
        Estimate rate f_e, positive (NaN is refused). [Hz]

    Returns
    -------
    float or ndarray
        sigma, broadcast over the inputs. [rad]

    Raises
    ------
    ValueError
        On a non-positive or non-finite input.
    """
    n = _positive(n_theta, "n_theta")
    f_e = _estimate_rate(estimate_rate_hz, required=True)
    return n * np.sqrt(f_e / 2.0)


def density_from_sigma(sigma, estimate_rate_hz):
    """One-sided angle noise density of white estimates: N_theta = sigma sqrt(2 / f_e).

    Parameters
    ----------
    sigma : float or array_like
        Standard deviation of one angle estimate, positive. [rad]
    estimate_rate_hz : float or array_like
        Estimate rate f_e, positive (NaN is refused). [Hz]

    Returns
    -------
    float or ndarray
        N_theta, broadcast over the inputs. [rad/sqrt(Hz)]

    Raises
    ------
    ValueError
        On a non-positive or non-finite input.
    """
    s = _positive(sigma, "sigma")
    f_e = _estimate_rate(estimate_rate_hz, required=True)
    return s * np.sqrt(2.0 / f_e)


def allan_deviation(sigma, tau_s, *, estimate_rate_hz=math.nan):
    """Allan deviation of rate of white angle estimates: sigma_Omega(tau) = sqrt(3) sigma / tau.

    IEEE Std 952-1997 Annex C's angle white noise ("quantization noise") term with Q = sigma.
    Assumes white, independent estimates and tau a multiple of 1/f_e, at least 1/f_e.

    Parameters
    ----------
    sigma : float or array_like
        Standard deviation of one angle estimate, positive. [rad]
    tau_s : float or array_like
        Averaging time tau, positive. [s]
    estimate_rate_hz : float or array_like, optional
        Estimate rate f_e; when given, tau < 1/f_e is refused. NaN: unknown. [Hz]

    Returns
    -------
    float or ndarray
        sigma_Omega(tau), broadcast over the inputs. [rad/s]

    Raises
    ------
    ValueError
        On a non-positive or non-finite input, or tau shorter than 1/f_e.
    """
    s = _positive(sigma, "sigma")
    tau = _positive(tau_s, "tau_s")
    _check_tau(tau, _estimate_rate(estimate_rate_hz, required=False))
    return _SQRT3 * s / tau


def sigma_from_allan(adev_rad_s, tau_s, *, estimate_rate_hz=math.nan):
    """Per-estimate standard deviation from an Allan deviation of rate: sigma = sigma_Omega(tau) tau / sqrt(3).

    The inverse of :func:`allan_deviation`, under the same assumptions.

    Parameters
    ----------
    adev_rad_s : float or array_like
        Allan deviation of rate at tau, positive. [rad/s]
    tau_s : float or array_like
        Averaging time tau, positive. [s]
    estimate_rate_hz : float or array_like, optional
        Estimate rate f_e; when given, tau < 1/f_e is refused. NaN: unknown. [Hz]

    Returns
    -------
    float or ndarray
        sigma, broadcast over the inputs. [rad]

    Raises
    ------
    ValueError
        On a non-positive or non-finite input, or tau shorter than 1/f_e.
    """
    a = _positive(adev_rad_s, "adev_rad_s")
    tau = _positive(tau_s, "tau_s")
    _check_tau(tau, _estimate_rate(estimate_rate_hz, required=False))
    return a * tau / _SQRT3


def sigma_from_arw(arw_rad_per_sqrt_s, tau_min_s=DEFAULT_TAU_MIN, *, estimate_rate_hz=math.nan):
    """Per-estimate standard deviation whose white angle noise meets an ARW line from tau_min on.

    sigma = N sqrt(tau_min) / sqrt(3): the Allan deviation sqrt(3) sigma / tau of white
    angle noise (slope -1) touches N / sqrt(tau) (slope -1/2) at tau_min and stays below
    it for every longer tau. A rate noise density is the same N (see the module's notes).

    Parameters
    ----------
    arw_rad_per_sqrt_s : float or array_like
        Angle random walk N, positive. [rad/sqrt(s)]
    tau_min_s : float or array_like, optional
        Shortest averaging time the line must hold from, default 1 s. [s]
    estimate_rate_hz : float or array_like, optional
        Estimate rate f_e; when given, tau_min < 1/f_e is refused. NaN: unknown. [Hz]

    Returns
    -------
    float or ndarray
        sigma, broadcast over the inputs. [rad]

    Raises
    ------
    ValueError
        On a non-positive or non-finite input, or tau_min shorter than 1/f_e.
    """
    n = _positive(arw_rad_per_sqrt_s, "arw_rad_per_sqrt_s")
    tau = _positive(tau_min_s, "tau_min_s")
    _check_tau(tau, _estimate_rate(estimate_rate_hz, required=False), "tau_min")
    return n * np.sqrt(tau) / _SQRT3


def arw_from_sigma(sigma, tau_min_s=DEFAULT_TAU_MIN):
    """The ARW line that white angle estimates touch at tau_min: N = sqrt(3) sigma / sqrt(tau_min).

    The inverse of :func:`sigma_from_arw`: the smallest ARW the estimates meet for every
    tau >= tau_min.

    Parameters
    ----------
    sigma : float or array_like
        Standard deviation of one angle estimate, positive. [rad]
    tau_min_s : float or array_like, optional
        Shortest averaging time, default 1 s. [s]

    Returns
    -------
    float or ndarray
        N, broadcast over the inputs. [rad/sqrt(s)]
    """
    s = _positive(sigma, "sigma")
    tau = _positive(tau_min_s, "tau_min_s")
    return _SQRT3 * s / np.sqrt(tau)


def frame_factor(frame: str, mode_number=2, angular_gain=0.277):
    """Electrical figure per figure in ``frame``: n K for 'rotation', 1 for 'electrical'. [-]

    Parameters
    ----------
    frame : {'electrical', 'rotation'}
    mode_number : int or array_like
        The resonator's wave mode n, a positive integer. [-]
    angular_gain : float or array_like
        Bryan's angular gain K, 0 < K <= 1. [-]

    Returns
    -------
    float or ndarray
        alpha / (angle in ``frame``). [-]
    """
    if frame not in ("electrical", "rotation"):
        raise ValueError(f"frame must be 'electrical' or 'rotation', got {frame!r}")
    n = _positive(mode_number, "mode_number")
    bad = n != np.round(n)
    if bad.any():
        raise ValueError(f"mode_number must be a positive integer, got {_first_bad(n, bad)}")
    k = _positive(angular_gain, "angular_gain")
    bad = k > 1
    if bad.any():
        raise ValueError(f"angular_gain is Bryan's factor, at most 1 (0.277 for a hemisphere at n = 2), "
                         f"got {_first_bad(k, bad)}")
    return n * k if frame == "rotation" else np.ones(np.broadcast(n, k).shape)[()]


@dataclass(frozen=True)
class GyroFigures:
    """The gyro-level figures of white angle estimates, in one frame (arrays broadcast alike).

    Attributes
    ----------
    sigma_rad : ndarray
        Standard deviation of one angle estimate. [rad]
    angle_noise_density_rad_per_sqrt_hz : ndarray
        One-sided angle noise density N_theta = sigma sqrt(2 / f_e); NaN where f_e is
        unknown. [rad/sqrt(Hz)]
    angle_white_noise_rad : ndarray
        IEEE Std 952 angle white noise ("quantization noise") coefficient Q = sigma. [rad]
    allan_deviation_rad_per_s : ndarray
        Allan deviation of rate at tau, sqrt(3) sigma / tau. [rad/s]
    tau_s : ndarray
        The averaging time of the Allan deviation. [s]
    estimate_rate_hz : ndarray
        The estimate rate f_e (NaN: unknown). [Hz]
    frame : str
        'electrical' (alpha) or 'rotation' (psi = alpha / (n K)).
    angle_random_walk_rad_per_sqrt_s : ndarray
        The ARW line the estimates touch at tau_min, sqrt(3) sigma / sqrt(tau_min): the
        smallest angle random walk they meet for every tau >= tau_min. [rad/sqrt(s)]
    rate_noise_density_rad_per_s_per_sqrt_hz : ndarray
        The same line as a rate noise density (IEEE Std 952, S_Omega = N^2). [rad/s/sqrt(Hz)]
    tau_min_s : ndarray
        The shortest averaging time of the ARW line. [s]
    """

    sigma_rad: np.ndarray
    angle_noise_density_rad_per_sqrt_hz: np.ndarray
    angle_white_noise_rad: np.ndarray
    allan_deviation_rad_per_s: np.ndarray
    tau_s: np.ndarray
    estimate_rate_hz: np.ndarray
    frame: str
    angle_random_walk_rad_per_sqrt_s: np.ndarray = None
    rate_noise_density_rad_per_s_per_sqrt_hz: np.ndarray = None
    tau_min_s: np.ndarray = None


def gyro_figures(sigma_electrical_rad, *, estimate_rate_hz=math.nan, tau_s=1.0, frame="electrical",
                 mode_number=2, angular_gain=0.277, tau_min_s=DEFAULT_TAU_MIN) -> GyroFigures:
    """The gyro-level figures of white electrical-angle estimates, in the requested frame.

    Parameters
    ----------
    sigma_electrical_rad : float or array_like
        Standard deviation of one electrical-angle estimate alpha, positive. [rad]
    estimate_rate_hz : float or array_like, optional
        Estimate rate f_e; NaN (the default) when unknown, which leaves the density NaN.
        Where it is known, tau < 1/f_e is refused. [Hz]
    tau_s : float or array_like, optional
        Averaging time of the Allan deviation, default 1 s. [s]
    frame : {'electrical', 'rotation'}, optional
        The frame of the figures returned: rotation = electrical / (n K).
    mode_number : int or array_like, optional
        Wave mode n (default 2). [-]
    angular_gain : float or array_like, optional
        Bryan's angular gain K (default 0.277, a hemisphere at n = 2). [-]
    tau_min_s : float or array_like, optional
        Shortest averaging time of the ARW line, default 1 s; where f_e is known,
        tau_min < 1/f_e is refused. [s]

    Returns
    -------
    GyroFigures
        Every array field broadcast to the common shape of the inputs.

    Raises
    ------
    ValueError
        On a non-positive or non-finite input, an unknown frame, or tau < 1/f_e.
    """
    s_el = _positive(sigma_electrical_rad, "sigma_electrical_rad")
    f_e = _estimate_rate(estimate_rate_hz, required=False)
    tau = _positive(tau_s, "tau_s")
    _check_tau(tau, f_e)
    tau_min = _positive(tau_min_s, "tau_min_s")
    _check_tau(tau_min, f_e, "tau_min")
    sigma = s_el / frame_factor(frame, mode_number, angular_gain)
    density = sigma * np.sqrt(2.0 / f_e)  # NaN where f_e is NaN
    adev = _SQRT3 * sigma / tau
    arw = _SQRT3 * sigma / np.sqrt(tau_min)
    sigma, density, q, adev, tau, f_e, arw, tau_min = (
        np.array(a, dtype=float) for a in np.broadcast_arrays(sigma, density, sigma, adev, tau, f_e, arw, tau_min))
    return GyroFigures(sigma_rad=sigma, angle_noise_density_rad_per_sqrt_hz=density, angle_white_noise_rad=q,
                       allan_deviation_rad_per_s=adev, tau_s=tau, estimate_rate_hz=f_e, frame=frame,
                       angle_random_walk_rad_per_sqrt_s=arw, rate_noise_density_rad_per_s_per_sqrt_hz=arw.copy(),
                       tau_min_s=tau_min)


def target_sigma(kind: str, value, *, estimate_rate_hz=math.nan, tau_s=None, tau_min_s=DEFAULT_TAU_MIN):
    """The per-estimate standard deviation that meets a gyro-level target, in the target's frame.

    Parameters
    ----------
    kind : {'angle_noise_density', 'angle_white_noise', 'allan_deviation', 'angle_random_walk', 'rate_noise_density'}
        What ``value`` is: N_theta [rad/sqrt(Hz)], Q [rad], sigma_Omega(tau) [rad/s], an
        ARW N [rad/sqrt(s)] or a rate noise density (the same N) [rad/s/sqrt(Hz)].
    value : float or array_like or str
        The target, in SI units, or one string with its unit (``'0.001 deg/sqrt(Hz)'``,
        ``'2 arcsec'``, ``'112.5 deg/h'``), parsed strictly with :mod:`gyrocalc.units`.
    estimate_rate_hz : float or array_like, optional
        Estimate rate f_e; needed for a density target; checked against tau for an Allan
        target. NaN: unknown. [Hz]
    tau_s : float or array_like, optional
        Averaging time of an Allan-deviation target (required for that kind). [s]
    tau_min_s : float or array_like, optional
        Shortest averaging time an ARW or rate-density target holds from, default 1 s. [s]

    Returns
    -------
    float or ndarray
        sigma in the frame of the target: N_theta sqrt(f_e / 2), Q,
        sigma_Omega tau / sqrt(3), or N sqrt(tau_min) / sqrt(3). [rad]

    Raises
    ------
    ValueError
        On an unknown kind, a density target without f_e, an Allan target without tau,
        tau < 1/f_e, or a non-positive or non-finite value.
    gyrocalc.errors.UnitError
        On a string value that does not parse as the kind's unit.
    """
    if kind not in TARGET_KINDS:
        raise ValueError(f"kind must be one of {', '.join(TARGET_KINDS)}, got {kind!r}")
    if isinstance(value, str):
        value = parse_quantity(value, TARGET_KINDS[kind])
    if kind == "angle_noise_density":
        if np.isnan(np.asarray(estimate_rate_hz, dtype=float)).any():
            raise ValueError("an angle_noise_density target needs the estimate rate (estimate_rate_hz, "
                             "e.g. 100 Hz): sigma = N_theta sqrt(f_e / 2)")
        return sigma_from_density(value, estimate_rate_hz)
    if kind == "angle_white_noise":
        return _positive(value, "value")[()]
    if kind in ("angle_random_walk", "rate_noise_density"):
        return sigma_from_arw(value, tau_min_s, estimate_rate_hz=estimate_rate_hz)
    if tau_s is None:
        raise ValueError("an allan_deviation target needs its averaging time tau_s (e.g. 1 s): "
                         "sigma = sigma_Omega(tau) tau / sqrt(3)")
    return sigma_from_allan(value, tau_s, estimate_rate_hz=estimate_rate_hz)
