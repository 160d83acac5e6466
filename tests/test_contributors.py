"""Tests of gyrocalc.contributors: each systematic term's formula against the simulator.

The simulator (gyrocalc.readout.simulate_readout with ``systematics``) is the
sample-by-sample model; the formulas are first order in dU/A. Every comparison allows
4 standard errors of the simulated mean (std / sqrt(T), the simulator's own std) plus
the bound on the neglected second-order remainder (contributors.linear_remainder_bound
of the term's |dU|/A, stated per test). The noise: 20 bits over +-2.5 V, 1.5 LSB per
sample on both channels, uncorrelated and equal, so the quantiser is dithered (its
mean error is of order exp(-2 pi^2 1.5^2) LSB, nil) and the atan2's second-order noise
bias, [(s2^2 - s1^2) U1 U2 + r s1 s2 (U1^2 - U2^2)] / A^4, is zero.
"""

import math
from dataclasses import FrozenInstanceError, fields, replace

import numpy as np
import pytest

from gyrocalc.stages.demodulator import crest_phases, noise_gain, sine_phases
from gyrocalc.contributors import (CONTRIBUTORS, INL_FITS, REGISTRY, ApertureJitter, CubicINL, GainMismatch,
                                   Offset, PhaseError, Skew, Window, combined_error, inl_c3_from_peak_lsb,
                                   inl_peak_lsb, linear_remainder_bound, over_angles, units_from_systematics)
from gyrocalc.errormodel import wrap_angle
from gyrocalc.readout import Systematics, simulate_readout

FS = 2.5
BITS = 20
LSB = 2 * FS / 2**BITS                    # 4.8 uV
NOISE = 1.5 * LSB                         # per sample, both channels
F0 = 1000.0
ANGLES = np.array([0.3, 1.0, 2.2, 4.0])   # none at a zero of sin 2a, cos 2a or sin 4a
AMPS = np.array([0.3, 1.5])
T = 1000

#: the schemes: (phases, Window, systematics timing keys)
SINE = (sine_phases(64, 1 / 32), Window.sine(64, 1 / 32), dict(carrier_hz=F0, sample_rate_hz=32 * F0))
# 3.11 periods in 100 samples, phase 0.3: a window with a quadrature leak S' = 0.029 and a DC gain 0.058
RATIO = 0.0311
ODD = (sine_phases(100, RATIO, 0.3), Window.sine(100, RATIO, 0.3),
       dict(carrier_hz=F0, sample_rate_hz=F0 / RATIO, carrier_phase_rad=0.3))
CREST = (crest_phases(16), Window.crest(16), dict(carrier_hz=F0, sample_rate_hz=2 * F0))


def _simulate(scheme, amps=AMPS, angles=ANGLES, trials=T, seed=5, **sys_kw):
    ph, _, timing = scheme
    sy = Systematics(**timing, **sys_kw)
    res = simulate_readout(amps, angles, sample_noise_v=NOISE, correlation=0.0, adc_bits=BITS, full_scale_v=FS,
                           phases=ph, trials=trials, seed=seed, systematics=sy)
    assert res.clipped_fraction == 0.0
    return res, sy


def _exact(u1_hat, u2_hat, angles=ANGLES):
    """The noise-free angle error of deviated estimates, atan2 exactly (wrapped). [rad]"""
    return wrap_angle(np.arctan2(u1_hat, u2_hat) - angles)


def _u(angles=ANGLES, amps=AMPS):
    a = np.asarray(amps, float)[:, None]
    return a * np.sin(angles), a * np.cos(angles)


def _agree(res, pred, u, exact=None):
    """The simulation against the formula, within 4 se plus the neglected remainder.

    With ``exact`` (the term's deviated estimates through atan2, no linearisation): the
    simulated mean is the exact value within 4 se, and the formula is the exact value
    within linear_remainder_bound(u). Without: the mean is the formula within
    4 se + linear_remainder_bound(u). Either way the formula's signal is > 50 se, so the
    comparison tests the formula, not the noise. Returns max |mean - pred| / se.
    """
    se = res.std_rad / math.sqrt(res.trials)
    rem = linear_remainder_bound(u)
    if exact is None:
        assert np.all(np.abs(res.mean_rad - pred) <= 4 * se + rem), (np.abs(res.mean_rad - pred) / se, pred)
    else:
        assert np.all(np.abs(res.mean_rad - exact) <= 4 * se), (np.abs(res.mean_rad - exact) / se)
        assert np.all(np.abs(exact - pred) <= rem)
    assert np.max(np.abs(pred)) > 50 * np.max(se)
    return float(np.max(np.abs(res.mean_rad - pred) / se))


