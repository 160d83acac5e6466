"""The read-out chain: densities, timing, demodulation factors, ADC datasheet figures.

Every number here is derived by hand in the comments (or pinned against the
sample-by-sample simulator with a tolerance from its trial count).
"""

import math

import numpy as np
import pytest

from gyrocalc.budget import budget_arrays, solve, spec_arrays
from gyrocalc.errors import SpecError
from gyrocalc.quantiser import phases_bound_nodes, scan_worst_angle, worst_case_rms
from gyrocalc.readout import simulate_readout
from gyrocalc.spec import validate_spec
from gyrocalc.stages.converter import (
    adc_noise_from_density,
    adc_noise_from_snr,
    adc_sample_noise,
    nsd_of_noise,
    snr_of_noise,
)
from gyrocalc.stages.demodulator import crest_phases, noise_gain, resolve_timing, sine_phases

# the worked example: e_n = 20 nV/sqrt(Hz) at the input, gain 10, B = 100 Hz,
# f_s = 192 kHz, f0 = 6 kHz, amplitudes 20..200 mV at the pick-off (0.2..2 V at the ADC)
EXAMPLE = {
    "target": {"angle_error": "0.01 deg"},
    "amplitude": {"min": "20 mV", "max": "200 mV"},
    "correlation": 0.2,
    "front_end": {"gain": 10, "noise_density": "20 nV/sqrt(Hz)"},
    "sensor": {"frequency": "6 kHz"},
    "adc": {"sample_rate": "192 kHz", "full_scale": "2.5 V"},
    "readout": {"bandwidth": "100 Hz"},
}


def _spec(**changes):
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in EXAMPLE.items()}
    for key, value in changes.items():
        sec, _, name = key.partition("__")
        if name:
            data.setdefault(sec, {})[name] = value
        elif value is None:
            data.pop(sec, None)
        else:
            data[sec] = value
    return validate_spec(data)


def test_worked_example_timing_and_noise():
    spec = _spec()
    t = spec.timing
    # sine demodulation (the default with a sample rate); f_e = 2 B = 200 Hz, so
    # M = f_s / f_e = 192000 / 200 = 960 samples = 30 whole carrier periods
    assert t.scheme == "sine" and t.samples_per_estimate == 960
    assert t.estimate_rate_hz == 200.0 and t.bandwidth_hz == 100.0
    # whole periods: sum c_k^2 = M / 2, so g = 2 / M
    assert t.noise_gain == pytest.approx(2 / 960, rel=1e-12)
    # processing gain 10 log10(f_s / 2B) = 10 log10(960) = 29.8227 dB (ADI MT-001)
    assert t.processing_gain_db == pytest.approx(29.822712330395685, rel=1e-12)
    # envelope noise at the ADC: G e_n sqrt(2 B) = 10 * 20 nV * sqrt(200) = 2.828427 uV,
    # i.e. 20 log10(2.828427e-6 / 2.5) = -118.9279 dBFS
    assert spec.noise_floor[0] == pytest.approx(20 * math.log10(10 * 20e-9 * math.sqrt(200) / 2.5), abs=1e-12)
    assert spec.noise_floor[0] == pytest.approx(-118.9279, abs=1e-4)
    sol = solve(spec)
    c = sol.cases[0]
    # per sample: G e_n sqrt(f_s / 2) = 200 nV * sqrt(96000) = 61.968 uV
    assert c.sample_noise_v == pytest.approx(200e-9 * math.sqrt(96000), rel=1e-12)
    # classical bits: budget B = sigma* G A_min = 1.745329e-4 * 0.2 V = 3.490659e-5 V; the
    # analog part takes n^2 (1 + r) = (2.828427e-6)^2 * 1.2 = 9.6e-12 V^2, leaving
    # q_max = sqrt(1.218470e-9 - 9.6e-12) = 3.476862e-5 V; q = LSB sqrt(g / 12) =
    # LSB * 0.01317616 -> LSB <= 2.638751e-3 V -> 2^N >= 5 V / LSB = 1894.8 -> N = 11
    assert c.adc_bits_classical == 11
    # the per-sample noise is 61.968 uV / (5 V / 2^11) = 0.025 LSB: the quantiser is not
    # dithered and the real worst case decides; the chosen bits meet the target and one
    # fewer does not
    bits = c.adc_bits
    assert bits > 11
    kw = dict(amplitude_min_v=0.2, amplitude_max_v=2.0, noise_v=2.828427e-6, correlation=0.2,
              channel_noise_ratio=1.0, full_scale_v=2.5, samples_per_estimate=960,
              frequency_ratio=6 / 192, carrier_phase_rad=0.0)
    sig = math.radians(0.01)
    assert worst_case_rms(adc_bits=bits, **kw) <= sig * (1 + 1e-12) < worst_case_rms(adc_bits=bits - 1, **kw)
    # the sensitivity as a density: n_max / G / sqrt(2 B)
    assert c.sensitivity_v_per_sqrt_hz == pytest.approx(c.sensitivity_v / math.sqrt(200), rel=1e-12)


