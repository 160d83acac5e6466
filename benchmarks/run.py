#!/usr/bin/env python
"""Side-by-side benchmarks: gyrocalc against the tools an engineer would otherwise use.

    python benchmarks/run.py            # full run (about ten minutes on 2 cores)
    python benchmarks/run.py --quick    # small sizes, seconds (run by the tests)
    python benchmarks/run.py --suite    # adds the default test tier's row (minutes more)
    python benchmarks/run.py --repeat 9 --json results.json

Each pair runs in the same process run, on the same inputs, interleaved repetition by
repetition; the table shows median wall-clock times and ratio = gyrocalc / peer (lower is
better for gyrocalc).  The "target" column is the issue's goal for that ratio.

The script exits 0 whether or not a target is met (it is a measurement), 1 when the two
sides' answers disagree beyond the stated tolerance (or the suite fails), 2 on bad usage.  Needs the ``bench``
extra (``pip install ".[bench]"``) for ``uncertainties``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "hrg-baseline.yaml"

# the closed-form sweep peer and the sweep file use the baseline spec's constants
BASE = dict(sigma_target_rad=math.radians(0.01), reference_v=2.5, full_scale_v=2.5,
            channel_noise_ratio=1.0, enob_loss=0.0, samples_per_estimate=1, gain=1.0,
            bandwidth_hz=100.0, level_k=1.0)


class Disagreement(Exception):
    """The two sides of a pair gave different answers."""


@dataclass
class Row:
    name: str
    gyro_s: float | None
    peer_s: float | None
    target: str                   # e.g. "<= 1/500" printed as "speed-up >= 500x"
    target_ratio: float | None    # the largest allowed gyro/peer ratio
    size: str = ""
    agreement: str = ""
    note: str = ""
    gyro_times: list = field(default_factory=list)
    peer_times: list = field(default_factory=list)
    status: str = ""              # "refused": gyrocalc declined the input (target not met)

    @property
    def ratio(self):
        if self.gyro_s is None or self.peer_s is None:
            return None
        return self.gyro_s / self.peer_s

    @property
    def met(self):
        if self.status:
            return False
        if self.ratio is None or self.target_ratio is None:
            return None
        return self.ratio <= self.target_ratio


def interleaved(gyro, peer, repeat, peer_repeat=None, peer_warm=None):
    """Time ``gyro()`` and ``peer()`` alternately; return (gyro_times, peer_times).

    Both are called once first (imports, caches, warm-up) and those calls are not timed;
    a slow peer may pass a cheaper ``peer_warm`` (e.g. one point) for that.
    """
    peer_repeat = repeat if peer_repeat is None else peer_repeat
    gyro()
    (peer_warm or peer)()
    gt, pt = [], []
    for i in range(max(repeat, peer_repeat)):
        if i < repeat:
            t = time.perf_counter()
            gyro()
            gt.append(time.perf_counter() - t)
        if i < peer_repeat:
            t = time.perf_counter()
            peer()
            pt.append(time.perf_counter() - t)
    return gt, pt


def design_points(n, seed, snr=(1e-3, 0.3)):
    """Random design points: amplitude 10 mV..2 V, any angle, s/A log-uniform in snr,
    s2/s1 in 0.5..2, |r| <= 0.9."""
    rng = np.random.default_rng(seed)
    a = 10.0 ** rng.uniform(-2, math.log10(2.0), n)
    alpha = rng.uniform(-math.pi, math.pi, n)
    s1 = a * 10.0 ** rng.uniform(math.log10(snr[0]), math.log10(snr[1]), n)
    s2 = s1 * rng.uniform(0.5, 2.0, n)
    r = rng.uniform(-0.9, 0.9, n)
    return a * np.sin(alpha), a * np.cos(alpha), s1, s2, r


# ---------------------------------------------------------------------------
# 1. linear angle error vs uncertainties
# ---------------------------------------------------------------------------
def bench_linear(quick, repeat):
    import uncertainties
    from uncertainties import umath

    from gyrocalc.errormodel import linear_variance

    n = 2_000 if quick else 100_000
    u1, u2, s1, s2, r = design_points(n, 1)
    out = {}

    def gyro():
        out["g"] = np.sqrt(linear_variance(u1, u2, s1, s2, r))

    def peer():
        res = np.empty(n)
        for i in range(n):
            c = r[i] * s1[i] * s2[i]
            cov = [[s1[i] * s1[i], c], [c, s2[i] * s2[i]]]
            x1, x2 = uncertainties.correlated_values([u1[i], u2[i]], cov)
            res[i] = umath.atan2(x1, x2).std_dev
        out["p"] = res

    def warm():
        x1, x2 = uncertainties.correlated_values([u1[0], u2[0]], [[s1[0] ** 2, 0.0], [0.0, s2[0] ** 2]])
        umath.atan2(x1, x2).std_dev

    gt, pt = interleaved(gyro, peer, repeat, min(repeat, 3), warm)
    rel = float(np.max(np.abs(out["g"] / out["p"] - 1.0)))
    row = Row("1 linear std vs uncertainties", statistics.median(gt), statistics.median(pt),
              ">= 500x faster", 1 / 500, f"{n} points", f"max rel {rel:.1e} (tol 1e-12)",
              gyro_times=gt, peer_times=pt)
    if not rel <= 1e-12:
        raise Disagreement(row, f"linear std differs from uncertainties by {rel:.3g} relative")
    return row


# ---------------------------------------------------------------------------
# 2. exact mean/std vs scipy dblquad of the seed's (3), (4)
# ---------------------------------------------------------------------------
def dblquad_moments(u1, u2, s1, s2, r, eps=1e-10):
    """Mean and std of e = wrap(atan2(U1, U2) - alpha0) by 2-D adaptive quadrature of the
    seed's (3), (4) over the bivariate normal, in standardised noise variables over
    +-8 sigma. The error is scaled by the linear std so the integrands are O(1)."""
    from scipy.integrate import IntegrationWarning, dblquad

    a0 = math.atan2(u1, u2)
    scale = math.sqrt((s1 * s1 * u2 * u2 + s2 * s2 * u1 * u1 - 2 * r * s1 * s2 * u1 * u2)
                      / (u1 * u1 + u2 * u2) ** 2)
    c = math.sqrt(1.0 - r * r)
    k = 1.0 / (2.0 * math.pi)
    pi, twopi, exp, atan2 = math.pi, 2.0 * math.pi, math.exp, math.atan2

    def err(z2, z1):
        d = atan2(u1 + s1 * z1, u2 + s2 * (r * z1 + c * z2)) - a0
        if d > pi:
            d -= twopi
        elif d <= -pi:
            d += twopi
        return d / scale

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", IntegrationWarning)
        mean, _ = dblquad(lambda z2, z1: err(z2, z1) * k * exp(-0.5 * (z1 * z1 + z2 * z2)),
                          -8.0, 8.0, -8.0, 8.0, epsabs=eps, epsrel=eps)
        var, _ = dblquad(lambda z2, z1: (err(z2, z1) - mean) ** 2 * k
                         * exp(-0.5 * (z1 * z1 + z2 * z2)),
                         -8.0, 8.0, -8.0, 8.0, epsabs=eps, epsrel=eps)
    warned = any(issubclass(w.category, IntegrationWarning) for w in caught)
    return mean * scale, math.sqrt(var) * scale, warned


def bench_exact(quick, repeat):
    from gyrocalc.errormodel import angle_error

    n = 10 if quick else 200
    pts = design_points(n, 2)
    out = {}

    def gyro():
        out["g"] = angle_error(*pts, method="exact")

    def peer():
        out["p"] = np.array([dblquad_moments(*p) for p in zip(*(a.tolist() for a in pts))])

    gt, pt = interleaved(gyro, peer, repeat, 1 if quick else min(repeat, 2),
                         lambda: dblquad_moments(*(float(a[0]) for a in pts), eps=1e-4))
    g, p = out["g"], out["p"]
    rel_std = float(np.max(np.abs(g.std_rad / p[:, 1] - 1.0)))
    rel_mean = float(np.max(np.abs(g.mean_rad - p[:, 0]) / p[:, 1]))
    n_warn = int(np.sum(p[:, 2]))
    row = Row("2 exact mean/std vs dblquad", statistics.median(gt), statistics.median(pt),
              ">= 10000x faster", 1 / 10_000, f"{n} points, s/A 1e-3..0.3",
              f"std max rel {rel_std:.1e}, mean max {rel_mean:.1e} std (tol 1e-7)",
              f"dblquad warned on {n_warn} points" if n_warn else "",
              gyro_times=gt, peer_times=pt)
    if not (rel_std <= 1e-7 and rel_mean <= 1e-7):
        raise Disagreement(row, f"exact differs from dblquad: std {rel_std:.3g} rel, "
                                f"mean {rel_mean:.3g} std")
    return row


# ---------------------------------------------------------------------------
# 3. Monte Carlo vs numpy's raw correlated normal pairs
# ---------------------------------------------------------------------------
def bench_mc(quick, repeat):
    from gyrocalc.errormodel import angle_error
    from gyrocalc.montecarlo import monte_carlo

    npts, trials = (10, 20_000) if quick else (10, 200_000)
    u1, u2, s1, s2, r = design_points(npts, 3, snr=(1e-3, 0.1))
    out = {}

    def gyro():
        out["g"] = monte_carlo(u1, u2, s1, s2, r, seed=7, trials=trials)

    def peer():
        # the bare draw: z1, z' standard normal, n1 = s1 z1, n2 = s2 (r z1 + sqrt(1-r^2) z')
        rng = np.random.default_rng(7)
        z1 = rng.standard_normal((npts, trials))
        z2 = rng.standard_normal((npts, trials))
        z2 *= np.sqrt(1.0 - r * r)[:, None]
        z2 += r[:, None] * z1
        z1 *= s1[:, None]
        z2 *= s2[:, None]
        out["p"] = (z1, z2)

    gt, pt = interleaved(gyro, peer, repeat)
    del out["p"]
    # sanity: the sampler's std is within 6 standard errors of the exact one
    g = out["g"]
    ex = angle_error(u1, u2, s1, s2, r, method="exact")
    z = float(np.max(np.abs(g.std_rad - ex.std_rad) / g.std_se_rad))
    row = Row("3 monte_carlo vs numpy draws", statistics.median(gt), statistics.median(pt),
              "<= 2x numpy", 2.0, f"{npts} points x {trials} trials",
              f"std vs exact max {z:.1f} SE (tol 6)", gyro_times=gt, peer_times=pt)
    if not z <= 6.0:
        raise Disagreement(row, f"Monte Carlo std is {z:.3g} standard errors from exact")
    return row


# ---------------------------------------------------------------------------
# 4. a terminal query as a whole process
# ---------------------------------------------------------------------------
#: processes run with bytecode caching on, as an installed package has it: where
#: PYTHONDONTWRITEBYTECODE is set (as on this project's machines), an editable checkout
#: would otherwise recompile every module at each start, which no installed user sees
_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

#: the issue's quiet terminal query: one design point where the real quantiser decides
QUIET_SPEC = """\
# benchmark: the issue's quiet terminal query
target: {{angle_error: 0.01 deg}}
amplitude: {{min: 200 mV, max: 2 V}}
noise_floor: {floor}
correlation: 0.2
adc: {{full_scale: 2.5 V}}
"""
FIVE_FLOORS = "[-100 dB, -105 dB, -110 dB, -115 dB, -120 dB]"


def _run(cmd, **kw):
    kw.setdefault("env", _ENV)
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, **kw)
    return time.perf_counter() - t, p


def _last_line(p):
    return (p.stderr.strip().splitlines() or ["(no message)"])[-1][:300]


def bench_solve(quick, repeat):
    """The quiet terminal query, one floor and five, as whole processes against the
    import floor (python + numpy + yaml + click + rich), interleaved run by run."""
    reps = 3 if quick else max(repeat, 15)
    floor_cmd = [sys.executable, "-c", "import numpy, yaml, click, rich"]
    rows = []
    with tempfile.TemporaryDirectory(prefix="gyrobench-") as tmp:
        for tag, floor, n_expected, target in (("one quiet floor", "-100 dB", 1, 1.5),
                                               ("five quiet floors", FIVE_FLOORS, 5, 1.6)):
            spec = Path(tmp) / f"quiet-{n_expected}.yaml"
            spec.write_text(QUIET_SPEC.format(floor=floor))
            args = ["solve", str(spec), "--format", "json"]
            variants = [("python -m gyrocalc", [sys.executable, "-m", "gyrocalc", *args])]
            on_path = None if quick else shutil.which("gyrocalc")   # quick: python -m only
            if on_path:
                variants.append(("gyrocalc on PATH", [on_path, *args]))
            beside = Path(sys.executable).with_name("gyrocalc")
            if not quick and beside.exists() and (not on_path or Path(on_path).resolve() != beside.resolve()):
                variants.append(("gyrocalc beside python", [str(beside), *args]))
            for label, cmd in variants:
                name = f"4 solve, {tag} ({label}) vs import floor"
                dt, p = _run(cmd)
                if p.returncode != 0:
                    raise Disagreement(None, f"{name}: exited {p.returncode}: {_last_line(p)}")
                cases = json.loads(p.stdout)["cases"]
                ok = len(cases) == n_expected and all(c["adc_bits"] is not None for c in cases)
                gt, pt = [], []
                _run(floor_cmd)
                for _ in range(reps):
                    gt.append(_run(cmd)[0])
                    pt.append(_run(floor_cmd)[0])
                note = ""
                if on_path and cmd[0] == on_path and "shims" in on_path:
                    note = "PATH entry is a pyenv shim (adds its own start-up)"
                row = Row(name, statistics.median(gt), statistics.median(pt),
                          f"<= {target:g}x floor", target, f"{reps} runs, {len(cases)} cases",
                          f"exit 0, JSON parsed, {len(cases)} cases with bits", note,
                          gyro_times=gt, peer_times=pt)
                if not ok:
                    raise Disagreement(row, f"{name}: expected {n_expected} cases with bits, "
                                            f"got {[c['adc_bits'] for c in cases]}")
                rows.append(row)
    return rows


# ---------------------------------------------------------------------------
# 5. a million-point quiet sweep to CSV vs numpy.savetxt of as many cells
# ---------------------------------------------------------------------------
SWEEP_FILE = QUIET_SPEC.format(floor="-100 dB").replace("{", "{{").replace("}", "}}") + """\
sweep:
  mode: grid
  correlation: {{from: -0.9, to: 0.9, num: {num}}}
  noise_floor: {{from: -90 dB, to: -120 dB, num: {num}}}
