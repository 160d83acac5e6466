"""The sine scheme's bound at a cost that does not grow with M.

The chord bound's nodes and weights come from the distribution of the scheme's signal
values (:func:`gyrocalc.stages.demodulator.sine_distribution`: one carrier period for a
rational f0/f_s, bins of c for an incoherent one), and the clipped arc from an upper bound
over the scheme's bins (:func:`gyrocalc.quantiser._arc_bound`). The references below are
the implementations these replaced, kept here as they were: the samples themselves.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from gyrocalc import quantiser as Q
from gyrocalc.stages.demodulator import crest_distribution, crest_phases, sine_distribution, sine_phases

DATA = Path(__file__).parent / "data"


def _reference_nodes(phases, factor=2.0, nodes_below=7):
    """phases_bound_nodes as it was: every sample's weight through the chord's hats."""
    w = np.abs(np.asarray(phases[1], dtype=float))
    w = w[w > 0]
    w1 = float(w.sum())
    x = w / w1
    xmax = float(x.max())
    xs = np.sort(x)
    if np.count_nonzero(xs[1:] != xs[:-1]) + 1 <= nodes_below + 1:
        nodes = np.unique(xs)
        a = np.array([w1 * w[x == v].sum() for v in nodes])
        return 1.0 / nodes, a, float(np.dot(w, w)), w1
    nodes = np.concatenate([[0.0], xmax / factor ** np.arange(nodes_below, -1, -1)])
    j = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, nodes.size - 2)
    t = np.clip((x - nodes[j]) / (nodes[j + 1] - nodes[j]), 0.0, 1.0)
    a = np.zeros(nodes.size)
    np.add.at(a, j, w1 * w * (1.0 - t))
    np.add.at(a, j + 1, w1 * w * t)
    m_nodes = np.where(nodes > 0, 1.0 / np.where(nodes > 0, nodes, 1.0), np.inf)
    keep = a > 0
    return m_nodes[keep], a[keep], float(np.dot(w, w)), w1


def _reference_arc_r(phases, u, s, cmin, cmax):
    """The clipped channel's largest RMS estimate error at inputs u, exactly as
    _clipping_arc computed it: every distinct sample value's moments. [LSB]"""
    mu, var = Q._estimate_mean_var(u, s, cmin, cmax, phases)
    return float(np.sqrt(np.max((mu - u) ** 2 + var)))


# (M, f0/f_s, carrier phase): above DIRECT_SAMPLES, rational (one period) and incoherent
# (binned), and below it (the samples themselves)
SCHEMES = [(100_000, 6e-4, 0.0), (300_000, 6e-4, 0.3), (2**17, 1.0 / 32.0, 0.1), (200_000, 0.1234567891234, 0.2),
           (70_001, math.pi / 100.0, 1.0), (960, 1.0 / 32.0, 0.0), (5000, 0.0311, 0.3)]


@pytest.mark.parametrize("m, ratio, phase", SCHEMES)
def test_chord_nodes_equal_the_samples_reduction(m, ratio, phase):
    ref = _reference_nodes(sine_phases(m, ratio, phase))
    got = Q.phases_bound_nodes(sine_distribution(m, ratio, phase))
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-12)
    # each weight to 1e-12 of their sum W1^2 (a cell's weight is a difference of sums)
    np.testing.assert_allclose(got[1], ref[1], rtol=0, atol=1e-12 * ref[3] ** 2)
    assert got[2] == pytest.approx(ref[2], rel=1e-12)
    assert got[3] == pytest.approx(ref[3], rel=1e-12)


def test_crest_nodes_and_distribution_at_any_m():
    m_nodes, a_nodes = Q.phases_bound_nodes(crest_distribution(2**20))[:2]
    np.testing.assert_allclose(m_nodes, [2.0**20], rtol=1e-15)
    np.testing.assert_allclose(a_nodes, [1.0], rtol=1e-15)
    small = crest_distribution(16)
    np.testing.assert_array_equal(small.count, [8.0, 8.0])
    big = crest_distribution(2**24 + 1)
    np.testing.assert_array_equal(big.count, [2.0**23, 2.0**23 + 1])
    assert big.gain == 1.0 / (2**24 + 1) and big.w1 == 1.0


