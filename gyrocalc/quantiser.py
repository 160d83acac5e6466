"""Exact statistics of a real ADC quantiser driven by a signal plus Gaussian noise.

The classical budget gives each envelope estimate a quantisation noise LSB/sqrt(12),
independent of the signal and between channels. That holds only where the analog
noise dithers the quantiser (per-sample noise above about half an LSB). Below that the
quantisation error is a deterministic function of the input that averaging does not
remove, and the angle error becomes a periodic function of the angle whose worst case
is well above the classical prediction (Widrow, Kollar & Liu, IEEE Trans. Instrum.
Meas. 45 (1996) 353; Widrow & Kollar, *Quantization Noise*, 2008). This module
computes the exact conditional statistics instead, in every regime.

The quantiser
-------------
A bipolar mid-tread N-bit ADC spanning -FS..+FS with step ``LSB = 2 FS / 2^N_eff``
(``N_eff = N - enob_loss``) outputs ``Q(y) = LSB * clip(rint(y / LSB), cmin, cmax)``
with ``cmin = -floor(2^N_eff / 2)`` and ``cmax = ceil(2^N_eff / 2) - 1``: zero is a
level, the codes saturate at the ends (the largest output is FS - LSB). The decision
thresholds lie half-way between the levels, at ``(j - 1/2) LSB`` for
``j = cmin + 1 .. cmax``. This is the quantiser of :func:`gyrocalc.readout.simulate_readout`.

In LSB units (``u = x / LSB``, ``s = sigma / LSB``) the input ``y = u + s z``,
``z ~ N(0, 1)``, gives the code ``j`` with probability (the level sum)

    P(j) = Phi((u - j + 1/2) / s) - Phi((u - j - 1/2) / s),

the two ends taking the whole tails (clipping). The conditional mean and variance of
``Q`` follow as finite sums over the codes within 8.5 s of u (the rest carries less
than 1e-17 of the probability). Two channels whose noise is correlated (rho) have
correlated codes; writing each code as a sum of threshold indicators, their
covariance is a double sum over thresholds of

    P(z1 >= h, z2 >= k) - P(z1 >= h) P(z2 >= k) = sum_n rho^(n+1)/(n+1) psi_n(h) psi_n(k),

Mehler's expansion of the bivariate normal density integrated over the correlation
(the tetrachoric series), with ``psi_n = phi He_n / sqrt(n!)`` the normalised Hermite
functions. The series is separable, so the covariance of every pair of inputs on a grid
is one matrix product.

Where the noise dithers (s >= 1.5 and the noise covariance's smaller eigenvalue at
least 1.1 LSB^2) the Fourier form of the same statistics (the k-th harmonic of the
conditional mean error is damped by exp(-2 pi^2 k^2 s^2)) shows that the classical
results, mean u, variance s^2 + 1/12, covariance rho s1 s2, hold to better than 1e-18:
they are used there, unless the signal and noise reach the clipping levels.

Envelope estimates and any sample phases
----------------------------------------
An envelope estimate is a weighted sum of M samples, ``U_hat = sum_k w_k Q(U c_k + n_k)``
with the signal's value ``c_k`` at the sampling instant (the carrier phase) and the
demodulation weight ``w_k``; the per-sample noise is independent between samples.
Its conditional mean and variance are ``sum_k w_k mu(U c_k)`` and
``sum_k w_k^2 v(U c_k)``, and the covariance of the two channels' estimates is the sum
of the per-sample covariances. The idealised crest sampling of the simulator has
``c_k = +1, -1, +1, ...`` and ``w_k = c_k / M``; because the quantiser is odd
(away from clipping), its estimate has the mean mu(U) and the variance v(U)/M: the
quantiser's bias does not average down with M.

The worst case over the angle
-----------------------------
For an envelope amplitude A spanning many LSB, the fractional positions of U1 = A sin
alpha and U2 = A cos alpha between the levels wander over the whole unit square (the
torus) as alpha moves, thousands of times per turn, while the weights cos alpha,
sin alpha of the angle error change slowly. To first order in LSB/A the angle error is
``(cos alpha e1 - sin alpha e2) / A`` with the channels' estimate errors e1, e2, whose
mean-square matrix K (bias products plus covariance) depends on the fractional
positions only. Its largest value over every angle and every position on the torus is
``lambda_max(K)`` maximised over the torus, and so

    RMS error at any angle, at any amplitude A  <=  sqrt(max_torus lambda_max(K)) LSB / A.

This bound holds at every amplitude, so over [A_min, A_max] it is largest at A_min; it
costs the same whatever A/LSB is, and for A >> LSB some angle comes close to it (the
tests measure how close). :func:`torus_worst` finds the maximum on a grid graded at the
noise's scale near the thresholds, refined around the best points.

Other sampling schemes (sine demodulation)
------------------------------------------
With samples at different phases (``c_k`` not all +-1) the samples sit at different
fractional positions and the torus argument above does not apply as it stands. Write
the estimate's error as ``sum_k w_k e_k`` (per-sample errors e_k: bias eps_k plus noise
with covariance V_k) and, for a unit direction u, use Cauchy-Schwarz on the bias,
``(sum_k w_k u.eps_k)^2 <= W1 sum_k |w_k| (u.eps_k)^2`` with ``W1 = sum_k |w_k|``:

    lambda_max(K) <= W1 sum_k |w_k| T(|w_k| / W1),
    T(x) = max over the torus of lambda_max(eps eps^T + x V),

where T(x) is the crest torus maximum for M = 1/x. T is convex and increasing in x (a
maximum of functions linear in x), so its chord between two computed nodes bounds it
from above: :func:`phases_bound_nodes` reduces a scheme to a handful of nodes and
weights. The bound is exact for the crest scheme (one node), equals the classical
result where the noise dithers, and for a sine reference is at most W1/sqrt(2) LSB/A
(0.90 LSB/A for whole periods, W1 = 4/pi) against about 0.5 LSB/A reached near the
axes when the noise vanishes: conservative there by up to one bit, tight once the
noise approaches half an LSB.

Everything here is numpy only (no scipy), vectorised, and pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .stages.demodulator import (SchemeDistribution, crest_distribution, crest_phases, noise_gain,
                                 phases_distribution)

__all__ = [
    "ndtr",
    "quantiser_levels",
    "sample_moments",
    "sample_covariance",
    "crest_phases",
    "estimate_moments",
    "QuantisedError",
    "angle_error_quantised",
    "TorusWorst",
    "torus_worst",
    "classical_w",
    "is_classical",
    "worst_index",
    "torus_coefficient",
    "worst_case_rms",
    "worst_case",
    "Readout",
    "search_worst_angle",
    "CLASSICAL_SIGMA_LSB",
]

#: per-sample noise [LSB] from which the classical moments hold to better than 1e-18
#: (the first harmonic is damped by exp(-2 pi^2 1.5^2) = 5e-20)
CLASSICAL_SIGMA_LSB = 1.5
#: smallest eigenvalue of the per-sample noise covariance [LSB^2] from which the two
#: channels' quantisation errors are uncorrelated to better than 1e-18
#: (exp(-4 pi^2 1.1) = 1.3e-19)
_CLASSICAL_CROSS_LSB2 = 1.1
#: codes within this many noise standard deviations of the input are summed
_WINDOW_SIGMAS = 8.5
#: refuse windows wider than this many codes each side (noise of ~470 LSB at clipping)
_MAX_WINDOW = 4000
#: the torus search grid per channel: uniform positions, and positions graded at the
#: noise's scale around the threshold
_GRID_UNIFORM = 32
_GRID_GRADED = 25
#: the tetrachoric series is summed until rho^(n+1)/(n+1) < this
_SERIES_TOL = 1e-17

# ---------------------------------------------------------------------------------------
# The normal distribution function without scipy.
#
# erfcx(x) = exp(x^2) erfc(x) is smooth on [0, inf); with x = k (1 + t) / (1 - t) it is
# analytic in t on [-1, 1], so a Chebyshev interpolant converges geometrically. The
# coefficients are computed at import from math.erfc (41 evaluations, ~0.1 ms), not
# copied from anywhere; the tests pin the result against math.erfc to 2e-13 relative.
_ERFCX_K = 3.5
_ERFCX_DEG = 40


def _erfcx_scalar(x: float) -> float:
    if x < 26.0:
        return math.exp(x * x) * math.erfc(x)
    # asymptotic series, exact to double precision beyond x = 26
    y = 1.0 / (x * x)
    return (1.0 - 0.5 * y * (1.0 - 1.5 * y * (1.0 - 2.5 * y * (1.0 - 3.5 * y)))) / (x * math.sqrt(math.pi))


def _erfcx_coefficients() -> np.ndarray:
    """Chebyshev coefficients of erfcx(k (1 + t) / (1 - t)) on [-1, 1] (interpolation at
    the Chebyshev points of the first kind, by the discrete cosine sums)."""
    n = _ERFCX_DEG + 1
    theta = np.pi * (np.arange(n) + 0.5) / n
    x = _ERFCX_K * (1.0 + np.cos(theta)) / (1.0 - np.cos(theta))
    f = np.array([_erfcx_scalar(float(v)) for v in x])
    c = 2.0 / n * np.cos(np.outer(np.arange(n), theta)) @ f
    c[0] *= 0.5
    return c


_ERFCX_C = _erfcx_coefficients()


def _erfcx_nonneg(x: np.ndarray) -> np.ndarray:
    """exp(x^2) erfc(x) for x >= 0 (also +inf -> 0), by Clenshaw's recurrence."""
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(np.isinf(x), 1.0, (x - _ERFCX_K) / (x + _ERFCX_K))
    b1 = np.zeros_like(t)
    b2 = np.zeros_like(t)
    t2 = 2.0 * t
    for ck in _ERFCX_C[:0:-1]:
        b1, b2 = ck + t2 * b1 - b2, b1
    return _ERFCX_C[0] + t * b1 - b2


#: below this many values math.erfc element by element is faster than the vectorised
#: Chebyshev form (one call instead of ~120 small array operations)
_SMALL = 20_000
_ERFC = np.frompyfunc(math.erfc, 1, 1)


def _ndtr_tail(x, size=None):
    """Phi(-|x|), the smaller tail (0 at +-inf); ``size``: the batch's size that chooses
    the method (default ``x.size``: math.erfc below :data:`_SMALL`, else the interpolant)."""
    a = np.abs(np.asarray(x, dtype=float)) / math.sqrt(2.0)
    if (a.size if size is None else size) < _SMALL:
        return 0.5 * np.asarray(_ERFC(a), dtype=float)
    with np.errstate(under="ignore", over="ignore", invalid="ignore"):
        tail = 0.5 * np.exp(-a * a) * _erfcx_nonneg(a)
    return np.where(np.isinf(a), 0.0, tail)


def ndtr(x):
    """Standard normal distribution function Phi(x), numpy only. [-]

    Relative accuracy about 2e-13 over the whole real line (tails included down to
    the smallest double); ``ndtr(-inf) = 0``, ``ndtr(inf) = 1``.
    """
    x = np.asarray(x, dtype=float)
    tail = _ndtr_tail(x)
    return np.where(x < 0, tail, 1.0 - tail)


