"""``gyrocalc solve``: from an angle target to ADC bits and input-stage sensitivity."""

from __future__ import annotations

import click

from ..errors import ExitStatus
from .inputs import load
from .options import FORMAT, OUTPUT, query_options, set_option
from .outputs import RESULT, check_output, notes, output_format, say, warn, write_result


@click.command("solve")
@click.argument("spec_file", required=False, type=click.Path(dir_okay=False))
@set_option("--set correlation=0.5 or --set 'noise_floor=[-80 dB, -100 dB]'")
@query_options
@click.option("--method", type=click.Choice(["linear", "exact"]), default="linear", show_default=True,
              help="Invert the linear model (13) or the exact statistics (3), (4).")
@click.option("--limits-design", "limits_design", type=click.Path(dir_okay=False), metavar="FILE",
              help="Write a design file with every item of the requirement set at its limit (one noise floor).")
@FORMAT
@OUTPUT
@click.option("--fail-if-infeasible", is_flag=True,
              help="Exit 1 when any noise floor is infeasible (the output is written in full first).")
def command(spec_file, overrides, method, fmt, output, limits_design, fail_if_infeasible, **flags):
    """From an angle target to ADC bits and input-stage sensitivity.

    SPEC_FILE is a YAML spec (see `gyrocalc schema`; `-` reads it from standard input);
    without one, the packaged default spec is used, or a spec built from the query flags
    (--target, --amplitude, --noise-floor or --noise-density, and --correlation are then
    required). The flags patch a spec file's keys.
    """
    from ..budget import CASE_KEYS, solve as solve_spec

    fmt = output_format("solve", fmt, output, ("table", "json", "yaml", "csv"), "table")
    if limits_design:
        check_output(limits_design, "--limits-design")
    spec, source, blocks, _, document = load(spec_file, overrides, flags, extra_blocks=("sweep", "design"),
                                             with_document=True)
    if limits_design and len(spec.noise_floor or (None,)) != 1:
        raise click.UsageError(f"--limits-design needs one noise floor; the spec gives {len(spec.noise_floor)} "
                               "(choose one with --noise-floor or --set noise_floor=...)")
    _notes(source, blocks)
    sol = solve_spec(spec, source=source, method=method)
    from ..report import solution_table

    data = sol.as_dict()
    # the status, known before the output is written (a closed pipe keeps it)
    RESULT[0] = status = (ExitStatus.CHECK_FAILED if fail_if_infeasible and not all(c.feasible for c in sol.cases)
                          else ExitStatus.OK)
    if limits_design:   # before the output: a reader that closes the pipe early does not stop it
        RESULT[0] = status = max(status, _write_limits_design(limits_design, document, spec, sol))
    write_result(fmt, output, table=lambda console: solution_table(sol, console), data=data,
                 csv=lambda: (data["cases"], CASE_KEYS))
    warn(sol.warnings)
    from ..sanity import solve_warnings

    warn(solve_warnings(sol))
    return status


def _write_limits_design(path, document, spec, sol) -> int:
    """``--limits-design``: the requirement set as a design file (exit 1 where there is none)."""
    from ..allocation import limits_design
    from ..report import write_atomic

    case = sol.cases[0]
    if case.limit_bits is None:
        say(f"no limits design written to {path}: the spec's point is infeasible, so there is no requirement set "
            "(exit 1)")
        return ExitStatus.CHECK_FAILED
    import yaml

    text = yaml.safe_dump(limits_design(document, spec, case, sol.systematics), sort_keys=False,
                          allow_unicode=True)
    write_atomic(path, "# every item of gyrocalc solve's requirement set at its limit (SI numbers where "
                       "written bare): `gyrocalc check` passes, one item 5 % beyond fails\n" + text)
    notes([f"wrote {path}: the requirement set at its limits"])
    return ExitStatus.OK


def _notes(source: str, blocks: dict) -> None:
    """The notes of a spec solved in part (a sweep: or design: block) or the packaged default."""
    from ..spec import DEFAULT_SPEC

    for name in blocks:
        click.echo(f"note: solving the spec part; the {name}: block is for `gyrocalc "
                   f"{'sweep' if name == 'sweep' else 'check'}`", err=True)
    if source == DEFAULT_SPEC:
        click.echo("note: no spec file given; using the packaged default spec "
                   "(gyrocalc/data/default.yaml, the same as configs/hrg-baseline.yaml)", err=True)
