"""The command line: ``gyrocalc solve | schema | ...``. The only module that prints or exits.

Exit status: 0 success or check passed (also when the reader of a pipe closed it early),
1 a design check failed, 2 bad input or usage (or output that cannot be written),
130 interrupted (Ctrl-C), 143 SIGTERM, 129 SIGHUP. Errors are one line on stderr (click's
usage errors too), a long value in them cut to its first 60 and last 20 characters;
``--traceback`` shows the Python traceback instead.

Any terminal (see gyrocalc._terminal): what the stream's encoding cannot encode is
written in ASCII (u, deg, <=, ->, OK, FAIL, sqrt, +/-); a closed stdout is exit 2 with
one line on stderr, a closed stderr drops the notes and keeps the status. COLUMNS is
honoured between 40 and 1000 (a smaller width is raised to 40, a larger lowered to
1000) and ignored when it is not a positive number in ASCII digits.
"""

from __future__ import annotations

import os
import sys

# The CLI's process is ours: skip pydantic's scan of installed distributions for
# plugins (an entry-point search of all of site-packages, ~10-30 ms per start-up).
os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")

import click  # noqa: E402

from .errors import ExitStatus, GyrocalcError  # noqa: E402

__all__ = ["main"]


class _AsciiNumber:
    """A click number type that takes only ASCII digits (Python's int() and float() also
    read full-width and other Unicode digits: ``--trials`` in full-width digits (U+FF10..U+FF19) is not a number here)."""

    def convert(self, value, param, ctx):
        if isinstance(value, str) and not value.isascii():
            from .units import _ascii_hint

            self.fail(f"{_ascii_hint(value) or 'a number is ASCII text; '}got {value!r}", param, ctx)
        return super().convert(value, param, ctx)


class _Float(_AsciiNumber, click.types.FloatParamType):
    pass


class _Int(_AsciiNumber, click.types.IntParamType):
    pass


class _IntRange(_AsciiNumber, click.IntRange):
    pass


_FLOAT, _INT = _Float(), _Int()


class _Signalled(BaseException):
    """SIGTERM or SIGHUP, raised in the main thread so that cleanup runs as for Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _on_signal(signum, frame):
    import signal

    for sig in _CAUGHT_SIGNALS:  # a second signal must not interrupt the cleanup
        signal.signal(sig, signal.SIG_IGN)
    raise _Signalled(signum)


def _catch_signals():
    """Route SIGTERM and SIGHUP to :class:`_Signalled`; returns the handlers to restore."""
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


def _silence_stdout() -> None:
    """Point fd 1 at /dev/null, so that the interpreter's final flush of a broken or full
    stdout neither prints "Exception ignored" nor changes the exit status."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def _say(text: str) -> None:
    """One message on stderr: control characters escaped (a file name with ESC in it must
    not drive the terminal, see gyrocalc._io.escape_characters), over-long values cut
    (gyrocalc._terminal.shorten)."""
    from ._io import escape_characters
    from ._terminal import shorten_message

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
    from ._terminal import ClosedStream, TextFilter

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


def _click_error_line(exc) -> str:
    """click's usage error as one line: "error: Invalid value for '--seed': ...", without
    its "Usage:" and "Try ... --help" lines (``--help`` itself is unchanged)."""
    message = " ".join(exc.format_message().split())
    return f"error: {message}"


#: the exit status a command has decided before its output is written (check's verdict)
_RESULT = [ExitStatus.OK]


class _WriteFailed(Exception):
    """An OSError while a command ran, kept from click (which exits 1 on EPIPE)."""

    def __init__(self, exc: OSError):
        super().__init__(str(exc))
        self.exc = exc


class _Group(click.Group):
    """A click group that turns known failures into one-line errors and exit codes."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except OSError as exc:
            # click turns EPIPE into exit status 1, which means "a check failed" here
            raise _WriteFailed(exc) from exc
        except KeyboardInterrupt:
            import signal

            raise _Signalled(signal.SIGINT) from None  # click would print an empty line first

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        import errno
        import warnings

        argv = list(sys.argv[1:] if args is None else args)
        _RESULT[0] = ExitStatus.OK
        show_tb = "--traceback" in argv
        old_signals = _catch_signals()
        old_streams = _terminal_streams()
        try:
            with warnings.catch_warnings():
                # numpy's floating-point RuntimeWarnings are not for the user (results that
                # would be NaN or inf are refused or reported); a run that asked for warnings
                # as errors (-W error, the test suite) keeps them
                if not any(f[0] == "error" for f in warnings.filters):
                    warnings.simplefilter("ignore", RuntimeWarning)
                rv = super().main(argv, prog_name or "gyrocalc", complete_var, standalone_mode=False, **extra)
            code = rv if isinstance(rv, int) else ExitStatus.OK
            sys.stdout.flush()
        except click.exceptions.NoArgsIsHelpError as exc:  # pragma: no cover - click >= 8.2
            click.echo(exc.ctx.get_help())
            code = ExitStatus.OK
        except click.ClickException as exc:
            _say(_click_error_line(exc))
            code = ExitStatus.BAD_INPUT if exc.exit_code not in (0, 1) else exc.exit_code
        except (click.Abort, KeyboardInterrupt):
            if show_tb:
                raise
            _say("interrupted")
            code = ExitStatus.INTERRUPTED
        except _Signalled as exc:
            if show_tb:
                raise
            import signal

            if exc.signum == signal.SIGINT:
                _say("interrupted")
                code = ExitStatus.INTERRUPTED
            else:
                _say(f"terminated by {signal.Signals(exc.signum).name}")
                code = 128 + exc.signum
        except GyrocalcError as exc:
            if show_tb:
                raise
            _say(f"error: {exc}")
            code = ExitStatus.BAD_INPUT
        except (OSError, _WriteFailed) as exc:
            exc = exc.exc if isinstance(exc, _WriteFailed) else exc
            if exc.errno == errno.EPIPE:
                # `gyrocalc ... | head`: the reader has what it wanted; nothing is wrong
                # (a check's verdict, known before its report was cut, still counts)
                _silence_stdout()
                code = _RESULT[0]
            else:
                if show_tb:
                    raise exc
                _silence_stdout()
                if exc.filename:
                    _say(f"error: {exc.filename}: {exc.strerror or exc}")
                else:  # a write to stdout (the only file without a name here)
                    _say(f"error: cannot write the output: {exc.strerror or exc}")
                code = ExitStatus.BAD_INPUT
        finally:
            _restore_signals(old_signals)
            sys.stdout, sys.stderr = old_streams
        if standalone_mode:
            sys.exit(int(code))
        return int(code)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--traceback", is_flag=True, help="Show the Python traceback on errors.")
@click.version_option(package_name="gyrocalc")
def main(traceback: bool) -> None:
    """gyrocalc: ADC bits and input-stage sensitivity for wave-gyroscope read-out.

    The angle alpha = atan2(U1, U2) is measured from two noisy envelope amplitudes;
    gyrocalc inverts the error model to the electronics that meet an angle target.
    """


# ---------------------------------------------------------------------------------------
# shared helpers


def _console(stderr: bool = False):
    from rich.console import Console

    class _Console(Console):
        def on_broken_pipe(self) -> None:
            # rich exits 1 on a broken pipe; here that would mean "a check failed"
            self.quiet = True
            raise BrokenPipeError(32, "Broken pipe")

    Console = _Console  # noqa: N806
    from ._terminal import terminal_environ

    stream = sys.stderr if stderr else sys.stdout
    # COLUMNS and LINES as rich reads them, clamped (a tiny width raised to MIN_COLUMNS) or
    # dropped when unusable (0, -5, abc, a non-ASCII digit): never an empty table, never a traceback
    environ = terminal_environ()
    if stream.isatty() or "COLUMNS" in environ:
        # a terminal, or a width given by COLUMNS: tables fit it, text wraps at words
        return Console(stderr=stderr, highlight=False, _environ=environ)
    # piped or redirected: no hard wrapping in the middle of a value (grep, logs)
    return Console(stderr=stderr, highlight=False, soft_wrap=True, width=200, _environ=environ)


def _inputs() -> list:
    """The current command's input files (an output must not overwrite them)."""
    ctx = click.get_current_context(silent=True)
    params = ctx.params if ctx is not None else {}
    files = [params.get(k) for k in ("spec_file", "sweep_file")]
    files += list(params.get("design_files") or ())
    return [f for f in files if f]


