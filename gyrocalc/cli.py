"""The command line: ``gyrocalc solve | schema | ...``. The only module that prints or exits.

Exit status: 0 success or check passed, 1 a design check failed, 2 bad input or usage,
130 interrupted. Errors are one line on stderr; ``--traceback`` shows the Python
traceback instead.
"""

from __future__ import annotations

import sys

import click

from .errors import ExitStatus, GyrocalcError

__all__ = ["main"]


class _Group(click.Group):
    """A click group that turns known failures into one-line errors and exit codes."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        argv = list(sys.argv[1:] if args is None else args)
        show_tb = "--traceback" in argv
        try:
            rv = super().main(argv, prog_name or "gyrocalc", complete_var, standalone_mode=False, **extra)
            code = rv if isinstance(rv, int) else ExitStatus.OK
        except click.exceptions.NoArgsIsHelpError as exc:  # pragma: no cover - click >= 8.2
            click.echo(exc.ctx.get_help())
            code = ExitStatus.OK
        except click.ClickException as exc:
            exc.show()
            code = ExitStatus.BAD_INPUT if exc.exit_code not in (0, 1) else exc.exit_code
        except (click.Abort, KeyboardInterrupt):
            if show_tb:
                raise
            click.echo("interrupted", err=True)
            code = ExitStatus.INTERRUPTED
        except GyrocalcError as exc:
            if show_tb:
                raise
            click.echo(f"error: {exc}", err=True)
            code = ExitStatus.BAD_INPUT
        except BrokenPipeError:  # pragma: no cover - `gyrocalc ... | head`
            code = ExitStatus.OK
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

    return Console(stderr=stderr, highlight=False, soft_wrap=False)


def _emit(text: str, output: str | None) -> None:
    """Write machine-readable output to a file (atomically) or stdout."""
    if output:
        from .report import write_atomic

        write_atomic(output, text)
    else:
        click.echo(text, nl=False)


def _warn(messages) -> None:
    for m in messages:
        click.echo(f"warning: {m}", err=True)


_FORMAT = click.option("--format", "fmt", type=click.Choice(["table", "json", "yaml", "csv"]),
                       default="table", show_default=True, help="Output format.")
_OUTPUT = click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
                       help="Write to this file (atomically) instead of stdout.")

# quick-query flags: (option name, spec path, help)
_QUERY_FLAGS = (
    ("target", ("target", "angle_error"), "Allowed angle error, e.g. '10 arcsec'."),
    ("level", ("target", "level"), "Target level: '1 sigma', '3 sigma' or a coverage such as 0.9973."),
    ("amplitude", ("amplitude",), "Amplitude range at the input stage, e.g. '50 mV..2 V'."),
    ("noise_floor", ("noise_floor",), "Noise floor(s), e.g. '-100 dB' (repeatable)."),
    ("correlation", ("correlation",), "Correlation r of the channels' noise."),
    ("full_scale", ("adc", "full_scale"), "ADC full scale (peak), e.g. '2.5 V'."),
    ("gain", ("front_end", "gain"), "Front-end gain [V/V]."),
    ("bandwidth", ("front_end", "bandwidth"), "Noise bandwidth, e.g. '100 Hz'."),
    ("enob_loss", ("adc", "enob_loss"), "Bits lost to ADC non-idealities."),
    ("samples", ("adc", "samples_per_estimate"), "Samples averaged per envelope estimate."),
)


def _query_options(f):
    for name, _, help_ in reversed(_QUERY_FLAGS):
        opt = "--" + name.replace("_", "-")
        if name == "noise_floor":
            f = click.option(opt, name, multiple=True, help=help_)(f)
        elif name == "correlation":
            f = click.option(opt, "-r", name, type=float, help=help_)(f)
        elif name == "samples":
            f = click.option(opt, name, type=int, help=help_)(f)
        elif name in ("gain", "enob_loss"):
            f = click.option(opt, name, type=float, help=help_)(f)
        else:
            f = click.option(opt, name, help=help_)(f)
    return f


def _load(spec_file, overrides, flags: dict, extra_blocks=()):
    """Build a validated spec from a file (or the default, or flags alone) and overrides."""
    from .errors import SpecError
    from .spec import DEFAULT_SPEC, SourceMap, apply_overrides, load_document, validate_spec
    from .units import parse_amplitude_range

    given = {k: v for k, v in flags.items() if v not in (None, ())}
    if spec_file is None and given:
        data, where = {}, SourceMap("command line", {(): ("command line", None)})
    else:
        data, where = load_document(spec_file)
    data = apply_overrides(data, where, overrides)
    for name, path, _ in _QUERY_FLAGS:
        if name not in given:
            continue
        value = given[name]
        flag = "--" + name.replace("_", "-")
        if name == "amplitude":
            try:
                lo, hi = parse_amplitude_range(value)
            except GyrocalcError as exc:
                raise SpecError(str(exc), file=flag) from None
            value = {"min": lo, "max": hi}
        elif name == "noise_floor":
            value = list(value) if len(value) > 1 else value[0]
        node = data
        for p in path[:-1]:
            node = node.setdefault(p, {}) if isinstance(node.get(p), dict) or p not in node else node[p]
        node[path[-1]] = value
        where.lines[path] = (flag, None)
        for k in [k for k in where.lines if len(k) > len(path) and k[:len(path)] == path]:
            where.lines[k] = (flag, None)
    blocks = {k: data.pop(k) for k in extra_blocks if k in data}
    spec = validate_spec(data, where)
    source = DEFAULT_SPEC if spec_file is None and not given else (str(spec_file) if spec_file else "command line")
    return spec, source, blocks, where


# ---------------------------------------------------------------------------------------
# solve


@main.command()
@click.argument("spec_file", required=False, type=click.Path(dir_okay=False))
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a spec key, e.g. --set correlation=0.5 (repeatable).")
@_query_options
@_FORMAT
@_OUTPUT
def solve(spec_file, overrides, fmt, output, **flags):
    """From an angle target to ADC bits and input-stage sensitivity.

    SPEC_FILE is a YAML spec (see `gyrocalc schema`); without one, the packaged default
    spec is used, or a spec built from the query flags (--target, --amplitude,
    --noise-floor and --correlation are then required).
    """
    from .budget import CASE_KEYS, solve as solve_spec
    from .spec import DEFAULT_SPEC

    spec, source, _, _ = _load(spec_file, overrides, flags)
    if source == DEFAULT_SPEC:
        click.echo("note: no spec file given; using the packaged default spec "
                   "(gyrocalc/data/default.yaml, the same as configs/hrg-baseline.yaml)", err=True)
    sol = solve_spec(spec, source=source)
    if fmt == "table" and not output:
        from .report import solution_table

        solution_table(sol, _console())
    elif fmt in ("json", "yaml", "table"):
        from .report import dumps

        _emit(dumps(sol.as_dict(), "yaml" if fmt == "yaml" else "json"), output)
    else:
        from .report import rows_to_csv

        _emit(rows_to_csv(sol.as_dict()["cases"], CASE_KEYS), output)
    _warn(sol.warnings)
    return ExitStatus.OK


@main.command()
@click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
              help="Write the schema to this file instead of stdout.")
def schema(output):
    """Print the JSON Schema of spec files (for editors' YAML language servers)."""
    import json

    from .spec import spec_json_schema

    _emit(json.dumps(spec_json_schema(), indent=2) + "\n", output)
    return ExitStatus.OK


if __name__ == "__main__":  # pragma: no cover
    main()
