"""``gyrocalc simulate``'s run: the read-out chain simulated against its exact prediction.

The chain is chosen as ``gyrocalc solve`` would build it (or as a design file states
it), the worst angle of each amplitude is found by the exact quantiser model, the
samples are simulated (carriers, noise, N-bit quantiser, coherent demodulation, atan2,
:func:`gyrocalc.readout.simulate_readout`), and the simulated RMS error is compared with
the prediction angle by angle and with the target:

    options -> limits -> bits and noise floor -> chain -> worst angles -> samples
            -> prediction -> rows per amplitude -> verdict

Pure: no printing; a progress callback is the caller's, :mod:`gyrocalc.report` formats
the :class:`Simulation`.
"""

from __future__ import annotations

import math
from contextlib import nullcontext
from dataclasses import dataclass, fields

import numpy as np

__all__ = ["SimulateOptions", "Simulation", "simulate", "fit_counts", "counts_note"]


@dataclass(frozen=True)
class SimulateOptions:
    """What to simulate beside the spec.

    Attributes
    ----------
    adc_bits : int or None
        ADC bits; None: a design's bits, else what ``solve`` requires.
    floor_given : bool
        The spec's first noise floor was given for the run (``--noise-floor``): it is
        simulated, and the target missed there is an error; otherwise the spec's first
        floor that meets the target.
    angles : int or None
        Electrical angles over the full circle, uniform; None: chosen by
        :func:`fit_counts` (360 where it fits the sample limit).
    amplitudes : int
        Amplitudes from A_min to A_max, log-spaced.
    trials : int or None
        Independent estimates per (amplitude, angle); None: chosen by
        :func:`fit_counts` (2000 where it fits the sample limit).
    seed : int
        Seed of the simulation's noise.
    """

    adc_bits: int | None = None
    floor_given: bool = False
    angles: int | None = None
    amplitudes: int = 2
    trials: int | None = None
    seed: int = 0


@dataclass(frozen=True)
class Simulation:
    """A simulation against its prediction; :meth:`as_dict` is what ``gyrocalc simulate`` reports.

    Attributes
    ----------
    source : str
        The spec's name.
    adc_bits : int
        ADC bits simulated.
    noise_floor_db : float
        Noise floor simulated. [dB re the spec's reference]
    noise_v : float
        Input-referred noise per estimate at the ADC. [V rms]
    lsb_v : float
        The ADC step 2 FS / 2^(N - loss). [V]
    quantisation_noise_v : float
        The step's noise per estimate, LSB sqrt(G / 12) with the noise gain G. [V rms]
    noise_per_sample_lsb : float
        Noise per sample over the step (>= 0.5: dithered). [LSB]
    demodulation : str
        The read-out timing's scheme.
    samples_per_estimate : int
        Samples M per envelope estimate.
    adc_noise_v : float
        The ADC's own noise per sample. [V rms]
    systematics : tuple of str
        The design's systematic terms injected.
    dithered : bool
        Whether the noise per sample dithers the quantiser.
    angles, trials, seed : int
        The grid and the seed (:class:`SimulateOptions`).
    target_angle_error_rad : float
        The electrical target. [rad]
    target_level : str
        Its level, as written.
    achieved_angle_error_rad, achieved_se_rad : float
        k times the worst simulated RMS and its standard error. [rad]
    verdict : str
        ``meets``, ``misses`` or ``inconclusive`` (2 standard errors from the target).
    clipped_fraction : float
        Fraction of the samples clipped at full scale.
    amplitudes : tuple of dict
        One row per amplitude: worst angle, simulated and predicted RMS, agreement.
    warnings : tuple of str
        What the caller should say (clipping).
    noise_target : str or None
        The noise target given (``allan_deviation``, ``angle_random_walk``, ...), or None.
    noise_target_value, noise_target_unit : float or None, str or None
        The noise target in its own unit, in its frame (``noise_target_frame``:
        ``rotation`` or ``electrical``).
    achieved_noise_value, achieved_noise_se_value : float or None
        The simulated worst-case white angle noise (the injected systematic terms' static
        error taken out: it does not enter a noise target) as the target's figure, and
        its standard error, in ``noise_target_unit``.
    noise_verdict, accuracy_verdict : str or None
        The verdict on each target given; ``verdict`` is ``misses`` where one misses,
        ``meets`` where all meet, else ``inconclusive``.
    """

    source: str
    adc_bits: int
    noise_floor_db: float
    noise_v: float
    lsb_v: float
    quantisation_noise_v: float
    noise_per_sample_lsb: float
    demodulation: str
    samples_per_estimate: int
    adc_noise_v: float
    systematics: tuple
    dithered: bool
    angles: int
    trials: int
    seed: int
    target_angle_error_rad: float
    target_level: str
    achieved_angle_error_rad: float
    achieved_se_rad: float
    verdict: str
    clipped_fraction: float
    amplitudes: tuple
    warnings: tuple
    noise_target: str | None = None
    noise_target_value: float | None = None
    noise_target_unit: str | None = None
    achieved_noise_value: float | None = None
    achieved_noise_se_value: float | None = None
    noise_verdict: str | None = None
    accuracy_verdict: str | None = None
    noise_target_frame: str | None = None

    def as_dict(self) -> dict:
        """The JSON/YAML mapping (sequences as lists), in the order of the fields."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v for f in fields(self)}


@dataclass(frozen=True)
class _Chain:
    """The read-out chain simulated: the noise, the converter, the timing and the design's terms."""

    noise_floor_db: float
    noise_v: float
    adc_bits: int
    adc_noise_v: float
    quantisation_noise_v: float
    timing: object
    phases: object      # the sample phases of the timing (gyrocalc.stages.demodulator)
    kwargs: dict        # the chain's keywords of simulate_readout and angle_error_quantised
    units: tuple = ()   # the design's systematic terms (gyrocalc.contributors)
    injected: object = None  # the same, as the simulator injects them (gyrocalc.readout.Systematics)

    @property
    def lsb_v(self) -> float:
        """The ADC step 2 FS / 2^(N - loss). [V]"""
        k = self.kwargs
        return 2 * k["full_scale_v"] / 2 ** (self.adc_bits - k["enob_loss"])

    @property
    def noise_per_sample_v(self) -> float:
        """The noise of one sample, analog (n^2 / G) and the ADC's own. [V rms]"""
        n, adc_noise = self.noise_v, self.adc_noise_v
        return math.sqrt(n * n / self.timing.noise_gain + adc_noise * adc_noise)


