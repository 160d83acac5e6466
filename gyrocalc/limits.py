"""Resource limits: the largest inputs gyrocalc accepts, and why.

Every limit is checked before the work (or the allocation) it bounds, and the error
names the limit and the knob that sets the size. Whatever the accepted input, peak
memory stays under 1 GiB: the work that grows with the input is chunked (the real
quantiser's torus search in chunks of ``quantiser.TORUS_CHUNK_BYTES``, sweeps in
``sweep.CHUNK_SIZE`` rows, the simulator in 2^20 samples, Monte Carlo in 2^19 trials) or
refused here. Worst-case run times of accepted inputs, measured on a 2-core machine
shared with other jobs: ``solve --method exact`` on :data:`MAX_EXACT_FLOORS` floors about
two minutes; ``simulate`` at :data:`MAX_SIM_SAMPLES` about a minute and a half (80 s
with two other jobs on the two cores); ``error`` at :data:`MAX_MC_TRIALS` about half a
minute; a sweep costs some tens of microseconds a point, its CSV text included (the
largest, ``sweep.MAX_POINTS``, streams for about an hour with its memory bounded by its
chunk); a distinct sine-demodulation scheme's distribution costs milliseconds (a rational
f0/f_s) to about 0.25 s per 2^20 samples (an incoherent one), of which one run takes at
most :data:`MAX_SINE_SCHEMES`. docs/limits.md has the figures.

This module is pure: constants and checks that raise :class:`~gyrocalc.errors.SpecError`.
"""

from __future__ import annotations

from .errors import SpecError

__all__ = [
    "MAX_SPEC_BYTES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_ALIASES",
    "MAX_YAML_NODES",
    "MAX_RANGE_VALUES",
    "MAX_NOISE_FLOORS",
    "MAX_SIM_POINTS",
    "MAX_SIM_SAMPLES_PER_ESTIMATE",
    "MAX_SIM_SAMPLES",
    "MAX_MC_TRIALS",
    "MAX_EXACT_FLOORS",
    "MAX_SINE_SCHEMES",
    "check_sine_schemes",
    "check_exact_floors",
    "SIM_ANGLES",
    "SIM_TRIALS",
    "SIM_MIN_ANGLES",
    "SIM_MIN_TRIALS",
    "check_simulation",
    "check_trials",
    "fit_simulation",
    "simulation_points",
]

#: a spec file is a few hundred bytes; 4 MiB holds a sweep list of ~200,000 values.
#: Bigger files are refused by size before they are parsed (read at most this + 1 byte).
MAX_SPEC_BYTES = 4 * 1024 * 1024

#: mapping/list nesting: a spec is 3 levels deep (sweep ranges 3, merge keys 4);
#: PyYAML's composer recurses per level and Python's stack ends near 330 levels.
MAX_YAML_DEPTH = 32

#: alias uses (``*name``) per document: enough for defaults shared by hand, far from
#: the nine-fold nesting of a "billion laughs" bomb.
MAX_YAML_ALIASES = 100

#: nodes of the document after alias expansion (a spec has ~50; a sweep list written out
#: one per value; longer axes are ranges): bounds the parse's time (~0.2 s) and memory
#: (~50 MB) whatever the aliases do.
MAX_YAML_NODES = 100_000

#: values of one range or list ({from, to, step | num}): a tuple of 10^6 floats is
#: ~32 MB and takes ~0.3 s to build; a sweep axis longer than that is not plottable.
MAX_RANGE_VALUES = 1_000_000

#: noise floors of one spec: solve gives one case (a table row, ~1 KB of JSON) each;
#: more is a sweep (`gyrocalc sweep` streams rows).
MAX_NOISE_FLOORS = 10_000

#: simulate: amplitudes x angles. Each point holds ~10 float64 accumulators and
#: meshgrid arrays (~100 bytes), so 10^6 points stay below 100 MB.
MAX_SIM_POINTS = 1_000_000

#: simulate holds the M samples of one estimate in its working arrays (about 25 bytes
#: per sample and channel, simulate_readout's chunk of 2^20 samples): M beyond the
#: chunk would make one estimate's arrays grow with M (8 GB at M = 10^8).
MAX_SIM_SAMPLES_PER_ESTIMATE = 2**20

