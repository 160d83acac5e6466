"""gyrocalc.simulation: simulate's run in the core, what `gyrocalc simulate` prints."""

import dataclasses
import json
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
    assert cli.exit_code == 0, cli.output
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
