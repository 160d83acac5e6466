"""The user documentation: README.md and docs/*.md stay inside the repository and their code runs.

* no pointer outside the repository or to internal notes (``../shared``, ``DESIGN.md``,
  ``DEVELOPERS.md``, issue trackers);
* every relative link or image resolves to a file of the repository;
* docs/README.md lists every page of docs/;
* every ```python block of docs/*.md runs as it stands (they check the formulas the pages
  state against numerical derivatives and the package).
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]

FORBIDDEN = [
    (re.compile(r"\.\./shared"), "a path outside the repository"),
    (re.compile(r"DESIGN\.md"), "internal design notes"),
    (re.compile(r"DEVELOPERS\.md"), "internal developer notes"),
    (re.compile(r"\bissues?\b", re.IGNORECASE), "the issue tracker"),
    (re.compile(r"shared folder", re.IGNORECASE), "a folder users do not have"),
]

# [text](target), ![alt](target) and reference definitions "[id]: target"
_INLINE = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_REFDEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$", re.MULTILINE)
_EXTERNAL = re.compile(r"^(?:[a-z][a-z0-9+.-]*:|//|#)", re.IGNORECASE)
_PYTHON = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)


def _rel(page: Path) -> str:
    return str(page.relative_to(ROOT))


def forbidden_mentions(text: str) -> list[str]:
    """The forbidden strings in ``text``, each with what it points at."""
    return [f"{m.group(0)!r} ({why})" for rx, why in FORBIDDEN for m in rx.finditer(text)]


def links(text: str) -> list[str]:
    """Relative link targets of a Markdown text (no URLs, no bare anchors), without anchors."""
    targets = _INLINE.findall(text) + _REFDEF.findall(text)
    return [t.split("#", 1)[0].split("?", 1)[0] for t in targets if not _EXTERNAL.match(t)]


def broken_links(page: Path, root: Path = ROOT) -> list[str]:
    """Relative links of ``page`` that do not name an existing file or folder inside ``root``."""
    bad = []
    for target in links(page.read_text(encoding="utf-8")):
        path = (page.parent / target).resolve()
        if not path.is_relative_to(root.resolve()) or not path.exists():
            bad.append(target)
    return bad


def python_blocks(text: str) -> list[str]:
    return _PYTHON.findall(text)


# ----------------------------------------------------------------------------- the pages


def test_the_pages_exist():
    names = {p.name for p in DOCS.glob("*.md")}
    assert {"README.md", "model.md", "errata.md"} <= names


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_no_pointer_outside_the_repository(page):
    assert forbidden_mentions(page.read_text(encoding="utf-8")) == []


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_relative_links_resolve(page):
    assert broken_links(page) == []


def test_docs_index_lists_every_page():
    listed = {Path(t).name for t in links((DOCS / "README.md").read_text(encoding="utf-8"))
              if (DOCS / t).resolve().parent == DOCS.resolve()}
    pages = {p.name for p in DOCS.glob("*.md")} - {"README.md"}
    assert listed >= pages, f"docs/README.md does not list {sorted(pages - listed)}"


def test_readme_points_at_the_docs():
    targets = set(links((ROOT / "README.md").read_text(encoding="utf-8")))
    assert {"docs/model.md", "docs/errata.md"} <= targets


_BLOCKS = [(page, i, code) for page in sorted(DOCS.glob("*.md"))
           for i, code in enumerate(python_blocks(page.read_text(encoding="utf-8")))]


def test_the_docs_have_code_to_run():
    assert {p.name for p, _, _ in _BLOCKS} >= {"model.md", "errata.md"}


@pytest.mark.parametrize("page, index, code", _BLOCKS, ids=[f"{_rel(p)}[{i}]" for p, i, _ in _BLOCKS])
def test_python_blocks_run(page, index, code):
    exec(compile(code, f"{_rel(page)} python block {index}", "exec"), {"__name__": "__docs__"})


# ------------------------------------------------------------- the checkers themselves


def test_checkers_catch_what_they_should(tmp_path):
    (tmp_path / "there.md").write_text("x")
    page = tmp_path / "page.md"
    page.write_text(
        "See [notes](../shared/DESIGN.md), [ok](there.md#top), [gone](missing.md),\n"
        "![img](img/none.png), [web](https://example.org/x.md), [anchor](#model)\n"
        "and DEVELOPERS.md; reported in Issues.\n\n[ref]: also-missing.md\n"
        "```python\nassert 1 + 1 == 2\n```\n")
    text = page.read_text()
    assert len(forbidden_mentions(text)) == 4     # ../shared, DESIGN.md, DEVELOPERS.md, Issues
    assert broken_links(page, tmp_path) == ["../shared/DESIGN.md", "missing.md", "img/none.png",
                                            "also-missing.md"]
    assert python_blocks(text) == ["assert 1 + 1 == 2\n"]
    assert forbidden_mentions("the model and its errata") == []
