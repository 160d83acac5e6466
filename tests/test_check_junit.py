"""gyrocalc check with a design file that does not load: a JUnit error, the rest checked, exit 2."""

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from gyrocalc.cli import main
from gyrocalc.errors import SpecError

ROOT = Path(__file__).resolve().parent.parent
PASS = ROOT / "configs" / "design-pass.yaml"
FAIL = ROOT / "configs" / "design-fail.yaml"


def run(*args, **kw):
    return CliRunner().invoke(main, [str(a) for a in args], **kw)


@pytest.fixture
def bad(tmp_path):
    """A design file with a misspelt design key (a SpecError with file and line)."""
    data = yaml.safe_load(PASS.read_text())
    data["design"]["noise_flor"] = data["design"].pop("noise_floor")
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def test_unloadable_file_is_a_junit_error_and_the_others_are_reported(tmp_path, bad):
    xml = tmp_path / "j.xml"
    r = run("check", PASS, bad, FAIL, "--junit-xml", xml)
    assert r.exit_code == 2                               # bad input wins over a failed check (1)
    # the usual one-line error on stderr, and nothing else there
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {bad}:")
    assert "design.noise_flor: unknown key" in lines[0]
    # the loadable files still get their table
    assert f"PASS {PASS}" in r.stdout and f"FAIL {FAIL}" in r.stdout
    root = ET.parse(xml).getroot()
    assert root.get("tests") == "7" and root.get("failures") == "1" and root.get("errors") == "1"
    suites = root.findall("testsuite")
    assert [s.get("name") for s in suites] == [str(PASS), str(bad), str(FAIL)]
    err_suite = suites[1]
    assert (err_suite.get("tests"), err_suite.get("errors"), err_suite.get("failures")) == ("1", "1", "0")
    (case,) = err_suite.findall("testcase")
    assert case.get("name") == "load" and case.find("failure") is None
    err = case.find("error")
    assert err.get("type") == "SpecError"
    assert err.get("message") == lines[0].removeprefix("error: ") == err.text
    # the other suites are as without the bad file
    assert [len(s.findall("testcase")) for s in (suites[0], suites[2])] == [3, 3]
    assert suites[0].find(".//error") is None and len(suites[2].findall(".//failure")) == 1


def test_missing_file_only(tmp_path):
    xml = tmp_path / "j.xml"
    missing = tmp_path / "missing.yaml"
    r = run("check", missing, "--junit-xml", xml)
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and "no such file" in r.stderr
    root = ET.parse(xml).getroot()
    assert root.get("tests") == "1" and root.get("errors") == "1" and root.get("failures") == "0"
    err = root.find("testsuite/testcase/error")
    assert err.get("type") == "SpecError" and "no such file" in err.get("message")


def test_json_lists_the_loadable_designs_and_does_not_pass(bad):
    r = run("check", PASS, bad, "--format", "json")
    assert r.exit_code == 2
    d = json.loads(r.stdout)
    assert d["passed"] is False                           # a file did not load
    assert [x["source"] for x in d["designs"]] == [str(PASS)] and d["designs"][0]["passed"] is True


def test_all_loadable_is_unchanged(tmp_path):
    xml = tmp_path / "j.xml"
    assert run("check", PASS, "--junit-xml", xml).exit_code == 0
    assert ET.parse(xml).getroot().get("errors") == "0"


def test_traceback_reraises(bad):
    with pytest.raises(SpecError, match="noise_flor"):
        run("--traceback", "check", PASS, bad, catch_exceptions=False)


def test_xml_forbidden_characters_are_the_complement_of_xml_1_0s():
    """The few forbidden ranges written out match exactly the characters outside XML 1.0's
    allowed set (tab, LF, CR, U+0020-U+D7FF, U+E000-U+FFFD, U+10000-U+10FFFF)."""
    import re

    from gyrocalc.report import _XML_FORBIDDEN

    allowed = re.compile("[\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")
    text = "".join(map(chr, range(0x110000)))
    forbidden = set(_XML_FORBIDDEN.findall(text))
    assert forbidden == {c for c in text if not allowed.match(c)}