def test_datasheet_snr_and_density_to_noise():
    # SNR 98 dBFS (full-scale sine) of a +-2.5 V ADC: total noise 2.5/sqrt(2) * 10^(-98/20)
    # = 1.7677670 V * 1.2589254e-5 = 22.25487 uV; at 16 bits LSB = 5/65536 = 76.29395 uV and
    # LSB/sqrt(12) = 22.02416 uV, so the ADC's own noise is sqrt(22.25487^2 - 22.02416^2) = 3.1961 uV
    own = float(adc_noise_from_snr(98.0, 2.5, 5 / 2**16))
    total = 2.5 / math.sqrt(2) * 10 ** (-98 / 20)
    assert own == pytest.approx(math.sqrt(total**2 - (5 / 2**16) ** 2 / 12), rel=1e-12)
    assert own == pytest.approx(3.1961e-6, rel=1e-4)
    # and back: the SNR of that noise with that LSB is 98 dB
    assert float(snr_of_noise(own, 5 / 2**16, 2.5)) == pytest.approx(98.0, abs=1e-9)
    # an SNR better than the ideal 16-bit quantiser (98.09 dB) is impossible at 16 bits
    assert np.isnan(adc_noise_from_snr(99.0, 2.5, 5 / 2**16))
    # -150 dBFS/Hz at f_s = 192 kHz: 1.767767 V * 10^(-7.5) * sqrt(96000) = 17.3205 uV
    v = float(adc_noise_from_density(-150.0, 2.5, 192e3))
    assert v == pytest.approx(2.5 / math.sqrt(2) * 10 ** (-7.5) * math.sqrt(96000), rel=1e-12)
    assert v == pytest.approx(17.3205e-6, rel=1e-5)
    assert float(nsd_of_noise(v, 2.5, 192e3)) == pytest.approx(-150.0, abs=1e-9)


def test_adc_noise_forms_at_a_resolution():
    lsb16 = 5 / 2**16
    assert float(adc_sample_noise(16, 2.5, 0.0, adc_noise_lsb=0.5)) == pytest.approx(0.5 * lsb16)
    assert float(adc_sample_noise(16, 2.5, 0.0, adc_noise_v=1e-5)) == 1e-5
    assert float(adc_sample_noise(16, 2.5, 0.0, adc_snr_db=98.0)) == pytest.approx(3.1961e-6, rel=1e-4)


