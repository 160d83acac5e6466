"""Why a design point is infeasible, and what would make it feasible: the binding contributor and its lever.

The classical budget of a point (:mod:`gyrocalc.budget`) meets a 1-sigma target sigma*
when the estimate's noise fits the allowed ``B = sigma* G A_min`` (at the ADC input)::

    F + D + Q < B^2,   F = n^2 lambda_R (the front end),
                       D = g s_adc^2    (the converter's own noise; with a datasheet SNR,
                                         the SNR's whole noise, quantisation included),
                       Q = g LSB^2 / 12 (the quantisation, gone as the bits grow).

An infeasible point is named by its binding contributor (:data:`CAUSES`):

``adc_noise``
    the converter's own noise alone fills the budget (``D >= B^2``), or it takes the
    larger part of an over-full budget; no noise floor helps where it fills it alone;
``front_end_noise``
    the front end's noise alone fills the budget (``F >= B^2``), or it takes the larger
    part of an over-full budget;
``amplitude``
    the front end is the limit, but the floor that would do lies beyond the levels a spec
    accepts (+-``MAX_LEVEL_DB``): the signal at the ADC is too small against the noise
    reference, so only the amplitude can help;
``clipping``
    the classical budget has room but the real quantiser misses at every resolution,
    and the largest signal with ``CLIP_SIGMAS`` of noise headroom exceeds the full scale;
``quantisation``
    the classical budget has room, nothing clips, and still no resolution up to
    ``MAX_BITS`` meets the target through the real quantiser;
``systematics``
    (``check`` only) the noise meets its part and the design's systematic terms take
    the rest.

The levers are the values that make the point feasible, computed with every other
contributor as it is, each a strict limit (the point is feasible a hair beyond it):

- ``lever_noise_floor_db``, ``lever_noise_density_v_per_sqrt_hz``: the largest front-end
  noise, ``n < sqrt((B^2 - D) / lambda_R)``, as a floor against the reference and as an
  input-referred density over the read-out's bandwidth (NaN without one);
- ``lever_adc_snr_db`` or ``lever_adc_noise_density_db``: the converter's noise allowed
  per sample beside the front end's, ``s < sqrt((B^2 - F) / g)``, as a noise density over
  f_s/2 where its own noise is given in volts (a density), else as a datasheet SNR
  (full-scale sine, the quantisation included);
- ``lever_amplitude_min_v``: ``A_min > sqrt(F + D) / (sigma* G)``, offered only where it
  stays within A_max (above it the full scale and the noise reference may move) and the
  noise is not referred to A_min;
- ``lever_full_scale_v``, ``lever_gain``: for clipping, the full scale above the largest
  signal plus ``CLIP_SIGMAS`` per-sample noise standard deviations (the full scale's
  noise, the ADC's own and a full-scale-referred floor's, grown with it), or the gain
  below the one that fits (the noise at the ADC held as it is, which is conservative);
  each offered only where the classical budget still has room at that value.

Where the front end and the converter each fill the budget alone, no single one of the
two levers suffices: both are given, each at half the budget (``B^2 / 2`` each), beside
A_min where it applies. :func:`why` is the one line built from these columns that
``solve``, ``sweep`` and ``check`` print.

This module is pure and vectorised: arrays in, arrays out; :func:`why` formats one point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .search import MAX_BITS
from .units import MAX_LEVEL_DB, format_quantity

__all__ = ["CAUSES", "LEVER_KEYS", "Terms", "lever_columns", "why", "round_out"]

#: the binding contributors, in the order of their codes (0 is feasible)
CAUSES = ("front_end_noise", "adc_noise", "quantisation", "systematics", "clipping", "amplitude")

#: the columns :func:`lever_columns` adds to the budget's output, in output order
LEVER_KEYS = ("limited_by", "lever_noise_floor_db", "lever_noise_density_v_per_sqrt_hz", "lever_adc_snr_db",
              "lever_adc_noise_density_db", "lever_amplitude_min_v", "lever_full_scale_v", "lever_gain")

#: what each binding contributor is called in the one-line text
_NAMES = {"front_end_noise": "the front-end noise", "adc_noise": "the ADC's own noise",
          "quantisation": "the quantisation", "systematics": "the systematic terms", "clipping": "clipping",
          "amplitude": "the amplitude"}


def _log10(x):
    """log10 of x (-inf at 0, NaN below)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log10(x)


