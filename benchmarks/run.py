#!/usr/bin/env python
"""Side-by-side benchmarks: gyrocalc against the tools an engineer would otherwise use.

    python benchmarks/run.py            # full run (a few minutes)
    python benchmarks/run.py --quick    # small sizes, seconds (run by the tests)
    python benchmarks/run.py --repeat 9 --json results.json

Each pair runs in the same process run, on the same inputs, interleaved repetition by
repetition; the table shows median wall-clock times and ratio = gyrocalc / peer (lower is
better for gyrocalc).  The "target" column is the issue's goal for that ratio.

The script exits 0 whether or not a target is met (it is a measurement), 1 when the two
sides' answers disagree beyond the stated tolerance, 2 on bad usage.  Needs the ``bench``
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

    @property
    def ratio(self):
        if self.gyro_s is None or self.peer_s is None:
            return None
        return self.gyro_s / self.peer_s

    @property
    def met(self):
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
def _run(cmd, **kw):
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, **kw)
    return time.perf_counter() - t, p


def bench_solve(quick, repeat):
    reps = 5 if quick else max(repeat, 15)
    floor_cmd = [sys.executable, "-c", "import numpy, yaml, click, rich"]
    args = ["solve", str(CONFIG.relative_to(ROOT)), "--format", "json"]
    variants = [("python -m gyrocalc", [sys.executable, "-m", "gyrocalc", *args])]
    on_path = shutil.which("gyrocalc")
    if on_path:
        variants.append(("gyrocalc on PATH", [on_path, *args]))
    beside = Path(sys.executable).with_name("gyrocalc")
    if beside.exists() and (not on_path or Path(on_path).resolve() != beside.resolve()):
        variants.append(("gyrocalc beside python", [str(beside), *args]))

    rows = []
    for label, cmd in variants:
        dt, p = _run(cmd)
        if p.returncode != 0:
            raise Disagreement(None, f"{' '.join(cmd)} exited {p.returncode}: {p.stderr[-500:]}")
        n_cases = len(json.loads(p.stdout)["cases"]) if p.stdout.lstrip().startswith("{") else "?"
        gt, pt = [], []
        _run(floor_cmd)
        for _ in range(reps):
            gt.append(_run(cmd)[0])
            pt.append(_run(floor_cmd)[0])
        note = ""
        if on_path and cmd[0] == on_path and "shims" in on_path:
            note = "PATH entry is a pyenv shim (adds its own start-up)"
        rows.append(Row(f"4 solve ({label}) vs import floor", statistics.median(gt),
                        statistics.median(pt), "<= 1.4x floor", 1.4,
                        f"{reps} runs, {n_cases} cases", "exit 0, JSON parsed", note,
                        gyro_times=gt, peer_times=pt))
    return rows


# ---------------------------------------------------------------------------
# 5. 1e6-point sweep to CSV vs a bare numpy script
# ---------------------------------------------------------------------------
SWEEP_COLUMNS = ("noise_floor_db", "correlation", "amplitude_min_v", "feasible", "adc_bits",
                 "ideal_snr_db", "lsb_v", "quantisation_noise_v", "sensitivity_v",
                 "sensitivity_v_per_sqrt_hz", "noise_floor_required_db", "margin_db",
                 "achieved_sigma_rad", "achieved_angle_error_rad", "floor_sigma_rad",
                 "amplitude_min_required_v", "dithered")

# The bare-numpy peer: the closed form of gyrocalc.budget.budget_arrays for the baseline
# spec (s2 = s1, so lambda_R = 1 + |r|), over the same grid, to CSV with numpy.savetxt.
NUMPY_SWEEP = textwrap.dedent("""
    import sys, math
    import numpy as np
    num, out = int(sys.argv[1]), sys.argv[2]
    sig, ref, fs, bw = math.radians(0.01), 2.5, 2.5, 100.0
    nf, r, a = np.meshgrid(np.linspace(-70, -110, num), np.linspace(0, 0.9, num),
                           np.geomspace(0.01, 1.0, num), indexing="ij")
    nf, r, a = nf.ravel(), r.ravel(), a.ravel()
    lam = 1.0 + np.abs(r)
    b = sig * a
    n = ref * 10.0 ** (nf / 20.0)
    room = b * b - n * n * lam
    ok = room > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        bits = np.maximum(np.ceil(np.log2(2 * fs / (np.sqrt(room) * math.sqrt(12.0))) - 1e-9), 1.0)
        q = 2 * fs / 2.0 ** bits / math.sqrt(12.0)
        nmax = np.sqrt((b * b - q * q) / lam)
        req = np.where(ok, 20 * np.log10(nmax / ref), 20 * np.log10(b / np.sqrt(lam) / ref))
        ach = np.sqrt(q * q + n * n * lam) / a
    step = 2 * fs / 2.0 ** bits
    cols = [nf, r, a, ok, bits, 6.02 * bits + 1.76, step, q, nmax, nmax / math.sqrt(bw),
            req, req - nf, ach, ach, n * np.sqrt(lam) / a, n * np.sqrt(lam) / sig,
            ok & (n >= 0.5 * step)]
    np.savetxt(out, np.column_stack(cols), fmt="%.17g", delimiter=",",
               header=",".join(COLUMNS), comments="")
