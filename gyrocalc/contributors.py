"""Systematic angle-error terms of the read-out: one small unit per imperfection.

Each unit gives the angle error ``delta(alpha, A) = alpha_hat - alpha`` its
imperfection causes, deterministic, to first order in the estimates' deviations
``dU_i / A``; a random term (aperture jitter) gives its variance. Each can be inverted:
``inverse(share_rad, a_min_v, a_max_v)`` is the largest magnitude of its parameter whose
worst case over the angle (and over the amplitudes ``a_min_v .. a_max_v`` where the
error grows with A) stays within ``share_rad``. Units are frozen dataclasses listed in
:data:`CONTRIBUTORS`; adding a term is adding one unit there. The sample-by-sample
model the formulas are checked against is :func:`gyrocalc.readout.simulate_readout`
with its ``systematics`` (:class:`gyrocalc.readout.Systematics`).

Model and notation
------------------
Channel i is sampled at phases ``theta_k`` (``2 pi (f0/f_s) k + phi``, sine scheme;
``pi k + phi``, crest) and demodulated with weights ``w_k``:
``U_hat_i = sum_k w_k y_ik`` with ``y_ik`` the sample. The ideal sample is ``U_i c_k``,
``c_k = cos theta_k``. The window's sums (:class:`Window`) are

* ``C = sum w_k cos theta_k`` (1 for least-squares weights), and relative to it
* ``S' = sum w_k sin theta_k / C`` (the quadrature leak; 0 over whole carrier periods
  and for the crest scheme at phi = 0),
* ``K3 = sum w_k cos^3 theta_k / C`` (3/4 over whole periods: ``cos^3 = (3 cos +
  cos 3theta)/4``; 1 for the crest scheme at its crests),
* ``G_s = sum w_k^2 sin^2 theta_k / C^2`` (1/(2M) over whole periods when
  ``sum cos 4theta_k = 0``; 0 for the crest scheme),
* ``D = sum w_k / C`` (0 for the crest scheme with M even and whole-period sine).

Since ``alpha = atan2(U1, U2)`` with ``U1 = A sin(alpha)``, ``U2 = A cos(alpha)``,

    d alpha / d U1 = cos(alpha) / A,     d alpha / d U2 = -sin(alpha) / A,

so deviations ``dU_i`` of the estimates (relative to C) turn the angle by

    delta = (dU1 cos(alpha) - dU2 sin(alpha)) / A  +  O((|dU| / A)^2).        (L)

Every unit evaluates (L) with its ``dU`` exact in its own parameter; the neglected
remainder is below ``u^2 / (2 (1 - u)) + u^3 / (3 (1 - u)^3)`` with ``u = |dU| / A``
(write ``dU`` as radial and tangential parts ``u_r, u_t``: the exact change is
``atan(u_t / (1 + u_r))`` and ``|u_r u_t| <= u^2 / 2``). To that order the terms add
(:func:`combined_error`); products of two different terms' parameters are neglected.

Derivations
-----------
**Gain mismatch** epsilon (channel 1's gain over channel 2's, minus 1):
``dU1 = epsilon U1``, so ``delta = epsilon sin(alpha) cos(alpha) = (epsilon / 2) sin 2alpha``;
the exact ``atan2((1 + epsilon) sin, cos) - alpha`` differs by ``-epsilon^2 sin^3 cos`` (at
most 0.325 epsilon^2). Worst case ``|epsilon| / 2``.

**Offsets** o1, o2 on the envelope estimates (a carrier-synchronous pick-up in phase
with the reference, amplitude o_i at the ADC; a DC offset d_i at the ADC gives
``o_i = D d_i``): ``delta = (o1 cos(alpha) - o2 sin(alpha)) / A``; worst case over alpha
``|o| / A`` with ``|o| = hypot(o1, o2)``, largest at the smallest amplitude.

**Skew** dt (channel 1 sampled dt later, ``b = 2 pi f0 dt``): channel 1's samples are
``U1 cos(theta_k + b) + Q1 sin(theta_k + b)`` with the quadrature wave's part ``Q1`` (below),
and ``cos(theta + b) = cos theta cos b - sin theta sin b`` gives

    U_hat_1 / C = U1 (cos b - S' sin b) + Q1 (S' cos b + sin b),

against ``U1 + Q1 S'`` without skew. So channel 1 has the gain error
``epsilon_b = cos b - 1 - S' sin b`` and a quadrature leak ``lambda_b = S'(cos b - 1) + sin b``:
``delta = epsilon_b sin(alpha) cos(alpha) + q lambda_b cos^2(alpha)``. Over whole periods
(S' = 0) and without quadrature this is ``-(1 - cos b)/2 sin 2alpha ~ -(b^2/4) sin 2alpha``,
*second* order in b (the issue's starting point, confirmed); a window with ``S' != 0`` makes
it first order, ``-S' b / 2 sin 2alpha``; a quadrature wave adds ``q b cos^2(alpha)``, first
order in b. With a demodulation phase error phi_e as well (below), both channels' phases
move by phi_e first, and dividing by channel 2's in-phase gain ``R cos(phi_e + psi)``
(``R = hypot(C, S)``, ``tan psi = S'``) the same algebra holds with S' replaced by
``t = tan(phi_e + psi)``: ``epsilon_b = cos b - 1 - t sin b``, ``lambda_b = t (cos b - 1) + sin b``.
The skew unit takes phi_e for this reason: ``-b tan(phi_e) / 2 sin 2alpha`` is first order
in b, and would otherwise be a neglected product that outgrows the skew's own
``b^2 / 4``. A differential phase shift of the two front ends is the same term.

**Demodulation phase error** phi_e with a **quadrature wave** q. In whole-angle operation
the vibration is the main standing wave plus a quadrature wave standing 45 degrees away
on the resonator (90 degrees of electrical angle) and in time quadrature (Lynch 1995;
Izmailov et al. 1999, "fundamental wave, quadrature wave"): channel 1 carries
``Q1 sin theta`` with ``Q1 = q A cos(alpha)``, channel 2 ``Q2 = -q A sin(alpha)``. With the
wave leading the reference by phi_e on both channels,

    U_hat_i / C = U_i (cos phi_e - S' sin phi_e) + Q_i (S' cos phi_e + sin phi_e)
                = [U_i + Q_i tan(phi_e + psi)] * common factor,   tan psi = S',

and the common factor cancels in the ratio. (U1 + t Q1, U2 + t Q2) is (U1, U2) turned by
atan(t): ``delta = atan(q tan(phi_e + psi))`` exactly, independent of alpha and A; (L)
gives ``q tan(phi_e + psi) ~ q phi_e`` (first order in the product). A quadrature of each
channel's own (not a standing wave) ``Q_i`` [V] is instead the offset ``o_i = Q_i tan phi_e``.
The sign convention: phi_e > 0 is the signal's carrier phase ahead of the reference's.
The window's psi is counted here (it is present without phase error); the skew unit
counts only what skew changes.

**Cubic INL** ``y = x + c3 x^3`` (x in V at the ADC): a sample ``U c_k`` becomes
``U c_k + c3 U^3 c_k^3``, so ``dU_i = c3 K3 U_i^3`` and

    delta = c3 K3 (U1^3 cos - U2^3 sin) / A = c3 K3 A^2 sin cos (sin^2 - cos^2)
          = -(c3 K3 A^2 / 4) sin 4alpha:

``-(3/16) c3 A^2 sin 4alpha`` for sine demodulation over whole periods (the issue's
formula) and ``-(1/4) c3 A^2 sin 4alpha`` for crest sampling (K3 = 1: the samples are
``+-(U + c3 U^3)`` directly). Worst case ``|c3| K3 A_max^2 / 4``, at the largest amplitude.
Noise of variance s^2 adds the gain ``3 c3 s^2``, common to both channels when their
noises are equal (a mismatch ``3 c3 (s1^2 - s2^2)`` otherwise; neglected).

*From a datasheet INL.* Over the ADC's range ``-FS .. FS`` the pure cubic deviates from a
straight line ``b x`` (an offset does not enter, the cubic being odd) by
``c3 (x^3 - (b/c3) x)``; with ``x = FS u``:

* terminal-based (endpoint) line, b = c3 FS^2: ``c3 FS^3 (u^3 - u)``, extreme at
  ``u = 1/sqrt 3``: peak ``2 |c3| FS^3 / (3 sqrt 3)`` = 0.385 |c3| FS^3;
* least-squares line over a uniform input (b = c3 FS^2 int u^4 / int u^2 = 3/5 c3 FS^2):
  ``u^3 - 3u/5``, peak 2/5 at the ends (|u^3 - 3u/5| is 2/(5 sqrt 5) = 0.179 inside):
  0.4 |c3| FS^3;
* minimax (best uniform) line, b = 3/4 c3 FS^2: ``u^3 - 3u/4 = T3(u)/4`` equioscillates
  (Chebyshev), peak |c3| FS^3 / 4.

IEEE Std 1241-2010 names the terminal-based and the independently based (fitted)
definitions of INL; a datasheet states which. Divide by the LSB (2 FS / 2^N) for LSB.
The common gain b drops out of the angle; the cubic coefficient relative to the gain is
``c3 / (1 + b)``, c3 to first order.

**Aperture jitter**, differential, white, standard deviation sigma_j between the two
channels' sampling instants (a jitter common to both scales both samples alike and
cancels in the ratio). Channel 1's sample is ``U1 cos(theta_k + w0 j_k)``,
``w0 = 2 pi f0``; to first order ``-U1 w0 j_k sin theta_k``, so

    var(dU1) = U1^2 w0^2 sigma_j^2 G_s,   var(delta) = cos^2 alpha var(dU1) / A^2
             = (w0 sigma_j)^2 G_s sin^2(alpha) cos^2(alpha),

independent of A; over whole periods ``(w0 sigma_j)^2 sin^2(2alpha) / (8 M)``, the estimate
version of the ADC's jitter-limited SNR ``-20 log10(w0 sigma_j)`` (Kester, ADI MT-007).
The crest scheme samples where the slope is zero: G_s = 0, and what is left is second
order (``b^4 / (2M) sin^2 cos^2``, b = w0 sigma_j). G_s is taken at the signal's phases:
with a phase error phi_e, ``Window.of(theta + phi_e, w)`` (a product of two small terms
otherwise neglected). Gaussian jitter also scales channel 1 by ``E cos(w0 j) = exp(-(w0 sigma_j)^2 / 2)``:
a mean ``-(w0 sigma_j)^2 / 4 sin 2alpha`` (the unit's ``error``, leading order).

References
----------
D. D. Lynch, "Vibratory gyro analysis by the method of averaging", Proc. 2nd St.
Petersburg Int. Conf. on Gyroscopic Technology and Navigation, 1995 (the main and
quadrature waves of whole-angle operation).
E. A. Izmailov, M. M. Kolesnik, A. M. Osipov, A. V. Akimov, "Hemispherical resonator gyro
technology. Problems and possible ways of their solutions", RTO MP-043, 1999.
IEEE Std 1241-2010, Terminology and Test Methods for Analog-to-Digital Converters
(integral nonlinearity: terminal-based and independently based).
W. Kester, "Aperture Time, Aperture Jitter, Aperture Delay Time -- Removing the
Confusion", Analog Devices MT-007, 2009 (SNR = -20 log10(2 pi f sigma_j)).
IEEE Std 1431-2004, Specification Format Guide and Test Procedure for Coriolis
Vibratory Gyros.

This module is pure and numpy-only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np

from .stages.demodulator import crest_phases, sine_phases

__all__ = [
    "Window",
    "GainMismatch",
    "Offset",
    "Skew",
    "PhaseError",
    "CubicINL",
    "ApertureJitter",
    "CONTRIBUTORS",
    "REGISTRY",
    "INL_FITS",
    "inl_c3_from_peak_lsb",
    "inl_peak_lsb",
    "linear_remainder_bound",
    "combined_error",
    "combined_variance",
    "AngleSummary",
    "over_angles",
    "units_from_systematics",
]


# ---------------------------------------------------------------------------------------
# The demodulation window


@dataclass(frozen=True)
class Window:
    """The sums of the demodulation window the systematic terms depend on.

    The defaults are least-squares sine demodulation over whole carrier periods (with
    ``sum cos 2theta = sum cos 4theta = 0``); ``slope_gain`` depends on M and has no
    default. Build the exact values with :meth:`of`, :meth:`sine` or :meth:`crest`.

    Attributes
    ----------
    in_phase : float
        C = sum w_k cos theta_k. [-]
    leak : float
        S' = sum w_k sin theta_k / C. [-]
    cubic : float
        K3 = sum w_k cos^3 theta_k / C. [-]
    slope_gain : float
        G_s = sum w_k^2 sin^2 theta_k / C^2 (NaN: unknown). [-]
    dc_gain : float
        D = sum w_k / C. [-]
    """

    in_phase: float = 1.0
    leak: float = 0.0
    cubic: float = 0.75
    slope_gain: float = math.nan
    dc_gain: float = 0.0

    @classmethod
    def of(cls, theta_rad, weights) -> "Window":
        """From the sample phases theta_k [rad] and the weights w_k [-]."""
        th = np.asarray(theta_rad, dtype=float)
        w = np.asarray(weights, dtype=float)
        c, s = np.cos(th), np.sin(th)
        big_c = float(np.dot(w, c))
        if not abs(big_c) > 0:
            raise ValueError("the window has no in-phase gain (sum w cos theta = 0)")
        return cls(in_phase=big_c, leak=float(np.dot(w, s)) / big_c, cubic=float(np.dot(w, c**3)) / big_c,
                   slope_gain=float(np.dot(w * w, s * s)) / big_c**2, dc_gain=float(np.sum(w)) / big_c)

    @classmethod
    def sine(cls, samples_per_estimate: int, frequency_ratio: float, carrier_phase_rad: float = 0.0) -> "Window":
        """The sine scheme of :func:`gyrocalc.stages.demodulator.sine_phases` (same arguments)."""
        m = int(samples_per_estimate)
        theta = 2.0 * math.pi * np.mod(float(frequency_ratio) * np.arange(m, dtype=float), 1.0) + carrier_phase_rad
        return cls.of(theta, sine_phases(m, frequency_ratio, carrier_phase_rad)[1])

    @classmethod
    def crest(cls, samples_per_estimate: int, carrier_phase_rad: float = 0.0) -> "Window":
        """The crest scheme (:func:`gyrocalc.stages.demodulator.crest_phases`), instants at ``pi k + phi``."""
        m = int(samples_per_estimate)
        return cls.of(math.pi * np.arange(m, dtype=float) + carrier_phase_rad, crest_phases(m)[1])


# ---------------------------------------------------------------------------------------
# helpers


def _grid(alpha, amplitude_v):
    a = np.asarray(alpha, dtype=float)
    amp = np.asarray(amplitude_v, dtype=float)
    return np.broadcast_arrays(a, amp)


def _check_share(share_rad):
    share = float(share_rad)
    if not (share > 0 and math.isfinite(share)):
        raise ValueError("share_rad must be finite and > 0")
    return share


def _check_amp(name, value):
    v = float(value)
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"{name} must be finite and > 0")
    return v


def _signed(value, magnitude):
    return math.copysign(float(magnitude), float(value)) if value else float(magnitude)


def linear_remainder_bound(u):
    """Bound on ``|delta - delta_L|`` for relative estimate deviations ``u = |dU| / A < 1``. [rad]

    ``u^2 / (2 (1 - u)) + u^3 / (3 (1 - u)^3)``: the exact turn is ``atan(u_t / (1 + u_r))``
    for the tangential and radial parts of dU/A, the linear (L) is ``u_t``.
    """
    u = np.abs(np.asarray(u, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(u < 1, u * u / (2 * (1 - u)) + u**3 / (3 * (1 - u) ** 3), np.inf)


# ---------------------------------------------------------------------------------------
# The units


@dataclass(frozen=True)
class GainMismatch:
    """Channel 1's gain relative to channel 2's, minus 1.

    ``delta = (epsilon / 2) sin 2alpha`` (first order; exact remainder at most
    0.325 epsilon^2).

    Attributes
    ----------
    gain_mismatch : float
        epsilon. [-]
    """

    name: ClassVar[str] = "gain_mismatch"
    parameter: ClassVar[str] = "gain_mismatch"
    kind: ClassVar[str] = "systematic"
    gain_mismatch: float = 0.0

    def error(self, alpha, amplitude_v):
        """Angle error at angles alpha [rad] and amplitudes A [V] (broadcast). [rad]"""
        a, _ = _grid(alpha, amplitude_v)
        return 0.5 * self.gain_mismatch * np.sin(2.0 * a)

    def inverse(self, share_rad, a_min_v, a_max_v=None) -> float:
        """Largest |epsilon| with a worst case within share_rad: 2 share. [-]"""
        return 2.0 * _check_share(share_rad)

    def scaled(self, magnitude) -> "GainMismatch":
        """The same unit with |epsilon| = magnitude (sign kept)."""
        return replace(self, gain_mismatch=_signed(self.gain_mismatch, magnitude))


@dataclass(frozen=True)
class Offset:
    """Coherent offsets on the two envelope estimates.

    ``delta = (o1 cos(alpha) - o2 sin(alpha)) / A`` (first order in o/A).

    Attributes
    ----------
    offset1_v, offset2_v : float
        o1, o2: in-phase (carrier-synchronous) offsets at the ADC, as they appear on the
        estimates; a DC offset d gives ``Window.dc_gain * d`` (:meth:`from_dc`). [V]
    """

    name: ClassVar[str] = "offset"
    parameter: ClassVar[str] = "offset_v"
    kind: ClassVar[str] = "systematic"
    offset1_v: float = 0.0
    offset2_v: float = 0.0

    @classmethod
    def from_dc(cls, dc1_v, dc2_v, window: Window) -> "Offset":
        """The envelope offsets of DC offsets d1, d2 at the ADC: ``o_i = D d_i``. [V]"""
        return cls(window.dc_gain * float(dc1_v), window.dc_gain * float(dc2_v))

    def error(self, alpha, amplitude_v):
        """Angle error [rad] at alpha [rad], A [V] (broadcast)."""
        a, amp = _grid(alpha, amplitude_v)
        return (self.offset1_v * np.cos(a) - self.offset2_v * np.sin(a)) / amp

    def inverse(self, share_rad, a_min_v, a_max_v=None) -> float:
        """Largest ``hypot(o1, o2)`` within share_rad at A_min: share A_min. [V]"""
        return _check_share(share_rad) * _check_amp("a_min_v", a_min_v)

    def scaled(self, magnitude) -> "Offset":
        """The same direction (o1, o2) with hypot = magnitude (channel 1 if zero)."""
        n = math.hypot(self.offset1_v, self.offset2_v)
        if n == 0:
            return replace(self, offset1_v=float(magnitude), offset2_v=0.0)
        f = float(magnitude) / n
        return replace(self, offset1_v=self.offset1_v * f, offset2_v=self.offset2_v * f)


@dataclass(frozen=True)
class Skew:
    """Channel 1 sampled dt later than channel 2.

    ``delta = epsilon_b sin cos + q lambda_b cos^2`` with ``b = 2 pi f0 dt``,
    ``epsilon_b = cos b - 1 - t sin b``, ``lambda_b = t (cos b - 1) + sin b``,
    ``t = tan(phi_e + atan S')`` (first order in dU/A; exact in b). Over whole periods
    without phase error or quadrature ``-(1 - cos b)/2 sin 2alpha``.

    Attributes
    ----------
    skew_s : float
        dt. [s]
    carrier_hz : float
        f0. [Hz]
    quadrature : float
        q, the quadrature wave's amplitude over A (see :class:`PhaseError`). [-]
    phase_error_rad : float
        phi_e, the demodulation phase error both channels share (see :class:`PhaseError`,
        which carries its own error). [rad]
    window : Window
        The demodulation window (its leak S'). Default: whole periods.
    """

    name: ClassVar[str] = "skew"
    parameter: ClassVar[str] = "skew_s"
    kind: ClassVar[str] = "systematic"
    skew_s: float = 0.0
    carrier_hz: float = math.nan
    quadrature: float = 0.0
    phase_error_rad: float = 0.0
    window: Window = field(default_factory=Window)

    def _terms(self, b):
        s = math.tan(self.phase_error_rad + math.atan(self.window.leak))
        return np.cos(b) - 1.0 - s * np.sin(b), s * (np.cos(b) - 1.0) + np.sin(b)

    def error(self, alpha, amplitude_v):
        """Angle error [rad] at alpha [rad], A [V] (broadcast)."""
        a, _ = _grid(alpha, amplitude_v)
        eps, lam = self._terms(2.0 * math.pi * self.carrier_hz * self.skew_s)
        return eps * np.sin(a) * np.cos(a) + self.quadrature * lam * np.cos(a) ** 2

    def _worst(self, b):
        """Worst |delta| over alpha and the sign of b: ``|f|/2 + hypot(eps, f)/2`` with f = q lambda."""
        out = 0.0
        for bb in (b, -b):
            eps, lam = self._terms(bb)
            f = self.quadrature * lam
            out = max(out, 0.5 * abs(f) + 0.5 * math.hypot(eps, f))
        return out

    def inverse(self, share_rad, a_min_v=None, a_max_v=None) -> float:
        """Largest |dt| whose worst case over alpha (either sign) is within share_rad. [s]

        Without quadrature in closed form: ``(1 - cos b + |t| sin b) / 2 = share``, i.e.
        ``b = acos((1 - 2 share) / R) - atan|t|``, ``R = hypot(1, t)``; with it, bisection
        on the worst case (increasing in |b| below the first turning point). Not
        amplitude-dependent.
        """
        share = _check_share(share_rad)
        w0 = 2.0 * math.pi * _check_amp("carrier_hz", self.carrier_hz)
        s = abs(math.tan(self.phase_error_rad + math.atan(self.window.leak)))
        if self.quadrature == 0:
            arg = (1.0 - 2.0 * share) / math.hypot(1.0, s)
            return (math.acos(max(-1.0, arg)) - math.atan(s)) / w0
        lo, hi = 0.0, 1e-12
        while self._worst(hi) < share:
            lo, hi = hi, 2.0 * hi
            if hi > math.pi / 2:
                return math.inf
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if self._worst(mid) < share:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-15 * hi:
                break
        return 0.5 * (lo + hi) / w0

    def scaled(self, magnitude) -> "Skew":
        return replace(self, skew_s=_signed(self.skew_s, magnitude))


@dataclass(frozen=True)
class PhaseError:
    """Demodulation reference phase error with a quadrature standing wave.

    ``delta = q tan(phi_e + psi)`` with ``tan psi = S'`` (first order; the exact value
    is its arctangent), independent of alpha and A.

    Attributes
    ----------
    phase_error_rad : float
        phi_e, the wave's carrier phase ahead of the reference's. [rad]
    quadrature : float
        q, the quadrature wave's amplitude over the main wave's A. [-]
    window : Window
        The demodulation window (its leak S'). Default: whole periods.
    """

    name: ClassVar[str] = "phase_error"
    parameter: ClassVar[str] = "phase_error_rad"
    kind: ClassVar[str] = "systematic"
    phase_error_rad: float = 0.0
    quadrature: float = 0.0
    window: Window = field(default_factory=Window)

    def error(self, alpha, amplitude_v):
        """Angle error [rad] at alpha [rad], A [V] (broadcast): a constant."""
        a, _ = _grid(alpha, amplitude_v)
        return np.full(a.shape, self.quadrature * math.tan(self.phase_error_rad + math.atan(self.window.leak)))

    def inverse(self, share_rad, a_min_v=None, a_max_v=None) -> float:
        """Largest |phi_e| with ``|q| tan(|phi_e| + |psi|) <= share``; 0 if the window alone exceeds it. [rad]"""
        share = _check_share(share_rad)
        if self.quadrature == 0:
            return math.inf
        return max(0.0, math.atan(share / abs(self.quadrature)) - abs(math.atan(self.window.leak)))

    def scaled(self, magnitude) -> "PhaseError":
        return replace(self, phase_error_rad=_signed(self.phase_error_rad, magnitude))


#: peak INL of a pure cubic c3 x^3 over -FS..FS, in units of |c3| FS^3, per fitted line
INL_FITS = {
    "terminal": 2.0 / (3.0 * math.sqrt(3.0)),
    "least-squares": 0.4,
    "minimax": 0.25,
}


def inl_peak_lsb(c3_per_v2, full_scale_v, bits, fit="terminal"):
    """Peak INL [LSB] of ``y = x + c3 x^3`` over ``-FS .. FS`` against the ``fit`` line.

    ``INL_FITS[fit] |c3| FS^3 / LSB`` with ``LSB = 2 FS / 2^N`` (derivation in the module
    docstring).
    """
    if fit not in INL_FITS:
        raise ValueError(f"fit must be one of {', '.join(INL_FITS)}")
    fs = np.asarray(full_scale_v, dtype=float)
    return INL_FITS[fit] * np.abs(np.asarray(c3_per_v2, dtype=float)) * fs**3 / (2.0 * fs / 2.0 ** np.asarray(bits))


def inl_c3_from_peak_lsb(peak_lsb, full_scale_v, bits, fit="terminal"):
    """|c3| [1/V^2] of the pure cubic whose peak INL against ``fit`` is ``peak_lsb`` [LSB]."""
    if fit not in INL_FITS:
        raise ValueError(f"fit must be one of {', '.join(INL_FITS)}")
    fs = np.asarray(full_scale_v, dtype=float)
    return np.asarray(peak_lsb, dtype=float) * (2.0 * fs / 2.0 ** np.asarray(bits)) / (INL_FITS[fit] * fs**3)


@dataclass(frozen=True)
class CubicINL:
    """A cubic ADC transfer ``y = x + c3 x^3`` on both channels.

    ``delta = -(c3 K3 A^2 / 4) sin 4alpha`` (first order in c3 A^2): K3 = 3/4 sine over
    whole periods, 1 crest.

    Attributes
    ----------
    c3_per_v2 : float
        c3, x in V at the ADC input. [1/V^2]
    window : Window
        The demodulation window (its K3). Default: whole periods.
    """

    name: ClassVar[str] = "inl"
    parameter: ClassVar[str] = "c3_per_v2"
    kind: ClassVar[str] = "systematic"
    c3_per_v2: float = 0.0
    window: Window = field(default_factory=Window)

    @classmethod
    def from_peak_lsb(cls, peak_lsb, full_scale_v, bits, fit="terminal", window: Window | None = None,
                      sign=1.0) -> "CubicINL":
        """The unit of a datasheet's peak INL [LSB] (a pure cubic assumed; sign unknown: +1)."""
        c3 = float(inl_c3_from_peak_lsb(peak_lsb, full_scale_v, bits, fit))
        return cls(math.copysign(c3, sign), window if window is not None else Window())

    def error(self, alpha, amplitude_v):
        """Angle error [rad] at alpha [rad], A [V] (broadcast)."""
        a, amp = _grid(alpha, amplitude_v)
        return -0.25 * self.c3_per_v2 * self.window.cubic * amp * amp * np.sin(4.0 * a)

    def inverse(self, share_rad, a_min_v, a_max_v=None) -> float:
        """Largest |c3| within share_rad up to A_max: ``4 share / (K3 A_max^2)``. [1/V^2]

        The error grows with A: the worst amplitude is the largest, ``a_max_v`` (required).
        """
        share = _check_share(share_rad)
        if a_max_v is None:
            raise ValueError("the INL error grows with the amplitude: give a_max_v")
        amax = _check_amp("a_max_v", a_max_v)
        return 4.0 * share / (abs(self.window.cubic) * amax * amax)

    def scaled(self, magnitude) -> "CubicINL":
        return replace(self, c3_per_v2=_signed(self.c3_per_v2, magnitude))


@dataclass(frozen=True)
class ApertureJitter:
    """Differential white aperture jitter between the channels (a random term).

    ``var(delta) = (w0 sigma_j)^2 G_s sin^2 cos^2`` (first order), and the mean
    ``error = -(w0 sigma_j)^2 / 2 sin cos`` (leading, second order).

    Attributes
    ----------
    jitter_s : float
        sigma_j, rms of the difference of the channels' sampling instants. [s]
    carrier_hz : float
        f0. [Hz]
    window : Window
        Needs ``slope_gain`` G_s (:meth:`Window.sine` / :meth:`Window.crest`).
    """

    name: ClassVar[str] = "aperture_jitter"
    parameter: ClassVar[str] = "jitter_s"
    kind: ClassVar[str] = "random"
    jitter_s: float = 0.0
    carrier_hz: float = math.nan
    window: Window = field(default_factory=Window)

    def _b2(self):
        return (2.0 * math.pi * self.carrier_hz * self.jitter_s) ** 2

    def _gs(self):
        g = self.window.slope_gain
        if not math.isfinite(g):
            raise ValueError("aperture jitter needs the window's slope_gain: build it with Window.sine or "
                             "Window.crest")
        return g

    def variance(self, alpha, amplitude_v):
        """Variance of the angle error [rad^2] at alpha [rad], A [V] (broadcast)."""
        a, _ = _grid(alpha, amplitude_v)
        return self._b2() * self._gs() * (np.sin(a) * np.cos(a)) ** 2

    def error(self, alpha, amplitude_v):
        """The mean angle error [rad] (second order in w0 sigma_j)."""
        a, _ = _grid(alpha, amplitude_v)
        return -0.5 * self._b2() * np.sin(a) * np.cos(a)

    def inverse(self, share_rad, a_min_v=None, a_max_v=None) -> float:
        """Largest sigma_j whose worst rms over alpha, ``sqrt(var + mean^2)``, is within share_rad. [s]

        At sin cos = 1/2: ``X G_s + X^2 = share^2`` with ``X = (w0 sigma_j)^2 / 4``.
        """
        share = _check_share(share_rad)
        g = self._gs()
        x = 0.5 * (-g + math.sqrt(g * g + 4.0 * share * share))
        return 2.0 * math.sqrt(x) / (2.0 * math.pi * _check_amp("carrier_hz", self.carrier_hz))

    def scaled(self, magnitude) -> "ApertureJitter":
        return replace(self, jitter_s=abs(float(magnitude)))


#: the units, one per term; a new term is one more unit here. Each has ``name``, ``kind``
#: ('systematic' or 'random'), ``parameter`` (what ``inverse`` returns: the named field's
#: magnitude; for :class:`Offset` ``hypot(o1, o2)``), ``error``, ``inverse`` and
#: ``scaled``; random units add ``variance``.
CONTRIBUTORS = (GainMismatch, Offset, Skew, PhaseError, CubicINL, ApertureJitter)
#: the units by name
REGISTRY = {cls.name: cls for cls in CONTRIBUTORS}


# ---------------------------------------------------------------------------------------
# Combining


def combined_error(units, alpha, amplitude_v):
    """Sum of the units' deterministic errors (first order: they add) [rad], broadcast."""
    a, amp = _grid(alpha, amplitude_v)
    total = np.zeros(a.shape)
    for u in units:
        total = total + u.error(a, amp)
    return total


def combined_variance(units, alpha, amplitude_v):
    """Sum of the random units' variances (independent) [rad^2], broadcast."""
    a, amp = _grid(alpha, amplitude_v)
    total = np.zeros(a.shape)
    for u in units:
        if hasattr(u, "variance"):
            total = total + u.variance(a, amp)
    return total


@dataclass(frozen=True)
class AngleSummary:
    """Worst case and RMS over the angle of the combined errors (arrays over A).

    Attributes
    ----------
    worst_rad : numpy.ndarray
        max over alpha of |combined_error|, refined between grid points. [rad]
    worst_angle_rad : numpy.ndarray
        The angle of that maximum. [rad]
    rms_rad : numpy.ndarray
        sqrt(mean over alpha of combined_error^2). [rad]
    random_rms_rad : numpy.ndarray
        sqrt(mean over alpha of combined_variance). [rad]
    total_rms_rad : numpy.ndarray
        hypot(rms_rad, random_rms_rad). [rad]
    """

    worst_rad: np.ndarray
    worst_angle_rad: np.ndarray
    rms_rad: np.ndarray
    random_rms_rad: np.ndarray
    total_rms_rad: np.ndarray


def over_angles(units, amplitude_v, n=4096) -> AngleSummary:
    """Worst case and RMS over ``n`` uniform angles in ``[0, 2 pi)``, vectorised over A.

    The RMS over a uniform grid is the continuous one exactly for the trigonometric
    polynomials of degree below n (every term here: harmonics up to 4alpha, squares up to
    8). The worst case is refined by the parabola through the grid maximum of |e| and its
    two neighbours (periodic).
    """
    n = int(n)
    if n < 16:
        raise ValueError("n must be >= 16")
    amp = np.atleast_1d(np.asarray(amplitude_v, dtype=float))
    a = np.arange(n) * (2.0 * math.pi / n)
    e = combined_error(units, a[None, :], amp[:, None])
    v = combined_variance(units, a[None, :], amp[:, None])
    f = np.abs(e)
    i = np.argmax(f, axis=1)
    rows = np.arange(amp.size)
    y0, ym, yp = f[rows, i], f[rows, (i - 1) % n], f[rows, (i + 1) % n]
    den = ym - 2.0 * y0 + yp
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(den < 0, 0.5 * (ym - yp) / den, 0.0)
    t = np.clip(t, -0.5, 0.5)
    worst = y0 - 0.25 * (ym - yp) * t
    angle = np.mod((i + t) * (2.0 * math.pi / n), 2.0 * math.pi)
    rms = np.sqrt(np.mean(e * e, axis=1))
    rnd = np.sqrt(np.mean(v, axis=1))
    return AngleSummary(worst, angle, rms, rnd, np.hypot(rms, rnd))


def units_from_systematics(systematics, window: Window | None = None):
    """The units of a :class:`gyrocalc.readout.Systematics` (its non-zero terms).

    ``window`` is the demodulation window (default: whole periods); the jitter unit needs
    its ``slope_gain``. DC offsets join the coherent ones through ``window.dc_gain``.
    """
    sy = systematics
    win = window if window is not None else Window()
    f0 = math.nan if sy.carrier_hz is None else float(sy.carrier_hz)
    out = []
    if sy.gain_mismatch:
        out.append(GainMismatch(float(sy.gain_mismatch)))
    o1 = float(sy.offset_v[0]) + win.dc_gain * float(sy.dc_offset_v[0])
    o2 = float(sy.offset_v[1]) + win.dc_gain * float(sy.dc_offset_v[1])
    if o1 or o2:
        out.append(Offset(o1, o2))
    if sy.skew_s:
        out.append(Skew(float(sy.skew_s), f0, float(sy.quadrature), float(sy.phase_error_rad), win))
    if sy.quadrature:
        out.append(PhaseError(float(sy.phase_error_rad), float(sy.quadrature), win))
    if sy.inl_c3:
        out.append(CubicINL(float(sy.inl_c3), win))
    if sy.aperture_jitter_s:
        out.append(ApertureJitter(float(sy.aperture_jitter_s), f0, win))
    return tuple(out)