def lever_columns(point, feasible_classical, feasible, *, clip_sigmas) -> dict:
    """The binding contributor and the levers of every design point (:data:`LEVER_KEYS`).

    The budget's terms are taken as logarithms of their ratios to B, so that extreme but
    valid inputs (a 1e-300 V signal against a 1e300 V full scale, whose squares leave the
    floats) are still classified and their levers still numbers.

    Parameters
    ----------
    point : gyrocalc.point.DesignPoint
        The design points.
    feasible_classical : ndarray of bool
        Where the classical budget leaves room for this ADC (F + D < B^2).
    feasible : ndarray of bool
        Where some resolution meets the target through the real quantiser.
    clip_sigmas : float
        Noise headroom above the largest signal, in per-sample standard deviations. [-]

    Returns
    -------
    dict of ndarray
        ``limited_by`` (str: a name of :data:`CAUSES`, ``""`` where feasible) and the
        lever columns (NaN where that lever is not offered).
    """
    ch, sa, cv, t = point.channels, point.sampling, point.converter, point.target
    shape = np.shape(feasible)
    b = lambda x: np.broadcast_to(np.asarray(x, dtype=float), shape)  # noqa: E731
    g_n, gain, ref, fs = b(sa.noise_gain), b(ch.gain), b(ch.reference_v), b(cv.full_scale_v)
    a_min, a_max, sig, lam = b(ch.amplitude_min_v), b(ch.amplitude_max_v), b(t.sigma_rad), b(ch.eigen_max)
    bad = ~np.asarray(feasible, dtype=bool)
    classical_bad = bad & ~np.asarray(feasible_classical, dtype=bool)
    with np.errstate(all="ignore"):
        # log10 of B = sigma* G A_min, of the front end's sqrt(F) = n sqrt(lambda_R) and of the
        # converter's sqrt(D) (its own noise per estimate; with an SNR, the SNR's whole noise)
        snr_given = np.isfinite(b(cv.snr_db))
        own_log = np.where(snr_given, _log10(fs / np.sqrt(2.0)) - np.where(snr_given, b(cv.snr_db), 0.0) / 20.0,
                           _log10(b(cv.noise_v)))
        l_b = _log10(sig) + _log10(gain) + _log10(a_min)
        x_fe = 2.0 * (_log10(ref) + b(ch.noise_floor_db) / 20.0 + 0.5 * _log10(lam) - l_b)   # log10(F / B^2)
        x_adc = 2.0 * (own_log + 0.5 * _log10(g_n) - l_b)                                    # log10(D / B^2)
        f, d = 10.0 ** np.minimum(x_fe, 300.0), 10.0 ** np.minimum(x_adc, 300.0)           # F / B^2, D / B^2
        adc_alone = classical_bad & (x_adc >= 0.0)
        fe_alone = classical_bad & (x_fe >= 0.0)
        both = adc_alone & fe_alone
        adc_binds = classical_bad & (adc_alone | (~fe_alone & (x_adc > x_fe)))
        fe_binds = classical_bad & ~adc_binds
        # the front end's lever: the room the converter leaves (half the budget where both fill it alone)
        room_fe = np.where(both, 0.5, 1.0 - d)
        l_n = l_b + 0.5 * (_log10(room_fe) - _log10(lam))          # log10 of the largest n
        floor = 20.0 * (l_n - _log10(ref))
        dens_bw = np.where(np.isfinite(b(sa.density_bandwidth_hz)), b(sa.density_bandwidth_hz), b(sa.bandwidth_hz))
        density = 10.0 ** (l_n - _log10(gain) - 0.5 * _log10(dens_bw))
        fe_lever = (fe_binds | both) & (room_fe > 0)
        unexpressed = fe_lever & ~(floor >= -MAX_LEVEL_DB)
        # the converter's lever: its noise per sample beside the front end's
        room_adc = np.where(both, 0.5, 1.0 - f)
        l_s = l_b + 0.5 * (_log10(room_adc) - _log10(g_n))         # log10 of the largest per-sample noise
        snr = 20.0 * (_log10(fs / np.sqrt(2.0)) - l_s)
        nsd = 20.0 * (l_s - _log10(fs)) - 10.0 * _log10(0.5 * b(sa.sample_rate_hz))
        adc_lever = (adc_binds | both) & (room_adc > 0)
        # in the spec's terms: a noise density where the converter's noise is one (volts), else an SNR
        by_density = (b(cv.noise_v) > 0) & np.isfinite(nsd)
        # A_min: the signal that holds both noises as they are (B grows with A_min)
        l_a = _log10(a_min) + 0.5 * np.logaddexp(x_fe * np.log(10.0), x_adc * np.log(10.0)) / np.log(10.0)
        amp_lever = (classical_bad & (l_a <= _log10(a_max)) & np.isfinite(l_a)
                     & ~ch.reference_scales_with_amplitude)
        clip_cols, clipping = _clipping(point, shape, bad & ~classical_bad, f, d, clip_sigmas)
    limited = np.full(shape, "", dtype="<U16")
    limited[fe_binds] = "front_end_noise"
    limited[adc_binds] = "adc_noise"
    limited[classical_bad & ~adc_binds & (unexpressed | ~np.isfinite(l_b))] = "amplitude"
    limited[bad & ~classical_bad] = "quantisation"
    limited[clipping] = "clipping"
    fe_ok = fe_lever & ~unexpressed
    nan = np.nan
    return {
        "limited_by": limited,
        "lever_noise_floor_db": np.where(fe_ok, floor, nan),
        "lever_noise_density_v_per_sqrt_hz": np.where(fe_ok & np.isfinite(density) & (density > 0), density, nan),
        "lever_adc_snr_db": np.where(adc_lever & ~by_density & np.isfinite(snr), snr, nan),
        "lever_adc_noise_density_db": np.where(adc_lever & by_density, nsd, nan),
        "lever_amplitude_min_v": np.where(amp_lever, 10.0 ** np.minimum(l_a, 300.0), nan),
        **clip_cols,
    }