# ---------------------------------------------------------------------------------------
# 1. Each term against the simulator


@pytest.mark.parametrize("scheme", [SINE, CREST], ids=["sine", "crest"])
def test_gain_mismatch(scheme):
    eps = 3e-4
    res, _ = _simulate(scheme, gain_mismatch=eps)
    pred = GainMismatch(eps).error(ANGLES, AMPS[:, None])
    assert np.allclose(pred, eps / 2 * np.sin(2 * ANGLES))
    u1, u2 = _u()
    _agree(res, pred, u=eps, exact=_exact((1 + eps) * u1, u2))   # |dU1| / A = eps |sin a| <= eps


@pytest.mark.parametrize("scheme", [SINE, CREST], ids=["sine", "crest"])
def test_coherent_offsets(scheme):
    o = (3e-5, -2e-5)
    res, _ = _simulate(scheme, offset_v=o)
    pred = Offset(*o).error(ANGLES, AMPS[:, None])
    u1, u2 = _u()
    _agree(res, pred, u=math.hypot(*o) / AMPS[:, None], exact=_exact(u1 + o[0], u2 + o[1]))


def test_dc_offsets_enter_through_the_windows_dc_gain():
    d = (2e-4, 1.5e-4)
    # a whole-period window rejects DC: the mean is the noise's (zero) within 4 se
    res, _ = _simulate(SINE, dc_offset_v=d)
    assert np.all(np.abs(res.mean_rad) <= 4 * res.std_rad / math.sqrt(T))
    # 3.11 periods: o_i = D d_i with D = sum w / C = 0.058
    res, _ = _simulate(ODD, dc_offset_v=d)
    unit = Offset.from_dc(*d, ODD[1])
    assert unit.offset1_v == pytest.approx(0.0584 * d[0], rel=1e-3)
    u1, u2 = _u()
    _agree(res, unit.error(ANGLES, AMPS[:, None]), u=math.hypot(unit.offset1_v, unit.offset2_v) / AMPS[:, None],
           exact=_exact(u1 + unit.offset1_v, u2 + unit.offset2_v))


@pytest.mark.parametrize("scheme", [SINE, CREST], ids=["sine", "crest"])
def test_skew_is_second_order_over_whole_periods(scheme):
    dt = 3.2e-6                                # b = 2 pi f0 dt = 0.020 rad
    res, _ = _simulate(scheme, skew_s=dt)
    b = 2 * math.pi * F0 * dt
    pred = Skew(dt, F0, window=scheme[1]).error(ANGLES, AMPS[:, None])
    # the starting point: a gain error cos b - 1 on channel 1
    assert np.allclose(pred, -(1 - math.cos(b)) / 2 * np.sin(2 * ANGLES), rtol=1e-9, atol=1e-15)
    u1, u2 = _u()
    _agree(res, pred, u=1 - math.cos(b), exact=_exact(u1 * math.cos(b), u2))


def test_skew_with_a_leaky_window_and_a_quadrature_wave():
    # S' != 0 makes the skew first order (-S' b / 2 sin 2a); q adds q b cos^2 a
    dt, q = 1e-7, 0.05                         # b = 6.3e-4 rad
    win = ODD[1]
    res, _ = _simulate(ODD, skew_s=dt, quadrature=q)
    pred_skew = Skew(dt, F0, quadrature=q, window=win).error(ANGLES, AMPS[:, None])
    # the window's own quadrature leak q S' (no skew) belongs to the phase-error unit
    pred = pred_skew + PhaseError(0.0, q, win).error(ANGLES, AMPS[:, None])
    b = 2 * math.pi * F0 * dt
    # |dU| / A <= |eps_b| + q |lambda_b| + q |S'|
    u = abs(math.cos(b) - 1 - win.leak * math.sin(b)) + q * (abs(math.sin(b)) + 2 * abs(win.leak))
    u1, u2 = _u()
    s = win.leak                               # U_hat / C by hand, Q1 = q U2, Q2 = -q U1
    exact = _exact(u1 * (math.cos(b) - s * math.sin(b)) + q * u2 * (s * math.cos(b) + math.sin(b)), u2 - q * u1 * s)
    _agree(res, pred, u=u, exact=exact)
    # the skew's part alone is resolved too: without it the simulation is rejected
    se = res.std_rad / math.sqrt(T)
    assert np.max(np.abs(res.mean_rad - (pred - pred_skew)) / se) > 20