@dataclass(frozen=True)
class _Grid:
    """The simulated grid: amplitudes at the ADC, the uniform angles then the searched worst ones."""

    amplitudes_v: np.ndarray
    angles_rad: np.ndarray
    uniform: int        # the first ``uniform`` angles are the uniform ones
    searched: list      # the amplitudes (indices) whose worst angle was searched
    worst: dict         # index -> (worst angle [rad], its RMS [rad], the bound [rad])


def simulate(spec, design=None, options: SimulateOptions = SimulateOptions(), *, source: str = "",
             where=None, progress=None) -> Simulation:
    """Simulate the read-out of ``spec`` (or of its ``design``) and compare it with the prediction.

    Parameters
    ----------
    spec : Spec
        The validated spec.
    design : Design, optional
        A design block (:func:`gyrocalc.checks.design_from_document`): its bits, noise
        and systematic terms are simulated.
    options : SimulateOptions
        Bits, grid, trials, seed.
    source : str
        The spec's name, as reported.
    where : SourceMap, optional
        Where the spec's keys came from, for the errors.
    progress : callable, optional
        ``progress(total)`` gives a context manager whose value is None or a
        ``step(done, total)`` callback of the simulation; ``total`` is the samples to
        draw (amplitudes x angles x trials x M).

    Returns
    -------
    Simulation

    Raises
    ------
    SpecError
        A grid beyond the limits, a converter that cannot carry the bits, or a target
        that no noise floor reaches (without ``options.adc_bits``).
    """
    adc_bits = design.adc_bits if options.adc_bits is None and design is not None else options.adc_bits
    options = fit_counts(spec, options)
    _check_limits(spec, options, adc_bits, where)
    nf, adc_bits = _bits_and_floor(spec, adc_bits, options.floor_given)
    ch = _chain(spec, design, adc_bits, nf)
    grid = _worst_angles(ch, _amplitudes(spec, options.amplitudes), options.angles)
    res = _samples(ch, grid, options, progress)
    pred = _predicted(ch, grid.amplitudes_v[:, None], grid.angles_rad[None, :])
    rows = _rows(grid, res, pred, spec.front_end.gain)
    return _result(spec, ch, rows, res, source=source, options=options, grid=grid)