def test_distribution_bytes_do_not_grow_with_m():
    sizes = [sine_distribution(m, 6e-4, 0.3).nbytes for m in (2**17, 2**20, 2**24)]
    assert max(sizes) == min(sizes) <= 5000 * 7 * 8          # one period of q = 5000
    incoherent = [sine_distribution(m, 0.1234567891234, 0.2).nbytes for m in (2**17, 2**20)]
    assert max(incoherent) <= 2**13 * 7 * 8                   # the bins


def test_distribution_below_direct_samples_is_the_samples():
    c, w = sine_phases(960, 1.0 / 32.0, 0.0)
    d = sine_distribution(960, 1.0 / 32.0, 0.0)
    vals, counts = np.unique(c, return_counts=True)
    np.testing.assert_array_equal(d.lo, vals)
    np.testing.assert_array_equal(d.count, counts)
    assert d.gain == float(np.dot(w, w)) and d.exact


def test_zero_crossing_samples_are_refused():
    with pytest.raises(ValueError, match="zero crossings"):
        sine_distribution(2**17, 0.5, math.pi / 2)


# the arc's rows: (M, f0/f_s, phase, s [LSB], bits, inputs lo..hi [LSB]); the exact
# model's cost is its distinct values x 600 inputs, so the schemes are short
ARCS = [(400, 6e-4, 0.0, 0.602, 6, 25.4, 25.6), (400, 6e-4, 0.0, 1.098, 6, 21.2, 25.6),
        (300, 0.0311, 0.3, 0.05, 4, 6.0, 6.4), (300, 0.0311, 0.3, 0.0, 4, 6.0, 6.4),
        (300, 0.1234567891234, 0.2, 0.3, 5, 10.0, 12.8)]
#: the stated looseness of the arc's bound over the exact model: at most this many LSB
#: more (the grid's cells are 1/1024 LSB; measured below 4e-4 LSB)
ARC_SLACK_LSB = 2e-3
#: ... and for a binned (incoherent, M > 2^16) scheme, whose cells are as wide as a bin's
#: inputs (measured below 1e-2 LSB at 25 LSB)
BINNED_SLACK_LSB = 2e-2


def _arc_inputs(lo, hi, bits):
    return lo + (hi - lo) * np.linspace(0.0, 1.0, 600), *(float(v) for v in Q.quantiser_levels(bits))


@pytest.mark.parametrize("m, ratio, phase, s, bits, lo, hi", ARCS)
def test_arc_bound_is_above_the_exact_model_and_close(m, ratio, phase, s, bits, lo, hi):
    u, cmin, cmax = _arc_inputs(lo, hi, bits)
    ph = sine_phases(m, ratio, phase)
    exact = _reference_arc_r(ph, u, s, cmin, cmax)
    bound = Q._arc_bound(sine_distribution(m, ratio, phase), u, s, cmin, cmax)
    assert exact <= bound <= exact + ARC_SLACK_LSB


@pytest.mark.slow
def test_arc_bound_of_binned_values_is_above_the_exact_model():
    from gyrocalc.stages.demodulator import _binned

    m, ratio, phase = 600, 0.1234567891234, 0.2
    u, cmin, cmax = _arc_inputs(24.0, 25.6, 6)
    d = _binned(m, ratio, phase)
    assert not d.exact and d.count.sum() == m
    for s in (0.7, 0.1):
        exact = _reference_arc_r(sine_phases(m, ratio, phase), u, s, cmin, cmax)
        # the cells are as wide as a bin's inputs (2^-12 of the peak: 1/160 LSB here)
        assert exact <= Q._arc_bound(d, u, s, cmin, cmax) <= exact + BINNED_SLACK_LSB