def test_adc_noise_enters_the_budget_as_independent_noise():
    # dithered throughout: classical budget with g (LSB^2/12 + sigma_a^2) beside the analog part
    spec = _spec(adc__snr="80 dB", front_end__noise_density="200 nV/sqrt(Hz)")
    c = solve(spec).cases[0]
    # with an SNR the ADC's total noise per sample is fixed: 1.767767 * 1e-4 = 176.78 uV, so
    # the estimate's independent noise is sqrt(2/960) * 176.78 uV = 8.069 uV whatever the bits;
    # the bits are the fewest whose ideal quantiser fits inside that total: LSB/sqrt(12) <=
    # 176.78 uV -> LSB <= 612.4 uV -> 2^N >= 8165 -> 13 bits
    assert c.adc_bits == 13
    n = 10 * 200e-9 * math.sqrt(200)
    total = 2.5 / math.sqrt(2) * 1e-4
    expected = math.sqrt(2 / 960 * total**2 + 1.2 * n * n) / 0.2
    # exact up to the coefficient table's allowance (the per-sample noise, 0.29 LSB of the
    # ADC's and the analog part, is below the 1.5 LSB where the closed form takes over)
    from gyrocalc.torus_table import CHORD_EXCESS, MARGIN

    assert expected * (1 - 1e-9) <= c.achieved_sigma_rad <= expected * (1 + MARGIN + CHORD_EXCESS)


def test_snr_too_low_is_infeasible_and_says_what_snr_would_do():
    spec = _spec(adc__snr="40 dB")
    c = solve(spec).cases[0]
    assert not c.feasible
    # the room for independent noise: sqrt((B^2 - n^2 (1+r)) / g) per sample
    room = (math.radians(0.01) * 0.2) ** 2 - 1.2 * (10 * 20e-9 * math.sqrt(200)) ** 2
    need = 20 * math.log10(2.5 / math.sqrt(2) / math.sqrt(room / (2 / 960)))
    assert c.adc_snr_required_db == pytest.approx(need, rel=1e-9)


def test_crest_with_timing_is_the_simple_form():
    # crest sampling at f_s = 2 f0 = 12 kHz, f_e = 200 Hz: M = 2 f0 / f_e = 60, g = 1/60, and
    # the density gives e sqrt(B) (B = 100 Hz): exactly the simple form with M = 60 and that floor
    timed = _spec(readout__demodulation="crest", adc={"full_scale": "2.5 V"})
    t = timed.timing
    assert (t.scheme, t.samples_per_estimate, t.sample_rate_hz) == ("crest", 60, 12e3)
    nf = 20 * math.log10(10 * 20e-9 * math.sqrt(100) / 2.5)
    assert timed.noise_floor[0] == pytest.approx(nf, abs=1e-12)
    simple = validate_spec({"target": {"angle_error": "0.01 deg"}, "amplitude": {"min": "20 mV", "max": "200 mV"},
                            "correlation": 0.2, "front_end": {"gain": 10}, "noise_floor": nf,
                            "adc": {"full_scale": "2.5 V", "samples_per_estimate": 60}})
    a, b = solve(timed).cases[0], solve(simple).cases[0]
    for key in ("adc_bits", "adc_bits_classical", "sensitivity_v", "achieved_sigma_rad", "adc_bits_with_dither"):
        assert getattr(a, key) == getattr(b, key), key


@pytest.mark.parametrize("changes, key, text", [
    ({"adc": {"full_scale": "2.5 V"}, "readout": None, "sensor": None}, "front_end.noise_density",
     "needs the read-out timing"),
    ({"noise_floor": "-100 dB"}, "noise_floor", "not both"),
    ({"readout__demodulation": "crest"}, "adc.sample_rate", "twice per period"),
    ({"adc__samples_per_estimate": 100}, "adc.samples_per_estimate", "give one or the other"),
    ({"sensor__frequency": "120 kHz"}, "sensor.frequency", "Nyquist"),
    ({"readout__estimate_rate": "50 Hz"}, "readout.bandwidth", "not both"),
    ({"readout__bandwidth": "10 kHz"}, "readout.bandwidth", "at least one carrier period"),
    ({"adc__snr": "90 dB", "adc__transition_noise": "0.5 LSB"}, "adc.transition_noise", "not both"),
])
def test_inconsistent_chains_are_refused_by_key(changes, key, text):
    with pytest.raises(SpecError) as e:
        _spec(**changes)
    assert e.value.key == key and text in str(e.value)


