"""A requirement set that holds together: the noise's share of the target split into limits.

The budget's sensitivities (``sensitivity_v``, ``adc_noise_allowed_v``) each assume that
every other item stays at its given value; a design with two items at those limits
misses the target. Here the items of the noise budget get one allocation instead:

- the front end's analog noise n of an estimate (correlated r between the channels),
- the converter's own noise a per sample (independent per channel, a dither),
- the resolution N (the quantisation takes what the other two leave),

chosen so that with every item exactly at its limit the real quantiser's worst case over
every angle and amplitude (:func:`gyrocalc.quantiser.worst_case`) is the target:

    E(n_L, a_L, N) = sigma*.

Two rules give the direction (n_d, a_d) and N; both then raise n and a by one factor t
until the target is just met (secant steps in log t from the classical scale, a
bracketed root where they do not settle; the slack of the integer N shared out in
proportion):

- **equal margin** (the default): the design as given, (n_0, a_0), at the bits the
  target asks for; every item keeps its proportion and gets the same margin, 20 log10 t;
- **shares** (``allocation: {front_end, adc_noise}``): n_d^2 lambda_R = f_F B^2 and
  g a_d^2 = f_A B^2 of the noise's budget B = sigma* A_min (at the ADC), N the fewest
  bits that meet the target with those, the quantisation taking the rest.

Where the converter is given by an SNR (a total noise, quantisation included), the
resolution's limit is then the fewest bits that still meet the target at that SNR (fewer
bits leave it less noise of its own): one bit fewer cannot have the SNR or misses.

The shares reported are each item's part of the noise's variance at the limits:
n_L^2 lambda_R / B^2, g a_L^2 / B^2, and for the quantisation what the real quantiser's
worst case adds beyond them, (E / sigma*)^2 minus the two.

Also here: the resolution the target needs (the given converter's own noise held as it
is) apart from the resolution a datasheet SNR implies (:func:`target_bits`).
"""

from __future__ import annotations

import math

import numpy as np

from .search import bracketed_root, climb

__all__ = ["LIMIT_KEYS", "joint_limits", "target_bits", "limits_design", "WRITE_INSIDE"]

#: the allocation's columns (per design point; NaN where the point is infeasible)
LIMIT_KEYS = ("limit_scale", "limit_noise_v", "limit_adc_noise_v", "limit_bits", "limit_sigma_rad",
              "limit_share_front_end", "limit_share_adc_noise", "limit_share_quantisation")

#: the bracket of the scale's root is widened this many times (a factor 2 each) at most
_WIDEN = 40


