"""Record every command's output on every shipped example, and compare two recordings.

The refactors of the package must change no printed number. This script runs each
command below in one process (click's runner) and writes its stdout, stderr and exit
status to a folder, one file per command::

    python tests/snapshots/record.py /tmp/before          # record
    python tests/snapshots/record.py /tmp/after --compare /tmp/before   # byte for byte

``tests/test_snapshots.py`` compares the light commands' recordings shipped in
``tests/snapshots/light/`` on every run: tables byte for byte (they are rounded for
display, and chosen free of last-digit ties), JSON and CSV number by number within
round-off. ``python tests/snapshots/record.py tests/snapshots/light --light`` records
them anew (review the diff).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: files are named relative to the repository (the commands run there), as a user would
CONFIGS = Path("configs")

#: (name, arguments); the sweep of the quiet example is the slow tier's
_SOLVE = ["hrg-baseline", "hrg-datasheet", "hrg-error-budget", "hrg-rotation"]
_DESIGN = ["design-pass", "design-fail", "design-error-budget"]


def commands() -> list[tuple[str, list[str], bool]]:
    """The (name, argv, heavy) triples recorded."""
    out: list[tuple[str, list[str], bool]] = []
    for c in _SOLVE:
        f = str(CONFIGS / f"{c}.yaml")
        out.append((f"solve-{c}", ["solve", f], False))
        out.append((f"solve-{c}.json", ["solve", f, "--format", "json"], False))
        out.append((f"simulate-{c}", ["simulate", f, "--angles", "8", "--trials", "200"], True))
        out.append((f"simulate-{c}.json", ["simulate", f, "--angles", "8", "--trials", "200",
                                           "--format", "json"], True))
    for c in _DESIGN:
        f = str(CONFIGS / f"{c}.yaml")
        out.append((f"check-{c}", ["check", f], False))
        out.append((f"check-{c}.json", ["check", f, "--format", "json"], False))
        out.append((f"simulate-{c}", ["simulate", f, "--angles", "8", "--trials", "200"], True))
    f = str(CONFIGS / "hrg-baseline.yaml")
    out.append(("solve-baseline-quiet", ["solve", f, "--noise-floor", "-110 dB", "--noise-floor", "-120 dB"], False))
    out.append(("solve-baseline-crest.json", ["solve", f, "--set", "readout.demodulation=crest",
                                              "--format", "json"], False))
    out.append(("sweep-noise-floor.csv", ["sweep", str(CONFIGS / "sweep-noise-floor.yaml"),
                                          "--format", "csv"], True))
    out.append(("sweep-quick.csv", ["sweep", "tests/data/sweep-quick.yaml",
                                    "--format", "csv"], False))
    out.append(("sweep-quick.json", ["sweep", "tests/data/sweep-quick.yaml",
                                     "--format", "json"], False))
    out.append(("error-all", ["error", "--amplitude", "1 V", "--angle", "30 deg", "--sigma", "5 mV",
                              "-r", "0.3", "--trials", "20000"], False))
    out.append(("error-all.json", ["error", "--u1", "30 mV", "--u2", "1 V", "--sigma", "5 mV",
                                   "--sigma2", "4 mV", "-r", "-0.2", "--trials", "20000",
                                   "--format", "json"], False))
    out.append(("schema.json", ["schema"], False))
    return out


def run(argv: list[str]) -> tuple[int, str, str]:
    from click.testing import CliRunner

    from gyrocalc.cli import main

    r = CliRunner().invoke(main, argv, env={"COLUMNS": "100"}, catch_exceptions=False)
    return r.exit_code, r.stdout, r.stderr


def recorded(argv: list[str]) -> str:
    """The text recorded for one command: the command, its exit status, stderr, stdout
    (run in the repository, so that the files it names are named as a user would)."""
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        code, out, err = run(argv)
    finally:
        os.chdir(here)
    return f"$ gyrocalc {' '.join(argv)}\n# exit {code}\n# stderr:\n{err}# stdout:\n{out}"


def record(folder: Path, heavy: bool = True) -> None:
    folder = folder.resolve()
    folder.mkdir(parents=True, exist_ok=True)
    for name, argv, is_heavy in commands():
        if is_heavy and not heavy:
            continue
        text = recorded(argv)
        (folder / f"{name}.txt").write_text(text)
        print(f"{name}: {text.splitlines()[1]}, {hashlib.sha256(text.encode()).hexdigest()[:12]}", flush=True)


def compare(new: Path, old: Path) -> int:
    """Compare each file of the recording *new* with the same file of *old*, byte for byte."""
    bad = 0
    files = sorted(new.glob("*.txt"))
    for f in files:
        g = old / f.name
        if not g.exists():
            print(f"not in {old}: {f.name}")
            bad += 1
        elif g.read_bytes() != f.read_bytes():
            print(f"differs: {f.name}")
            bad += 1
    print(f"{len(files)} compared, {bad} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    target = Path(sys.argv[1])
    light = "--light" in sys.argv
    record(target, heavy=not light)
    if "--compare" in sys.argv:
        sys.exit(compare(target, Path(sys.argv[sys.argv.index("--compare") + 1])))