"""

#: numpy writing an array of the sweep's shape, as a whole process like the sweep
SAVETXT = ("import sys, numpy as np; "
           "a = np.random.default_rng(0).random((int(sys.argv[1]), int(sys.argv[2]))); "
           "np.savetxt(sys.argv[3], a, delimiter=',')")

#: the CSV columns compared with solve on the sampled rows (bits and dither columns)
SWEEP_CHECKED = ("adc_bits", "achieved_sigma_rad", "adc_bits_with_dither",
                 "achieved_with_dither_rad", "dither_v")


def _csv_rows(path, picks, filled="adc_bits_with_dither"):
    """(header, number of data rows, {index: row}, rows with column ``filled`` non-empty)
    of a CSV, streamed (1e6 rows)."""
    picks = set(picks)
    got, n_filled = {}, 0
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().rstrip("\n").split(",")
        col = header.index(filled)
        n = 0
        for n, line in enumerate(fh, 1):
            cells = line.rstrip("\n").split(",")
            n_filled += cells[col] != ""
            if n - 1 in picks:
                got[n - 1] = dict(zip(header, cells))
    return header, n, got, n_filled


def _same(csv_text, value, rtol=1e-11):
    """A CSV cell against solve's value: both empty, or equal to ``rtol``."""
    if value is None:
        return csv_text == ""
    if csv_text == "":
        return False
    x = float(csv_text)
    return abs(x - float(value)) <= rtol * max(abs(float(value)), 1e-300)


