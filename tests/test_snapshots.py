"""Every light command's output on the shipped examples is the one recorded.

The recordings in ``tests/snapshots/light/`` (made with ``python
tests/snapshots/record.py tests/snapshots/light --light``) hold the command, its exit
status, stderr and stdout. A table is compared byte for byte: its numbers are rounded
for display, and the examples are chosen so that none sits on a last-digit tie. JSON
and CSV print numbers to the last bit, which round-off on another CPU or numpy build may
move: there, the text between the numbers must be the same and each number the same
within a relative 1e-9 (the searches stop at 1e-12 relative; a sum of a few thousand
terms loses no more than ~1e-13).
"""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent / "snapshots"
_spec = importlib.util.spec_from_file_location("snapshot_record", HERE / "record.py")
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)

LIGHT = [(name, argv) for name, argv, heavy in record.commands() if not heavy]
_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?|[-+]?inf(?:inity)?|nan", re.IGNORECASE)
RTOL = 1e-9


def same_within_round_off(got: str, want: str) -> str | None:
    """None when the two texts agree (numbers within RTOL), else where they first differ."""
    a, b = _NUMBER.split(got), _NUMBER.split(want)
    if a != b:
        i = next(i for i, (x, y) in enumerate(zip(a, b)) if x != y) if len(a) == len(b) else 0
        return f"the text differs near {a[i][:80]!r} (recorded {b[i][:80]!r})" if len(a) == len(b) else \
            "a different number of fields"
    for x, y in zip(_NUMBER.findall(got), _NUMBER.findall(want)):
        fx, fy = float(x), float(y)
        if fx == fy or (math.isnan(fx) and math.isnan(fy)):
            continue
        if not math.isclose(fx, fy, rel_tol=RTOL, abs_tol=1e-300):
            return f"{x} where {y} was recorded"
    return None


def test_the_comparison_sees_a_moved_digit_and_forgives_round_off():
    assert same_within_round_off('{"bits": 16, "x": 1.0000000000000002}', '{"bits": 16, "x": 1.0}') is None
    assert same_within_round_off('{"bits": 17, "x": 1.0}', '{"bits": 16, "x": 1.0}') == "17 where 16 was recorded"
    assert same_within_round_off('{"bits": 16, "y": 1.0}', '{"bits": 16, "x": 1.0}') is not None
    assert same_within_round_off("1.0001e-3", "1e-3") is not None


@pytest.mark.parametrize("name,argv", LIGHT, ids=[n for n, _ in LIGHT])
def test_output_is_the_recorded_one(name, argv):
    want = (HERE / "light" / f"{name}.txt").read_text()
    got = record.recorded(argv)
    if name.endswith((".json", ".csv", ".yaml")):
        assert same_within_round_off(got, want) is None, same_within_round_off(got, want)
    else:
        assert got == want
