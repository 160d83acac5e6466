"""Memory bounds: chunked work gives the unchunked results, and the largest arrays stay bounded."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from gyrocalc import quantiser as Q

ROOT = Path(__file__).resolve().parents[1]

#: the peak memory a command may reach whatever the accepted input [bytes]
MEMORY_BOUND = 1024 ** 3


def _points():
    rng = np.random.default_rng(7)
    s1 = rng.uniform(0.05, 1.4, 5)
    return s1, s1 * rng.uniform(0.6, 1.4, 5), rng.uniform(-0.6, 0.6, 5), rng.integers(1, 4, 5).astype(float)


@pytest.fixture
def batch_sizes(monkeypatch):
    """The sizes of the batches the torus search is called with, in order."""
    sizes = []
    batch = Q._torus_worst_batch

    def spy(a, *args):
        sizes.append(a.size)
        return batch(a, *args)

    monkeypatch.setattr(Q, "_torus_worst_batch", spy)
    return sizes


def test_torus_search_in_chunks_equals_one_batch(monkeypatch, batch_sizes):
    s1, s2, rho, m = _points()
    whole = Q.torus_worst(s1, s2, rho, m)
    monkeypatch.setattr(Q, "TORUS_CHUNK_BYTES", 1)          # one point per chunk
    assert Q.torus_chunk_points(s1, s2, Q._series_terms(0.6)) == 1
    del batch_sizes[:]                                     # the whole batch's call
    chunked = Q.torus_worst(s1, s2, rho, m)
    assert batch_sizes == [1] * 5
    # each chunk sums the codes the whole batch sums: the same results up to round-off
    for field in ("w", "phi1", "phi2", "bias_w"):
        np.testing.assert_allclose(getattr(chunked, field), getattr(whole, field), rtol=1e-13, atol=1e-15)


def test_torus_chunk_holds_its_arrays_within_the_budget():
    s = np.full(3, 1.4)
    for nterms, coarse in ((0, False), (400, False), (400, True), (200_000, False)):
        n = Q.torus_chunk_points(s, s, nterms, coarse=coarse)
        g = 29 if coarse else 57
        # the (n, G, G) grids and (n, G, nterms) Hermite sums of one chunk
        assert n * g * (g + nterms) * 8 <= Q.TORUS_CHUNK_BYTES or n == 1
    assert Q.torus_chunk_points(s, s, 0) > 100        # the common case is not slowed down


def test_repeated_points_are_searched_once(monkeypatch, batch_sizes):
    # a noiseless and a noisy design, each at 1000 points of a sweep: two searches
    s = np.repeat([0.0, 0.3], 1000)
    tw = Q.torus_worst(s, s, 0.0, 1.0)
    assert sum(batch_sizes) == 2
    np.testing.assert_allclose(tw.w[:1000], np.sqrt(0.5), rtol=1e-12)
    one = float(Q.torus_worst(np.array([0.3]), np.array([0.3]), 0.0, 1.0).w[0])
    np.testing.assert_allclose(tw.w[1000:], one, rtol=1e-12)


def test_sine_scheme_cache_is_bounded(monkeypatch):
    monkeypatch.setattr(Q, "_PHASE_CACHE", {})
    first = Q._sine_phases_cached(1000, 0.1234, 0.0)
    monkeypatch.setattr(Q, "PHASE_CACHE_BYTES", first[0].nbytes)
    for m in (1000, 1200, 1400, 1600):
        Q._sine_phases_cached(m, 0.3, 0.0)
    assert len(Q._PHASE_CACHE) == 1 or sum(v[0].nbytes for v in Q._PHASE_CACHE.values()) <= Q.PHASE_CACHE_BYTES
    assert (1600, 0.3, 0.0) in Q._PHASE_CACHE           # the newest is kept
    assert (1000, 0.1234, 0.0) not in Q._PHASE_CACHE    # the oldest went first
    again = Q._sine_phases_cached(1000, 0.1234, 0.0)     # recomputed, equal
    np.testing.assert_allclose(again[0].sum_w, first[0].sum_w, rtol=0, atol=1e-15)


def test_estimate_moments_groups_weights_as_the_plain_sum():
    c, w = np.array([1.0, -1.0, 1.0, 0.5, -1.0]), np.array([0.2, -0.3, 0.25, 0.1, -0.15])
    u = np.array([3.3, 10.7])
    got = Q.estimate_moments(u, u, 0.4, 0.4, 0.3, phases=(c, w))
    # the estimate is sum_k w_k Q(u c_k + n_k): moments from each sample separately
    mean = sum(wk * Q.sample_moments(u * ck, 0.4)[0] for ck, wk in zip(c, w))
    var = sum(wk * wk * Q.sample_moments(u * ck, 0.4)[1] for ck, wk in zip(c, w))
    np.testing.assert_allclose(got[0], mean, rtol=1e-12)
    np.testing.assert_allclose(got[2], var, rtol=1e-12)


_RSS = textwrap.dedent("""
    import resource, sys
    from gyrocalc.cli import main
    try:
        main(sys.argv[2:])
    except SystemExit as exc:
        code = exc.code
    else:
        code = 0
    with open(sys.argv[1], "w") as f:
        f.write(str(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss))
    sys.exit(code)
