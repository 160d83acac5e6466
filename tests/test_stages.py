"""The stages of the read-out chain: each one's face on hand examples.

Every stage module names its spec section and has a frozen record whose
``apply(samples, rng)`` acts on one batch; the numbers below are worked by hand (or,
for the correlated noise, held to the sampling tolerance of its draw count).
"""

import dataclasses
import math

import numpy as np
import pytest

from gyrocalc import stages
from gyrocalc.stages._samples import Buffers
from gyrocalc.stages.converter import Converter, SampleInstants, lsb, quantisation_noise
from gyrocalc.stages.demodulator import Demodulator, crest_phases, noise_gain, sine_phases
from gyrocalc.stages.estimator import ErrorStatistics, Estimator
from gyrocalc.stages.front_end import AnalogInput, FrontEnd, Terms, sample_noise_from_density
from gyrocalc.stages.sensor import Sensor, Wave


def _batch(points, trials, m, *, jitter=False):
    return Buffers(points * trials * m, jitter=jitter).batch(slice(0, points), trials, m)


def test_the_chain_lists_the_stages_in_data_flow_order_each_with_its_section_and_record():
    assert [s.__name__.rsplit(".", 1)[1] for s in stages.CHAIN] == [
        "sensor", "front_end", "converter", "demodulator", "estimator"]
    records = (Sensor, FrontEnd, Converter, Demodulator, Estimator)
    for module, record in zip(stages.CHAIN, records):
        assert module.SECTION == record.section
        assert dataclasses.is_dataclass(record) and record.__dataclass_params__.frozen
        assert callable(record.apply)
    assert [m.SECTION for m in stages.CHAIN] == ["sensor", "front_end", "adc", "readout", "target"]


# ---------------------------------------------------------------------------------------
# Sensor