def _clipping(point, shape, missed, f, d, k):
    """The clipping levers where the real quantiser misses with classical room (``missed``).

    ``f`` and ``d`` are F / B^2 and D / B^2. Returns the ``lever_full_scale_v`` and
    ``lever_gain`` columns and where the largest signal and ``k`` per-sample noise standard
    deviations exceed the full scale.
    """
    ch, sa, cv, t = point.channels, point.sampling, point.converter, point.target
    b = lambda x: np.broadcast_to(np.asarray(x, dtype=float), shape)  # noqa: E731
    g_n, gain, fs, ref = b(sa.noise_gain), b(ch.gain), b(cv.full_scale_v), b(ch.reference_v)
    a_max, a_min, lam = b(ch.amplitude_max_v), b(ch.amplitude_min_v), b(ch.eigen_max)
    big_b2 = (b(t.sigma_rad) * gain * a_min) ** 2
    analog = f * big_b2 / lam / g_n                  # n^2 per sample
    own = d * big_b2 / g_n                           # the converter's own per sample
    peak = gain * a_max
    clipping = missed & (peak + k * np.sqrt(analog + own) > fs)
    # the full scale: the converter's noise grows with it, and a floor against it too
    scales = ref == fs
    x = fs.copy()
    for _ in range(30):
        grow = (x / fs) ** 2
        x = peak + k * np.sqrt(analog * np.where(scales, grow, 1.0) + own * grow)
    grow = (x / fs) ** 2
    fs_room = 1.0 > f * np.where(scales, grow, 1.0) + d * grow
    fs_new = x * (1.0 + 1e-9)
    # the gain: the noise at the ADC held as it is (with a density it shrinks with the gain)
    g_new = (fs - k * np.sqrt(analog + own)) / a_max
    g_room = (g_new > 0) & ((g_new / gain) ** 2 > f + d)
    return ({"lever_full_scale_v": np.where(clipping & fs_room & np.isfinite(fs_new), fs_new, np.nan),
             "lever_gain": np.where(clipping & g_room, g_new, np.nan)}, clipping)


@dataclass(frozen=True)
class Terms:
    """How a spec states the front end's lever: the noise reference's label, a density or a floor.

    (The converter's lever is in the spec's terms already: a noise density where its own
    noise is given as one, else an SNR.)

    Attributes
    ----------
    ref : str
        Label of the noise-floor reference (``dBFS``, ``dBV``, ...).
    density : bool
        The spec gives the front end as an input-referred noise density.
    """

    ref: str
    density: bool = False

    @classmethod
    def of(cls, spec, ref: str) -> "Terms":
        """The terms of a :class:`~gyrocalc.spec.Spec` (``ref``: its reference's label)."""
        return cls(ref, spec.front_end.noise_density is not None)


