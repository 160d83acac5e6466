"""The inversion, pinned by hand arithmetic and checked as round trips."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gyrocalc.budget import budget_arrays, solve, spec_arrays
from gyrocalc.stages.converter import quantisation_noise
from gyrocalc.errormodel import linear_variance
from gyrocalc.spec import load_spec, validate_spec


def base(**over):
    d = {
        "target": {"angle_error": "0.01 deg"},
        "amplitude": {"min": "200 mV", "max": "2 V"},
        "noise_floor": "-100 dB",
        "correlation": 0.2,
        "adc": {"full_scale": "2.5 V"},
    }
    for k, v in over.items():
        node = d
        *head, last = k.split(".")
        for h in head:
            node = node.setdefault(h, {})
        node[last] = v
    return validate_spec(d)


def test_baseline_by_hand():
    # sigma* = 0.01 deg = 1.74532925e-4 rad; B = sigma* A_min = 3.4906585e-5 V
    # c = 1, r = 0.2 -> lambda_R = 1.2; allowed = B / sqrt(1.2) = 3.1865207e-5 V
    # limit = 20 log10(3.1865207e-5 / 2.5) = -97.892465 dBFS
    # -100 dBFS -> n = 2.5e-5 V; q^2 <= B^2 - 1.2 n^2 = 1.2184697e-9 - 7.5e-10 = 4.684697e-10
    # q_max = 2.164416e-5 V; LSB <= q_max sqrt(12) = 7.497757e-5 V; 2^N >= 5 / LSB = 66686.7
    # -> N = 17 (2^16 = 65536 is short); SNR = 6.02*17 + 1.76 = 104.10 dB
    # with N = 17: LSB = 5/131072 = 3.8147e-5, q = 1.1012e-5; n_max = sqrt((B^2-q^2)/1.2)
    #   = sqrt((1.2184697e-9 - 1.2126596e-10)/1.2) = 3.02380e-5 V; required floor
    #   20 log10(3.02380e-5/2.5) = -98.3477 dB; margin +1.6523 dB
    sol = solve(base())
    req = sol.requirements
    assert req.allowed_noise_v == pytest.approx(3.1865207e-5, rel=1e-7)
    assert req.noise_floor_limit_db == pytest.approx(-97.892465, abs=1e-6)
    # noiseless, through the real quantiser: the worst case tends to LSB / (sqrt(2) A)
    # (both channels half an LSB off, at 45 deg): LSB <= sqrt(2) B = 4.9365e-5 V ->
    # 2^N >= 5 / 4.9365e-5 = 101286 -> N = 17 (LSB/sqrt(12) alone would say 16:
    # LSB <= sqrt(12) B = 1.2092e-4 -> 2^N >= 41349)
    assert req.adc_bits_noiseless_front_end == 17
    (c,) = sol.cases
    assert c.feasible and c.adc_bits == 17
    assert c.ideal_snr_db == pytest.approx(104.10)
    assert c.lsb_v == pytest.approx(5 / 131072)
    assert c.quantisation_noise_v == pytest.approx(5 / 131072 / math.sqrt(12))
    # the real quantiser at that noise (0.79 LSB per sample) is dithered to a few 1e-6:
    # its sensitivity is the classical one less about 1e-5 (pinned in test_quantiser),
    # less what the coefficient table's allowance takes: w raised by at most MARGIN +
    # CHORD_EXCESS lowers n_max by that times B^2 / (B^2 - q^2) = 1.11
    from gyrocalc.torus_table import CHORD_EXCESS, MARGIN

    allowance = 1.11 * (MARGIN + CHORD_EXCESS) + 2e-5
    assert 3.02380e-5 * (1 - allowance) <= c.sensitivity_v <= 3.02380e-5
    db = 20 * math.log10(1 + allowance)
    assert -98.3477 - db - 1e-4 <= c.noise_floor_required_db <= -98.3477 + 1e-4
    assert 1.6523 - db - 1e-4 <= c.margin_db <= 1.6523 + 1e-4
    # achieved: sqrt(q^2 + 1.2 n^2) / A_min = sqrt(1.2126596e-10 + 7.5e-10)/0.2 = 1.47587e-4 rad
    # through the real quantiser (0.66 LSB of noise per sample) the worst case is 3.7e-4
    # above that: the first harmonic of the quantisation error, damped by
    # exp(-2 pi^2 0.655^2) = 2.1e-4 (see test_quantiser), has not quite gone
    assert 1.47587e-4 * (1 - 1e-6) < c.achieved_sigma_rad < 1.47587e-4 * (1 + 1e-3)
    assert req.worst_case_angle_rad == pytest.approx(3 * math.pi / 4)


def test_infeasible_case_says_what_would_work():
    sol = solve(base(noise_floor="-90 dB"))
    (c,) = sol.cases
    assert not c.feasible and c.adc_bits is None and c.sensitivity_v is None
    assert c.noise_floor_required_db == pytest.approx(sol.requirements.noise_floor_limit_db)
    assert c.margin_db == pytest.approx(-97.892465 - (-90), abs=1e-5)  # negative: short of it
    # n = 2.5 * 10^-4.5 = 7.9057e-5; A_min = n sqrt(1.2) / sigma* = 0.49620 V
    assert c.amplitude_min_required_v == pytest.approx(0.49620, rel=1e-4)
    ok = solve(base(**{"noise_floor": "-90 dB", "amplitude.min": "0.4963 V"}))
    assert ok.cases[0].feasible
    assert not solve(base(**{"noise_floor": "-90 dB", "amplitude.min": "0.4961 V"})).cases[0].feasible


def test_level_and_rotation_conversion():
    # 3 sigma: sigma* is a third; rotation: alpha* = n K psi* = 2 * 0.277 * psi*
    s = base(**{"target.level": "3 sigma", "target.angle": "rotation", "target.angle_error": "0.03 deg",
                 "noise_floor": "-110 dB"})
    assert s.target_sigma_rad == pytest.approx(math.radians(0.03) * 0.554 / 3)
    sol = solve(s)
    assert sol.requirements.target_electrical_rad == pytest.approx(math.radians(0.03) * 0.554)
    c = sol.cases[0]
    assert c.achieved_angle_error_rad == pytest.approx(3 * c.achieved_sigma_rad)


def test_noise_references():
    # -100 dB against A_max = 2 V is 20 uV at the ADC, against 1 V it is 10 uV
    for ref, v in [("max_amplitude", 2.0), ("min_amplitude", 0.2), ("1 V", 1.0), ("full_scale", 2.5)]:
        s = base(noise_reference=ref)
        assert s.reference_v == v
        out = budget_arrays(**spec_arrays(s))
        assert out["noise_v"][0] == pytest.approx(v * 1e-5)
    s = base(noise_reference="min_amplitude", noise_floor="-20 dB")
    assert solve(s).cases[0].amplitude_min_required_v is None  # noise scales with A_min


def test_quantisation_noise_formula():
    # 16 bits over +-2.5 V: LSB = 5/65536 = 76.29 uV; /sqrt(12) = 22.02 uV; M = 4 halves it
    assert quantisation_noise(16, 2.5) == pytest.approx(5 / 65536 / math.sqrt(12))
    assert quantisation_noise(16, 2.5, 0, 4) == pytest.approx(5 / 65536 / math.sqrt(12) / 2)
    # 1.5 bits of ENOB loss: LSB of a 14.5-bit converter
    assert quantisation_noise(16, 2.5, 1.5) == pytest.approx(5 / 2**14.5 / math.sqrt(12))


def _worst_sigma(u_amp, n, c, r, q):
    """Worst-case linear sigma over a dense angle grid, computed from the error model."""
    a = np.linspace(0, np.pi, 20001)
    s1 = np.sqrt(n * n + q * q)
    s2 = np.sqrt((c * n) ** 2 + q * q)
    rho = r * c * n * n / (s1 * s2)  # correlation of the totals: quantisation is independent
    return np.sqrt(linear_variance(u_amp * np.sin(a), u_amp * np.cos(a), s1, s2, rho).max())


@settings(max_examples=25, deadline=None)
@given(
    target=st.floats(1e-5, 1e-2),
    a_min=st.floats(1e-2, 1.0),
    nf=st.floats(-130, -60),
    r=st.floats(-0.9, 0.9),
    c=st.floats(0.3, 3.0),
    fs=st.floats(1.0, 10.0),
    loss=st.floats(0.0, 2.0),
    m=st.integers(1, 64),
    gain=st.floats(0.5, 5.0),
)
def test_round_trip_meets_target_and_one_bit_fewer_does_not(target, a_min, nf, r, c, fs, loss, m, gain):
    from hypothesis import assume

    from gyrocalc.quantiser import worst_case_rms

    a_adc = gain * a_min
    assume(a_adc <= 0.9 * fs)      # a signal beyond the full scale clips: no bits meet any target
    out = budget_arrays(sigma_target_rad=target, amplitude_min_v=a_min, noise_floor_db=nf, reference_v=fs,
                        correlation=r, channel_noise_ratio=c, full_scale_v=fs, enob_loss=loss,
                        samples_per_estimate=m, gain=gain)
    n = float(out["noise_v"])
    if not out["feasible"]:
        # even an ideal ADC misses: the analog noise alone exceeds the target
        assert _worst_sigma(a_adc, n, c, r, 0.0) >= target * (1 - 1e-6)
        return
    bits = int(out["adc_bits"])

    def real(nn, b):
        return float(worst_case_rms(a_adc, a_adc, nn, r, c, b, fs, loss, m))

    assert real(n, bits) <= target * (1 + 1e-9)
    assert float(out["achieved_sigma_rad"]) == pytest.approx(real(n, bits), rel=1e-12)
    if bits - 1 > loss:
        assert real(n, bits - 1) > target
    # the classical (dithered) budget is a lower bound on the bits and on the error
    q = float(quantisation_noise(bits, fs, loss, m))
    assert bits >= int(out["adc_bits_classical"])
    assert real(n, bits) >= _worst_sigma(a_adc, n, c, r, q) * (1 - 1e-9)
    # the sensitivity is the largest noise that still meets the target with these bits
    n_max = float(out["sensitivity_v"]) * gain
    assert real(n_max, bits) <= target * (1 + 1e-9)
    assert real(n_max * (1 + 1e-5), bits) > target


def test_configs_solve(configs):
    for path in sorted(configs.glob("hrg-*.yaml")):
        sol = solve(load_spec(path))
        assert sol.cases, path
        assert any(c.feasible for c in sol.cases), path