def _to_stdout(output) -> bool:
    """Whether an output option means standard output: not given, or ``-``."""
    return output is None or output == "-"


def _emit(text: str, output: str | None, option: str = "-o") -> None:
    """Write machine-readable output to a file (atomically, see gyrocalc._io) or stdout (``-`` too)."""
    if not _to_stdout(output):
        from ._io import write_atomic

        _notes(write_atomic(output, text, option=option, inputs=_inputs()))
    else:
        click.echo(text, nl=False)


def _notes(messages) -> None:
    _messages("note", messages)


def _warn(messages) -> None:
    _messages("warning", messages)


def _messages(prefix: str, messages) -> None:
    """Warnings and notes on stderr, wrapped at words on a terminal (one line each when piped)."""
    messages = list(messages)
    if not messages:
        return
    from .report import wrap_message

    for m in messages:
        try:
            click.echo(wrap_message(prefix, m, sys.stderr), err=True)
        except OSError:  # stderr closed (2>&-) or its reader gone: the result stands
            return


# ---------------------------------------------------------------------------------------
# the output model: --format (any case) and -o FILE, the format implied by FILE's extension

#: file extensions and the format each implies (``-o`` without ``--format``)
_SUFFIX_FORMATS = {".json": "json", ".jsonl": "jsonl", ".yaml": "yaml", ".yml": "yaml", ".csv": "csv",
                   ".txt": "table", ".table": "table"}


def _format_option(formats, default: str, what: str = "Output format"):
    """``--format`` with ``formats`` (case-insensitive); the default is resolved by :func:`_output_format`."""
    return click.option("--format", "fmt", type=click.Choice(formats, case_sensitive=False), default=None,
                        help=f"{what} (any case). Default: from -o FILE's extension, else {default}.")


def _output_format(command: str, fmt, output, formats, default: str):
    """The output format from ``--format`` and ``-o``'s extension; checks ``-o`` before any work.

    ``--format`` wins when the extension agrees with it (or is not one of
    :data:`_SUFFIX_FORMATS`); a known extension that disagrees is an error naming both.
    Without ``--format``, the extension decides; a stream (``/dev/stdout``, a fifo)
    without a known extension gets ``default``; any other file an error.
    """
    from pathlib import Path

    from .errors import GyrocalcError

    if _to_stdout(output):
        return fmt or default
    target = _check_output(output, "-o")
    suffix = Path(str(output)).suffix.lower()
    implied = _SUFFIX_FORMATS.get(suffix)
    if fmt is not None:
        if implied is not None and implied != fmt:
            raise GyrocalcError(f"--format {fmt} disagrees with -o {output} ({suffix} means {implied}); "
                                "drop --format or change the extension")
        return fmt
    known = ", ".join(s for s, f in _SUFFIX_FORMATS.items() if f in formats)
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


def _output(fmt: str, output, *, table=None, data=None, csv=None) -> None:
    """Emit a command's result: ``table(console)`` renders it, ``data`` is its JSON/YAML
    mapping, ``csv()`` gives its flat ``(rows, keys)``; to ``output`` (atomically) or stdout."""
    if fmt == "table":
        if not _to_stdout(output):
            from .report import render_text

            _emit(render_text(lambda _, console: table(console), None), output)
        else:
            table(_console())
    elif fmt in ("json", "yaml"):
        from .report import dumps

        _emit(dumps(data, fmt), output)
    elif fmt == "csv":
        from .report import rows_to_csv

        _emit(rows_to_csv(*csv()), output)
    else:  # pragma: no cover - the commands' choices exclude it
        raise ValueError(f"unknown format {fmt!r}")


_FORMAT = _format_option(["table", "json", "yaml", "csv"], "table")
def _set_option(example: str):
    """``--set KEY=VALUE`` (repeatable), its help with an example the command accepts."""
    return click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                        help=f"Override a key, e.g. {example} (repeatable; errors name the override).")


_SET = _set_option("--set correlation=0.5 or --set design.adc_bits=16")
_OUTPUT = click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
                       help="Write to this file (atomically) instead of stdout (`-`: stdout).")

#: the help of a command's spec file argument (``-``: standard input)
_STDIN_NOTE = "`-` reads the file from standard input."