@pytest.mark.slow
def test_arc_bound_of_a_long_scheme_is_above_the_exact_model_of_its_values():
    # 10 MHz / 60 kHz: q = 500; M = 10^6 holds 2000 whole periods: the exact model summed
    # over the period's values with their weights' sums (as the old model summed the
    # samples' distinct values), at 500 values x 600 inputs
    u, cmin, cmax = _arc_inputs(21.2, 25.6, 6)
    d = sine_distribution(10**6, 6e-3, 0.0)
    assert d.count.sum() == 10**6 and d.lo.size <= 500
    for s in (1.098, 0.3):
        mu, var = np.zeros(u.size), np.zeros(u.size)
        for ck, sw, sw2 in zip(d.lo, d.sum_w, d.sum_w2):
            a, b = Q.sample_moments(u * ck, s, cmin, cmax)
            mu += sw * a
            var += sw2 * b
        exact = float(np.sqrt(np.max((mu - u) ** 2 + var)))
        assert exact <= Q._arc_bound(d, u, s, cmin, cmax) <= exact + ARC_SLACK_LSB


@pytest.mark.slow
def test_grid_parts_equal_the_sample_moments():
    k, i0, n = 1024, -40 * 1024, 80 * 1024
    y = (i0 + np.arange(n)) / k
    for s in (1.098, 0.3, 0.02, 0.0):
        mu, r, pos, _, neg = Q._grid_parts(k, i0, n, s, -32, 31)
        m, v = Q.sample_moments(y, s, -32.0, 31.0)
        np.testing.assert_allclose(mu, m, rtol=0, atol=1e-12)
        np.testing.assert_allclose(pos + neg - (mu - r) ** 2, v, rtol=0, atol=1e-12)


def test_clipped_arc_takes_the_exact_model_for_few_values():
    # the crest scheme: two values, the exact model as before
    s, u_max = np.array([0.6, 1.1]), np.full(2, 25.6)
    cmin, cmax = Q.quantiser_levels(np.full(2, 6.0))
    t = np.linspace(0.0, 1.0, 600)
    arc = Q._clipping_arc(s, s, 64, u_max, cmin, cmax)
    for i in range(2):
        u_lo = min(cmax[i] + 0.5 - (8.5 * s[i] + 1.0), u_max[i])
        r = _reference_arc_r(crest_phases(64), u_lo + (u_max[i] - u_lo) * t, s[i], cmin[i], cmax[i])
        assert arc[i] == pytest.approx(math.sqrt(1.0 - (u_lo / u_max[i]) ** 2) * r, rel=1e-14)


def _solve(name):
    from gyrocalc import budget
    from gyrocalc.spec import validate_spec

    return budget.solve(validate_spec(yaml.safe_load((DATA / name).read_text())))


@pytest.mark.parametrize("name, m", [("sine-1e6.yaml", 10**6), ("sine-2p24.yaml", 2**24)])
def test_large_m_sine_solve(name, m):
    from gyrocalc.stages.demodulator import resolve_timing

    case = _solve(name).cases[0]
    assert case.feasible
    # an independent bound: the chord bound of today's samples' reduction on the whole
    # period (5000 samples at 10 MHz / 6 kHz, the same values) ...
    timing = resolve_timing(demodulation="sine", carrier_hz=6e3, sample_rate_hz=1e7,
                            estimate_rate_hz=1e7 / m)
    assert timing.samples_per_estimate == m
    n = case.adc_bits
    lsb = 5.0 / 2**n
    noise = 2.5 * 10 ** (-130 / 20)
    ref = _reference_nodes(sine_phases(5000, 6e-4, 0.0))
    # ... whose W1 is the same to the part period (4/pi), and the achieved
    # error lies between the classical floor sqrt(g (s^2 + 1/12)) LSB / A_min and the
    # noiseless chord bound W1 / sqrt(2) LSB / A_min (plus the clipped arc, below it here)
    assert sine_distribution(m, 6e-4, 0.0).w1 == pytest.approx(ref[3], rel=1e-5)
    g = timing.noise_gain
    s = noise / math.sqrt(g) / lsb
    floor = math.sqrt(g * (s * s + 1.0 / 12.0)) * lsb / 0.2
    assert floor <= case.achieved_angle_error_rad <= ref[3] / math.sqrt(2.0) * lsb / 0.2
    assert case.achieved_angle_error_rad <= math.radians(0.01)
    # one bit fewer misses the target: the bits are the least
    from gyrocalc.quantiser import worst_case_rms

    fewer = worst_case_rms(0.2, 2.0, noise, 0.2, 1.0, n - 1, 2.5, 0.0, m, 0.0, 6e-4, 0.0)
    assert fewer > math.radians(0.01)
