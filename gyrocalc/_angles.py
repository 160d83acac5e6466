"""Angles: the one wrap to (-pi, pi] the package uses (numpy only, pure)."""

from __future__ import annotations

import numpy as np

__all__ = ["wrap_angle"]

_TWO_PI = 2.0 * np.pi


def wrap_angle(x):
    """Wrap an angle to the half-open interval ``(-pi, pi]``.

    Parameters
    ----------
    x : float or array_like
        Angle(s) [rad].

    Returns
    -------
    float or numpy.ndarray
        ``x + 2 pi k`` with integer ``k`` such that the result lies in
        ``(-pi, pi]`` [rad].  Exactly ``-pi`` maps to ``+pi``.  A float is
        returned for scalar input, an array otherwise.

    Notes
    -----
    Values already in range are returned unchanged (bit-exact); the others are
    ``pi - remainder(pi - x, 2 pi)``. For ``t = pi - x`` in ``[0, 4 pi)`` (every
    ``x`` in ``(-3 pi, pi]``, the difference of an ``atan2`` and an angle in
    ``[0, 2 pi)``) that remainder is ``t`` or ``t - 2 pi``, the latter exact by
    Sterbenz's lemma, so it is taken without ``np.remainder`` (a third of the cost of
    a simulated estimate at M = 1); the rest go through ``np.remainder``. The
    results are those of ``np.remainder`` everywhere, bit for bit.
    """
    arr = np.asarray(x, dtype=float)
    inside = (arr > -np.pi) & (arr <= np.pi)
    t = np.atleast_1d(np.subtract(np.pi, arr))
    np.subtract(t, _TWO_PI, out=t, where=t >= _TWO_PI)
    odd = ~((t >= 0.0) & (t < _TWO_PI))   # beyond [0, 4 pi) before the step, and NaN
    if odd.any():
        t[odd] = np.remainder(np.pi - np.atleast_1d(arr)[odd], _TWO_PI)
    y = np.subtract(np.pi, t, out=t).reshape(arr.shape)
    # np.remainder can round up to exactly 2*pi for tiny negative arguments,
    # which would give -pi: move that (and anything rounding below) to +pi.
    np.add(y, _TWO_PI, out=y, where=y <= -np.pi)
    np.subtract(y, _TWO_PI, out=y, where=y > np.pi)
    np.copyto(y, arr, where=inside)
    if y.ndim == 0:
        return float(y)
    return y
