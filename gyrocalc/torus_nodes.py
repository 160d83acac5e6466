"""The nodes of the worst-case coefficient table: the torus search, many M at once.

:func:`gyrocalc.quantiser.torus_worst` searches one design point at a time: a grid of
fractional positions of the two channels, the quantiser's moments and covariance series
at each, and rounds of refinement around the best. For the table
(:mod:`gyrocalc.torus_table`) every node shares its per-sample noise s and correlation
rho with a whole row of samples-per-estimate values M (x = 1/M), and the channels'
moments at a position do not depend on M at all: the mean-square matrix of the two
estimate errors is

    K(phi1, phi2; x) = b b^T + x V,    b = (b(phi1), b(phi2)),
    V = [[v(phi1), c(phi1, phi2)], [c(phi1, phi2), v(phi2)]],

with b, v a sample's bias and variance and c the two channels' covariance (the
tetrachoric series of :mod:`gyrocalc.quantiser`). :func:`node_values` evaluates the
moments once per position and lambda_max(K) for every x at once: the same grid and the
same refinement (three best points per x, four rounds of a 9 x 9 grid, each four times
finer) as :func:`~gyrocalc.quantiser.torus_worst`, from the same first grid. Used by
``tools/make_coefficient_table.py`` and by the tests that regenerate a sample of nodes.
"""

from __future__ import annotations

import math

import numpy as np

from .quantiser import (_GRID_GRADED, _GRID_UNIFORM, _hermite_sums, _series_terms, _series_weights, _torus_grid,
                        classical_w, is_classical, sample_moments)

__all__ = ["node_values", "GRID_UNIFORM", "GRID_GRADED", "ROUNDS"]

#: first grid per channel: uniform positions, graded at the noise's scale around the
#: threshold (the direct search's)
GRID_UNIFORM = _GRID_UNIFORM
GRID_GRADED = _GRID_GRADED
#: refinement rounds (each a 9 x 9 grid around the three best points, 4 times finer)
ROUNDS = 4
_CANDIDATES = 3
_OFFSETS = np.linspace(-1.0, 1.0, 9)


def _channel(q, s, nterms):
    """Bias b, variance v [LSB, LSB^2] and the Hermite sums (q.size, nterms) at positions q."""
    flat = np.ravel(q)
    mean, var = sample_moments(flat, np.full(flat.size, s))
    h = None
    if nterms:
        big = np.full(flat.size, np.inf)
        h = _hermite_sums(flat, np.full(flat.size, s), -big, big, nterms)
    return (mean - flat).reshape(q.shape), var.reshape(q.shape), h if h is None else h.reshape(q.shape + (nterms,))


def _lambda(b1, v1, b2, v2, c, x):
    """lambda_max of b b^T + x V, broadcasting (x along the leading axis the caller sets). [LSB^2]"""
    k11 = b1 * b1 + x * v1
    k22 = b2 * b2 + x * v2
    k12 = b1 * b2 + x * c
    return 0.5 * (k11 + k22) + np.sqrt(0.25 * (k11 - k22) ** 2 + k12 * k12)


def _wrap(p):
    return (p + 0.5) % 1.0 - 0.5


