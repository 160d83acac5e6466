"""`gyrocalc error`, `gyrocalc simulate` and `solve --method exact` through the CLI."""

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from gyrocalc.budget import exact_worst_rms, solve
from gyrocalc.stages.converter import quantisation_noise
from gyrocalc.cli import main
from gyrocalc.spec import load_spec

BASELINE = str(Path(__file__).resolve().parent.parent / "configs" / "hrg-baseline.yaml")


def run(*args):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def test_error_json_all_methods():
    r = run("error", "--u1", "30 mV", "--u2", "1 V", "--sigma", "5 mV", "--sigma2", "8 mV", "-r", "-0.3",
            "--method", "all", "--format", "json", "--seed", "3")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    for m in ("linear", "second_order", "exact", "mc", "crb", "crb_known_amplitude"):
        assert set(d[m]) >= {"mean_rad", "std_rad", "rms_rad"}
    assert d["mc"]["trials"] >= 10_000 and d["mc"]["std_se_rad"] > 0
    # linear std by hand: U1 = 0.03, U2 = 1, A^2 = 1.0009;
    # (25e-6 * 1 + 64e-6 * 9e-4 - 2 (-0.3) 40e-6 * 0.03) / 1.0009^2 = 2.573e-5 -> 5.0726e-3 rad
    assert d["linear"]["std_rad"] == pytest.approx(5.0726e-3, rel=1e-4)
    # at s/A = 5e-3 exact and linear agree to O((s/A)^2)
    assert d["exact"]["std_rad"] == pytest.approx(d["linear"]["std_rad"], rel=1e-3)
    assert abs(d["mc"]["std_rad"] - d["exact"]["std_rad"]) < 4 * d["mc"]["std_se_rad"]


def test_error_amplitude_angle_form_and_low_snr_warning():
    r = run("error", "--amplitude", "1 V", "--angle", "30 deg", "--sigma", "3 V", "-r", "0.2",
            "--method", "all")
    assert r.exit_code == 0
    assert "linear model (13) is off by" in r.stderr
    r = run("error", "--amplitude", "1 V", "--angle", "30 deg", "--sigma", "1 mV", "--method", "linear",
            "--format", "json")
    d = json.loads(r.stdout)
    assert d["inputs"]["u1_v"] == pytest.approx(0.5)
    assert d["linear"]["std_rad"] == pytest.approx(1e-3)  # (9): s/A


@pytest.mark.parametrize("args,msg", [
    (["--u1", "1", "--sigma", "1"], "give either --u1 and --u2"),
    (["--u1", "0", "--u2", "0", "--sigma", "1"], "both zero"),
    (["--u1", "1", "--u2", "1", "--sigma", "-1"], "--sigma: must be positive"),
    (["--u1", "1 deg", "--u2", "1", "--sigma", "1"], "--u1: 'deg' is a unit of angle"),
    (["--u1", "1", "--u2", "1", "--sigma", "1", "-r", "1"], "--correlation: must satisfy"),
])
def test_error_bad_input(args, msg):
    r = run("error", *args)
    assert r.exit_code == 2 and msg in r.stderr and "Traceback" not in r.output


def test_solve_exact_round_trip():
    # a loose target where (13) is visibly off: 5 deg at 1 sigma
    spec = load_spec(BASELINE, ["target.angle_error=5 deg", "noise_floor=[-30 dB, -40 dB]"])
    sol = solve(spec, method="exact")
    a = spec.front_end.gain * spec.amplitude.min
    for c in sol.cases:
        n = spec.reference_v * 10 ** (c.noise_floor_db / 20)
        if not c.feasible:
            assert exact_worst_rms(a, n, 0.0, 1.0, spec.correlation) > spec.target_sigma_rad
            continue
        q = float(quantisation_noise(c.adc_bits, spec.full_scale_v))
        assert exact_worst_rms(a, n, q, 1.0, spec.correlation) <= spec.target_sigma_rad
        q1 = float(quantisation_noise(c.adc_bits - 1, spec.full_scale_v))
        assert exact_worst_rms(a, n, q1, 1.0, spec.correlation) > spec.target_sigma_rad
        # the sensitivity is where the exact worst case meets the target
        assert exact_worst_rms(a, c.sensitivity_v * spec.front_end.gain, q, 1.0, spec.correlation) == \
            pytest.approx(spec.target_sigma_rad, rel=1e-8)
    r = run("solve", BASELINE, "--method", "exact", "--format", "json")
    assert r.exit_code == 0 and json.loads(r.stdout)["method"] == "exact"


def test_solve_exact_equals_linear_at_high_snr():
    lin, ex = solve(load_spec(BASELINE)), solve(load_spec(BASELINE), method="exact")
    assert ex.requirements.noise_floor_limit_db == pytest.approx(lin.requirements.noise_floor_limit_db, abs=1e-6)
    for a, b in zip(lin.cases, ex.cases):
        assert a.adc_bits == b.adc_bits


