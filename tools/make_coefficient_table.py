#!/usr/bin/env python
"""Generate gyrocalc/data/torus-coefficient.npy, the real quantiser's worst-case coefficient table.

    python tools/make_coefficient_table.py                 # the whole table (about 12 min on 2 cores)
    python tools/make_coefficient_table.py --jobs 1 -o out.npy

Every node is the torus search of the exact model (:func:`gyrocalc.torus_nodes.node_values`,
the same grid and refinement as :func:`gyrocalc.quantiser.torus_worst`) at the nodes
:mod:`gyrocalc.torus_table` defines. The values are stored as float32 rounded up (never
below the float64 search), x-major; the node axes are the module's (its loader checks the
shape); tests/test_torus_table.py regenerates a sample of nodes and compares.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gyrocalc import torus_table  # noqa: E402
from gyrocalc.torus_nodes import node_values  # noqa: E402


def _one(k):
    return k, node_values(float(torus_table.S_NODES[k]), torus_table.RHO_NODES, torus_table.X_NODES)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(torus_table.TABLE_PATH))
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    args = ap.parse_args(argv)
    if not args.output.endswith(".npy"):
        ap.error(f"-o {args.output}: the table is a .npy file")
    s = torus_table.S_NODES
    w = np.empty((s.size, torus_table.RHO_NODES.size, torus_table.X_NODES.size))
    t0 = time.perf_counter()
    order = np.argsort(-s)        # the costly (large-s) rows first, for an even finish
    with ProcessPoolExecutor(args.jobs) as pool:
        for done, (k, row) in enumerate(pool.map(_one, order, chunksize=1), 1):
            w[k] = row
            if done % 20 == 0 or done == s.size:
                print(f"{done}/{s.size} rows, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    torus_table.save(args.output, w)
    print(f"wrote {args.output} ({Path(args.output).stat().st_size / 1e6:.1f} MB)", file=sys.stderr)


if __name__ == "__main__":
    main()
