"""gyrocalc.simulation: simulate's run in the core, what `gyrocalc simulate` prints."""

import dataclasses
import json
import re
from contextlib import contextmanager
from pathlib import Path

import pytest
from click.testing import CliRunner

from gyrocalc.cli import main
from gyrocalc.errors import SpecError
from gyrocalc.report import dumps
from gyrocalc.simulation import SimulateOptions, Simulation, simulate
from gyrocalc.spec import load_spec

BASELINE = str(Path(__file__).resolve().parent.parent / "configs" / "hrg-baseline.yaml")


def test_simulate_is_what_the_command_reports_and_drives_the_progress_callback():
    spec = load_spec(BASELINE)
    totals, steps = [], []

    @contextmanager
    def progress(total):
        totals.append(total)
        yield lambda done, tot: steps.append((done, tot))

    res = simulate(spec, options=SimulateOptions(adc_bits=12, angles=4, trials=20), source=BASELINE,
                   progress=progress)
    assert isinstance(res, Simulation)
    # 2 amplitudes x (4 uniform + 2 searched worst angles) x 20 trials x M samples
    assert totals == [2 * 6 * 20 * spec.adc.samples_per_estimate]
    assert steps and steps[-1][0] == steps[-1][1]
    cli = CliRunner().invoke(main, ["simulate", BASELINE, "--adc-bits", "12", "--angles", "4", "--trials", "20",
                                    "--format", "json"], catch_exceptions=False)
    assert cli.exit_code == (1 if res.verdict == "misses" else 0), cli.output
    assert json.loads(dumps(res.as_dict(), "json")) == json.loads(cli.stdout)
    assert list(res.as_dict()) == [f.name for f in dataclasses.fields(Simulation)]
    assert res.adc_bits == 12 and len(res.amplitudes) == 2 and res.verdict in ("meets", "misses", "inconclusive")


def test_a_floor_given_that_misses_the_target_is_an_error_without_bits():
    spec = load_spec(BASELINE, ["noise_floor=-20 dB"])
    with pytest.raises(SpecError, match=r"not reachable at -20 dB.*give --adc-bits"):
        simulate(spec, options=SimulateOptions(floor_given=True, angles=4, trials=20))


def test_the_grid_is_checked_against_the_limits_before_any_work():
    spec = load_spec(BASELINE)
    with pytest.raises(SpecError, match=r"MAX_SIM_POINTS"):
        simulate(spec, options=SimulateOptions(adc_bits=16, amplitudes=1000, angles=1000, trials=2))


def test_options_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        SimulateOptions().trials = 3


def test_the_sample_limit_counts_the_searched_worst_angles_and_names_the_real_count():
    from gyrocalc.limits import MAX_SIM_SAMPLES

    spec = load_spec(BASELINE)
    m = spec.adc.samples_per_estimate
    # 2 amplitudes x 1 angle x trials is within the limit; the 2 worst angles searched at
    # A_min and A_max make 2 x 3 points, 3 times as many samples: beyond it
    trials = MAX_SIM_SAMPLES // (2 * 1 * m) // 2
    assert 2 * 1 * trials * m <= MAX_SIM_SAMPLES < 2 * 3 * trials * m
    with pytest.raises(SpecError, match=re.escape(f"{2 * 3 * trials * m:.3g} samples per channel") + ".*: "
                       + re.escape(f"6 points x {trials:,} x {m:,}), more than the limit") + ".*MAX_SIM_SAMPLES"):
        simulate(spec, options=SimulateOptions(adc_bits=16, amplitudes=2, angles=1, trials=trials))
    # one amplitude (A_min = A_max): one searched worst angle, 1 x (angles + 1) points
    one = load_spec(BASELINE, ["amplitude.max=200 mV", "amplitude.min=200 mV"])
    trials = MAX_SIM_SAMPLES // (1 * 2 * m) + 1
    with pytest.raises(SpecError, match=r": 2 points x "):
        simulate(one, options=SimulateOptions(adc_bits=16, amplitudes=2, angles=1, trials=trials))