def bench_sweep(quick, repeat):
    """The issue's million-point quiet sweep (correlation x noise floor) to CSV, against
    numpy.savetxt of an array of as many rows and columns; 12 rows against solve."""
    from gyrocalc.budget import solve
    from gyrocalc.spec import load_spec

    num = 30 if quick else 1000
    reps = 1 if quick else max(1, min(repeat, 3))
    n = num * num
    name = "5 quiet sweep to CSV vs numpy.savetxt"
    with tempfile.TemporaryDirectory(prefix="gyrobench-") as tmp:
        tmp = Path(tmp)
        spec, small = tmp / "sweep.yaml", tmp / "sweep-warm.yaml"
        spec.write_text(SWEEP_FILE.format(num=num))
        small.write_text(SWEEP_FILE.format(num=3))
        g_csv, p_csv = tmp / "gyro.csv", tmp / "numpy.csv"
        gcmd = [sys.executable, "-m", "gyrocalc", "sweep", str(spec), "-o", str(g_csv)]
        # untimed warm-up on 9 points (bytecode, page cache); it gives the column count
        dt, p = _run([sys.executable, "-m", "gyrocalc", "sweep", str(small), "-o", str(g_csv)])
        if p.returncode != 0:
            raise Disagreement(None, f"gyrocalc sweep exited {p.returncode}: {_last_line(p)}")
        ncol = len(g_csv.read_text().splitlines()[0].split(","))
        pcmd = [sys.executable, "-c", SAVETXT, str(n), str(ncol), str(p_csv)]
        _run([*pcmd[:3], "9", str(ncol), str(p_csv)])       # its warm-up: 9 rows too
        gt, pt = [], []
        for _ in range(reps):
            dt, p = _run(gcmd)
            if p.returncode != 0:
                raise Disagreement(None, f"gyrocalc sweep exited {p.returncode}: {_last_line(p)}")
            gt.append(dt)
            dt, pp = _run(pcmd)
            if pp.returncode != 0:
                raise Disagreement(None, f"numpy.savetxt exited {pp.returncode}: {_last_line(pp)}")
            pt.append(dt)
        picks = np.linspace(0, n - 1, 12).astype(int).tolist()
        header, nrows, got, n_dither = _csv_rows(g_csv, picks)
        agree, dithered = 0, 0
        # solve on the grid's own values: the CSV's 12 digits of a floor in dB move the
        # noise by up to ~1e-11 relative, and the achieved error with it
        corr, floors = np.linspace(-0.9, 0.9, num), np.linspace(-90.0, -120.0, num)
        for i in picks:
            row = got.get(i, {})
            r, f = float(corr[i // num]), float(floors[i % num])
            same_point = (_same(row.get("correlation", ""), r, 1e-10)
                          and _same(row.get("noise_floor_db", ""), f, 1e-10))
            sp = load_spec(spec, overrides=[f"correlation={r!r}", f"noise_floor={f!r} dB"],
                           extra_blocks=("sweep",))
            case = solve(sp).cases[0]
            agree += same_point and all(_same(row.get(k, "?"), getattr(case, k))
                                        for k in SWEEP_CHECKED)
            dithered += case.adc_bits_with_dither is not None
        agreement = (f"{nrows} rows x {len(header)} columns; {agree}/12 sampled rows = solve "
                     f"(bits, achieved, dither bits/achieved/V; rel 1e-11), "
                     f"{dithered} with dither advice; {n_dither} of all rows have it")
        good = nrows == n and len(header) == ncol and agree == 12
    row = Row(name, statistics.median(gt), statistics.median(pt), "<= 1x savetxt", 1.0,
              f"{n} points ({num} correlations x {num} floors), {ncol} columns", agreement,
              gyro_times=gt, peer_times=pt)
    if not good:
        raise Disagreement(row, f"sweep CSV: {agreement}")
    return row


# ---------------------------------------------------------------------------
# 6. the real quantiser's worst case for one design point (in process)
# ---------------------------------------------------------------------------
def bench_worst_case(quick, repeat):
    from gyrocalc.quantiser import worst_case_rms

    reps = 5 if quick else max(repeat, 20)
    fs, n = 2.5, 2.5 * 10 ** (-110 / 20)
    worst_case_rms(0.2, 2.0, n, 0.2, 1.0, 17, fs)
    gt = []
    for k in range(reps):
        t = time.perf_counter()
        worst_case_rms(0.2, 2.0, n * (1 + 1e-3 * k), 0.2, 1.0, 17, fs)
        gt.append(time.perf_counter() - t)
    return Row("6 exact worst case, one design point vs time budget", statistics.median(gt), 5e-3, "<= 5 ms",
               1.0, "baseline, -110 dBFS, 17 bits", "", "peer column: the time budget",
               gyro_times=gt, peer_times=[5e-3])


# ---------------------------------------------------------------------------
# 7. a single-floor solve of a long demodulation window vs the 2 s budget
# ---------------------------------------------------------------------------
READOUT_SPEC = """\
# benchmark: a {scheme} read-out, one noise floor where the samples reach the clipping levels
target: {{angle_error: 0.01 deg}}
amplitude: {{min: 200 mV, max: 2 V}}
noise_floor: -130 dB
noise_reference: full_scale
correlation: 0.2
sensor: {{frequency: 6 kHz}}
adc: {{full_scale: 2.5 V, sample_rate: {fs!r} Hz}}
readout: {{estimate_rate: {fe!r} Hz, demodulation: {scheme}}}
"""

#: (label, scheme, sample rate [Hz], samples per estimate M); quick mode uses M = 1e4
READOUTS = (("sine, 10 MSPS, 10 estimates/s, M = 1e6", "sine", 10e6, 10 ** 6),
            ("sine, 10 MSPS, M = 2^24", "sine", 10e6, 2 ** 24),
            ("crest, 12 kSPS, M = 2^24", "crest", 12e3, 2 ** 24))


def bench_readout(quick, repeat):
    """Any single-floor solve in under 2 s, whatever M and the scheme: whole processes.
    A run over five times the budget is not repeated; a refusal is reported, not hidden."""
    budget = 2.0
    reps = 1 if quick else max(1, min(repeat, 3))
    rows = []
    with tempfile.TemporaryDirectory(prefix="gyrobench-") as tmp:
        for k, (label, scheme, fs, m) in enumerate(READOUTS):
            if quick:                  # seconds: the same schemes at M = 1e4 and 2^14
                fs, m = (1e5 if scheme == "sine" else 12e3), (10 ** 4 if k == 0 else 2 ** 14)
                label = f"{scheme}, {fs:g} SPS, M = {m}"
            spec = Path(tmp) / f"readout-{k}.yaml"
            spec.write_text(READOUT_SPEC.format(scheme=scheme, fs=fs, fe=fs / m))
            cmd = [sys.executable, "-m", "gyrocalc", "solve", str(spec), "--format", "json"]
            name = f"7 solve, {label} vs time budget"
            gt, status = [], ""
            for _ in range(reps):
                dt, p = _run(cmd)
                gt.append(dt)
                if p.returncode != 0:
                    msg = _last_line(p).removeprefix("error: ")
                    status = f"refused (exit {p.returncode}): " + textwrap.shorten(msg, 120)
                    break
                if dt > 5 * budget:
                    break
            row = Row(name, statistics.median(gt), budget, f"<= {budget:g} s", 1.0,
                      f"{len(gt)} run(s), M = {m}", "", "peer column: the time budget",
                      gyro_times=gt, peer_times=[budget], status="refused" if status else "")
            if status:
                row.agreement = status
                rows.append(row)
                continue
            out = json.loads(p.stdout)
            req, case = out["requirements"], out["cases"][0]
            ok = (req["samples_per_estimate"] == m and req["demodulation"] == scheme
                  and case["adc_bits"] is not None
                  and case["achieved_sigma_rad"] <= req["target_sigma_rad"])
            row.agreement = (f"M = {req['samples_per_estimate']}, {req['demodulation']}, "
                             f"{case['adc_bits']} bits, achieved <= target")
            if not ok:
                raise Disagreement(row, f"{name}: {row.agreement} (expected M = {m}, {scheme})")
            rows.append(row)
    return rows


# ---------------------------------------------------------------------------
# 8. exact moments of 1e5 design points vs the 1 s budget (in process)
# ---------------------------------------------------------------------------
def bench_moments(quick, repeat):
    """``angle_error(..., method="exact")`` on 1e5 design points (row 2's distribution);
    three of them against dblquad."""
    from gyrocalc.errormodel import angle_error

    budget = 1.0
    n = 10_000 if quick else 100_000
    reps = 1 if quick else max(1, min(repeat, 5))
    pts = design_points(n, 4)
    out = {}

    def gyro():
        out["g"] = angle_error(*pts, method="exact")

    gyro()
    gt = []
    for _ in range(reps):
        t = time.perf_counter()
        gyro()
        gt.append(time.perf_counter() - t)
    g = out["g"]
    idx = np.linspace(0, n - 1, 3).astype(int)
    ref = np.array([dblquad_moments(*(float(a[i]) for a in pts))[:2] for i in idx])
    rel_std = float(np.max(np.abs(g.std_rad[idx] / ref[:, 1] - 1.0)))
    rel_mean = float(np.max(np.abs(g.mean_rad[idx] - ref[:, 0]) / ref[:, 1]))
    finite = bool(np.all(np.isfinite(g.std_rad)) and np.all(np.isfinite(g.mean_rad)))
    row = Row("8 exact moments vs time budget", statistics.median(gt), budget, f"<= {budget:g} s",
              1.0, f"{n} points, s/A 1e-3..0.3",
              f"all finite; 3 points vs dblquad: std max rel {rel_std:.1e}, mean max "
              f"{rel_mean:.1e} std (tol 1e-7)", "peer column: the time budget",
              gyro_times=gt, peer_times=[budget])
    if not (finite and rel_std <= 1e-7 and rel_mean <= 1e-7):
        raise Disagreement(row, f"exact moments: finite {finite}, std {rel_std:.3g} rel, "
                                f"mean {rel_mean:.3g} std against dblquad")
    return row


# ---------------------------------------------------------------------------
# 9. the default test tier vs 180 s (only with --suite: it runs the whole suite)
# ---------------------------------------------------------------------------
def bench_suite(quick, repeat):
    """``python -m pytest`` (the default tier, as .ci/run and the README call it), once."""
    budget = 180.0
    dt, p = _run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"])
    tail = (p.stdout.strip().splitlines() or ["(no output)"])[-1][:200]
    row = Row("9 default test tier vs time budget", dt, budget, f"<= {budget:g} s", 1.0,
              "python -m pytest, 1 run", f"exit {p.returncode}: {tail}",
              "peer column: the time budget", gyro_times=[dt], peer_times=[budget])
    if p.returncode != 0:
        raise Disagreement(row, f"the default test tier failed: {tail}")
    return row


# ---------------------------------------------------------------------------
def environment():
    import scipy

    try:
        from importlib.metadata import version
        unc = version("uncertainties")
    except Exception:  # noqa: BLE001 - only for the header
        unc = "missing"
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "uncertainties": unc,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE", "(unset)"),
    }


def _fmt_t(t):
    if t is None:
        return "-"
    if t >= 1:
        return f"{t:.2f} s"
    if t >= 1e-3:
        return f"{t * 1e3:.1f} ms"
    return f"{t * 1e6:.0f} us"


def _fmt_ratio(x):
    if x is None:
        return "-"
    if x < 0.01:
        return f"1/{1 / x:,.0f}"
    return f"{x:.2f}"


def table(rows):
    head = ("benchmark", "size", "gyrocalc", "peer", "ratio", "target", "result", "answers / note")
    body = []
    for r in rows:
        # a measurement, not a test: say how far from the target it came
        met = (r.status if r.status else "-" if r.met is None else "within target" if r.met else
               f"{r.ratio / r.target_ratio:.2g}x the target")
        body.append((r.name, r.size, _fmt_t(r.gyro_s), _fmt_t(r.peer_s), _fmt_ratio(r.ratio),
                     r.target, met, "; ".join(x for x in (r.agreement, r.note) if x)))
    w = [max(len(str(x[i])) for x in [head, *body]) for i in range(len(head))]
    line = lambda x: "  ".join(str(v).ljust(w[i]) for i, v in enumerate(x)).rstrip()  # noqa: E731
    return "\n".join([line(head), line(["-" * n for n in w]), *map(line, body)])


BENCHES = {"linear": bench_linear, "exact": bench_exact, "mc": bench_mc, "solve": bench_solve,
           "sweep": bench_sweep, "worst": bench_worst_case, "readout": bench_readout,
           "moments": bench_moments}
#: run only with --suite (or --only suite): it runs the whole default test tier
EXTRA = {"suite": bench_suite}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (seconds); used by the tests")
    ap.add_argument("--repeat", type=int, default=None,
                    help="repetitions of the fast side (default 7, quick 3); slow peers run fewer")
    ap.add_argument("--suite", action="store_true",
                    help="add row 9: time the default test tier (python -m pytest; minutes)")
    ap.add_argument("--only", action="append", choices=sorted({**BENCHES, **EXTRA}),
                    help="run only this benchmark (repeatable)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    a = ap.parse_args(argv)
    repeat = a.repeat if a.repeat is not None else (3 if a.quick else 7)
    if repeat < 1:
        ap.error("--repeat must be >= 1")

    env = environment()
    print("gyrocalc benchmarks" + (" (quick)" if a.quick else ""))
    print("  " + ", ".join(f"{k} {v}" for k, v in env.items()))
    print("  ratio = gyrocalc median / peer median (lower is better); times are medians "
          f"of {repeat} runs unless noted (slow peers fewer; see README)\n", flush=True)

    rows, failures = [], []
    names = a.only or [*BENCHES, *(["suite"] if a.suite else [])]
    for name in names:
        try:
            got = {**BENCHES, **EXTRA}[name](a.quick, repeat)
        except Disagreement as exc:
            row, msg = exc.args
            failures.append(f"{name}: {msg}")
            if row is not None:
                rows.append(row)
            continue
        rows.extend(got if isinstance(got, list) else [got])
    print(table(rows))
    if a.json:
        Path(a.json).write_text(json.dumps(
            {"environment": env, "quick": a.quick, "repeat": repeat,
             "results": [dict(asdict(r), ratio=r.ratio, met=r.met) for r in rows],
             "failures": failures}, indent=2))
    if failures:
        print("\nANSWERS DISAGREE:\n  " + "\n  ".join(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
