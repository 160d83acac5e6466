"""The searches of the budget, apart from the models they search.

Every search here asks an error model for numbers through a small face and knows
nothing of a stage's internals:

- ``model.error(i, noise, bits, dither=0.0, *, coarse=False, adc=True, clipping=True)``:
  the exact worst-case 1-sigma RMS angle error [rad] of the points ``i`` at analog noise
  ``noise`` [V], resolution ``bits`` and added dither [V rms per sample] (``coarse``: a
  quick lower bound for screening; ``adc``: the converter's own noise added to the
  dither; ``clipping`` False: without the clipped arc's raise, a lower bound);
- ``model.independent_noise(bits, i)``: the noise of an estimate that is independent
  between the channels (quantisation and the converter's own) [V];
- ``model.classical_error(i, noise, q)`` and ``model.classical_noise(i, target, q)``:
  the classical worst case (13) [rad] and its inverse in the analog noise [V];
- ``model.lsb(bits, i, scale=1.0)`` (``scale`` times the step) [V], ``model.own_noise(bits,
  i)`` [V rms], ``model.exactly_classical(j, noise, bits, dither)`` (where the classical
  moments are exact) and the per-point arrays ``model.a_min`` [V], ``model.lam_r`` [-]
  and ``model.noise_gain`` (g = sum w_k^2) [-];
- ``model.design_rows()``: the columns that identify a design apart from its noise;
- ``model.quick_is_exact(i)``: where the quick evaluation (``coarse``) is the full one
  (the coefficient comes from the shipped table), so that a screen's values are final.

:func:`exact` runs the chain of searches for a batch of points: the bits climb from the
classical count (:func:`climb`), the sensitivity root (:func:`sensitivity`), the lowest
noise floor (:func:`lowest_floor`), the dither search (:func:`dither`) and the converter
noise allowed (:func:`adc_allowed`). :func:`fewest_bits`, :func:`root_log` and
:func:`root_between` are the scalar searches of ``--method exact``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Problem", "exact", "climb", "sensitivity", "lowest_floor", "dither", "adc_allowed", "bracketed_root",
           "fewest_bits", "root_log", "root_between", "TARGET_RTOL", "MAX_BITS"]

#: relative slack on the target when comparing the exact worst case with it (round-off)
TARGET_RTOL = 1e-12
#: the largest resolution searched for [bit]
MAX_BITS = 64
#: dither levels tried, per sample, in LSB of the reduced resolution
DITHER_GRID_LSB = np.geomspace(0.03, 2.0, 8)

_OUTPUTS = ("bits", "achieved", "n_max", "n_min", "bits_noiseless", "dither_bits", "dither_v", "dither_achieved",
            "adc_allowed")


@dataclass(frozen=True)
class Problem:
    """A batch of design points to search (1-D arrays, one entry per point).

    Attributes
    ----------
    model : object
        The error model (the face in this module's docstring).
    sigma_rad : ndarray
        The 1-sigma target sigma*. [rad]
    noise_v : ndarray
        The design's analog noise of channel 1's estimate. [V]
    bits_classical, bits_noiseless_classical : ndarray
        The classical bits (lower bounds) with the design's noise and with none. [bit]
    feasible : ndarray of bool
        Where the classical budget leaves room for some ADC.
    """

    model: object
    sigma_rad: np.ndarray
    noise_v: np.ndarray
    bits_classical: np.ndarray
    bits_noiseless_classical: np.ndarray
    feasible: np.ndarray

    def meets(self, e, i) -> np.ndarray:
        """Where the errors ``e`` of the points ``i`` meet the target (within round-off)."""
        sig = self.sigma_rad[i]
        return e <= (sig[:, None] if np.ndim(e) > 1 else sig) * (1.0 + TARGET_RTOL)

    def misses(self, e, i) -> np.ndarray:
        """Where the errors ``e`` (1-D) of the points ``i`` exceed the target (NaN: neither)."""
        return e > self.sigma_rad[i] * (1.0 + TARGET_RTOL)


@dataclass(frozen=True)
class _Excess:
    """Error minus target of points ``k`` (f > 0: missed), varying the noise or the dither.

    Called as ``f(kk, x)`` with ``kk`` indices into ``k`` and ``x`` the noise (``dither``
    False) or the dither at the design's noise (``dither`` True); ``sign`` -1 turns it
    into target minus error.
    """

    problem: Problem
    k: np.ndarray
    bits: np.ndarray
    dither: bool = False
    sign: float = 1.0

    def __call__(self, kk, x):
        p, k = self.problem, self.k
        if self.dither:
            return p.model.error(k[kk], p.noise_v[k[kk]], self.bits[kk], x, adc=False) - p.sigma_rad[k[kk]]
        if self.sign < 0:
            return p.sigma_rad[k[kk]] - p.model.error(k[kk], x, self.bits[kk])
        return p.model.error(k[kk], x, self.bits[kk]) - p.sigma_rad[k[kk]]


def exact(problem: Problem, with_dither: bool = True) -> dict:
    """Bits, sensitivity, lowest floor, dither and converter noise from the exact model.

    The classical bits are a lower bound (the exact worst case over the torus of
    fractional positions is at least the classical one: lambda_max is convex and the
    torus average of the error's mean-square matrix is the classical covariance), so
    the search climbs from them. Vectorised over the points; every evaluation is one
    batched call of the model.

    Returns
    -------
    dict of ndarray
        ``bits``, ``achieved`` (worst-case 1-sigma RMS at those bits) and ``n_max``
        (the largest analog noise that still meets the target with them), NaN where
        infeasible; ``n_min`` (the lowest noise with which they do); ``bits_noiseless``
        (no analog noise at all); ``dither_bits``, ``dither_v``, ``dither_achieved``:
        fewer bits that meet the target with added dither (independent per channel, per
        sample), NaN where dither does not help; ``adc_allowed``: the converter's own
        noise per sample still allowed.
    """
    n = problem.sigma_rad.size
    out = {k: np.full(n, np.nan) for k in _OUTPUTS}
    ok0 = _noiseless(problem, out)
    i = _classical(problem, out, ok0)
    if i.size:
        _exact_points(problem, out, i, with_dither)
    adc_allowed(problem, out)
    return out


def _noiseless(problem: Problem, out: dict) -> np.ndarray:
    """The bits with no analog noise at all; where the exact model is evaluated (mask).

    Beyond :data:`MAX_BITS` (or for inputs with no finite answer) the exact model is
    not evaluated: such designs are reported with the classical numbers.
    """
    bits0_c, model = problem.bits_noiseless_classical, problem.model
    a_min = model.a_min
    ok0 = np.isfinite(bits0_c) & (bits0_c <= MAX_BITS) & np.isfinite(a_min) & (a_min > 0)
    out["bits_noiseless"] = np.where(ok0, np.nan, bits0_c)
    if ok0.any():
        # without analog noise the answer does not depend on the noise floor: solve each
        # distinct design once
        k0 = np.flatnonzero(ok0)
        rows = np.stack([problem.sigma_rad, *model.design_rows(), bits0_c], axis=1)[k0]
        _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        b0, _ = climb(problem, k0[first], np.zeros(first.size), bits0_c[k0[first]])
        out["bits_noiseless"][k0] = b0[np.ravel(inverse)]
    return ok0


def _classical(problem: Problem, out: dict, ok0) -> np.ndarray:
    """Settle the points the classical model answers; the indices left for the exact one."""
    model, sig, noise, bits_c = problem.model, problem.sigma_rad, problem.noise_v, problem.bits_classical
    every = np.arange(sig.size)
    qc = model.independent_noise(bits_c, every)
    classical = problem.feasible & ~(np.isfinite(bits_c) & (bits_c <= MAX_BITS) & ok0)
    out["bits"][classical] = bits_c[classical]
    out["achieved"][classical] = model.classical_error(every, noise, qc)[classical]
    out["n_max"][classical] = model.classical_noise(every, sig, qc)[classical]
    return np.flatnonzero(problem.feasible & ~classical)


def _exact_points(problem: Problem, out: dict, i, with_dither: bool) -> None:
    """Bits, sensitivity, lowest noise and dither at the points ``i`` the classical model does not settle."""
    bits, achieved = climb(problem, i, problem.noise_v[i], problem.bits_classical[i])
    out["bits"][i], out["achieved"][i] = bits, achieved
    out["n_max"][i] = sensitivity(problem, i, bits)
    lowest_floor(problem, i, bits, out)
    if with_dither:
        dither(problem, i, bits, out)


def climb(problem: Problem, i, nn, start, dither=None):
    """Smallest bits >= start meeting the target at analog noise nn (points i).

    Four candidates at a time are screened with the quick search (a lower bound: a
    candidate it rejects is rejected), then searched fully from the smallest; where the
    quick evaluation is the full one (``model.quick_is_exact``) the screen decides.
    ``dither`` (per point, V rms per sample) replaces the converter's own noise at each
    candidate by a fixed one.

    Returns
    -------
    bits : ndarray
        NaN where none up to :data:`MAX_BITS` does. [bit]
    achieved : ndarray
        The worst-case error at those bits. [rad]
    """
    def err(rows, noise, bits, coarse=False):
        if dither is None:
            return problem.model.error(i[rows], noise, bits, coarse=coarse)
        d = dither[rows] if np.ndim(bits) == 1 else np.broadcast_to(dither[rows][:, None], np.shape(bits))
        return problem.model.error(i[rows], noise, bits, d, coarse=coarse, adc=False)

    bits = np.full(i.size, np.nan)
    achieved = np.full(i.size, np.nan)
    todo = np.arange(i.size)
    base = start.copy()
    while todo.size:
        cand = base[todo][:, None] + np.arange(4.0)
        screen = err(todo, np.broadcast_to(nn[todo][:, None], cand.shape), cand, coarse=True)
        maybe = problem.meets(screen, i[todo])
        open_ = np.ones(todo.size, dtype=bool)
        final = problem.model.quick_is_exact(i[todo])
        if final.any():
            hit = final & maybe.any(axis=1)
            first = np.argmax(maybe, axis=1)
            k = np.flatnonzero(hit)
            bits[todo[k]] = cand[k, first[k]]
            achieved[todo[k]] = screen[k, first[k]]
            open_[k] = False
            maybe = maybe & ~final[:, None]
        for j in range(4):
            k = np.flatnonzero(open_ & maybe[:, j])
            if k.size == 0:
                continue
            e = err(todo[k], nn[todo[k]], cand[k, j])
            hit = problem.meets(e, i[todo[k]])
            bits[todo[k[hit]]] = cand[k[hit], j]
            achieved[todo[k[hit]]] = e[hit]
            open_[k[hit]] = False
        base[todo] += 4.0
        todo = todo[open_ & (base[todo] <= MAX_BITS)]
    return bits, achieved


def sensitivity(problem: Problem, i, bits):
    """The largest analog noise with which ``bits`` meet the target at the points ``i``. [V]

    The classical one is an upper end (exact >= classical). The real quantiser's worst
    case is the classical one times a factor that varies slowly with the noise once the
    noise approaches dithering, so the classical inverse of the target divided by that
    factor converges in a few steps; a bracketed root (Illinois) finishes what does not.
    """
    model, sig = problem.model, problem.sigma_rad[i]
    err = model.error
    q = model.independent_noise(bits, i)
    hi = model.classical_noise(i, sig, q)
    lo = np.minimum(problem.noise_v[i], hi)
    # x0 = the classical answer, x1 = one fixed-point step, then secant steps in log(n)
    e0 = err(i, hi, bits)
    x0, g0 = np.log(hi), e0 / sig - 1.0
    x1 = np.log(np.maximum(model.classical_noise(i, sig * model.classical_error(i, hi, q) / e0, q), lo))
    n_max = np.where(np.abs(g0) <= 1e-10, hi, np.nan)
    todo = np.isnan(n_max)
    for _ in range(6):
        k = np.flatnonzero(todo)
        if k.size == 0:
            break
        g1 = err(i[k], np.exp(x1[k]), bits[k]) / sig[k] - 1.0
        conv = np.abs(g1) <= 1e-10
        # the answer must meet the target: a residual excess g shrinks n by ~g
        n_max[k[conv]] = np.exp(x1[k[conv]]) * (1.0 - np.maximum(g1[conv], 0.0))
        todo[k[conv]] = False
        den = g1 - g0[k]
        step = np.where(den != 0, g1 * (x1[k] - x0[k]) / np.where(den != 0, den, 1.0), 0.0)
        x0[k], g0[k] = x1[k], g1
        x1[k] = np.clip(x1[k] - step, np.log(np.maximum(lo[k], 1e-300)), np.log(hi[k]))
    if todo.any():
        k = np.flatnonzero(todo)
        n_max[k], _ = bracketed_root(_Excess(problem, i[k], bits[k]), lo[k], hi[k])
    return n_max


def lowest_floor(problem: Problem, i, bits, out: dict) -> None:
    """``out["n_min"]``: the lowest analog noise with which ``bits`` still meet the target.

    Below the design's noise the quantiser may need the noise as dither; none where a
    noiseless front end meets the target with these bits.
    """
    model = problem.model
    e_zero = model.error(i, np.zeros(i.size), bits)
    need = np.flatnonzero(problem.misses(e_zero, i))
    if need.size:
        k = i[need]
        noise = problem.noise_v[k]
        tiny = model.lsb(bits[need], k, 1e-4) / np.sqrt(1.0 / model.noise_gain[k])   # 1e-4 LSB per sample
        _, out["n_min"][k] = bracketed_root(_Excess(problem, k, bits[need], sign=-1.0), np.minimum(tiny, noise),
                                            noise)


def dither(problem: Problem, i, bits, out: dict) -> None:
    """Fewer bits (down to the classical count) that meet the target with dither added.

    The dither is added before the quantiser, independent per channel; fills
    ``dither_bits``, ``dither_v`` and ``dither_achieved`` at the points ``i``.
    """
    bits_c = problem.bits_classical
    j = np.flatnonzero(bits > bits_c[i])
    if not j.size:
        return
    ii = i[j]
    best = _DitherBest(np.full(j.size, np.nan), np.full(j.size, np.nan), np.full(j.size, np.nan))
    for extra in range(int(np.max(bits[j] - bits_c[ii]))):
        nb = bits_c[ii] + extra
        act = np.isnan(best.bits) & (nb < bits[j])
        if not act.any():
            break
        _dither_at(problem, ii[act], nb[act], np.flatnonzero(act), best)
    out["dither_bits"][ii] = best.bits
    out["dither_v"][ii] = best.dither_v
    out["dither_achieved"][ii] = best.achieved


@dataclass(frozen=True)
class _DitherBest:
    """The dither search's findings so far (filled in place, NaN: none yet)."""

    bits: np.ndarray
    dither_v: np.ndarray
    achieved: np.ndarray


def _dither_at(problem: Problem, ia, nb, at, best: _DitherBest) -> None:
    """Try the resolutions ``nb`` at the points ``ia`` with the best dither; record the hits at ``at``.

    A grid of dither levels with the quick search and without the clipped arc's raise (a
    lower bound: where even it misses at every dither, no dither helps at these bits),
    golden-section refinement of log(dither) between the neighbours of the best (the
    same), then one full evaluation of the two candidates; where neither meets, the
    grid's levels in full (the arc's raise grows with the dither and may move the best).
    """
    model, noise = problem.model, problem.noise_v
    err = model.error
    step = model.lsb(nb, ia)
    dgrid = step[:, None] * DITHER_GRID_LSB
    e = err(ia, np.broadcast_to(noise[ia][:, None], dgrid.shape), np.broadcast_to(nb[:, None], dgrid.shape), dgrid,
            coarse=True, clipping=False)
    k = np.argmin(e, axis=1)
    live = problem.meets(e[np.arange(ia.size), k], ia)
    if not live.any():
        return
    ia, k, dgrid, nb_l, at = ia[live], k[live], dgrid[live], nb[live], at[live]
    rows_ = np.arange(ia.size)
    lo_d = np.log(dgrid[rows_, np.maximum(k - 1, 0)])
    hi_d = np.log(dgrid[rows_, np.minimum(k + 1, dgrid.shape[1] - 1)])
    gr = 0.5 * (math.sqrt(5.0) - 1.0)
    n2, b2 = np.stack([noise[ia]] * 2, axis=1), np.stack([nb_l] * 2, axis=1)
    for _ in range(10):
        x1 = hi_d - gr * (hi_d - lo_d)
        x2 = lo_d + gr * (hi_d - lo_d)
        e12 = err(ia, n2, b2, np.exp(np.stack([x1, x2], axis=1)), coarse=True, clipping=False)
        left = e12[:, 0] <= e12[:, 1]
        hi_d = np.where(left, x2, hi_d)
        lo_d = np.where(left, lo_d, x1)
    cand_d = np.stack([np.exp(0.5 * (lo_d + hi_d)), dgrid[rows_, k]], axis=1)
    e_full = err(ia, n2, b2, cand_d)
    pick = np.argmin(e_full, axis=1)
    d = cand_d[rows_, pick]
    e_min = e_full[rows_, pick]
    good = problem.meets(e_min, ia)
    # where the clipped arc (left out of the screen) moved the best dither, the grid's
    # levels evaluated in full: the best of them that meets
    miss = np.flatnonzero(~good)
    if miss.size:
        shape = dgrid[miss].shape
        e_grid = err(ia[miss], np.broadcast_to(noise[ia[miss]][:, None], shape),
                     np.broadcast_to(nb_l[miss][:, None], shape), dgrid[miss])
        kg = np.argmin(e_grid, axis=1)
        eg = e_grid[np.arange(miss.size), kg]
        take = problem.meets(eg, ia[miss]) & (eg < e_min[miss])
        d[miss[take]] = dgrid[miss[take], kg[take]]
        e_min[miss[take]] = eg[take]
        good[miss[take]] = True
    pos = at[good]
    best.bits[pos] = nb_l[good]
    best.dither_v[pos] = d[good]
    best.achieved[pos] = e_min[good]


def adc_allowed(problem: Problem, out: dict) -> None:
    """``out["adc_allowed"]``: the converter noise per sample allowed with the chosen bits. [V rms]

    The classical room, checked with the exact worst case and lowered to its root where
    the real quantiser asks for less; where that much noise dithers the quantiser the
    classical room is exact.
    """
    model, sig, noise = problem.model, problem.sigma_rad, problem.noise_v
    j = np.flatnonzero(np.isfinite(out["bits"]))
    if not j.size:
        return
    bj = out["bits"][j]
    step = model.lsb(bj, j)
    room = (sig[j] * model.a_min[j]) ** 2 - noise[j] ** 2 * model.lam_r[j]
    hi = np.sqrt(np.maximum(room / model.noise_gain[j] - step * step / 12.0, 0.0))
    exact_room = model.exactly_classical(j, noise[j], bj, hi)
    e_hi = np.where(exact_room, 0.0, model.error(j, noise[j], bj, hi, adc=False))
    over = np.flatnonzero(problem.misses(e_hi, j))
    if over.size:
        k = j[over]
        lo = np.nan_to_num(model.own_noise(bj[over], k))
        lo_ok = problem.meets(model.error(k, noise[k], bj[over], lo, adc=False), k)
        below, _ = bracketed_root(_Excess(problem, k, bj[over], dither=True), np.maximum(lo, 1e-300), hi[over])
        hi[over] = np.where(lo_ok, below, np.nan)
    out["adc_allowed"][j] = hi


def bracketed_root(f, lo, hi, iterations=60):
    """Root of f(k, n) between lo (f <= 0) and hi (f >= 0), per point, on a log scale (Illinois).

    ``f(k, n)`` evaluates the points ``k`` (indices into lo/hi) at noises ``n``.

    Returns
    -------
    below, above : ndarray
        The final bracket: f <= 0 at ``below``, f > 0 at ``above`` (1e-7 apart in log,
        i.e. 1e-7 relative in the noise, far below the printed digits).
    """
    k_all = np.arange(lo.size)
    x_lo, x_hi = np.log(np.maximum(lo, 1e-300)), np.log(hi)
    f_lo, f_hi = f(k_all, np.exp(x_lo)), f(k_all, np.exp(x_hi))
    done = (f_hi <= 0) | (x_hi - x_lo < 1e-12)
    side = np.zeros(lo.size)
    for _ in range(iterations):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        den = f_hi[act] - f_lo[act]
        x = np.where(den != 0, (x_lo[act] * f_hi[act] - x_hi[act] * f_lo[act]) / np.where(den != 0, den, 1.0),
                     0.5 * (x_lo[act] + x_hi[act]))
        x = np.clip(x, x_lo[act], x_hi[act])
        fx = f(act, np.exp(x))
        below = fx <= 0
        a, b = act[below], act[~below]
        x_lo[a], f_lo[a] = x[below], fx[below]
        x_hi[b], f_hi[b] = x[~below], fx[~below]
        # Illinois: halve the stale end's value when the same end moves twice
        f_hi[a] = np.where(side[a] == 1, 0.5 * f_hi[a], f_hi[a])
        f_lo[b] = np.where(side[b] == -1, 0.5 * f_lo[b], f_lo[b])
        side[a], side[b] = 1, -1
        conv = act[(x_hi[act] - x_lo[act]) < 1e-7]
        done[conv] = True
    return np.where(f_hi <= 0, hi, np.exp(x_lo)), np.exp(x_hi)


# ---------------------------------------------------------------------------------------
# The scalar searches of the exact statistics (``--method exact``)


def fewest_bits(excess, n, start: int, floor: int) -> int:
    """The fewest bits >= ``floor`` with ``excess(n, bits) <= 0``, stepping from ``start``. [bit]

    Steps down while one bit fewer still meets, then up while the design misses.
    """
    bits = start
    while bits > floor and excess(n, bits - 1) <= 0:
        bits -= 1
    while excess(n, bits) > 0:
        bits += 1
    return bits


def root_log(f, lo, hi):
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


def root_between(f, lo, hi):
    """Root of f between lo (f <= 0: the design meets) and hi (f >= 0), on a log scale.

    Unlike :func:`root_log` it never leaves the bracket: with the real quantiser the
    excess is not monotone below the design's noise (less noise dithers less).
    """
    from scipy.optimize import brentq

    f_lo, f_hi = f(lo), f(hi)
    if f_lo > 0:
        return float(lo)
    if f_hi <= 0 or not np.isfinite(hi):
        return float(hi)
    x = brentq(lambda t: f(np.exp(t)), np.log(lo), np.log(hi), xtol=1e-12, rtol=1e-12)
    return float(np.exp(x))