@pytest.mark.slow
def test_sine_bound_is_classical_when_dithered_and_holds_when_not():
    ph = sine_phases(64, 1 / 32)
    g = noise_gain(ph)
    assert g == pytest.approx(2 / 64, rel=1e-12)
    bits, fs, a = 12, 2.5, 0.2
    lsb = 2 * fs / 2**bits
    for sp in (0.0, 0.2, 0.8, 2.0):
        n = sp * lsb * math.sqrt(g)                       # the estimate's analog noise
        bound = float(worst_case_rms(a, a, n, 0.3, 1.0, bits, fs, 0.0, 64, 0.0, 1 / 32, 0.0))
        classical = math.sqrt(g * (1.3 * (sp * lsb) ** 2 + lsb**2 / 12)) / a
        found = scan_worst_angle(a, phases=ph, adc_bits=bits, full_scale_v=fs, noise_v=n, correlation=0.3)[1]
        assert found <= bound * (1 + 1e-9)
        assert bound >= classical * (1 - 1e-12)
        if sp >= 0.8:
            # classical to 1e-4, plus the coefficient table's allowance
            from gyrocalc.torus_table import CHORD_EXCESS, MARGIN

            assert bound <= classical * (1 + 1e-4 + MARGIN + CHORD_EXCESS)
    # noiseless: the bound is W1/sqrt(2) LSB/A with W1 = sum|w| (4/pi for whole periods);
    # the scan finds about LSB/(2A), one channel's samples all rounding to zero
    w1 = phases_bound_nodes(ph)[3]
    assert w1 == pytest.approx(sum(abs(math.cos(2 * math.pi * k / 32)) for k in range(32)) / 16, rel=1e-12)
    bound0 = float(worst_case_rms(a, a, 0.0, 0.3, 1.0, bits, fs, 0.0, 64, 0.0, 1 / 32, 0.0))
    assert bound0 == pytest.approx(w1 / math.sqrt(2) * lsb / a, rel=1e-3)


def test_crest_phases_through_the_chord_bound_equal_the_torus_bound():
    m_nodes, a, g, w1 = phases_bound_nodes(crest_phases(16))
    assert list(m_nodes) == [16.0] and list(a) == [1.0] and g == 1 / 16 and w1 == 1.0


@pytest.mark.slow
def test_simulator_agrees_with_the_budget_for_both_schemes_dithered():
    # f0 = 1 kHz, f_s = 32 kHz (sine) or 2 kHz (crest), f_e = 500 Hz: M = 64 (sine), 4 (crest);
    # per-sample noise ~2 LSB: the classical (exact there) budget holds
    bits, fs, a = 12, 2.5, 0.2
    lsb = 2 * fs / 2**bits
    for scheme, m, ratio in (("sine", 64, 1 / 32), ("crest", 4, math.nan)):
        ph = sine_phases(m, ratio) if scheme == "sine" else crest_phases(m)
        g = noise_gain(ph)
        n = 2.0 * lsb * math.sqrt(g)
        out = budget_arrays(sigma_target_rad=1.0, amplitude_min_v=a, amplitude_max_v=a,
                            noise_floor_db=20 * math.log10(n), reference_v=1.0, correlation=0.3,
                            full_scale_v=fs, samples_per_estimate=m, noise_gain=g, frequency_ratio=ratio)
        # the worst angle for r = 0.3 > 0: 135 deg; with a target of 1 rad the budget takes
        # few bits, so evaluate the prediction at the simulation's resolution directly
        pred = float(worst_case_rms(a, a, n, 0.3, 1.0, bits, fs, 0.0, m, 0.0, ratio, 0.0))
        trials = 4000
        res = simulate_readout(a, [math.radians(135.0)], noise_v=n, correlation=0.3, adc_bits=bits,
                               full_scale_v=fs, phases=ph, trials=trials, seed=3)
        rms, se = float(res.rms_rad[0, 0]), float(res.rms_se_rad[0, 0])
        assert abs(rms - pred) <= 4 * se, (scheme, rms, pred, se)
        assert np.isfinite(out["adc_bits"])
    # and the factor two between the schemes: the same per-sample noise, g = 2/M vs 1/M
    assert noise_gain(sine_phases(64, 1 / 32)) / noise_gain(crest_phases(64)) == pytest.approx(2.0, rel=1e-12)


