"""gyrocalc.forward: `gyrocalc error`'s computation in the core."""

import json
import math

from click.testing import CliRunner

from gyrocalc.cli import main
from gyrocalc.errormodel import angle_error
from gyrocalc.forward import ErrorQuery, ForwardErrors, forward_errors


def test_each_method_is_angle_error_and_the_inputs_are_reported():
    q = ErrorQuery(0.03, 1.0, 5e-3, 8e-3, -0.3)
    res = forward_errors(q, ("linear", "exact"))
    assert isinstance(res, ForwardErrors) and res.methods == ("linear", "exact")
    assert res.results["exact"].std_rad == angle_error(0.03, 1.0, 5e-3, 8e-3, -0.3, method="exact").std_rad
    data = res.as_dict()
    assert list(data) == ["inputs", "linear", "exact", "warnings"]
    assert data["inputs"]["amplitude_v"] == math.hypot(0.03, 1.0)
    assert data["inputs"]["angle_rad"] == math.atan2(0.03, 1.0)
    assert data["warnings"] == [] and "trials" not in data["linear"]


def test_large_noise_warns_that_the_linear_model_is_off():
    res = forward_errors(ErrorQuery(0.5, 0.866, 3.0, 3.0, 0.2), ("linear", "exact"))
    assert len(res.warnings) == 1 and "linear model (13) is off by" in res.warnings[0]
    assert res.as_dict()["warnings"] == list(res.warnings)


def test_monte_carlo_at_its_cap_warns():
    q = ErrorQuery(0.5, 0.866, 5e-3, 5e-3, 0.0, digits=6, max_trials=4)
    res = forward_errors(q, ("mc",))
    assert res.warnings == ("Monte Carlo hit --max-trials (4) before reaching 6 digits",)
    assert res.as_dict()["mc"]["trials"] == 4


def test_the_command_reports_forward_errors():
    cli = CliRunner().invoke(main, ["error", "--u1", "30 mV", "--u2", "1 V", "--sigma", "5 mV", "--sigma2", "8 mV",
                                    "-r", "-0.3", "--method", "crb", "--format", "json"], catch_exceptions=False)
    assert cli.exit_code == 0, cli.output
    expected = forward_errors(ErrorQuery(0.03, 1.0, 5e-3, 8e-3, -0.3), ("crb",)).as_dict()
    assert json.loads(cli.stdout) == json.loads(json.dumps(expected))