def joint_limits(problem, bits, adc_now, share_front_end=np.nan, share_adc=np.nan) -> dict:
    """The noise items' limits that meet the target together, per design point.

    Parameters
    ----------
    problem : gyrocalc.search.Problem
        The points (their error model, target sigma* [rad] and analog noise [V]).
    bits : ndarray
        The resolution the budget found (NaN: infeasible). [bit]
    adc_now : ndarray
        The converter's own noise per sample at ``bits``, as given. [V rms]
    share_front_end, share_adc : float or ndarray
        The ``allocation`` shares of the noise's variance; NaN front-end share: equal margin. [-]

    Returns
    -------
    dict of ndarray
        :data:`LIMIT_KEYS`: the common factor t [-], the analog noise limit n_L of
        channel 1's estimate at the ADC [V], the converter noise limit a_L per sample
        [V rms], the bits N [bit], the worst case at the limits [rad] (the target less
        1e-11 to 9e-11 relative, or up to 1e-7 where the bracketed root ran) and the
        three shares of the noise's variance [-].
    """
    model, sig = problem.model, problem.sigma_rad
    size = sig.size
    out = {k: np.full(size, np.nan) for k in LIMIT_KEYS}
    f_fe = np.broadcast_to(np.asarray(share_front_end, dtype=float), (size,))
    f_adc = np.nan_to_num(np.broadcast_to(np.asarray(share_adc, dtype=float), (size,)))
    j = np.flatnonzero(np.isfinite(bits))
    if not j.size:
        return out
    lam, g, b = model.lam_r[j], model.noise_gain[j], sig[j] * model.a_min[j]
    by_share = np.isfinite(f_fe[j])
    n_d = np.where(by_share, np.sqrt(np.where(by_share, f_fe[j], 0.0) / lam) * b, problem.noise_v[j])
    a_d = np.where(by_share, np.sqrt(f_adc[j] / g) * b, np.nan_to_num(adc_now[j]))
    n_bits = np.where(by_share, np.nan, bits[j])
    k = np.flatnonzero(by_share)
    if k.size:
        n_bits[k] = _fewest_bits(problem, j[k], n_d[k], a_d[k], 1.0 - f_fe[j[k]] - f_adc[j[k]])
    ok = np.isfinite(n_bits) & (n_d > 0)
    j, n_d, a_d, n_bits, lam, g, b = (x[ok] for x in (j, n_d, a_d, n_bits, lam, g, b))
    if not j.size:
        return out

    def excess(kk, t):
        e = model.error(j[kk], t * n_d[kk], n_bits[kk], t * a_d[kk], adc=False)
        return e / sig[j[kk]] - 1.0

    # the classical scale: q^2 + t^2 (n^2 lambda_R + g a^2) = B^2 (the exact worst case is at
    # least the classical one, so the root lies at or below it)
    q2 = g * model.lsb(n_bits, j) ** 2 / 12.0
    scaled2 = n_d * n_d * lam + g * a_d * a_d

    def classical_scale(factor):
        # the scale at which factor times the classical worst case is the target
        return np.maximum(np.sqrt(np.maximum((b / factor) ** 2 - q2, 0.0) / scaled2), 1.0)

    t, g_t = _scale_root(excess, classical_scale)
    n_l, a_l = t * n_d, t * a_d
    e = sig[j] * (1.0 + g_t)
    n_bits, a_l, e = _fewer_bits_at_snr(problem, j, n_bits, n_l, a_l, e)
    f_n, f_a = n_l * n_l * lam / (b * b), g * a_l * a_l / (b * b)
    # extreme but valid inputs (a 1e300 V full scale) may leave no finite scale: no set there
    good = np.isfinite(t) & np.isfinite(n_l) & np.isfinite(e) & problem.meets(e, j)
    for key, v in zip(LIMIT_KEYS, (t, n_l, a_l, n_bits, e, f_n, f_a, (e / sig[j]) ** 2 - f_n - f_a)):
        out[key][j[good]] = v[good]
    return out


#: the scale's root is sought at this excess (relative to the target) within :data:`_AIM_TOL`:
#: every point it settles at meets the target, by 1e-11 to 9e-11
_AIM = -5e-11
_AIM_TOL = 4e-11


def _scale_root(excess, classical_scale):
    """The scale t >= 1 where the excess is just below 0, per point, and the excess there.

    From the classical scale (``classical_scale(1)``; ``classical_scale(f)`` is the scale
    where f times the classical worst case is the target): one step to the classical
    scale of the factor found there (the real quantiser's worst case is the classical
    one times a factor that varies slowly with the noise), then secant steps in log t aimed at an
    excess of :data:`_AIM`, so that the last evaluation is the answer and meets the
    target; a bracketed root where six steps do not settle.

    Returns
    -------
    t, g : ndarray
        The scale [-] and the excess E / sigma* - 1 there [-], <= 0.
    """
    t_c = classical_scale(1.0)
    idx = np.arange(t_c.size)
    x0 = np.log(t_c)
    h0 = excess(idx, t_c) - _AIM
    t = np.where(np.abs(h0) <= _AIM_TOL, t_c, np.nan)
    g_t = h0 + _AIM
    x1 = np.log(classical_scale(1.0 + np.maximum(h0 + _AIM, -0.5)))
    todo = np.isnan(t)
    for _ in range(6):
        k = np.flatnonzero(todo)
        if not k.size:
            break
        h1 = excess(k, np.exp(x1[k])) - _AIM
        conv = np.abs(h1) <= _AIM_TOL
        t[k[conv]], g_t[k[conv]] = np.exp(x1[k[conv]]), h1[conv] + _AIM
        todo[k[conv]] = False
        den = h1 - h0[k]
        step = np.where(den != 0, h1 * (x1[k] - x0[k]) / np.where(den != 0, den, 1.0), 0.0)
        x0[k], h0[k] = x1[k], h1
        x1[k] = np.maximum(x1[k] - step, 0.0)
    k = np.flatnonzero(todo)
    if k.size:
        t[k], _ = bracketed_root(lambda kk, x: excess(k[kk], x), np.ones(k.size), _widened(excess, k, t_c))
        g_t[k] = excess(k, t[k])
    return t, g_t