@pytest.mark.parametrize("scheme", [SINE, CREST, ODD], ids=["sine", "crest", "3.11 periods"])
def test_phase_error_with_a_quadrature_wave(scheme):
    phi, q = 2e-3, 0.05                        # q phi = 1e-4 rad
    res, _ = _simulate(scheme, phase_error_rad=phi, quadrature=q)
    unit = PhaseError(phi, q, scheme[1])
    pred = unit.error(ANGLES, AMPS[:, None])
    # a constant, q tan(phi + atan S'), the same at every angle and amplitude
    assert np.ptp(pred) == 0 and pred[0, 0] == pytest.approx(q * math.tan(phi + math.atan(scheme[1].leak)))
    # dU = tan(.) (Q1, Q2), |Q| = q A; exactly a turn by atan(q tan(.))
    _agree(res, pred, u=abs(pred[0, 0]), exact=np.arctan(pred))


def test_quadrature_alone_needs_a_phase_error_or_a_leaky_window():
    res, _ = _simulate(SINE, quadrature=0.05)
    assert np.all(np.abs(res.mean_rad) <= 4 * res.std_rad / math.sqrt(T))


INL_AMPS = np.array([0.8, 2.0])


@pytest.mark.parametrize("scheme, k3", [(SINE, 0.75), (CREST, 1.0)], ids=["sine", "crest"])
def test_cubic_inl(scheme, k3):
    c3 = 2e-4                                  # [1/V^2]: 4e-4 relative at 1.5 V... 8e-4 at 2 V
    res, _ = _simulate(scheme, amps=INL_AMPS, inl_c3=c3)
    unit = CubicINL(c3, scheme[1])
    pred = unit.error(ANGLES, INL_AMPS[:, None])
    assert scheme[1].cubic == pytest.approx(k3, abs=1e-12)
    assert np.allclose(pred, -(k3 / 4) * c3 * INL_AMPS[:, None] ** 2 * np.sin(4 * ANGLES), rtol=1e-12)
    # the noise's 3 c3 s^2 gain is common to the (equal-noise) channels; |dU_i| / A <= c3 K3 A^2
    u1, u2 = _u(amps=INL_AMPS)
    _agree(res, pred, u=c3 * k3 * INL_AMPS[:, None] ** 2,
           exact=_exact(u1 * (1 + c3 * k3 * u1**2), u2 * (1 + c3 * k3 * u2**2)))
    # the crest and sine factors differ by 4/3: the other scheme's K3 is rejected
    wrong = pred * ((1.0 if k3 == 0.75 else 0.75) / k3)
    assert np.max(np.abs(res.mean_rad - wrong) / (res.std_rad / math.sqrt(T))) > 20


def test_aperture_jitter_variance_and_mean_on_the_sine_scheme():
    b = 3e-2                                   # w0 sigma_j [rad]
    sigma = b / (2 * math.pi * F0)
    trials = 4000
    res, _ = _simulate(SINE, trials=trials, aperture_jitter_s=sigma)
    unit = ApertureJitter(sigma, F0, SINE[1])
    g = noise_gain(SINE[0])
    noise_var = g * (NOISE**2 + LSB**2 / 12) / AMPS[:, None] ** 2   # each channel's, at 1/A^2 weight
    var = unit.variance(ANGLES, AMPS[:, None])
    assert np.allclose(var, b**2 / (8 * 64) * np.sin(2 * ANGLES) ** 2, rtol=1e-12)
    # a sample variance has relative se sqrt(2 / (T - 1)) (2.2 %); 4 se; jitter is >= 90 % of it
    total = var + noise_var
    assert np.all(var / total > 0.9)
    assert np.all(np.abs(res.std_rad**2 / total - 1) <= 4 * math.sqrt(2 / (trials - 1)))
    # the mean: -(b^2/2) sin cos (E cos(w0 j) = exp(-b^2/2)) plus the atan2's bias of the
    # channel-1-only jitter noise, -(var dU1) U1 U2 / A^4 = -b^2 G_s sin^3 cos (1 % of it)
    mean = unit.error(ANGLES, AMPS[:, None]) - b**2 * SINE[1].slope_gain * np.sin(ANGLES) ** 3 * np.cos(ANGLES)
    se = res.std_rad / math.sqrt(trials)
    assert np.all(np.abs(res.mean_rad - mean) <= 4 * se)
    assert np.max(np.abs(mean) / se) > 8