def _phi(x):
    return np.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


# ---------------------------------------------------------------------------------------
# One sample through the quantiser


def quantiser_levels(bits, enob_loss=0.0):
    """Lowest and highest code of the bipolar mid-tread quantiser of N - enob_loss bits.

    Returns
    -------
    cmin, cmax : float
        ``-floor(2^N_eff / 2)`` and ``ceil(2^N_eff / 2) - 1`` (the simulator's). [code]
    """
    levels = 2.0 ** (np.asarray(bits, dtype=float) - enob_loss)
    return -np.floor(levels / 2.0), np.ceil(levels / 2.0) - 1.0


def _window(s, clipped_reach=False):
    smax = float(np.max(s)) if np.size(s) else 0.0
    half = int(math.ceil(_WINDOW_SIGMAS * smax)) + 1
    if half > _MAX_WINDOW:
        raise ValueError(f"per-sample noise of {smax:.4g} LSB reaching the clipping levels: more than the "
                         f"exact quantiser model sums ({_MAX_WINDOW} codes each side)")
    return half


def _level_sums(u, s, cmin, cmax, *, window=0, rows=None):
    """Mean and variance [code, code^2] of clip(rint(u + s z)) by the level sum.

    ``u``, ``s``, ``cmin``, ``cmax`` broadcast; s > 0 where used (s = 0 handled by the
    caller). Codes within the window around j0 = clip(rint(u)) are summed, centred on
    j0 so the variance keeps its digits at large u.
    """
    u, s, cmin, cmax = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (u, s, cmin, cmax)))
    half = max(_window(s), window)
    j0 = np.clip(np.rint(u), cmin, cmax)
    d = np.arange(-half, half + 2, dtype=float)               # thresholds below codes j0-half .. j0+half+1
    j = j0[..., None] + d                                     # the code whose lower threshold is j - 1/2
    off = (u - j0)[..., None] - d + 0.5                       # u - (j - 1/2), in LSB
    with np.errstate(divide="ignore", invalid="ignore"):
        h = off / s[..., None]
    # a chunk of a batch takes the batch's method (``rows``: the batch's rows here)
    tail = _ndtr_tail(h, None if rows is None else rows * h.shape[-1])   # Phi(-|h|)
    p = np.where(h < 0, tail, 1.0 - tail)                     # P(y >= j - 1/2) = Phi(h)
    q = np.where(h < 0, 1.0 - tail, tail)                     # P(y <  j - 1/2) = Phi(-h)
    below = j <= cmin[..., None]                              # no threshold: always above
    above = j > cmax[..., None]                               # no threshold: never above
    p = np.where(below, 1.0, np.where(above, 0.0, p))
    q = np.where(below, 0.0, np.where(above, 1.0, q))
    # P(code = j) = p_j - p_{j+1} = q_{j+1} - q_j; take the pair of small numbers
    upper = (off[..., :-1] <= 0.0)                            # threshold j - 1/2 at or above u
    prob = np.where(upper, p[..., :-1] - p[..., 1:], q[..., 1:] - q[..., :-1])
    dc = d[:-1]
    mean_d = np.einsum("...i,i->...", prob, dc)
    m2 = np.einsum("...i,i->...", prob, dc * dc)
    return j0 + mean_d, np.maximum(m2 - mean_d * mean_d, 0.0)


def _reaches_clipping(u, s, cmin, cmax):
    reach = _WINDOW_SIGMAS * s + 1.0
    return (u + reach > cmax + 0.5) | (u - reach < cmin - 0.5)


def sample_moments(u, s, cmin=-np.inf, cmax=np.inf, *, window=0, rows=None):
    """Conditional mean and variance of one quantised sample, Q(u + s z) / LSB.

    Parameters
    ----------
    u : array_like
        Noiseless input. [LSB]
    s : array_like
        Standard deviation of the Gaussian noise added before the quantiser, >= 0. [LSB]
    cmin, cmax : array_like
        Lowest and highest output code (clipping); infinite for an ideal quantiser.
        [code]
    window : int
        Codes summed each side of the input, at least (default: as the largest noise
        needs). A chunk of a batch passes the whole batch's window, so that its results
        equal the batch's. [code]
    rows : int, optional
        The whole batch's number of inputs that need the level sums, for a chunk of it
        (the normal distribution's method is chosen by the batch's size). [-]

    Returns
    -------
    mean : ndarray
        E[Q] / LSB. [LSB]
    var : ndarray
        Var[Q] / LSB^2, the analog noise included. [LSB^2]

    Notes
    -----
    s = 0 is the deterministic rounding (half to even, as numpy's rint). Where
    s >= :data:`CLASSICAL_SIGMA_LSB` and the noise cannot reach the clipping levels the
    classical mean u and variance s^2 + 1/12 are returned (exact to 1e-18).
    """
    u, s, cmin, cmax = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (u, s, cmin, cmax)))
    if np.any(s < 0) or not np.all(np.isfinite(s)):
        raise ValueError("the noise standard deviation must be finite and >= 0")
    mean = np.empty(u.shape)
    var = np.empty(u.shape)
    zero = s == 0
    mean[zero] = np.clip(np.rint(u[zero]), cmin[zero], cmax[zero])
    var[zero] = 0.0
    classical = (s >= CLASSICAL_SIGMA_LSB) & ~_reaches_clipping(u, s, cmin, cmax)
    mean[classical] = u[classical]
    var[classical] = s[classical] ** 2 + 1.0 / 12.0
    rest = ~(zero | classical)
    if np.any(rest):
        mean[rest], var[rest] = _level_sums(u[rest], s[rest], cmin[rest], cmax[rest], window=window, rows=rows)
    return mean, var


def _hermite_sums(u, s, cmin, cmax, nterms, *, window=0):
    """Psi_n = sum over the thresholds near u of psi_n((t - u) / s), n < nterms.

    Shape ``u.shape + (nterms,)``; ``psi_n = phi He_n / sqrt(n!)`` by the stable
    recurrence psi_{n+1} = (h psi_n - sqrt(n) psi_{n-1}) / sqrt(n + 1).
    """
    half = max(_window(s), window)
    j0 = np.clip(np.rint(u), cmin, cmax)
    d = np.arange(-half + 1, half + 1, dtype=float)           # thresholds j - 1/2, j = j0 + d
    j = j0[..., None] + d
    real = (j >= cmin[..., None] + 1.0) & (j <= cmax[..., None])
    h = ((d - 0.5)[None, :] - (u - j0)[..., None]) / s[..., None]     # (t - u) / s
    h = np.where(real, h, np.inf)
    with np.errstate(under="ignore", invalid="ignore"):
        prev = np.zeros_like(h)
        cur = np.where(real, _phi(np.where(real, h, 0.0)), 0.0)
        out = np.empty(u.shape + (nterms,))
        hh = np.where(real, h, 0.0)
        for n in range(nterms):
            out[..., n] = cur.sum(axis=-1)
            nxt = (hh * cur - math.sqrt(n) * prev) / math.sqrt(n + 1.0)
            prev, cur = cur, nxt
    return out


def _series_terms(rho: float) -> int:
    r = abs(rho)
    if r == 0.0:
        return 0
    n = 1
    while r ** (n + 1) / (n + 1) >= _SERIES_TOL:
        n += 1
        if n > 200_000:
            raise ValueError(f"correlation {rho:g} is too close to +-1 for the exact quantiser model "
                             "(its covariance series would need more than 200000 terms)")
    return n


def _series_weights(rho: float, nterms: int) -> np.ndarray:
    n = np.arange(nterms, dtype=float)
    return rho ** (n + 1.0) / (n + 1.0)


def _cross_classical(s1, s2, rho):
    """Where the two channels' quantisation errors are uncorrelated to 1e-18."""
    a, b, c = s1 * s1, s2 * s2, rho * s1 * s2
    lam_min = 0.5 * (a + b) - np.sqrt(0.25 * (a - b) ** 2 + c * c)
    return (s1 >= CLASSICAL_SIGMA_LSB) & (s2 >= CLASSICAL_SIGMA_LSB) & (lam_min >= _CLASSICAL_CROSS_LSB2)


def sample_covariance(u1, u2, s1, s2, rho, *, cmin=-np.inf, cmax=np.inf):
    """Covariance of two quantised samples whose noises are correlated. [LSB^2]

    Cov[Q(u1 + s1 z1), Q(u2 + s2 z2)] / LSB^2 with corr(z1, z2) = rho (a scalar), both
    quantisers alike (``cmin``, ``cmax``) and otherwise independent: the analog
    covariance rho s1 s2 where the noise dithers, and in general the tetrachoric
    double sum over the thresholds of both channels (module notes).
    """
    u1, u2, s1, s2, cmin, cmax = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (u1, u2, s1, s2, cmin, cmax)))
    rho = float(rho)
    out = np.zeros(u1.shape)
    if rho == 0.0:
        return out
    classical = _cross_classical(s1, s2, rho) & ~_reaches_clipping(u1, s1, cmin, cmax) \
        & ~_reaches_clipping(u2, s2, cmin, cmax)
    out[classical] = rho * s1[classical] * s2[classical]
    rest = ~classical & (s1 > 0) & (s2 > 0)
    if np.any(rest):
        nterms = _series_terms(rho)
        w = _series_weights(rho, nterms)
        h1 = _hermite_sums(u1[rest], s1[rest], cmin[rest], cmax[rest], nterms)
        h2 = _hermite_sums(u2[rest], s2[rest], cmin[rest], cmax[rest], nterms)
        out[rest] = np.einsum("pn,n,pn->p", h1, w, h2)
    return out


# ---------------------------------------------------------------------------------------
# Envelope estimates


