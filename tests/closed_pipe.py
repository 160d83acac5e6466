"""A command run into a pipe whose reader has gone: the tests of closed-pipe exit statuses."""

import os
import subprocess
import sys


def into_closed_pipe(args, env):
    """Run ``python -m gyrocalc ARGS`` with its stdout a pipe closed before the first byte
    (every write is EPIPE); the completed process, stderr as text."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        return subprocess.run([sys.executable, "-m", "gyrocalc", *args], env=env, stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