# quick-query flags: (option name, spec path, help). The same flags patch the spec of
# solve, sweep, check and simulate (see _document); order: as in the help.
_QUERY_FLAGS = (
    ("target", ("target", "angle_error"), "Allowed angle error, e.g. '10 arcsec' (electrical, or with --rotation "
     "of the case rotation)."),
    ("rotation", ("target", "angle"), "The target is a rotation angle psi of the case (alpha = n K psi)."),
    ("level", ("target", "level"), "Target level: '1 sigma', '3 sigma' or a coverage such as 0.9973."),
    ("mode_number", ("sensor", "mode_number"), "Wave mode number n of the resonator (2 for a hemisphere)."),
    ("angular_gain", ("sensor", "angular_gain"), "Bryan's angular gain K, 0 < K <= 1 (0.277 for a hemisphere)."),
    ("carrier", ("sensor", "frequency"), "Carrier (resonator) frequency f0, e.g. '5 kHz'."),
    ("amplitude", ("amplitude",), "Amplitude range at the input stage, peak unless written "
     "Vrms or Vpp, e.g. '50 mV..2 V' or '35 mVrms..1.4 Vrms'."),
    ("noise_floor", ("noise_floor",), "Noise floor(s), e.g. '-100 dB' (repeatable; replaces a "
     "front_end.noise_density)."),
    ("noise_density", ("front_end", "noise_density"), "Input-referred noise density, e.g. '20 nV/sqrt(Hz)' "
     "(replaces the spec's noise_floor; needs the read-out timing)."),
    ("correlation", ("correlation",), "Correlation r of the channels' noise."),
    ("full_scale", ("adc", "full_scale"), "ADC full scale (peak), e.g. '2.5 V'."),
    ("gain", ("front_end", "gain"), "Front-end gain [V/V]."),
    ("sample_rate", ("adc", "sample_rate"), "ADC sample rate f_s, e.g. '1 MHz'."),
    ("bandwidth", ("front_end", "bandwidth"), "Noise bandwidth of one estimate, e.g. '100 Hz' (readout.bandwidth "
     "when the spec has adc.sample_rate, else front_end.bandwidth)."),
    ("enob_loss", ("adc", "enob_loss"), "Bits lost to ADC non-idealities."),
    ("samples", ("adc", "samples_per_estimate"), "Samples averaged per envelope estimate."),
)

#: in a design file (check, simulate), these flags set the design block's keys: the
#: design's noise, gain and full scale are what is checked and simulated
_DESIGN_FLAG_KEYS = {"noise_floor": ("design", "noise_floor"), "noise_density": ("design", "noise_density"),
                     "gain": ("design", "gain"), "full_scale": ("design", "full_scale")}


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _query_options(f=None, *, exclude=()):
    """The query flags of :data:`_QUERY_FLAGS` as click options (``exclude``: flags the
    command defines its own way)."""
    def decorate(f):
        for name, _, help_ in reversed(_QUERY_FLAGS):
            if name in exclude:
                continue
            opt = _flag(name)
            if name == "noise_floor":
                f = click.option(opt, name, multiple=True, help=help_)(f)
            elif name == "rotation":
                f = click.option(opt, name, is_flag=True, default=False, help=help_)(f)
            elif name == "correlation":
                f = click.option(opt, "-r", name, type=_FLOAT, help=help_)(f)
            elif name in ("samples", "mode_number"):
                f = click.option(opt, name, type=_INT, help=help_)(f)
            elif name in ("gain", "enob_loss", "angular_gain"):
                f = click.option(opt, name, type=_FLOAT, help=help_)(f)
            else:
                f = click.option(opt, name, help=help_)(f)
        return f

    return decorate(f) if f is not None else decorate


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


def _document(spec_file, overrides, flags: dict, *, query: bool = True, design: bool = False):
    """The document a command reads: the file, its ``--set`` overrides, then the query flags.

    Parameters
    ----------
    spec_file : str or None
        A YAML file, ``-`` for standard input (named ``<stdin>`` in errors), or None:
        the packaged default, or with ``query`` and flags a spec of the flags alone.
    overrides : sequence of str
        ``--set KEY=VALUE`` strings.
    flags : dict
        The query flags' values by name (:data:`_QUERY_FLAGS`); None, () or False: not given.
    query : bool
        Flags without a spec file make a spec of their own (solve's terminal query).
    design : bool
        The command reads design files: in a document with a ``design:`` block, the
        flags of :data:`_DESIGN_FLAG_KEYS` set the design's keys.

    Returns
    -------
    (dict, SourceMap, str)
        The mapping, where each key came from, and the source's name.
    """
    from .errors import SpecError
    from .spec import SourceMap, apply_overrides, load_document, set_key
    from .units import parse_amplitude_range

    given = {k: v for k, v in flags.items() if v not in (None, (), False)}
    if "noise_floor" in given and "noise_density" in given:
        raise SpecError("give the front end's noise once: --noise-floor or --noise-density, not both",
                        file="--noise-density")
    if spec_file is None and given and query:
        set_keys = {o.split("=", 1)[0].strip() for o in overrides}
        set_top = {k.split(".")[0] for k in set_keys}
        missing = [_flag(name) for name in ("target", "amplitude") if name not in given and name not in set_top]
        if ("noise_floor" not in given and "noise_density" not in given and "noise_floor" not in set_top
                and "front_end.noise_density" not in set_keys):
            missing.append("--noise-floor (or --noise-density)")
        if "correlation" not in given and "correlation" not in set_top:
            missing.append("--correlation")
        if missing:
            raise SpecError(f"a query without a spec file needs {', '.join(missing)} (or give a spec file)",
                            file="command line")
        data, where = {}, SourceMap("command line", {(): ("command line", None)})
        source = "command line"
    else:
        from ._io import display_name

        data, where = load_document(spec_file)
        source = display_name(where.file)  # reports show a name with control bytes or non-UTF-8 bytes escaped
    data = apply_overrides(data, where, overrides)
    in_design = design and isinstance(data.get("design"), dict)
    for name, path, _ in _QUERY_FLAGS:
        if name not in given:
            continue
        value = given[name]
        flag = _flag(name)
        if name == "rotation":
            value = "rotation"
        elif name == "amplitude":
            try:
                lo, hi = parse_amplitude_range(value)
            except GyrocalcError as exc:
                raise SpecError(str(exc), file=flag) from None
            value = {"min": lo, "max": hi}
        elif name == "noise_floor":
            value = list(value) if len(value) > 1 else value[0]
        if in_design and name in _DESIGN_FLAG_KEYS:
            path = _DESIGN_FLAG_KEYS[name]
            if isinstance(value, list):
                raise SpecError(f"a design has one noise floor; give {flag} once, got {len(value)}", file=flag)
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
        set_key(data, where, path, value, flag)
    return data, where, source


def _load(spec_file, overrides, flags: dict, extra_blocks=(), *, query: bool = True):
    """Build a validated spec from a file (or the default, or flags alone) and overrides.

    With ``query``, flags without a spec file make a spec of their own (a terminal
    query); otherwise they patch the spec file or the packaged default.
    """
    from .spec import validate_spec

    data, where, source = _document(spec_file, overrides, flags, query=query)
    blocks = {k: data.pop(k) for k in extra_blocks if k in data}
    spec = validate_spec(data, where)
    return spec, source, blocks, where


# ---------------------------------------------------------------------------------------
# solve


@main.command()
@click.argument("spec_file", required=False, type=click.Path(dir_okay=False))
@_set_option("--set correlation=0.5 or --set 'noise_floor=[-80 dB, -100 dB]'")
@_query_options
@click.option("--method", type=click.Choice(["linear", "exact"]), default="linear", show_default=True,
              help="Invert the linear model (13) or the exact statistics (3), (4).")