def _fewer_bits_at_snr(problem, j, n_bits, n_l, a_l, e):
    """Where the converter is given by an SNR, the fewest bits its limit allows.

    An SNR is a total noise per sample, quantisation included: at the SNR's limit fewer
    bits leave the converter less noise of its own, sqrt(T^2 - LSB^2 / 12), and often
    still meet the target. The resolution's limit is then the fewest bits that do (and
    that can have that SNR at all); their own noise and worst case replace those found
    at ``n_bits``.

    Returns
    -------
    n_bits, a_l, e : ndarray
        The bits [bit], the converter's own noise per sample [V rms] and the worst case
        at the limits [rad].
    """
    model = problem.model
    n_bits, a_l, e = n_bits.copy(), a_l.copy(), e.copy()
    k = np.flatnonzero(np.isfinite(model.adc_snr[j]))
    if not k.size:
        return n_bits, a_l, e
    total2 = a_l[k] ** 2 + model.lsb(n_bits[k], j[k]) ** 2 / 12.0

    def own_at(kk, fewer):
        own2 = total2[kk] - model.lsb(fewer, j[k[kk]]) ** 2 / 12.0
        return np.sqrt(np.where(own2 >= 0.0, own2, np.nan))

    fewest, own, e_k = _descend(problem, j[k], n_bits[k], n_l[k], own_at)
    moved = np.isfinite(e_k)
    n_bits[k[moved]], a_l[k[moved]], e[k[moved]] = fewest[moved], own[moved], e_k[moved]
    return n_bits, a_l, e


def _widened(excess, k, t_c):
    """An upper end for the scale's root at the points ``k``: ``t_c``, doubled where the
    target is still met there (round-off in the classical scale). [-]"""
    hi = t_c[k] * (1.0 + 1e-9)
    for _ in range(_WIDEN):
        short = np.flatnonzero(excess(k, hi) < 0)
        if not short.size:
            break
        hi[short] *= 2.0
    return hi


def _fewest_bits(problem, i, n, a, q_share):
    """The fewest bits that meet the target with analog noise ``n`` and converter noise ``a``
    (both fixed) at the points ``i``, climbing (:func:`gyrocalc.search.climb`) from the
    classical count of the quantisation's share ``q_share`` of the noise's variance (NaN:
    none up to MAX_BITS). [bit]"""
    model = problem.model
    q_max = np.sqrt(q_share) * problem.sigma_rad[i] * model.a_min[i]
    # q(N) = LSB(N) sqrt(g / 12) <= q_max
    step_max = q_max / np.sqrt(model.noise_gain[i] / 12.0)
    start = np.maximum(np.ceil(model.loss[i] + np.log2(2.0 * model.fs[i] / step_max) - 1e-9), 1.0)
    bits, _ = climb(problem, i, n, start, dither=a)
    return bits


def _descend(problem, i, bits, noise, own_at):
    """Fewer bits while they still meet the target, per point: from ``bits``, one at a time,
    with analog noise ``noise`` and the converter's own noise ``own_at(k, fewer)`` at the
    fewer bits of the points ``k`` (NaN: no such converter).

    Returns
    -------
    bits, own, e : ndarray
        The fewest bits reached [bit], the own noise there [V rms] and the worst case
        there [rad] (NaN where no fewer bits met).
    """
    model = problem.model
    bits = np.array(bits, dtype=float)
    own_out, e_out = np.full(i.size, np.nan), np.full(i.size, np.nan)
    k = np.arange(i.size)
    while k.size:
        fewer = bits[k] - 1.0
        own = own_at(k, fewer)
        live = np.isfinite(own) & (fewer >= np.floor(model.loss[i[k]]) + 1.0)
        k, fewer, own = k[live], fewer[live], own[live]
        if not k.size:
            break
        e = model.error(i[k], noise[k], fewer, own, adc=False)
        hit = problem.meets(e, i[k])
        bits[k[hit]], own_out[k[hit]], e_out[k[hit]] = fewer[hit], own[hit], e[hit]
        k = k[hit]
    return bits, own_out, e_out


