"""``gyrocalc check``: chosen designs against their specs, for CI (exit 0 all pass, 1 any fails, 2 bad input)."""

from __future__ import annotations

import click

from ..errors import ExitStatus, GyrocalcError
from .inputs import document
from .options import SET, format_option, query_options
from .outputs import RESULT, check_output, notes, output_format, say, write_result

#: names of standard output for -o (beside --junit-xml -, which writes there too)
_STDOUT_NAMES = ("-", "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1")


@click.command("check")
@click.argument("design_files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@format_option(["table", "json", "yaml"], "table", "Report format")
@click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
              help="Write the report to this file (atomically) instead of stdout (`-`: stdout).")
@click.option("--junit-xml", "junit", type=click.Path(dir_okay=False, writable=True),
              help="Also write a JUnit XML report (one test case per check per file); `-`: to standard "
                   "output, in place of the report unless -o FILE is given.")
@SET
@query_options
def command(design_files, fmt, output, junit, overrides, **flags):
    """Check chosen designs against their specs (exit 0 all pass, 1 any fails, 2 bad input).

    Each DESIGN_FILE is a spec plus a `design:` block (adc_bits, noise_floor or
    noise_density, optionally gain, full_scale, margin). The checks: worst-case angle
    error within the target (less the margin), no clipping at the largest amplitude,
    the quantiser dithered, the linear model valid. `-` reads a file from standard
    input. The query flags patch every file; --noise-floor, --noise-density, --gain and
    --full-scale set the design's keys.
    """
    if junit == "-" and output in _STDOUT_NAMES:
        raise GyrocalcError(f"-o {output} and --junit-xml -: both would go to standard output; write one of them "
                            "to a file")
    fmt = output_format("check", fmt, output, ("table", "json", "yaml"), "table")
    targets = [check_output(output, "-o"), check_output(junit, "--junit-xml")]
    if all(targets) and "stream" not in (targets[0].kind, targets[1].kind) and targets[0].same_file(targets[1]):
        raise GyrocalcError(f"-o {output} and --junit-xml {junit} are the same file; give two names")
    results = [_check_file(path, overrides, flags) for path in design_files]
    # the verdict, known before anything is printed (a closed pipe keeps it)
    RESULT[0] = status = _status(results)
    _write(results, fmt, targets, junit)
    return status


def _check_file(path, overrides, flags: dict):
    """One design file checked: its :class:`~gyrocalc.checks.DesignReport`, or a
    :class:`~gyrocalc.report.LoadError` when it does not load (said on stderr; the
    other files are still checked, and bad input wins: exit 2)."""
    from ..checks import check_design, design_from_document

    try:
        data, where, source = document(path, overrides, flags, query=False, design=True)
        spec, design = design_from_document(data, where)
    except GyrocalcError as exc:
        if click.get_current_context().find_root().params.get("traceback", False):
            raise
        say(f"error: {exc}")
        from .._io import display_name
        from ..report import LoadError

        return LoadError("<stdin>" if str(path) == "-" else display_name(path), type(exc).__name__, str(exc))
    return check_design(spec, design, source=source)


def _status(results) -> ExitStatus:
    """Bad input if a file did not load, else OK when every design passes, else a failed check."""
    from ..report import LoadError

    reports = [r for r in results if not isinstance(r, LoadError)]
    return (ExitStatus.BAD_INPUT if len(reports) < len(results) else
            ExitStatus.OK if all(r.passed for r in reports) else ExitStatus.CHECK_FAILED)


def _write(results, fmt, targets, junit) -> None:
    """The report (to -o or stdout) and the JUnit XML (to its file or stdout)."""
    from .._io import Outputs
    from ..report import LoadError, check_table, dumps, junit_xml, render_text

    reports = [r for r in results if not isinstance(r, LoadError)]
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
    notes(out.notes)
    if junit == "-":  # the XML is standard output's (then -o is a file, or not given)
        click.echo(xml, nl=False)
    elif targets[0] is None:
        write_result(fmt, None, table=lambda console: check_table(reports, console), data=data)