@_FORMAT
@_OUTPUT
def solve(spec_file, overrides, method, fmt, output, **flags):
    """From an angle target to ADC bits and input-stage sensitivity.

    SPEC_FILE is a YAML spec (see `gyrocalc schema`; `-` reads it from standard input);
    without one, the packaged default spec is used, or a spec built from the query flags
    (--target, --amplitude, --noise-floor or --noise-density, and --correlation are then
    required). The flags patch a spec file's keys.
    """
    from .budget import CASE_KEYS, solve as solve_spec
    from .spec import DEFAULT_SPEC

    fmt = _output_format("solve", fmt, output, ("table", "json", "yaml", "csv"), "table")
    spec, source, blocks, _ = _load(spec_file, overrides, flags, extra_blocks=("sweep", "design"))
    for name in blocks:
        click.echo(f"note: solving the spec part; the {name}: block is for `gyrocalc "
                   f"{'sweep' if name == 'sweep' else 'check'}`", err=True)
    if source == DEFAULT_SPEC:
        click.echo("note: no spec file given; using the packaged default spec "
                   "(gyrocalc/data/default.yaml, the same as configs/hrg-baseline.yaml)", err=True)
    sol = solve_spec(spec, source=source, method=method)
    from .report import solution_table

    data = sol.as_dict()
    _output(fmt, output, table=lambda console: solution_table(sol, console), data=data,
            csv=lambda: (data["cases"], CASE_KEYS))
    _warn(sol.warnings)
    from .sanity import solve_warnings

    _warn(solve_warnings(sol))
    return ExitStatus.OK


@main.command(short_help="Print the JSON Schema of spec files.")
@click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
              help="Write the schema to this file (atomically) instead of stdout.")
@_format_option(["json"], "json", "Schema format")
def schema(output, fmt):
    """Print the JSON Schema of spec files (for editors' YAML language servers)."""
    import json

    from .spec import spec_json_schema

    _output_format("schema", fmt, output, ("json",), "json")
    _emit(json.dumps(spec_json_schema(), indent=2) + "\n", output)
    return ExitStatus.OK


def starter_spec() -> str:
    """The commented starter spec that `gyrocalc init` writes (it validates and solves)."""
    from pathlib import Path

    return (Path(__file__).parent / "data" / "starter.yaml").read_text(encoding="utf-8")


@main.command(short_help="Write a commented starter spec.")
@click.argument("file", required=False, default="gyrocalc.yaml", type=click.Path(dir_okay=False))
@click.option("--force", is_flag=True, help="Overwrite FILE if it exists.")
def init(file, force):
    """Write a commented starter spec to FILE (default gyrocalc.yaml; `-`: standard output).

    The spec validates and solves as written (`gyrocalc solve FILE`); the read-out chain
    (sensor.frequency, adc.sample_rate, readout.bandwidth, front_end.noise_density,
    adc.snr) and a systematics: block are in it, commented out. An existing FILE is kept
    unless --force is given.
    """
    text = starter_spec()
    if file == "-":
        click.echo(text, nl=False)
        return ExitStatus.OK
    if os.path.lexists(file) and not force:
        raise GyrocalcError(f"{file}: exists; give --force to overwrite it, or another file name")
    from ._io import write_atomic

    _notes(write_atomic(file, text, option="gyrocalc init"))
    click.echo(f"wrote {file}; next: gyrocalc solve {file}", err=True)
    return ExitStatus.OK


# ---------------------------------------------------------------------------------------
# error: forward queries

_ERROR_METHODS = ("linear", "second-order", "exact", "mc", "crb", "crb-known-amplitude")


def _quantity(flag: str, value, kind: str) -> float:
    from .errors import SpecError
    from .units import parse_quantity

    try:
        return parse_quantity(value, kind)
    except GyrocalcError as exc:
        raise SpecError(str(exc), file=flag) from None