#: sine demodulation: the most samples per estimate the budget models (an incoherent
#: f0/f_s holds its samples' values while their distribution is made, 8 bytes each)
MAX_SINE_SAMPLES = 2**24

#: simulate: total samples per channel, points x trials x M (the searched worst angles
#: counted). At M = 1 (the costliest per sample: an estimate per sample) the command at
#: the limit, `gyrocalc simulate configs/hrg-baseline.yaml --amplitudes 10 --angles 250
#: --trials 99000` (2.49x10^8 samples), ran 80 s on the 2-core machine shared with two
#: other jobs (53 s user, 10 s system CPU, 157 MB; /usr/bin/time): about 3 million
#: samples a second, their normal draws a third of it, and some 10 s of worst-angle
#: search. At 5x10^8 (the limit before) it ran 69-77 s, and 103 s with that load,
#: where "about 35 s" was stated: the limit is halved and the time stated as measured.
MAX_SIM_SAMPLES = 250_000_000


#: Monte Carlo trials of `gyrocalc error` (--trials, --max-trials): the sampler draws in
#: chunks of 2^19 (~9 MB) whatever the count, at about 15 million trials per second
#: (measured: 10^7 trials in 0.7 s here), so the limit is about half a minute
MAX_MC_TRIALS = 500_000_000


#: noise floors of `solve --method exact`: each is a root-finding of the exact worst case
#: (one batched search per step, not shared between floors), about a second each on the
#: 2-core machine this was measured on (20 floors 63 s, 100 floors 121 s there, loaded by
#: other jobs); 10,000 floors ran for hours. The default method takes MAX_NOISE_FLOORS.
MAX_EXACT_FLOORS = 100


def check_exact_floors(floors: int) -> None:
    """Refuse `solve --method exact` on more than :data:`MAX_EXACT_FLOORS` noise floors.

    Raises
    ------
    SpecError
        Naming the limit and the number of floors.
    """
    if floors > MAX_EXACT_FLOORS:
        raise SpecError(f"--method exact root-finds each noise floor (about a second each): at most "
                        f"{MAX_EXACT_FLOORS} noise floors (limit MAX_EXACT_FLOORS, about two minutes), got "
                        f"{floors:,}; use the default method (up to {MAX_NOISE_FLOORS:,}) or a sweep",
                        file="--method", key="noise_floor", value=floors)


def check_trials(flag: str, trials: int | None) -> None:
    """Refuse more Monte Carlo trials than :data:`MAX_MC_TRIALS`."""
    if trials is not None and trials > MAX_MC_TRIALS:
        raise SpecError(f"must be at most {MAX_MC_TRIALS:,} (limit MAX_MC_TRIALS, about half a minute), "
                        f"got {trials:,}", file=flag)