def _check_limits(spec, options: SimulateOptions, adc_bits, where) -> None:
    """Refuse a grid beyond the limits and bits the converter cannot carry."""
    from .limits import check_simulation, simulation_points
    from .sanity import check_adc_snr, check_enob_loss

    # the simulated grid: each amplitude at the uniform angles plus the worst angles searched
    # at A_min and A_max (one when the amplitudes are one), all counted against the limits
    n_amps = _amplitude_count(spec, options)
    check_simulation(points=simulation_points(n_amps, options.angles), trials=options.trials,
                     samples_per_estimate=spec.adc.samples_per_estimate, where=where,
                     knobs="--amplitudes x (--angles + the searched worst angles)", amplitudes=n_amps)
    if adc_bits is not None:
        check_enob_loss(spec.adc.enob_loss, adc_bits, file="--adc-bits", key="")
        check_adc_snr(spec, adc_bits, file="--adc-bits", bits_key="--adc-bits", where=where)


def _amplitude_count(spec, options: SimulateOptions) -> int:
    """The amplitudes simulated: ``options.amplitudes``, one when A_min = A_max. [-]"""
    return 1 if spec.amplitude.min == spec.amplitude.max else options.amplitudes


def fit_counts(spec, options: SimulateOptions) -> SimulateOptions:
    """``options`` with the angles and trials not given chosen to fit the sample limit.

    The rule (:func:`gyrocalc.limits.fit_simulation`): 360 angles and 2000 trials where
    they fit :data:`~gyrocalc.limits.MAX_SIM_SAMPLES` at the spec's samples per estimate
    M; else fewer angles first, down to 36 (the verdict is at the searched worst angles,
    which the uniform ones do not move), then fewer trials, down to 400 (they set the
    verdict's standard error, 1/sqrt(2 trials) of the simulated RMS). A count given is
    kept.

    Parameters
    ----------
    spec : Spec
        The validated spec (its amplitudes and M).
    options : SimulateOptions
        The options; ``angles`` or ``trials`` None: to be chosen.

    Returns
    -------
    SimulateOptions
        The same with both counts set.

    Raises
    ------
    SpecError
        Where a count to be chosen would fall below its floor.
    """
    from dataclasses import replace

    from .limits import fit_simulation

    angles, trials = fit_simulation(amplitudes=_amplitude_count(spec, options),
                                    samples_per_estimate=spec.adc.samples_per_estimate,
                                    angles=options.angles, trials=options.trials)
    return replace(options, angles=angles, trials=trials)


def counts_note(spec, options: SimulateOptions, fitted: SimulateOptions) -> str | None:
    """What :func:`fit_counts` chose, where it is not the defaults; None otherwise.

    Parameters
    ----------
    spec : Spec
        The validated spec.
    options, fitted : SimulateOptions
        The options as given and as :func:`fit_counts` returned them.

    Returns
    -------
    str or None
        e.g. ``63 angles x 2000 trials to fit the 2.5e8-sample limit at M = 960
        (--angles, --trials to choose)``.
    """
    from .limits import MAX_SIM_SAMPLES, SIM_ANGLES, SIM_TRIALS

    lowered = ((options.angles is None and fitted.angles != SIM_ANGLES)
               or (options.trials is None and fitted.trials != SIM_TRIALS))
    if not lowered:
        return None
    limit = f"{MAX_SIM_SAMPLES:.2g}".replace("e+0", "e").replace("e+", "e")
    return (f"{fitted.angles} angles x {fitted.trials} trials to fit the {limit}-sample limit "
            f"at M = {spec.adc.samples_per_estimate:,} (--angles, --trials to choose)")


def _bits_and_floor(spec, adc_bits, floor_given: bool):
    """The noise floor [dB] and ADC bits to simulate: the bits `solve` asks for unless given;
    without ``floor_given``, at the spec's first reachable floor."""
    from .budget import solve as solve_spec

    nf = spec.noise_floor[0]
    if adc_bits is None:
        cases = solve_spec(spec).cases
        case = next((c for c in cases if c.feasible), None) if not floor_given else cases[0]
        if case is None or not case.feasible:
            from .errors import SpecError
            from .report import floor_needed

            where = f"at {nf:g} dB" if floor_given else "at any of the spec's noise floors"
            raise SpecError(f"the target is not reachable {where}: "
                            f"{floor_needed(cases[0], 'dB', spec.front_end.noise_density is not None)}; "
                            "give --adc-bits to simulate anyway", file="--adc-bits")
        nf, adc_bits = case.noise_floor_db, case.adc_bits
    return nf, adc_bits


