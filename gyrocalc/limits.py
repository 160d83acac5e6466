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
    "check_simulation",
    "check_trials",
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
                     knobs: str = "--amplitudes x --angles", where=None) -> None:
    """Refuse a simulation beyond the limits, naming the limit and the knobs.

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
        raise SpecError(f"{total:.3g} samples per channel ({knobs} x --trials x adc.samples_per_estimate: "
                        f"{points:,} points x {trials:,} x {samples_per_estimate:,}), more than the limit of "
                        f"{MAX_SIM_SAMPLES:.3g} (MAX_SIM_SAMPLES, about a minute and a half); lower one of them",
                        file="command line")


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