def check_simulation(*, points: int, trials: int, samples_per_estimate: int,
                     knobs: str = "--amplitudes x --angles", where=None, amplitudes: int | None = None) -> None:
    """Refuse a simulation beyond the limits, naming the limit, the knobs and the largest
    counts that fit.

    Parameters
    ----------
    points : int
        Grid points simulated (:func:`simulation_points`). [-]
    trials : int
        Estimates per point. [-]
    samples_per_estimate : int
        Samples M per estimate. [-]
    knobs : str
        The options that make ``points``, as the error names them.
    where : SourceMap, optional
        Where the spec's keys came from, to locate M.
    amplitudes : int, optional
        The amplitudes simulated: with it, the error also names the largest ``--angles``
        that fits at these trials.

    Raises
    ------
    SpecError
        When ``points``, ``samples_per_estimate`` or ``points * trials * M`` exceed
        :data:`MAX_SIM_POINTS`, :data:`MAX_SIM_SAMPLES_PER_ESTIMATE` or
        :data:`MAX_SIM_SAMPLES`.
    """
    if samples_per_estimate > MAX_SIM_SAMPLES_PER_ESTIMATE:
        file, line = where.locate(("adc", "samples_per_estimate")) if where is not None else (None, None)
        raise SpecError(f"simulate holds the samples of one estimate in memory: at most "
                        f"{MAX_SIM_SAMPLES_PER_ESTIMATE:,} (limit MAX_SIM_SAMPLES_PER_ESTIMATE), "
                        f"got {samples_per_estimate:,}", file=file, line=line, key="adc.samples_per_estimate",
                        value=samples_per_estimate)
    if points > MAX_SIM_POINTS:
        raise SpecError(f"{points:,} grid points, more than the limit of {MAX_SIM_POINTS:,} "
                        f"(MAX_SIM_POINTS); lower {knobs}", file="command line")
    total = points * trials * samples_per_estimate
    if total > MAX_SIM_SAMPLES:
        fits = []
        if (most := _largest_trials(points, samples_per_estimate)) >= 2:
            fits.append(f"--trials {most:,}")
        if amplitudes is not None and (most := _largest_angles(amplitudes, trials, samples_per_estimate)) >= 1:
            fits.append(f"--angles {most:,}")
        largest = f" (the largest that fit: {' or '.join(fits)})" if fits else ""
        raise SpecError(f"{total:.3g} samples per channel ({knobs} x --trials x adc.samples_per_estimate: "
                        f"{points:,} points x {trials:,} x {samples_per_estimate:,}), more than the limit of "
                        f"{MAX_SIM_SAMPLES:.3g} (MAX_SIM_SAMPLES, about a minute and a half); lower one of them"
                        f"{largest}", file="command line")


#: simulate's default counts of uniform angles and of trials, where they fit MAX_SIM_SAMPLES
SIM_ANGLES, SIM_TRIALS = 360, 2000

#: the least counts simulate lowers its defaults to: 36 angles (10 degrees apart, enough for
#: the columns over the angles; the verdict is at the searched worst angles, whatever the
#: uniform ones), 400 trials (the simulated RMS's standard error 1/sqrt(2 trials) = 3.5 %
#: of it, against 1.6 % at 2000)
SIM_MIN_ANGLES, SIM_MIN_TRIALS = 36, 400


def simulation_points(amplitudes: int, angles: int) -> int:
    """Grid points simulated: each amplitude at the uniform angles and at the worst angles
    searched (at A_min and A_max: two, one when there is one amplitude). [-]

    Parameters
    ----------
    amplitudes : int
        Amplitudes simulated (1 when A_min = A_max). [-]
    angles : int
        Uniform angles. [-]
    """
    return amplitudes * (angles + min(amplitudes, 2))


def _largest_trials(points: int, samples_per_estimate: int) -> int:
    """The most trials whose samples, ``points x trials x M``, stay within MAX_SIM_SAMPLES. [-]"""
    return MAX_SIM_SAMPLES // (points * samples_per_estimate)