def _amplitudes(spec, count: int) -> np.ndarray:
    """``count`` amplitudes at the ADC, log-spaced from A_min to A_max (one when they are equal). [V]"""
    g = spec.front_end.gain
    amps = g * np.geomspace(spec.amplitude.min, spec.amplitude.max, count)
    if spec.amplitude.min == spec.amplitude.max:
        amps = amps[:1]
    return amps


def _chain(spec, design, adc_bits: int, nf: float) -> _Chain:
    """The chain at ``adc_bits`` and noise floor ``nf`` [dB], or the design's noise."""
    if design is not None:
        # the design's noise (noise_floor or noise_density) exactly as `check` takes it
        from .checks import design_noise_v

        n = design_noise_v(spec, design)
        nf = 20.0 * math.log10(n / spec.reference_v) if n > 0 else -math.inf
    else:
        n = spec.reference_v * 10.0 ** (nf / 20.0)
    fs, loss, m = spec.full_scale_v, spec.adc.enob_loss, spec.adc.samples_per_estimate
    c, r = spec.channel_noise_ratio, spec.correlation
    timing = spec.timing
    phases = timing.phases()
    gain_n = timing.noise_gain
    from .point import resolve
    from .stages.converter import adc_sample_noise

    cv = resolve(spec).converter
    adc_noise = float(np.nan_to_num(adc_sample_noise(adc_bits, fs, loss, adc_noise_v=cv.noise_v,
                                                     adc_noise_lsb=cv.noise_lsb, adc_snr_db=cv.snr_db)))
    q = float(2 * fs / 2 ** (adc_bits - loss) * math.sqrt(gain_n / 12.0))
    chain = dict(noise_v=n, correlation=r, channel_noise_ratio=c, adc_bits=adc_bits, full_scale_v=fs,
                 enob_loss=loss, samples_per_estimate=m, phases=None if timing.scheme == "crest" else phases,
                 adc_noise_v=adc_noise)
    units, injected = (), None
    if design is not None:
        from .systematics import design_units, injected as injected_terms

        units = design_units(spec, design)
        injected = injected_terms(spec, design, units)
    return _Chain(nf, n, adc_bits, adc_noise, q, timing, phases, chain, units, injected)


def _predicted(ch: _Chain, a, alpha):
    """The exact prediction of the RMS error at amplitudes ``a`` [V] and angles ``alpha``
    [rad], with the design's systematic terms when it has them. [rad]"""
    from .quantiser import angle_error_quantised

    e = angle_error_quantised(a, alpha, **ch.kwargs)
    if not ch.units:
        return e.rms_rad
    # the systematic terms move the worst angle: the combined prediction decides
    from .contributors import combined_error, combined_variance

    d = e.mean_rad + combined_error(ch.units, alpha, a)
    return np.sqrt(d * d + e.std_rad ** 2 + combined_variance(ch.units, alpha, a))


def _worst_angles(ch: _Chain, amps: np.ndarray, angles: int) -> _Grid:
    """The grid: ``angles`` uniform angles and the worst angles of A_min and A_max.

    The worst angle of each amplitude, from the exact model: chosen without the
    simulation's own noise, so the simulated RMS there is an unbiased estimate of it
    (searched at A_min and A_max, about a second each; amplitudes in between use the
    worst of the uniform angles by the prediction).
    """
    from .quantiser import Readout, scan_worst_angle, search_worst_angle, worst_case, worst_index

    chain, timing, phases = ch.kwargs, ch.timing, ch.phases
    n, r, c, adc_bits = chain["noise_v"], chain["correlation"], chain["channel_noise_ratio"], ch.adc_bits
    fs, loss, m, adc_noise = chain["full_scale_v"], chain["enob_loss"], chain["samples_per_estimate"], ch.adc_noise_v
    searched = sorted({0, amps.size - 1})
    if timing.scheme == "crest" and adc_noise == 0.0:
        crest_kw = {k: v for k, v in chain.items() if k not in ("phases", "adc_noise_v")}
        worst = {i: search_worst_angle(float(amps[i]), **crest_kw) for i in searched}
    else:
        worst = {}
        for i in searched:
            alpha_w, rms_w = scan_worst_angle(float(amps[i]), phases=phases, adc_bits=adc_bits, full_scale_v=fs,
                                              enob_loss=loss, noise_v=n, correlation=r, channel_noise_ratio=c,
                                              adc_noise_v=adc_noise)
            bound = float(worst_case(Readout(amps[i], amps[i], n, r, c, adc_bits, fs, loss, m, adc_noise,
                                             timing.frequency_ratio, timing.carrier_phase_rad)))
            worst[i] = (alpha_w, rms_w, bound)
    if ch.units:
        from .contributors import combined_error

        dense = np.linspace(0.0, 2.0 * math.pi, 2048, endpoint=False)
        for i in searched:
            cand = np.append(dense, worst[i][0])
            p_i = _predicted(ch, float(amps[i]), cand)
            j = worst_index(cand, p_i)
            sys_max = float(np.max(np.abs(combined_error(ch.units, dense, float(amps[i])))))
            worst[i] = (float(cand[j]), float(p_i[j]), worst[i][2] + sys_max)
    grid = np.concatenate([np.linspace(0.0, 2.0 * math.pi, angles, endpoint=False),
                           [worst[i][0] for i in searched]])
    return _Grid(amps, grid, angles, searched, worst)


