"""The command line's inputs: spec and design files (``-``: standard input), ``--set`` and the query flags."""

from __future__ import annotations

import click

from ..errors import GyrocalcError
from .options import DESIGN_FLAG_KEYS, QUERY_FLAGS, flag

#: the help of a command's spec file argument (``-``: standard input)
STDIN_NOTE = "`-` reads the file from standard input."


def input_files() -> list:
    """The current command's input files (an output must not overwrite them)."""
    ctx = click.get_current_context(silent=True)
    params = ctx.params if ctx is not None else {}
    files = [params.get(k) for k in ("spec_file", "sweep_file")]
    files += list(params.get("design_files") or ())
    return [f for f in files if f]


def quantity(option: str, value, kind: str) -> float:
    """A flag's value parsed as a quantity of ``kind`` in SI units; an error names the flag."""
    from ..errors import SpecError
    from ..units import parse_quantity

    try:
        return parse_quantity(value, kind)
    except GyrocalcError as exc:
        raise SpecError(str(exc), file=option) from None


def is_bare(text: str) -> bool:
    """Whether ``text`` is a number without a unit."""
    try:
        float(text)
    except ValueError:
        return False
    return True


def _drop(data: dict, where, path: tuple) -> None:
    """Remove ``data[path]`` (and its lines) if it is there: a key a flag replaces."""
    node = data
    for p in path[:-1]:
        node = node.get(p) if isinstance(node, dict) else None
        if not isinstance(node, dict):
            return
    if isinstance(node, dict) and path[-1] in node:
        del node[path[-1]]
        for k in [k for k in where.lines if k[:len(path)] == path]:
            del where.lines[k]


def document(spec_file, overrides, flags: dict, *, query: bool = True, design: bool = False):
    """The document a command reads: the file, its ``--set`` overrides, then the query flags.

    Parameters
    ----------
    spec_file : str or None
        A YAML file, ``-`` for standard input (named ``<stdin>`` in errors), or None:
        the packaged default, or with ``query`` and flags a spec of the flags alone.
    overrides : sequence of str
        ``--set KEY=VALUE`` strings.
    flags : dict
        The query flags' values by name (:data:`~gyrocalc.cli.options.QUERY_FLAGS`);
        None, () or False: not given.
    query : bool
        Flags without a spec file make a spec of their own (solve's terminal query).
    design : bool
        The command reads design files: in a document with a ``design:`` block, the
        flags of :data:`~gyrocalc.cli.options.DESIGN_FLAG_KEYS` set the design's keys.

    Returns
    -------
    (dict, SourceMap, str)
        The mapping, where each key came from, and the source's name.
    """
    from ..errors import SpecError
    from ..spec import apply_overrides, set_key

    given = {k: v for k, v in flags.items() if v not in (None, (), False)}
    if "noise_floor" in given and "noise_density" in given:
        raise SpecError("give the front end's noise once: --noise-floor or --noise-density, not both",
                        file="--noise-density")
    data, where, source = _read(spec_file, overrides, given, query)
    data = apply_overrides(data, where, overrides)
    in_design = design and isinstance(data.get("design"), dict)
    for name, path, _ in QUERY_FLAGS:
        if name in given:
            path, value = _flag_key(data, where, name, path, given=given, in_design=in_design)
            set_key(data, where, path, value, flag(name))
    return data, where, source