def estimate_moments(u1, u2, s1, s2, rho, *, cmin=-np.inf, cmax=np.inf, phases=None):
    """Conditional mean and covariance of the two channels' envelope estimates.

    ``U_hat_i = sum_k w_k Q(U_i c_k + n_ik)`` with per-sample noise of std ``s_i``,
    correlated ``rho`` between the channels at each instant and independent between
    instants (all in LSB).

    Parameters
    ----------
    u1, u2 : array_like
        Noiseless envelopes. [LSB]
    s1, s2 : array_like
        Per-sample noise standard deviations. [LSB]
    rho : float
        Per-sample noise correlation between the channels. [-]
    cmin, cmax : array_like
        Output code range (clipping). [code]
    phases : (c, w) or None
        Signal values at the sampling instants and demodulation weights
        (:func:`crest_phases`); None is one crest sample (M = 1).

    Returns
    -------
    mean1, mean2 : ndarray
        E[U_hat]. [LSB]
    var1, var2, cov : ndarray
        Variances and covariance of the estimates. [LSB^2]
    """
    c, w = (np.ones(1), np.ones(1)) if phases is None else (np.asarray(phases[0], float), np.asarray(phases[1], float))
    u1, u2, s1, s2, cmin, cmax = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (u1, u2, s1, s2, cmin, cmax)))
    # the quantiser is odd away from clipping, so samples of equal |c_k| give equal
    # statistics up to sign: group the instants by c_k to sum each distinct value once
    vals, inv = np.unique(c, return_inverse=True)
    inv = np.ravel(inv)
    # the weights' sums per distinct value in one pass (not a pass over all M per value)
    sws = np.bincount(inv, weights=w, minlength=vals.size)
    sw2s = np.bincount(inv, weights=w * w, minlength=vals.size)
    m1 = np.zeros(u1.shape); m2 = np.zeros(u1.shape)
    v1 = np.zeros(u1.shape); v2 = np.zeros(u1.shape); cv = np.zeros(u1.shape)
    for ck, sw, sw2 in zip(vals, sws, sw2s):
        a1, b1 = sample_moments(u1 * ck, s1, cmin, cmax)
        a2, b2 = sample_moments(u2 * ck, s2, cmin, cmax)
        m1 += sw * a1
        m2 += sw * a2
        v1 += sw2 * b1
        v2 += sw2 * b2
        cv += sw2 * sample_covariance(u1 * ck, u2 * ck, s1, s2, rho, cmin=cmin, cmax=cmax)
    return m1, m2, v1, v2, cv


def _estimate_mean_var(u, s, cmin, cmax, phases):
    """Mean and variance of one channel's envelope estimate, as :func:`estimate_moments`
    gives ``mean1`` and ``var1`` (the same sums in the same order), without the other
    channel and the covariance that a single clipped channel does not need. [LSB, LSB^2]"""
    c, w = np.asarray(phases[0], float), np.asarray(phases[1], float)
    u, s, cmin, cmax = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (u, s, cmin, cmax)))
    vals, inv = np.unique(c, return_inverse=True)
    inv = np.ravel(inv)
    sws = np.bincount(inv, weights=w, minlength=vals.size)
    sw2s = np.bincount(inv, weights=w * w, minlength=vals.size)
    m1 = np.zeros(u.shape)
    v1 = np.zeros(u.shape)
    for ck, sw, sw2 in zip(vals, sws, sw2s):
        a1, b1 = sample_moments(u * ck, s, cmin, cmax)
        m1 += sw * a1
        v1 += sw2 * b1
    return m1, v1


@dataclass(frozen=True)
class QuantisedError:
    """Angle error of the read-out through the real quantiser, at given angles.

    Attributes
    ----------
    mean_rad : ndarray
        Deterministic error, atan2 of the estimates' conditional means less the true
        angle, wrapped. [rad]
    std_rad : ndarray
        Standard deviation of the error (first order in the estimate noise). [rad]
    rms_rad : ndarray
        sqrt(mean^2 + std^2). [rad]
    """

    mean_rad: np.ndarray
    std_rad: np.ndarray
    rms_rad: np.ndarray


def _scheme_noise(lsb, phases, samples_per_estimate, noise_v, sample_noise_v):
    """The sampling scheme (crest of M by default) and the per-sample analog noise in LSB.

    ``noise_v`` is the estimate's noise (divided by sqrt(g), the scheme's noise gain) or
    ``sample_noise_v`` the per-sample noise (exactly one is given). [LSB]
    """
    if phases is None:
        m = 1 if samples_per_estimate is None else int(samples_per_estimate)
        phases = crest_phases(m)
        if sample_noise_v is None:
            sp = float(noise_v) * math.sqrt(m) / lsb         # noise_v / sqrt(g), g = 1/M
    else:
        phases = (np.asarray(phases[0], dtype=float), np.asarray(phases[1], dtype=float))
        if samples_per_estimate is not None and int(samples_per_estimate) != phases[0].size:
            raise ValueError(f"samples_per_estimate = {samples_per_estimate} differs from the "
                             f"{phases[0].size} samples of phases")
        if sample_noise_v is None:
            sp = float(noise_v) / math.sqrt(noise_gain(phases)) / lsb
    if sample_noise_v is not None:
        sp = float(sample_noise_v) / lsb
    return phases, sp


def _with_adc_noise(sp, d, channel_noise_ratio, correlation):
    """Per-sample noise of the two channels [LSB] and their correlation: analog sp (c sp,
    correlated r) joined by the ADC noise d [LSB], independent per channel."""
    if not (sp >= 0 and math.isfinite(sp) and d >= 0 and math.isfinite(d)):
        raise ValueError("the noise standard deviations must be finite and >= 0")
    s1, s2, rho = sp, channel_noise_ratio * sp, float(correlation)
    if d > 0:
        t1, t2 = math.hypot(s1, d), math.hypot(s2, d)
        s1, s2, rho = t1, t2, rho * s1 * s2 / (t1 * t2)
    return s1, s2, rho


def angle_error_quantised(amplitude_v, alpha_rad, *, noise_v=None, correlation, channel_noise_ratio=1.0,
                          adc_bits, full_scale_v, enob_loss=0.0, samples_per_estimate=None, phases=None,
                          sample_noise_v=None, adc_noise_v=0.0):
    """Angle error through the real N-bit quantiser at given amplitudes and angles.

    Parameters
    ----------
    amplitude_v, alpha_rad : array_like
        Envelope amplitude at the ADC input [V] and true electrical angle [rad]
        (broadcast).
    noise_v : float, optional
        Analog noise of channel 1's envelope estimate (the tool's noise floor); the
        per-sample noise is ``noise_v / sqrt(g)`` with the scheme's noise gain
        ``g = sum_k w_k^2`` (:func:`gyrocalc.stages.demodulator.noise_gain`), ``noise_v sqrt(M)``
        for the crest scheme. Give exactly one of ``noise_v`` and ``sample_noise_v``.
        [V]
    correlation, channel_noise_ratio : float
        r and c = s2/s1 of the analog noise. [-]
    adc_bits, full_scale_v, enob_loss, samples_per_estimate
        The ADC: N [bit], FS [V] (bipolar), bits lost [bit], M [-] (default 1, or the
        length of ``phases``; a different value is an error).
    phases : (c, w), optional
        Sampling scheme (:func:`crest_phases` of M by default); any carrier phase is
        in it.
    sample_noise_v : float, optional
        Per-sample analog noise of channel 1 instead of ``noise_v`` (channel 2: c
        times it). [V]
    adc_noise_v : float, optional
        Per-sample Gaussian ADC noise before the quantiser, independent between the
        channels and the samples (default 0). [V]

    Returns
    -------
    QuantisedError

    Notes
    -----
    The conditional means of the estimates give the deterministic error exactly
    (atan2 of them); the random part is propagated to first order (the relative error
    is of the order of the estimate noise over A, as for seed eq. (13)). The ADC
    noise ``d`` joins the analog noise ``s_i`` as one Gaussian per sample:
    ``sqrt(s_i^2 + d^2)``, correlation ``r s1 s2 / sqrt((s1^2 + d^2)(s2^2 + d^2))``.
    """
    if (noise_v is None) == (sample_noise_v is None):
        raise ValueError("give exactly one of noise_v (the estimate's analog noise) and sample_noise_v "
                         "(the per-sample analog noise)")
    lsb = 2.0 * float(full_scale_v) / 2.0 ** (adc_bits - enob_loss)
    phases, sp = _scheme_noise(lsb, phases, samples_per_estimate, noise_v, sample_noise_v)
    s1, s2, rho = _with_adc_noise(sp, float(adc_noise_v) / lsb, channel_noise_ratio, correlation)
    cmin, cmax = quantiser_levels(adc_bits, enob_loss)
    a = np.asarray(amplitude_v, dtype=float)
    alpha = np.asarray(alpha_rad, dtype=float)
    u1, u2 = a * np.sin(alpha) / lsb, a * np.cos(alpha) / lsb
    mu1, mu2, v1, v2, cv = estimate_moments(u1, u2, s1, s2, rho, cmin=cmin, cmax=cmax, phases=phases)
    from ._angles import wrap_angle

    mean = np.asarray(wrap_angle(np.arctan2(mu1, mu2) - alpha))
    r2 = mu1 * mu1 + mu2 * mu2
    g1, g2 = mu2 / r2, -mu1 / r2                       # d atan2(U1, U2) / dU at the means
    var = np.maximum(g1 * g1 * v1 + g2 * g2 * v2 + 2.0 * g1 * g2 * cv, 0.0)
    std = np.sqrt(var)
    return QuantisedError(mean, std, np.sqrt(mean * mean + var))


# ---------------------------------------------------------------------------------------
# The worst case over the torus of fractional positions


@dataclass(frozen=True)
class TorusWorst:
    """Result of :func:`torus_worst` (arrays over the batch of noise levels).

    Attributes
    ----------
    w : ndarray
        sqrt(max over the torus of lambda_max(K)): the worst-case RMS angle error is at
        most ``w * LSB / A`` at every angle and amplitude A. [LSB]
    phi1, phi2 : ndarray
        Fractional positions (in [-1/2, 1/2)) of U1, U2 where the maximum lies. [LSB]
    alpha_rad : ndarray
        The angle in [0, pi) whose error direction attains lambda_max there. [rad]
    bias_w : ndarray
        The deterministic part's share: sqrt of (w_a . b)^2 at the maximum. [LSB]
    """

    w: np.ndarray
    phi1: np.ndarray
    phi2: np.ndarray
    alpha_rad: np.ndarray
    bias_w: np.ndarray


@dataclass(frozen=True)
class _PerSample:
    """Per-sample noise of the two channels at the quantiser [LSB] and their correlation [-]."""

    s1: np.ndarray
    s2: np.ndarray
    rho: np.ndarray


def _channel_on_grid(phi, s, m, nterms, need, *, windows=(0, 0, None)):
    """b, v/M and the Hermite sums of one channel at positions phi (batch, G). [LSB]

    The Hermite sums (for the cross-covariance) only for the batch rows in ``need``;
    ``windows``: the least windows of the level and the Hermite sums [code], and the
    whole batch's points that need the level sums (None: this batch is whole).
    """
    rows = None if windows[2] is None else windows[2] * phi.shape[1]
    mean, var = sample_moments(phi, s[:, None], window=windows[0], rows=rows)
    b = mean - phi
    hs = None
    if nterms and np.any(need):
        hs = np.zeros(phi.shape + (nterms,))
        rows = phi[need]
        big = np.full(rows.size, np.inf)
        hs[need] = _hermite_sums(rows.ravel(), np.broadcast_to(s[need][:, None], rows.shape).ravel(), -big, big,
                                 nterms, window=windows[1]).reshape(rows.shape + (nterms,))
    return b, var / m[:, None], hs