def _samples(ch: _Chain, grid: _Grid, options: SimulateOptions, progress):
    """The simulation of the chain over the grid (:func:`gyrocalc.readout.simulate_readout`)."""
    from .readout import simulate_readout

    amps, angles = grid.amplitudes_v, grid.angles_rad
    total = amps.size * angles.size * options.trials * ch.kwargs["samples_per_estimate"]
    with progress(total) if progress is not None else nullcontext() as step:
        return simulate_readout(amps, angles, trials=options.trials, seed=options.seed, progress=step,
                                systematics=ch.injected, **ch.kwargs)


def _rows(grid: _Grid, res, pred, gain: float) -> list:
    """One row per amplitude: its worst angle, simulated against predicted, the agreement."""
    from .quantiser import worst_index

    # agreement angle by angle: the simulated RMS against the prediction in standard errors
    # of the simulation, at the angles where its trials show a spread (where every trial
    # gave the same estimate, code flips are rarer than 1/trials and the simulation has
    # no standard error to judge by)
    seen = res.rms_se_rad > 1e-6 * res.rms_rad
    z_all = np.where(seen, (res.rms_rad - pred) / np.where(seen, res.rms_se_rad, 1.0), 0.0)
    angles, worst, uni = grid.uniform, grid.worst, slice(0, grid.uniform)
    rows = []
    for i, a in enumerate(grid.amplitudes_v):
        # this amplitude's worst angle: the searched one, else the worst uniform angle
        j = angles + grid.searched.index(i) if i in worst else worst_index(grid.angles_rad[:angles],
                                                                           pred[i, :angles])
        z = z_all[i]
        rows.append({
            "amplitude_v": float(a / gain),
            "amplitude_adc_v": float(a),
            "worst_angle_rad": float(grid.angles_rad[j]),
            "worst_rms_rad": float(res.rms_rad[i, j]),
            "worst_rms_se_rad": float(res.rms_se_rad[i, j]),
            "predicted_worst_rad": float(pred[i, j]),
            "bound_rad": float(worst[i][2]) if i in worst else None,
            "rms_over_angles_rad": float(np.sqrt(np.mean(res.rms_rad[i, uni] ** 2))),
            "predicted_rms_over_angles_rad": float(np.sqrt(np.mean(pred[i, uni] ** 2))),
            "max_abs_z": float(np.max(np.abs(z))),
            "angles_compared": int(np.count_nonzero(seen[i])),
            "within_3_se": float(np.mean(np.abs(z[seen[i]]) <= 3.0)) if seen[i].any() else None,
            "mean_spread_over_angles_rad": float(res.mean_rad[i, uni].std()),
            "std_over_trials_rad": float(np.sqrt(np.mean(res.std_rad[i, uni] ** 2))),
        })
    return rows


def _verdict(achieved: float, se: float, target: float) -> str:
    """``meets`` or ``misses`` the target [rad] by more than 2 standard errors, else ``inconclusive``."""
    if achieved + 2 * se <= target:
        return "meets"
    if achieved - 2 * se > target:
        return "misses"
    return "inconclusive"


