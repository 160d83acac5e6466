"""``gyrocalc schema``: the JSON Schema of spec files."""

from __future__ import annotations

import click

from ..errors import ExitStatus
from .options import format_option
from .outputs import emit, output_format


@click.command("schema", short_help="Print the JSON Schema of spec files.")
@click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
              help="Write the schema to this file (atomically) instead of stdout.")
@format_option(["json"], "json", "Schema format")
def command(output, fmt):
    """Print the JSON Schema of spec files (for editors' YAML language servers)."""
    import json

    from ..spec import spec_json_schema

    output_format("schema", fmt, output, ("json",), "json")
    emit(json.dumps(spec_json_schema(), indent=2) + "\n", output)
    return ExitStatus.OK
