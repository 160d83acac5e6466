"""The spec document: YAML with line numbers, standard input, ``--set`` overrides.

:func:`load_document` reads a file (or the packaged default) into plain data and a
:class:`SourceMap` that locates every key, so that an error can name file and line.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..errors import SpecError


# ---------------------------------------------------------------------------------------
# YAML with line numbers


@dataclass(frozen=True)
class SourceMap:
    """Where each key of a loaded document came from: path tuple -> (file, line)."""

    file: str
    lines: dict

    def locate(self, path: tuple) -> tuple[str, int | None]:
        path = tuple(path)
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return self.lines.get((), (self.file, None))


_MERGE_TAG = "tag:yaml.org,2002:merge"


def _expanded_size(node, memo: dict, active: set, depth: int = 1) -> int:
    """Nodes of ``node`` with every alias expanded (memoised: linear in the distinct nodes).

    Raises ``_YamlLimit`` on a recursive alias (a node that contains itself) and when
    the expanded document nests deeper than MAX_YAML_DEPTH (aliases inside aliases each
    add their depth; the composer only sees the written depth).
    """
    from ..limits import MAX_YAML_DEPTH

    key = id(node)
    if key in memo:
        size, height = memo[key]
    else:
        if key in active:
            raise _YamlLimit("an alias refers to a node that contains it (a recursive structure)",
                             node.start_mark)
        if depth > MAX_YAML_DEPTH:
            raise _YamlLimit(f"nested deeper than {MAX_YAML_DEPTH} levels with its aliases expanded (limit "
                             "MAX_YAML_DEPTH)", node.start_mark)
        active.add(key)
        size, height = 1, 1
        children = ([c for pair in node.value for c in pair] if isinstance(node, yaml.MappingNode)
                    else node.value if isinstance(node, yaml.SequenceNode) else ())
        for child in children:
            n = _expanded_size(child, memo, active, depth + 1)
            size += n
            height = max(height, 1 + memo[id(child)][1])
        active.discard(key)
        memo[key] = (size, height)
    if depth - 1 + height > MAX_YAML_DEPTH:
        raise _YamlLimit(f"nested deeper than {MAX_YAML_DEPTH} levels with its aliases expanded (limit "
                         "MAX_YAML_DEPTH)", node.start_mark)
    return size


def _construct(node, path, lines, file, loader):
    if isinstance(node, yaml.MappingNode):
        out = {}
        merged = []
        for knode, vnode in node.value:
            if knode.tag == _MERGE_TAG:  # `<<: *defaults` (YAML merge key)
                merged.append(vnode)
        # merged mappings first (earlier ones win), then the mapping's own keys override them
        for vnode in merged:
            sources = vnode.value if isinstance(vnode, yaml.SequenceNode) else [vnode]
            for src in sources:
                if not isinstance(src, yaml.MappingNode):
                    raise SpecError("a merge key (<<) takes a mapping or a list of mappings, got "
                                    f"{loader.construct_object(src, deep=True)!r}", file=file,
                                    line=src.start_mark.line + 1, key=".".join(map(str, path)) or None)
                sub_lines: dict = {}
                part = _construct(src, path, sub_lines, file, loader)
                for k, v in part.items():
                    if k not in out:
                        out[k] = v
                        lines.update({p: w for p, w in sub_lines.items() if p[:len(path) + 1] == path + (k,)})
        own = set()
        for knode, vnode in node.value:
            if knode.tag == _MERGE_TAG:
                continue
            if not isinstance(knode, yaml.ScalarNode):
                raise SpecError("a key must be a name, got a " + ("list" if isinstance(knode, yaml.SequenceNode)
                                                                  else "mapping"), file=file,
                                line=knode.start_mark.line + 1, key=".".join(map(str, path)) or None)
            key = loader.construct_object(knode, deep=True)
            if key is None:
                raise SpecError(f"a key must be a name, got {key!r}", file=file,
                                line=knode.start_mark.line + 1, key=".".join(map(str, path)) or None)
            key = str(key)
            if key in own:
                raise SpecError("duplicate key", file=file, line=knode.start_mark.line + 1,
                                key=".".join(map(str, path + (key,))))
            own.add(key)
            if key in out:  # overrides a merged key: forget the merged key's lines
                for p in [p for p in lines if p[:len(path) + 1] == path + (key,)]:
                    del lines[p]
            lines[path + (key,)] = (file, knode.start_mark.line + 1)
            out[key] = _construct(vnode, path + (key,), lines, file, loader)
        return out
    if isinstance(node, yaml.SequenceNode):
        out = []
        for i, item in enumerate(node.value):
            lines[path + (i,)] = (file, item.start_mark.line + 1)
            out.append(_construct(item, path + (i,), lines, file, loader))
        return out
    try:
        return loader.construct_object(node, deep=True)
    except _YamlLimit as exc:
        if exc.key is None and path:
            exc.key = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in path).replace(".[", "[")
        raise


class _YamlLimit(Exception):
    """A document beyond the parse limits (depth, aliases, expanded size), or a number
    YAML 1.1 reads otherwise than it looks; ``key``: where in the document, if known."""

    def __init__(self, message: str, mark, key: str | None = None):
        super().__init__(message)
        self.message = message
        self.mark = mark
        self.key = key


class _Loader(yaml.SafeLoader):
    """YAML's safe loader, reading numbers as YAML 1.2 does: ``2e-1`` is a float.

    (PyYAML follows YAML 1.1, where an exponent needs a dot, ``2.0e-1``, and ``2e-1``
    is a string.) The composer is bounded: nesting deeper than
    :data:`~gyrocalc.limits.MAX_YAML_DEPTH` and more than
    :data:`~gyrocalc.limits.MAX_YAML_ALIASES` alias uses are refused as they are read
    (before Python's stack or the expansion of an alias bomb), and numbers beyond the
    float range, or that underflow, are refused where they are written.
    """

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent, index):
        from ..limits import MAX_YAML_ALIASES, MAX_YAML_DEPTH

        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_YAML_ALIASES:
                raise _YamlLimit(f"more than {MAX_YAML_ALIASES} aliases (*name) in one document "
                                 "(limit MAX_YAML_ALIASES)", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _YamlLimit(f"nested deeper than {MAX_YAML_DEPTH} levels (limit MAX_YAML_DEPTH; a spec "
                                 "is 3 levels deep)", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def fetch_flow_collection_start(self, TokenClass):
        # refuse deep [ [ [ ... and { { { ... in the scanner, before its look-ahead for
        # simple keys (quadratic in the nesting) and before the composer
        from ..limits import MAX_YAML_DEPTH

        if self.flow_level >= MAX_YAML_DEPTH:
            raise _YamlLimit(f"nested deeper than {MAX_YAML_DEPTH} levels (limit MAX_YAML_DEPTH; a spec "
                             "is 3 levels deep)", self.get_mark())
        super().fetch_flow_collection_start(TokenClass)

    def construct_yaml_int(self, node):
        text = str(node.value).replace("_", "").lstrip("+-")
        if ":" in text:  # YAML 1.1 sexagesimal: 1:30 is 90
            raise _YamlLimit(f"write the number itself, got {node.value} (YAML 1.1 reads it as the base-60 "
                             f"number {super().construct_yaml_int(node)}); quote it if it is text", node.start_mark)
        if re.fullmatch(r"0[0-9]+", text):  # YAML 1.1 octal: 010 is 8 (YAML 1.2 would read 10)
            sign = "-" if str(node.value).startswith("-") else ""
            raise _YamlLimit(f"write {sign}{int(text)}, got {node.value} (a leading zero made YAML 1.1 read it as "
                             f"the octal number {super().construct_yaml_int(node)})", node.start_mark)
        if len(text) > 310 and text.isdigit():  # 1.8e308 has 309 digits; str->int is quadratic
            raise _YamlLimit(f"the integer {node.value[:12]}... ({len(text)} digits) is beyond the float range "
                             "(about 1.8e308)", node.start_mark)
        value = super().construct_yaml_int(node)
        if abs(value) > _FLOAT_MAX_INT:
            raise _YamlLimit(f"the integer {node.value[:12]}... is beyond the float range (about 1.8e308)",
                             node.start_mark)
        return value

    def construct_yaml_float(self, node):
        if ":" in str(node.value):  # YAML 1.1 sexagesimal: 1:30.0 is 90.0
            raise _YamlLimit(f"write the number itself, got {node.value} (YAML 1.1 reads it as the base-60 "
                             f"number {super().construct_yaml_float(node)}); quote it if it is text",
                             node.start_mark)
        value = super().construct_yaml_float(node)
        text = str(node.value).lower()
        written_inf = "inf" in text
        if math.isinf(value) and not written_inf:
            raise _YamlLimit(f"{node.value} is beyond the float range (about 1.8e308)", node.start_mark)
        if value == 0.0 and re.search(r"[1-9]", text.split("e")[0]):
            raise _YamlLimit(f"{node.value} underflows to 0 (below the smallest float, about 5e-324)",
                             node.start_mark)
        if value != 0.0 and abs(value) < sys.float_info.min:
            raise _YamlLimit(f"{node.value} is subnormal (below 2.2e-308, the smallest normal float): "
                             "it has lost precision", node.start_mark)
        return value


_FLOAT_MAX_INT = int(sys.float_info.max)
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_constructor("tag:yaml.org,2002:float", _Loader.construct_yaml_float)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def _compose(text: str, file: str, *, allow_empty: bool = False):
    """Parse ``text`` into (data, lines) with every parse limit applied."""
    from ..limits import MAX_YAML_NODES

    lines: dict = {(): (file, 1)}
    loader = None
    try:
        loader = _Loader(text)
        node = loader.get_single_node()
        if node is None:
            if allow_empty:
                return None, lines
            raise SpecError("the file is empty; expected a mapping of spec keys (target, amplitude, ...)",
                            file=file, line=1)
        size = _expanded_size(node, {}, set())
        if size > MAX_YAML_NODES:
            raise SpecError(f"the document has {size:.3g} values (aliases expanded), more than the limit "
                            f"of {MAX_YAML_NODES:,} (MAX_YAML_NODES)", file=file, line=node.start_mark.line + 1)
        data = _construct(node, (), lines, file, loader)
    except _YamlLimit as exc:
        raise SpecError(exc.message, file=file, line=exc.mark.line + 1 if exc.mark else None,
                        key=exc.key) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SpecError(f"invalid YAML: {problem}", file=file,
                        line=mark.line + 1 if mark else None) from None
    finally:
        if loader is not None:
            loader.dispose()
    return data, lines


def _parse_yaml(text: str, file: str) -> tuple[Any, SourceMap]:
    data, lines = _compose(text, file)
    return data, SourceMap(file, lines)


def parse_value(text: str, file: str = "--set", key: str | None = None):
    """One YAML value (a ``--set`` value) with the parse limits of a spec file.

    Text that is not valid YAML is taken as a string; limits (depth, aliases, float
    range) are errors located at ``file``.
    """
    try:
        data, _ = _compose(text, file, allow_empty=True)
    except SpecError as exc:
        if exc.message.startswith("invalid YAML"):
            return text
        raise SpecError(exc.message, file=file, key=key) from None
    return data


STDIN = "-"

#: standard input as read: (the stream, its bytes); a stream is read once, so a
#: command that loads ``-`` twice (simulate's design file, ``check - -``) sees one document
_STDIN_READ: list = []


def _read_stdin(limit: int) -> bytes:
    stream = sys.stdin
    if _STDIN_READ and _STDIN_READ[0][0] is stream:
        return _STDIN_READ[0][1]
    raw = (stream.buffer if hasattr(stream, "buffer") else stream).read(limit)
    if isinstance(raw, str):
        raw = raw.encode("utf-8")
    _STDIN_READ[:] = [(stream, raw)]
    return raw


def read_spec_text(path: str | Path) -> tuple[str, str]:
    """The text of a spec file (``-`` for standard input, named ``<stdin>``) and its name
    for messages.

    At most :data:`~gyrocalc.limits.MAX_SPEC_BYTES` are read: a bigger file is refused by
    its size before anything is parsed. Standard input is read once per stream.
    """
    from ..limits import MAX_SPEC_BYTES

    file = "<stdin>" if str(path) == STDIN else str(path)
    try:
        if str(path) == STDIN:
            if sys.stdin is None:
                raise SpecError("standard input is closed; pipe a spec into it, e.g. "
                                "`gyrocalc init - | gyrocalc solve -`", file=file)
            raw = _read_stdin(MAX_SPEC_BYTES + 1)
        else:
            with open(path, "rb") as fh:
                raw = fh.read(MAX_SPEC_BYTES + 1)
    except FileNotFoundError:
        raise SpecError("no such file", file=file) from None
    except IsADirectoryError:
        raise SpecError("is a directory, expected a YAML file", file=file) from None
    except OSError as exc:
        raise SpecError(f"cannot read: {exc.strerror}", file=file) from None
    if len(raw) > MAX_SPEC_BYTES:
        raise SpecError(f"is larger than {MAX_SPEC_BYTES // 1024 // 1024} MiB (limit MAX_SPEC_BYTES); a spec is a "
                        "few hundred bytes", file=file)
    try:
        return raw.decode("utf-8"), file
    except UnicodeDecodeError:
        raise SpecError("is not UTF-8 text, expected a YAML file", file=file) from None


def load_document(path: str | Path | None) -> tuple[dict, SourceMap]:
    """Read a YAML spec file (``-``: standard input; None: the packaged default) into a
    mapping and its line map. Any other type (an int, which ``open`` would take as a file
    descriptor) is an :class:`~gyrocalc.errors.InputTypeError`."""
    from .._api import document_source

    document_source(path, "path", mapping=False)
    if path is None:
        text = (Path(__file__).resolve().parent.parent / "data" / "default.yaml").read_text(encoding="utf-8")
        file = DEFAULT_SPEC
    else:
        text, file = read_spec_text(path)
    data, where = _parse_yaml(text, file)
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"a {type(data).__name__} ({data!r})"
        raise SpecError(f"the document is {kind}; expected a mapping of spec keys (target, amplitude, ...)",
                        file=file, line=1)
    return data, where


DEFAULT_SPEC = "<packaged default spec>"


#: an override longer than this is shortened where an error names it
_SHOWN_OVERRIDE = 60


def override_source(item: str) -> str:
    """Where errors in a ``--set KEY=VALUE`` override point: ``--set KEY=VALUE`` itself
    (a long value shortened to :data:`_SHOWN_OVERRIDE` characters with ``...``)."""
    item = item.strip()
    if len(item) > _SHOWN_OVERRIDE:
        item = item[:_SHOWN_OVERRIDE - 3] + "..."
    return f"--set {item}"


def apply_overrides(data: dict, where: SourceMap, overrides: list[str] | tuple[str, ...]) -> dict:
    """Apply ``key.path=value`` overrides (values parsed as YAML) to a spec mapping.

    Each key set is located at ``--set KEY=VALUE`` in ``where`` (not at the file's
    line), so that an error in it names the option::

        error: --set correlation=2: correlation: must satisfy -1 < r < 1, got 2
    """
    data = _deep_copy(data)
    for item in overrides:
        if "=" not in item:
            raise SpecError(f"expected key=value, got {item!r}", file="--set")
        key, text = item.split("=", 1)
        key = key.strip()
        source = override_source(item)
        value = parse_value(text, source, key) if text.strip() else None
        parts = key.split(".")
        if not all(parts):
            raise SpecError(f"expected a dotted key such as amplitude.min, got {key!r}", file=source)
        set_key(data, where, tuple(parts), value, source)
    return data


def set_key(data: dict, where: SourceMap, path: tuple, value: object, source: str) -> None:
    """Set ``data[path]`` (creating mappings on the way) and record ``source`` for the key.

    ``source`` (``--set`` or a command-line flag) is where errors in the value will
    point. A key on the way that holds something else than a mapping is an error.
    """
    node = data
    for i, p in enumerate(path[:-1]):
        child = node.get(p)
        if child is None:
            child = node[p] = {}
            where.lines[path[:i + 1]] = (source, None)  # a mapping made here: its errors point at the source
        elif not isinstance(child, dict):
            file, line = where.locate(path[:i + 1])
            raise SpecError(f"is not a mapping (so {'.'.join(path)} cannot be set from {source}), got {child!r}",
                            file=file, line=line, key=".".join(path[:i + 1]))
        node = child
    node[path[-1]] = value
    _mark_subtree(where, path, value, source)


def _mark_subtree(where: SourceMap, path: tuple, value: object, source: str) -> None:
    where.lines[path] = (source, None)
    for k in [k for k in where.lines if len(k) > len(path) and k[: len(path)] == path]:
        del where.lines[k]
    if isinstance(value, dict):
        for k, v in value.items():
            _mark_subtree(where, path + (str(k),), v, source)


def _deep_copy(v):
    if isinstance(v, dict):
        return {k: _deep_copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_deep_copy(x) for x in v]
    return v
