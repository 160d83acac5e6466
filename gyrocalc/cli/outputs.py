"""The command line's outputs: formats, ``-o`` files, the terminal, one-line errors and exit statuses.

Exit status: 0 success or check passed (also when the reader of a pipe closed it early),
1 the design's verdict only (a check failed, simulate's verdict "misses", or "inconclusive"
with ``--strict``, an infeasible point with ``solve --fail-if-infeasible``), 2 bad input or
usage (or output that cannot be written), 3 an internal error (any other exception: a bug,
one line on stderr with the exception's type and text), 130 interrupted (Ctrl-C),
143 SIGTERM, 129 SIGHUP. Errors are one line on stderr (click's usage errors too), a long
value in them cut to its first 60 and last 20 characters; ``--traceback`` shows the Python
traceback instead (an internal error's on stderr, still exit 3).

Any terminal (see gyrocalc._terminal): what the stream's encoding cannot encode is
written in ASCII (u, deg, <=, ->, OK, FAIL, sqrt, +/-); a closed stdout is exit 2 with
one line on stderr, a closed stderr drops the notes and keeps the status. COLUMNS is
honoured between 40 and 1000 (a smaller width is raised to 40, a larger lowered to
1000) and ignored when it is not a positive number in ASCII digits.
"""

from __future__ import annotations

import os
import sys

import click

from ..errors import ExitStatus, GyrocalcError
from .inputs import input_files

# ---------------------------------------------------------------------------------------
# signals: SIGTERM and SIGHUP end a command as Ctrl-C does


class Signalled(BaseException):
    """SIGTERM or SIGHUP, raised in the main thread so that cleanup runs as for Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _on_signal(signum, frame):
    import signal

    for sig in _CAUGHT_SIGNALS:  # a second signal must not interrupt the cleanup
        signal.signal(sig, signal.SIG_IGN)
    raise Signalled(signum)


def _catch_signals():
    """Route SIGTERM and SIGHUP to :class:`Signalled`; returns the handlers to restore."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return {}
    old = {}
    for sig in _CAUGHT_SIGNALS:
        try:
            old[sig] = signal.signal(sig, _on_signal)
        except (OSError, ValueError):  # pragma: no cover - platforms without the signal
            pass
    return old


def _restore_signals(old) -> None:
    import signal

    for sig, handler in old.items():
        signal.signal(sig, handler)


def _names_of_signals():
    import signal

    return tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


_CAUGHT_SIGNALS = _names_of_signals()


# ---------------------------------------------------------------------------------------
# the terminal: wrapped streams, messages on stderr, rich consoles


