"""Exception types. Every error a user can cause is a :class:`GyrocalcError`."""

from __future__ import annotations

from enum import IntEnum

__all__ = ["ExitStatus", "GyrocalcError", "UnitError", "SpecError", "InputTypeError"]


class ExitStatus(IntEnum):
    """Process exit codes (0 ok, 1 a check failed, 2 bad input, 3 an internal error; 129 and 143: SIGHUP and SIGTERM, cleaned up; 130 interrupted).

    1 is the design's verdict only (``check`` fails, ``simulate`` misses, ``solve
    --fail-if-infeasible`` has an infeasible point), never a failure of the tool.
    """

    OK = 0
    CHECK_FAILED = 1
    BAD_INPUT = 2
    #: an exception that is not one of the handled failures: a bug in gyrocalc
    INTERNAL = 3
    INTERRUPTED = 130
    #: 128 + the signal's number, as a shell reports a process killed by it
    HANGUP = 129
    TERMINATED = 143


class GyrocalcError(Exception):
    """Base class of the errors gyrocalc raises on bad input."""


class UnitError(GyrocalcError, ValueError):
    """A quantity that cannot be parsed: malformed, unknown unit, wrong kind, not finite."""


class SpecError(GyrocalcError, ValueError):
    """A spec that does not validate, located in its file.

    Parameters
    ----------
    message : str
        What was wrong and what was expected, including the offending value.
    file : str, optional
        The spec file (or ``--set``/``--flag`` for command-line values).
    line : int, optional
        1-based line in ``file``.
    key : str, optional
        Dotted key path, e.g. ``amplitude.min``.
    value : object, optional
        The offending value, as written.
    """

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 key: str | None = None, value: object = None):
        self.message = message
        self.file = file
        self.line = line
        self.key = key
        self.value = value
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.file:
            where = self.file + (f":{self.line}" if self.line else "") + ": "
        key = f"{self.key}: " if self.key else ""
        return f"{where}{key}{self.message}"


class InputTypeError(SpecError, TypeError):
    """An argument of the Python API of the wrong type (e.g. ``gyrocalc.solve(1)``).

    A :class:`SpecError` (so a :class:`GyrocalcError` and a :class:`ValueError`, which
    every bad input of the package is) and a :class:`TypeError`, which is what Python
    code expects of a wrong type: ``except TypeError``, ``except ValueError`` and
    ``except GyrocalcError`` all catch it (as numpy's ``AxisError`` is both a
    ``ValueError`` and an ``IndexError``).
    """
