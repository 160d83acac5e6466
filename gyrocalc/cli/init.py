"""``gyrocalc init``: write a commented starter spec."""

from __future__ import annotations

import os

import click

from ..errors import ExitStatus, GyrocalcError
from .outputs import notes


def starter_spec() -> str:
    """The commented starter spec that `gyrocalc init` writes (it validates and solves)."""
    from pathlib import Path

    return (Path(__file__).parent.parent / "data" / "starter.yaml").read_text(encoding="utf-8")


@click.command("init", short_help="Write a commented starter spec.")
@click.argument("file", required=False, default="gyrocalc.yaml", type=click.Path(dir_okay=False))
@click.option("--force", is_flag=True, help="Overwrite FILE if it exists.")
def command(file, force):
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
    from .._io import write_atomic

    notes(write_atomic(file, text, option="gyrocalc init"))
    click.echo(f"wrote {file}; next: gyrocalc solve {file}", err=True)
    return ExitStatus.OK
