"""The demodulator: sampling scheme, timing and envelope estimates (spec section ``readout``).

Each pick-off channel carries ``x_i(t) = U_i cos(2 pi f0 t + phi)`` (a standing wave:
both channels in phase, signed envelopes U1 = A sin(alpha), U2 = A cos(alpha)). The
ADC samples it at ``f_s``; an envelope estimate is a weighted sum of M samples,
``U_hat_i = sum_k w_k Q(x_i(t_k))``, with the signal value ``c_k`` (per unit envelope)
at each instant and weights normalised so that ``sum_k w_k c_k = 1`` (unbiased).

Two schemes:

- ``crest``: the idealised scheme, two samples per carrier period exactly at its
  crests, ``c_k = +-1``, ``w_k = c_k / M``. A noise of variance s^2 per sample gives
  the estimate s^2 / M.
- ``sine``: coherent (I) demodulation with the carrier reference over M consecutive
  samples at any f_s, ``c_k = cos(2 pi f0 k / f_s + phi)``, least-squares weights
  ``w_k = c_k / sum_j c_j^2``. A noise of variance s^2 per sample gives the estimate
  ``s^2 / sum c_k^2``, which is ``2 s^2 / M`` when the window holds whole carrier
  periods: twice the crest scheme's, as the samples carry on average half the signal
  power.

Analytic face: the sample phases (:func:`crest_phases`, :func:`sine_phases`), the noise
gain ``g = sum w_k^2`` (estimate variance per unit per-sample variance, independent
samples; the effective sample count ``1/g`` that the budget uses in place of M) and the
timing resolved from the spec (:func:`resolve_timing`, :class:`Timing`).

Sample by sample (:meth:`Demodulator.apply`): the weighted sums of the converted samples,
the envelope estimates ``U_hat_1``, ``U_hat_2``.

Pure and numpy-only.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._arrays import _rowdot

__all__ = [
    "SECTION",
    "SCHEMES",
    "crest_phases",
    "sine_phases",
    "scheme_phases",
    "SchemeDistribution",
    "crest_distribution",
    "sine_distribution",
    "phases_distribution",
    "noise_gain",
    "Timing",
    "ChainError",
    "resolve_timing",
    "Demodulator",
]

#: the spec section this stage reads
SECTION = "readout"

#: demodulation schemes
SCHEMES = ("sine", "crest")


def crest_phases(samples_per_estimate: int):
    """Signal values and weights of the idealised crest sampling over M samples.

    Two samples per carrier period at its crests, demodulated with the +-1 reference:
    ``c_k = w_k M = +1, -1, +1, ...``.

    Returns
    -------
    c, w : ndarray
        Signal value at each sampling instant (per unit envelope) and demodulation
        weight, shape (M,). [-]
    """
    m = int(samples_per_estimate)
    c = np.where(np.arange(m) % 2 == 0, 1.0, -1.0)
    return c, c / m


def sine_phases(samples_per_estimate: int, frequency_ratio: float, carrier_phase_rad: float = 0.0):
    """Signal values and weights of coherent demodulation with the carrier reference.

    Parameters
    ----------
    samples_per_estimate : int
        M consecutive samples per estimate. [-]
    frequency_ratio : float
        f0 / f_s, carrier frequency over sample rate (any value; coherent or not). [-]
    carrier_phase_rad : float
        Carrier phase phi at the first sample. [rad]

    Returns
    -------
    c, w : ndarray
        ``c_k = cos(2 pi (f0/f_s) k + phi)`` and ``w_k = c_k / sum_j c_j^2``, shape (M,).
        [-]

    Raises
    ------
    ValueError
        When the samples carry no signal (``sum c_k^2`` below 1e-9 M, e.g. every sample
        at a zero crossing).
    """
    m = int(samples_per_estimate)
    # the phase reduced to one period before the cosine keeps its digits at large k;
    # computed in place (one array of M, not five: 128 MB at M = 2^24)
    c = _sine_values(np.arange(m, dtype=float), frequency_ratio, carrier_phase_rad)
    e = float(np.dot(c, c))
    if not e > 1e-9 * m:
        raise ValueError("the samples fall on the carrier's zero crossings: they carry no signal")
    return c, c / e


#: sine schemes of at most this many samples are summarised from their samples, computed
#: as :func:`sine_phases` computes them (the same values to the last bit); longer ones from
#: one carrier period (a rational f0/f_s) or from bins of the signal value
DIRECT_SAMPLES = 2**16
#: the longest carrier period in samples (the denominator q of f0/f_s = p/q) summarised
#: period by period
_MAX_PERIOD = 2**16
#: a rational p/q stands for f0/f_s when the phase they give differs by at most this many
#: carrier periods over the whole estimate (|f0/f_s - p/q| M; the round-off of the phase
#: sine_phases computes is about 1e-12 periods at M = 2^24)
_PERIOD_DRIFT = 1e-11
#: bins of the signal value of an incoherent scheme beyond DIRECT_SAMPLES, and the
#: samples computed at a time while they are filled
_BINS = 2**13
_CHUNK = 2**20
#: the chord bound's cells (quantiser.phases_bound_nodes): 2^-j of the largest |c_k|,
#: j = 0 .. _CHORD_EDGES - 1; the bins of an incoherent scheme never straddle them
_CHORD_EDGES = 8


@dataclass(frozen=True)
class SchemeDistribution:
    """The distribution of a scheme's signal values and weights, in bins of the signal value.

    A scheme whose weights are ``w_k = c_k / E`` (``E = sum_j c_j^2``: the crest and the
    sine schemes) is summarised by bins of ``c``: each holds the samples with ``c_k`` in
    ``[lo, hi]`` (never both signs), their count and the sums of ``c_k`` and ``c_k^2``.
    A bin with ``lo == hi`` holds one value exactly (every bin of a scheme summarised from
    its samples or from one carrier period); the bins of a long incoherent scheme are
    narrow intervals. Its size does not grow with M.

    Attributes
    ----------
    samples : int
        M. [-]
    lo, hi : ndarray
        The lowest and highest ``c_k`` in each bin (ascending, ``lo <= hi``). [-]
    count : ndarray
        Samples in each bin. [-]
    sum_c, sum_c2 : ndarray
        ``sum c_k`` and ``sum c_k^2`` over each bin's samples. [-]
    sum_w, sum_w2 : ndarray
        ``sum w_k`` and ``sum w_k^2`` over each bin's samples. [-]
    gain : float
        ``g = sum_k w_k^2``, the noise gain (:func:`noise_gain`). [-]
    w1 : float
        ``W1 = sum_k |w_k|``. [-]
    energy : float
        ``E = sum_k c_k^2``. [-]
    abs_max : float
        ``max_k |c_k|``. [-]
    distinct_abs : int
        Distinct nonzero ``|c_k|`` (exact for bins of one value; more than the chord's
        nodes, 9, for a binned scheme). [-]
    """

    samples: int
    lo: np.ndarray
    hi: np.ndarray
    count: np.ndarray
    sum_c: np.ndarray
    sum_c2: np.ndarray
    sum_w: np.ndarray
    sum_w2: np.ndarray
    gain: float
    w1: float
    energy: float
    abs_max: float
    distinct_abs: int

    @property
    def sum_abs_w(self) -> np.ndarray:
        """``sum |w_k|`` over each bin (a bin holds one sign). [-]"""
        return np.abs(self.sum_w)

    @property
    def exact(self) -> bool:
        """True when every bin holds one value of ``c`` exactly."""
        return bool(np.all(self.lo == self.hi))

    @property
    def nbytes(self) -> int:
        """The bytes the arrays hold. [B]"""
        return sum(a.nbytes for a in (self.lo, self.hi, self.count, self.sum_c, self.sum_c2, self.sum_w,
                                      self.sum_w2))


def _of_values(c, count, weights=None, m=None) -> SchemeDistribution:
    """The distribution of values ``c`` repeated ``count`` times (one bin per distinct
    value); ``weights``: the samples' weights themselves, whose sums are then taken as
    :func:`noise_gain` and the quantiser's reduction take them from the samples."""
    c = np.asarray(c, dtype=float)
    count = np.asarray(count, dtype=float)
    vals, inv = np.unique(c, return_inverse=True)
    inv = np.ravel(inv)
    n = np.bincount(inv, weights=count, minlength=vals.size)
    keep = n > 0
    sc = np.bincount(inv, weights=count * c, minlength=vals.size)
    sc2 = np.bincount(inv, weights=count * c * c, minlength=vals.size)
    energy = float(np.dot(count, c * c))
    if weights is not None:
        # the sums as the exact clipped-arc model takes them from the samples
        w = np.asarray(weights, dtype=float)
        sw = np.bincount(inv, weights=w, minlength=vals.size)
        sw2 = np.bincount(inv, weights=w * w, minlength=vals.size)
        gain, w1 = float(np.dot(w, w)), float(np.abs(w).sum())
    else:
        sw, sw2 = sc / energy, sc2 / (energy * energy)
        gain, w1 = float(np.dot(count, c * c)) / energy ** 2, float(np.dot(count, np.abs(c))) / energy
    absv = np.abs(vals[keep])
    return SchemeDistribution(int(count.sum()) if m is None else int(m), vals[keep], vals[keep].copy(), n[keep],
                              sc[keep], sc2[keep], sw[keep], sw2[keep], gain, w1, energy, float(absv.max()),
                              int(np.unique(absv[absv > 0]).size))


