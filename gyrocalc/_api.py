"""Argument checks of the Python API's entry points (private; pure)."""

from __future__ import annotations

import os
from collections.abc import Mapping

from .errors import InputTypeError


def document_source(obj, what: str, *, spec_class=None, default: bool = True, mapping: bool = True):
    """The document an entry point reads: a path, a mapping, or None (the packaged default).

    Parameters
    ----------
    obj : str or os.PathLike or Mapping or None
        What the caller passed. A str or path-like is a file name (``-``: standard
        input); a mapping is the document itself (copied to a dict); None the packaged
        default. Anything else, an int in particular (which ``open`` would take as a file
        descriptor, reading standard input for 0 and closing the caller's stdout for 1),
        is refused.
    what : str
        The parameter's name, for the message.
    spec_class : type, optional
        An already validated object accepted as it is (``Spec`` for ``solve``).
    default : bool
        None is accepted (the packaged default spec); False where there is no default
        document (a design or a sweep file).
    mapping : bool
        A mapping is accepted; False where only a file is (reading a document).

    Returns
    -------
    str or os.PathLike or dict or None or spec_class instance

    Raises
    ------
    InputTypeError
        For any other type.
    """
    if (obj is None and default) or isinstance(obj, (str, os.PathLike)):
        return obj
    if spec_class is not None and isinstance(obj, spec_class):
        return obj
    if mapping and isinstance(obj, Mapping):
        return dict(obj)
    kinds = ["a path (str or os.PathLike)"] + ([f"a {spec_class.__name__}"] if spec_class is not None else []) + \
        ["a mapping"] * mapping + ["None (the packaged default)"] * default
    kinds = ", ".join(kinds[:-1]) + " or " + kinds[-1] if len(kinds) > 1 else kinds[0]
    raise InputTypeError(f"expected {kinds}, got {type(obj).__name__} {shown_value(obj)}", key=what)


def shown_value(value) -> str:
    """``repr(value)`` for an error message, cut to 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