def _lambda_max(ch1, ch2, wts, m, ps: _PerSample):
    """lambda_max(K) on the tensor grid (batch, G1, G2), and K's parts there.

    ``ch1``, ``ch2``: each channel's (b, v/M, Hermite sums) of :func:`_channel_on_grid`;
    ``wts`` the series weights, ``m`` M and ``ps`` the per-sample noise of the batch.
    """
    (b1, v1, h1), (b2, v2, h2) = ch1, ch2
    s1, s2, rho = ps.s1, ps.s2, ps.rho
    k11 = (b1 * b1 + v1)[:, :, None]
    k22 = (b2 * b2 + v2)[:, None, :]
    k12 = b1[:, :, None] * b2[:, None, :]
    if h1 is not None:
        k12 = k12 + np.einsum("bin,bn,bjn->bij", h1, wts, h2) / m[:, None, None]
    # where the noise dithers both channels the covariance is rho s1 s2 exactly
    cls = _cross_classical(s1, s2, rho) & (rho != 0)
    if np.any(cls):
        k12 = k12 + np.where(cls, rho * s1 * s2 / m, 0.0)[:, None, None]
    half_tr = 0.5 * (k11 + k22)
    lam = half_tr + np.sqrt(0.25 * (k11 - k22) ** 2 + k12 * k12)
    return lam, k11, k22, k12


def classical_w(s1, s2, rho, m):
    """The classical coefficient: sqrt(lambda_max(S + I/12) / M) with S the per-sample noise. [LSB]"""
    a, b, c = s1 * s1, s2 * s2, rho * s1 * s2
    return np.sqrt((1.0 / 12.0 + 0.5 * (a + b) + np.sqrt(0.25 * (a - b) ** 2 + c * c)) / m)


def is_classical(s1, s2, rho):
    """Where the classical moments hold to 1e-18 for an unclipped quantiser."""
    s1, s2 = np.asarray(s1, dtype=float), np.asarray(s2, dtype=float)
    rho = np.asarray(rho, dtype=float)
    cross = (rho == 0) | _cross_classical(s1, s2, rho)
    return (s1 >= CLASSICAL_SIGMA_LSB) & (s2 >= CLASSICAL_SIGMA_LSB) & cross


def torus_worst(s1, s2=None, correlation=0.0, samples_per_estimate=1, *, coarse=False) -> TorusWorst:
    """Largest RMS angle-error coefficient over every angle and fractional position.

    Parameters
    ----------
    s1 : array_like
        Per-sample analog noise of channel 1 (1-D batch, or scalar). [LSB]
    s2 : array_like, optional
        Per-sample analog noise of channel 2; default ``s1``. [LSB]
    correlation : array_like
        Per-sample noise correlation r between the channels. [-]
    samples_per_estimate : array_like
        M of the crest scheme (the bias stays, the variance is divided by M). [-]
    coarse : bool
        A quick search (about a third of the grid, two refinement rounds): a lower
        bound on ``w`` good to ~1 %, for screening candidates.

    Returns
    -------
    TorusWorst
        ``w`` such that the worst-case RMS angle error is at most ``w LSB / A`` (to
        first order in LSB/A) at every angle and amplitude, for an unclipped quantiser.

    Notes
    -----
    The search: a grid of 40 uniform positions plus 29 graded at the noise's scale
    around the threshold (where the bias and the code-flip variance change fastest)
    in each channel, the tensor product evaluated at once, then four rounds of a 9 x 9
    grid refined around the three best points, each round 4 times finer. The tests
    compare it with brute-force grids of 1200 x 1200 and more.
    """
    s1 = np.atleast_1d(np.asarray(s1, dtype=float))
    s2 = s1 if s2 is None else np.asarray(s2, dtype=float)
    s1, s2, rho, m = (np.ascontiguousarray(a, dtype=float) for a in
                      np.broadcast_arrays(s1, s2, np.asarray(correlation, dtype=float),
                                          np.asarray(samples_per_estimate, dtype=float)))
    if s1.ndim != 1:
        s1, s2, rho, m = (a.ravel() for a in (s1, s2, rho, m))
    rmax = float(np.max(np.abs(rho))) if rho.size else 0.0
    nterms = _series_terms(rmax) if rmax > 0 else 0
    # points that repeat (a noiseless design at every floor of a sweep) are searched once
    rows = np.stack([s1, s2, rho, m], axis=1)
    uniq, inverse = np.unique(rows, axis=0, return_inverse=True)
    if uniq.shape[0] < s1.size:
        tw = _torus_worst_chunked(*(np.ascontiguousarray(uniq[:, k]) for k in range(4)), _TorusSearch(nterms, coarse))
        inverse = np.ravel(inverse)
        return TorusWorst(*(getattr(tw, f.name)[inverse] for f in fields(TorusWorst)))
    return _torus_worst_chunked(s1, s2, rho, m, _TorusSearch(nterms, coarse))


@dataclass(frozen=True)
class _TorusSearch:
    """How a batch of the torus search runs: ``nterms`` series terms, the quick search
    (``coarse``), and at least ``windows`` codes in each channel's level and Hermite sums
    (see :func:`_channel_on_grid`)."""

    nterms: int
    coarse: bool
    windows: tuple = ((0, 0, None), (0, 0, None))

    @property
    def grid(self) -> tuple:
        """Uniform and graded positions per channel, and refinement rounds."""
        return (16, 13, 2) if self.coarse else (_GRID_UNIFORM, _GRID_GRADED, 4)


def _torus_worst_chunked(s1, s2, rho, m, search: _TorusSearch):
    """:func:`torus_worst` of 1-D arrays, in chunks whose arrays stay within TORUS_CHUNK_BYTES.

    The search holds a few (points, G, G) grids and (points, G, nterms) Hermite sums;
    every chunk takes the series length and the sums' windows of the whole batch (the
    results do not depend on the chunking).
    """
    nterms = search.nterms
    chunk = torus_chunk_points(s1, s2, nterms, coarse=search.coarse)
    if s1.size > chunk:
        # the windows of the level and Hermite sums the whole batch would take
        need = (rho != 0) & (s1 > 0) & (s2 > 0) & ~_cross_classical(s1, s2, rho)
        part = _TorusSearch(nterms, search.coarse, (_batch_windows(s1, need, nterms), _batch_windows(s2, need, nterms)))
        parts = [_torus_worst_batch(s1[i:i + chunk], s2[i:i + chunk], rho[i:i + chunk], m[i:i + chunk], part)
                 for i in range(0, s1.size, chunk)]
        return TorusWorst(*(np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(TorusWorst)))
    return _torus_worst_batch(s1, s2, rho, m, search)


def _batch_windows(s, need, nterms) -> tuple:
    """The least windows of one channel's level and Hermite sums over a whole batch, and
    how many of its points need the level sums."""
    level = s[(s > 0) & (s < CLASSICAL_SIGMA_LSB)]
    return (_window(level) if level.size else 0, _window(s[need]) if nterms and need.any() else 0, level.size)


#: working memory of one chunk of the torus search (its largest arrays) [bytes]
TORUS_CHUNK_BYTES = 64 * 1024 * 1024