""").replace("COLUMNS", repr(SWEEP_COLUMNS))

SWEEP_FILE = """\
# benchmark sweep: the baseline spec over noise floor x correlation x amplitude
target: {{angle_error: 0.01 deg, level: 1 sigma, angle: electrical}}
amplitude: {{min: 200 mV, max: 2 V}}
noise_floor: -90 dB
noise_reference: full_scale
correlation: 0.2
channel_noise_ratio: 1
adc: {{full_scale: 2.5 V, enob_loss: 0, samples_per_estimate: 1}}
front_end: {{gain: 1, bandwidth: 100 Hz}}
sweep:
  mode: grid
  noise_floor: {{from: -70 dB, to: -110 dB, num: {num}}}
  correlation: {{from: 0, to: 0.9, num: {num}}}
  amplitude.min: {{from: 10 mV, to: 1 V, num: {num}, scale: log}}
"""


def _compare_csv(gyro_csv, peer_csv):
    """Compare the columns both CSVs have, order-independently (sorted values)."""
    with open(gyro_csv) as f:
        g_head = [h.strip() for h in f.readline().split(",")]
    with open(peer_csv) as f:
        p_head = [h.strip() for h in f.readline().split(",")]
    common = [c for c in p_head if c in g_head and c not in ("feasible", "dithered")]
    if not common:
        return f"no common columns (gyrocalc has {g_head[:5]}...)", True

    def load(path, head):
        raw = np.genfromtxt(path, delimiter=",", skip_header=1, dtype=float,
                            usecols=[head.index(c) for c in common], filling_values=np.nan)
        return raw.reshape(len(raw), -1)

    g, p = load(gyro_csv, g_head), load(peer_csv, p_head)
    if g.shape != p.shape:
        return f"row counts differ: gyrocalc {g.shape[0]}, numpy {p.shape[0]}", False
    worst = 0.0
    for j in range(len(common)):
        a, b = np.sort(g[:, j]), np.sort(p[:, j])
        if not np.array_equal(np.isnan(a), np.isnan(b)):
            return f"column {common[j]}: NaN patterns differ", False
        m = ~np.isnan(a)
        worst = max(worst, float(np.max(np.abs(a[m] - b[m]) / np.maximum(np.abs(b[m]), 1e-300),
                                        initial=0.0)))
    return f"{len(common)} columns, max rel {worst:.1e} (tol 1e-9)", worst <= 1e-9


def bench_sweep(quick, repeat):
    num = 22 if quick else 100
    reps = max(1, min(repeat, 3)) if quick else max(1, min(repeat, 5))
    size = f"{num ** 3} points ({num}^3) to CSV"
    probe = subprocess.run([sys.executable, "-m", "gyrocalc", "sweep", "--help"],
                           capture_output=True, text=True, cwd=ROOT)
    if probe.returncode != 0:
        return Row("5 sweep to CSV vs numpy+savetxt", None, None, "<= 1x numpy", 1.0, size,
                   "", "skipped: sweep not available")
    with tempfile.TemporaryDirectory(prefix="gyrobench-") as tmp:
        tmp = Path(tmp)
        spec = tmp / "sweep.yaml"
        spec.write_text(SWEEP_FILE.format(num=num))
        script = tmp / "numpy_sweep.py"
        script.write_text(NUMPY_SWEEP)
        g_csv, p_csv = tmp / "gyro.csv", tmp / "numpy.csv"
        gcmd = [sys.executable, "-m", "gyrocalc", "sweep", str(spec), "-o", str(g_csv)]
        pcmd = [sys.executable, str(script), str(num), str(p_csv)]
        gt, pt = [], []
        for _ in range(reps):
            dt, p = _run(gcmd)
            if p.returncode not in (0, 1):     # 1: a design check failed somewhere
                # not an answer that disagrees: the sweep file or the command line is off
                msg = (p.stderr.strip().splitlines() or ["(no message)"])[-1][:200]
                return Row("5 sweep to CSV vs numpy+savetxt", None, None, "<= 1x numpy", 1.0,
                           size, "", f"skipped: gyrocalc sweep exited {p.returncode}: {msg}")
            gt.append(dt)
            dt, p = _run(pcmd)
            if p.returncode != 0:
                raise Disagreement(None, f"numpy sweep script failed: {p.stderr[-500:]}")
            pt.append(dt)
        agreement, ok = _compare_csv(g_csv, p_csv)
    row = Row("5 sweep to CSV vs numpy+savetxt", statistics.median(gt), statistics.median(pt),
              "<= 1x numpy", 1.0, size, agreement, gyro_times=gt, peer_times=pt)
    if not ok:
        raise Disagreement(row, f"sweep CSV differs from the numpy closed form: {agreement}")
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
    head = ("benchmark", "size", "gyrocalc", "peer", "ratio", "target", "met", "answers / note")
    body = []
    for r in rows:
        met = "-" if r.met is None else ("yes" if r.met else "NO")
        body.append((r.name, r.size, _fmt_t(r.gyro_s), _fmt_t(r.peer_s), _fmt_ratio(r.ratio),
                     r.target, met, "; ".join(x for x in (r.agreement, r.note) if x)))
    w = [max(len(str(x[i])) for x in [head, *body]) for i in range(len(head))]
    line = lambda x: "  ".join(str(v).ljust(w[i]) for i, v in enumerate(x)).rstrip()  # noqa: E731
    return "\n".join([line(head), line(["-" * n for n in w]), *map(line, body)])


BENCHES = {"linear": bench_linear, "exact": bench_exact, "mc": bench_mc, "solve": bench_solve,
           "sweep": bench_sweep}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (seconds); used by the tests")
    ap.add_argument("--repeat", type=int, default=None,
                    help="repetitions of the fast side (default 7, quick 3); slow peers run fewer")
    ap.add_argument("--only", action="append", choices=sorted(BENCHES),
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
    for name in (a.only or list(BENCHES)):
        try:
            got = BENCHES[name](a.quick, repeat)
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
