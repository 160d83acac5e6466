"""Monte Carlo of the pick-off angle error and time-domain read-out simulation.

Pure core module: numbers and numpy arrays in, frozen dataclasses out.  No
printing, no I/O.  Every random number comes from
``numpy.random.default_rng(seed)``, so the same inputs and the same seed give
bit-identical results.

Model
-----
Two pick-off envelope amplitudes ``U1 = A sin(alpha0)`` and
``U2 = A cos(alpha0)`` [V] are observed with additive Gaussian noise of
standard deviation ``s1`` on ``U1`` and ``s2`` on ``U2`` [V], correlation
``r`` (``|r| < 1``).  The angle estimate is
``alpha_hat = atan2(U1_noisy, U2_noisy)`` and the error is
``e = wrap(alpha_hat - alpha0)`` wrapped to ``(-pi, pi]`` [rad].

:func:`monte_carlo` samples this error directly.  The sample-by-sample
simulator of the read-out chain (sampled carrier, ADC quantisation, coherent
demodulation), :func:`simulate_readout` and :class:`SimulationResult`, lives in
:mod:`gyrocalc.readout` and is re-exported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "MCResult",
    "SimulationResult",
    "monte_carlo",
    "simulate_readout",
    "wrap_angle",
]

from ._arrays import _check_int, _readonly, _rowdot, check_noise_args  # noqa: E402
from .errors import SpecError  # noqa: E402
from ._angles import wrap_angle  # noqa: E402,F401  (one wrap for the package; re-exported)
from .readout import SimulationResult, simulate_readout  # noqa: E402,F401  (moved; re-exported)

_PI = math.pi
_TWO_PI = 2.0 * math.pi

#: Default cap on the number of float64 elements per working array of a chunk
#: (all points together).  2**19 elements = 4 MiB per array; the Monte Carlo
#: keeps two such arrays plus one boolean mask alive.
DEFAULT_CHUNK = 2**19

#: Default JCGM 101 batch size ``h`` (trials per batch per point).
DEFAULT_BATCH = 10_000


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------
def _wrap_small_inplace(d, mask):
    """Wrap ``d`` in place to ``(-pi, pi]`` assuming ``|d| <= 2 pi``.

    ``mask`` is a boolean work array of the same shape.  For
    ``pi < d <= 2 pi`` (or ``-2 pi <= d <= -pi``) the subtraction (addition)
    of ``2 pi`` is exact by Sterbenz' lemma, so the result is in
    ``(-pi, pi]`` without rounding surprises.
    """
    np.greater(d, _PI, out=mask)
    np.subtract(d, _TWO_PI, out=d, where=mask)
    np.less_equal(d, -_PI, out=mask)
    np.add(d, _TWO_PI, out=d, where=mask)


def _moments_lastaxis(e, work):
    """Central-moment sums of ``e`` along its last axis.

    Destroys ``e`` (it is replaced by the deviations from the mean) and uses
    ``work`` (same shape) as scratch.

    Returns
    -------
    tuple of numpy.ndarray
        ``(n, mean, M2, M3, M4)`` with ``Mp = sum (e - mean)**p`` over the
        last axis; ``n`` is a float.
    """
    n = float(e.shape[-1])
    mean = e.mean(axis=-1)  # pairwise summation
    e -= mean[..., None]
    np.multiply(e, e, out=work)
    m2 = work.sum(axis=-1)
    m3 = _rowdot(work, e)
    m4 = _rowdot(work, work)
    return n, mean, m2, m3, m4


def _combine(a, b):
    """Combine two sets of central-moment sums (Chan et al. / Pebay 2008).

    Parameters
    ----------
    a, b : tuple
        ``(n, mean, M2, M3, M4)``; ``n`` may be arrays (float) or scalars.
        At least one of ``na``, ``nb`` must be positive element-wise.

    Returns
    -------
    tuple
        Moment sums of the union of both samples.  The update only involves
        the difference of the two means and the sums of powers of
        deviations, never raw power sums, so long runs of small errors with a
        non-zero mean keep their digits.

    Notes
    -----
    With ``n = na + nb`` and ``d = mean_b - mean_a`` (Pebay, SAND2008-6212,
    eqs. 1.1, 2.1, 3.1 and 4.1 with the pairwise form)::

        mean = mean_a + d nb / n
        M2 = M2a + M2b + d^2 na nb / n
        M3 = M3a + M3b + d^3 na nb (na - nb) / n^2
             + 3 d (na M2b - nb M2a) / n
        M4 = M4a + M4b + d^4 na nb (na^2 - na nb + nb^2) / n^3
             + 6 d^2 (na^2 M2b + nb^2 M2a) / n^2 + 4 d (na M3b - nb M3a) / n
    """
    na, ma, m2a, m3a, m4a = a
    nb, mb, m2b, m3b, m4b = b
    n = na + nb
    d = mb - ma
    dn = d / n
    dn2 = dn * dn
    nanb = na * nb
    mean = ma + nb * dn
    m2 = m2a + m2b + d * dn * nanb
    m3 = m3a + m3b + d * dn2 * nanb * (na - nb) + 3.0 * dn * (na * m2b - nb * m2a)
    m4 = (
        m4a
        + m4b
        + d * dn2 * dn * nanb * (na * na - nanb + nb * nb)
        + 6.0 * dn2 * (na * na * m2b + nb * nb * m2a)
        + 4.0 * dn * (na * m3b - nb * m3a)
    )
    return n, mean, m2, m3, m4


# --------------------------------------------------------------------------
# Monte Carlo of the angle error
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class MCResult:
    """Monte Carlo statistics of the wrapped angle error.

    All arrays have the broadcast shape of the inputs of :func:`monte_carlo`
    (0-d for scalar inputs) and are read-only.

    Attributes
    ----------
    mean_rad : numpy.ndarray
        Sample mean of the error ``e`` [rad] (an estimate of the bias).
    std_rad : numpy.ndarray
        Sample standard deviation of ``e`` (``ddof=1``) [rad].
    rms_rad : numpy.ndarray
        Root mean square ``sqrt(mean(e**2))`` [rad].
    mean_se_rad, std_se_rad, rms_se_rad : numpy.ndarray
        Large-sample standard errors of the three estimates [rad].
    trials : numpy.ndarray
        Number of trials used at each point (int64).
    converged : numpy.ndarray
        Boolean; ``True`` where the adaptive stopping rule was met before
        ``max_trials`` (always ``True`` for a fixed trial count).
    """

    mean_rad: np.ndarray
    std_rad: np.ndarray
    rms_rad: np.ndarray
    mean_se_rad: np.ndarray
    std_se_rad: np.ndarray
    rms_se_rad: np.ndarray
    trials: np.ndarray
    converged: np.ndarray


@dataclass(frozen=True)
class _Points:
    """The flattened points of one Monte Carlo call (1-d, contiguous, equal length).

    Attributes
    ----------
    u1, u2 : numpy.ndarray
        Noise-free envelope amplitudes [V].
    s1, s2 : numpy.ndarray
        Noise standard deviations on ``u1`` and ``u2`` [V].
    r : numpy.ndarray
        Correlation coefficient of the two noises [1].
    """

    u1: np.ndarray
    u2: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    r: np.ndarray

    @property
    def size(self) -> int:
        """Number of points."""
        return self.u1.size


class _Sampler:
    """Draws blocks of wrapped angle errors for a set of points."""

    def __init__(self, rng, points, capacity):
        u1, u2, s1, s2, r = points.u1, points.u2, points.s1, points.s2, points.r
        self.rng = rng
        self.u1 = u1
        self.u2 = u2
        self.alpha0 = np.arctan2(u1, u2)
        self.c11 = s1  # n1 = s1 z1
        self.c21 = s2 * r  # n2 = s2 r z1 + s2 sqrt(1 - r^2) z2
        self.c22 = s2 * np.sqrt(1.0 - r * r)
        self.z1 = np.empty(capacity)
        self.z2 = np.empty(capacity)
        self.mask = np.empty(capacity, dtype=bool)

    def errors(self, rows, ntr):
        """Return ``(e, work)``: errors for ``rows`` x ``ntr`` trials.

        ``e`` and ``work`` are views of shape ``(len(rows), ntr)`` into the
        preallocated buffers; ``work`` is free scratch.  Exactly two calls to
        ``standard_normal`` per block (all ``z1`` first, then all ``z2``).
        """
        g = len(rows)
        m = g * ntr
        z1 = self.z1[:m].reshape(g, ntr)
        z2 = self.z2[:m].reshape(g, ntr)
        mask = self.mask[:m].reshape(g, ntr)
        self.rng.standard_normal(out=z1)
        self.rng.standard_normal(out=z2)
        col = (slice(None), None)
        c11 = self.c11[rows]
        c21 = self.c21[rows]
        c22 = self.c22[rows]
        # y2 = U2 + s2 r z1 + s2 sqrt(1 - r^2) z2 without a third buffer:
        # z2 <- ((c22 / c21) z2 + z1) c21 (rows with r == 0 need no z1 term).
        # |c21| below 1e-30 c22 is below rounding of the sum: treat as zero.
        nz = np.abs(c21) > 1e-30 * c22
        if np.all(nz):
            z2 *= (c22 / c21)[col]
            z2 += z1
            z2 *= c21[col]
        elif not np.any(nz):
            z2 *= c22[col]
        else:  # mixed r == 0 / r != 0 rows: rare, allow one temporary
            z2 *= c22[col]
            z2 += z1 * c21[col]
        z1 *= c11[col]  # n1 = s1 z1
        z2 += self.u2[rows][col]
        z1 += self.u1[rows][col]
        # alpha_hat = atan2(U1_noisy, U2_noisy), error = wrap(alpha_hat - a0)
        np.arctan2(z1, z2, out=z1)
        z1 -= self.alpha0[rows][col]
        _wrap_small_inplace(z1, mask)
        return z1, z2

    def block_moments(self, rows, nbatch, h, chunk):
        """Per-batch moment sums for ``rows`` x ``nbatch`` batches of ``h``.

        Returns ``(n, mean, M2, M3, M4)`` with arrays of shape
        ``(len(rows), nbatch)``.  If one batch of one point does not fit in
        ``chunk`` elements it is processed in pieces combined with
        :func:`_combine`.
        """
        g = len(rows)
        if g * nbatch * h <= chunk or h <= 1:
            e, work = self.errors(rows, nbatch * h)
            return _moments_lastaxis(e.reshape(g, nbatch, h), work.reshape(g, nbatch, h))
        if g != 1 or nbatch != 1:
            raise AssertionError("internal: oversize block must be one batch of one point")
        acc = None
        done = 0
        while done < h:
            m = min(chunk, h - done)
            e, work = self.errors(rows, m)
            mom = _moments_lastaxis(e[:, None, :], work[:, None, :])
            acc = mom if acc is None else _combine(acc, mom)
            done += m
        return acc


def _final_stats(n, mean, m2, m3, m4):
    """Mean, std, rms and their standard errors from moment sums.

    Standard errors (large-sample, delta method), with the biased central
    moments ``mu2 = M2/n``, ``mu3 = M3/n``, ``mu4 = M4/n``:

    * mean: ``se = s / sqrt(n)``.
    * std: ``var(s^2) ~ (mu4 - mu2^2) / n`` (leading term of the exact
      ``(mu4 - (n-3)/(n-1) sigma^4)/n``); since ``d s = d(s^2) / (2 s)``,
      ``se(s) = sqrt(var(s^2)) / (2 s)``.  For a Gaussian this reduces to
      the familiar ``s / sqrt(2 n)``.
    * rms: ``rms^2 = mean(e^2)`` is a sample mean of ``q = e^2``, so
      ``se(rms^2) = sqrt(var(q) / n)`` with, writing ``e = mu + d``,
      ``E q = mu^2 + mu2`` and
      ``E q^2 = mu^4 + 6 mu^2 mu2 + 4 mu mu3 + mu4``, hence
      ``var(q) = mu4 + 4 mu mu3 + 4 mu^2 mu2 - mu2^2``;
      ``se(rms) = se(rms^2) / (2 rms)``.
    """
    mu2 = m2 / n
    mu3 = m3 / n
    mu4 = m4 / n
    var = m2 / (n - 1.0)
    std = np.sqrt(var)
    ms = mean * mean + mu2
    rms = np.sqrt(ms)
    mean_se = std / np.sqrt(n)
    var_s2 = np.maximum(mu4 - mu2 * mu2, 0.0) / n
    var_q = np.maximum(mu4 + 4.0 * mean * mu3 + 4.0 * mean * mean * mu2 - mu2 * mu2, 0.0) / n
    with np.errstate(divide="ignore", invalid="ignore"):
        std_se = np.where(std > 0, np.sqrt(var_s2) / (2.0 * np.where(std > 0, std, 1.0)), 0.0)
        rms_se = np.where(rms > 0, np.sqrt(var_q) / (2.0 * np.where(rms > 0, rms, 1.0)), 0.0)
    return mean, std, rms, mean_se, std_se, rms_se


def _tolerance(u, digits):
    """JCGM 101 7.9.2 numerical tolerance ``delta = 0.5 * 10**l``.

    ``u`` is written as ``c * 10**l`` with ``c`` an integer of ``digits``
    significant digits, i.e. ``l = floor(log10(u)) - digits + 1``.  Returns 0
    where ``u == 0`` (a noiseless point is converged as soon as its batch
    statistics are zero).
    """
    pos = u > 0
    safe = np.where(pos, u, 1.0)
    ell = np.floor(np.log10(safe)) - digits + 1
    return np.where(pos, 0.5 * 10.0**ell, 0.0)


def monte_carlo(
    u1,
    u2,
    s1,
    s2,
    r,
    *,
    seed=0,
    trials=None,
    digits=None,
    max_trials=10_000_000,
    chunk=DEFAULT_CHUNK,
    batch=DEFAULT_BATCH,
) -> MCResult:
    """Monte Carlo statistics of the two-channel angle error.

    For each point, ``z1, z2`` are standard normal, ``n1 = s1 z1``,
    ``n2 = s2 (r z1 + sqrt(1 - r^2) z2)``, and the error is
    ``e = wrap(atan2(u1 + n1, u2 + n2) - atan2(u1, u2))`` in ``(-pi, pi]``.

    Parameters
    ----------
    u1, u2 : array_like
        Noise-free envelope amplitudes ``A sin(alpha0)``, ``A cos(alpha0)``
        [V] (any consistent unit).
    s1, s2 : array_like
        Noise standard deviations on ``u1`` and ``u2`` [V], ``>= 0``.
    r : array_like
        Correlation coefficient between the two noises, ``|r| < 1`` [1].
    seed : int or numpy.random.SeedSequence, optional
        Seed for ``numpy.random.default_rng``.  Same inputs and same seed
        give bit-identical results.  All points share one stream, so a
        point's samples depend on the whole call (shape, other points).
    trials : int, optional
        Fixed number of trials per point (``>= 2``).  If given, exactly this
        many are run and ``digits`` must be ``None``.
    digits : int, optional
        Number of significant digits for the adaptive procedure (default 2
        when ``trials`` is ``None``).
    max_trials : int, optional
        Cap on the trials per point in adaptive mode (rounded down to whole
        batches; if smaller than two batches the batch is shrunk to
        ``max_trials // 2``).
    chunk : int, optional
        Maximum number of float64 elements per working array (all points
        of a chunk together).  Memory use is about ``17 * chunk`` bytes
        whatever the number of trials.
    batch : int, optional
        Batch size ``h`` [trials] of the adaptive procedure.

    Returns
    -------
    MCResult
        Mean, standard deviation and rms of ``e`` [rad], their standard
        errors [rad], the trials used and the convergence flags, with the
        broadcast shape of the inputs.

    Notes
    -----
    **Vectorisation and memory.**  Inputs broadcast like numpy; trials are
    drawn as arrays of shape ``(points, chunk_trials)`` with at most
    ``chunk`` elements, into preallocated buffers
    (``rng.standard_normal(out=...)``) and transformed in place.  Each chunk
    is reduced to central-moment sums (mean, M2, M3, M4) that are merged
    with the pairwise formulas of Chan et al. / Pebay (2008), so the
    accumulation is numerically sound for long runs.

    **Adaptive stopping** (JCGM 101:2008, GUM Supplement 1, section 7.9).
    Trials are run in batches of ``h = batch`` per point.  After batch
    ``b >= 2`` of a point, let ``y_j`` and ``u_j`` be the mean and standard
    deviation of ``e`` within batch ``j``; with ``s_y`` and ``s_u`` the
    standard deviations of ``y_1..y_b`` and ``u_1..u_b``, the standard
    deviations of their averages are ``s_y / sqrt(b)`` and
    ``s_u / sqrt(b)`` (7.9.4 g).  The numerical tolerance ``delta`` (7.9.2)
    is ``0.5 * 10**l`` where the standard deviation ``u`` from all
    ``b h`` trials is written ``c * 10**l`` with ``c`` having ``digits``
    significant digits.  The point is stabilised (7.9.4 j-k) when
    ``2 s_y / sqrt(b) <= delta`` and ``2 s_u / sqrt(b) <= delta``; the
    coverage-interval end-points of JCGM 101 are not used.  Stopping is
    decided per point, converged points draw no further trials (several
    batches may be drawn per chunk for speed; batches past a point's
    stopping batch are discarded, so the rule is applied exactly after
    every batch).  If ``max_trials`` is reached first, ``converged`` is
    ``False``.  The reported statistics use all ``b h`` trials.
    """
    if trials is not None and digits is not None:
        raise SpecError("give either trials (fixed run) or digits (adaptive), not both")
    chunk = _check_int("chunk", chunk, 2)
    arrs = check_noise_args(u1, u2, s1, s2, r)
    shape = arrs[0].shape
    points = _Points(*(np.ascontiguousarray(a).reshape(-1) for a in arrs))
    rng = np.random.default_rng(seed)
    plan = _run_plan(trials=trials, digits=digits, max_trials=max_trials, batch=batch, chunk=chunk)
    moments = _Moments(points.size)
    if isinstance(plan, _Adaptive):
        run = _AdaptiveRun(rng, points, moments, plan)
        used, conv = run.run()
    else:
        used = _run_fixed(rng, points, moments, plan, chunk)
        conv = np.ones(points.size, dtype=bool)
    return _result(shape, moments, used, conv)


# ---------------------------------------------------------------------------
# steps of monte_carlo: the plan, the accumulators, the fixed and adaptive runs
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class _Adaptive:
    """Settings of the adaptive JCGM 101 (7.9) run.

    Attributes
    ----------
    digits : int
        Significant digits of the standard deviation to stabilise [1].
    h : int
        Batch size [trials per batch per point].
    nb_max : int
        Cap on the batches per point (``max_trials // h``) [1].
    chunk : int
        Maximum number of float64 elements per working array [1].
    """

    digits: int
    h: int
    nb_max: int
    chunk: int


def _run_plan(*, trials, digits, max_trials, batch, chunk):
    """Check the run arguments of :func:`monte_carlo`: a fixed trial count or adaptive settings.

    Parameters
    ----------
    trials : int or None
        Fixed number of trials per point (``>= 2``), or ``None`` for adaptive.
    digits, max_trials, batch : int or None
        Adaptive settings (see :func:`monte_carlo`); ``digits`` defaults to 2.
    chunk : int
        Checked chunk size [float64 elements].

    Returns
    -------
    int or _Adaptive
        The checked trial count of a fixed run, or the settings of an adaptive
        run (the batch shrunk to ``max_trials // 2`` if two batches do not fit).
    """
    if trials is not None:
        return _check_int("trials", trials, 2)
    digits = 2 if digits is None else _check_int("digits", digits, 1)
    max_trials = _check_int("max_trials", max_trials, 4)
    h = _check_int("batch", batch, 2)
    if max_trials < 2 * h:
        h = max_trials // 2
    return _Adaptive(digits=digits, h=h, nb_max=max_trials // h, chunk=chunk)


class _Moments:
    """Central-moment sums ``(n, mean, M2, M3, M4)`` of all trials of each point."""

    def __init__(self, npts):
        self.n = np.zeros(npts)
        self.sums = [np.zeros(npts) for _ in range(4)]  # mean, M2, M3, M4

    def absorb(self, rows, mom):
        """Merge the moment sums ``mom`` of new trials into ``rows`` (:func:`_combine`)."""
        n_old = self.n[rows]
        new = _combine(
            (n_old, self.sums[0][rows], self.sums[1][rows], self.sums[2][rows], self.sums[3][rows]),
            mom,
        )
        self.n[rows] = new[0]
        for i in range(4):
            self.sums[i][rows] = new[i + 1]

    def std(self, rows):
        """Sample standard deviation ``u`` [rad] of all trials so far at ``rows``."""
        return np.sqrt(self.sums[1][rows] / (self.n[rows] - 1.0))

    def stats(self):
        """Mean, std, rms and their standard errors [rad] (:func:`_final_stats`)."""
        return _final_stats(self.n, *self.sums)


def _run_fixed(rng, points, moments, trials, chunk):
    """Run exactly ``trials`` trials at every point, into ``moments``.

    Points are drawn in groups that fill one chunk; a point whose trials do
    not fit in a chunk is drawn in pieces of ``chunk`` trials.

    Returns
    -------
    numpy.ndarray
        The trials used at each point (int64).
    """
    npts = points.size
    if not npts:
        return np.zeros(0, dtype=np.int64)
    if trials <= chunk:
        ntr = trials
        g = max(1, min(npts, chunk // trials))
    else:
        ntr = chunk
        g = 1
    sampler = _Sampler(rng, points, g * ntr)
    for p0 in range(0, npts, g):
        rows = np.arange(p0, min(npts, p0 + g))
        done = 0
        while done < trials:
            m = min(ntr, trials - done)
            e, work = sampler.errors(rows, m)
            moments.absorb(rows, _moments_lastaxis(e, work))
            done += m
    return np.full(npts, trials, dtype=np.int64)


class _BatchRecord:
    """Per-point record of the batches of an adaptive run (JCGM 101 7.9.4).

    Welford accumulators of the batch means ``y_j`` and batch standard
    deviations ``u_j`` [rad], the batch count, and the stop flags.
    """

    def __init__(self, npts):
        self.nbat = np.zeros(npts, dtype=np.int64)
        self.y_mean = np.zeros(npts)
        self.y_m2 = np.zeros(npts)
        self.u_mean = np.zeros(npts)
        self.u_m2 = np.zeros(npts)
        self.finished = np.zeros(npts, dtype=bool)
        self.converged = np.zeros(npts, dtype=bool)

    def add(self, rows, y, u):
        """Count one more batch at ``rows`` with means ``y`` and stds ``u`` [rad].

        Returns the new batch counts (float) of ``rows``.
        """
        self.nbat[rows] += 1
        cnt = self.nbat[rows].astype(float)
        dy = y - self.y_mean[rows]
        self.y_mean[rows] += dy / cnt
        self.y_m2[rows] += dy * (y - self.y_mean[rows])
        du = u - self.u_mean[rows]
        self.u_mean[rows] += du / cnt
        self.u_m2[rows] += du * (u - self.u_mean[rows])
        return cnt


class _AdaptiveRun:
    """The adaptive JCGM 101 (7.9) run of :func:`monte_carlo`: rounds of batches until stable.

    Parameters
    ----------
    rng : numpy.random.Generator
        The one random stream of the call.
    points : _Points
        The flattened points.
    moments : _Moments
        Accumulator of all trials (filled by the run).
    plan : _Adaptive
        Digits, batch size, batch cap and chunk.
    """

    def __init__(self, rng, points, moments, plan):
        self.plan = plan
        self.moments = moments
        self.batches = _BatchRecord(points.size)
        self.sampler = None
        if points.size:
            self.sampler = _Sampler(rng, points, min(plan.chunk, points.size * plan.h * plan.nb_max))

    def run(self):
        """Draw rounds until every point is stabilised or capped.

        Returns
        -------
        tuple of numpy.ndarray
            ``(trials used (int64), converged (bool))`` per point.
        """
        while not np.all(self.batches.finished):
            self._round()
        return self.batches.nbat * self.plan.h, self.batches.converged

    def _round(self):
        """One round: the batches the active points still need, drawn chunk by chunk."""
        act = np.flatnonzero(~self.batches.finished)
        k = self._batches_per_point(act)
        g = max(1, self.plan.chunk // (k * self.plan.h))
        for p0 in range(0, len(act), g):
            self._block(act[p0:p0 + g], k)

    def _batches_per_point(self, act):
        """Batches to draw this round for the points ``act``.

        The predicted remaining need, but at most as many as already done (so
        that overshoot is bounded by the work done) and at most what fits in a
        chunk.
        """
        nbat = self.batches.nbat
        nb_a = nbat[act]
        kp = np.where(nb_a < 2, 2 - nb_a, 1)
        has2 = nb_a >= 2
        if np.any(has2):
            kp[has2] = self._predicted_need(act[has2])
        kp = np.minimum(kp, self.plan.nb_max - nb_a)
        return int(min(kp.max(), max(1, self.plan.chunk // self.plan.h)))

    def _predicted_need(self, ia):
        """Further batches (``>= 1``) the points ``ia`` (two or more batches) are predicted to need.

        From 7.9.4: ``2 s / sqrt(b) <= delta`` needs ``b >= (2 s / delta)**2``
        with ``s`` the larger of the batch-mean and batch-std spreads.
        """
        b = self.batches
        nb2 = b.nbat[ia].astype(float)
        u = self.moments.std(ia)
        delta = _tolerance(u, self.plan.digits)
        sb = np.maximum(np.sqrt(b.y_m2[ia] / (nb2 - 1.0)), np.sqrt(b.u_m2[ia] / (nb2 - 1.0)))
        with np.errstate(divide="ignore", invalid="ignore"):
            need = np.where(delta > 0, (2.0 * sb / np.where(delta > 0, delta, 1.0)) ** 2, np.inf)
        need = np.minimum(need, float(self.plan.nb_max))
        rem = np.ceil(need).astype(np.int64) - b.nbat[ia]
        return np.clip(np.minimum(rem, b.nbat[ia]), 1, None)

    def _block(self, rows, k):
        """Draw ``k`` batches at ``rows`` and absorb them one batch at a time.

        Batches past a point's stopping batch are discarded, so the stopping
        rule is applied exactly after every batch.
        """
        bn, bmean, bm2, bm3, bm4 = self.sampler.block_moments(rows, k, self.plan.h, self.plan.chunk)
        bstd = np.sqrt(bm2 / (bn - 1.0))
        for j in range(k):
            live = ~self.batches.finished[rows]
            if not np.any(live):
                break
            lr = rows[live]
            self.moments.absorb(lr, (bn, bmean[live, j], bm2[live, j], bm3[live, j], bm4[live, j]))
            cnt = self.batches.add(lr, bmean[live, j], bstd[live, j])
            self._check_stop(lr, cnt)

    def _check_stop(self, lr, cnt):
        """Apply the stopping rule (7.9.4 j-k) at the points ``lr`` with ``cnt`` batches."""
        chk = cnt >= 2
        if not np.any(chk):
            return
        b = self.batches
        cr = lr[chk]
        c = cnt[chk]
        u = self.moments.std(cr)
        delta = _tolerance(u, self.plan.digits)
        sy = np.sqrt(b.y_m2[cr] / (c - 1.0) / c)
        su = np.sqrt(b.u_m2[cr] / (c - 1.0) / c)
        ok = (2.0 * sy <= delta) & (2.0 * su <= delta)
        b.converged[cr] = ok
        b.finished[cr] = ok | (b.nbat[cr] >= self.plan.nb_max)


def _result(shape, moments, used, conv):
    """The :class:`MCResult` of the run, in the broadcast ``shape`` of the inputs (read-only)."""
    if moments.n.size:
        stats = moments.stats()
    else:
        stats = tuple(np.zeros(0) for _ in range(6))
        used = np.zeros(0, dtype=np.int64)
    out = [_readonly(np.asarray(s, dtype=float).reshape(shape)) for s in stats]
    return MCResult(
        mean_rad=out[0],
        std_rad=out[1],
        rms_rad=out[2],
        mean_se_rad=out[3],
        std_se_rad=out[4],
        rms_se_rad=out[5],
        trials=_readonly(used.astype(np.int64).reshape(shape)),
        converged=_readonly(conv.reshape(shape)),
    )