def _read(spec_file, overrides, given: dict, query: bool):
    """The file's mapping, its source map and name; with ``query`` and flags but no file,
    an empty document named "command line" (the flags it needs checked first)."""
    from ..errors import SpecError
    from ..spec import SourceMap, load_document

    if spec_file is None and given and query:
        set_keys = {o.split("=", 1)[0].strip() for o in overrides}
        set_top = {k.split(".")[0] for k in set_keys}
        missing = [flag(name) for name in ("target", "amplitude") if name not in given and name not in set_top]
        if ("noise_floor" not in given and "noise_density" not in given and "noise_floor" not in set_top
                and "front_end.noise_density" not in set_keys):
            missing.append("--noise-floor (or --noise-density)")
        if "correlation" not in given and "correlation" not in set_top:
            missing.append("--correlation")
        if missing:
            raise SpecError(f"a query without a spec file needs {', '.join(missing)} (or give a spec file)",
                            file="command line")
        return {}, SourceMap("command line", {(): ("command line", None)}), "command line"
    from .._io import display_name

    data, where = load_document(spec_file)
    return data, where, display_name(where.file)  # reports show a name with control or non-UTF-8 bytes escaped


def _flag_value(name: str, value):
    """A query flag's value as the spec writes it (``--rotation``, the amplitude range, the floors)."""
    from ..errors import SpecError
    from ..units import parse_amplitude_range

    if name == "rotation":
        return "rotation"
    if name == "amplitude":
        try:
            lo, hi = parse_amplitude_range(value)
        except GyrocalcError as exc:
            raise SpecError(str(exc), file=flag(name)) from None
        return {"min": lo, "max": hi}
    if name == "noise_floor":
        return list(value) if len(value) > 1 else value[0]
    return value


def _flag_key(data: dict, where, name: str, path: tuple, *, given: dict, in_design: bool):
    """The key a query flag sets and its value; the keys it replaces are dropped."""
    from ..errors import SpecError

    value = _flag_value(name, given[name])
    if in_design and name in DESIGN_FLAG_KEYS:
        path = DESIGN_FLAG_KEYS[name]
        if isinstance(value, list):
            raise SpecError(f"a design has one noise floor; give {flag(name)} once, got {len(value)}",
                            file=flag(name))
        if name == "noise_floor":
            _drop(data, where, ("design", "noise_density"))
        elif name == "noise_density":
            _drop(data, where, ("design", "noise_floor"))
    elif name == "noise_floor":
        _drop(data, where, ("front_end", "noise_density"))
    elif name == "noise_density":
        _drop(data, where, ("noise_floor",))
    elif name == "sample_rate" and "samples" not in given:
        _drop(data, where, ("adc", "samples_per_estimate"))  # the rates give M
    elif name == "bandwidth":
        adc = data.get("adc")
        if isinstance(adc, dict) and adc.get("sample_rate") is not None:
            # the read-out timing's bandwidth: it replaces the spec's estimate rate
            path = ("readout", "bandwidth")
            _drop(data, where, ("readout", "estimate_rate"))
            _drop(data, where, ("front_end", "bandwidth"))
    return path, value


def load(spec_file, overrides, flags: dict, extra_blocks=(), *, query: bool = True, with_document: bool = False):
    """Build a validated spec from a file (or the default, or flags alone) and overrides.

    With ``query``, flags without a spec file make a spec of their own (a terminal
    query); otherwise they patch the spec file or the packaged default. Returns the
    spec, its source's name, the ``extra_blocks`` taken out of the document and the
    source map (and with ``with_document`` the document as read, a copy, last).
    """
    import copy

    from ..spec import validate_spec

    data, where, source = document(spec_file, overrides, flags, query=query)
    blocks = {k: data.pop(k) for k in extra_blocks if k in data}
    kept = copy.deepcopy(data) if with_document else None
    spec = validate_spec(data, where)
    return (spec, source, blocks, where) + ((kept,) if with_document else ())


def load_spec_or_design(spec_file, overrides, flags: dict):
    """A spec file or a design file (its ``design:`` block given the design flags):
    ``(spec, design or None, source map, source name)``."""
    data, where, source = document(spec_file, overrides, flags, query=False, design=True)
    if data.get("design") is not None:
        # a design file: its bits, noise and systematic terms (flags set the design's keys)
        from ..checks import design_from_document

        spec, design = design_from_document(data, where)
        return spec, design, where, source
    from ..spec import validate_spec

    data.pop("design", None)
    return validate_spec(data, where), None, where, source
