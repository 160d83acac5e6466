"""What reaches a terminal: ASCII fallbacks, closed streams, COLUMNS, long values cut.

The CLI (:mod:`gyrocalc.cli`) wraps ``sys.stdout`` and ``sys.stderr`` in
:class:`TextFilter` for the duration of a command: text that the stream's encoding
cannot encode (``PYTHONIOENCODING=ascii``, ``LC_ALL=C``, cp1252 consoles) is written
with readable ASCII stand-ins (``µ`` -> ``u``, ``°`` -> ``deg``, ``≤`` -> ``<=``,
``✓`` -> ``OK``, ...). The decision is the codec's (an encode error handler), per
character, never a guess from ``LANG``: a cp1252 console keeps ``µ``, ``°`` and ``±``.
A stream that Python found closed at start-up (``>&-``) is a :class:`ClosedStream`.
Files written with ``-o`` do not pass through here and stay UTF-8.

Pure text and stream plumbing: no printing of its own, no click or rich imports.
"""

from __future__ import annotations

import codecs
import errno
import io
import os
import unicodedata

__all__ = ["ASCII", "ClosedStream", "TextFilter", "MIN_COLUMNS", "MAX_COLUMNS", "shorten", "shorten_message",
           "terminal_environ", "terminal_columns", "to_ascii"]

#: stand-ins for the characters gyrocalc prints (units, tables, notes, help) and a few
#: common look-alikes in user text; Greek letters not listed are spelt by name, box
#: drawings become ``-``, ``|`` and ``+``, anything else a ``\xNN`` or ``\uHHHH`` escape
ASCII = {
    "\u00b5": "u",  # MICRO SIGN
    "\u03bc": "u",  # GREEK SMALL LETTER MU (written for micro)
    "\u00b0": "deg",
    "\u00b1": "+/-",
    "\u00d7": "x",
    "\u00f7": "/",
    "\u00b7": ".",
    "\u00b2": "^2",
    "\u00b3": "^3",
    "\u00b9": "^1",
    "\u00a0": " ",  # NO-BREAK SPACE
    "\u2009": " ",  # THIN SPACE
    "\u202f": " ",  # NARROW NO-BREAK SPACE
    "\u2010": "-", "\u2011": "-", "\u2012": "-", "\u2013": "-", "\u2014": "-", "\u2015": "-",
    "\u2212": "-",  # MINUS SIGN
    "\u2018": "'", "\u2019": "'", "\u201c": '"', "\u201d": '"',
    "\u2026": "...",
    "\u2022": "*",
    "\u2032": "'",  # PRIME (arcminute)
    "\u2033": '"',  # DOUBLE PRIME (arcsecond)
    "\u2190": "<-", "\u2192": "->", "\u2194": "<->", "\u21d2": "=>",
    "\u221a": "sqrt",
    "\u221e": "inf",
    "\u2248": "~",
    "\u2260": "!=",
    "\u2264": "<=",
    "\u2265": ">=",
    "\u2713": "OK", "\u2714": "OK",
    "\u2717": "FAIL", "\u2718": "FAIL",
    "\u26a0": "!",
}


def _stand_in(text: str, i: int) -> tuple[str, int]:
    """The ASCII for ``text[i]`` (and the index after what it replaces)."""
    ch = text[i]
    if ch == "\u221a" and text.startswith("Hz", i + 1):
        return "sqrt(Hz)", i + 3
    if ch == "\u00b0":  # 30° -> 30 deg
        return (" deg" if i > 0 and text[i - 1].isascii() and text[i - 1].isdigit() else "deg"), i + 1
    if ch in ASCII:
        return ASCII[ch], i + 1
    code = ord(ch)
    if 0xDC80 <= code <= 0xDCFF:  # a byte that was not UTF-8 (a file name, surrogateescape)
        return f"\\x{code - 0xDC00:02x}", i + 1
    name = unicodedata.name(ch, "")
    if name.startswith("GREEK ") and " LETTER " in name:
        letter = name.split(" LETTER ", 1)[1].split()[0].lower()
        letter = letter.capitalize() if "CAPITAL" in name else letter
        # σα -> sigma_alpha: a letter after a letter is joined by "_"
        return ("_" + letter if i > 0 and text[i - 1].isalpha() else letter), i + 1
    if name.startswith("BOX DRAWINGS"):
        return ("-" if "HORIZONTAL" in name and "VERTICAL" not in name else
                "|" if "VERTICAL" in name and "HORIZONTAL" not in name else "+"), i + 1
    # anything else (a user's value: an accented letter, a full-width digit) as Python
    # escapes it, so that it cannot be mistaken for the ASCII it resembles
    return (f"\\x{code:02x}" if code <= 0xFF else f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}"), i + 1


