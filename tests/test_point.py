"""The resolved design point (gyrocalc.point) and the searches over it (gyrocalc.search)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gyrocalc.budget import budget, spec_arrays
from gyrocalc.point import design_point, resolve
from gyrocalc.quantiser import Readout, worst_case
from gyrocalc.spec import load_spec

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.fixture(scope="module")
def baseline():
    return load_spec(CONFIGS / "hrg-baseline.yaml")


def test_resolve_baseline_by_hand(baseline):
    p = resolve(baseline)
    floors = np.arange(-70.0, -110.5, -5.0)
    # target: 0.01 deg, 1 sigma, electrical
    assert float(p.target.sigma_rad) == 0.01 * math.pi / 180.0
    assert float(p.target.level_k) == 1.0 and p.target.frame == "electrical"
    # channels: 200 mV..2 V, gain 1, floors against the 2.5 V full scale, r = 0.2, c = 1
    ch = p.channels
    assert (float(ch.amplitude_min_v), float(ch.amplitude_max_v), float(ch.gain)) == (0.2, 2.0, 1.0)
    np.testing.assert_array_equal(ch.noise_floor_db, floors)
    assert float(ch.reference_v) == 2.5 and not ch.reference_scales_with_amplitude
    np.testing.assert_allclose(ch.noise_v, 2.5 * 10.0 ** (floors / 20.0), rtol=1e-15)
    assert float(ch.correlation) == 0.2 and float(ch.noise_ratio) == 1.0
    assert float(ch.eigen_max) == pytest.approx(1.2, rel=1e-15)          # 1 + |r| for c = 1
    # timing: crest, M = 1, g = 1/M, no sine scheme, the 100 Hz front-end bandwidth
    sa = p.sampling
    assert (float(sa.samples_per_estimate), float(sa.noise_gain)) == (1.0, 1.0)
    assert math.isnan(float(sa.frequency_ratio)) and float(sa.bandwidth_hz) == 100.0
    np.testing.assert_array_equal(p.sample_noise_v, ch.noise_v)          # M = 1
    # converter: 2.5 V, no bits lost, no own noise, ideal
    cv = p.converter
    assert (float(cv.full_scale_v), float(cv.enob_loss), float(cv.noise_v), float(cv.noise_lsb)) == (2.5, 0, 0, 0)
    assert math.isnan(float(cv.snr_db)) and cv.architecture == "ideal"
    assert p.shape == (9,)


def test_keywords_round_trip(baseline):
    kw = spec_arrays(baseline)
    again = design_point(**kw).keywords()
    assert again.keys() == kw.keys()
    for k in kw:
        np.testing.assert_array_equal(np.asarray(again[k]), np.asarray(kw[k]), err_msg=k)


def test_resolve_broadcasts_over_swept_values(baseline):
    r = np.array([0.0, 0.5])[:, None]
    fs = np.array([2.5, 5.0])[:, None]
    nf = np.array([-80.0, -90.0, -100.0])[None, :]
    p = resolve(baseline, {"correlation": r, "adc.full_scale": fs, "noise_floor": nf})
    assert p.shape == (2, 3)
    # the reference follows the swept full scale (noise_reference: full_scale)
    np.testing.assert_array_equal(p.channels.reference_v, fs)
    np.testing.assert_allclose(np.broadcast_to(p.channels.noise_v, (2, 3)), fs * 10.0 ** (nf / 20.0), rtol=1e-15)
    np.testing.assert_allclose(p.channels.eigen_max, 1.0 + np.abs(r), rtol=1e-15)
    # one swept point equals the spec with that value set
    one = budget(resolve(baseline, {"correlation": np.array(0.0), "adc.full_scale": np.array(2.5),
                                    "noise_floor": np.array(-100.0)}), dither_search=False)
    all_ = budget(p, dither_search=False)
    assert np.isfinite(one["adc_bits"]) and float(one["adc_bits"]) == all_["adc_bits"][0, 2]
    assert float(one["sensitivity_v"]) == pytest.approx(all_["sensitivity_v"][0, 2], rel=1e-12)
    assert not np.isfinite(all_["adc_bits"][1, 0])          # r = 0.5, 5 V, -80 dB: beyond the noise limit


def test_swept_timing_gives_an_array_of_noise_gains(baseline):
    spec = load_spec(CONFIGS / "hrg-datasheet.yaml")
    t = spec.timing
    if not math.isfinite(t.sample_rate_hz):
        pytest.skip("the datasheet example has no timing")
    p = resolve(spec, {"readout.bandwidth": np.array([10.0, 100.0, 1000.0])})
    g = np.broadcast_to(p.sampling.noise_gain, (3,))
    assert g[0] < g[1] < g[2]                     # a wider bandwidth averages fewer samples


def test_search_round_trip_meets_the_target(baseline):
    p = resolve(baseline)
    out = budget(p)
    sig = float(p.target.sigma_rad)
    ch, cv = p.channels, p.converter

    def err(noise, bits):
        return float(worst_case(Readout(float(ch.amplitude_min_adc_v), float(ch.amplitude_max_adc_v), noise,
                                        float(ch.correlation), float(ch.noise_ratio), bits,
                                        float(cv.full_scale_v), float(cv.enob_loss), 1)))

    checked = 0
    for k in range(out["adc_bits"].size):
        bits = out["adc_bits"][k]
        if not np.isfinite(bits):
            continue
        n = float(ch.noise_v[k])
        n_max = float(out["sensitivity_v"][k]) * float(ch.gain)
        # the bits meet the target at the design's noise, and at the allowed noise
        assert err(n, bits) <= sig * (1 + 1e-12)
        assert err(n_max, bits) <= sig * (1 + 1e-9)
        # they are the fewest, and the allowed noise is the largest (within the root's 1e-7)
        assert err(n, bits - 1) > sig
        assert err(n_max * (1 + 1e-6), bits) > sig
        checked += 1
    assert checked == 3                   # -100, -105 and -110 dBFS (the noise limit is -97.9 dBFS)