def target_bits(problem, bits, adc_now, bits_snr):
    """The fewest bits the target needs with the given converter's own noise held as it is.

    With a datasheet SNR the budget cannot go below the resolution whose ideal quantiser
    fits in that SNR (``bits_snr``); the target itself may need fewer, with the
    converter's own noise at ``bits`` as a fixed voltage dithering them. Elsewhere the
    answer is ``bits``.

    Parameters
    ----------
    problem : gyrocalc.search.Problem
    bits : ndarray
        The budget's bits (NaN: infeasible). [bit]
    adc_now : ndarray
        The converter's own noise per sample at ``bits``. [V rms]
    bits_snr : ndarray
        The fewest bits the SNR allows (NaN: no SNR given). [bit]

    Returns
    -------
    ndarray
        The target's bits (NaN where ``bits`` is). [bit]
    """
    out = np.array(bits, dtype=float)
    i = np.flatnonzero(np.isfinite(bits) & np.isfinite(bits_snr) & (bits <= bits_snr))
    if i.size:
        own = np.nan_to_num(adc_now[i])
        out[i], _, _ = _descend(problem, i, out[i], problem.noise_v[i], lambda k, fewer: own[k])
    return out


#: a value written to a limits design is moved this far (relative) to the side that meets
#: the target, so that its decimal form cannot land a rounding beyond the limit
WRITE_INSIDE = 1e-9


def limits_design(document: dict, spec, case, systematics=None) -> dict:
    """A design file with every item of the requirement set at its limit.

    The spec's document with the converter's noise at its limit (as the spec gives it:
    ``adc.snr``, ``adc.noise_density`` or ``adc.transition_noise``; an SNR where it gives
    none), and a ``design:`` block with the bits, the front end's noise at its limit
    (a density where the spec gives one, else a noise floor) and each budgeted systematic
    term at its requirement. Every value is moved :data:`WRITE_INSIDE` (relative) inside
    its limit. `gyrocalc check` of it passes and any one item 5 % beyond its limit fails.

    Parameters
    ----------
    document : dict
        The spec as read (its keys and values as written).
    spec : gyrocalc.spec.Spec
        The validated spec.
    case : gyrocalc.budget.Case
        A feasible case with its requirement set (``limit_*``).
    systematics : gyrocalc.systematics.SystematicBudget, optional
        The terms' requirements.

    Returns
    -------
    dict
        The design document (plain data, SI numbers where a value is written).
    """
    import copy

    if case.limit_bits is None:
        raise ValueError("the case has no requirement set (it is infeasible)")
    out = copy.deepcopy(document)
    for key in ("sweep", "design"):
        out.pop(key, None)
    down, up = 1.0 - WRITE_INSIDE, 1.0 + WRITE_INSIDE
    adc = out.setdefault("adc", {})
    if case.limit_adc_noise_v:
        if spec.adc.noise_density is not None:
            adc["noise_density"] = f"{case.limit_adc_noise_density_db - 20 * math.log10(up)!r} dBFS/Hz"
        elif spec.adc.transition_noise is not None:
            adc["transition_noise"] = f"{case.limit_adc_noise_lsb * down!r} LSB"
        else:
            adc["snr"] = f"{case.limit_adc_snr_db + 20 * math.log10(up)!r} dB"
            adc.pop("noise_density", None)
            adc.pop("transition_noise", None)
    design = {"adc_bits": int(case.limit_bits)}
    if spec.front_end.noise_density is not None:
        design["noise_density"] = case.limit_sensitivity_v_per_sqrt_hz * down
    else:
        design["noise_floor"] = f"{case.limit_noise_floor_db + 20 * math.log10(down)!r} dB"
    for term in (systematics.terms if systematics is not None else ()):
        if not math.isfinite(term.requirement):
            continue
        value = term.requirement * down
        if term.name == "offset":
            design["offset"] = {"channel_1": value, "channel_2": 0.0}
        elif term.name == "phase_error":
            design["phase_error"] = {"value": value, "quadrature": spec.systematics.phase_error.quadrature}
        elif term.calibrated:
            design[term.name] = {"value": value, "calibrated_to": value}
        else:
            design[term.name] = value
    out["design"] = design
    return out