def phases_distribution(phases) -> SchemeDistribution:
    """The :class:`SchemeDistribution` of given samples ``(c, w)`` with ``w = c / sum c^2``.

    Raises
    ------
    ValueError
        When the weights are not ``c / sum c^2`` (to round-off).
    """
    c = np.asarray(phases[0], dtype=float)
    w = np.asarray(phases[1], dtype=float)
    if c.shape != w.shape or not np.allclose(w, c / float(np.dot(c, c)), rtol=1e-9, atol=0.0):
        raise ValueError("the scheme's weights must be its signal values over their sum of squares, c / sum c^2")
    return _of_values(c, np.ones(c.size), w)


def crest_distribution(samples_per_estimate: int) -> SchemeDistribution:
    """The :class:`SchemeDistribution` of :func:`crest_phases` (two values, any M)."""
    m = int(samples_per_estimate)
    if m <= DIRECT_SAMPLES:
        return phases_distribution(crest_phases(m))
    up, down = (m + 1) // 2, m // 2
    n = np.array([float(down), float(up)])
    return SchemeDistribution(m, np.array([-1.0, 1.0]), np.array([-1.0, 1.0]), n, np.array([-n[0], n[1]]), n.copy(),
                              np.array([-n[0], n[1]]) / m, n / (float(m) * m), 1.0 / m, 1.0, float(m), 1.0, 1)


