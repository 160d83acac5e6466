"""Exact mean and variance of the wrapped angle error via the projected-normal density.

This implements the seed's eqs. (3), (4) (Bondarenko & Dolinskaya, 2013): the mean and
variance of the error ``e = wrap(atan2(U1, U2) - alpha0)`` of the electrical angle when
the pick-off amplitudes ``U1 = A sin(alpha0)``, ``U2 = A cos(alpha0)`` carry additive
correlated Gaussian noise. The seed writes them as 2-D integrals over the bivariate
normal; here the radial integral is done in closed form, which gives the density of the
angle of a bivariate normal vector (the *projected normal* or offset normal
distribution; Mardia 1972 for isotropic noise, Wang & Gelfand 2013 for a general
covariance). For ``X ~ N(mu, Sigma)`` and the direction ``u(theta)``, with
``a = u' Sigma^-1 u``, ``b = u' Sigma^-1 mu``, ``c = mu' Sigma^-1 mu``, ``m = b/sqrt(a)``::

    f(theta) = exp(-c/2) / (2 pi sqrt(det Sigma) a) * [1 + m Phi(m) / phi(m)].

Reduction used for the numerics
-------------------------------
Whitening the noise turns the problem into one with isotropic unit noise. Write the
noise in radial (along ``mu``) and tangential (towards increasing alpha) components,
with standard deviations ``sr``, ``st`` and covariance ``crt``, and
``sqrt(det S) = s1 s2 sqrt(1 - r^2)``. With the upper-triangular square root of the
(r, t) covariance, the whitened vector is ``N((kappa, 0), I)`` and its angle ``phi``
has the one-parameter isotropic density (Mardia)::

    f_kappa(phi) = exp(-kappa^2/2) / (2 pi)
                   + kappa cos(phi) Phi(kappa cos(phi)) exp(-kappa^2 sin(phi)^2 / 2) / sqrt(2 pi),

while the error is a Moebius map of ``phi`` that is continuous and increasing on
(-pi, pi) and sends the wrap point to the wrap point::

    e(phi) = atan2(beta sin(phi), cos(phi) + gamma sin(phi)),
    kappa = A st / sqrt(det S),  beta = st^2 / sqrt(det S),  gamma = crt / sqrt(det S).

(``kappa^2 = mu' S^-1 mu``; ``beta / kappa = st / A`` is the linear, delta-method
standard deviation.) So ``E[e^k] = integral over (-pi, pi) of e(phi)^k f_kappa(phi)``, a
1-D integral of an entire weight times a function whose only singularities are the
complex branch points ``tan(phi) = -1/(gamma +- i beta)`` (close to the real axis
only for strongly anisotropic noise).

Quadrature (fixed rules, vectorised over points, no loop over points):

* High SNR (``kappa >= 12`` and the branch points at least 10 away in the variable
  ``x = kappa sin(phi)``): on the front half-circle ``f_kappa(phi) dphi`` is exactly
  ``phi_N(x) Phi(sqrt(kappa^2 - x^2)) dx`` (``phi_N`` the standard normal pdf), so a
  20-point Gauss-Hermite rule in ``x`` is used. The neglected terms (back half-circle,
  ``1 - Phi(sqrt(kappa^2 - x^2))`` at the nodes) are below 1e-20 of the total for
  ``kappa >= 12``. This is a quadrature in
  the (whitened tangential) noise variable and is accurate down to ``s/A = 1e-7`` and
  beyond.
* Otherwise: composite 10-point Gauss-Legendre in ``phi`` on the window
  ``[-W, W]`` (``W = pi`` for ``kappa < 9.5``, else ``12/kappa``, beyond which the mass
  is below ``exp(-40)``): 10 uniform panels on ``|phi| <= min(pi, 12/kappa)`` (plus 3 on
  each remaining arc for ``12/pi <= kappa < 9.5``) and breakpoints graded geometrically
  (ratio 3, from ``eta/2``) towards the real parts ``+- k pi`` of the branch points at
  distance ``eta`` from the real axis, up to the widest uniform panel. The weight is
  evaluated everywhere as ``exp(-kappa^2/2)/(2 pi) + m Phi(m) phi_N(kappa sin(phi))``,
  ``m = kappa cos(phi)`` (no overflow; on the back half-circle the cancellation costs
  only absolute errors ~1e-16 exp(-kappa^2/2)). All points are done together (one group
  unless some point needs more than 8 graded breakpoints per side): each point's
  breakpoints are a row of a padded array whose unused entries collapse onto the window
  ends, the zero-width panels are dropped, and the panels of all points form one flat
  (panels, nodes) array, summed per point with ``bincount``. The sines and cosines at
  the nodes come from those of the panel midpoints by the addition theorem: the
  offsets' sines by a short Taylor series, for the positive half of the (symmetric) rule
  only, their cosines as ``sqrt(1 - sin^2)`` (every panel lies inside a uniform one, so
  the offsets are below 0.4 rad); ``Phi(m)`` is taken as 1 where ``m >= 8.5`` (within
  1e-17) and computed at the other nodes; the node arrays are one workspace reused by
  every chunk (fresh arrays are page-faulted in on every chunk). Quadrature error:
  about 5e-12 relative on the standard deviation (the project needs 1e-6).

Moments are normalised by the computed zeroth moment (which is 1 to rounding; see
:func:`_raw_moments`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial.hermite_e import hermegauss
from numpy.polynomial.legendre import leggauss
from scipy.special import erfcx, ndtr

__all__ = ["exact_moments", "exact_coverage"]

_SQRT2PI = np.sqrt(2.0 * np.pi)

# Gauss-Hermite (probabilists', weight exp(-x^2/2)) for the high-SNR class.
_GH_N = 20
_GH_X, _GH_W = hermegauss(_GH_N)
_GH_W = _GH_W / _SQRT2PI  # weights now sum to 1 (standard normal expectation)

# Gauss-Legendre on [-1, 1] for the composite class.
_GL_N = 10
_GL_HALF = _GL_N // 2
_GL_X, _GL_W = leggauss(_GL_N)
# the rule made exactly symmetric (the nodes +-_GL_XP, the weights _GL_WP at both), so
# that the sines and cosines of the offsets are computed for the positive half only
_GL_XP = 0.5 * (_GL_X[_GL_HALF:] - _GL_X[_GL_HALF - 1::-1])
_GL_WP = 0.5 * (_GL_W[_GL_HALF:] + _GL_W[_GL_HALF - 1::-1])
_GL_X = np.concatenate([-_GL_XP[::-1], _GL_XP])
_GL_W = np.concatenate([_GL_WP[::-1], _GL_WP])

_KAPPA_HI = 12.0  # high-SNR class needs kappa >= this ...
_RS_HI = 10.0  # ... and the branch points at |x| >= this
_KAPPA_MID = 12.0 / np.pi  # below: uniform panels on the full circle
_KAPPA_FULL = 9.5  # below: integrate over the full circle
_WIN = 12.0  # the weight lives in |phi| <= _WIN / kappa
_N_UNIFORM = 10  # uniform panels in the (inner) window
_N_OUTER = 3  # uniform panels on each outer arc, _KAPPA_MID <= kappa < _KAPPA_FULL
_GRADE = 3.0  # ratio of successive graded breakpoints
_T_UNIFORM = np.linspace(-1.0, 1.0, _N_UNIFORM + 1)
_T_OUTER = np.linspace(0.0, 1.0, _N_OUTER + 1)[1:]
_J_MAX = 60  # cap on the graded panels per side of a branch point
_CHUNK_NODES = 100_000  # max nodes x points per array operation (cache-friendly)
# Taylor coefficients of sin(t)/t in t^2 (for |t| <= 0.4, error < 1e-18)
_SIN_TAYLOR = np.array([(-1.0) ** i / math.factorial(2 * i + 1) for i in range(7)])
_NJ_GROUP = 8  # points are grouped by ceil(nj / _NJ_GROUP) (padding of the rows)
# Phi(m) = 1 - Phi(-m) > 1 - 1e-17 for m >= this: taken as 1 (ndtr is the costliest step)
_M_ONE = 8.5


def _reduced_parameters(u1, u2, s1, s2, r):
    """Whitened SNR and Moebius coefficients of the reduced problem.

    Parameters
    ----------
    u1, u2 : ndarray
        Noiseless amplitudes ``A sin(alpha0)``, ``A cos(alpha0)``. [V]
    s1, s2 : ndarray
        Noise standard deviations on U1, U2. [V]
    r : ndarray
        Noise correlation. [-]

    Returns
    -------
    kappa : ndarray
        Whitened SNR ``sqrt(mu' S^-1 mu)``. [-]
    beta, gamma : ndarray
        Coefficients of ``e(phi) = atan2(beta sin(phi), cos(phi) + gamma sin(phi))``. [-]
    """
    amp = np.hypot(u1, u2)
    sa = u1 / amp  # sin(alpha0)
    ca = u2 / amp  # cos(alpha0)
    s1 = s1 / amp  # only s/A matters; this also keeps s1 s2 clear of under/overflow
    s2 = s2 / amp
    p = s1 * s2 * sa * ca
    # tangential variance st^2 = s1^2 ca^2 + s2^2 sa^2 - 2 r p, as a sum of non-negative
    # terms (no cancellation for r -> +-1)
    st2 = np.where(p >= 0.0,
                   (s1 * ca - s2 * sa) ** 2 + 2.0 * (1.0 - r) * p,
                   (s1 * ca + s2 * sa) ** 2 - 2.0 * (1.0 + r) * p)
    crt = (s1 - s2) * (s1 + s2) * sa * ca + r * s1 * s2 * (ca - sa) * (ca + sa)
    sdet = s1 * s2 * np.sqrt((1.0 - r) * (1.0 + r))
    kappa = np.sqrt(st2) / sdet
    beta = st2 / sdet
    gamma = crt / sdet
    return kappa, beta, gamma


def _weight(kappa, phi):
    """Isotropic projected-normal density ``f_kappa(phi)`` in scaled form. [1/rad]

    ``kappa`` and ``phi`` broadcast. For ``cos(phi) >= 0`` the direct form has no
    cancellation; for ``cos(phi) < 0`` the bracket ``1 + m Phi(m)/phi(m)`` is evaluated
    with ``erfcx`` of a non-negative argument (no overflow).
    """
    c = np.cos(phi)
    s = np.sin(phi)
    m = kappa * c
    uni = np.exp(-0.5 * kappa * kappa) / (2.0 * np.pi)
    ks = kappa * s
    front = uni + m * ndtr(m) * np.exp(-0.5 * ks * ks) / _SQRT2PI
    mm = np.minimum(m, 0.0)
    back = uni * (1.0 + mm * np.sqrt(0.5 * np.pi) * erfcx(-mm / np.sqrt(2.0)))
    return np.where(m >= 0.0, front, back)


def _branch_points(beta, gamma):
    """Real part and distance to the real axis of the branch points of ``e(phi)``.

    They solve ``cos(phi) + (gamma +- i beta) sin(phi) = 0``, i.e.
    ``phi = arctan(-1/(gamma + i beta)) (+ k pi)`` and conjugates. [rad]
    """
    # phi_s = (1/2i) log((z - i)/(z + i)), z = gamma + i beta (beta > 0)
    zp = np.hypot(gamma, beta + 1.0)  # |z + i|
    zm = np.hypot(gamma, beta - 1.0)  # |z - i|, 0 for isotropic noise (no branch point)
    with np.errstate(divide="ignore"):
        eta = 0.5 * (np.log(zp) - np.log(zm))
    re = 0.5 * (np.arctan2(beta - 1.0, gamma) - np.arctan2(beta + 1.0, gamma))
    re = np.where(re <= -0.5 * np.pi, re + np.pi, re)  # to (-pi/2, pi/2]
    return re, eta


def _moments_gh(kappa, beta, gamma):
    """Raw moments (I0, I1, I2) by Gauss-Hermite in ``x = kappa sin(phi)``; 1-D inputs."""
    x = _GH_X
    k = kappa[:, None]
    e = np.arctan2(beta[:, None] * x, np.sqrt((k - x) * (k + x)) + gamma[:, None] * x)
    i0 = np.full(kappa.shape, _GH_W.sum())
    i1 = e @ _GH_W
    i2 = (e * e) @ _GH_W
    return i0, i1, i2


def _window(kappa):
    """Inner window ``wc``, integration window ``win`` and widest uniform panel ``hu``.

    Regimes: ``kappa < _KAPPA_MID``: ``_N_UNIFORM`` panels on (-pi, pi) (weight scale
    1/kappa >= 0.26); ``_KAPPA_MID <= kappa < _KAPPA_FULL``: ``_N_UNIFORM`` panels on
    |phi| <= 12/kappa and ``_N_OUTER`` on each remaining arc; ``kappa >= _KAPPA_FULL``:
    ``_N_UNIFORM`` panels on the window |phi| <= 12/kappa. [rad]
    """
    with np.errstate(divide="ignore"):
        wc = np.minimum(np.pi, _WIN / kappa)
    full = kappa < _KAPPA_FULL
    win = np.where(full, np.pi, wc)
    hu = 2.0 * wc / _N_UNIFORM
    hu = np.where(full, np.maximum(hu, (np.pi - wc) / _N_OUTER), hu)
    return wc, win, hu


def _uniform_breakpoints(kappa):
    """Uniform breakpoints of every regime of :func:`_window` in one array. [rad]

    The row layout is the same for all regimes (``_N_UNIFORM + 1 + 2 _N_OUTER``
    breakpoints); where a regime has no outer arcs they collapse onto the window ends
    (zero-width panels, dropped by :func:`_moments_gl`). Returns the breakpoints and
    the window ``win``.
    """
    wc, win, _ = _window(kappa)
    outer = np.minimum(wc[:, None] + (np.pi - wc)[:, None] * _T_OUTER, win[:, None])
    brk = np.concatenate([-outer[:, ::-1], wc[:, None] * _T_UNIFORM, outer], axis=1)
    return brk, win


def _sincos_small(t, s, c):
    """``sin(t), cos(t)`` for ``|t| <= 0.4``, written to ``s`` and ``c``: a Taylor
    polynomial (error < 1e-18) and ``cos t = sqrt(1 - sin^2 t)`` (``cos t >= 0.92``
    there, so no cancellation)."""
    u = np.multiply(t, t, out=c)
    np.multiply(u, _SIN_TAYLOR[-1], out=s)
    s += _SIN_TAYLOR[-2]
    for a in _SIN_TAYLOR[-3::-1]:
        s *= u
        s += a
    s *= t
    np.multiply(s, s, out=c)
    np.subtract(1.0, c, out=c)
    np.sqrt(c, out=c)
    return s, c


def _moments_gl(kappa, beta, gamma, nj):
    """Raw moments (I0, I1, I2) by composite Gauss-Legendre in ``phi``; 1-D inputs.

    ``nj`` (int array, >= 0) is the number of graded breakpoints per side of each branch
    point, per point. The points may be in any regime of :func:`_window`: each point's
    breakpoints are one row of a padded array (the padding collapses onto the window
    ends); after sorting, the zero-width panels are dropped and the remaining panels of
    all points are evaluated as one flat (panels, nodes) array and summed per point with
    ``bincount``. Processed in chunks of points to bound memory.
    """
    npts = kappa.size
    njmax = int(nj.max())
    npan = _N_UNIFORM + 2 * _N_OUTER + 5 * njmax
    chunk = max(1, _CHUNK_NODES // (npan * _GL_N))
    out = np.empty((3, npts))
    work = _Work(min(chunk, npts) * npan)
    for lo in range(0, npts, chunk):
        sl = slice(lo, min(npts, lo + chunk))
        k, b, g = kappa[sl], beta[sl], gamma[sl]
        brk = _breakpoints(k, b, g, nj[sl], njmax)
        out[:, sl] = _panel_moments(_Panels.of(brk), k, b, g, work)
    return out[0], out[1], out[2]


class _Work:
    """The node arrays of :func:`_panel_moments`, allocated once and reused by every chunk.

    A fresh array of a chunk's size (about 800 kB) is mapped from the operating system
    and faults in page by page on first use: allocated per chunk, six calls on 1e5
    points took 219,000 page faults and 1.3 s of system time (39,000 and 0.3 s reused).

    Parameters
    ----------
    panels : int
        The most panels of a chunk.
    """

    def __init__(self, panels: int):
        self._full = np.empty((6, panels * _GL_N))
        self._half = np.empty((4, panels * _GL_HALF))

    def arrays(self, panels: int):
        """Six ``(panels, _GL_N)`` and four ``(panels, _GL_HALF)`` work arrays (views)."""
        full = [a[:panels * _GL_N].reshape(panels, _GL_N) for a in self._full]
        half = [a[:panels * _GL_HALF].reshape(panels, _GL_HALF) for a in self._half]
        return full, half


def _graded_breakpoints(beta, gamma, nj, njmax):
    """Breakpoints graded towards the real parts ``+- k pi`` of the branch points. [rad]

    Steps ``(eta/2) _GRADE^j``, ``j < nj`` (per point), on both sides of the branch point
    ``phr``, of its copy ``c_in`` on the other side of the circle, and on the inner side
    of the copy ``c_out`` just outside; the ``njmax - nj`` unused steps are pushed outside
    the window, so that they collapse onto its ends. Returns ``5 njmax`` columns.
    """
    phr, eta = _branch_points(beta, gamma)
    # copies phr + k pi: phr and c_in lie in [-pi, pi]; c_out lies just outside
    # and only its inner side matters (it limits the panels near the ends)
    pos = phr >= 0.0
    c_in = np.where(pos, phr - np.pi, phr + np.pi)[:, None]
    c_out = np.where(pos, phr + np.pi, phr - np.pi)[:, None]
    sgn_out = np.where(pos, -1.0, 1.0)[:, None]
    j = np.arange(njmax)
    steps = np.where(j < nj[:, None], 0.5 * eta[:, None] * _GRADE ** j, 4.0 * np.pi)
    phr = phr[:, None]
    return [phr - steps, phr + steps, c_in - steps, c_in + steps, c_out + sgn_out * steps]


def _breakpoints(kappa, beta, gamma, nj, njmax):
    """Sorted panel breakpoints of each point, one padded row per point. [rad]

    The uniform breakpoints of :func:`_uniform_breakpoints` and, when ``njmax > 0``, the
    graded ones of :func:`_graded_breakpoints`, clipped to the window.
    """
    brk, win = _uniform_breakpoints(kappa)
    if njmax > 0:
        brk = np.concatenate([brk] + _graded_breakpoints(beta, gamma, nj, njmax), axis=1)
    np.clip(brk, -win[:, None], win[:, None], out=brk)
    brk.sort(axis=1)
    return brk


@dataclass(frozen=True)
class _Panels:
    """The non-empty quadrature panels of a set of points, flattened.

    Attributes
    ----------
    pid : ndarray
        Point (row) of each panel, in row order. [-]
    half : ndarray
        Half-width of each panel. [rad]
    mid : ndarray
        Midpoint of each panel, shape ``(panels, 1)``. [rad]
    n : int
        Number of points.
    """

    pid: np.ndarray
    half: np.ndarray
    mid: np.ndarray
    n: int

    @classmethod
    def of(cls, brk):
        """The panels between the sorted breakpoint rows ``brk``, zero-width ones dropped."""
        half = 0.5 * (brk[:, 1:] - brk[:, :-1])
        keep = half > 0.0
        pid = np.nonzero(keep)[0]  # point of each kept panel (rows in order)
        half = half[keep]
        mid = (brk[:, :-1][keep] + half)[:, None]
        return cls(pid=pid, half=half, mid=mid, n=brk.shape[0])

    def node_sincos(self, sp, cp, half):
        """``sin(phi), cos(phi)`` at the nodes ``mid + half x``, written to ``sp``, ``cp``
        (shape ``(panels, _GL_N)``); ``half``: four ``(panels, _GL_HALF)`` work arrays.

        Trig of the panel midpoint only, by the addition theorem (every panel lies
        inside a uniform one, so ``|half x| <= max(hu)/2 < 0.4``); the rule's nodes are
        symmetric, so the offsets' sines and cosines are those of the positive half
        (``sin(mid -+ t) = sm ct -+ cm st``, ``cos(mid -+ t) = cm ct +- sm st``).
        """
        t, ds, dc, b = half
        np.multiply(self.half[:, None], _GL_XP, out=t)
        _sincos_small(t, ds, dc)
        sm, cm = np.sin(self.mid), np.cos(self.mid)
        lo, hi = slice(_GL_HALF - 1, None, -1), slice(_GL_HALF, None)
        a = np.multiply(sm, dc, out=t)
        np.multiply(cm, ds, out=b)
        np.add(a, b, out=sp[:, hi])
        np.subtract(a, b, out=sp[:, lo])
        np.multiply(cm, dc, out=a)
        np.multiply(sm, ds, out=b)
        np.subtract(a, b, out=cp[:, hi])
        np.add(a, b, out=cp[:, lo])
        return sp, cp


def _scaled_weight(kk, sp, cp, f, m):
    """``f_kappa(phi) sqrt(2 pi)`` at the nodes, from ``sin(phi)``, ``cos(phi)``, written
    to ``f`` (``m``: a work array of the same shape). [1/rad]

    ``f sqrt(2 pi) = exp(-kappa^2/2)/sqrt(2 pi) + m Phi(m) exp(-(kappa sin)^2/2)``,
    ``m = kappa cos(phi)``: no overflow anywhere; for ``m < 0`` the two terms cancel, but
    only to absolute errors of order ``1e-16 exp(-kappa^2/2)`` (negligible). ``Phi(m)``
    is taken as 1 for ``m >= _M_ONE`` (it is within 1e-17 of it there) and computed
    only at the other nodes.
    """
    np.multiply(kk, cp, out=m)
    np.copyto(f, m)
    low = m < _M_ONE
    if low.any():
        f[low] *= ndtr(m[low])
    np.multiply(kk, sp, out=m)
    m *= m
    m *= -0.5
    f *= np.exp(m, out=m)
    f += np.exp(-0.5 * kk * kk) / _SQRT2PI
    return f


def _panel_moments(panels, kappa, beta, gamma, work=None):
    """Raw moments ``(I0, I1, I2)`` per point, shape ``(3, n)``: Gauss-Legendre on ``panels``.

    ``work``: a :class:`_Work` of at least the panels' count (a fresh one by default).
    """
    pid = panels.pid
    npan = pid.size
    (sp, cp, f, m, e, tmp), half = (work or _Work(npan)).arrays(npan)
    panels.node_sincos(sp, cp, half)
    kk = kappa[pid, None]
    _scaled_weight(kk, sp, cp, f, m)
    np.multiply(gamma[pid, None], sp, out=tmp)
    tmp += cp
    np.multiply(beta[pid, None], sp, out=m)
    np.arctan2(m, tmp, out=e)
    wh = panels.half * (1.0 / _SQRT2PI)
    out = np.empty((3, panels.n))
    out[0] = np.bincount(pid, weights=(f @ _GL_W) * wh, minlength=panels.n)
    f *= e
    out[1] = np.bincount(pid, weights=(f @ _GL_W) * wh, minlength=panels.n)
    f *= e
    out[2] = np.bincount(pid, weights=(f @ _GL_W) * wh, minlength=panels.n)
    return out


def _is_high_snr(kappa, beta, gamma):
    """Points of the Gauss-Hermite class: ``kappa >= _KAPPA_HI`` and far branch points.

    The distance of the branch points from the origin in ``x = kappa sin(phi)`` is
    ``kappa |sin(phi_s)| = kappa / sqrt|z^2 + 1|``, ``z = gamma + i beta``.
    """
    zz = np.hypot(gamma, beta + 1.0) * np.hypot(gamma, beta - 1.0)
    with np.errstate(divide="ignore"):
        rs = kappa / np.sqrt(zz)
    return (kappa >= _KAPPA_HI) & (rs >= _RS_HI)


def _graded_counts(kappa, beta, gamma):
    """Graded breakpoints per side of a branch point, ``nj`` (int), of each point.

    Steps ``(eta/2) _GRADE^j``, ``j < nj``, reaching the widest uniform panel; none when
    the branch points are farther than two panels from the real axis; at most ``_J_MAX``.
    """
    _, _, hu = _window(kappa)
    _, eta = _branch_points(beta, gamma)
    with np.errstate(divide="ignore"):
        nj = np.ceil(np.log(np.maximum(2.0 * hu / eta, 1.0)) / np.log(_GRADE))
    nj = nj.astype(int) + 1
    return np.where(eta >= 2.0 * hu, 0, np.minimum(nj, _J_MAX))


def _moments_composite(kappa, beta, gamma):
    """Raw moments (I0, I1, I2) of the composite Gauss-Legendre class; 1-D inputs.

    One group for ``nj <= _NJ_GROUP`` (all points of usual noise shapes), then groups
    of ``_NJ_GROUP``: bounds the padding of the breakpoint rows.
    """
    nj = _graded_counts(kappa, beta, gamma)
    r0 = np.empty(kappa.size)
    r1 = np.empty(kappa.size)
    r2 = np.empty(kappa.size)
    key = np.maximum(nj - 1, 0) // _NJ_GROUP
    for kv in np.unique(key):
        sel = key == kv
        r0[sel], r1[sel], r2[sel] = _moments_gl(kappa[sel], beta[sel], gamma[sel], nj[sel])
    return r0, r1, r2


def _raw_moments(u1, u2, s1, s2, r):
    """Raw moments ``(I0, I1, I2)`` of the error: integrals of ``f``, ``e f``, ``e^2 f``.

    ``I0`` is the total probability (1 up to quadrature and rounding error).

    Parameters
    ----------
    u1, u2, s1, s2, r : array_like
        As in :func:`exact_moments`.

    Returns
    -------
    i0, i1, i2 : ndarray
        Broadcast shape of the inputs. [-], [rad], [rad^2]
    """
    arrs = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (u1, u2, s1, s2, r)))
    shape = arrs[0].shape
    u1, u2, s1, s2, r = (a.ravel() for a in arrs)
    i0 = np.empty(u1.size)
    i1 = np.empty(u1.size)
    i2 = np.empty(u1.size)
    if u1.size == 0:
        return i0.reshape(shape), i1.reshape(shape), i2.reshape(shape)
    with np.errstate(under="ignore"):
        kappa, beta, gamma = _reduced_parameters(u1, u2, s1, s2, r)
        hi = _is_high_snr(kappa, beta, gamma)
        if hi.any():
            i0[hi], i1[hi], i2[hi] = _moments_gh(kappa[hi], beta[hi], gamma[hi])
        lo = ~hi
        if lo.any():
            idx = np.flatnonzero(lo)
            i0[idx], i1[idx], i2[idx] = _moments_composite(kappa[lo], beta[lo], gamma[lo])
    return i0.reshape(shape), i1.reshape(shape), i2.reshape(shape)


def exact_moments(u1, u2, s1, s2, r):
    """Exact mean and variance of the wrapped angle error (seed eqs. (3), (4)).

    The error is ``e = wrap(atan2(U1, U2) - alpha0)`` wrapped to (-pi, pi], where
    ``U1 = u1 + n1``, ``U2 = u2 + n2``, ``(u1, u2) = A (sin(alpha0), cos(alpha0))`` and
    ``(n1, n2)`` is zero-mean Gaussian with covariance
    ``[[s1^2, r s1 s2], [r s1 s2, s2^2]]``. The seed's 2-D integrals over the bivariate
    normal are reduced to 1-D integrals over the projected-normal (offset normal)
    density of the angle (Wang & Gelfand 2013), evaluated by fixed Gauss-Hermite /
    composite Gauss-Legendre rules as array operations; see the module docstring.

    Parameters
    ----------
    u1 : array_like
        Noiseless amplitude ``A sin(alpha0)`` of pick-off 1. [V]
    u2 : array_like
        Noiseless amplitude ``A cos(alpha0)`` of pick-off 2. [V]
    s1 : array_like
        Noise standard deviation on U1, > 0. [V]
    s2 : array_like
        Noise standard deviation on U2, > 0. [V]
    r : array_like
        Correlation of the two noises, |r| < 1. [-]

    Returns
    -------
    mean : ndarray
        ``E[e]``, broadcast shape of the inputs (0-d for scalar inputs). [rad]
    var : ndarray
        ``Var[e]``, same shape. [rad^2]

    Notes
    -----
    Inputs are not validated (the caller does it): ``s1, s2 > 0``, ``|r| < 1`` and
    ``(u1, u2) != (0, 0)`` are assumed. Only the ratios ``s/A`` matter. Accuracy
    against a 30-digit mpmath integration of the general density, over 424 cases with
    ``s/A`` in [1e-7, 10], ``|r| <= 0.99``, ``s2/s1`` in [0.1, 10]: worst 3e-13 relative
    on the standard deviation and 1e-13 of the standard deviation on the mean (tests
    pin 1e-8). Strongly anisotropic noise (near-singular covariance) costs more graded
    panels but stays accurate.
    For ``s/A -> 0`` the variance tends to the linear one ``st^2/A^2`` and the mean to
    the second-order bias; for ``s/A -> inf`` the error tends to uniform
    (std ``pi/sqrt(3)``).
    """
    i0, i1, i2 = _raw_moments(u1, u2, s1, s2, r)
    mean = np.asarray(i1 / i0)
    var = np.asarray(np.maximum(i2 / i0 - mean * mean, 0.0))
    return mean, var


def exact_coverage(t, u1, u2, s1, s2, r, *, panels=12):
    """Probability that the wrapped angle error lies within +-t: P(|e| <= t). [-]

    The error is an increasing map of the whitened angle phi (module docstring),
    e(phi) = atan2(beta sin phi, cos phi + gamma sin phi), whose inverse is
    phi(e) = atan2(sin e, beta cos e - gamma sin e); so P(|e| <= t) is the integral of
    the isotropic density f_kappa over [phi(-t), phi(t)]. It is computed with composite
    20-point Gauss-Legendre on that interval clipped to the window |phi| <= min(pi,
    14/kappa) (outside it the mass is below exp(-90)), normalised by the same rule over
    the whole window. Used for coverage-probability targets with the exact statistics.

    Parameters
    ----------
    t : array_like
        Half-width of the interval, 0 < t. [rad]
    u1, u2, s1, s2, r : array_like
        As for :func:`exact_moments`.

    Returns
    -------
    ndarray
        Coverage probability, broadcast shape. [-]
    """
    t, u1, u2, s1, s2, r = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (t, u1, u2, s1, s2, r)))
    kappa, beta, gamma = _reduced_parameters(u1, u2, s1, s2, r)
    tt = np.minimum(t, np.pi)
    phi_hi = np.arctan2(np.sin(tt), beta * np.cos(tt) - gamma * np.sin(tt))
    phi_lo = np.arctan2(-np.sin(tt), beta * np.cos(tt) + gamma * np.sin(tt))
    with np.errstate(divide="ignore"):
        w = np.minimum(np.pi, 14.0 / kappa)
    lo = np.maximum(phi_lo, -w)
    hi = np.minimum(phi_hi, w)
    inside = _weight_integral(kappa, lo, np.maximum(hi, lo), panels)
    total = _weight_integral(kappa, -w, w, panels)
    p = np.where(t >= np.pi, 1.0, inside / total)
    return np.clip(p, 0.0, 1.0)


def _weight_integral(kappa, lo, hi, panels):
    """Integral of ``f_kappa`` over ``[lo, hi]`` by ``panels`` uniform 20-point Gauss-Legendre panels. [-]

    ``kappa``, ``lo`` and ``hi`` broadcast; ``lo <= hi`` [rad].
    """
    x, wts = np.polynomial.legendre.leggauss(20)
    edges = lo[..., None] + (hi - lo)[..., None] * np.linspace(0.0, 1.0, panels + 1)
    a, b = edges[..., :-1, None], edges[..., 1:, None]
    phi = 0.5 * (a + b) + 0.5 * (b - a) * x
    f = _weight(kappa[..., None, None], phi)
    return np.sum(0.5 * (b - a) * wts * f, axis=(-1, -2))