def test_crest_sampling_is_insensitive_to_jitter_to_first_order():
    b = 1e-3
    res, _ = _simulate(CREST, aperture_jitter_s=b / (2 * math.pi * F0))
    unit = ApertureJitter(b / (2 * math.pi * F0), F0, CREST[1])
    assert np.max(unit.variance(ANGLES, AMPS[:, None])) < 1e-36         # G_s = 0 (rounding)
    # what is left is b^4 / (2M) sin^2 cos^2 = 8e-15 rad^2, below 1e-3 of the noise's
    noise_var = noise_gain(CREST[0]) * (NOISE**2 + LSB**2 / 12) / AMPS[:, None] ** 2
    assert np.all(np.abs(res.std_rad**2 / noise_var - 1) <= 4 * math.sqrt(2 / (T - 1)))
    # the sine scheme's G_s = 1/(2M) would have made it >= 10 times the noise here
    assert np.all(b**2 / (2 * 16) * np.sin(2 * ANGLES) ** 2 / 4 > 10 * noise_var[0])


# ---------------------------------------------------------------------------------------
# 2. The INL conversions


def test_inl_fit_factors_against_dense_fits():
    u = np.linspace(-1.0, 1.0, 200_001)
    cub = u**3
    # terminal: the line through the end points is u itself
    assert np.max(np.abs(cub - u)) == pytest.approx(INL_FITS["terminal"], rel=1e-9)
    # least squares over a uniform input: the slope of the odd fit
    slope = np.dot(u, cub) / np.dot(u, u)
    assert slope == pytest.approx(0.6, rel=1e-4)
    assert np.max(np.abs(cub - slope * u)) == pytest.approx(INL_FITS["least-squares"], rel=1e-4)
    # minimax: the best slope on a fine scan, 3/4 (Chebyshev)
    slopes = np.linspace(0.70, 0.80, 2001)
    peaks = np.array([np.max(np.abs(cub - s * u)) for s in slopes[::20]])
    best = slopes[::20][np.argmin(peaks)]
    assert best == pytest.approx(0.75, abs=1e-3) and peaks.min() == pytest.approx(INL_FITS["minimax"], rel=1e-3)


def test_inl_conversions_round_trip():
    c3 = inl_c3_from_peak_lsb(2.0, FS, 16, "terminal")
    # by hand: 2 LSB = 2 * 76.3 uV = 2 |c3| FS^3 / (3 sqrt 3)
    assert c3 == pytest.approx(2 * (2 * FS / 2**16) * 3 * math.sqrt(3) / (2 * FS**3), rel=1e-12)
    for fit in INL_FITS:
        assert inl_peak_lsb(inl_c3_from_peak_lsb(1.5, FS, 18, fit), FS, 18, fit) == pytest.approx(1.5, rel=1e-12)
    assert CubicINL.from_peak_lsb(2.0, FS, 16).c3_per_v2 == pytest.approx(c3)
    with pytest.raises(ValueError, match="fit"):
        inl_peak_lsb(1e-3, FS, 16, "best")


# ---------------------------------------------------------------------------------------
# 3. Inverse: at the parameter it returns the worst case is the share


def _worst(unit, a_min, a_max):
    """Worst over the dense angle grid of sqrt(error^2 + variance) at A_min and A_max (and either skew sign)."""
    if isinstance(unit, Skew):
        return max(_worst1(unit, a_min, a_max), _worst1(replace(unit, skew_s=-unit.skew_s), a_min, a_max))
    return _worst1(unit, a_min, a_max)


def _worst1(unit, a_min, a_max):
    out = 0.0
    grid = np.linspace(0, 2 * math.pi, 4097)
    for amp in (a_min, a_max):
        if unit.kind == "systematic":
            out = max(out, float(over_angles((unit,), amp, n=4096).worst_rad[0]))
        else:
            out = max(out, float(np.max(np.sqrt(unit.error(grid, amp) ** 2 + unit.variance(grid, amp)))))
    return out


