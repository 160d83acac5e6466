"""The inversion, pinned by hand arithmetic and checked as round trips."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gyrocalc.budget import budget_arrays, quantisation_noise, solve, spec_arrays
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
    # noiseless: q <= B -> LSB <= 1.2091769e-4 -> 2^N >= 41349 -> N = 16
    assert req.adc_bits_noiseless_front_end == 16
    (c,) = sol.cases
    assert c.feasible and c.adc_bits == 17
    assert c.ideal_snr_db == pytest.approx(104.10)
    assert c.lsb_v == pytest.approx(5 / 131072)
    assert c.quantisation_noise_v == pytest.approx(5 / 131072 / math.sqrt(12))
    assert c.sensitivity_v == pytest.approx(3.02380e-5, rel=1e-5)
    assert c.noise_floor_required_db == pytest.approx(-98.3477, abs=1e-4)
    assert c.margin_db == pytest.approx(1.6523, abs=1e-4)
    # achieved: sqrt(q^2 + 1.2 n^2) / A_min = sqrt(1.2126596e-10 + 7.5e-10)/0.2 = 1.47587e-4 rad
    assert c.achieved_sigma_rad == pytest.approx(1.47587e-4, rel=1e-5)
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


@settings(max_examples=60, deadline=None)
@given(
    target=st.floats(1e-6, 1e-2),
    a_min=st.floats(1e-3, 1.0),
    nf=st.floats(-140, -60),
    r=st.floats(-0.95, 0.95),
    c=st.floats(0.2, 5.0),
    fs=st.floats(1.0, 10.0),
    loss=st.floats(0.0, 3.0),
    m=st.integers(1, 64),
    gain=st.floats(0.5, 20.0),
)
def test_round_trip_meets_target_and_one_bit_fewer_does_not(target, a_min, nf, r, c, fs, loss, m, gain):
    out = budget_arrays(sigma_target_rad=target, amplitude_min_v=a_min, noise_floor_db=nf, reference_v=fs,
                        correlation=r, channel_noise_ratio=c, full_scale_v=fs, enob_loss=loss,
                        samples_per_estimate=m, gain=gain)
    n = float(out["noise_v"])
    if not out["feasible"]:
        # even an ideal ADC misses: the analog noise alone exceeds the target
        assert _worst_sigma(gain * a_min, n, c, r, 0.0) >= target * (1 - 1e-6)
        return
    bits = int(out["adc_bits"])
    q = float(quantisation_noise(bits, fs, loss, m))
    assert _worst_sigma(gain * a_min, n, c, r, q) <= target * (1 + 1e-6)
    assert float(out["achieved_sigma_rad"]) == pytest.approx(_worst_sigma(gain * a_min, n, c, r, q), rel=1e-6)
    if bits - 1 > loss:
        q_fewer = float(quantisation_noise(bits - 1, fs, loss, m))
        assert _worst_sigma(gain * a_min, n, c, r, q_fewer) > target * (1 - 1e-6)
    # the sensitivity is the largest input-referred noise that still meets the target
    n_max = float(out["sensitivity_v"]) * gain
    assert _worst_sigma(gain * a_min, n_max, c, r, q) == pytest.approx(target, rel=1e-6)


def test_configs_solve(configs):
    for path in sorted(configs.glob("hrg-*.yaml")):
        sol = solve(load_spec(path))
        assert sol.cases, path
        assert any(c.feasible for c in sol.cases), path
