from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"


@pytest.fixture
def configs() -> Path:
    return CONFIGS


# outputs are compared with what the README and the tests expect at the default width:
# a terminal width exported by the environment (some CI runners do) must not change them
import os  # noqa: E402

for _var in ("COLUMNS", "LINES"):
    os.environ.pop(_var, None)


# ---------------------------------------------------------------------------------------
# the slow tier (`python -m pytest -m slow`) also takes these parametrized cases: each
# repeats a case that stays in the default tier at more cost (another output format of
# the same command, another noise shape of the same integral, another terminal width)

_SLOW_CASES = (
    # the exact moments against mpmath: the isotropic and correlated shapes stay
    "test_projected.py::test_against_mpmath_grid[", "[shape2-", "[shape3-",
    # the query flags on the datasheet read-out: one stays (--carrier)
    "test_inputs.py::test_flags_are_the_keys_they_name[", "hrg-datasheet.yaml-flags3-", "hrg-datasheet.yaml-flags4-",
    "hrg-datasheet.yaml-flags6-", "hrg-datasheet.yaml-flags7-",
    # a closed pipe: solve's json, csv and yaml, sweep's jsonl and check's json repeat solve,
    # sweep and check as tables
    "test_reliability.py::test_closed_pipe_exits_with_the_commands_status[", "[args1-", "[args2-", "[args3-",
    "[args5-", "[args7-",
    # terminal widths: 61, 80 and 132 stay
    "test_formatting.py::test_every_width_fits[", "[64]", "[72]", "[100]",
    # the output model's cases of simulate (a whole simulation each) repeat those of the
    # other commands; simulate's formats keep their own tests
    "test_outputs.py::test_o_json_without_format_writes_json[", "[simulate]",
    "test_outputs.py::test_format_is_case_insensitive[", "[simulate]",
    "test_io_safety.py::test_dash_output_is_standard_output[", "[simulate]",
    # the dense scans against the bound: one crest and one sine-free M = 16 case stay
    "test_quantiser.py::test_dense_angle_scan_never_beats_the_bound_and_comes_close[", "[16--110-1-", "[16--120-1-",
    # mpmath: the isotropic shape stays on the grid, and six of the eleven special cases
    "test_projected.py::test_against_mpmath_grid[", "[shape1-",
    "test_projected.py::test_against_mpmath_special[", "[case6]", "[case7]", "[case8]", "[case9]", "[case10]",
)


def _slow_case(nodeid: str) -> bool:
    groups, group = [], None
    for p in _SLOW_CASES:
        if "::" in p:
            group = (p, [])
            groups.append(group)
        else:
            group[1].append(p)
    return any(test in nodeid and any(c in nodeid for c in cases) for test, cases in groups)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:
        if _slow_case(item.nodeid):
            item.add_marker(pytest.mark.slow)