def _row(s, rho, xs, grid):
    """The largest lambda_max over the torus for one (s, rho) and every x in ``xs``. [LSB^2]

    ``grid``: the first grid's positions with their moments and Hermite sums.
    """
    p, b, v, h = grid
    nterms = _series_terms(rho) if rho != 0 else 0
    wts = _series_weights(rho, nterms) if nterms else None
    c = (h[:, :nterms] * wts) @ h[:, :nterms].T if nterms else np.zeros((p.size, p.size))
    g = p.size
    # the first grid, every x: (x, G, G), in chunks of x to bound the memory
    top = np.empty((xs.size, _CANDIDATES), dtype=int)
    best = np.empty((xs.size, _CANDIDATES))
    for lo in range(0, xs.size, 64):
        xx = xs[lo:lo + 64, None, None]
        lam = _lambda(b[:, None], v[:, None], b[None, :], v[None, :], c, xx).reshape(xx.shape[0], -1)
        t = np.argpartition(lam, -_CANDIDATES, axis=1)[:, -_CANDIDATES:]
        top[lo:lo + 64] = t
        best[lo:lo + 64] = np.take_along_axis(lam, t, axis=1)
    c1, c2 = p[top // g], p[top % g]                                     # (x, cand)
    step = min(1.0 / GRID_UNIFORM, 14.0 / (GRID_GRADED - 1) * min(s, 0.5))
    xcol = xs[:, None, None, None]
    for _ in range(ROUNDS):
        # the 9 x 9 grids around each (x, candidate); many x share a centre: each
        # distinct centre's moments and covariances are computed once
        pairs, back = np.unique(np.stack([c1.ravel(), c2.ravel()], axis=1), axis=0, return_inverse=True)
        back = np.ravel(back).reshape(c1.shape)
        u1 = _wrap(pairs[:, 0, None] + step * _OFFSETS)                  # (pairs, 9)
        u2 = _wrap(pairs[:, 1, None] + step * _OFFSETS)
        b1, v1, h1 = _channel(u1, s, nterms)
        b2, v2, h2 = _channel(u2, s, nterms)
        cc = np.matmul(h1 * wts, np.swapaxes(h2, -1, -2))[back] if nterms else 0.0   # (x, cand, 9, 9)
        i1 = i2 = back
        q1, q2 = u1[back], u2[back]
        ub1, uv1, ub2, uv2 = b1[i1], v1[i1], b2[i2], v2[i2]
        lam = _lambda(ub1[..., :, None], uv1[..., :, None], ub2[..., None, :], uv2[..., None, :], cc, xcol)                                               # (x, cand, 9, 9)
        flat = lam.reshape(xs.size, _CANDIDATES, -1)
        k = flat.argmax(axis=2)
        val = np.take_along_axis(flat, k[..., None], axis=2)[..., 0]
        better = val > best
        c1 = np.where(better, np.take_along_axis(q1, (k // 9)[..., None], axis=2)[..., 0], c1)
        c2 = np.where(better, np.take_along_axis(q2, (k % 9)[..., None], axis=2)[..., 0], c2)
        best = np.maximum(best, val)
        step /= 4.0
    return best.max(axis=1)


def node_values(s: float, rhos, xs) -> np.ndarray:
    """The worst-case coefficient w at one per-sample noise, for rows of rho and x.

    Parameters
    ----------
    s : float
        Per-sample noise of both channels, >= 0. [LSB]
    rhos : array_like
        Correlations of the two channels' per-sample noise (1-D). [-]
    xs : array_like
        x = 1/M, in [0, 1] (1-D; 0 is M = inf, the bias alone). [-]

    Returns
    -------
    ndarray, shape (len(rhos), len(xs))
        w = sqrt(max over the torus of lambda_max(K)), as
        :func:`gyrocalc.quantiser.torus_worst` for s1 = s2 = s, M = 1/x; the classical
        coefficient where the noise dithers (:func:`gyrocalc.quantiser.is_classical`),
        and sqrt(1/2) at s = 0 (the rounding's bias is at most 1/2 LSB in each
        channel, its variance zero). [LSB]
    """
    rhos = np.atleast_1d(np.asarray(rhos, dtype=float))
    xs = np.atleast_1d(np.asarray(xs, dtype=float))
    out = np.empty((rhos.size, xs.size))
    if s == 0.0:
        out[:] = math.sqrt(0.5)
        return out
    cls = is_classical(s, s, rhos)
    with np.errstate(divide="ignore"):
        m = np.where(xs > 0, 1.0 / np.where(xs > 0, xs, 1.0), np.inf)
    out[cls] = classical_w(s, s, rhos[cls, None], m[None, :])
    rest = np.flatnonzero(~cls)
    if rest.size:
        nmax = max((_series_terms(float(r)) for r in rhos[rest] if r != 0), default=0)
        p = _torus_grid(np.array([s]), GRID_UNIFORM, GRID_GRADED)[0]
        grid = (p, *_channel(p, s, nmax))
        for i in rest:
            out[i] = np.sqrt(_row(s, float(rhos[i]), xs, grid))
    return out
