"""The inversion of the seed's eq. (13): from an angle target to ADC bits and sensitivity.

DESIGN.md section 3. Every voltage here is referred to the ADC input unless its name says
``input`` (the pick-off side of the front-end gain G). Per channel, the envelope
estimate carries analog noise n (channel 1; channel 2 has c n, c = channel_noise_ratio)
with correlation r between the channels, plus the quantisation noise q of its own ADC
conversion, independent between channels. The covariance is therefore

    S = q^2 I + n^2 R,   R = [[1, r c], [r c, c^2]],

and its largest eigenvalue is q^2 + n^2 lambda_R with lambda_R = lambda_max(R)
(= 1 + |r| for c = 1). The worst-case linear variance (13) over the angle is
lambda_max(S) / (G A_min)^2, so the design meets a 1-sigma target sigma* when

    q^2 + n^2 lambda_R <= B^2,   B = sigma* G A_min.

This is DESIGN.md's ``sigma_n^2 + sigma_q^2 <= sigma_tot*^2`` with the one refinement
that the quantisation noise, being independent per channel, is not multiplied by
(1 + |r|). For r = 0 and c = 1 the two are identical; for r != 0 DESIGN's form asks for
up to half a bit more than needed. ``allowed_noise_v`` = B / sqrt(lambda_R) is DESIGN's
sigma_tot*: the total per-channel noise allowed if all of it had correlation r, and the
noise-floor limit above which no ADC helps.

The functions are vectorised: every argument broadcasts, so a sweep is one call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .errormodel import noise_eigen_max, worst_case_angle

__all__ = [
    "channel_totals",
    "quantisation_noise",
    "lsb",
    "budget_arrays",
    "CASE_KEYS",
    "Requirements",
    "Case",
    "Solution",
    "solve",
]

#: headroom for noise peaks above the largest signal, in per-sample noise standard
#: deviations (solve's warning and check's clipping test)
CLIP_SIGMAS = 4.5
#: more bits than any converter offers: solve warns
MAX_PRACTICAL_BITS = 32

# bits are found by a ceiling of a real number; allow for floating-point round-off so an
# exactly sufficient resolution is not bumped by one.
_BITS_EPS = 1e-9


def lsb(bits, full_scale_v, enob_loss=0.0):
    """Step of an N-bit bipolar ADC spanning -FS..+FS: 2 FS / 2^(N - enob_loss). [V]"""
    bits = np.asarray(bits, dtype=float)
    return 2.0 * np.asarray(full_scale_v, dtype=float) / np.exp2(bits - enob_loss)


def quantisation_noise(bits, full_scale_v, enob_loss=0.0, samples_per_estimate=1):
    """Quantisation noise of one envelope estimate, LSB / sqrt(12) / sqrt(M). [V rms]

    Valid when the analog noise dithers the quantiser (n >~ LSB/2); below that the error
    is a deterministic function of the input (see ``gyrocalc simulate``).
    """
    return lsb(bits, full_scale_v, enob_loss) / np.sqrt(12.0 * np.asarray(samples_per_estimate, dtype=float))


def _db(x):
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(x)


def budget_arrays(*, sigma_target_rad, amplitude_min_v, noise_floor_db, reference_v,
                  correlation, channel_noise_ratio=1.0, full_scale_v, enob_loss=0.0,
                  samples_per_estimate=1, gain=1.0, bandwidth_hz=np.nan, level_k=1.0,
                  reference_scales_with_amplitude=False):
    """Solve the budget for arrays of design points (all arguments broadcast).

    Parameters
    ----------
    sigma_target_rad : array_like
        Allowed 1-sigma electrical-angle error sigma*. [rad]
    amplitude_min_v : array_like
        Smallest envelope amplitude at the input stage, A_min. [V]
    noise_floor_db : array_like
        Analog noise of channel 1's envelope estimate against ``reference_v``. [dB]
    reference_v : array_like
        The voltage 0 dB means, at the ADC input. [V]
    correlation : array_like
        Correlation r of the two channels' analog noise. [-]
    channel_noise_ratio : array_like
        c = s2 / s1 of the analog noise. [-]
    full_scale_v : array_like
        ADC peak input FS (bipolar). [V]
    enob_loss : array_like
        Bits lost to non-idealities. [bit]
    samples_per_estimate : array_like
        Samples M averaged per envelope estimate. [-]
    gain : array_like
        Front-end gain G from pick-off to ADC input. [V/V]
    bandwidth_hz : array_like
        Noise bandwidth for the sensitivity density; NaN for none. [Hz]
    level_k : array_like
        Coverage factor of the target, to state the achieved error at the same level. [-]
    reference_scales_with_amplitude : bool
        True when the noise reference is the minimum amplitude (then no amplitude makes
        an infeasible case feasible).

    Returns
    -------
    dict of ndarray
        The :data:`CASE_KEYS` columns plus ``allowed_noise_v``, ``noise_floor_limit_db``
        and ``adc_bits_noiseless_front_end``; ``adc_bits`` and the quantities that
        depend on it are NaN where infeasible.
    """
    # extreme but valid inputs (a 1e300 V full scale) may overflow to inf: such results
    # come out as "no finite answer" (None in JSON), never as a warning
    with np.errstate(all="ignore"):
        return _budget_arrays(sigma_target_rad, amplitude_min_v, noise_floor_db, reference_v, correlation,
                              channel_noise_ratio, full_scale_v, enob_loss, samples_per_estimate, gain,
                              bandwidth_hz, level_k, reference_scales_with_amplitude)


def _budget_arrays(sigma_target_rad, amplitude_min_v, noise_floor_db, reference_v, correlation,
                   channel_noise_ratio, full_scale_v, enob_loss, samples_per_estimate, gain,
                   bandwidth_hz, level_k, reference_scales_with_amplitude):
    sig = np.asarray(sigma_target_rad, dtype=float)
    g = np.asarray(gain, dtype=float)
    a_adc = g * np.asarray(amplitude_min_v, dtype=float)
    c = np.asarray(channel_noise_ratio, dtype=float)
    r = np.asarray(correlation, dtype=float)
    fs = np.asarray(full_scale_v, dtype=float)
    loss = np.asarray(enob_loss, dtype=float)
    m = np.asarray(samples_per_estimate, dtype=float)
    nf = np.asarray(noise_floor_db, dtype=float)
    ref = np.asarray(reference_v, dtype=float)

    lam_r = noise_eigen_max(1.0, c, r)              # lambda_max(R), R = [[1, rc], [rc, c^2]]
    budget = sig * a_adc                            # B: allowed sqrt(lambda_max(S)) [V]
    allowed = budget / np.sqrt(lam_r)               # DESIGN's sigma_tot*
    limit_db = _db(allowed / ref)
    noise = ref * 10.0 ** (nf / 20.0)               # analog noise n at the ADC [V]
    q_room2 = budget * budget - noise * noise * lam_r   # room left for q^2
    feasible = q_room2 > 0.0

    # smallest integer N with q(N) <= q_max; q(N) = 2 FS 2^-(N - loss) / sqrt(12 M)
    def bits_for(q_max):
        with np.errstate(divide="ignore", invalid="ignore"):
            x = loss + np.log2(2.0 * fs / (q_max * np.sqrt(12.0 * m)))
        n_min = np.floor(loss) + 1.0
        return np.maximum(np.ceil(x - _BITS_EPS), n_min)

    with np.errstate(invalid="ignore"):
        q_max = np.sqrt(np.where(feasible, q_room2, np.nan))
    bits = bits_for(q_max)
    bits_noiseless = bits_for(budget)
    q = quantisation_noise(bits, fs, loss, m)
    with np.errstate(invalid="ignore"):
        n_max = np.sqrt((budget * budget - q * q) / lam_r)      # largest analog noise with N bits
        achieved = np.sqrt(q * q + noise * noise * lam_r) / a_adc
    required_db = np.where(feasible, _db(n_max / ref), limit_db)
    sens = n_max / g
    floor_sigma = noise * np.sqrt(lam_r) / a_adc
    a_needed = np.where(reference_scales_with_amplitude, np.nan,
                        noise * np.sqrt(lam_r) / (sig * g))
    step = lsb(bits, fs, loss)
    return {
        "noise_floor_db": nf,
        "noise_v": noise,
        "feasible": feasible,
        "adc_bits": bits,
        "ideal_snr_db": np.round(6.02 * bits + 1.76, 2),
        "lsb_v": step,
        "quantisation_noise_v": q,
        "sensitivity_v": sens,
        "sensitivity_v_per_sqrt_hz": sens / np.sqrt(np.asarray(bandwidth_hz, dtype=float)),
        "noise_floor_required_db": required_db,
        "margin_db": required_db - nf,
        "achieved_sigma_rad": achieved,
        "achieved_angle_error_rad": np.asarray(level_k, dtype=float) * achieved,
        "floor_sigma_rad": floor_sigma,
        "amplitude_min_required_v": a_needed,
        # the quantiser sees the per-sample noise n sqrt(M) (n is the noise of the
        # M-sample estimate); the LSB/sqrt(12) model needs it to be >= LSB/2
        # 1.0 / 0.0, NaN where infeasible (no ADC, so no question of dither)
        "dithered": np.where(feasible, (noise * np.sqrt(m) >= 0.5 * step).astype(float), np.nan),
        "allowed_noise_v": allowed,
        "noise_floor_limit_db": limit_db,
        "adc_bits_noiseless_front_end": bits_noiseless,
    }


#: The per-case output keys, in output order (JSON, CSV columns, sweep rows).
CASE_KEYS = (
    "noise_floor_db",
    "feasible",
    "adc_bits",
    "ideal_snr_db",
    "lsb_v",
    "quantisation_noise_v",
    "sensitivity_v",
    "sensitivity_v_per_sqrt_hz",
    "noise_floor_required_db",
    "margin_db",
    "achieved_sigma_rad",
    "achieved_angle_error_rad",
    "floor_sigma_rad",
    "amplitude_min_required_v",
    "dithered",
)

# keys that are meaningless where the case is infeasible
_NEEDS_BITS = {"adc_bits", "ideal_snr_db", "lsb_v", "quantisation_noise_v", "sensitivity_v",
               "sensitivity_v_per_sqrt_hz", "achieved_sigma_rad", "achieved_angle_error_rad", "dithered"}


def _scalar(key, value, feasible):
    v = value.item() if isinstance(value, np.ndarray) else value
    if key in _NEEDS_BITS and not feasible:
        return None
    if key in ("feasible", "dithered"):
        return bool(v)
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if key == "adc_bits":
        return int(v)
    return float(v)


@dataclass(frozen=True)
class Requirements:
    """What the target demands, independent of the noise floor.

    Attributes
    ----------
    target_angle_error_rad : float
        The target as given (rotation or electrical angle), at ``level``. [rad]
    target_level : str
        ``"1 sigma"``, ``"3 sigma"`` or the coverage probability.
    level_k : float
        Coverage factor k. [-]
    target_electrical_rad : float
        Allowed electrical-angle error at the level, alpha* = n K psi* for rotation. [rad]
    target_sigma_rad : float
        Allowed 1-sigma electrical-angle error, alpha*/k. [rad]
    worst_case_amplitude_v : float
        A_min at the input stage. [V]
    worst_case_angle_rad : float
        Electrical angle in [0, pi) where (13) is largest. [rad]
    full_scale_v : float
        ADC full scale. [V]
    noise_reference : str
        What the noise floors are relative to: full_scale, max_amplitude, min_amplitude, 1 V.
    reference_v : float
        What 0 dB of noise floor means, at the ADC input. [V]
    allowed_noise_v : float
        Allowed total noise per channel at the ADC input, sigma_tot*. [V rms]
    noise_floor_limit_db : float
        Noise floor above which no ADC resolution meets the target. [dB]
    adc_bits_noiseless_front_end : int or None
        Bits needed if the front end added no noise (None if no finite number). [bit]
    """

    target_angle_error_rad: float
    target_level: str
    level_k: float
    target_electrical_rad: float
    target_sigma_rad: float
    worst_case_amplitude_v: float
    worst_case_angle_rad: float
    full_scale_v: float
    noise_reference: str
    reference_v: float
    allowed_noise_v: float
    noise_floor_limit_db: float
    adc_bits_noiseless_front_end: int | None


@dataclass(frozen=True)
class Case:
    """The design for one noise floor. Attributes are :data:`CASE_KEYS` (SI, dB, rad).

    ``adc_bits`` and the quantities that depend on it are None when not feasible;
    ``noise_floor_required_db`` is then the noise-floor limit and ``margin_db`` how far
    the given floor is above it, and ``amplitude_min_required_v`` the smallest amplitude
    that an ideal ADC would make work.
    """

    noise_floor_db: float
    feasible: bool
    adc_bits: int | None
    ideal_snr_db: float | None
    lsb_v: float | None
    quantisation_noise_v: float | None
    sensitivity_v: float | None
    sensitivity_v_per_sqrt_hz: float | None
    noise_floor_required_db: float
    margin_db: float
    achieved_sigma_rad: float | None
    achieved_angle_error_rad: float | None
    floor_sigma_rad: float
    amplitude_min_required_v: float | None
    dithered: bool | None


@dataclass(frozen=True)
class Solution:
    """Result of :func:`solve`: the requirements, one case per noise floor, warnings."""

    requirements: Requirements
    cases: tuple[Case, ...]
    warnings: tuple[str, ...] = ()
    source: str = ""
    method: str = "linear"
    amplitude_max_v: float = float("inf")

    def as_dict(self) -> dict:
        """JSON-ready mapping with stable key order."""
        return {
            "source": self.source,
            "method": self.method,
            "requirements": {f.name: getattr(self.requirements, f.name) for f in fields(Requirements)},
            "cases": [{k: getattr(c, k) for k in CASE_KEYS} for c in self.cases],
            "warnings": list(self.warnings),
        }


def spec_arrays(spec, values: dict | None = None) -> dict:
    """The keyword arguments of :func:`budget_arrays` for a spec.

    Parameters
    ----------
    spec : gyrocalc.spec.Spec
    values : dict, optional
        Arrays of values that replace spec keys (dotted names, SI units), as a sweep
        gives them; the derived quantities (electrical target, default full scale, noise
        reference) follow them with the rules of :class:`~gyrocalc.spec.Spec`.
    """
    from .spec import electrical_target, full_scale, reference

    values = values or {}

    def get(key, default):
        return np.asarray(values[key], dtype=float) if key in values else default

    angle = electrical_target(get("target.angle_error", spec.target.angle_error), spec.target.angle,
                              get("sensor.mode_number", spec.sensor.mode_number),
                              get("sensor.angular_gain", spec.sensor.angular_gain))
    amin = get("amplitude.min", spec.amplitude.min)
    amax = get("amplitude.max", spec.amplitude.max)
    g = get("front_end.gain", spec.front_end.gain)
    fs = full_scale(get("adc.full_scale", spec.adc.full_scale), g, amax)
    bw = spec.front_end.bandwidth
    return dict(
        sigma_target_rad=angle / spec.target.level.k,
        amplitude_min_v=amin,
        noise_floor_db=get("noise_floor", np.asarray(spec.noise_floor, dtype=float)),
        reference_v=reference(spec.noise_reference, fs, g, amin, amax),
        correlation=get("correlation", spec.correlation),
        channel_noise_ratio=get("channel_noise_ratio", spec.channel_noise_ratio),
        full_scale_v=fs,
        enob_loss=get("adc.enob_loss", spec.adc.enob_loss),
        samples_per_estimate=get("adc.samples_per_estimate", spec.adc.samples_per_estimate),
        gain=g,
        bandwidth_hz=get("front_end.bandwidth", np.nan if bw is None else bw),
        level_k=spec.target.level.k,
        reference_scales_with_amplitude=spec.noise_reference == "min_amplitude",
    )


def solve(spec, *, source: str = "", method: str = "linear") -> Solution:
    """Invert the worst-case angle error for every noise floor of a spec.

    Parameters
    ----------
    spec : gyrocalc.spec.Spec
        A validated spec.
    source : str
        Where the spec came from, echoed in the result.
    method : {'linear', 'exact'}
        ``linear`` inverts the worst case of (13) in closed form; ``exact`` inverts the
        exact worst-case RMS error (seed (3), (4), bias included) by root-finding in the
        allowed noise, starting from the linear answer.

    Returns
    -------
    Solution
    """
    out = budget_arrays(**spec_arrays(spec))
    shape = out["noise_floor_db"].shape
    cols = {k: np.broadcast_to(out[k], shape).ravel() for k in CASE_KEYS}
    cases = [Case(**{k: _scalar(k, cols[k][i], bool(cols["feasible"][i])) for k in CASE_KEYS})
             for i in range(out["noise_floor_db"].size)]
    # the requirements do not depend on the noise floor
    first = {k: np.ravel(out[k])[0] for k in ("allowed_noise_v", "noise_floor_limit_db",
                                              "adc_bits_noiseless_front_end")}
    req = Requirements(
        target_angle_error_rad=spec.target.angle_error,
        target_level=spec.target.level.text,
        level_k=spec.target.level.k,
        target_electrical_rad=spec.target_electrical_rad,
        target_sigma_rad=spec.target_sigma_rad,
        worst_case_amplitude_v=spec.amplitude.min,
        worst_case_angle_rad=float(worst_case_angle(1.0, spec.channel_noise_ratio, spec.correlation)),
        full_scale_v=spec.full_scale_v,
        noise_reference=spec.noise_reference,
        reference_v=spec.reference_v,
        allowed_noise_v=float(first["allowed_noise_v"]),
        noise_floor_limit_db=float(first["noise_floor_limit_db"]),
        adc_bits_noiseless_front_end=_scalar("adc_bits", first["adc_bits_noiseless_front_end"], True),
    )
    warnings = []
    if method == "exact":
        ex = _Exact(spec, req.allowed_noise_v)
        cases = [_exact_case(spec, c, ex) for c in cases]
        limit = ex.limit
        limit_db = 20 * np.log10(limit / spec.reference_v) if np.isfinite(limit) else np.inf
        req = replace(req, allowed_noise_v=float(limit), noise_floor_limit_db=float(limit_db),
                      adc_bits_noiseless_front_end=ex.noiseless_bits(), worst_case_angle_rad=ex.worst_angle())
    elif method == "linear":
        for c in cases:
            dep = linear_model_departure(spec, c)
            if dep is not None and abs(dep) > 0.01:
                warnings.append(
                    f"noise floor {c.noise_floor_db:g} dB: the linear model (13) is off by {100 * dep:+.1f} % "
                    "from the exact statistics at this design point; use --method exact")
    else:
        raise ValueError(f"unknown method {method!r}; expected 'linear' or 'exact'")
    for c in cases:
        if c.feasible and not c.dithered:
            warnings.append(
                f"noise floor {c.noise_floor_db:g} dB: the analog noise per sample is below LSB/2 of the "
                f"{c.adc_bits}-bit ADC, so it does not dither the quantiser and the LSB/sqrt(12) "
                "model does not hold; the error becomes a deterministic function of angle "
                "(check with `gyrocalc simulate`)")
        if c.feasible and c.adc_bits > MAX_PRACTICAL_BITS:
            warnings.append(
                f"noise floor {c.noise_floor_db:g} dB: {c.adc_bits} bits is beyond any ADC "
                f"(> {MAX_PRACTICAL_BITS}); raise the amplitude or relax the target")
    peak = spec.front_end.gain * spec.amplitude.max
    feasible_noise = [spec.reference_v * 10 ** (c.noise_floor_db / 20) for c in cases if c.feasible]
    headroom = CLIP_SIGMAS * max(feasible_noise, default=0.0) * np.sqrt(spec.adc.samples_per_estimate)
    if peak > spec.full_scale_v:
        warnings.append(f"the largest amplitude at the ADC ({peak:g} V) exceeds the full scale "
                        f"({spec.full_scale_v:g} V): the ADC clips")
    elif peak + headroom > spec.full_scale_v:
        warnings.append(
            f"the largest amplitude at the ADC ({peak:g} V) leaves less than {CLIP_SIGMAS:g} sigma of noise "
            f"headroom below the full scale ({spec.full_scale_v:g} V"
            + (", the default gain * amplitude.max" if spec.adc.full_scale is None else "")
            + "): noise peaks clip; set adc.full_scale with headroom (`gyrocalc check` fails on this)")
    return Solution(req, tuple(cases), tuple(warnings), source, method, spec.amplitude.max)


# ---------------------------------------------------------------------------------------
# The exact statistics (seed (3), (4)) at the worst case, and their inversion.

#: below this 1-sigma error the linear model (13) is exact to far better than 1 %
#: (its relative error is O((s/A)^2) ~ 1e-4 here), so the exact statistics are skipped
LINEAR_SAFE_SIGMA_RAD = 0.01


def exact_worst_rms(amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, n_angles=90):
    """Worst-case RMS angle error over the angle from the exact statistics. [rad]

    Per channel: analog noise n (channel 2: c n) with correlation r, plus independent
    quantisation noise q; the totals are s1^2 = n^2 + q^2, s2^2 = c^2 n^2 + q^2 with
    correlation r c n^2 / (s1 s2). The RMS includes the bias, which the linear model
    neglects. The statistics have period pi in the angle (U -> -U); the maximum is taken
    over ``n_angles`` angles in [0, pi) plus the linear worst angle.

    Parameters
    ----------
    amplitude_v : float
        Envelope amplitude at the ADC. [V]
    noise_v, q_v : array_like
        Analog and quantisation noise of channel 1's envelope estimate. [V]
    channel_noise_ratio, correlation : float
        c and r of the analog noise. [-]
    """
    from .errormodel import angle_error

    res = angle_error(*_angle_grid(amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, n_angles),
                      method="exact")
    return res.rms_rad.max(axis=-1)


def channel_totals(noise_v, q_v, channel_noise_ratio, correlation):
    """Total noise per channel and its correlation, quantisation independent per channel.

    s1^2 = n^2 + q^2, s2^2 = c^2 n^2 + q^2, correlation r c n^2 / (s1 s2). The covariance
    q^2 I + n^2 R has the eigenvectors of R, so its worst angle is the analog noise's.

    Returns
    -------
    s1, s2 : ndarray
        [V]
    rho : ndarray
        [-]
    """
    n = np.asarray(noise_v, dtype=float)
    q = np.asarray(q_v, dtype=float)
    c, r = channel_noise_ratio, correlation
    s1 = np.sqrt(n * n + q * q)
    s2 = np.sqrt((c * n) ** 2 + q * q)
    return s1, s2, r * c * n * n / (s1 * s2)


def _angle_grid(amplitude_v, noise_v, q_v, c, r, n_angles):
    """(u1, u2, s1, s2, rho) over angles in [0, pi) plus the linear worst angle (last axis)."""
    s1, s2, rho = channel_totals(np.asarray(noise_v, dtype=float)[..., None],
                                 np.asarray(q_v, dtype=float)[..., None], c, r)
    a = np.append(np.linspace(0.0, np.pi, n_angles, endpoint=False), float(worst_case_angle(1.0, c, r)))
    return amplitude_v * np.sin(a), amplitude_v * np.cos(a), s1, s2, rho


def _root_log(f, lo, hi):
    """Root of an increasing f on a log scale, bracketing outward from [lo, hi]."""
    from scipy.optimize import brentq

    for _ in range(60):
        if f(lo) < 0:
            break
        lo /= 4.0
    for _ in range(60):
        if f(hi) > 0:
            break
        hi *= 4.0
    x = brentq(lambda t: f(np.exp(t)), np.log(lo), np.log(hi), xtol=1e-12, rtol=1e-12)
    return float(np.exp(x))


def exact_worst_coverage(t_rad, amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, n_angles=48):
    """Worst-case (over the angle) probability that |error| <= t, exact distribution. [-]

    Same noise model and angle grid as :func:`exact_worst_rms`; the probability comes
    from the projected-normal distribution of the angle (:func:`gyrocalc._projected.exact_coverage`).
    """
    from ._projected import exact_coverage

    grid = _angle_grid(amplitude_v, noise_v, q_v, channel_noise_ratio, correlation, n_angles)
    return exact_coverage(np.asarray(t_rad, dtype=float)[..., None], *grid).min(axis=-1)


class _Exact:
    """The exact criterion for a spec: excess(n, q) > 0 where the design misses.

    The criterion is the exact worst-case RMS error <= sigma* (bias included), or, for
    a target stated as a coverage probability p, the exact worst-case probability of
    |error| <= alpha* at least p (the exact distribution's quantile instead of k sigma).
    """

    def __init__(self, spec, lin_limit_v: float):
        self.spec = spec
        self.sig = spec.target_sigma_rad
        self.a_adc = spec.front_end.gain * spec.amplitude.min
        self.c, self.r = spec.channel_noise_ratio, spec.correlation
        self.coverage = spec.target.level.coverage
        self.target = spec.target_electrical_rad
        if self.coverage is None:
            reachable = self.sig < np.pi / np.sqrt(3.0) * (1 - 1e-9)  # the RMS of a uniform angle is the most
        else:
            reachable = self.target < np.pi
        self.limit = (_root_log(lambda nn: self.excess(nn, 0.0), lin_limit_v / 2, lin_limit_v * 2)
                      if reachable else np.inf)

    def rms(self, n, q):
        return float(exact_worst_rms(self.a_adc, n, q, self.c, self.r))

    def excess(self, n, q):
        if self.coverage is None:
            return self.rms(n, q) - self.sig
        return self.coverage - float(exact_worst_coverage(self.target, self.a_adc, n, q, self.c, self.r))

    def worst_angle(self) -> float:
        """Angle in [0, pi) of the largest exact RMS at the noise-floor limit. [rad]"""
        n = self.limit if np.isfinite(self.limit) else 1.0
        u1, u2, s1, s2, rho = _angle_grid(self.a_adc, n, 0.0, self.c, self.r, 180)
        from .errormodel import angle_error

        rms = angle_error(u1, u2, s1, s2, rho, method="exact").rms_rad
        return float(np.arctan2(u1, u2)[np.argmax(rms)] % np.pi)

    def noiseless_bits(self) -> int:
        spec = self.spec
        fs, loss, m = spec.full_scale_v, spec.adc.enob_loss, spec.adc.samples_per_estimate
        bits = int(np.floor(loss)) + 1
        while self.excess(0.0, float(quantisation_noise(bits, fs, loss, m))) > 0 and bits < 64:
            bits += 1
        return bits


def _exact_case(spec, case: Case, ex: _Exact) -> Case:
    """Redo one case with the exact statistics in place of (13)."""
    g = spec.front_end.gain
    fs, loss, m = spec.full_scale_v, spec.adc.enob_loss, spec.adc.samples_per_estimate
    ref = spec.reference_v
    n = ref * 10.0 ** (case.noise_floor_db / 20.0)
    coverage, target = ex.coverage, ex.target
    a_adc, c, r = ex.a_adc, ex.c, ex.r
    rms, excess, limit = ex.rms, ex.excess, ex.limit
    limit_db = 20 * np.log10(limit / ref) if np.isfinite(limit) else np.inf
    # only s/A matters with an ideal ADC: the amplitude that brings n to the limit
    a_needed = (None if spec.noise_reference == "min_amplitude" or not np.isfinite(limit)
                else spec.amplitude.min * n / limit)
    if not excess(n, 0.0) < 0:
        return replace(case, feasible=False, adc_bits=None, ideal_snr_db=None, lsb_v=None,
                       quantisation_noise_v=None, sensitivity_v=None, sensitivity_v_per_sqrt_hz=None,
                       noise_floor_required_db=float(limit_db), margin_db=float(limit_db - case.noise_floor_db),
                       achieved_sigma_rad=None, achieved_angle_error_rad=None,
                       floor_sigma_rad=rms(n, 0.0), amplitude_min_required_v=a_needed, dithered=None)
    bits = case.adc_bits if case.adc_bits is not None else int(np.floor(loss)) + 1
    qn = lambda b: float(quantisation_noise(b, fs, loss, m))  # noqa: E731
    while bits > np.floor(loss) + 1 and excess(n, qn(bits - 1)) <= 0:
        bits -= 1
    while excess(n, qn(bits)) > 0:
        bits += 1
    q = qn(bits)
    n_max = _root_log(lambda nn: excess(nn, q), max(n, 1e-300), limit)
    achieved = rms(n, q)
    if coverage is None:
        achieved_at_level = spec.target.level.k * achieved
    else:  # the exact quantile: the half-width that holds the error with probability p
        achieved_at_level = _root_log(
            lambda t: coverage - float(exact_worst_coverage(t, a_adc, n, q, c, r)), target / 2, target * 2)
    bw = spec.front_end.bandwidth
    req_db = 20 * np.log10(n_max / ref)
    step = float(lsb(bits, fs, loss))
    return replace(
        case, feasible=True, adc_bits=int(bits), ideal_snr_db=round(6.02 * bits + 1.76, 2), lsb_v=step,
        quantisation_noise_v=q, sensitivity_v=n_max / g,
        sensitivity_v_per_sqrt_hz=None if bw is None else n_max / g / np.sqrt(bw),
        noise_floor_required_db=float(req_db), margin_db=float(req_db - case.noise_floor_db),
        achieved_sigma_rad=achieved, achieved_angle_error_rad=achieved_at_level,
        floor_sigma_rad=rms(n, 0.0), amplitude_min_required_v=a_needed,
        dithered=bool(n * np.sqrt(m) >= 0.5 * step))


def linear_model_departure(spec, case: Case) -> float | None:
    """Relative difference of the linear and exact worst-case errors at a solved case.

    None when the case is infeasible or the error is so small that (13) is exact to far
    better than 1 % (below :data:`LINEAR_SAFE_SIGMA_RAD`), where the exact statistics
    are not computed.
    """
    if not case.feasible or case.achieved_sigma_rad < LINEAR_SAFE_SIGMA_RAD:
        return None
    n = spec.reference_v * 10.0 ** (case.noise_floor_db / 20.0)
    a_adc = spec.front_end.gain * spec.amplitude.min
    ex = float(exact_worst_rms(a_adc, n, case.quantisation_noise_v, spec.channel_noise_ratio, spec.correlation))
    return case.achieved_sigma_rad / ex - 1.0


def predicted_readout(amplitude_v, noise_v, q_v, channel_noise_ratio, correlation):
    """Linear prediction of the read-out's angle error for :func:`gyrocalc.montecarlo.simulate_readout`.

    With per-channel totals s1^2 = n^2 + q^2, s2^2 = c^2 n^2 + q^2 and cross term
    r c n^2 (quantisation independent), (13) gives the worst case over the angle
    sqrt(q^2 + n^2 lambda_R) / A and the RMS over a uniform grid of angles
    sqrt((s1^2 + s2^2) / 2) / A (the cross term averages out).

    Parameters
    ----------
    amplitude_v : array_like
        Amplitudes at the ADC. [V]
    noise_v, q_v : float
        Analog and quantisation noise of channel 1's envelope estimate. [V]

    Returns
    -------
    worst_rad, rms_over_angles_rad : ndarray
        [rad]
    """
    a = np.asarray(amplitude_v, dtype=float)
    lam_r = noise_eigen_max(1.0, channel_noise_ratio, correlation)
    worst = np.sqrt(q_v * q_v + noise_v * noise_v * lam_r) / a
    s1, s2, _ = channel_totals(noise_v, q_v, channel_noise_ratio, correlation)
    return worst, np.sqrt(0.5 * (s1 * s1 + s2 * s2)) / a