def _is_bare(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@main.command(short_help="Angle error (bias, std, RMS) of noisy envelopes by each method.")
@click.option("--u1", help="Noiseless envelope of channel 1, e.g. '30 mV' (with --u2).")
@click.option("--u2", help="Noiseless envelope of channel 2, e.g. '1 V'.")
@click.option("--amplitude", "amplitude", help="Envelope amplitude A (with --angle) instead of --u1/--u2.")
@click.option("--angle", help="Electrical angle alpha, e.g. '30 deg'.")
@click.option("--sigma", required=True, help="Noise standard deviation on U1, e.g. '5 mV'.")
@click.option("--sigma2", help="Noise standard deviation on U2 (default: --sigma).")
@click.option("-r", "--correlation", type=_FLOAT, default=0.0, show_default=True, help="Noise correlation r.")
@click.option("--method", type=click.Choice(_ERROR_METHODS + ("all",)), default="all", show_default=True)
@click.option("--seed", type=_IntRange(0, None), default=0, show_default=True, help="Monte Carlo seed.")
@click.option("--digits", type=_IntRange(1, 6), default=2, show_default=True,
              help="Monte Carlo: significant digits for adaptive stopping (JCGM 101 7.9).")
@click.option("--trials", type=_IntRange(2, None), help="Monte Carlo: a fixed number of trials instead.")
@click.option("--max-trials", type=_IntRange(4, None), default=10_000_000, show_default=True,
              help="Monte Carlo: the cap of the adaptive run (at least 4: two batches of two trials).")
@_FORMAT
@_OUTPUT
def error(u1, u2, amplitude, angle, sigma, sigma2, correlation, method, seed, digits, trials, max_trials, fmt,
          output):
    """Angle error of noisy envelopes: bias, std and RMS by each method.

    Give the envelopes as --u1/--u2 or as --amplitude/--angle. CSV has one row per method.
    """
    import math

    from .errors import SpecError

    fmt = _output_format("error", fmt, output, ("table", "json", "yaml", "csv"), "table")
    if (u1 is None) != (u2 is None) or (amplitude is None) != (angle is None) or \
            (u1 is None) == (amplitude is None):
        raise SpecError("give either --u1 and --u2, or --amplitude and --angle", file="command line")
    if u1 is not None:
        v1, v2 = _quantity("--u1", u1, "amplitude"), _quantity("--u2", u2, "amplitude")
    else:
        a = _quantity("--amplitude", amplitude, "amplitude")
        th = _quantity("--angle", angle, "angle")
        if abs(th) > 2 * math.pi and _is_bare(angle):
            _warn([f"--angle {angle} is read as {angle} rad = {math.degrees(th):.6g} deg; write '{angle} deg' "
                   "for degrees"])
        v1, v2 = a * math.sin(th), a * math.cos(th)
    if v1 == 0 and v2 == 0:
        raise SpecError("the envelopes are both zero: the angle is undefined", file="--u1")
    s1 = _quantity("--sigma", sigma, "voltage")
    s2 = s1 if sigma2 is None else _quantity("--sigma2", sigma2, "voltage")
    for flag, v in (("--sigma", s1), ("--sigma2", s2)):
        if not v > 0:
            raise SpecError(f"must be positive, got {v:g}", file=flag)
    if not -1 < correlation < 1:
        raise SpecError(f"must satisfy -1 < r < 1, got {correlation:g}", file="--correlation")
    from .limits import check_trials
    from .sanity import check_error_inputs

    check_trials("--trials", trials)
    check_trials("--max-trials", max_trials if trials is None and method in ("mc", "all") else None)
    check_error_inputs(a if amplitude is not None else None, v1, v2, (("--sigma", s1), ("--sigma2", s2)))

    from .errormodel import angle_error

    methods = _ERROR_METHODS if method == "all" else (method,)
    results = {}
    for m in methods:
        results[m] = angle_error(v1, v2, s1, s2, correlation, method=m, seed=seed, digits=digits,
                                 trials=trials, max_trials=max_trials)
    warnings = []
    if "linear" in results and "exact" in results:
        lin, ex = float(results["linear"].std_rad), float(results["exact"].std_rad)
        if abs(lin / ex - 1) > 0.01:
            warnings.append(f"the linear model (13) is off by {100 * (lin / ex - 1):+.1f} % from the exact std "
                            "here: the noise is too large for the first-order expansion")
    if "mc" in results and trials is None and not bool((results["mc"].trials < max_trials).all()):
        warnings.append(f"Monte Carlo hit --max-trials ({max_trials}) before reaching {digits} digits")
    data = {"inputs": {"u1_v": v1, "u2_v": v2, "amplitude_v": math.hypot(v1, v2),
                       "angle_rad": math.atan2(v1, v2), "sigma1_v": s1, "sigma2_v": s2,
                       "correlation": correlation}}
    for m, res in results.items():
        entry = {"mean_rad": float(res.mean_rad), "std_rad": float(res.std_rad), "rms_rad": float(res.rms_rad)}
        if res.trials is not None:
            entry.update(mean_se_rad=float(res.mean_se_rad), std_se_rad=float(res.std_se_rad),
                         rms_se_rad=float(res.rms_se_rad), trials=int(res.trials))
        data[m.replace("-", "_")] = entry
    data["warnings"] = warnings
    from .report import error_rows, error_table

    _output(fmt, output, table=lambda console: error_table(data, methods, console), data=data,
            csv=lambda: error_rows(data, methods))
    _warn(warnings)
    return ExitStatus.OK


# ---------------------------------------------------------------------------------------
# simulate: the read-out chain, sample by sample


@main.command(short_help="Simulate the read-out chain sample by sample.")
@click.argument("spec_file", required=False, type=click.Path(dir_okay=False))
@_set_option("--set correlation=0.5, or in a design file --set design.adc_bits=16")
@click.option("--adc-bits", type=_IntRange(1, 32), help="ADC bits (default: what `solve` requires).")
@click.option("--noise-floor", help="Noise floor to simulate (default: the spec's first that meets the target; "
                                    "in a design file it replaces the design's noise).")
@_query_options(exclude=("noise_floor",))
@click.option("--angles", type=_IntRange(1, 100_000), default=360, show_default=True,
              help="Number of electrical angles over the full circle.")
@click.option("--amplitudes", type=_IntRange(2, 1000), default=2, show_default=True,
              help="Number of amplitudes from A_min to A_max (log-spaced).")
@click.option("--trials", type=_IntRange(2, None), default=2000, show_default=True,
              help="Independent estimates per (amplitude, angle).")
@click.option("--seed", type=_IntRange(0, None), default=0, show_default=True)
@_FORMAT
@_OUTPUT
def simulate(spec_file, overrides, adc_bits, noise_floor, angles, amplitudes, trials, seed, fmt, output, **flags):
    """Simulate the read-out: carriers, noise, N-bit quantiser, coherent demodulation, atan2.

    Reports, per amplitude, the simulated RMS error at the worst angle (found by the
    exact quantiser model, so the estimate is unbiased) with its standard error, the
    exact prediction angle by angle, and a verdict against the target. Without
    --adc-bits, the bits `solve` requires; without --noise-floor, the spec's first
    noise floor that meets the target. SPEC_FILE (`-`: standard input) may be a design
    file: its bits, noise and systematic terms are simulated; there --noise-floor,
    --noise-density, --gain and --full-scale set the design's keys.
    """
    import math

    import numpy as np

    from .budget import solve as solve_spec
    from .readout import simulate_readout
    from .quantiser import angle_error_quantised, search_worst_angle

    fmt = _output_format("simulate", fmt, output, ("table", "json", "yaml", "csv"), "table")
    if noise_floor:
        _quantity("--noise-floor", noise_floor, "level")  # a bad value is the flag's error, not --set's
    flags["noise_floor"] = (noise_floor,) if noise_floor else ()
    data, where, source = _document(spec_file, overrides, flags, query=False, design=True)
    design = None
    if data.get("design") is not None:
        # a design file: its bits, noise and systematic terms (flags set the design's keys)
        from .checks import design_from_document

        spec, design = design_from_document(data, where)
        if adc_bits is None:
            adc_bits = design.adc_bits
    else:
        from .spec import validate_spec

        data.pop("design", None)
        spec = validate_spec(data, where)
    from .limits import check_simulation
    from .sanity import check_adc_snr, check_enob_loss

    # the simulated grid: each amplitude at the uniform angles plus the worst angles searched
    # at A_min and A_max (one when the amplitudes are one), all counted against the limits
    n_amps = 1 if spec.amplitude.min == spec.amplitude.max else amplitudes
    check_simulation(points=n_amps * (angles + min(n_amps, 2)), trials=trials,
                     samples_per_estimate=spec.adc.samples_per_estimate, where=where,
                     knobs="--amplitudes x (--angles + the searched worst angles)")
    if adc_bits is not None:
        check_enob_loss(spec.adc.enob_loss, adc_bits, file="--adc-bits", key="")
        check_adc_snr(spec, adc_bits, file="--adc-bits", bits_key="--adc-bits", where=where)
    nf = spec.noise_floor[0]
    if adc_bits is None:
        # the bits `solve` asks for; without --noise-floor, at the spec's first reachable floor
        cases = solve_spec(spec).cases
        case = next((c for c in cases if c.feasible), None) if not noise_floor else cases[0]
        if case is None or not case.feasible:
            from .errors import SpecError

            from .report import floor_needed

            where = f"at {nf:g} dB" if noise_floor else "at any of the spec's noise floors"
            raise SpecError(f"the target is not reachable {where}: {floor_needed(cases[0], 'dB')}; "
                            "give --adc-bits to simulate anyway", file="--adc-bits")
        nf, adc_bits = case.noise_floor_db, case.adc_bits
    g = spec.front_end.gain
    amps = g * np.geomspace(spec.amplitude.min, spec.amplitude.max, amplitudes)
    if spec.amplitude.min == spec.amplitude.max:
        amps = amps[:1]
    if design is not None:
        # the design's noise (noise_floor or noise_density) exactly as `check` takes it
        from .checks import design_noise_v

        n = design_noise_v(spec, design)
        nf = 20.0 * math.log10(n / spec.reference_v) if n > 0 else -math.inf
    else:
        n = spec.reference_v * 10.0 ** (nf / 20.0)
    fs, loss, m = spec.full_scale_v, spec.adc.enob_loss, spec.adc.samples_per_estimate
    c, r = spec.channel_noise_ratio, spec.correlation
    timing = spec.timing
    phases = timing.phases()
    gain_n = timing.noise_gain
    from .budget import adc_sample_noise, spec_arrays
    from .quantiser import scan_worst_angle, worst_case_rms, worst_index

    sa = spec_arrays(spec)
    adc_noise = float(np.nan_to_num(adc_sample_noise(adc_bits, fs, loss, sa["adc_noise_v"], sa["adc_noise_lsb"],
                                                     sa["adc_snr_db"])))
    q = float(2 * fs / 2 ** (adc_bits - loss) * math.sqrt(gain_n / 12.0))
    chain = dict(noise_v=n, correlation=r, channel_noise_ratio=c, adc_bits=adc_bits, full_scale_v=fs,
                 enob_loss=loss, samples_per_estimate=m, phases=None if timing.scheme == "crest" else phases,
                 adc_noise_v=adc_noise)
    units, injected = (), None
    if design is not None:
        from .systematics import design_units, injected as injected_terms

        units = design_units(spec, design)
        injected = injected_terms(spec, design, units)
    # the worst angle of each amplitude, from the exact model: chosen without the
    # simulation's own noise, so the simulated RMS there is an unbiased estimate of it
    # (searched at A_min and A_max, about a second each; amplitudes in between use the
    # worst of the uniform angles by the prediction)
    searched = sorted({0, amps.size - 1})
    if timing.scheme == "crest" and adc_noise == 0.0:
        crest_kw = {k: v for k, v in chain.items() if k not in ("phases", "adc_noise_v")}
        worst = {i: search_worst_angle(float(amps[i]), **crest_kw) for i in searched}
    else:
        worst = {}
        for i in searched:
            alpha_w, rms_w = scan_worst_angle(float(amps[i]), phases=phases, adc_bits=adc_bits, full_scale_v=fs,
                                              enob_loss=loss, noise_v=n, correlation=r, channel_noise_ratio=c,
                                              adc_noise_v=adc_noise)
            bound = float(worst_case_rms(amps[i], amps[i], n, r, c, adc_bits, fs, loss, m, adc_noise,
                                         timing.frequency_ratio, timing.carrier_phase_rad))
            worst[i] = (alpha_w, rms_w, bound)
    if units:
        # the systematic terms move the worst angle: the combined prediction decides
        from .contributors import combined_error, combined_variance

        def predicted(a, alpha):
            e = angle_error_quantised(a, alpha, **chain)
            d = e.mean_rad + combined_error(units, alpha, a)
            return np.sqrt(d * d + e.std_rad ** 2 + combined_variance(units, alpha, a))

        dense = np.linspace(0.0, 2.0 * math.pi, 2048, endpoint=False)
        for i in searched:
            cand = np.append(dense, worst[i][0])
            p_i = predicted(float(amps[i]), cand)
            j = worst_index(cand, p_i)
            sys_max = float(np.max(np.abs(combined_error(units, dense, float(amps[i])))))
            worst[i] = (float(cand[j]), float(p_i[j]), worst[i][2] + sys_max)
    grid = np.concatenate([np.linspace(0.0, 2.0 * math.pi, angles, endpoint=False),
                           [worst[i][0] for i in searched]])
    total = amps.size * grid.size * trials * m
    progress = None
    bar = None
    if sys.stderr.isatty() and total > 5e6:
        from rich.progress import Progress

        bar = Progress(transient=True, console=_console(stderr=True))
        task = bar.add_task("simulating", total=1.0)
        bar.start()
        progress = lambda done, tot: bar.update(task, completed=done / tot)  # noqa: E731
    try:
        res = simulate_readout(amps, grid, trials=trials, seed=seed, progress=progress, systematics=injected,
                               **chain)
    finally:
        if bar is not None:
            bar.stop()
    exact = angle_error_quantised(amps[:, None], grid[None, :], **chain)
    pred = exact.rms_rad if not units else predicted(amps[:, None], grid[None, :])
    # agreement angle by angle: the simulated RMS against the prediction in standard errors
    # of the simulation, at the angles where its trials show a spread (where every trial
    # gave the same estimate, code flips are rarer than 1/trials and the simulation has
    # no standard error to judge by)
    seen = res.rms_se_rad > 1e-6 * res.rms_rad
    z_all = np.where(seen, (res.rms_rad - pred) / np.where(seen, res.rms_se_rad, 1.0), 0.0)
    step = 2 * fs / 2 ** (adc_bits - loss)
    per_sample = math.sqrt(n * n / gain_n + adc_noise * adc_noise)
    dithered = per_sample >= 0.5 * step
    k = spec.target.level.k
    rows = []
    for i, a in enumerate(amps):
        # this amplitude's worst angle: the searched one, else the worst uniform angle
        j = angles + searched.index(i) if i in worst else worst_index(grid[:angles], pred[i, :angles])
        uni = slice(0, angles)
        z = z_all[i]
        rows.append({
            "amplitude_v": float(a / g),
            "amplitude_adc_v": float(a),
            "worst_angle_rad": float(grid[j]),
            "worst_rms_rad": float(res.rms_rad[i, j]),
            "worst_rms_se_rad": float(res.rms_se_rad[i, j]),
            "predicted_worst_rad": float(pred[i, j]),
            "bound_rad": float(worst[i][2]) if i in worst else None,
            "rms_over_angles_rad": float(np.sqrt(np.mean(res.rms_rad[i, uni] ** 2))),
            "predicted_rms_over_angles_rad": float(np.sqrt(np.mean(pred[i, uni] ** 2))),
            "max_abs_z": float(np.max(np.abs(z))),
            "angles_compared": int(np.count_nonzero(seen[i])),
            "within_3_se": float(np.mean(np.abs(z[seen[i]]) <= 3.0)) if seen[i].any() else None,
            "mean_spread_over_angles_rad": float(res.mean_rad[i, uni].std()),
            "std_over_trials_rad": float(np.sqrt(np.mean(res.std_rad[i, uni] ** 2))),
        })
    top = max(rows, key=lambda row: row["worst_rms_rad"])
    achieved, se = k * top["worst_rms_rad"], k * top["worst_rms_se_rad"]
    target = spec.target_electrical_rad
    if achieved + 2 * se <= target:
        verdict = "meets"
    elif achieved - 2 * se > target:
        verdict = "misses"
    else:
        verdict = "inconclusive"
    warnings = []
    if res.clipped_fraction > 0:
        warnings.append(f"{100 * res.clipped_fraction:.3g} % of the samples clipped at full scale")
    data = {"source": source, "adc_bits": int(adc_bits), "noise_floor_db": nf, "noise_v": n,
            "lsb_v": step, "quantisation_noise_v": q, "noise_per_sample_lsb": per_sample / step,
            "demodulation": timing.scheme, "samples_per_estimate": int(m), "adc_noise_v": adc_noise,
            "systematics": [u.name for u in units],
            "dithered": bool(dithered), "angles": angles, "trials": trials, "seed": seed,
            "target_angle_error_rad": target, "target_level": spec.target.level.text,
            "achieved_angle_error_rad": achieved, "achieved_se_rad": se, "verdict": verdict,
            "clipped_fraction": float(res.clipped_fraction), "amplitudes": rows, "warnings": warnings}
    from .report import simulate_rows, simulate_table

    _output(fmt, output, table=lambda console: simulate_table(data, console), data=data,
            csv=lambda: simulate_rows(data))
    _warn(warnings)
    return ExitStatus.OK


# ---------------------------------------------------------------------------------------
# sweep and check: batch sweeps and CI design checks

_PLOT_SUFFIXES = (".png", ".svg", ".pdf")
_SWEEP_FORMATS = ("csv", "json", "jsonl", "yaml", "table")
#: a sweep's table (--format table, or the rows beside --plot) shows at most this many points
_SWEEP_TABLE_MAX_POINTS = 10_000
# progress bar only for sweeps of more than this many points (and only on a terminal)
_PROGRESS_MIN_POINTS = 200_000


def _check_output(path, option: str):
    """An output's target, checked before any work (folder, kind of file, not an input);
    ``None`` for standard output (the option not given, or ``-``)."""
    if _to_stdout(path):
        return None
    from ._io import resolve_output

    return resolve_output(path, option, _inputs())


def _require_matplotlib():
    from .errors import GyrocalcError

    from importlib.util import find_spec

    if find_spec("matplotlib") is None:  # checked before any work, without importing it
        raise GyrocalcError('--plot needs matplotlib: pip install "gyrocalc[plot]"')


# ---------------------------------------------------------------------------------------
# sweep


@main.command()
@click.argument("sweep_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
              help="Write the rows to this file (atomically) instead of stdout (`-`: stdout).")
@click.option("--format", "fmt", type=click.Choice(_SWEEP_FORMATS, case_sensitive=False), default=None,
              help="Row format (any case): CSV with a header, a JSON array, one JSON object per line, a "
                   "YAML list, or a table of the main columns (at most 10000 points). Default: from -o FILE's "
                   "extension, else csv; the table with --plot and no -o.")
@click.option("--plot", "plot_file", type=click.Path(dir_okay=False, writable=True),
              help="Also draw ADC bits and sensitivity against the first swept key (.png, .svg, .pdf).")
@_set_option("--set correlation=0.5 or --set 'sweep.correlation=[0, 0.5]'")
@_query_options
def sweep(sweep_file, output, fmt, plot_file, overrides, **flags):
    """Solve a spec over a grid (or zip) of swept keys: one row per point.

    SWEEP_FILE is a spec plus a `sweep:` block mapping dotted spec keys to a list or a
    range ({from, to, step} or {from, to, num, scale: log}); `mode: zip` pairs equal-
    length lists instead of taking their cartesian product. Rows are the swept inputs,
    then the columns of a `gyrocalc solve` case. `-` reads SWEEP_FILE from standard
    input; the query flags patch its spec.
    """
    from .errors import GyrocalcError
    from .quantiser import TABLE_RTOL
    from .sweep import CHUNK_SIZE, DITHER_SEARCH_MAX_POINTS, sweep_from_document

    if plot_file == "-":  # a PNG, SVG or PDF is no use on a terminal or in a pipe of rows
        raise GyrocalcError("--plot -: a plot is not written to standard output; give a .png, .svg or .pdf "
                            "file name")
    targets = [_check_output(output, "-o"), _check_output(plot_file, "--plot")]
    if all(targets) and targets[0].kind != "stream" and targets[0].same_file(targets[1]):
        raise GyrocalcError(f"-o {output} and --plot {plot_file} are the same file; give two names")
    # rows on the terminal beside a plot: the table, not pages of CSV
    implicit_table = plot_file is not None and output is None and fmt is None
    fmt = _output_format("sweep", fmt, output, _SWEEP_FORMATS, "table" if implicit_table else "csv")
    if plot_file:
        from pathlib import Path

        if Path(plot_file).suffix.lower() not in _PLOT_SUFFIXES:
            raise GyrocalcError(f"--plot {plot_file}: expected a .png, .svg or .pdf file name")
        _require_matplotlib()
    data, where, source = _document(sweep_file, overrides, flags, query=False)
    sw = sweep_from_document(data, where, source=source)
    columns = sw.columns
    stats = {"feasible": 0}
    msgs = []
    if fmt == "table" and sw.size > _SWEEP_TABLE_MAX_POINTS:
        if not implicit_table:
            raise GyrocalcError(f"--format table: {sw.size} points are more than a table shows "
                                f"({_SWEEP_TABLE_MAX_POINTS}); write the rows with -o rows.csv (or .json, .jsonl)")
        fmt = None  # the plot alone; a note says where the rows are
        msgs.append(f"{sw.size} points: too many for a table, the rows are not printed; "
                    "write them with -o rows.csv (or --format csv)")

    def write(fh, progress=None):
        rows = _SweepRows(fh, fmt, columns, sw)
        for cols in sw.chunks(CHUNK_SIZE):
            feasible = cols["feasible"]
            stats["feasible"] += int(feasible.sum())
            rows.add(cols)
            if progress is not None:
                progress(len(feasible))
        rows.close()

    from ._io import Outputs

    show = sys.stderr.isatty() and sw.size > _PROGRESS_MIN_POINTS
    # rows and plot are made in full before either is put in place: nothing is written
    # when the command fails (an error, a signal, a full disk)
    with Outputs() as out:
        if show:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            with Progress(TextColumn("sweep"), BarColumn(), TextColumn("{task.completed:,}/{task.total:,}"),
                          TimeRemainingColumn(), console=_console(stderr=True), transient=True) as bar:
                task = bar.add_task("sweep", total=sw.size)
                _write_rows(out, targets[0], lambda fh: write(fh, lambda k: bar.advance(task, k)))
        else:
            _write_rows(out, targets[0], write)
        if plot_file:
            from .report import plot_sweep

            out.write(targets[1], lambda fh: plot_sweep(sw, plot_file, fh=fh), binary=True)
    _notes(out.notes)
    if stats["feasible"] < sw.size:
        msgs.append(f"{sw.size - stats['feasible']} of {sw.size} points are infeasible "
                    "(no ADC resolution meets the target; adc_bits is empty)")
    if not sw.dither_search:
        msgs.append(f"{sw.size} points: the dither columns are left empty above {DITHER_SEARCH_MAX_POINTS} points "
                    "and the real quantiser's worst case comes from its table (conservative by at most "
                    f"{TABLE_RTOL:.0e}); `gyrocalc solve` on a point gives both exactly")
    _warn(msgs)
    return ExitStatus.OK


def _write_rows(out, target, writer):
    if target is not None:
        out.write(target, writer)
    else:
        writer(sys.stdout)


class _SweepRows:
    """A sweep's rows written chunk by chunk in one of :data:`_SWEEP_FORMATS` (``None``: not
    written). CSV, JSON and JSON lines stream; YAML is dumped per chunk; the table is
    rendered at the end (on the terminal's console when ``fh`` is stdout)."""

    def __init__(self, fh, fmt, columns, sw):
        self.fh, self.fmt, self.columns, self.first = fh, fmt, columns, True
        self.table = {c: [] for c in _sweep_table_columns(sw)} if fmt == "table" else None
        if fmt == "csv":
            from .sweep import csv_header

            fh.write(csv_header(columns))
        elif fmt == "json":
            fh.write("[\n")

    def add(self, cols) -> None:
        from .sweep import format_chunk

        if self.fmt in ("csv", "jsonl"):
            self.fh.write(format_chunk(cols, self.columns, self.fmt))
        elif self.fmt == "json":  # JSON lines of numbers only: a comma ends each but the last
            text = format_chunk(cols, self.columns, "jsonl")
            self.fh.write(("" if self.first else ",\n") + text[:-1].replace("\n", ",\n"))
        elif self.fmt == "yaml":
            import json

            import yaml

            rows = [json.loads(line) for line in format_chunk(cols, self.columns, "jsonl").splitlines()]
            self.fh.write(yaml.safe_dump(rows, sort_keys=False))
        elif self.fmt == "table":
            import numpy as np

            n = len(cols["feasible"])
            for c, values in self.table.items():
                values.extend(np.broadcast_to(cols[c], (n,)).tolist())
        self.first = False

    def close(self) -> None:
        if self.fmt == "json":
            self.fh.write("\n]\n")
        elif self.fmt == "table":
            from .report import render_text, sweep_table

            if self.fh is sys.stdout:
                sweep_table(self.table, _console())
            else:
                self.fh.write(render_text(sweep_table, self.table))


def _sweep_table_columns(sw) -> list:
    """The table's columns: the swept inputs, then the answer (bits, sensitivity, margin, achieved)."""
    inputs = [a.column for a in sw.axes]
    return inputs + [c for c in ("adc_bits", "sensitivity_v", "margin_db", "achieved_angle_error_rad")
                     if c not in inputs]


# ---------------------------------------------------------------------------------------
# check


@main.command()
@click.argument("design_files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@_format_option(["table", "json", "yaml"], "table", "Report format")
@click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
              help="Write the report to this file (atomically) instead of stdout (`-`: stdout).")
@click.option("--junit-xml", "junit", type=click.Path(dir_okay=False, writable=True),
              help="Also write a JUnit XML report (one test case per check per file); `-`: to standard "
                   "output, in place of the report unless -o FILE is given.")
@_SET
@_query_options
def check(design_files, fmt, output, junit, overrides, **flags):
    """Check chosen designs against their specs (exit 0 all pass, 1 any fails, 2 bad input).

    Each DESIGN_FILE is a spec plus a `design:` block (adc_bits, noise_floor or
    noise_density, optionally gain, full_scale, margin). The checks: worst-case angle
    error within the target (less the margin), no clipping at the largest amplitude,
    the quantiser dithered, the linear model valid. `-` reads a file from standard
    input. The query flags patch every file; --noise-floor, --noise-density, --gain and
    --full-scale set the design's keys.
    """
    from .checks import check_design, design_from_document
    from .report import LoadError

    junit_stdout = junit == "-"
    if junit_stdout and output in ("-", "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1"):
        raise GyrocalcError(f"-o {output} and --junit-xml -: both would go to standard output; write one of them "
                            "to a file")
    fmt = _output_format("check", fmt, output, ("table", "json", "yaml"), "table")
    targets = [_check_output(output, "-o"), _check_output(junit, "--junit-xml")]
    if all(targets) and "stream" not in (targets[0].kind, targets[1].kind) and targets[0].same_file(targets[1]):
        raise GyrocalcError(f"-o {output} and --junit-xml {junit} are the same file; give two names")
    show_tb = click.get_current_context().find_root().params.get("traceback", False)
    results = []  # DesignReport or LoadError, in the order of the files
    for path in design_files:
        try:
            data, where, source = _document(path, overrides, flags, query=False, design=True)
            spec, design = design_from_document(data, where)
        except GyrocalcError as exc:
            # a file that does not load is reported (stderr, JUnit error) and the others
            # are still checked; bad input wins: exit 2
            if show_tb:
                raise
            _say(f"error: {exc}")
            from ._io import display_name

            results.append(LoadError("<stdin>" if str(path) == "-" else display_name(path), type(exc).__name__,
                                     str(exc)))
            continue
        results.append(check_design(spec, design, source=source))
    reports = [r for r in results if not isinstance(r, LoadError)]
    # the verdict, known before anything is printed (a closed pipe keeps it)
    _RESULT[0] = (ExitStatus.BAD_INPUT if len(reports) < len(results) else
                  ExitStatus.OK if all(r.passed for r in reports) else ExitStatus.CHECK_FAILED)
    from ._io import Outputs
    from .report import check_table, dumps, junit_xml, render_text

    data = {"passed": len(reports) == len(results) and all(r.passed for r in reports),
            "designs": [r.as_dict() for r in reports]}
    xml = junit_xml(results) if junit else None
    # the report file and the JUnit XML are committed together: both or neither
    with Outputs() as out:
        if targets[1] is not None:
            out.write(targets[1], lambda fh: fh.write(xml))
        if targets[0] is not None:
            text = render_text(check_table, reports) if fmt == "table" else dumps(data, fmt)
            out.write(targets[0], lambda fh: fh.write(text))
    _notes(out.notes)
    if junit_stdout:  # the XML is standard output's (then -o is a file, or not given)
        click.echo(xml, nl=False)
    elif targets[0] is None:
        _output(fmt, None, table=lambda console: check_table(reports, console), data=data)
    if len(reports) < len(results):
        return ExitStatus.BAD_INPUT
    return ExitStatus.OK if all(r.passed for r in reports) else ExitStatus.CHECK_FAILED


if __name__ == "__main__":  # pragma: no cover
    main()