def _noise_only(ch: _Chain, rows: list, res, grid: _Grid) -> tuple:
    """The simulated worst case of the noise alone and its standard error (k = 1). [rad]

    Without injected systematic terms: the rows' worst RMS. With them: the RMS over the
    trials with the terms' static error (first order, :mod:`gyrocalc.contributors`) taken
    out of the mean (a static angle error does not enter a noise target), worst over
    every simulated amplitude and angle (the grid's worst angles were searched for the
    total error, so every angle is looked at).
    """
    from .contributors import combined_error

    static = [u for u in ch.units if u.kind != "random"]
    if not static:
        top = max(rows, key=lambda row: row["worst_rms_rad"])
        return top["worst_rms_rad"], top["worst_rms_se_rad"]
    d = res.mean_rad - combined_error(static, grid.angles_rad[None, :], grid.amplitudes_v[:, None])
    rms = np.sqrt(d * d + res.std_rad ** 2)
    i, j = np.unravel_index(int(np.argmax(rms)), rms.shape)
    return float(rms[i, j]), float(res.rms_se_rad[i, j])


def _noise_figures(spec, sigma_el: float, se_el: float) -> tuple:
    """The noise target, the simulated noise as its figure and the standard error, in its unit."""
    from .gyro import TARGET_FIGURES, gyro_figures

    t = spec.target
    fe = spec.timing.estimate_rate_hz
    tau_min = t.tau_min_s
    tau = t.allan_deviation.tau if t.allan_deviation is not None else tau_min
    if math.isfinite(fe):
        tau, tau_min = max(tau, 1.0 / fe), max(tau_min, 1.0 / fe)
    field_name, unit, per = TARGET_FIGURES[t.noise_kind]
    kw = dict(estimate_rate_hz=fe, tau_s=tau, frame=t.angle, mode_number=spec.sensor.mode_number,
              angular_gain=spec.sensor.angular_gain, tau_min_s=tau_min)

    def fig(x):
        return float(getattr(gyro_figures(x, **kw), field_name)) / per if x > 0 else 0.0

    return fig(spec.noise_target_electrical_rad), fig(sigma_el), fig(se_el), unit


def _result(spec, ch: _Chain, rows: list, res, *, source: str, options: SimulateOptions, grid: _Grid) -> Simulation:
    """The :class:`Simulation`: the chain, the rows and the verdict on each target given."""
    k = spec.target.level.k
    top = max(rows, key=lambda row: row["worst_rms_rad"])
    achieved, se = k * top["worst_rms_rad"], k * top["worst_rms_se_rad"]
    target = spec.target_electrical_rad
    warnings = []
    if res.clipped_fraction > 0:
        warnings.append(f"{100 * res.clipped_fraction:.3g} % of the samples clipped at full scale")
    step, per_sample = ch.lsb_v, ch.noise_per_sample_v
    noise = dict(noise_target=spec.target.noise_kind)
    verdicts = []
    if spec.target.accuracy:
        noise["accuracy_verdict"] = _verdict(achieved, se, target)
        verdicts.append(noise["accuracy_verdict"])
    if spec.target.noise_kind is not None:
        limit, value, value_se, unit = _noise_figures(spec, *_noise_only(ch, rows, res, grid))
        noise.update(noise_target_value=limit, noise_target_unit=unit, achieved_noise_value=value,
                     achieved_noise_se_value=value_se, noise_verdict=_verdict(value, value_se, limit),
                     noise_target_frame=spec.target.angle)
        verdicts.append(noise["noise_verdict"])
    verdict = ("misses" if "misses" in verdicts else "meets" if all(v == "meets" for v in verdicts)
               else "inconclusive")
    return Simulation(
        source=source, adc_bits=int(ch.adc_bits), noise_floor_db=ch.noise_floor_db, noise_v=ch.noise_v,
        lsb_v=step, quantisation_noise_v=ch.quantisation_noise_v, noise_per_sample_lsb=per_sample / step,
        demodulation=ch.timing.scheme, samples_per_estimate=int(ch.kwargs["samples_per_estimate"]),
        adc_noise_v=ch.adc_noise_v, systematics=tuple(u.name for u in ch.units),
        dithered=bool(per_sample >= 0.5 * step), angles=options.angles, trials=options.trials,
        seed=options.seed, target_angle_error_rad=target, target_level=spec.target.level.text,
        achieved_angle_error_rad=achieved, achieved_se_rad=se, verdict=verdict,
        clipped_fraction=float(res.clipped_fraction), amplitudes=tuple(rows), warnings=tuple(warnings), **noise)
