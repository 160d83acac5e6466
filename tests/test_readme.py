"""Every command the README shows runs, and the output it shows is the output it gives.

Two kinds of commands:

* An output block is preceded by a marker, invisible on the rendered page::

      <!-- output: gyrocalc solve configs/hrg-baseline.yaml -->
      <!-- output: gyrocalc check a.yaml b.yaml ; exit 1 -->
      <!-- output-lines: gyrocalc sweep configs/sweep-noise-floor.yaml -->

  ``output`` blocks must equal the command's stdout (trailing spaces aside);
  ``output-lines`` blocks show selected lines, each of which must be a line of the
  output, in order. The exit status must be the one stated (0 by default).
* Every ``gyrocalc ...`` line of an indented code block (the usage examples) runs in a
  scratch copy of the repository's configs; its exit status must be 0, or the one its
  comment states (``# exit 1``).

``python tests/test_readme.py --update`` rewrites the ``output`` blocks from the
commands (review the diff before committing).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"

_MARKER = re.compile(r"^<!-- (output|output-lines): (.+?)(?: ; exit (\d+))? -->\n```\n(.*?)^```$",
                     re.MULTILINE | re.DOTALL)


def _env():
    env = dict(os.environ)
    env.pop("COLUMNS", None)
    env.pop("LINES", None)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


class _Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def _run(command: str, cwd: Path):
    """Run a README command: a pipeline through bash, else in this process (click's runner,
    globs expanded as the shell would), which shares the real quantiser's coefficient
    table between commands as one long session would."""
    if "|" in command:
        line = command.replace("gyrocalc ", f"{shlex.quote(sys.executable)} -m gyrocalc ", 1)
        return subprocess.run(["bash", "-c", line], cwd=cwd, env=_env(), capture_output=True, text=True,
                              timeout=300)
    import glob

    from click.testing import CliRunner

    from gyrocalc.cli import main

    argv = shlex.split(command)
    assert argv[0] == "gyrocalc", command
    args = []
    for a in argv[1:]:
        hits = sorted(glob.glob(a, root_dir=cwd)) if glob.has_magic(a) else []
        args += hits or [a]
    old = os.getcwd()
    os.chdir(cwd)
    try:
        r = CliRunner().invoke(main, args, catch_exceptions=False)
    finally:
        os.chdir(old)
    return _Result(r.exit_code, r.stdout, r.stderr)


def output_blocks(text: str):
    """(kind, command, exit status, shown text) of every marked output block."""
    return [(m.group(1), m.group(2), int(m.group(3) or 0), m.group(4)) for m in _MARKER.finditer(text)]


def _indented_commands(text: str):
    """``gyrocalc`` lines of indented code blocks (continuations joined), with their expected exit."""
    out = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("    gyrocalc "):
            cmd = line[4:]
            while cmd.rstrip().endswith("\\") and i + 1 < len(lines):
                i += 1
                cmd = cmd.rstrip()[:-1] + " " + lines[i].strip()
            body, _, comment = cmd.partition("  #")
            m = re.search(r"\bexit (\d+)", comment)
            out.append((body.strip(), int(m.group(1)) if m else 0))
        i += 1
    return out


def _lines(s: str):
    return [x.rstrip() for x in s.rstrip("\n").split("\n")]


BLOCKS = output_blocks(README.read_text(encoding="utf-8"))
COMMANDS = _indented_commands(README.read_text(encoding="utf-8"))


def test_the_readme_marks_its_outputs():
    assert len(BLOCKS) >= 8
    assert len(COMMANDS) >= 15


#: README commands that take more than a few seconds (simulations, the quiet example
#: sweep, and pipelines: a new process rebuilds the real quantiser's table): slow tier
_HEAVY = re.compile(r"--trials [1-9]\d{2,}|\||sweep configs/sweep-noise-floor|^gyrocalc simulate ")


def _tiered(items, command_of):
    return [pytest.param(*it, marks=pytest.mark.slow) if _HEAVY.search(command_of(it)) else it for it in items]


@pytest.mark.parametrize("kind, command, status, shown", _tiered(BLOCKS, lambda b: b[1]),
                         ids=[b[1][:70] for b in BLOCKS])
def test_shown_output_is_the_output(kind, command, status, shown):
    r = _run(command, ROOT)
    assert r.returncode == status, (command, r.returncode, r.stderr[-2000:])
    got, want = _lines(r.stdout), _lines(shown)
    if kind == "output":
        assert got == want, f"README output of `{command}` differs; run python tests/test_readme.py --update"
    else:
        it = iter(got)
        missing = [w for w in want if not any(w == g for g in it)]
        assert not missing, f"lines not in the output of `{command}` (in order): {missing[:3]}"


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    shutil.copytree(ROOT / "configs", d / "configs")
    (d / "docs").mkdir()
    for name in ("spec.yaml", "s.yaml"):
        shutil.copy(ROOT / "configs" / "hrg-baseline.yaml", d / name)
    return d


@pytest.mark.parametrize("command, status", _tiered(COMMANDS, lambda c: c[0]), ids=[c[0][:70] for c in COMMANDS])
def test_usage_examples_run(command, status, scratch):
    needs_plot = "--plot" in command
    if needs_plot:
        pytest.importorskip("matplotlib")
    r = _run(command, scratch)
    assert r.returncode == status, (command, r.returncode, r.stderr[-2000:])


def _update() -> int:
    text = README.read_text(encoding="utf-8")

    def sub(m):
        kind, command = m.group(1), m.group(2)
        if kind != "output":
            return m.group(0)
        r = _run(command, ROOT)
        head = m.group(0).split("\n", 1)[0]
        body = "\n".join(line.rstrip() for line in r.stdout.rstrip().split("\n"))
        return f"{head}\n```\n{body}\n```"

    new = _MARKER.sub(sub, text)
    README.write_text(new, encoding="utf-8")
    return 0 if new == text else 1


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))          # this checkout's gyrocalc, not an installed one
    if sys.argv[1:] == ["--update"]:
        sys.exit(_update())
    sys.exit(pytest.main([__file__, "-q"]))


_YAML = re.compile(r"^```yaml[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)


def test_spec_examples_validate():
    import yaml

    from gyrocalc.spec import validate_spec

    specs = []
    for block in _YAML.findall(README.read_text(encoding="utf-8")):
        data = yaml.safe_load(block)
        if isinstance(data, dict) and "target" in data:
            data.pop("sweep", None)
            data.pop("design", None)
            specs.append(validate_spec(data))
    assert len(specs) >= 2
