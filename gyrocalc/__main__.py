"""``python -m gyrocalc``: the same as the ``gyrocalc`` command."""

from gyrocalc.cli import main

main()