def test_sensor_grid_and_carriers():
    s = Sensor.grid(np.array([1.0, 2.0]), np.array([0.0, math.pi / 6]))
    # amplitude-major: (1, 0), (1, 30 deg), (2, 0), (2, 30 deg)
    assert s.shape == (2, 2) and s.points == 4
    np.testing.assert_allclose(s.u1, [0.0, 0.5, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(s.u2, [1.0, math.sqrt(3) / 2, 2.0, math.sqrt(3)])
    s = dataclasses.replace(s, carrier_lsb=np.array([10.0, -10.0]))   # c_k / LSB: crest, LSB = 0.1 V
    b = _batch(4, 1, 2)
    s.apply(b, None)
    np.testing.assert_allclose(b.carriers[1][2], [20.0, -20.0])       # U2 = 2 V: +-20 LSB


def test_sensor_quadrature_wave_is_in_time_quadrature_on_both_channels():
    s = Sensor.grid(np.array([1.0]), np.array([math.pi / 2]))
    s = dataclasses.replace(s, quadrature=0.1)
    b = _batch(1, 1, 2)
    s.apply(b, None)
    w1, w2 = b.waves
    # at alpha = 90 deg: U1 = 1, U2 = 0, so Q1 = q U2 = 0 and Q2 = -q U1 = -0.1
    cos, sin = np.array([0.0, 0.0]), np.array([1.0, -1.0])
    np.testing.assert_allclose(w1.at(cos, sin), [[0.0, 0.0]], atol=1e-16)
    np.testing.assert_allclose(w2.at(cos, sin), [[-0.1, 0.1]], atol=1e-16)
    assert w2.scaled(2.0).at(cos, sin) == pytest.approx(np.array([[-0.2, 0.2]]))


# ---------------------------------------------------------------------------------------
# Front end


def test_sample_noise_from_density():
    # 20 nV/sqrt(Hz) over the Nyquist band of 192 kHz: 20e-9 sqrt(96e3)
    assert float(sample_noise_from_density(20e-9, 192e3)) == pytest.approx(20e-9 * math.sqrt(96e3))


def test_front_end_noise_has_its_spread_and_correlation_within_sampling_tolerance():
    n, r = 200_000, 0.6
    fe = FrontEnd((1e-3, 2e-3), r, 1e-4)               # s1 = 10 LSB, s2 = 20 LSB
    b = _batch(1, 1, n)
    b.carriers = (np.zeros((1, n)), np.zeros((1, n)))
    fe.apply(b, np.random.default_rng(1))
    z1, z2 = b.z1.ravel(), b.z2.ravel()
    # the standard error of a standard deviation is s / sqrt(2 n); of r, (1 - r^2) / sqrt(n)
    assert z1.std() == pytest.approx(10.0, abs=5 * 10.0 / math.sqrt(2 * n))
    assert z2.std() == pytest.approx(20.0, abs=5 * 20.0 / math.sqrt(2 * n))
    assert np.corrcoef(z1, z2)[0, 1] == pytest.approx(r, abs=5 * (1 - r * r) / math.sqrt(n))


def test_front_end_adds_the_carriers_or_hands_the_conditioned_inputs_to_the_converter():
    b = _batch(1, 2, 2)
    b.carriers = (np.array([[3.0, -3.0]]), np.array([[5.0, -5.0]]))
    FrontEnd((0.0, 0.0), 0.0, 1.0).apply(b, np.random.default_rng(0))
    np.testing.assert_array_equal(b.z2, [[[5.0, -5.0], [5.0, -5.0]]])
    assert b.inputs is None
    # with systematics: gain 1 + epsilon on channel 1, offsets o c_k + d
    terms = Terms(0.5, (np.array([1.0, -1.0]), np.array([0.0, 0.0])), (0.25, -0.25))
    b = _batch(1, 1, 2)
    b.waves = (Wave(np.array([[2.0]]), 0.0, np.array([[0.0]])), Wave(np.array([[4.0]]), 0.0, np.array([[0.0]])))
    FrontEnd((0.0, 0.0), 0.0, 1.0, terms).apply(b, np.random.default_rng(0))
    cos, sin = np.array([1.0, -1.0]), np.zeros(2)
    # channel 1: 1.5 x 2 c_k + c_k + 0.25 = (4.25, -3.75); channel 2: 4 c_k - 0.25
    np.testing.assert_array_equal(b.inputs[0].sampled(cos, sin), [[4.25, -3.75]])
    np.testing.assert_array_equal(b.inputs[1].sampled(cos, sin), [[3.75, -4.25]])
    np.testing.assert_array_equal(b.inputs[0].offset(), [1.25, -0.75])


# ---------------------------------------------------------------------------------------
# Converter


def test_converter_lsb_and_quantisation_noise():
    assert float(lsb(16, 2.5)) == pytest.approx(5 / 65536)
    assert float(quantisation_noise(16, 2.5, 0.0, 4)) == pytest.approx(5 / 65536 / math.sqrt(12) / 2)
    c = Converter.of(3, 1.0)                        # 8 levels over -1 .. 1 V
    assert (c.lsb_v, c.code_min, c.code_max) == (0.25, -4, 3)
    assert Converter.of(3, 1.0, 1.0, 0.05).own_noise_lsb == pytest.approx(0.05 / 0.5)


def test_converter_rounds_half_to_even_and_clips_at_the_end_codes():
    c = Converter.of(3, 1.0)
    b = _batch(1, 1, 7)
    b.z1[...] = [0.5, 1.5, -0.5, 2.5, 3.6, -4.6, -5.0]
    b.z2[...] = [0.4, 0.6, -2.5, 3.0, 3.5, -4.0, -4.5]
    c.apply(b, np.random.default_rng(0))
    np.testing.assert_array_equal(b.z1.ravel(), [0.0, 2.0, -0.0, 2.0, 3.0, -4.0, -4.0])
    np.testing.assert_array_equal(b.z2.ravel(), [0.0, 1.0, -2.0, 3.0, 3.0, -4.0, -4.0])
    # saturated: 3.6 -> 4, -4.6 -> -5, -5; 3.5 -> 4 (-4.5 rounds to -4, in range)
    assert b.clipped == 4


def test_converter_cubic_inl_acts_on_the_whole_sample_before_rounding():
    c = dataclasses.replace(Converter.of(8, 1.0), inl_lsb=0.01)
    b = _batch(1, 1, 2)
    b.z1[...] = [10.0, -10.0]                       # + 0.01 x 1000 = +-20
    b.z2[...] = [0.0, 2.0]                          # + 0.08 rounds away
    c.apply(b, np.random.default_rng(0))
    np.testing.assert_array_equal(b.z1.ravel(), [20.0, -20.0])
    np.testing.assert_array_equal(b.z2.ravel(), [0.0, 2.0])


def test_converter_samples_the_inputs_at_skewed_phases():
    theta = np.array([0.0, math.pi])
    s = SampleInstants.of(theta, signal_lsb=np.array([1.0, -1.0]), lsb_v=1.0, phase_rad=(math.pi / 2, 0.0))
    # channel 1 sampled a quarter period late: cos(theta + pi/2) = -sin(theta) = 0
    np.testing.assert_allclose(s.cos1, [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(s.sin1, [1.0, -1.0], atol=1e-15)
    wave = Wave(np.array([[3.0]]), 0.0, np.array([[0.0]]))
    b = _batch(1, 1, 2)
    b.z1[...] = 0.0
    b.z2[...] = 0.0
    b.inputs = (AnalogInput(wave, 1.0, np.zeros(2), 0.0), AnalogInput(wave, 1.0, np.zeros(2), 0.0))
    s.sample(b, None)
    np.testing.assert_allclose(b.z1.ravel(), [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(b.z2.ravel(), [3.0, -3.0])


# ---------------------------------------------------------------------------------------
# Demodulator


def test_demodulator_noise_gain_against_the_hand_sum():
    assert noise_gain(crest_phases(4)) == 0.25
    # sine over one whole period of 8 samples: c_k = cos(2 pi k / 8), sum c^2 = 4, g = 1/4 = 2/M
    c, w = sine_phases(8, 1 / 8)
    assert float(np.dot(c, c)) == pytest.approx(4.0)
    assert noise_gain((c, w)) == pytest.approx(sum((math.cos(2 * math.pi * k / 8) / 4.0) ** 2 for k in range(8)))
    assert noise_gain((c, w)) == pytest.approx(0.25)
    d = Demodulator.of_phases(c, w, 0.5)
    assert d.sample_noise(1e-3, 2.0) == pytest.approx((2e-3, 4e-3))      # noise_v / sqrt(g)
    assert Demodulator.crest(4, 0.0, 0.5).sample_noise(1e-3, 2.0) == pytest.approx((2e-3, 4e-3))


def test_demodulator_sums_the_codes_with_its_weights():
    d = Demodulator.crest(4, 0.0, 0.5)              # w_k LSB = +-0.5 / 4
    np.testing.assert_array_equal(d.signal_lsb, [2.0, -2.0, 2.0, -2.0])
    b = _batch(1, 2, 4)
    b.z1[...] = [[[4, -4, 4, -4], [4, -4, 2, -2]]]
    b.z2[...] = [[[1, 1, 1, 1], [0, 0, 0, -8]]]
    d.apply(b, None)
    # (4 + 4 + 4 + 4) x 0.125 = 2 V; (4 + 4 + 2 + 2) x 0.125 = 1.5 V; 0; 8 x 0.125 = 1 V
    np.testing.assert_array_equal(b.estimates[0], [[2.0, 1.5]])
    np.testing.assert_array_equal(b.estimates[1], [[0.0, 1.0]])


# ---------------------------------------------------------------------------------------
# Estimator


def test_estimator_wraps_the_angle_error():
    est = Estimator(np.array([math.radians(170.0)]))
    b = _batch(1, 2, 1)
    # estimates at -170 deg and 160 deg: errors +20 deg (wrapped) and -10 deg
    b.estimates = (np.array([[math.sin(math.radians(-170)), math.sin(math.radians(160))]]),
                   np.array([[math.cos(math.radians(-170)), math.cos(math.radians(160))]]))
    est.apply(b, None)
    np.testing.assert_allclose(np.degrees(b.errors), [[20.0, -10.0]])


def test_error_statistics_over_batches_match_the_direct_moments():
    rng = np.random.default_rng(4)
    e = rng.normal(0.01, 0.02, size=(2, 9))
    u = rng.normal(1.0, 0.1, size=(2, 2, 9))
    stats = ErrorStatistics(2)
    b = _batch(2, 1, 1)
    for cols in (slice(0, 4), slice(4, 5), slice(5, 9)):      # Chan's update over unequal batches
        b.errors, b.estimates = e[:, cols], (u[0][:, cols], u[1][:, cols])
        stats.add(b)
    out = stats.summary((1, 2))
    np.testing.assert_allclose(out["mean_rad"].ravel(), e.mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(out["std_rad"].ravel(), e.std(axis=1, ddof=1), rtol=1e-12)
    np.testing.assert_allclose(out["rms_rad"].ravel(), np.sqrt((e * e).mean(axis=1)), rtol=1e-12)
    np.testing.assert_allclose(out["est_var_v"].reshape(2, 2), u.var(axis=2, ddof=1), rtol=1e-12)
    assert out["worst_rms_rad"] == pytest.approx(float(np.sqrt((e * e).mean(axis=1)).max()))