def torus_chunk_points(s1, s2, nterms, *, coarse=False):
    """Points per chunk of :func:`torus_worst`: its arrays within :data:`TORUS_CHUNK_BYTES`.

    Per point the search holds about a dozen (G, G) grids (G positions per channel), the
    Hermite sums of both channels (G x ``nterms``) and the level sums' windows (G x
    2 x 8.5 s codes). [-]
    """
    g = (16 + 13) if coarse else (_GRID_UNIFORM + _GRID_GRADED)
    smax = float(np.max(np.maximum(s1, s2))) if np.size(s1) else 0.0
    half = _WINDOW_SIGMAS * min(smax, float(_MAX_WINDOW)) + 2.0
    per_point = 8.0 * (12 * g * g + 6 * g * nterms + 8 * g * 2 * half + 4 * 81 * 3)
    return max(1, int(TORUS_CHUNK_BYTES // per_point))


def _torus_worst_batch(s1, s2, rho, m, search: _TorusSearch):
    """:func:`torus_worst` for one chunk of points (1-D arrays), as ``search`` says.

    A tensor grid in each channel, then rounds of refinement around the three best
    points (:func:`_refine_torus`), then the worst direction at the best
    (:func:`_worst_direction`).
    """
    k = _TorusGrid.of(_PerSample(s1, s2, rho), m, search)
    n_uniform, n_graded, rounds = search.grid
    p1, p2 = _torus_grid(s1, n_uniform, n_graded), _torus_grid(s2, n_uniform, n_graded)
    best1, best2 = _refine_torus(k, p1, p2, rounds)
    return _worst_direction(k, best1, best2)


def _torus_grid(sc, n_uniform, n_graded):
    """Positions (batch, G) of one channel: uniform, plus graded at the noise's scale
    around the threshold (where the bias and the code-flip variance change fastest). [LSB]"""
    base = np.linspace(-0.5, 0.5, n_uniform, endpoint=False)
    t = np.linspace(-7.0, 7.0, n_graded)
    graded = 0.5 - np.minimum(sc, 0.5)[:, None] * t[None, :]
    graded = (graded + 0.5) % 1.0 - 0.5
    return np.concatenate([np.broadcast_to(base, (sc.size, base.size)), graded], axis=1)


@dataclass(frozen=True)
class _TorusGrid:
    """One batch of the torus search: its points and the series they need."""

    ps: _PerSample
    m: np.ndarray
    search: _TorusSearch
    need: np.ndarray
    wts: object

    @classmethod
    def of(cls, ps: _PerSample, m, search: _TorusSearch) -> "_TorusGrid":
        s1, s2, rho = ps.s1, ps.s2, ps.rho
        if search.nterms:
            n = np.arange(search.nterms, dtype=float)
            with np.errstate(under="ignore"):
                wts = rho[:, None] ** (n + 1.0) / (n + 1.0)
        else:
            wts = None
        need = (rho != 0) & (s1 > 0) & (s2 > 0) & ~_cross_classical(s1, s2, rho)
        return cls(ps, m, search, need, wts)

    def evaluate(self, p1, p2, idx):
        """lambda_max(K) at positions (rows, G1) x (rows, G2) of the points ``idx``, and K's parts."""
        ps, m, nterms = self.ps, self.m, self.search.nterms
        # the whole batch's rows that need the level sums: its points times rows per point
        win = [(w[0], w[1], None if w[2] is None else w[2] * (idx.size // ps.s1.size)) for w in self.search.windows]
        ch1 = _channel_on_grid(p1, ps.s1[idx], m[idx], nterms, self.need[idx], windows=win[0])
        ch2 = _channel_on_grid(p2, ps.s2[idx], m[idx], nterms, self.need[idx], windows=win[1])
        lam, k11, k22, k12 = _lambda_max(ch1, ch2, None if self.wts is None else self.wts[idx], m[idx],
                                         _PerSample(ps.s1[idx], ps.s2[idx], ps.rho[idx]))
        return lam, (ch1[0], ch2[0], k11, k22, k12)


def _refine_torus(k: _TorusGrid, p1, p2, rounds):
    """The largest lambda_max: the grid's three best points refined ``rounds`` times on a
    9 x 9 grid, each round 4 times finer. Returns the positions of the best. [LSB]"""
    s1, s2 = k.ps.s1, k.ps.s2
    n_uniform, n_graded, _ = k.search.grid
    nb = s1.size
    every = np.arange(nb)
    lam, _ = k.evaluate(p1, p2, every)
    g2 = lam.shape[2]
    flat = lam.reshape(nb, -1)
    ncand = 3
    top = np.argsort(flat, axis=1)[:, -ncand:]                       # the three best points
    c1 = np.take_along_axis(p1, top // g2, axis=1).ravel()
    c2 = np.take_along_axis(p2, top % g2, axis=1).ravel()
    # local spacing: the graded grid's step near the threshold, else the uniform step
    step1 = np.repeat(np.minimum(1.0 / n_uniform, 14.0 / (n_graded - 1) * np.minimum(s1, 0.5)), ncand)
    step2 = np.repeat(np.minimum(1.0 / n_uniform, 14.0 / (n_graded - 1) * np.minimum(s2, 0.5)), ncand)
    idx = np.repeat(every, ncand)
    cand_lam = np.take_along_axis(flat, top, axis=1).ravel()
    off = np.linspace(-1.0, 1.0, 9)
    rows = np.arange(nb * ncand)
    for _ in range(rounds):
        q1 = (c1[:, None] + step1[:, None] * off + 0.5) % 1.0 - 0.5
        q2 = (c2[:, None] + step2[:, None] * off + 0.5) % 1.0 - 0.5
        lam_l, _ = k.evaluate(q1, q2, idx)
        fl = lam_l.reshape(nb * ncand, -1)
        i = fl.argmax(axis=1)
        better = fl[rows, i] > cand_lam
        c1 = np.where(better, q1[rows, i // 9], c1)
        c2 = np.where(better, q2[rows, i % 9], c2)
        cand_lam = np.maximum(cand_lam, fl[rows, i])
        step1 = step1 / 4.0
        step2 = step2 / 4.0
    pick = cand_lam.reshape(nb, ncand).argmax(axis=1) + ncand * every
    return c1[pick], c2[pick]


def _worst_direction(k: _TorusGrid, best1, best2) -> TorusWorst:
    """The maximum at the best positions, the angle of its error direction (the
    eigenvector of K) and the deterministic part's share there."""
    every = np.arange(k.ps.s1.size)
    lam, (b1, b2, k11, k22, k12) = k.evaluate(best1[:, None], best2[:, None], every)
    lam, k11, k22, k12 = lam[:, 0, 0], k11[:, 0, 0], k22[:, 0, 0], k12[:, 0, 0]
    b1, b2 = b1[:, 0], b2[:, 0]
    # eigenvector (x, y) of [[k11, k12], [k12, k22]] for lam; the error is (cos a e1 - sin a e2)
    x = np.where(np.abs(k12) > 0, k12, np.where(k11 >= k22, 1.0, 0.0))
    y = np.where(np.abs(k12) > 0, lam - k11, np.where(k11 >= k22, 0.0, 1.0))
    alpha = np.arctan2(-y, x) % np.pi
    bias = np.abs(np.cos(alpha) * b1 - np.sin(alpha) * b2)
    return TorusWorst(np.sqrt(lam), best1, best2, alpha, bias)


# ---------------------------------------------------------------------------------------
# The worst case of a read-out over [A_min, A_max] and every angle


#: node spacing of the chord bound in x = |w_k| / W1 (factor between nodes), and how
#: many nodes below the largest before the last node at x = 0
_CHORD_FACTOR = 2.0
_CHORD_NODES = 7


def phases_bound_nodes(phases):
    """Reduce a sampling scheme to nodes and weights of the chord bound.

    For weights ``w_k`` (``W1 = sum |w_k|``, ``x_k = |w_k| / W1``) the worst-case
    coefficient satisfies ``w^2 <= W1 sum_k |w_k| T(x_k) <= sum_j a_j T(x_j)``, with the
    chord of the convex T between the nodes ``x_j`` bracketing each ``x_k``.

    Parameters
    ----------
    phases : (c, w) or SchemeDistribution
        Signal values and demodulation weights (:mod:`gyrocalc.stages.demodulator`), or
        their distribution (:func:`gyrocalc.stages.demodulator.sine_distribution`).

    Returns
    -------
    m_nodes : ndarray
        ``1 / x_j`` at the nodes (inf for x = 0): the crest M whose torus maximum is
        T(x_j). [-]
    a : ndarray
        Weights: the bound is ``sum_j a_j T(x_j)``. [-]
    noise_gain : float
        ``sum_k w_k^2``. [-]
    w1 : float
        ``sum_k |w_k|``. [-]

    Notes
    -----
    The chord's weights are sums over the samples of ``|w_k|`` times hat functions of
    ``x_k``, linear within each chord cell: a bin of the distribution that lies within one
    cell contributes ``sum |w_k|`` times the hats at its ``|w|``-weighted mean x, exactly.
    The cost is that of the distribution's bins, whatever M.
    """
    if isinstance(phases, SchemeDistribution):
        d = phases
        c1 = d.w1 * d.energy                                   # sum |c_k|
        sa = d.sum_abs_w
        with np.errstate(invalid="ignore", divide="ignore"):
            # the |w|-weighted mean x of each bin (its value exactly for a bin of one value)
            x = np.where(d.lo == d.hi, np.abs(d.lo), d.sum_c2 / np.abs(d.sum_c)) / c1
        x, sa = x[sa > 0], sa[sa > 0]
        w1, gain, xmax, distinct = d.w1, d.gain, d.abs_max / c1, d.distinct_abs
    else:
        w = np.abs(np.asarray(phases[1], dtype=float))
        w = w[w > 0]
        w1 = float(w.sum())
        x, inv = np.unique(w / w1, return_inverse=True)
        sa = np.bincount(np.ravel(inv), weights=w, minlength=x.size)
        gain, xmax, distinct = float(np.dot(w, w)), float(x[-1]), x.size
    # exact node at every distinct x when there are few (the crest scheme has one)
    if distinct <= _CHORD_NODES + 1:
        nodes, inv = np.unique(x, return_inverse=True)
        a = w1 * np.bincount(np.ravel(inv), weights=sa, minlength=nodes.size)
        return 1.0 / nodes, a, gain, w1
    nodes = np.concatenate([[0.0], xmax / _CHORD_FACTOR ** np.arange(_CHORD_NODES, -1, -1)])
    j = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, nodes.size - 2)
    t = np.clip((x - nodes[j]) / (nodes[1:] - nodes[:-1])[j], 0.0, 1.0)
    a = np.zeros(nodes.size)
    np.add.at(a, j, w1 * sa * (1.0 - t))
    np.add.at(a, j + 1, w1 * sa * t)
    with np.errstate(divide="ignore"):
        m_nodes = np.where(nodes > 0, 1.0 / np.where(nodes > 0, nodes, 1.0), np.inf)
    keep = a > 0
    return m_nodes[keep], a[keep], gain, w1


#: clipped arcs whose exact model sums at most this many terms (rows x inputs x codes x
#: distinct sample values; about 0.3 s here) are computed exactly, larger ones bounded
#: from the scheme's bins (:func:`_arc_bound`)
_ARC_EXACT_TERMS = 1_000_000
#: the bound's grid of sample inputs: at least this many points per LSB ...
_ARC_PER_LSB = 1024
#: ... and at most this many points in all (coarser for inputs of thousands of LSB)
_ARC_GRID_MAX = 2**17
#: the bound is raised by this factor: an allowance for the round-off of the exact
#: model's level sums and of the bound's own sums (both about 1e-13)
_ARC_ROUNDOFF = 1e-9


def _clipping_arc(s1, s2, m, u_max, cmin, cmax, phases=None, enough=None):
    """RMS-error coefficient bound [LSB] where one channel's samples reach the clipping.

    Near the angle where one envelope is at its peak (alpha ~ 90 deg for U1) the angle
    error weighs that channel by |cos alpha| <= sin(delta), delta the half-width of the
    arc over which its samples can reach the clipping levels; the other channel is
    bounded by the torus coefficient (applied by the caller). Returns ``sin(delta) R``,
    R the largest RMS error of the clipped channel's estimate over that arc at 600
    inputs from the start of the arc to the peak where the noise is below
    :data:`CLASSICAL_SIGMA_LSB`, and bounded above that by
    sqrt(s^2 + 1/12) + max(0, u_max - cmax) (clipping moves a code towards the signal
    unless the signal itself is beyond the last level, and the unclipped mean-square
    error is classical there), times ``sum |w_k|`` for other schemes (``phases``; the
    estimate's error is a weighted sum of the samples' errors).

    ``phases``: the samples ``(c, w)`` or their distribution
    (:class:`~gyrocalc.stages.demodulator.SchemeDistribution`); None is the crest scheme
    of ``m`` samples. R is the exact model's (the samples' moments summed over the
    scheme's distinct values) where that sums at most :data:`_ARC_EXACT_TERMS` terms,
    else the upper bound :func:`_arc_bound` from the scheme's bins, whose cost does not
    depend on the number of distinct values.

    ``enough`` (per row, optional): a value up to which the caller's result does not
    depend on the arc; rows whose triangle-inequality bound
    ``sin(delta) W1 (1/2 + s + max(0, max|u| - cmax))`` is within it take that bound
    without the model.
    """
    out = np.zeros(np.shape(u_max))
    t = np.linspace(0.0, 1.0, 600)
    d = (crest_distribution(int(m)) if phases is None else
         phases if isinstance(phases, SchemeDistribution) else phases_distribution(phases))
    w1 = d.w1
    for ch_s in (s1, s2):
        reach = _WINDOW_SIGMAS * ch_s + 1.0
        u_lo = np.minimum(cmax + 0.5 - reach, u_max)
        r = w1 * (np.sqrt(ch_s * ch_s + 1.0 / 12.0) + np.maximum(u_max - cmax, 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            sin_delta = np.sqrt(np.maximum(1.0 - (np.maximum(u_lo, 0.0) / u_max) ** 2, 0.0))
        small = ch_s < CLASSICAL_SIGMA_LSB
        if enough is not None:
            top = np.maximum(np.abs(u_lo), np.abs(u_max)) * d.abs_max
            tri = w1 * (0.5 + ch_s + np.maximum(np.maximum(top - cmax, top + cmin), 0.0))
            settled = small & (sin_delta * tri <= enough * (1.0 - 1e-12))
            r = np.where(settled, tri, r)
            small = small & ~settled
        if np.any(small):
            u = u_lo[small, None] + (u_max - u_lo)[small, None] * t
            terms = int(np.count_nonzero(small)) * t.size * (2 * _window(ch_s[small]) + 2) * d.lo.size
            if d.exact and terms <= _ARC_EXACT_TERMS:
                mu, var = np.zeros(u.shape), np.zeros(u.shape)
                for ck, sw, sw2 in zip(d.lo, d.sum_w, d.sum_w2):
                    a1, b1 = sample_moments(u * ck, ch_s[small, None], cmin[small, None], cmax[small, None])
                    mu += sw * a1
                    var += sw2 * b1
                r[small] = np.sqrt(np.max((mu - u) ** 2 + var, axis=-1))
            else:
                for i, row in enumerate(np.flatnonzero(small)):
                    r[row] = _arc_bound_kept(d, u[i], float(ch_s[row]), float(cmin[row]), float(cmax[row]))
        out = np.maximum(out, sin_delta * r)
    return out


#: bounds of clipped arcs computed so far for the latest distribution (a search asks for
#: the same rows again, and both channels of equal noise ask twice), at most _ARC_KEPT
#: of them; another distribution replaces them (so one distribution is held, not many)
_ARC_BOUNDS: dict = {"dist": None, "rows": {}}
_ARC_KEPT = 256


def _arc_bound_kept(d, u, s, cmin, cmax):
    """:func:`_arc_bound`, kept for the same distribution and arguments."""
    if _ARC_BOUNDS["dist"] is not d:
        _ARC_BOUNDS["dist"], _ARC_BOUNDS["rows"] = d, {}
    rows = _ARC_BOUNDS["rows"]
    key = (s, cmin, cmax, float(u[0]), float(u[-1]), u.size)
    if key not in rows:
        if len(rows) >= _ARC_KEPT:
            del rows[next(iter(rows))]
        rows[key] = _arc_bound(d, u, s, cmin, cmax)
    return rows[key]


def _grid_parts(k, i0, n, s, cmin, cmax):
    """:func:`_grid_direct` at ``y_i = (i0 + i) / k``, i < n: the inputs whose codes summed
    cannot reach the end codes are taken from one period (their parts repeat with y's
    integer part, to round-off). [LSB, LSB^2]"""
    h = int(math.ceil(_WINDOW_SIGMAS * s)) + 2
    g = i0 + np.arange(n, dtype=np.int64)
    r = g // k
    inner = (r - h - 1 > cmin) & (r + h + 1 < cmax)
    # (without noise, rounding half to even does not repeat with period 1)
    if s == 0 or np.count_nonzero(inner) < 4 * k:
        return _grid_direct(k, i0, n, s, cmin, cmax)
    mu0, _, pos0, below0, neg0 = _grid_direct(k, 0, k, s, -2 * h - 4, 2 * h + 4)   # one period at r = 0
    f = g - r * k                                          # k frac(y)
    mu, pos, below, neg = mu0[f] + r, pos0[f], below0[f], neg0[f]
    outer = np.flatnonzero(~inner)
    if outer.size:
        rows = np.split(outer, np.flatnonzero(np.diff(outer) > 1) + 1)
        for run in rows:
            m_, _, p_, b_, n_ = _grid_direct(k, int(g[run[0]]), run.size, s, cmin, cmax)
            mu[run], pos[run], below[run], neg[run] = m_, p_, b_, n_
    return mu, np.clip(r, cmin, cmax).astype(float), pos, below, neg


def _grid_direct(k, i0, n, s, cmin, cmax):
    """One sample's moments at the inputs ``y_i = (i0 + i) / k``, i < n [LSB], in the parts the
    arc's bound needs (``k`` even).

    With ``r = clip(floor(y), cmin, cmax)`` and ``D = Q - r`` (``Q`` the code of y plus
    noise s [LSB]): ``mu = E[Q]``, ``r``, ``E[D+^2]``, ``E[(D + 1)+^2]`` and ``E[D-^2]``
    (``D+ = max(D, 0)``, ``D- = min(D, 0)``), summed over the codes within 8.5 s + 2 of
    r (the rest carries less than 1e-17 of the probability). The thresholds' distances
    to the inputs are multiples of 1/k, so the normal distribution is evaluated once on
    that lattice. [LSB, LSB^2]
    """
    g = i0 + np.arange(n, dtype=np.int64)                 # k y
    r = np.clip(g // k, cmin, cmax).astype(np.int64)
    h = int(math.ceil(_WINDOW_SIGMAS * s)) + 2
    m = np.arange(1, h + 1, dtype=np.int64)
    up = r[:, None] + m                                   # codes above r
    down = r[:, None] - m + 1                             # P(Q < down) = P(Q <= r - m)
    n_ge = g[:, None] - k * up + k // 2                   # k (y - up + 1/2)
    n_lt = k * down - k // 2 - g[:, None]                 # k (down - 1/2 - y)
    if s > 0:
        lo = int(min(n_ge.min(), n_lt.min()))
        table = ndtr(np.arange(lo, int(max(n_ge.max(), n_lt.max())) + 1) / (k * s))
        p_ge = np.where(up > cmax, 0.0, table[n_ge - lo])
        p_lt = np.where(down <= cmin, 0.0, table[n_lt - lo])
    else:
        q0 = np.clip(np.rint(g / k), cmin, cmax)[:, None]
        p_ge = (q0 >= up).astype(float)
        p_lt = (q0 < down).astype(float)
    odd = 2.0 * m - 1.0
    mu = r + p_ge.sum(axis=1) - p_lt.sum(axis=1)
    pos = p_ge @ odd
    pos_below = (1.0 - p_lt[:, 0]) + p_ge @ (odd + 2.0)   # E[(Q - r + 1)+^2]
    neg = p_lt @ odd
    return mu, r.astype(float), pos, pos_below, neg


def _arc_bound(d, u, s, cmin, cmax):
    """An upper bound of the clipped channel's largest RMS estimate error over inputs u. [LSB]

    The exact model is ``R^2(u) = (sum_k w_k mu(u c_k) - u)^2 + sum_k w_k^2 v(u c_k)``
    (``mu``, ``v``: one sample's mean and variance, :func:`sample_moments`). Two facts
    bound it from the scheme's bins without visiting its distinct values:

    - ``mu`` is nondecreasing in its input (the quantiser is, for every noise value), so
      over a bin whose inputs ``u c_k`` lie in a grid cell ``[y_a, y_b]`` (or two),
      ``sum w_k mu`` lies between the bin's ``sum w_k`` times ``mu(y_a)`` and ``mu(y_b)``;
    - with ``D = Q - j`` for an integer j, ``E[D+^2]`` is nondecreasing and ``E[D-^2]``
      nonincreasing in the input, so on the cell ``v <= E[D+^2](y_b) + E[D-^2](y_a) -
      min (E D)^2`` over ``E D`` in ``[mu(y_a) - j, mu(y_b) - j]``.

    The grid has :data:`_ARC_PER_LSB` points per LSB (at most :data:`_ARC_GRID_MAX` in
    all, and cells at least as wide as a bin's inputs); where it would need cells wider
    than 1/4 LSB the triangle inequality's ``W1 (1/2 + s + max(0, max|u| - cmax))`` is
    taken instead (``sqrt E (Q - y)^2`` is at most that for each sample, and the
    estimate's RMS error at most their ``|w_k|``-weighted sum), and it is taken wherever
    it is the smaller. The result is raised by :data:`_ARC_ROUNDOFF`.

    Parameters
    ----------
    d : SchemeDistribution
        The scheme's bins.
    u : ndarray
        The envelope's inputs. [LSB]
    s : float
        Per-sample noise, below :data:`CLASSICAL_SIGMA_LSB`. [LSB]
    cmin, cmax : float
        The end codes. [code]
    """
    top = float(np.max(np.abs(u))) * d.abs_max
    width = float(np.max(np.abs(u))) * float(np.max(d.hi - d.lo))
    # cells of 1/k LSB, k even, at most 1/_ARC_PER_LSB, at least a bin's inputs wide
    k = 2 * int(0.5 / max(1.0 / _ARC_PER_LSB, width * (1.0 + 1e-9), 2.0 * top / _ARC_GRID_MAX))
    triangle = d.w1 * (0.5 + s + max(0.0, top - cmax, top + cmin))
    if k < 4:
        return triangle
    i0 = math.floor(-top * k) - 2
    n = math.ceil(top * k) - i0 + 3
    grid = (i0 + np.arange(n)) / k
    mu, ref, pos, pos_below, neg = _grid_parts(k, i0, n, s, int(cmin), int(cmax))
    # the variance's bound on each cell [grid[i], grid[i + 1]], about j = ref[i]
    lo_m, hi_m = mu[:-1] - ref[:-1], mu[1:] - ref[:-1]
    minsq = np.where(lo_m * hi_m <= 0.0, 0.0, np.minimum(lo_m * lo_m, hi_m * hi_m))
    right = np.where(ref[1:] == ref[:-1], pos[1:], pos_below[1:])
    vcell = np.maximum(right + neg[:-1] - minsq, 0.0)
    last = vcell.size - 1
    sw, sw2 = d.sum_w, d.sum_w2
    pos = np.where(sw > 0, sw, 0.0)
    neg = sw - pos
    dmu = np.diff(mu)
    best = 0.0
    for uu in np.array_split(u, max(1, u.size * d.lo.size // 2**18)):
        if d.exact:
            # one value a bin: its input y lies in the cell [grid[ia], grid[ia + 1]] (to
            # round-off, within _ARC_ROUNDOFF); k y - i0 > 0 is floored by the conversion
            y = np.multiply.outer(uu * k, d.lo)
            y -= i0
            ia = y.astype(np.int64)
            del y
            v = vcell[ia]
            ma, dm = mu[ia], dmu[ia]
            lo_sum = ma @ sw + dm @ neg
            hi_sum = ma @ sw + dm @ pos
        else:
            y1, y2 = uu[:, None] * d.lo, uu[:, None] * d.hi
            ymin, ymax = np.minimum(y1, y2), np.maximum(y1, y2)
            ia = np.floor(ymin * k).astype(np.int64) - i0
            ia -= grid[ia] > ymin
            ib = np.ceil(ymax * k).astype(np.int64) - i0
            ib += grid[ib] < ymax
            cells = np.maximum(ib - 1, ia)               # the last cell the inputs reach
            v = vcell[np.minimum(ia, last)]
            for j in (1, 2):                             # a bin's inputs span at most three cells
                v = np.maximum(v, vcell[np.minimum(np.minimum(ia + j, cells), last)])
            ma, mb = mu[ia], mu[ib]
            lo_sum = ma @ pos + mb @ neg
            hi_sum = mb @ pos + ma @ neg
        r2 = np.maximum((lo_sum - uu) ** 2, (hi_sum - uu) ** 2) + v @ sw2
        best = max(best, float(np.max(r2)))
    return min(math.sqrt(best) * (1.0 + _ARC_ROUNDOFF), triangle)


def torus_coefficient(s1, s2, rho, m, *, coarse=False):
    """The torus coefficient w for many points: from the shipped table, else searched. [LSB]

    Where both channels' per-sample noise is equal and |rho| is within the table
    (:func:`gyrocalc.torus_table.in_table`) w is interpolated from the table (an upper
    bound on :func:`torus_worst`, by at most :data:`gyrocalc.torus_table.MARGIN` plus
    :data:`gyrocalc.torus_table.CHORD_EXCESS`); elsewhere each point is searched
    (``coarse``: the quick search, a lower bound for screening). One rule for every
    caller, so that solve, check, sweep and simulate's prediction agree exactly.
    """
    from . import torus_table

    s1, s2, rho, m = (np.asarray(a, dtype=float).ravel() for a in np.broadcast_arrays(s1, s2, rho, m))
    w = np.full(s1.size, np.nan)
    inside = np.flatnonzero(torus_table.in_table(s1, s2, rho))
    if inside.size:
        w[inside] = torus_table.coefficient(s1[inside], rho[inside], m[inside])
    rest = np.flatnonzero(np.isnan(w))
    if rest.size:
        w[rest] = torus_worst(s1[rest], s2[rest], rho[rest], m[rest], coarse=coarse).w
    return w


@dataclass(frozen=True)
class Readout:
    """The read-out as the quantiser sees it, at a batch of points (arrays that broadcast).

    Attributes
    ----------
    amplitude_min_v, amplitude_max_v : array_like
        Envelope amplitude range at the ADC input. [V]
    noise_v : array_like
        Analog noise of channel 1's envelope estimate (channel 2: c times it). [V]
    correlation, noise_ratio : array_like
        r and c of the analog noise. [-]
    bits, full_scale_v, enob_loss, samples_per_estimate : array_like
        N [bit], FS [V], bits lost [bit], M [-].
    dither_v : array_like
        Extra Gaussian dither per sample, independent between the channels (the ADC's
        own noise is such a dither). [V rms]
    frequency_ratio, carrier_phase_rad : array_like
        The sine scheme's f0/f_s and carrier phase [rad] (:func:`gyrocalc.stages.demodulator.sine_phases`);
        NaN ratio (the default) is the crest scheme.
    """

    amplitude_min_v: object
    amplitude_max_v: object
    noise_v: object
    correlation: object
    noise_ratio: object
    bits: object
    full_scale_v: object
    enob_loss: object = 0.0
    samples_per_estimate: object = 1
    dither_v: object = 0.0
    frequency_ratio: object = np.nan
    carrier_phase_rad: object = 0.0

    def flat(self) -> tuple["Readout", tuple]:
        """The fields broadcast together and flattened (float), and their common shape."""
        args = np.broadcast_arrays(*(np.asarray(getattr(self, f.name), dtype=float) for f in fields(Readout)))
        return Readout(*(a.ravel() for a in args)), args[0].shape

    def take(self, rows) -> "Readout":
        """The points ``rows`` (a mask or indices) of a flat read-out."""
        return Readout(*(getattr(self, f.name)[rows] for f in fields(Readout)))

    @property
    def lsb(self):
        """The step 2 FS / 2^(N - enob_loss) of a flat read-out. [V]"""
        return 2.0 * self.full_scale_v / np.exp2(self.bits - self.enob_loss)


def worst_case_rms(amplitude_min_v, amplitude_max_v, noise_v, correlation, channel_noise_ratio, adc_bits,
                   full_scale_v, enob_loss=0.0, samples_per_estimate=1, dither_v=0.0, frequency_ratio=np.nan,
                   carrier_phase_rad=0.0, *, coarse=False):
    """Worst-case RMS angle error of the read-out over [A_min, A_max] and every angle.

    The array front of :func:`worst_case`: the parameters are the fields of
    :class:`Readout` in order, with their units there (``channel_noise_ratio`` is its
    ``noise_ratio`` c, ``adc_bits`` its ``bits`` N); ``coarse`` as :func:`worst_case`.

    Returns
    -------
    ndarray
        As :func:`worst_case`. [rad]
    """
    return worst_case(Readout(amplitude_min_v, amplitude_max_v, noise_v, correlation, channel_noise_ratio, adc_bits,
                              full_scale_v, enob_loss, samples_per_estimate, dither_v, frequency_ratio,
                              carrier_phase_rad), coarse=coarse)


def worst_case(readout: Readout, *, coarse=False, clipping=True):
    """Worst-case RMS angle error of a :class:`Readout` over [A_min, A_max] and every angle.

    Parameters
    ----------
    readout : Readout
        The points (fields broadcast; points sharing nothing are evaluated in one batch).
    coarse : bool
        Where the coefficient is not in the table, a quick search that gives a lower
        bound (within ~1 %): for screening.
    clipping : bool
        False leaves out the clipped arc's raise (a lower bound where the samples reach
        the clipping levels, the same value elsewhere): for screening.

    Returns
    -------
    ndarray
        The bound ``w LSB / A_min`` of :func:`torus_worst` (1 sigma RMS, bias
        included), raised where the samples can reach the clipping levels by the
        clipped arc's bound at the amplitudes that reach them; NaN where an input is
        not finite or A_min <= 0. [rad]

    Notes
    -----
    Where the per-sample noise dithers the quantiser (:func:`is_classical`) the
    classical coefficient sqrt(g lambda_max(S + I/12)) is exact and used directly
    (g = sum w_k^2: 1/M for the crest scheme). Elsewhere the crest scheme uses the torus
    bound and other schemes its chord extension (:func:`phases_bound_nodes`).
    """
    x, shape = readout.flat()
    valid = np.isfinite(np.stack([getattr(x, f.name) for f in fields(Readout) if f.name != "frequency_ratio"])
                        ).all(axis=0) & (x.amplitude_min_v > 0)
    if not valid.all():
        out = np.full(x.amplitude_min_v.size, np.nan)
        if valid.any():
            out[valid] = worst_case(x.take(valid), coarse=coarse, clipping=clipping)
        return out.reshape(shape)
    if np.isfinite(x.frequency_ratio).any():
        return _worst_case_schemes(x, coarse, clipping).reshape(shape)
    return _worst_case_crest(x, coarse, clipping).reshape(shape)


def _worst_case_schemes(x: Readout, coarse, clipping):
    """:func:`worst_case` of a flat read-out with sine schemes: one batch per scheme. [rad]"""
    fr = x.frequency_ratio
    sine = np.isfinite(fr)
    out = np.empty(fr.size)
    crest = ~sine
    if crest.any():
        out[crest] = worst_case(replace(x.take(crest), frequency_ratio=np.nan, carrier_phase_rad=0.0),
                                coarse=coarse, clipping=clipping)
    keys = np.stack([x.samples_per_estimate[sine], fr[sine], x.carrier_phase_rad[sine]], axis=1)
    rows = np.flatnonzero(sine)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = np.ravel(inverse)
    from .limits import check_sine_schemes

    check_sine_schemes(int(inverse.max()) + 1)
    for g in range(inverse.max() + 1):
        sel = rows[inverse == g]
        mm, rr, pp = keys[np.flatnonzero(inverse == g)[0]]
        out[sel] = _worst_case_phases(_sine_phases_cached(int(mm), float(rr), float(pp)), x.take(sel),
                                      coarse=coarse, clipping=clipping)
    return out


def _worst_case_crest(x: Readout, coarse, clipping):
    """:func:`worst_case` of a flat read-out, all crest scheme. [rad]"""
    lsb = x.lsb
    m = x.samples_per_estimate
    ps = _per_sample(x.noise_v * np.sqrt(m) / lsb, x.dither_v / lsb, x.correlation, x.noise_ratio)
    w = classical_w(ps.s1, ps.s2, ps.rho, m)
    rest = ~is_classical(ps.s1, ps.s2, ps.rho)
    if np.any(rest):
        w[rest] = torus_coefficient(ps.s1[rest], ps.s2[rest], ps.rho[rest], m[rest], coarse=coarse)
    return _with_clipping(w, ps, x, lsb, _CrestArcs(ps, x, lsb) if clipping else None)


@dataclass(frozen=True)
class _CrestArcs:
    """The clipped arc's bound of crest-scheme rows (:func:`_clipping_arc`), one M at a time."""

    ps: _PerSample
    x: Readout
    lsb: np.ndarray

    def __call__(self, sel):
        ps, x, lsb, m = self.ps, self.x, self.lsb, self.x.samples_per_estimate
        arc = np.empty(np.count_nonzero(sel))
        for mm in np.unique(m[sel]):
            k = m[sel] == mm
            rows = np.flatnonzero(sel)[k]
            cmin, cmax = quantiser_levels(x.bits[rows], x.enob_loss[rows])
            arc[k] = _clipping_arc(ps.s1[rows], ps.s2[rows], mm, x.amplitude_max_v[rows] / lsb[rows], cmin, cmax)
        return arc


def _per_sample(sp, dd, r, c) -> _PerSample:
    """Per-sample noise of the two channels [LSB] and their correlation: analog noise sp
    (channel 2: c sp, correlated r) plus independent dither dd on each."""
    s1 = np.sqrt(sp * sp + dd * dd)
    s2 = np.sqrt((c * sp) ** 2 + dd * dd)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.where((s1 > 0) & (s2 > 0), r * c * sp * sp / (s1 * s2), 0.0)
    return _PerSample(s1, s2, rho)


def _with_clipping(w, ps: _PerSample, x: Readout, lsb, arcs):
    """``w LSB / A_min``, raised where the samples can reach the clipping levels by the
    clipped arc's bound (``arcs(mask)``: :func:`_clipping_arc` for those rows; None: not
    raised, a lower bound for screening). [rad]"""
    a_min, a_max = x.amplitude_min_v, x.amplitude_max_v
    out = w * lsb / a_min
    if arcs is None:
        return out
    cmin, cmax = quantiser_levels(x.bits, x.enob_loss)
    u_max = a_max / lsb
    reach = _WINDOW_SIGMAS * np.maximum(ps.s1, ps.s2) + 1.0
    clip = u_max + reach > cmax + 0.5
    if np.any(clip):
        arc = arcs(clip)
        # an amplitude on the arc is at least its start, u_lo
        a_lo = np.maximum(a_min[clip], (cmax[clip] + 0.5 - reach[clip]) * lsb[clip])
        both = u_max[clip] / np.sqrt(2.0) + reach[clip] > cmax[clip] + 0.5
        bound = np.where(both, np.sqrt(2.0) * np.maximum(arc, w[clip]), arc + w[clip]) * lsb[clip] / a_lo
        out[clip] = np.maximum(out[clip], bound)
    return out


#: sampling schemes kept between calls (their distributions and chord nodes, at most
#: a few MB each whatever M), oldest first; a sweep over sample rates has one scheme per point
_PHASE_CACHE: dict = {}
#: the most bytes the cache's distributions hold in all; the newest scheme is always kept
PHASE_CACHE_BYTES = 64 * 1024 * 1024


def _sine_phases_cached(m: int, ratio: float, phase: float):
    """The sine scheme's distribution (:func:`~gyrocalc.stages.demodulator.sine_distribution`)
    and chord nodes (:func:`phases_bound_nodes`), kept between calls."""
    key = (m, ratio, phase)
    if key not in _PHASE_CACHE:
        from .stages.demodulator import sine_distribution

        dist = sine_distribution(m, ratio, phase)
        held = sum(v[0].nbytes for v in _PHASE_CACHE.values())
        for old in list(_PHASE_CACHE):
            if held + dist.nbytes <= PHASE_CACHE_BYTES:
                break
            held -= _PHASE_CACHE.pop(old)[0].nbytes
        _PHASE_CACHE[key] = (dist, phases_bound_nodes(dist))
    return _PHASE_CACHE[key]


def _worst_case_phases(cached, x: Readout, *, coarse=False, clipping=True):
    """:func:`worst_case` for one scheme other than crest (its distribution and chord nodes). [rad]"""
    phases, (m_nodes, a_nodes, gain, _) = cached
    lsb = x.lsb
    ps = _per_sample(x.noise_v / math.sqrt(gain) / lsb, x.dither_v / lsb, x.correlation, x.noise_ratio)
    w = classical_w(ps.s1, ps.s2, ps.rho, 1.0 / gain)
    rest = np.flatnonzero(~is_classical(ps.s1, ps.s2, ps.rho))
    if rest.size:
        k = m_nodes.size
        rs1, rs2, rrho = (np.repeat(v[rest], k) for v in (ps.s1, ps.s2, ps.rho))
        mm = np.tile(m_nodes, rest.size)
        tw = torus_coefficient(rs1, rs2, rrho, mm, coarse=coarse)
        w[rest] = np.sqrt((tw.reshape(rest.size, k) ** 2) @ a_nodes)
    return _with_clipping(w, ps, x, lsb, _PhaseArcs(ps, x, lsb, phases, w) if clipping else None)


@dataclass(frozen=True)
class _PhaseArcs:
    """The clipped arc's bound of rows of one sine scheme (:func:`_clipping_arc` with its distribution)."""

    ps: _PerSample
    x: Readout
    lsb: np.ndarray
    phases: object
    w: np.ndarray

    def enough(self, sel):
        """Per row of ``sel``, the arc up to which :func:`_with_clipping`'s result does not
        depend on it (its bound, ``sqrt(2) max(arc, w)`` or ``arc + w`` times LSB / A_lo,
        stays within ``max(w LSB / A_min, sqrt(2) w LSB / A_lo)``). [LSB]"""
        ps, x, lsb = self.ps, self.x, self.lsb
        cmin, cmax = quantiser_levels(x.bits[sel], x.enob_loss[sel])
        w, a_min, lsb = self.w[sel], x.amplitude_min_v[sel], lsb[sel]
        reach = _WINDOW_SIGMAS * np.maximum(ps.s1[sel], ps.s2[sel]) + 1.0
        a_lo = np.maximum(a_min, (cmax + 0.5 - reach) * lsb)
        both = x.amplitude_max_v[sel] / lsb / np.sqrt(2.0) + reach > cmax + 0.5
        out = w * lsb / a_min
        return np.where(both, np.maximum(w, out * a_lo / (np.sqrt(2.0) * lsb)), out * a_lo / lsb - w)

    def __call__(self, sel):
        ps, x, lsb = self.ps, self.x, self.lsb
        cmin, cmax = quantiser_levels(x.bits[sel], x.enob_loss[sel])
        return _clipping_arc(ps.s1[sel], ps.s2[sel], 1, x.amplitude_max_v[sel] / lsb[sel], cmin, cmax,
                             phases=self.phases, enough=self.enough(sel))


#: relative difference below which two angles' RMS errors are a tie (far above the
#: round-off of one evaluation, ~1e-15, far below any difference the tool reports)
_TIE_RTOL = 1e-9


def worst_index(angles_rad, rms_rad) -> int:
    """The index of the worst of scanned angles, ties broken by the smallest angle in [0, 2 pi).

    Symmetric read-outs have equally bad angles (alpha and alpha + pi, or the mirror
    images of a symmetric correlation); which of two equal values round-off makes larger
    differs between CPUs and numpy builds, so the choice must not hinge on it: every
    angle within :data:`_TIE_RTOL` of the largest RMS error is a candidate, and the
    smallest of them (mod 2 pi) is taken.

    Parameters
    ----------
    angles_rad : array_like
        The scanned angles. [rad]
    rms_rad : array_like
        Their RMS errors (same shape). [rad]
    """
    angles_rad = np.asarray(angles_rad, dtype=float).ravel()
    rms_rad = np.asarray(rms_rad, dtype=float).ravel()
    cand = np.flatnonzero(rms_rad >= float(np.max(rms_rad)) * (1.0 - _TIE_RTOL))
    return int(cand[int(np.argmin(np.mod(angles_rad[cand], 2.0 * np.pi)))])


def _pick_worst(angles_rad, rms_rad):
    """The worst scanned angle and its RMS error (:func:`worst_index`). [rad], [rad]"""
    j = worst_index(angles_rad, rms_rad)
    return float(np.asarray(angles_rad).ravel()[j]), float(np.asarray(rms_rad).ravel()[j])


def _refine_worst(a, best_a, best_r, h, kw):
    """Golden-section refinement of the worst angle within +-h of a grid's best. [rad]"""
    lo, hi = best_a - h, best_a + h
    gr = 0.5 * (math.sqrt(5.0) - 1.0)
    for _ in range(30):
        x1, x2 = hi - gr * (hi - lo), lo + gr * (hi - lo)
        r1, r2 = angle_error_quantised(a, np.array([x1, x2]), **kw).rms_rad
        if r1 >= r2:
            hi = x2
        else:
            lo = x1
    x = 0.5 * (lo + hi)
    rx = float(angle_error_quantised(a, x, **kw).rms_rad)
    # only a real improvement moves the angle (a round-off one would differ between machines)
    return (x, rx) if rx > best_r * (1.0 + _TIE_RTOL) else (best_a, best_r)


def search_worst_angle(amplitude_v, *, noise_v, correlation, channel_noise_ratio=1.0, adc_bits, full_scale_v,
                       enob_loss=0.0, samples_per_estimate=1, half_width_rad=None, max_points=1_000_000):
    """The angle with the largest RMS error at one amplitude, by a dense scan near the bound's.

    The torus bound (:func:`torus_worst`) says which fractional positions and which
    error direction alpha* are worst; near alpha* the positions sweep the torus
    A/LSB times per radian, so a scan of +-``half_width_rad`` (default: the arc over which
    the positions sweep the torus 150 times, or 4 sqrt(LSB/A) if longer, at most pi/2)
    around alpha* and alpha* + pi with steps
    that move each position by at most a quarter of the noise's scale (and at most
    1/80 LSB) finds an angle close to the bound when A >> LSB; the best step is refined
    by golden-section search.

    Returns
    -------
    alpha_rad : float
        The worst angle found, in [0, 2 pi). [rad]
    rms_rad : float
        Its RMS error (:func:`angle_error_quantised`). [rad]
    bound_rad : float
        The torus bound at this amplitude; ``rms_rad`` is at most this (to first order
        in LSB/A). [rad]
    """
    m = int(samples_per_estimate)
    lsb = 2.0 * float(full_scale_v) / 2.0 ** (adc_bits - enob_loss)
    a = float(amplitude_v)
    sp = float(noise_v) * math.sqrt(m) / lsb
    kw = dict(noise_v=noise_v, correlation=correlation, channel_noise_ratio=channel_noise_ratio, adc_bits=adc_bits,
              full_scale_v=full_scale_v, enob_loss=enob_loss, samples_per_estimate=m)
    if is_classical(sp, channel_noise_ratio * sp, correlation):
        from .errormodel import worst_case_angle

        tw_alpha = float(worst_case_angle(1.0, channel_noise_ratio, correlation))
        w = float(classical_w(sp, channel_noise_ratio * sp, correlation, m))
    else:
        tw = torus_worst(sp, channel_noise_ratio * sp, correlation, m)
        tw_alpha, w = float(tw.alpha_rad[0]), float(tw.w[0])
    bound = w * lsb / a
    if half_width_rad is None:
        # enough sweeps of the torus, and enough arc for the diagonal directions: near
        # alpha = 45 or 135 deg the positions move along a diagonal whose offset changes
        # only to second order in the angle, by (A/LSB) d^2
        half_width_rad = min(np.pi / 2, max(150.0 * lsb / a, 4.0 * math.sqrt(lsb / a)))
    step = min(0.25 * max(min(sp, channel_noise_ratio * sp), 1e-6), 1.0 / 80) * lsb / a
    npts = int(min(max_points, 2 * half_width_rad / step + 1))
    grids, rms = [], []
    for centre in (tw_alpha,) if half_width_rad >= np.pi / 2 else (tw_alpha, tw_alpha + np.pi):
        grid = centre + np.linspace(-half_width_rad, half_width_rad, npts)
        for chunk in np.array_split(grid, max(1, npts // 50_000)):
            grids.append(chunk)
            rms.append(angle_error_quantised(a, chunk, **kw).rms_rad)
    best_a, best_r = _pick_worst(np.concatenate(grids), np.concatenate(rms))
    h = 2 * half_width_rad / max(npts - 1, 1)
    best_a, best_r = _refine_worst(a, best_a, best_r, h, kw)
    return best_a % (2 * np.pi), best_r, bound


def scan_worst_angle(amplitude_v, *, phases, adc_bits, full_scale_v, enob_loss=0.0, max_points=400_000, **noise):
    """The angle with the largest RMS error at one amplitude for any sampling scheme, by a scan.

    The grid is 4096 uniform angles plus, near each axis, the arc where one envelope is
    within 48 LSB of zero, stepped by 1/32 LSB of that envelope (the worst case of a
    sine reference lies there: one channel's samples all within a few levels of zero,
    where its bias does not average out); the best point is refined by golden-section
    search. ``noise`` holds the noise keywords of :func:`angle_error_quantised`
    (``noise_v`` or ``sample_noise_v``, ``correlation``, ``channel_noise_ratio``,
    ``adc_noise_v``).

    Returns
    -------
    alpha_rad : float
        The worst angle found, in [0, 2 pi). [rad]
    rms_rad : float
        Its RMS error. [rad]
    """
    a = float(amplitude_v)
    step_lsb = 2.0 * float(full_scale_v) / 2.0 ** (adc_bits - enob_loss)
    kw = dict(noise, adc_bits=adc_bits, full_scale_v=full_scale_v, enob_loss=enob_loss, phases=phases,
              samples_per_estimate=len(phases[0]))
    span = min(48.0 * step_lsb / a, 0.5)
    near = np.arcsin(np.clip(np.linspace(-span, span, int(min(max_points // 8, 2 * 48 * 32 + 1))), -1, 1))
    grid = np.concatenate([np.linspace(0.0, 2.0 * np.pi, 4096, endpoint=False)]
                          + [near + k * np.pi / 2 for k in range(4)])
    rms = np.concatenate([angle_error_quantised(a, chunk, **kw).rms_rad
                          for chunk in np.array_split(grid, max(1, grid.size // 4096))])
    best_a, best_r = _pick_worst(grid, rms)
    h = 2 * span / max(near.size - 1, 1)
    best_a, best_r = _refine_worst(a, best_a, best_r, h, kw)
    return best_a % (2 * np.pi), best_r