def _silence_stdout() -> None:
    """Point fd 1 at /dev/null, so that the interpreter's final flush of a broken or full
    stdout neither prints "Exception ignored" nor changes the exit status."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def say(text: str) -> None:
    """One message on stderr: control characters escaped (a file name with ESC in it must
    not drive the terminal, see gyrocalc._io.escape_characters), over-long values cut
    (gyrocalc._terminal.shorten)."""
    from .._io import escape_characters
    from .._terminal import shorten_message

    try:
        click.echo(shorten_message(escape_characters(text)), err=True)
    except OSError:  # stderr is gone too: the exit status says it
        pass


def _terminal_streams():
    """Wrap stdout and stderr for a command (see gyrocalc._terminal); returns what to restore.

    A stream the process started without (``>&-``: ``None``) becomes a
    :class:`~gyrocalc._terminal.ClosedStream`: output to a closed stdout is an error
    (exit 2, the message on stderr) and not a traceback, notes and warnings to a closed
    stderr (or one whose writes fail) are dropped (the exit status is the command's);
    any other stream is a :class:`~gyrocalc._terminal.TextFilter`, which writes what its
    encoding cannot encode as ASCII.
    """
    from .._terminal import ClosedStream, TextFilter

    old = (sys.stdout, sys.stderr)
    new = []
    for stream, name in zip(old, ("standard output", "standard error")):
        if stream is None:
            new.append(ClosedStream(name, discard=name == "standard error"))
        elif isinstance(stream, (TextFilter, ClosedStream)):
            new.append(stream)
        else:
            new.append(TextFilter(stream, drop_on_error=name == "standard error"))
    sys.stdout, sys.stderr = new
    return old


def console(stderr: bool = False):
    """A rich console on stdout (or stderr) that fits the terminal, or does not wrap values when piped."""
    from rich.console import Console

    class _Console(Console):
        def on_broken_pipe(self) -> None:
            # rich exits 1 on a broken pipe; here that would mean "a check failed"
            self.quiet = True
            raise BrokenPipeError(32, "Broken pipe")

    Console = _Console  # noqa: N806
    from .._terminal import terminal_environ

    stream = sys.stderr if stderr else sys.stdout
    # COLUMNS and LINES as rich reads them, clamped (a tiny width raised to MIN_COLUMNS) or
    # dropped when unusable (0, -5, abc, a non-ASCII digit): never an empty table, never a traceback
    environ = terminal_environ()
    if stream.isatty() or "COLUMNS" in environ:
        # a terminal, or a width given by COLUMNS: tables fit it, text wraps at words
        return Console(stderr=stderr, highlight=False, _environ=environ)
    # piped or redirected: no hard wrapping in the middle of a value (grep, logs)
    return Console(stderr=stderr, highlight=False, soft_wrap=True, width=200, _environ=environ)


def notes(messages) -> None:
    """Notes on stderr (see :func:`_messages`)."""
    _messages("note", messages)


def warn(messages) -> None:
    """Warnings on stderr (see :func:`_messages`)."""
    _messages("warning", messages)


def _messages(prefix: str, messages) -> None:
    """Warnings and notes on stderr, wrapped at words on a terminal (one line each when piped)."""
    messages = list(messages)
    if not messages:
        return
    from ..report import wrap_message

    for m in messages:
        try:
            click.echo(wrap_message(prefix, m, sys.stderr), err=True)
        except OSError:  # stderr closed (2>&-) or its reader gone: the result stands
            return


# ---------------------------------------------------------------------------------------
# the output model: --format (any case) and -o FILE, the format implied by FILE's extension

#: file extensions and the format each implies (``-o`` without ``--format``)
SUFFIX_FORMATS = {".json": "json", ".jsonl": "jsonl", ".yaml": "yaml", ".yml": "yaml", ".csv": "csv",
                  ".txt": "table", ".table": "table"}


def to_stdout(output) -> bool:
    """Whether an output option means standard output: not given, or ``-``."""
    return output is None or output == "-"


def check_output(path, option: str):
    """An output's target, checked before any work (folder, kind of file, not an input);
    ``None`` for standard output (the option not given, or ``-``)."""
    if to_stdout(path):
        return None
    from .._io import resolve_output

    return resolve_output(path, option, input_files())


def emit(text: str, output: str | None, option: str = "-o") -> None:
    """Write machine-readable output to a file (atomically, see gyrocalc._io) or stdout (``-`` too)."""
    if not to_stdout(output):
        from .._io import write_atomic

        notes(write_atomic(output, text, option=option, inputs=input_files()))
    else:
        click.echo(text, nl=False)


def output_format(command: str, fmt, output, formats, default: str):
    """The output format from ``--format`` and ``-o``'s extension; checks ``-o`` before any work.

    ``--format`` wins when the extension agrees with it (or is not one of
    :data:`SUFFIX_FORMATS`); a known extension that disagrees is an error naming both.
    Without ``--format``, the extension decides; a stream (``/dev/stdout``, a fifo)
    without a known extension gets ``default``; any other file an error.
    """
    from pathlib import Path

    if to_stdout(output):
        return fmt or default
    target = check_output(output, "-o")
    suffix = Path(str(output)).suffix.lower()
    implied = SUFFIX_FORMATS.get(suffix)
    if fmt is not None:
        if implied is not None and implied != fmt:
            raise GyrocalcError(f"--format {fmt} disagrees with -o {output} ({suffix} means {implied}); "
                                "drop --format or change the extension")
        return fmt
    known = ", ".join(s for s, f in SUFFIX_FORMATS.items() if f in formats)
    if implied is None:
        if target.kind == "stream":
            return default
        what = f"its extension {suffix!r}" if suffix else "a name without an extension"
        raise GyrocalcError(f"-o {output}: cannot tell the format from {what}; give --format "
                            f"({', '.join(formats)}) or one of the extensions {known}")
    if implied not in formats:
        raise GyrocalcError(f"-o {output}: `gyrocalc {command}` does not write {implied} (a {suffix} file); "
                            f"it writes {', '.join(formats)} ({known})")
    return implied


def write_result(fmt: str, output, *, table=None, data=None, csv=None) -> None:
    """Emit a command's result: ``table(console)`` renders it, ``data`` is its JSON/YAML
    mapping, ``csv()`` gives its flat ``(rows, keys)``; to ``output`` (atomically) or stdout."""
    if fmt == "table":
        if not to_stdout(output):
            from ..report import render_text

            emit(render_text(lambda _, console: table(console), None), output)
        else:
            table(console())
    elif fmt in ("json", "yaml"):
        from ..report import dumps

        emit(dumps(data, fmt), output)
    elif fmt == "csv":
        from ..report import rows_to_csv

        emit(rows_to_csv(*csv()), output)
    else:  # pragma: no cover - the commands' choices exclude it
        raise ValueError(f"unknown format {fmt!r}")


def write_rows(out, target, writer) -> None:
    """``writer(fh)`` into ``target`` of the :class:`~gyrocalc._io.Outputs` ``out``, or to stdout (``None``)."""
    if target is not None:
        out.write(target, writer)
    else:
        writer(sys.stdout)


# ---------------------------------------------------------------------------------------
# running a command: one-line errors and exit statuses

#: the exit status a command has decided before its output is written (check's and
#: simulate's verdicts, solve --fail-if-infeasible)
RESULT = [ExitStatus.OK]


class _WriteFailed(Exception):
    """An OSError while a command ran, kept from click (which exits 1 on EPIPE)."""

    def __init__(self, exc: OSError):
        super().__init__(str(exc))
        self.exc = exc


def _click_error_line(exc) -> str:
    """click's usage error as one line: "error: Invalid value for '--seed': ...", without
    its "Usage:" and "Try ... --help" lines (``--help`` itself is unchanged)."""
    message = " ".join(exc.format_message().split())
    return f"error: {message}"


#: the failures a command ends with as a one-line error and an exit status (:func:`_exit_status`)
_HANDLED = (click.ClickException, click.Abort, KeyboardInterrupt, Signalled, GyrocalcError, OSError,
            _WriteFailed)


class Group(click.Group):
    """A click group that turns known failures into one-line errors and exit codes."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except OSError as exc:
            # click turns EPIPE into exit status 1, which means "a check failed" here
            raise _WriteFailed(exc) from exc
        except KeyboardInterrupt:
            import signal

            raise Signalled(signal.SIGINT) from None  # click would print an empty line first

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        argv = list(sys.argv[1:] if args is None else args)
        RESULT[0] = ExitStatus.OK
        show_tb = "--traceback" in argv
        old_signals = _catch_signals()
        old_streams = _terminal_streams()
        try:
            code = self._run(argv, prog_name or "gyrocalc", complete_var, **extra)
        except _HANDLED as exc:
            code = _exit_status(exc, show_tb)
        except Exception as exc:  # whatever else is a bug: exit 3, never 1 ("a check failed")
            code = _internal_error(exc, show_tb)
        finally:
            _restore_signals(old_signals)
            sys.stdout, sys.stderr = old_streams
        if standalone_mode:
            sys.exit(int(code))
        return int(code)

    def _run(self, argv, prog_name, complete_var, **extra):
        """click's main on ``argv`` without its own error handling; the command's exit status."""
        import warnings

        with warnings.catch_warnings():
            # numpy's floating-point RuntimeWarnings are not for the user (results that
            # would be NaN or inf are refused or reported); a run that asked for warnings
            # as errors (-W error, the test suite) keeps them
            if not any(f[0] == "error" for f in warnings.filters):
                warnings.simplefilter("ignore", RuntimeWarning)
            rv = super().main(argv, prog_name, complete_var, standalone_mode=False, **extra)
        code = rv if isinstance(rv, int) else ExitStatus.OK
        sys.stdout.flush()
        return code


def _exit_status(exc, show_tb: bool) -> int:
    """The exit status of a command that raised ``exc``, its one-line error said on stderr;
    with ``--traceback`` (``show_tb``) the exception goes on, but for click's usage errors,
    a closed pipe and help."""
    import errno
    import signal

    if isinstance(exc, click.exceptions.NoArgsIsHelpError):  # pragma: no cover - click >= 8.2
        click.echo(exc.ctx.get_help())
        return ExitStatus.OK
    if isinstance(exc, click.ClickException):
        say(_click_error_line(exc))
        return ExitStatus.BAD_INPUT if exc.exit_code not in (0, 1) else exc.exit_code
    if isinstance(exc, (OSError, _WriteFailed)):
        exc = exc.exc if isinstance(exc, _WriteFailed) else exc
        if exc.errno == errno.EPIPE:
            # `gyrocalc ... | head`: the reader has what it wanted; nothing is wrong
            # (a check's verdict, known before its report was cut, still counts)
            _silence_stdout()
            return RESULT[0]
        if show_tb:
            raise exc
        _silence_stdout()
        if exc.filename:
            say(f"error: {exc.filename}: {exc.strerror or exc}")
        else:  # a write to stdout (the only file without a name here)
            say(f"error: cannot write the output: {exc.strerror or exc}")
        return ExitStatus.BAD_INPUT
    if show_tb:
        raise exc
    if isinstance(exc, (click.Abort, KeyboardInterrupt)) or \
            (isinstance(exc, Signalled) and exc.signum == signal.SIGINT):
        say("interrupted")
        return ExitStatus.INTERRUPTED
    if isinstance(exc, Signalled):
        say(f"terminated by {signal.Signals(exc.signum).name}")
        return 128 + exc.signum
    say(f"error: {exc}")  # a GyrocalcError
    return ExitStatus.BAD_INPUT


def _internal_error(exc: Exception, show_tb: bool) -> int:
    """An exception that is none of the handled failures: a bug in gyrocalc. One line on
    stderr naming its type and text (``--traceback``: the traceback), exit status 3.

    Any output file is left as it was: every file is written to a temporary file that
    only a command that returns puts in place (gyrocalc._io.Outputs).
    """
    if show_tb:
        import traceback

        try:
            traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
        except OSError:  # stderr is gone: the exit status says it
            pass
        return ExitStatus.INTERNAL
    text = " ".join(str(exc).split())
    say(f"internal error: {type(exc).__name__}{': ' + text if text else ''} "
        "(a bug in gyrocalc; rerun with --traceback for the details)")
    return ExitStatus.INTERNAL
