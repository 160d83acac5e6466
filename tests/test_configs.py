"""Every file in configs/ is loaded and run, so an example cannot rot."""

from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from gyrocalc.cli import main

CONFIGS = sorted((Path(__file__).resolve().parent.parent / "configs").glob("*.yaml"))


def kind(path: Path) -> str:
    data = yaml.safe_load(path.read_text())
    return "sweep" if "sweep" in data else "check" if "design" in data else "solve"


#: the quiet example sweep runs the real quantiser's searches over 196 points: slow tier
_HEAVY = {"sweep-noise-floor.yaml"}


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.name in _HEAVY else p
                                  for p in CONFIGS], ids=[p.name for p in CONFIGS])
def test_config_runs(path, tmp_path):
    first = path.read_text().splitlines()[0]
    assert first.startswith("# yaml-language-server: $schema="), "configs point editors at the schema"
    k = kind(path)
    args = [k, str(path)]
    if k == "sweep":
        args += ["-o", str(tmp_path / "out.csv")]
    r = CliRunner().invoke(main, args)
    expected = 1 if k == "check" and "fail" in path.name else 0
    assert r.exit_code == expected, r.output