def _period(ratio: float, m: int):
    """(p, q) with ``|ratio - p/q| M`` within :data:`_PERIOD_DRIFT`, q <= min(M, _MAX_PERIOD); or None."""
    from fractions import Fraction

    f = Fraction(ratio).limit_denominator(_MAX_PERIOD)
    p, q = f.numerator, f.denominator
    if q > m or abs(ratio - p / q) * m > _PERIOD_DRIFT:
        return None
    return p, q


def _sine_values(k, ratio, phase):
    """``cos(2 pi (ratio k mod 1) + phase)`` as :func:`sine_phases` computes it (in place)."""
    c = np.asarray(k, dtype=float)
    c *= float(ratio)
    np.mod(c, 1.0, out=c)
    c *= 2.0 * math.pi
    c += float(phase)
    np.cos(c, out=c)
    return c


def sine_distribution(samples_per_estimate: int, frequency_ratio: float,
                      carrier_phase_rad: float = 0.0) -> SchemeDistribution:
    """The :class:`SchemeDistribution` of :func:`sine_phases`, at a cost that does not grow with M
    beyond O(M) vector work.

    Up to :data:`DIRECT_SAMPLES` samples it is taken from the samples themselves (the same
    values). Beyond, a rational ``f0/f_s = p/q`` (q at most 2^16, within round-off over
    the estimate) repeats after q samples: the period's q values, each counted
    ``M // q`` times plus once more for the first ``M mod q``. Any other ratio: the
    samples (computed 2^20 at a time, as :func:`sine_phases` does) sorted into
    :data:`_BINS` uniform bins of ``c`` whose edges include 0 and the chord bound's cells
    (a value within round-off of an edge may fall in the bin beside it).

    Raises
    ------
    ValueError
        As :func:`sine_phases`: when the samples carry no signal.
    """
    m = int(samples_per_estimate)
    if m <= DIRECT_SAMPLES:
        c, w = sine_phases(m, frequency_ratio, carrier_phase_rad)
        return _of_values(c, np.ones(m), w)
    pq = _period(float(frequency_ratio), m)
    if pq is not None:
        p, q = pq
        j = np.arange(q)
        c = np.cos(2.0 * math.pi * ((j * p) % q) / q + float(carrier_phase_rad))
        dist = _of_values(c, np.where(j < m % q, m // q + 1, m // q).astype(float), m=m)
    else:
        dist = _binned(m, float(frequency_ratio), float(carrier_phase_rad))
    if not dist.energy > 1e-9 * m:
        raise ValueError("the samples fall on the carrier's zero crossings: they carry no signal")
    return dist


def _binned(m: int, ratio: float, phase: float) -> SchemeDistribution:
    """:func:`sine_distribution` of an incoherent scheme: bins of c, 2^20 samples at a time."""
    chunks = [(a, min(a + _CHUNK, m)) for a in range(0, m, _CHUNK)]
    # the values once (8 bytes a sample while the bins are filled, 128 MB at M = 2^24)
    values = np.empty(m)
    for a, b in chunks:
        values[a:b] = _sine_values(np.arange(a, b), ratio, phase)
    top = float(np.max(np.abs(values)))
    # uniform bins of width top 2^-12: their edges hold 0 and every chord cell's edge
    # top 2^-j (j < 8) exactly
    nb = _BINS
    edges = np.linspace(-top, top, nb + 1)
    n = np.zeros(nb)
    sc = np.zeros(nb)
    sc2 = np.zeros(nb)
    energy = c1 = 0.0
    for a, b in chunks:
        c = values[a:b]
        i = np.floor((c / top + 1.0) * (0.5 * nb)).astype(np.int64)
        np.clip(i, 0, nb - 1, out=i)
        n += np.bincount(i, minlength=nb)
        sc += np.bincount(i, weights=c, minlength=nb)
        sc2 += np.bincount(i, weights=c * c, minlength=nb)
        energy += float(np.dot(c, c))
        c1 += float(np.abs(c).sum())
    keep = n > 0
    # a bin's edges bound its values (the largest, +top, is in the last bin)
    return SchemeDistribution(m, edges[:-1][keep], edges[1:][keep], n[keep], sc[keep], sc2[keep],
                              sc[keep] / energy, sc2[keep] / (energy * energy), 1.0 / energy, c1 / energy, energy,
                              top, _CHORD_EDGES + 1)


def scheme_phases(scheme: str, samples_per_estimate: int, frequency_ratio: float = math.nan,
                  carrier_phase_rad: float = 0.0):
    """``(c, w)`` of a scheme (:func:`crest_phases` or :func:`sine_phases`)."""
    if scheme == "crest":
        return crest_phases(samples_per_estimate)
    if scheme == "sine":
        return sine_phases(samples_per_estimate, frequency_ratio, carrier_phase_rad)
    raise ValueError(f"unknown demodulation scheme {scheme!r}; expected one of {', '.join(SCHEMES)}")


def noise_gain(phases) -> float:
    """``g = sum_k w_k^2``: the estimate's variance per unit variance of independent samples. [-]

    ``1/M`` for the crest scheme, ``1/sum c_k^2`` (``2/M`` over whole periods) for sine.
    """
    w = np.asarray(phases[1], dtype=float)
    return float(np.dot(w, w))


# ---------------------------------------------------------------------------------------
# Timing: sample rate, carrier, estimate rate -> samples per estimate and noise factors


class ChainError(ValueError):
    """An inconsistent read-out chain; ``key`` names the spec key at fault."""

    def __init__(self, key: str, message: str):
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class Timing:
    """The read-out's sampling and demodulation, resolved from the spec.

    Attributes
    ----------
    scheme : str
        ``'sine'`` or ``'crest'``.
    samples_per_estimate : int
        M, the samples per channel in one envelope estimate. [-]
    frequency_ratio : float
        f0 / f_s for the sine scheme; NaN for crest. [-]
    carrier_phase_rad : float
        Carrier phase at the first sample of an estimate (sine scheme). [rad]
    sample_rate_hz, carrier_hz, estimate_rate_hz : float
        f_s, f0 and f_e = 1 / T (NaN where not given and not implied). [Hz]
    noise_gain : float
        g = sum w_k^2: the estimate's variance per unit variance of independent
        samples; 1/M crest, 2/M sine over whole periods. [-]
    density_bandwidth_hz : float
        B_d = f_s g / 2: a white density e at the ADC (limited to the Nyquist band)
        gives the estimate a noise e sqrt(B_d); f_e = 2 B for sine (e sqrt(2 B)), B for
        crest. NaN without timing. [Hz]
    processing_gain_db : float
        10 log10(f_s / (2 B)) with B = f_e / 2 the estimate's noise bandwidth (ADI
        MT-001): the SNR gained from the Nyquist band to the estimate's band. [dB]
    """

    scheme: str
    samples_per_estimate: int
    frequency_ratio: float
    carrier_phase_rad: float
    sample_rate_hz: float
    carrier_hz: float
    estimate_rate_hz: float
    noise_gain: float
    density_bandwidth_hz: float
    processing_gain_db: float

    @property
    def bandwidth_hz(self) -> float:
        """B = f_e / 2, the noise bandwidth of one (boxcar) estimate. [Hz]"""
        return 0.5 * self.estimate_rate_hz

    @property
    def timed(self) -> bool:
        """True when the sample rate is known (densities can be converted)."""
        return math.isfinite(self.sample_rate_hz)

    def phases(self):
        """``(c, w)`` of the scheme."""
        return scheme_phases(self.scheme, self.samples_per_estimate, self.frequency_ratio,
                             self.carrier_phase_rad)


#: the most samples per estimate the rates may give
_M_MAX = 10**9


def resolve_timing(*, demodulation=None, samples_per_estimate=None, carrier_hz=None, sample_rate_hz=None,
                   bandwidth_hz=None, estimate_rate_hz=None, carrier_phase_rad=0.0) -> Timing:
    """Resolve the spec's timing keys into a :class:`Timing` (cached: the sine scheme's
    noise gain sums over all M samples, and a spec asks for its timing several times).

    See :func:`_resolve_timing` for the parameters and rules.
    """
    return _resolve_timing(demodulation=demodulation, samples_per_estimate=samples_per_estimate,
                           carrier_hz=carrier_hz, sample_rate_hz=sample_rate_hz, bandwidth_hz=bandwidth_hz,
                           estimate_rate_hz=estimate_rate_hz, carrier_phase_rad=carrier_phase_rad)


@functools.lru_cache(maxsize=256)
def _resolve_timing(*, demodulation, samples_per_estimate, carrier_hz, sample_rate_hz, bandwidth_hz,
                    estimate_rate_hz, carrier_phase_rad) -> Timing:
    """Resolve the spec's timing keys into a :class:`Timing`.

    Parameters
    ----------
    demodulation : {'sine', 'crest'} or None
        The scheme; None: ``sine`` when a sample rate is given, else ``crest``.
    samples_per_estimate : int or None
        M as given (the simple form, without rates); must agree with the rates if both.
    carrier_hz, sample_rate_hz : float or None
        f0 (``sensor.frequency``) and f_s (``adc.sample_rate``). [Hz]
    bandwidth_hz, estimate_rate_hz : float or None
        ``readout.bandwidth`` B or ``readout.estimate_rate`` f_e = 2 B (at most one). [Hz]
    carrier_phase_rad : float
        ``readout.carrier_phase``. [rad]

    Returns
    -------
    Timing

    Raises
    ------
    ChainError
        Naming the key: a scheme without the rates it needs, a carrier at or above the
        Nyquist frequency, an estimate shorter than a carrier period, a crest scheme
        whose sample rate is not twice the carrier, M inconsistent with the rates.

    Notes
    -----
    Sine: M = round(f_s / f_e) consecutive samples. Crest: two samples per period at
    the crests, f_s = 2 f0 and M = round(2 f0 / f_e). Estimates are non-overlapping
    boxcars of M samples, so f_e = f_s / M is the estimate rate and B = f_e / 2 their
    noise bandwidth.
    """
    nan = math.nan
    if bandwidth_hz is not None and estimate_rate_hz is not None:
        raise ChainError("readout.bandwidth", "give readout.bandwidth or readout.estimate_rate, not both "
                         "(f_e = 2 B)")
    fe = estimate_rate_hz if estimate_rate_hz is not None else (
        2.0 * bandwidth_hz if bandwidth_hz is not None else None)
    rate_key = "readout.estimate_rate" if estimate_rate_hz is not None else "readout.bandwidth"
    scheme = demodulation or ("sine" if sample_rate_hz is not None else "crest")
    f0, fs = carrier_hz, sample_rate_hz
    if scheme == "crest" and fs is None and f0 is not None and fe is not None:
        fs = 2.0 * f0
    if fs is None and fe is None:
        if scheme == "sine":
            raise ChainError("readout.demodulation", "sine demodulation needs adc.sample_rate, sensor.frequency "
                             "and readout.bandwidth (or readout.estimate_rate)")
        m = 1 if samples_per_estimate is None else int(samples_per_estimate)
        return Timing("crest", m, nan, 0.0, nan, nan if f0 is None else f0, nan, 1.0 / m, nan, nan)
    exact = _check_rates(scheme, f0, fs, fe, rate_key)
    m = max(int(round(exact)), 1)
    if samples_per_estimate is not None and int(samples_per_estimate) != m:
        raise ChainError("adc.samples_per_estimate", f"is {int(samples_per_estimate)}, but the rates give "
                         f"{'f_s' if scheme == 'sine' else '2 f0'} / f_e = {exact:g}: give one or the other")
    return _timed(scheme, m, f0, fs, carrier_phase_rad)


def _check_rates(scheme, f0, fs, fe, rate_key) -> float:
    """Check the rates f0, f_s, f_e [Hz] against the scheme; the exact ``f_s / f_e``. [-]

    Raises :class:`ChainError` naming the key at fault (``rate_key`` for the estimate
    rate's own faults).
    """
    missing = [k for k, v in (("adc.sample_rate", fs), ("sensor.frequency", f0),
                              ("readout.bandwidth (or readout.estimate_rate)", fe)) if v is None]
    if missing:
        raise ChainError(missing[0].split(" ")[0], f"the read-out timing needs {', '.join(missing)} as well "
                         "(or none of adc.sample_rate, readout.bandwidth, readout.estimate_rate)")
    if scheme == "crest" and not math.isclose(fs, 2.0 * f0, rel_tol=1e-9):
        raise ChainError("adc.sample_rate", f"the crest scheme samples at the carrier's crests, twice per period: "
                         f"adc.sample_rate must be 2 x sensor.frequency = {2 * f0:g} Hz, got {fs:g} Hz "
                         "(or use readout.demodulation: sine)")
    if scheme == "sine" and not f0 < 0.5 * fs:
        raise ChainError("sensor.frequency", f"the carrier ({f0:g} Hz) must be below the Nyquist frequency "
                         f"adc.sample_rate / 2 = {0.5 * fs:g} Hz")
    if fe > f0:
        raise ChainError(rate_key, f"an estimate must span at least one carrier period: the estimate rate "
                         f"({fe:g} Hz) must not exceed sensor.frequency ({f0:g} Hz)")
    exact = fs / fe
    if not exact < _M_MAX:
        raise ChainError(rate_key, f"gives {exact:.3g} samples per estimate, more than {_M_MAX:.0e}")
    return exact


def _timed(scheme, m, f0, fs, carrier_phase_rad) -> Timing:
    """The :class:`Timing` of M = ``m`` samples per estimate at f0, f_s [Hz] (rates checked)."""
    fe = fs / m
    if scheme == "sine":
        ratio = f0 / fs
        try:
            gain = sine_distribution(m, ratio, carrier_phase_rad).gain
        except ValueError as exc:
            raise ChainError("readout.carrier_phase", str(exc)) from None
    else:
        ratio, gain = math.nan, 1.0 / m
    return Timing(scheme, m, ratio, float(carrier_phase_rad) if scheme == "sine" else 0.0, fs, f0, fe, gain,
                  0.5 * fs * gain, 10.0 * math.log10(fs / fe))


# ---------------------------------------------------------------------------------------
# Sample by sample


@dataclass(frozen=True)
class Demodulator:
    """The demodulation the simulator applies, in the units of the samples (LSB).

    Attributes
    ----------
    signal : numpy.ndarray
        ``c_k``: the signal value per unit envelope at each of the M instants (the crest
        default's ``+-cos(carrier_phase_rad)``) [-].
    signal_lsb : numpy.ndarray
        The same per LSB, the sensor's carrier per unit envelope in sample units [1/V].
    weights_lsb : numpy.ndarray
        ``w_k LSB``: a code times it, summed over k, is the estimate [V].
    weights : numpy.ndarray or None
        ``w_k`` of given phases; None for the crest default (``w_k = c_k / M``) [-].
    """

    section: ClassVar[str] = SECTION
    signal: np.ndarray
    signal_lsb: np.ndarray
    weights_lsb: np.ndarray
    weights: np.ndarray | None = None

    @classmethod
    def crest(cls, samples_per_estimate, carrier_phase_rad, lsb_v) -> "Demodulator":
        """The default crest scheme over M samples, sampled ``carrier_phase_rad`` [rad] off
        the crests (both signal samples scaled by its cosine), LSB ``lsb_v`` [V]."""
        ref = np.where(np.arange(samples_per_estimate) % 2 == 0, 1.0, -1.0)  # c_k of the crest scheme
        # signal samples in LSB units: U_i cos(phase) c_k / LSB
        return cls(ref * math.cos(carrier_phase_rad), ref * (math.cos(carrier_phase_rad) / lsb_v),
                   ref * (lsb_v / samples_per_estimate))  # U_hat = sum_k code_k * c_k * LSB / M

    @classmethod
    def of_phases(cls, c, w, lsb_v) -> "Demodulator":
        """Given signal values ``c`` and weights ``w`` [-], LSB ``lsb_v`` [V]."""
        return cls(c, c / lsb_v, w * lsb_v, w)  # U_hat = sum_k code_k * w_k * LSB

    @property
    def samples_per_estimate(self) -> int:
        """M. [-]"""
        return self.signal.size

    def sample_noise(self, noise_v, channel_noise_ratio):
        """Per-sample noise of both channels from the channel-1 estimate's ``noise_v`` [V].

        ``noise_v / sqrt(g)`` on channel 1, ``c`` times it on channel 2 (in the arithmetic
        of the original crest simulator, ``c noise_v sqrt(M)``, for the crest default). [V]
        """
        if self.weights is None:
            root = math.sqrt(self.samples_per_estimate)
            return noise_v * root, channel_noise_ratio * noise_v * root
        sn1 = noise_v / math.sqrt(float(np.dot(self.weights, self.weights)))  # noise_v / sqrt(noise_gain)
        return sn1, channel_noise_ratio * sn1

    def apply(self, samples, rng) -> None:
        """The envelope estimates ``U_hat_i = sum_k w_k LSB code_ik`` of the converted
        samples: ``samples.estimates``, two ``(points, trials)`` arrays [V]."""
        samples.estimates = (_rowdot(samples.z1, self.weights_lsb), _rowdot(samples.z2, self.weights_lsb))
