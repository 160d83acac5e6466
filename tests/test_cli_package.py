"""The command line as a package: each command its module, imported when it runs."""

import os
import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from gyrocalc.cli import COMMANDS, main

ROOT = Path(__file__).resolve().parents[1]


def _modules_after(*args) -> set:
    """The gyrocalc and scipy modules a run of ``gyrocalc ARGS`` has imported."""
    code = ("import sys, runpy; sys.argv = ['gyrocalc', *sys.argv[1:]]\n"
            "try:\n    runpy.run_module('gyrocalc', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "print(' '.join(m for m in sys.modules if m.startswith(('gyrocalc', 'scipy'))), file=sys.stderr)")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=ROOT, env=env,
                         timeout=300)
    return set(res.stderr.split("\n")[-2].split())


def test_a_run_imports_its_command_only_and_help_lists_all():
    mods = _modules_after("schema")
    assert "gyrocalc.cli.schema" in mods
    assert not {"gyrocalc.cli.simulate", "gyrocalc.cli.sweep", "gyrocalc.simulation"} & mods
    assert not any(m.startswith("scipy") for m in mods)
    out = CliRunner().invoke(main, ["--help"]).stdout
    assert all(f"  {name} " in out for name in COMMANDS)


def test_help_and_init_do_not_import_scipy():
    for args in (["--help"], ["init", "-"]):
        assert not any(m.startswith("scipy") for m in _modules_after(*args)), args


def test_an_unknown_command_suggests_the_lazy_ones():
    res = CliRunner().invoke(main, ["simualte"])
    assert res.exit_code == 2
    assert "Did you mean 'simulate'?" in res.stderr