def test_solve_warns_where_linear_is_off():
    # 30 deg at -33 dBFS: s/A = 56 mV / 0.2 V, where (13) is ~5 % off the exact statistics
    # (the real quantiser's own factor is not counted as a departure of the linear model)
    spec = load_spec(BASELINE, ["target.angle_error=30 deg", "noise_floor=-33 dB"])
    assert any("linear model (13) is off" in w for w in solve(spec).warnings)
    spec = load_spec(BASELINE, ["target.angle_error=20 deg", "noise_floor=-40 dB"])
    assert not any("linear model (13) is off" in w for w in solve(spec).warnings)   # 0.7 % only


def test_simulate_cli_dithered_agrees():
    # -70 dBFS = 790 uV of analog noise, 12 bits: LSB = 1.22 mV, noise = 0.65 LSB: dithered.
    # 36 angles x 400 trials per amplitude: the rms over angles has relative SE about
    # 1/sqrt(2 * 14400) = 0.6 %, so 5 % is > 8 SE.
    r = run("simulate", BASELINE, "--adc-bits", "12", "--noise-floor", "-70 dB", "--angles", "36",
            "--trials", "400", "--seed", "1", "--format", "json")
    assert r.exit_code == 1, r.output  # the verdict "misses" (0.26 deg against 0.01 deg)
    d = json.loads(r.stdout)
    assert d["dithered"]
    for row in d["amplitudes"]:
        assert row["rms_over_angles_rad"] == pytest.approx(row["predicted_rms_over_angles_rad"], rel=0.05)


@pytest.mark.slow
def test_simulate_cli_undithered_agrees_with_the_real_quantiser():
    # -120 dBFS = 2.5 uV against a 1.22 mV LSB: the error is set by the quantiser's
    # staircase, a deterministic function of angle. LSB/sqrt(12) predicts
    # sqrt(q^2 + 1.2 n^2)/A = 3.53e-4 V/0.2 V = 1.76e-3 rad; the real quantiser's worst
    # case is near LSB/(sqrt(2) A) = 4.3e-3 rad, and the simulation agrees with it.
    r = run("simulate", BASELINE, "--adc-bits", "12", "--noise-floor", "-120 dB", "--angles", "90",
            "--trials", "50", "--seed", "1", "--format", "json")
    d = json.loads(r.stdout)
    assert not d["dithered"] and d["noise_per_sample_lsb"] < 0.01
    lo = d["amplitudes"][0]
    assert lo["mean_spread_over_angles_rad"] > 10 * lo["std_over_trials_rad"]
    assert lo["predicted_worst_rad"] == pytest.approx(1.22e-3 / 2 ** 0.5 / 0.2, rel=0.05)
    # 50 trials at 0.002 LSB of noise see no code flip there (all alike, no standard
    # error): the prediction, which averages over the rare flips, is within 1 %
    assert lo["worst_rms_rad"] == pytest.approx(lo["predicted_worst_rad"], rel=0.01)
    assert lo["worst_rms_rad"] > 2 * 1.76e-3
    assert d["verdict"] == "misses"


def test_solve_exact_coverage_target_uses_the_exact_quantile():
    # 20 deg of rotation at 99.73 % coverage -> 11.08 deg electrical; at -40 dBFS the
    # worst-case s/A is ~0.04, where the error is visibly non-Gaussian
    from gyrocalc.budget import _Exact, exact_worst_coverage

    spec = load_spec(str(Path(BASELINE).parent / "hrg-rotation.yaml"),
                     ["target.angle_error=20 deg", "target.level=0.9973", "noise_floor=-40 dB"])
    (c,) = solve(spec, method="exact").cases
    assert c.feasible
    a = spec.front_end.gain * spec.amplitude.min
    n = spec.reference_v * 10 ** (-40 / 20)
    fs, loss, m = spec.full_scale_v, spec.adc.enob_loss, spec.adc.samples_per_estimate
    q = float(quantisation_noise(c.adc_bits, fs, loss, m))
    t = spec.target_electrical_rad
    ex = _Exact(spec, 1.0)
    # the bits meet the coverage through the real quantiser's factor, one fewer do not
    assert ex.excess(n, c.adc_bits) <= 0 < ex.excess(n, c.adc_bits - 1)
    # the achieved error is the exact 99.73 % quantile scaled by the real quantiser's
    # factor (here 6 bits with 0.45 LSB of noise per sample: about 1.16)
    f = ex.factor(n, c.adc_bits)
    assert exact_worst_coverage(c.achieved_angle_error_rad / f, a, n, q, 1.0, spec.correlation) == \
        pytest.approx(0.9973, abs=1e-9)
    assert c.achieved_angle_error_rad <= t


@pytest.mark.slow
def test_simulate_defaults_to_the_first_reachable_floor_and_solved_bits():
    rot = str(Path(BASELINE).parent / "hrg-rotation.yaml")
    r = run("simulate", rot, "--angles", "8", "--trials", "50", "--format", "json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    # -100 and -105 dBFS are out of reach; -110 dBFS needs 19 bits (see `gyrocalc solve`)
    assert d["noise_floor_db"] == -110 and d["adc_bits"] == 19
    r = run("simulate", rot, "--noise-floor", "-100 dB")
    assert r.exit_code == 2 and "not reachable at -100 dB" in r.stderr