UNITS = [
    (GainMismatch(1e-3), 2e-5),
    (Offset(1e-4, -3e-4), 2e-5),
    (Skew(1e-6, F0), 2e-5),
    (Skew(-1e-7, F0, quadrature=0.02, phase_error_rad=0.01, window=ODD[1]), 2e-5),
    (PhaseError(1e-3, 0.05, SINE[1]), 2e-5),
    (PhaseError(1e-3, 0.05, ODD[1]), 3e-3),    # the window's leak alone gives q S' = 1.4e-3
    (CubicINL(-1e-3, SINE[1]), 2e-5),
    (ApertureJitter(1e-7, F0, SINE[1]), 2e-5),
    (ApertureJitter(1e-7, F0, CREST[1]), 2e-5),
]


@pytest.mark.parametrize("unit, share", UNITS, ids=lambda u: getattr(u, "name", ""))
def test_inverse_round_trip(unit, share):
    a_min, a_max = 0.2, 2.0
    mag = unit.inverse(share, a_min, a_max)
    at = unit.scaled(mag)
    # the grid's refined maximum (parabola; jitter: 4097 raw points, 1.2e-6 relative)
    assert _worst(at, a_min, a_max) == pytest.approx(share, rel=2e-6)
    # a little more is over the share
    assert _worst(unit.scaled(1.01 * mag), a_min, a_max) > share
    # and the window alone over the share: nothing is left
    if isinstance(unit, PhaseError):
        assert unit.inverse(0.5 * abs(unit.quadrature * unit.window.leak)) == 0.0 or unit.window.leak == 0


def test_inverse_by_hand():
    assert GainMismatch().inverse(1e-4, 0.1) == 2e-4
    assert Offset().inverse(1e-4, 0.1) == pytest.approx(1e-5)
    assert CubicINL().inverse(1e-4, 0.1, 2.0) == pytest.approx(4e-4 / (0.75 * 4.0))
    with pytest.raises(ValueError, match="a_max_v"):
        CubicINL().inverse(1e-4, 0.1)
    # skew over whole periods: (1 - cos b)/2 = share
    b = 2 * math.pi * F0 * Skew(carrier_hz=F0).inverse(1e-4)
    assert (1 - math.cos(b)) / 2 == pytest.approx(1e-4, rel=1e-12)
    assert PhaseError(quadrature=0.1).inverse(1e-4) == pytest.approx(math.atan(1e-3))
    assert PhaseError().inverse(1e-4) == math.inf
    # jitter on whole periods: sqrt(G_s) b / 2 = share to first order (the mean adds b^4/16)
    s = ApertureJitter(carrier_hz=F0, window=SINE[1]).inverse(1e-5)
    assert 2 * math.pi * F0 * s * math.sqrt(1 / 128) / 2 == pytest.approx(1e-5, rel=1e-6)


def test_registry():
    assert tuple(REGISTRY) == ("gain_mismatch", "offset", "skew", "phase_error", "inl", "aperture_jitter")
    assert all(REGISTRY[c.name] is c for c in CONTRIBUTORS)
    for cls in CONTRIBUTORS:
        unit = cls()
        assert callable(unit.error) and callable(unit.inverse) and callable(unit.scaled)
        assert cls.kind in ("systematic", "random") and (cls.kind == "systematic") != hasattr(unit, "variance")
        with pytest.raises(FrozenInstanceError):
            setattr(unit, fields(cls)[0].name, 1.0)


# ---------------------------------------------------------------------------------------
# 4. Terms together: the per-angle sum, its RMS and worst case over the angles


COMBINED = {
    "gain + offset + INL": dict(gain_mismatch=2e-4, offset_v=(4e-5, 2e-5), inl_c3=1e-4),
    "skew + phase error + gain": dict(skew_s=2.5e-6, phase_error_rad=1e-3, quadrature=0.05, gain_mismatch=-1e-4),
}


def _combined_exact(kw, angles, amp):
    """The noise-free angle error of a combination, by hand, on a whole-period sine window. [rad]

    gain + offset + INL: channel 1's sample is X c_k with X = (1 + eps) U1 + o1 (the offset is
    coherent), and the cubic makes it X + c3 (3/4) X^3. skew + phase error: channel i's
    in-phase sum is U_i cos(b_i) + Q_i sin(b_i) (b_1 = phi + b, b_2 = phi), Q1 = q U2,
    Q2 = -q U1.
    """
    u1, u2 = _u(angles, [amp])
    eps = kw.get("gain_mismatch", 0.0)
    if "inl_c3" in kw:
        c3, (o1, o2) = kw["inl_c3"], kw["offset_v"]
        x1, x2 = (1 + eps) * u1 + o1, u2 + o2
        return _exact(x1 + 0.75 * c3 * x1**3, x2 + 0.75 * c3 * x2**3, angles)[0]
    phi, q, b = kw["phase_error_rad"], kw["quadrature"], 2 * math.pi * F0 * kw["skew_s"]
    x1 = (1 + eps) * (u1 * math.cos(phi + b) + q * u2 * math.sin(phi + b))
    x2 = u2 * math.cos(phi) - q * u1 * math.sin(phi)
    return _exact(x1, x2, angles)[0]