def _on_encode_error(exc):
    if not isinstance(exc, UnicodeEncodeError):  # pragma: no cover - only registered for encoding
        raise exc
    text, i, out = exc.object, exc.start, []
    while i < exc.end:
        s, i = _stand_in(text, i)
        out.append(s)
    return "".join(out), i


_ERRORS = "gyrocalc.ascii"
codecs.register_error(_ERRORS, _on_encode_error)


def to_ascii(text: str, encoding: str = "ascii") -> str:
    """``text`` with every character ``encoding`` cannot encode replaced by its ASCII stand-in.

    Parameters
    ----------
    text : str
        What is to be written.
    encoding : str
        The stream's encoding (``ascii``, ``cp1252``, ``utf-8``, ...).

    Returns
    -------
    str
        ``text`` itself when ``encoding`` can encode it all.
    """
    if text.isascii():
        return text
    try:
        text.encode(encoding)
        return text
    except UnicodeEncodeError:
        return text.encode(encoding, errors=_ERRORS).decode(encoding)
    except LookupError:  # an encoding Python does not know: plain ASCII is safe
        return text.encode("ascii", errors=_ERRORS).decode("ascii")


class TextFilter:
    """A text stream that writes what its encoding cannot encode as ASCII stand-ins.

    Everything but :meth:`write` is the wrapped stream's (``isatty``, ``fileno``,
    ``encoding``, ...), except ``buffer``: hidden, so that click writes text here
    instead of re-encoding an ASCII stream's bytes as UTF-8. With ``drop_on_error``
    (stderr) a write or flush that fails (a descriptor closed by ``2>&-``, a reader
    gone) drops the text, then everything after it: notes and warnings cannot be shown,
    the exit status still tells the result.
    """

    def __init__(self, stream, drop_on_error: bool = False):
        self._stream = stream
        self._drop_on_error = drop_on_error
        self._broken = False
        encoding = getattr(stream, "encoding", None) or "utf-8"
        try:
            self._encoding = codecs.lookup(encoding).name
        except LookupError:
            self._encoding = "ascii"

    @property
    def wrapped(self):
        return self._stream

    def write(self, text: str) -> int:
        if isinstance(text, (bytes, bytearray)):
            # click >= 8.5 echoes bytes (its completion script) to a stream without a
            # buffer as bytes: they are UTF-8 text, written as text is
            text = bytes(text).decode("utf-8", errors="replace")
        if not isinstance(text, str):
            raise TypeError(f"write() argument must be str, not {type(text).__name__}")
        if not text.isascii():
            text = to_ascii(text, self._encoding)
        if self._broken:
            return len(text)
        try:
            return self._stream.write(text)
        except OSError:
            if not self._drop_on_error:
                raise
            self._broken = True
            return len(text)

    def flush(self) -> None:
        if self._broken:
            return
        try:
            self._stream.flush()
        except OSError:
            if not self._drop_on_error:
                raise
            self._broken = True

    def writelines(self, lines) -> None:
        for line in lines:
            self.write(line)

    def __getattr__(self, name):
        if name == "buffer":
            raise AttributeError(name)
        return getattr(self._stream, name)


