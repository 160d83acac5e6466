"""wrap_angle's shortcut (no np.remainder for pi - x in [0, 4 pi)) against the remainder formula, bit for bit."""

import math
import warnings

import numpy as np
import pytest

from gyrocalc._angles import wrap_angle

PI = math.pi


def _by_remainder(x):
    """The wrap as written before the shortcut: pi - remainder(pi - x, 2 pi) outside (-pi, pi]."""
    arr = np.asarray(x, dtype=float)
    inside = (arr > -PI) & (arr <= PI)
    y = np.where(inside, arr, PI - np.remainder(PI - arr, 2.0 * PI))
    y = np.where(y <= -PI, y + 2.0 * PI, y)
    return np.where(y > PI, y - 2.0 * PI, y)


def _edges():
    k = np.arange(-40, 41) * PI
    return np.concatenate([k, np.nextafter(k, -np.inf), np.nextafter(k, np.inf),
                           [0.0, -0.0, 1e-300, -1e-300, 5e-324, -5e-324, 1e-17, -1e-17, 1e300, -1e300]])


@pytest.mark.parametrize("x", [
    _edges(),
    np.random.default_rng(1).uniform(-3 * PI, PI, 200_000),     # an atan2 minus an angle in [0, 2 pi)
    np.random.default_rng(2).uniform(-60.0, 60.0, 200_000),     # beyond the shortcut's range
    np.random.default_rng(3).normal(0.0, 1e8, 20_000),
], ids=["edges", "atan2-minus-angle", "wide", "huge"])
def test_wrap_equals_the_remainder_formula_bit_for_bit(x):
    got = wrap_angle(x)
    want = _by_remainder(x)
    assert got.shape == want.shape
    assert np.array_equal(got.view(np.int64), want.view(np.int64))
    assert np.all((got > -PI) & (got <= PI))


def test_wrap_scalars_shapes_and_non_finite():
    for s in (-PI, 3 * PI, -3 * PI, np.nextafter(-3 * PI, 0.0), 7.0, -0.0):
        got = wrap_angle(s)
        assert isinstance(got, float)
        assert np.float64(got).view(np.int64) == np.float64(_by_remainder(s)).view(np.int64)
    m = np.random.default_rng(4).uniform(-3 * PI, PI, (3, 4, 5))
    assert np.array_equal(wrap_angle(m), _by_remainder(m))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        got = wrap_angle(np.array([np.nan, np.inf, -np.inf, 1.0]))
    assert np.isnan(got[:3]).all() and got[3] == 1.0
