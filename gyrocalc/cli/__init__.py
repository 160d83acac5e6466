"""The command line: ``gyrocalc solve | check | simulate | sweep | error | init | schema``.

The only package that prints or exits. The group :func:`main` is here; each command is
one module of wiring from its arguments to the core and to :mod:`gyrocalc.report`:

    options.py   the options the commands share: number types, --format, -o, --set, the query flags
    inputs.py    spec and design files (``-``: standard input), --set and the query flags applied
    outputs.py   formats, -o files, the terminal, one-line errors, exit statuses (the group's runner)
    solve.py, check.py, simulate.py, sweep.py, error.py, init.py, schema.py   the commands

Exit statuses and the terminal's rules: see :mod:`gyrocalc.cli.outputs`.
"""

from __future__ import annotations

import os

# The CLI's process is ours: skip pydantic's scan of installed distributions for
# plugins (an entry-point search of all of site-packages, ~10-30 ms per start-up).
os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")

import click  # noqa: E402

from .outputs import Group  # noqa: E402

__all__ = ["main"]

#: the commands, each the ``command`` of its module here
COMMANDS = ("check", "error", "init", "schema", "simulate", "solve", "sweep")


class _Commands(Group):
    """The group of :data:`COMMANDS`, each imported when it is asked for (a run imports
    its command only; the help and shell completion list them all)."""

    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        # an unknown name loads them all: click's "Did you mean" looks through them
        for wanted in (name,) if name in COMMANDS else COMMANDS:
            if wanted not in self.commands:
                from importlib import import_module

                self.add_command(import_module(f"{__name__}.{wanted}").command)
        return super().get_command(ctx, name)


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--traceback", is_flag=True, help="Show the Python traceback on errors.")
@click.version_option(package_name="gyrocalc")
def main(traceback: bool) -> None:
    """gyrocalc: ADC bits and input-stage sensitivity for wave-gyroscope read-out.

    The angle alpha = atan2(U1, U2) is measured from two noisy envelope amplitudes;
    gyrocalc inverts the error model to the electronics that meet an angle target.
    """