class ClosedStream(io.TextIOBase):
    """Standard output or error that was closed when the process started (``>&-``).

    Writing text to it is an ``OSError`` (``EBADF``) as writing to a closed descriptor
    is, unless ``discard``: then the text is dropped (a closed stderr: its notes and
    warnings were not wanted, and the exit status still tells an error). An empty
    write, a flush and ``isatty`` succeed (click probes a stream with them).
    """

    def __init__(self, name: str, discard: bool = False):
        super().__init__()
        self._name = name
        self._discard = discard

    @property
    def name(self) -> str:
        return self._name

    @property
    def encoding(self) -> str:
        return "utf-8"

    def writable(self) -> bool:
        return True

    def isatty(self) -> bool:
        return False

    def fileno(self) -> int:
        raise io.UnsupportedOperation(f"{self._name} is closed")

    def flush(self) -> None:
        pass

    def write(self, text) -> int:
        if not isinstance(text, str):
            raise TypeError(f"write() argument must be str, not {type(text).__name__}")
        if text and not self._discard:
            raise OSError(errno.EBADF, f"{self._name} is closed")
        return len(text)


#: the narrowest and widest COLUMNS honoured: a smaller width is raised to MIN_COLUMNS
#: (the tables fold or drop columns down to it), a larger one lowered to MAX_COLUMNS
MIN_COLUMNS = 40
MAX_COLUMNS = 1000


def _dimension(value: str | None, low: int, high: int) -> int | None:
    """A COLUMNS or LINES value clamped to ``[low, high]``; ``None`` when unusable
    (unset, empty, zero, negative, or not ASCII digits such as ``²`` or ``abc``)."""
    if value is None:
        return None
    value = value.strip()
    if not value or not value.isascii() or not value.isdigit():
        return None
    n = int(value[:12])  # 99999999999 and longer: the cap, without a huge integer
    return None if n == 0 else min(max(n, low), high)


def terminal_columns(environ=None) -> int | None:
    """The width that ``COLUMNS`` sets [characters], clamped to [MIN_COLUMNS, MAX_COLUMNS];
    ``None`` when COLUMNS is unset or unusable (then it is ignored, as if unset)."""
    return _dimension((os.environ if environ is None else environ).get("COLUMNS"), MIN_COLUMNS, MAX_COLUMNS)


def terminal_environ(environ=None) -> dict:
    """``environ`` for rich: COLUMNS and LINES clamped, or dropped when unusable."""
    env = dict(os.environ if environ is None else environ)
    for key, low, high in (("COLUMNS", MIN_COLUMNS, MAX_COLUMNS), ("LINES", 5, 10_000)):
        n = _dimension(env.pop(key, None), low, high)
        if n is not None:
            env[key] = str(n)
    return env


#: a value in a message longer than this is cut to its first HEAD and last TAIL characters
SHORTEN_HEAD = 60
SHORTEN_TAIL = 20
SHORTEN_OVER = SHORTEN_HEAD + SHORTEN_TAIL + 20
#: a whole message longer than this is cut in its middle
MESSAGE_MAX = 600


def shorten(text: str, head: int = SHORTEN_HEAD, tail: int = SHORTEN_TAIL) -> str:
    """``text`` cut to its first ``head`` and last ``tail`` characters around ``...`` when
    it is more than ``head + tail + 20`` characters long (a path or value in a message).

    Examples
    --------
    >>> shorten("a" * 8000)[:5], len(shorten("a" * 8000))
    ('aaaaa', 83)
    """
    text = str(text)
    if len(text) <= head + tail + 20:
        return text
    return text[:head] + "..." + text[-tail:]


def shorten_message(message: str) -> str:
    """An error message with every over-long word (a run without spaces: a path, a value)
    cut by :func:`shorten`, and the whole cut in its middle beyond MESSAGE_MAX characters."""
    message = str(message)
    if len(message) <= SHORTEN_OVER:
        return message
    words = message.split(" ")
    message = " ".join(shorten(w) for w in words)
    if len(message) > MESSAGE_MAX:
        message = shorten(message, MESSAGE_MAX - 200, 180)
    return message