@pytest.mark.parametrize("name", list(COMBINED))
def test_combined_rms_and_worst_case(name):
    kw = COMBINED[name]
    amp = 1.2
    n = 32                                     # uniform: e^2 has harmonics up to 8 alpha < 32
    grid = np.arange(n) * (2 * math.pi / n)
    units = units_from_systematics(Systematics(carrier_hz=F0, **kw), SINE[1])
    assert len(units) == 3
    summary = over_angles(units, amp)
    angles = np.append(grid, summary.worst_angle_rad)
    res, _ = _simulate(SINE, amps=[amp], angles=angles, **kw)
    pred = combined_error(units, angles, amp)
    exact = _combined_exact(kw, angles, amp)
    # the formula against the exact combination: the remainder of (L) on the summed dU
    # plus the products of two terms (gain x INL 3 eps c3 A^2, offset x INL 3 c3 A |o|,
    # skew x gain eps b, phase x gain eps q phi): below 2.5 u^2, u the sum of the terms' |dU| / A
    b = 2 * math.pi * F0 * kw.get("skew_s", 0)
    u = (abs(kw.get("gain_mismatch", 0)) + math.hypot(*kw.get("offset_v", (0, 0))) / amp
         + abs(kw.get("inl_c3", 0)) * 0.75 * amp**2 + (1 - math.cos(b))
         + kw.get("quadrature", 0) * (abs(math.sin(b)) + abs(math.tan(kw.get("phase_error_rad", 0)))))
    assert np.all(np.abs(pred - exact) <= 2.5 * u * u)
    # the simulation against the exact combination, per angle: 4 se
    se = res.std_rad[0] / math.sqrt(T)
    m = res.mean_rad[0]
    assert np.all(np.abs(m - exact) <= 4 * se), np.abs(m - exact) / se
    # RMS over the uniform angles: the grid's is the dense one's; the simulated one within
    # 4 se (d rms = sum e_j de_j / (n rms)) plus the formula's distance from the exact
    assert math.sqrt(np.mean(pred[:n] ** 2)) == pytest.approx(summary.rms_rad[0], rel=1e-12)
    rms_sim = math.sqrt(np.mean(m[:n] ** 2))
    rms_exact = math.sqrt(np.mean(exact[:n] ** 2))
    se_rms = math.sqrt(np.sum((exact[:n] * se[:n]) ** 2)) / (n * rms_exact)
    assert abs(rms_sim - rms_exact) <= 4 * se_rms
    assert abs(rms_sim - summary.rms_rad[0]) <= 4 * se_rms + abs(rms_exact - summary.rms_rad[0])
    # the worst case, at the angle over_angles found: the simulated |mean| there
    assert abs(abs(m[-1]) - summary.worst_rad[0]) <= 4 * se[-1] + abs(exact[-1] - pred[-1])
    assert summary.worst_rad[0] > 50 * se[-1]
    # and no grid angle is worse
    assert summary.worst_rad[0] >= np.max(np.abs(pred[:n]))


def test_empty_systematics_match_the_default_path_and_bad_timing_is_refused():
    # Systematics() injects nothing: the estimates' statistics equal the default path's
    # (same stream; the arithmetic differs in the last bits)
    ph = SINE[0]
    kw = dict(sample_noise_v=NOISE, correlation=0.0, adc_bits=BITS, full_scale_v=FS, phases=ph, trials=200, seed=3)
    a = simulate_readout(AMPS, ANGLES, **kw)
    b = simulate_readout(AMPS, ANGLES, systematics=Systematics(), **kw)
    assert np.allclose(a.mean_rad, b.mean_rad, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="carrier_hz"):
        simulate_readout(AMPS, ANGLES, systematics=Systematics(phase_error_rad=1e-3), **kw)
    with pytest.raises(ValueError, match="do not give"):
        simulate_readout(AMPS, ANGLES, systematics=Systematics(phase_error_rad=1e-3, carrier_hz=F0,
                                                               sample_rate_hz=31 * F0), **kw)
