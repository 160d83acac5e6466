"""simulate's angles and trials: the defaults where they fit the sample limit, else fewer
angles first (down to 36), then fewer trials (down to 400), said in a note; counts given
are kept, and refused with the largest that fit when they do not.

The samples counted: amplitudes x (uniform angles + the worst angles searched, two, or
one for one amplitude) x trials x M <= MAX_SIM_SAMPLES = 2.5e8. The hand numbers below
are this inequality solved for one count.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from gyrocalc import limits
from gyrocalc.cli import main
from gyrocalc.errors import SpecError
from gyrocalc.limits import (MAX_SIM_SAMPLES, SIM_ANGLES, SIM_MIN_ANGLES, SIM_MIN_TRIALS, SIM_TRIALS,
                             check_simulation, fit_simulation, simulation_points)
from gyrocalc.simulation import SimulateOptions, counts_note, fit_counts
from gyrocalc.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
BASELINE = str(ROOT / "configs" / "hrg-baseline.yaml")       # M = 1
DATASHEET = str(ROOT / "configs" / "hrg-datasheet.yaml")     # M = 960 (192 kSPS, 200 estimates/s)


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_the_defaults_and_floors():
    assert (SIM_ANGLES, SIM_TRIALS, SIM_MIN_ANGLES, SIM_MIN_TRIALS) == (360, 2000, 36, 400)
    assert MAX_SIM_SAMPLES == 250_000_000


def test_points_counted_as_the_limit_counts_them():
    assert simulation_points(2, 360) == 2 * 362     # A_min and A_max, each with its searched worst angle
    assert simulation_points(5, 360) == 5 * 362     # the amplitudes between use the uniform angles' worst
    assert simulation_points(1, 360) == 361         # A_min = A_max: one worst angle


@pytest.mark.parametrize("m, amplitudes, counts", [
    # 2 x 362 x 2000 x 172 = 2.491e8 fits: the defaults
    (1, 2, (360, 2000)), (172, 2, (360, 2000)),
    # M = 173: 2 x 362 x 2000 x 173 = 2.505e8 does not; 2.5e8 // (2000 x 173) = 722 points = 2 x (359 + 2)
    (173, 2, (359, 2000)),
    # M = 960 (the datasheet read-out): 2.5e8 // (2000 x 960) = 130 points = 2 x (63 + 2);
    # 2 x 65 x 2000 x 960 = 2.496e8, and 64 angles 2.534e8
    (960, 2, (63, 2000)),
    # one amplitude at M = 960: 130 points = 129 + 1
    (960, 1, (129, 2000)),
    # M = 5000: 2000 trials leave 25 points, 10 angles: the angles stop at 36 (76 points) and
    # the trials are 2.5e8 // (76 x 5000) = 657 (76 x 657 x 5000 = 2.4966e8; 658: 2.5004e8)
    (5000, 2, (36, 657)),
    # M = 8223: 2.5e8 // (76 x 8223) = 400, the floor
    (8223, 2, (36, 400)),
])
def test_counts_chosen(m, amplitudes, counts):
    assert fit_simulation(amplitudes=amplitudes, samples_per_estimate=m) == counts


@pytest.mark.parametrize("m", [1, 50, 172, 173, 200, 500, 960, 1000, 2047, 3000, 5000, 7000, 8223])
@pytest.mark.parametrize("amplitudes", [1, 2, 3, 10])
def test_chosen_counts_fit_and_are_the_most_that_fit(m, amplitudes):
    try:
        angles, trials = fit_simulation(amplitudes=amplitudes, samples_per_estimate=m)
    except SpecError:  # refused only where even the floors do not fit
        assert simulation_points(amplitudes, SIM_MIN_ANGLES) * SIM_MIN_TRIALS * m > MAX_SIM_SAMPLES
        return
    total = simulation_points(amplitudes, angles) * trials * m
    assert total <= MAX_SIM_SAMPLES
    check_simulation(points=simulation_points(amplitudes, angles), trials=trials, samples_per_estimate=m)
    assert SIM_MIN_ANGLES <= angles <= SIM_ANGLES and SIM_MIN_TRIALS <= trials <= SIM_TRIALS
    if angles < SIM_ANGLES:   # lowered: one more angle would not fit
        assert simulation_points(amplitudes, angles + 1) * trials * m > MAX_SIM_SAMPLES
    if trials < SIM_TRIALS:   # lowered only at the angles' floor, and one more would not fit
        assert angles == SIM_MIN_ANGLES
        assert simulation_points(amplitudes, angles) * (trials + 1) * m > MAX_SIM_SAMPLES


def test_counts_given_are_kept():
    assert fit_simulation(amplitudes=2, samples_per_estimate=960, angles=8, trials=200) == (8, 200)
    # one given: the other chosen at it (2.5e8 // (500 x 960) = 520 points = 2 x (258 + 2))
    assert fit_simulation(amplitudes=2, samples_per_estimate=960, trials=500) == (258, 500)
    # 2.5e8 // (2 x 12 x 960) = 10850 trials, at most the default 2000
    assert fit_simulation(amplitudes=2, samples_per_estimate=960, angles=10) == (10, 2000)
    # 2.5e8 // (2 x 102 x 960) = 1276
    assert fit_simulation(amplitudes=2, samples_per_estimate=960, angles=100) == (100, 1276)
    # beyond the limit: kept, for check_simulation to refuse with the largest that fit
    assert fit_simulation(amplitudes=2, samples_per_estimate=960, angles=360, trials=2000) == (360, 2000)
    # angles beyond MAX_SIM_POINTS: that limit's error, whatever the trials
    assert fit_simulation(amplitudes=1000, samples_per_estimate=1, angles=100_000) == (100_000, 2000)


def test_below_the_floors_is_refused_with_the_largest_counts():
    # M = 10^4: 36 angles leave 2.5e8 // (76 x 10^4) = 328 trials, below 400
    with pytest.raises(SpecError, match=re.escape("36 angles leave room for fewer than 400 trials")
                       + ".*MAX_SIM_SAMPLES.*" + re.escape("give --trials 328 or fewer")):
        fit_simulation(amplitudes=2, samples_per_estimate=10_000)
    # --trials 2000 at M = 5000: 10 angles fit, below 36; 36 angles take 657 trials
    with pytest.raises(SpecError, match=re.escape("--trials 2,000 leaves room for fewer than 36 angles")
                       + ".*" + re.escape("give --trials 657 or fewer or --angles 10 or fewer")):
        fit_simulation(amplitudes=2, samples_per_estimate=5000, trials=2000)
    # --angles 360 at M = 2000: 2.5e8 // (724 x 2000) = 172 trials
    with pytest.raises(SpecError, match=re.escape("--angles 360 leaves room for fewer than 400 trials")
                       + ".*" + re.escape("give --trials 172 or fewer")):
        fit_simulation(amplitudes=2, samples_per_estimate=2000, angles=360)
    # at M = 2^20 not even 2 trials fit 1000 amplitudes at 36 angles
    with pytest.raises(SpecError, match="give fewer --amplitudes$"):
        fit_simulation(amplitudes=1000, samples_per_estimate=2**20)


def test_counts_given_beyond_the_limit_name_the_largest_that_fit():
    # M = 960, 360 angles x 3000 trials: 724 points take at most 2.5e8 // (724 x 960) = 359
    # trials; 3000 trials take 2.5e8 // (3000 x 960) = 86 points = 2 x (41 + 2) angles
    with pytest.raises(SpecError, match=re.escape("more than the limit of 2.5e+08 (MAX_SIM_SAMPLES")
                       + ".*" + re.escape("lower one of them (the largest that fit: --trials 359 or --angles 41)")):
        check_simulation(points=simulation_points(2, 360), trials=3000, samples_per_estimate=960, amplitudes=2)


def test_the_datasheet_read_out_is_simulated_with_the_counts_that_fit():
    spec = load_spec(DATASHEET)
    assert spec.adc.samples_per_estimate == 960
    given = SimulateOptions()
    fitted = fit_counts(spec, given)
    assert (fitted.angles, fitted.trials) == (63, 2000)
    assert counts_note(spec, given, fitted) == \
        "63 angles x 2000 trials to fit the 2.5e8-sample limit at M = 960 (--angles, --trials to choose)"
    # counts given: none chosen, no note
    given = SimulateOptions(angles=8, trials=200)
    assert fit_counts(spec, given) == given and counts_note(spec, given, given) is None


def test_no_note_where_the_defaults_fit():
    spec = load_spec(BASELINE)
    fitted = fit_counts(spec, SimulateOptions())
    assert (fitted.angles, fitted.trials) == (360, 2000)
    assert counts_note(spec, SimulateOptions(), fitted) is None


def test_the_command_says_what_it_chose_and_reports_it(monkeypatch):
    # a limit of 5e4 samples at M = 1: 2000 trials leave 25 points (10 angles): 36 angles,
    # and 5e4 // 76 = 657 trials
    monkeypatch.setattr(limits, "MAX_SIM_SAMPLES", 50_000)
    # (12 bits at -70 dB against 1 deg: met, exit 0; the noise dithers: a quick worst-angle search)
    args = ["simulate", BASELINE, "--adc-bits", "12", "--noise-floor", "-70 dB", "--target", "1 deg"]
    r = run(*args)
    assert r.exit_code == 0, r.stderr
    assert r.stderr == "note: 36 angles x 657 trials to fit the 5e4-sample limit at M = 1 " \
                       "(--angles, --trials to choose)\n"
    assert "; 36 angles + the worst x 657 trials, seed 0" in r.stdout.splitlines()[1]
    data = json.loads(run(*args, "--format", "json").stdout)
    assert (data["angles"], data["trials"]) == (36, 657)
    # the same as given explicitly, without the note
    same = run(*args, "--angles", "36", "--trials", "657")
    assert same.stdout == r.stdout and same.stderr == ""


def test_the_command_refuses_counts_given_that_do_not_fit(monkeypatch):
    import gyrocalc.readout as readout

    def no_work(*a, **k):
        raise AssertionError("the simulation started")

    monkeypatch.setattr(readout, "simulate_readout", no_work)
    monkeypatch.setattr(limits, "MAX_SIM_SAMPLES", 50_000)
    r = run("simulate", BASELINE, "--adc-bits", "12", "--noise-floor", "-70 dB", "--trials", "2000")
    assert r.exit_code == 2
    # 36 angles: 5e4 // 76 = 657 trials; 2000 trials: 25 points, 10 angles
    assert r.stderr == ("error: command line: --trials 2,000 leaves room for fewer than 36 angles at M = 1 samples "
                        "per estimate and 2 amplitudes (the limit of 5e+04 samples, MAX_SIM_SAMPLES); give "
                        "--trials 657 or fewer or --angles 10 or fewer\n")
    r = run("simulate", BASELINE, "--adc-bits", "12", "--noise-floor", "-70 dB", "--trials", "2000",
            "--angles", "360")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1
    # 724 points: 5e4 // 724 = 69 trials; 2000 trials: 10 angles
    assert r.stderr.endswith("lower one of them (the largest that fit: --trials 69 or --angles 10)\n")
