"""Small array helpers shared by the Monte Carlo and the read-out simulator (private)."""

from __future__ import annotations

import numpy as np

from ._api import shown_value


def _rowdot(a, b):
    """Sum of products along the last axis.

    ``np.einsum`` uses numpy's own SIMD loops; ``np.vecdot``/``np.dot`` call
    the (possibly multi-threaded) BLAS ``ddot``, whose speed collapses when
    the cores are shared with other work.
    """
    return np.einsum("...i,...i->...", a, b)


def _check_int(name, value, minimum):
    """An integer argument (numpy integers too) of at least ``minimum``.

    Raises :class:`~gyrocalc.errors.InputTypeError` (a TypeError) for a non-integer and
    :class:`~gyrocalc.errors.SpecError` (a ValueError) below the minimum.
    """
    from .errors import InputTypeError, SpecError

    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputTypeError(f"{name} must be an integer, got {shown_value(value)}")
    if value < minimum:
        raise SpecError(f"{name} must be >= {minimum}, got {value}")
    return int(value)




def _first_bad(name, a, bad) -> str:
    """``name = value`` of the first offending element (its index for an array)."""
    idx = np.argwhere(bad)[0]
    where = "" if a.ndim == 0 else "[" + ", ".join(str(int(i)) for i in idx) + "]"
    return f"{name}{where} = {float(a[tuple(idx)]):g}"


def check_noise_args(u1, u2, s1, s2, r):
    """The arguments of the two-channel angle-error statistics, checked in one place.

    Numbers, numpy scalars and arrays (broadcast like numpy) are accepted; the
    envelopes and standard deviations must be finite, the deviations >= 0 and the
    correlation |r| < 1 (a covariance matrix; r = +-1 is degenerate).

    Parameters
    ----------
    u1, u2 : array_like
        Noiseless envelope amplitudes. [V]
    s1, s2 : array_like
        Noise standard deviations on U1 and U2. [V]
    r : array_like
        Noise correlation. [-]

    Returns
    -------
    tuple of ndarray
        The five as float arrays of the broadcast shape.

    Raises
    ------
    SpecError
        A ValueError naming the first offending argument and value.
    InputTypeError
        For arguments that are not numbers (a TypeError), or that do not broadcast.
    """
    from .errors import InputTypeError, SpecError

    names = ("u1", "u2", "s1", "s2", "r")
    arrs = []
    for name, v in zip(names, (u1, u2, s1, s2, r)):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise InputTypeError(f"{name} must be a number or an array of numbers, got {shown_value(v)}") from None
        arrs.append(a)
    try:
        arrs = np.broadcast_arrays(*arrs)
    except ValueError:
        raise InputTypeError("u1, u2, s1, s2, r do not broadcast together: shapes "
                             + ", ".join(str(a.shape) for a in arrs)) from None
    for name, a in zip(names, arrs):
        bad = ~np.isfinite(a)
        if bad.any():
            raise SpecError(f"inputs must be finite, got {_first_bad(name, a, bad)}")
    for name, a in zip(names[2:4], arrs[2:4]):
        bad = a < 0
        if bad.any():
            raise SpecError(f"noise standard deviations must be >= 0, got {_first_bad(name, a, bad)}")
    bad = np.abs(arrs[4]) >= 1
    if bad.any():
        raise SpecError(f"correlation must satisfy |r| < 1, got {_first_bad('r', arrs[4], bad)}")
    return tuple(arrs)


def _readonly(a):
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a