""")

_QUIET_SWEEP = """\
target: {angle_error: 0.01 deg, level: 1 sigma}
amplitude: {min: 200 mV, max: 2 V}
noise_floor: -140 dB
noise_reference: full_scale
correlation: 0.2
adc: {full_scale: 2.5 V}
front_end: {gain: 1, bandwidth: 100 Hz}
sweep:
  amplitude.min: {from: 10 mV, to: 200 mV, num: 20000}
"""


@pytest.mark.slow
def test_quiet_sweep_peak_memory_is_bounded(tmp_path):
    # 20,000 quiet design points: the noiseless resolution's torus search over all of
    # them at once asked for about 2 GB (10^5 points: 2.4 GiB in one array)
    spec = tmp_path / "quiet.yaml"
    spec.write_text(_QUIET_SWEEP)
    rss = tmp_path / "rss"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    run = subprocess.run([sys.executable, "-c", _RSS, str(rss), "sweep", str(spec), "-o", str(tmp_path / "rows.csv")],
                         capture_output=True, text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stderr
    peak = int(rss.read_text()) * 1024                  # ru_maxrss is in KiB on Linux
    assert peak < MEMORY_BOUND / 2, f"peak RSS {peak / 2**20:.0f} MiB"
    rows = (tmp_path / "rows.csv").read_text().splitlines()
    assert len(rows) == 20_001


_MANY_FLOORS = {
    "target": {"angle_error": "0.01 deg", "level": "1 sigma"},
    "amplitude": {"min": "200 mV", "max": "2 V"},
    "noise_floor": {"from": "-90 dB", "to": "-150 dB", "num": 101},
    "noise_reference": "full_scale",
    "correlation": 0.2,
    "adc": {"full_scale": "2.5 V"},
    "front_end": {"gain": 1, "bandwidth": "100 Hz"},
}


def test_exact_solve_refuses_more_floors_than_its_limit_before_any_work(monkeypatch):
    from gyrocalc import budget
    from gyrocalc.errors import SpecError
    from gyrocalc.limits import MAX_EXACT_FLOORS, check_exact_floors
    from gyrocalc.spec import validate_spec

    check_exact_floors(MAX_EXACT_FLOORS)                 # the limit itself is accepted
    spec = validate_spec(_MANY_FLOORS)
    assert len(spec.noise_floor) == MAX_EXACT_FLOORS + 1

    def no_work(*args, **kwargs):
        raise AssertionError("the work started")

    monkeypatch.setattr(budget, "spec_budget", no_work)
    with pytest.raises(SpecError, match=r"at most 100 noise floors \(limit MAX_EXACT_FLOORS.*got 101"):
        budget.solve(spec, method="exact")


def test_exact_solve_limit_is_one_line_exit_2_and_nothing_written(tmp_path):
    import yaml

    spec = tmp_path / "floors.yaml"
    spec.write_text(yaml.safe_dump(_MANY_FLOORS))
    out = tmp_path / "out.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    run = subprocess.run([sys.executable, "-m", "gyrocalc", "solve", str(spec), "--method", "exact", "-o", str(out)],
                         capture_output=True, text=True, env=env, timeout=120)
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "limit MAX_EXACT_FLOORS" in run.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [spec]


def test_simulator_refuses_an_estimate_longer_than_its_limit():
    from gyrocalc.errors import SpecError
    from gyrocalc.limits import MAX_SIM_SAMPLES_PER_ESTIMATE
    from gyrocalc.readout import simulate_readout

    kw = dict(noise_v=1e-4, correlation=0.0, adc_bits=12, full_scale_v=2.5, trials=2, seed=1)
    ok = simulate_readout(1.0, [0.3], samples_per_estimate=1024, **kw)
    assert np.all(np.isfinite(ok.rms_rad))
    with pytest.raises(SpecError, match=r"at most 1,048,576 \(limit MAX_SIM_SAMPLES_PER_ESTIMATE\), got 1,048,577"):
        simulate_readout(1.0, [0.3], samples_per_estimate=MAX_SIM_SAMPLES_PER_ESTIMATE + 1, **kw)


@pytest.mark.parametrize("args, limit", [
    # 2 amplitudes x 1 angle x 10^8 trials = 2x10^8 samples, but the two searched worst
    # angles make 2 x 3 points: 6x10^8 samples simulated, beyond MAX_SIM_SAMPLES
    (["--amplitudes", "2", "--angles", "1", "--trials", "100000000"], "MAX_SIM_SAMPLES"),
    # 1000 x 1000 = MAX_SIM_POINTS, but 1000 x (1000 + 2) points are simulated
    (["--amplitudes", "1000", "--angles", "1000", "--trials", "2"], "MAX_SIM_POINTS"),
])
def test_simulate_limits_count_the_searched_worst_angles(monkeypatch, args, limit):
    from click.testing import CliRunner

    from gyrocalc import readout
    from gyrocalc.cli import main

    def no_work(*a, **k):
        raise AssertionError("the simulation started")

    monkeypatch.setattr(readout, "simulate_readout", no_work)
    run = CliRunner().invoke(main, ["simulate", str(ROOT / "configs" / "hrg-baseline.yaml"), "--adc-bits", "16",
                                    *args])
    assert run.exit_code == 2, run.output
    assert f"({limit}" in run.output and "searched worst angles" in run.output


#: a realistic read-out, sine demodulation at 10 MHz of a 6 kHz carrier, 10 estimates a
#: second: M = 10^6 samples per estimate of some 32,000 distinct values, at a noise floor
#: low enough that the samples reach the clipping levels
def test_clipped_arc_of_one_channel_equals_the_estimate_moments():
    from gyrocalc.stages.demodulator import sine_phases

    ph = sine_phases(500, 6e3 / 1e7, 0.3)
    u = np.linspace(20.0, 25.6, 7)[None, :] * np.ones((2, 1))
    s = np.array([[0.6], [1.1]]) * np.ones((1, 7))
    cmin, cmax = Q.quantiser_levels(6.0)
    mean, var = Q._estimate_mean_var(u, s, cmin, cmax, ph)
    m1, _, v1, _, _ = Q.estimate_moments(u, u, s, s, 0.0, cmin=cmin, cmax=cmax, phases=ph)
    np.testing.assert_allclose(mean, m1, rtol=1e-14)
    np.testing.assert_allclose(var, v1, rtol=1e-14)


def test_clipped_arc_of_a_coherent_scheme():
    from gyrocalc.stages.demodulator import sine_phases

    # the rows of the large-M solve at its arc: 6 bits, samples up to 25.6 LSB, s < 1.5 LSB
    s = np.array([0.6, 1.1])
    cmin, cmax = Q.quantiser_levels(np.full(2, 6.0))
    u_max = np.full(2, 25.6)
    # f0/f_s = 1/16: 9,600 samples per estimate of a handful of distinct values
    arc = Q._clipping_arc(s, s, 1, u_max, cmin, cmax, phases=sine_phases(9600, 1.0 / 16.0, 0.0))
    assert np.all(np.isfinite(arc)) and np.all(arc > 0)


def test_more_sine_schemes_than_the_limit_are_refused_before_their_bounds():
    """Each distinct sine scheme costs its phases and chord nodes (~2 s): a sweep over the
    read-out's timing with more than MAX_SINE_SCHEMES of them is refused, naming the limit,
    before the first one is computed."""
    import numpy as np

    from gyrocalc import quantiser
    from gyrocalc.errors import SpecError
    from gyrocalc.limits import MAX_SINE_SCHEMES

    n = MAX_SINE_SCHEMES + 1
    ratio = np.linspace(0.01, 0.2, n)  # f0/f_s: one scheme each
    computed = []
    real = quantiser._sine_phases_cached
    quantiser._sine_phases_cached = lambda *a: computed.append(a) or real(*a)
    try:
        with pytest.raises(SpecError, match=rf"{n:,} distinct sine-demodulation schemes.*MAX_SINE_SCHEMES"):
            quantiser.worst_case_rms(0.2, 2.0, 1e-6, 0.2, 1.0, 16, 2.5, 0.0, 64, 0.0, ratio, 0.0)
    finally:
        quantiser._sine_phases_cached = real
    assert computed == []