def _largest_angles(amplitudes: int, trials: int, samples_per_estimate: int) -> int:
    """The most uniform angles that fit MAX_SIM_SAMPLES and MAX_SIM_POINTS at ``trials``
    (0 or less: none). [-]"""
    points = min(MAX_SIM_SAMPLES // (trials * samples_per_estimate), MAX_SIM_POINTS)
    return points // amplitudes - min(amplitudes, 2)


def fit_simulation(*, amplitudes: int, samples_per_estimate: int, angles: int | None = None,
                   trials: int | None = None) -> tuple[int, int]:
    """The uniform angles and the trials of a simulation: those given, and for those not
    given the defaults lowered to fit :data:`MAX_SIM_SAMPLES`.

    The rule: the defaults (:data:`SIM_ANGLES`, :data:`SIM_TRIALS`) where they fit; else
    the angles are lowered first, to the most that fit, down to :data:`SIM_MIN_ANGLES`
    (the verdict is at the searched worst angles, which the uniform ones do not move),
    then the trials, to the most that fit, down to :data:`SIM_MIN_TRIALS` (they set the
    verdict's standard error). A count given is kept (:func:`check_simulation` refuses
    it if it does not fit); where a count not given would have to go below its floor,
    the simulation is refused.

    Parameters
    ----------
    amplitudes : int
        Amplitudes simulated (1 when A_min = A_max). [-]
    samples_per_estimate : int
        Samples M per estimate (at most :data:`MAX_SIM_SAMPLES_PER_ESTIMATE`). [-]
    angles, trials : int, optional
        The counts given (``--angles``, ``--trials``); None: to be chosen. [-]

    Returns
    -------
    (angles, trials) : tuple of int

    Raises
    ------
    SpecError
        Where a count to be chosen would fall below its floor, naming the limit and the
        largest counts that fit.
    """
    m, n = samples_per_estimate, amplitudes
    if (angles is not None and trials is not None) or m > MAX_SIM_SAMPLES_PER_ESTIMATE or \
            (angles is not None and simulation_points(n, angles) > MAX_SIM_POINTS):
        # given, or refused whatever the other count (check_simulation names the limit)
        return angles or SIM_ANGLES, trials or SIM_TRIALS
    if trials is not None:  # the angles to choose
        a = min(SIM_ANGLES, _largest_angles(n, trials, m))
        if a >= SIM_MIN_ANGLES:
            return a, trials
        most = _largest_trials(simulation_points(n, SIM_MIN_ANGLES), m)
        fits = ([f"--trials {most:,} or fewer"] if most >= 2 else []) + \
            ([f"--angles {a:,} or fewer"] if a >= 1 else [])
        raise SpecError(f"--trials {trials:,} leaves room for fewer than {SIM_MIN_ANGLES} angles at M = {m:,} "
                        f"samples per estimate and {n} amplitude{'s' if n > 1 else ''} (the limit of "
                        f"{MAX_SIM_SAMPLES:.3g} samples, MAX_SIM_SAMPLES); give "
                        + (" or ".join(fits) if fits else "fewer --amplitudes"), file="command line", value=trials)
    given = angles is not None  # the trials to choose (and the angles too when not given)
    if not given:
        a = min(SIM_ANGLES, _largest_angles(n, SIM_TRIALS, m))
        if a >= SIM_MIN_ANGLES:
            return a, SIM_TRIALS
        angles = SIM_MIN_ANGLES
    most = _largest_trials(simulation_points(n, angles), m)
    if most >= SIM_MIN_TRIALS:
        return angles, min(SIM_TRIALS, most)
    counts = f"--angles {angles:,} leaves" if given else f"{SIM_MIN_ANGLES} angles leave"
    raise SpecError(f"at M = {m:,} samples per estimate and {n} amplitude{'s' if n > 1 else ''}, {counts} "
                    f"room for fewer than {SIM_MIN_TRIALS} trials (the limit of {MAX_SIM_SAMPLES:.3g} samples, "
                    "MAX_SIM_SAMPLES); "
                    + (f"give --trials {most:,} or fewer (a larger standard error)" if most >= 2 else
                       "give fewer --amplitudes" + (" or --angles" if given else "")),
                    file="command line", value=m)


#: distinct sine-demodulation schemes (samples per estimate, f0/f_s, carrier phase) whose
#: real-quantiser bound one run computes: each costs its distribution (milliseconds for a
#: rational f0/f_s, up to about 4 s at M = 2^24 for an incoherent one, measured on the
#: loaded 2-core machine) and its points' searches, so a sweep over the read-out's timing
#: stays within about an hour at worst.
MAX_SINE_SCHEMES = 1000


def check_sine_schemes(schemes: int) -> None:
    """Refuse more than :data:`MAX_SINE_SCHEMES` distinct sine-demodulation schemes.

    Parameters
    ----------
    schemes : int
        Distinct (M, f0/f_s, carrier phase) of the points to evaluate. [-]

    Raises
    ------
    SpecError
        Naming the limit and the count.
    """
    if schemes > MAX_SINE_SCHEMES:
        raise SpecError(f"the points need {schemes:,} distinct sine-demodulation schemes (samples per estimate, "
                        f"f0/f_s, carrier phase), each up to seconds of the real quantiser's bound; at most "
                        f"{MAX_SINE_SCHEMES:,} (MAX_SINE_SCHEMES): sweep fewer values of "
                        "adc.sample_rate, sensor.frequency, readout.bandwidth or readout.carrier_phase",
                        value=schemes)