def round_out(x: float, up: bool, digits: int = 4) -> float:
    """``x`` rounded at ``digits`` significant digits away from its limit: up for a lower
    bound ("above"), down for an upper bound ("below"), so that the printed value is itself
    on the feasible side."""
    if x == 0 or not math.isfinite(x):
        return x
    e = math.floor(math.log10(abs(x))) - (digits - 1)
    m = x / 10.0 ** e
    m = math.ceil(m - 1e-9) if up else math.floor(m + 1e-9)
    return m * 10.0 ** e


def _db_out(x: float, up: bool) -> str:
    """A level [dB] at 0.1 dB, rounded to the feasible side."""
    v = (math.ceil(x * 10.0 - 1e-9) if up else math.floor(x * 10.0 + 1e-9)) / 10.0
    return f"{v:.1f}"


def _get(case, key):
    v = case.get(key) if isinstance(case, dict) else getattr(case, key, None)
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return None
    return v


def _has(case, key) -> bool:
    return key in case if isinstance(case, dict) else hasattr(case, key)


def _alternatives(parts: list[str], joint: bool) -> str:
    if len(parts) == 1:
        return parts[0]
    return ", ".join(parts[:-1]) + (" and " if joint else " or ") + parts[-1]


def why(case, terms: Terms) -> str | None:
    """The one line that says why a point is infeasible and what makes it feasible (None: feasible).

    Parameters
    ----------
    case : Case or mapping
        A point with the :data:`LEVER_KEYS` (a :class:`gyrocalc.budget.Case`, a sweep row).
    terms : Terms
        How the spec states the levers.

    Returns
    -------
    str or None
        E.g. ``limited by the front-end noise: feasible with the noise floor below -104.2
        dBFS or A_min above 61.3 mV``.
    """
    cause = _get(case, "limited_by")
    if not cause:
        return None
    floor, dens = _get(case, "lever_noise_floor_db"), _get(case, "lever_noise_density_v_per_sqrt_hz")
    snr, nsd = _get(case, "lever_adc_snr_db"), _get(case, "lever_adc_noise_density_db")
    amp = _get(case, "lever_amplitude_min_v")
    fs, gain = _get(case, "lever_full_scale_v"), _get(case, "lever_gain")
    fe = None
    if terms.density and dens is not None:
        # below 1 nV/sqrt(Hz) still in nV, a unit a spec takes
        shown = (f"{round_out(dens * 1e9, False):.4g} nV/√Hz" if dens < 1e-9
                 else format_quantity(round_out(dens, False), "V/√Hz"))
        fe = f"a front-end noise density below {shown}"
    elif floor is not None:
        fe = f"the noise floor below {_db_out(floor, False)} {terms.ref}"
    adc = None
    if nsd is not None:
        adc = f"an ADC noise density below {_db_out(nsd, False)} dBFS/Hz"
    elif snr is not None:
        adc = f"an ADC SNR (full-scale sine) of at least {_db_out(snr, True)} dBFS"
    a = f"A_min above {format_quantity(round_out(amp, True), 'V')}" if amp is not None else None
    head = f"limited by {_NAMES[cause]}"
    if fe is not None and adc is not None:
        head = "limited by the front-end noise and the ADC's own noise, each alone beyond the allowed noise"
    elif cause == "adc_noise" and _has(case, "noise_floor_required_db") and _get(case, "noise_floor_required_db") is None:
        head += " (alone beyond the allowed noise: no noise floor helps)"
    elif cause == "amplitude":
        head += (" (the signal at the ADC is so small against the noise reference that no noise floor within "
                 f"±{MAX_LEVEL_DB:g} dB meets the target)")
    elif cause == "clipping":
        head += " (the largest signal and its noise peaks exceed the full scale)"
    parts = []
    if fe is not None and adc is not None:
        # each fills the budget alone: both together, half the budget each
        parts.append(f"{fe} together with {adc} (half the allowed noise power each)")
    else:
        parts += [p for p in (fe, adc) if p is not None]
    if cause == "clipping":
        parts += [p for p in (fs is not None and f"the full scale above {format_quantity(round_out(fs, True), 'V')}",
                              gain is not None and f"the gain below {round_out(gain, False):.4g}") if p]
    if a is not None:
        parts.append(a)
    if cause == "quantisation":
        return head + f": no resolution up to {MAX_BITS} bits meets the target through the real quantiser"
    if not parts and cause == "amplitude":
        return head + ", nor does A_min within A_max: raise the gain or lower the full scale"
    if not parts:
        return head + ": no single change of the front end, the ADC or A_min within A_max makes it feasible"
    return head + ": feasible with " + _alternatives(parts, False)