def test_sweeping_the_bandwidth_changes_the_answer():
    spec = _spec(front_end__noise_density="2 uV/sqrt(Hz)")
    kw = spec_arrays(spec, {"readout.bandwidth": np.array([10.0, 100.0, 1000.0])})
    assert list(kw["samples_per_estimate"]) == [9600, 960, 96]
    out = budget_arrays(**kw, dither_search=False)
    # the estimate noise grows with sqrt(B): the margin falls by 10 dB per decade
    assert np.diff(out["margin_db"]) == pytest.approx([-10.0, -10.0], abs=1e-9)


def test_allan_target_inverts_and_round_trips():
    # 112.5 deg/h at tau = 1 s of rotation, n = 2, K = 0.277: sigma_psi = (112.5/3600 deg) * 1 s
    # / sqrt(3) = 0.0180422 deg, so alpha* = 2 * 0.277 * 0.0180422 = 0.0099954 deg electrical
    spec = _spec(target={"allan_deviation": {"value": "112.5 deg/h", "tau": "1 s"}, "angle": "rotation"})
    assert math.degrees(spec.target_sigma_rad) == pytest.approx(2 * 0.277 * 112.5 / 3600 / math.sqrt(3), rel=1e-12)
    sol = solve(spec)
    req, c = sol.requirements, sol.cases[0]
    assert req.target_kind == "allan_deviation" and req.target_frame == "rotation"
    assert req.target_allan_deviation_rad_per_s == pytest.approx(math.radians(112.5 / 3600), rel=1e-12)
    # the achieved figure, converted back, is the achieved per-estimate sigma
    back = c.achieved_allan_deviation_rad_per_s * 1.0 / math.sqrt(3) * 2 * 0.277
    assert back == pytest.approx(c.achieved_sigma_rad, rel=1e-12)
    assert c.achieved_allan_deviation_rad_per_s <= req.target_allan_deviation_rad_per_s
    # a density target at the same estimate rate: N = sigma sqrt(2 / f_e)
    dens = req.target_angle_noise_density_rad_per_sqrt_hz
    spec2 = _spec(target={"angle_noise_density": f"{dens} rad/sqrt(Hz)", "angle": "rotation"})
    assert spec2.target_sigma_rad == pytest.approx(spec.target_sigma_rad, rel=1e-12)
    assert solve(spec2).cases[0].adc_bits == c.adc_bits


def test_resolve_timing_simple_form():
    t = resolve_timing(samples_per_estimate=16)
    assert (t.scheme, t.samples_per_estimate, t.noise_gain) == ("crest", 16, 1 / 16)
    assert not t.timed


def test_the_exact_method_uses_the_read_out_chain():
    # the example with a 98 dB ADC: its 3.2 uV of own noise and 62 uV of analog noise per
    # sample dither the quantiser, and at 16 bits (the fewest with that SNR) the linear
    # model is exact to far better than 1 %: both methods give the same bits and error
    spec = _spec(adc__snr="98 dB")
    lin, ex = solve(spec).cases[0], solve(spec, method="exact").cases[0]
    assert lin.adc_bits == ex.adc_bits == 16
    assert ex.achieved_sigma_rad == pytest.approx(lin.achieved_sigma_rad, rel=1e-3)
    assert ex.sensitivity_v_per_sqrt_hz == pytest.approx(ex.sensitivity_v / math.sqrt(200), rel=1e-12)