def _log_db(num: float, den: float) -> float | None:
    """20 log10(num / den) taken in logs (the ratio may leave the floats); None without one. [dB]"""
    if not (num > 0 and den > 0 and math.isfinite(num) and math.isfinite(den)):
        return None
    return 20.0 * (math.log10(num) - math.log10(den))


def floor_limit_text(req, ref: str) -> str:
    """The noise-floor limit of :class:`gyrocalc.budget.Requirements` ``req`` in words (``ref``: its label).

    The limit is the allowed noise against the reference, taken in logs: where the ratio
    leaves the floats (a 1e-300 V signal against a 1e300 V full scale) it is still a
    number, and beyond the levels a spec accepts (+-``MAX_LEVEL_DB``) that is said.
    """
    limit = req.noise_floor_limit_db
    if limit is None or not math.isfinite(limit):
        limit = _log_db(req.allowed_noise_v, req.reference_v)
    if limit is None:
        return "none: the allowed noise is below 1e-308 V, so no noise floor meets the target"
    text = f"{limit:.1f} {ref}: no ADC meets the target above it"
    if abs(limit) > MAX_LEVEL_DB:
        text += f" (beyond the ±{MAX_LEVEL_DB:g} dB a noise floor is given in)"
    return text


def noiseless_text(req, advice: bool = False) -> str:
    """Why a noiseless front end has no resolution (``adc_bits_noiseless_front_end`` None).

    Either the converter's own noise alone exceeds the allowed noise, or the full scale
    is so far above the allowed noise that the resolution is beyond any count of bits a
    float holds; the second is said with the ratio in dB (taken in logs). ``advice`` adds
    what to change.
    """
    ratio = _log_db(req.full_scale_v, req.allowed_noise_v)
    if ratio is not None and ratio > _FLOAT_DB:
        return (f"the full scale is {ratio:.0f} dB above the allowed noise"
                + ("; raise amplitude.min or the gain, lower the full scale, or relax the target" if advice else ""))
    return ("the ADC's own noise alone exceeds the allowed noise"
            + ("; a quieter ADC (each case's lever says how quiet), a larger amplitude.min or gain, or a relaxed "
               "target" if advice else ""))


#: a full scale this far above the allowed noise [dB] has a resolution beyond the floats
#: (2^1024 is 6165 dB; the bits' count overflows before it)
_FLOAT_DB = 6000.0


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def design_lever(row: dict, bits: int, terms: Terms) -> str | None:
    """Why a chosen design misses its target, from the budget at the design's noise (``check``).

    Parameters
    ----------
    row : dict
        One point of :func:`gyrocalc.budget.budget`'s columns (scalars) at the design's
        analog noise, with the target the noise must meet.
    bits : int
        The design's resolution. [bit]
    terms : Terms
        How the spec states the levers.

    Returns
    -------
    str or None
        :func:`why` where no resolution would do; the resolution that would, where the
        design has too few bits; the floor that dithers its bits, where the noise is too
        low for them; None where the budget finds nothing to change.
    """
    if not row["feasible"]:
        return why(row, terms)
    need = int(row["adc_bits"])
    if need > bits:
        return f"limited by the quantisation: feasible with at least {_plural(need, 'bit')}"
    lowest = row.get("noise_floor_lowest_db")
    if need == bits and lowest is not None and math.isfinite(lowest) and row["noise_floor_db"] < lowest:
        return (f"limited by the quantisation (the noise does not dither the {_plural(bits, 'bit')}): feasible with "
                f"the noise floor above {_db_out(lowest, True)} {terms.ref}")
    return None


def systematics_lever(room_rad: float) -> str:
    """Why a design misses whose noise meets the target: its systematic terms, within ``room_rad``
    (the target less the noise's worst case: their worst cases add at most linearly) it passes. [rad]"""
    from .units import format_angle

    return ("limited by the systematic terms: feasible with their worst case within "
            f"{format_angle(round_out(room_rad, False))} beside the noise's")
