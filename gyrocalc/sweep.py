"""Batch sweeps: a spec plus a ``sweep:`` block, expanded into arrays and solved at once.

A sweep file is a spec (the same keys as ``gyrocalc solve``) with a top-level mapping of
dotted spec keys to a list or a range::

    sweep:
      mode: grid                       # grid (cartesian product, default) or zip
      correlation: [0, 0.3, 0.6, 0.9]
      noise_floor: {from: -70 dB, to: -110 dB, step: 1 dB}
      amplitude.min: {from: 10 mV, to: 1 V, num: 50, scale: log}

Every point is one design case of :func:`gyrocalc.budget.solve`, evaluated by one
vectorised call of :func:`gyrocalc.budget.budget` per chunk of points (never a
Python loop over points). In ``grid`` mode the points are the cartesian product of the
keys' values, the first key varying slowest (like nested loops, first key outermost);
in ``zip`` mode the lists have equal lengths and point i takes the i-th value of each.

When ``noise_floor`` is not swept but the spec lists several noise floors, they are an
implicit last grid axis (as ``solve`` gives one case per noise floor); in ``zip`` mode
that is an error.

Validation is as strict as ``solve``'s, and it all happens before any work: unknown
keys (with a "did you mean"), empty lists and ranges, every value through the check the
key has in a spec (:func:`gyrocalc.spec.key_check`, the same message: ``|r| < 1``,
gain within +-120 dB, mode number <= 100, M <= 10^9, dBFS floors <= 0 dB, ...),
``amplitude.min > amplitude.max`` at any point, and the whole spec (its rules across
keys) is validated at the first and the last point and wherever the axes take their
extremes (every corner of a grid). Errors are :class:`~gyrocalc.errors.SpecError`
located at the line of the sweep key.

This module is pure: no printing and no files; :func:`format_chunk` turns a chunk of
rows into CSV or JSON-lines text for a streaming writer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from .budget import CASE_KEYS, spec_budget
from .errors import SpecError, UnitError
from .levers import CAUSES
from .spec import (KeyedValueError, SourceMap, Spec, apply_overrides, key_check, load_document, parse_range,
                   plain_data, range_count, validate_spec)
from .spec.fields import _did_you_mean
from .units import MAX_LEVEL_DB, format_angle, format_quantity

__all__ = [
    "SWEEPABLE",
    "REQUIREMENT_KEYS",
    "SweepAxis",
    "Sweep",
    "build_sweep",
    "load_sweep",
    "run_sweep",
    "sweep_rows",
    "sweep_from_document",
    "format_chunk",
    "CHUNK_SIZE",
    "MAX_POINTS",
    "csv_header",
    "DIGITS",
]

#: rows evaluated (and formatted) at a time: bounded memory, ~25 MB of arrays per chunk
CHUNK_SIZE = 100_000
#: the largest sweep accepted (1e8 points is ~20 GB of CSV)
MAX_POINTS = 100_000_000

#: the requirement columns that vary from point to point (after the case columns)
REQUIREMENT_KEYS = ("allowed_noise_v", "noise_floor_limit_db", "adc_bits_noiseless_front_end")

#: sweepable key -> (value kind, domain, output column). Kinds: angle, voltage, level,
#: frequency (quantities with units) or number / count (plain numbers).
SWEEPABLE: dict[str, tuple[str, str, str]] = {
    "target.angle_error": ("angle", "positive", "target_angle_error_rad"),
    "sensor.mode_number": ("count", "count", "sensor_mode_number"),
    "sensor.angular_gain": ("number", "positive", "sensor_angular_gain"),
    "amplitude.min": ("voltage", "positive", "amplitude_min_v"),
    "amplitude.max": ("voltage", "positive", "amplitude_max_v"),
    "noise_floor": ("level", "level", "noise_floor_db"),
    "correlation": ("number", "correlation", "correlation"),
    "channel_noise_ratio": ("number", "positive", "channel_noise_ratio"),
    "adc.full_scale": ("voltage", "positive", "adc_full_scale_v"),
    "adc.enob_loss": ("number", "nonnegative", "adc_enob_loss"),
    "adc.samples_per_estimate": ("count", "count", "adc_samples_per_estimate"),
    "front_end.gain": ("number", "positive", "front_end_gain"),
    "front_end.bandwidth": ("frequency", "positive", "front_end_bandwidth_hz"),
    "front_end.noise_density": ("density", "positive", "front_end_noise_density_v_per_sqrt_hz"),
    "sensor.frequency": ("frequency", "positive", "sensor_frequency_hz"),
    "adc.sample_rate": ("frequency", "positive", "adc_sample_rate_hz"),
    "adc.snr": ("level", "any", "adc_snr_db"),
    "adc.noise_density": ("level_density", "any", "adc_noise_density_db_per_hz"),
    "adc.transition_noise": ("number", "nonnegative", "adc_transition_noise_lsb"),
    "readout.bandwidth": ("frequency", "positive", "readout_bandwidth_hz"),
    "readout.estimate_rate": ("frequency", "positive", "readout_estimate_rate_hz"),
    "readout.carrier_phase": ("angle", "any", "readout_carrier_phase_rad"),
    "target.angle_noise_density": ("angle_density", "positive", "target_angle_noise_density_rad_per_sqrt_hz"),
    "target.angle_white_noise": ("angle", "positive", "target_angle_white_noise_rad"),
    "target.allan_deviation.value": ("rate", "positive", "target_allan_deviation_rad_per_s"),
    "target.allan_deviation.tau": ("time", "positive", "target_allan_deviation_tau_s"),
    "target.angle_random_walk": ("arw", "positive", "target_angle_random_walk_rad_per_sqrt_s"),
    "target.rate_noise_density": ("rate_density", "positive", "target_rate_noise_density_rad_per_s_per_sqrt_hz"),
    "target.tau_min": ("time", "positive", "target_tau_min_s"),
    "systematics.share": ("number", "fraction", "systematics_share"),
}

#: the unit kind a sweep's values of a key are parsed with, where it is not the kind above
#: (amplitudes also take Vrms and Vpp; their axis is shown as a voltage)
_PARSE_KIND = {"amplitude.min": "amplitude", "amplitude.max": "amplitude"}


def _parse_kind(key: str) -> str:
    kind = SWEEPABLE[key][0]
    return "level" if kind in ("number", "count") else _PARSE_KIND.get(key, kind)


# spec keys that exist but are not numbers: set them with --set, run one sweep per value
_NOT_SWEEPABLE = ("target.level", "target.angle", "noise_reference")

_INT_COLUMNS = {"adc_bits", "adc_bits_classical", "adc_bits_with_dither", "adc_bits_noiseless_front_end",
                "sensor_mode_number", "adc_samples_per_estimate"}
_BOOL_COLUMNS = {"feasible", "dithered"}
#: text columns: a name (gyrocalc.levers.CAUSES) or none (an empty CSV cell, JSON null)
_TEXT_COLUMNS = {"limited_by": max(len(c) for c in CAUSES)}


@dataclass(frozen=True)
class SweepAxis:
    """One swept key.

    Attributes
    ----------
    key : str
        Dotted spec key, e.g. ``amplitude.min``.
    column : str
        Output column, e.g. ``amplitude_min_v``.
    kind : str
        ``angle``, ``voltage``, ``level``, ``frequency``, ``number`` or ``count``.
    values : tuple of float
        The values in SI units ([rad], [V], [dB], [Hz] or plain).
    log : bool
        True when given as a log range (plots use a log axis).
    """

    key: str
    column: str
    kind: str
    values: tuple[float, ...]
    log: bool = False


@dataclass(frozen=True, eq=False)
class Sweep:
    """A validated sweep: the base spec and the swept axes.

    Attributes
    ----------
    spec : Spec
        The spec with the sweep block removed (values of unswept keys).
    mode : str
        ``grid`` or ``zip``.
    axes : tuple of SweepAxis
        In the order of the sweep block (an implicit noise-floor axis last).
    source : str
        The file the sweep came from.
    """

    spec: Spec
    mode: str
    axes: tuple[SweepAxis, ...]
    source: str = ""

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values per axis (grid), or ``(points,)`` (zip)."""
        if self.mode == "zip":
            return (len(self.axes[0].values),)
        return tuple(len(a.values) for a in self.axes)

    @property
    def size(self) -> int:
        """Number of points (rows)."""
        return math.prod(self.shape)

    @property
    def columns(self) -> tuple[str, ...]:
        """Output columns: swept inputs, then the case keys, then the requirements."""
        inputs = tuple(a.column for a in self.axes)
        return inputs + tuple(k for k in CASE_KEYS + REQUIREMENT_KEYS if k not in inputs)

    def inputs(self, start: int = 0, stop: int | None = None) -> dict[str, np.ndarray]:
        """The swept values at points ``start..stop``, per key. [SI]"""
        stop = self.size if stop is None else min(stop, self.size)
        idx = np.arange(start, stop)
        if self.mode == "zip":
            return {a.key: np.asarray(a.values)[idx] for a in self.axes}
        sub = np.unravel_index(idx, self.shape)
        return {a.key: np.asarray(a.values)[i] for a, i in zip(self.axes, sub)}

    def evaluate(self, start: int = 0, stop: int | None = None, *, inputs=None) -> dict[str, np.ndarray]:
        """Rows ``start..stop`` as columns (arrays of equal length), in :attr:`columns` order.

        Infeasible points have NaN in ``adc_bits`` and the columns that depend on it,
        as :func:`gyrocalc.budget.solve` has None.
        """
        vals = self.inputs(start, stop) if inputs is None else inputs
        n = len(next(iter(vals.values())))
        out, _ = spec_budget(self.spec, _point_values(self.spec, vals))
        cols = {a.column: np.asarray(vals[a.key], dtype=float) for a in self.axes}
        for k in CASE_KEYS + REQUIREMENT_KEYS:
            if k not in cols:
                cols[k] = np.broadcast_to(out[k], (n,))
        return cols

    def chunks(self, chunk_size: int = CHUNK_SIZE) -> Iterator[dict[str, np.ndarray]]:
        """Yield :meth:`evaluate` for consecutive chunks of at most ``chunk_size`` points."""
        for start in range(0, self.size, chunk_size):
            yield self.evaluate(start, start + chunk_size)


def _point_values(spec: Spec, vals: dict) -> dict:
    """The swept values of a chunk as :func:`gyrocalc.point.resolve` takes them."""
    # a sweep of several spec noise floors puts them on an axis of their own
    if spec.front_end.noise_density is not None and "noise_floor" not in vals:
        return dict(vals)                             # the floor follows the density and the timing
    return {"noise_floor": spec.noise_floor[0], **vals}



def run_sweep(sweep: Sweep) -> dict[str, np.ndarray]:
    """All rows of a sweep at once (for small sweeps and plots; stream big ones with
    :meth:`Sweep.chunks`)."""
    return sweep.evaluate()


def sweep_rows(sweep_file, overrides=()) -> dict[str, np.ndarray]:
    """Solve a spec over a sweep's grid (or zip) of keys, as `gyrocalc sweep` does.

    Also ``gyrocalc.sweep(sweep_file, overrides)`` (the module is callable).

    Parameters
    ----------
    sweep_file : str or Path or dict
        A sweep file (a spec plus a ``sweep:`` block; ``-`` for standard input) or the
        same document as a mapping.
    overrides : sequence of str, optional
        ``key.path=value`` strings (``--set``); they may change the sweep block too
        (``"sweep.correlation=[0, 0.5]"``).

    Returns
    -------
    dict of str to numpy.ndarray
        The rows as columns of equal length, in the order of `gyrocalc sweep`'s CSV: the
        swept inputs (SI units: ``noise_floor_db`` [dB], ``amplitude_min_v`` [V], ...),
        then the case columns (``adc_bits``, NaN where infeasible; ``sensitivity_v`` [V];
        ``margin_db`` [dB]; ``achieved_angle_error_rad`` [rad]; ...).

    Raises
    ------
    SpecError
        When the document does not validate (located at its file and line).
    """
    from ._api import document_source

    sweep_file = document_source(sweep_file, "sweep_file", default=False)
    if isinstance(sweep_file, dict):
        where = SourceMap("<sweep>", {(): ("<sweep>", None)})
        data = sweep_file
    else:
        data, where = load_document(sweep_file)
    return sweep_from_document(apply_overrides(data, where, overrides), where).evaluate()


# ---------------------------------------------------------------------------------------
# validation


def _show(kind: str, x: float) -> str:
    if kind == "voltage":
        return format_quantity(x, "V")
    if kind == "frequency":
        return format_quantity(x, "Hz")
    if kind == "angle":
        return format_angle(x)
    if kind == "level":
        return f"{x:g} dB"
    return f"{x:g}"


_DOMAIN_TEXT = {
    "positive": "must be positive",
    "nonnegative": "must be zero or positive",
    "correlation": "must satisfy -1 < r < 1",
    "count": "expected a whole number >= 1",
    "any": "must be finite",
    "fraction": "must be a fraction between 0 and 1 (exclusive)",
    "level": "a noise floor in dBFS must be 0 dB or below",
}


def _domain_ok(domain: str, x: np.ndarray, spec: Spec) -> np.ndarray:
    if domain == "positive":
        return x > 0
    if domain == "nonnegative":
        return x >= 0
    if domain == "correlation":
        return (x > -1) & (x < 1)
    if domain == "count":
        return (x >= 1) & (x == np.round(x))
    if domain == "level":
        return x <= 0 if spec.noise_reference == "full_scale" else np.isfinite(x)
    if domain == "any":
        return np.isfinite(x)
    if domain == "fraction":
        return (x > 0) & (x < 1)
    raise AssertionError(domain)  # pragma: no cover


def _plain_numbers(raw: object, err) -> None:
    """Plain-number keys take numbers only (no units), in a list or a range."""
    items = raw.items() if isinstance(raw, dict) else enumerate(raw) if isinstance(raw, list) else [(None, raw)]
    for sub, v in items:
        if sub in ("num", "scale"):
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise err(sub, f"expected a number, got {v!r}", v)


def build_sweep(spec: Spec, block: object, where: SourceMap, data: dict | None = None, *,
                source: str = "", max_points: int = MAX_POINTS) -> Sweep:
    """Validate a ``sweep:`` block against its spec and expand its ranges.

    Parameters
    ----------
    spec : Spec
        The validated spec without the sweep block.
    block : mapping
        The ``sweep:`` block as read from YAML (dotted key -> list or range, ``mode``).
    where : SourceMap
        Line map of the document (the block's keys are under ``("sweep", key)``).
    data : dict, optional
        The raw spec mapping, to re-validate the whole spec at the first and last points
        and where the axes are extreme.
    source : str
        The file, for messages and the result.
    max_points : int
        Largest number of points accepted.

    Returns
    -------
    Sweep

    Raises
    ------
    SpecError
        Located at the line of the offending sweep key.
    """
    fail = _SweepErrors(where)
    mode, keys = _mode_and_keys(spec, block, fail, max_points)
    axes = [_axis(spec, key, block[key], fail) for key in keys]
    if "noise_floor" not in keys and len(spec.noise_floor) > 1:
        axes.append(_noise_floor_axis(spec, mode, where))
    if mode == "zip":
        _check_zip(axes, fail)
    sweep = Sweep(spec, mode, tuple(axes), source)
    if sweep.size > max_points:
        raise fail(f"{sweep.size:.3g} points, more than the limit of {max_points:.3g} (MAX_POINTS); "
                   "use fewer values or several sweeps")
    _check_amplitudes(spec, axes, mode, fail)
    if data is not None:
        _validate_points(sweep, data, where)
    return sweep


@dataclass(frozen=True)
class _SweepErrors:
    """Makes the :class:`~gyrocalc.errors.SpecError` of a sweep key, located at its line."""

    where: SourceMap

    def __call__(self, message, key=None, sub=None, value=None) -> SpecError:
        path = ("sweep",) + ((key,) if key is not None else ()) + ((sub,) if sub is not None else ())
        file, line = self.where.locate(path)
        name = "sweep" + (f".{key}" if key is not None else "")
        if sub is not None:
            name += f"[{sub}]" if isinstance(sub, int) else f".{sub}"
        return SpecError(message, file=file, line=line, key=name, value=value)


@dataclass(frozen=True)
class _KeyErrors:
    """The errors of one sweep key's values: ``sub`` is an index (``"[i]"`` or int) or a range field."""

    fail: _SweepErrors
    key: str

    def __call__(self, sub, message, value=None) -> SpecError:
        if isinstance(sub, str) and sub.startswith("["):
            sub = int(sub[1:-1])
        return self.fail(message, self.key, sub, value)


def _mode_and_keys(spec: Spec, block: object, fail: _SweepErrors, max_points: int) -> tuple[str, list]:
    """The block's mode and swept keys; a huge grid refused from the ranges' lengths, before any value."""
    if not isinstance(block, dict):
        raise fail(f"expected a mapping of spec keys to lists or ranges, got {block!r}")
    mode = block.get("mode", "grid")
    if mode not in ("grid", "zip"):
        raise fail(f"expected 'grid' or 'zip', got {mode!r}{_did_you_mean(str(mode), ('grid', 'zip'))}",
                   "mode", value=mode)
    keys = [k for k in block if k != "mode"]
    if not keys:
        raise fail("a sweep needs at least one key to sweep (e.g. noise_floor: [-80 dB, -100 dB])")
    if mode == "grid":
        counts = [range_count(block[k], _parse_kind(k))
                  for k in keys if k in SWEEPABLE and block[k] is not None]
        counts = [c for c in counts if c is not None]
        counts.append(len(spec.noise_floor) if "noise_floor" not in keys else 1)
        if math.prod(counts) > max_points:
            raise fail(f"{math.prod(counts):.3g} points, more than the limit of {max_points:.3g} "
                       "(MAX_POINTS); use fewer values or several sweeps")
    return mode, keys


def _axis(spec: Spec, key: str, raw: object, fail: _SweepErrors) -> SweepAxis:
    """One swept key's values, parsed and checked as the key is checked in a spec."""
    if key not in SWEEPABLE:
        known = ", ".join(SWEEPABLE)
        if key in _NOT_SWEEPABLE:
            raise fail(f"cannot be swept (it is not a number); set it with --set and run one sweep "
                       f"per value (sweepable keys: {known})", key)
        raise fail(f"unknown sweep key{_did_you_mean(key, list(SWEEPABLE) + ['mode'])} "
                   f"(sweepable keys: {known}, and mode)", key)
    kind, domain, column = SWEEPABLE[key]
    err = _KeyErrors(fail, key)
    if raw is None:
        raise fail("expected a list or a range {from, to, step | num}, got nothing", key)
    if kind in ("number", "count"):
        _plain_numbers(raw, err)
    try:
        values = parse_range(raw, _parse_kind(key), allow_log=True)
    except KeyedValueError as exc:
        raise err(exc.key, str(exc), exc.value) from None
    except UnitError as exc:
        raise fail(str(exc), key, value=raw) from None
    arr = np.asarray(values, dtype=float)
    _check_domain(spec, key, raw, arr, fail)
    _check_values(key, kind, arr, raw, err)
    log = isinstance(raw, dict) and raw.get("scale") == "log"
    return SweepAxis(key, column, kind, tuple(float(v) for v in arr), log)


def _check_domain(spec: Spec, key: str, raw: object, arr: np.ndarray, fail: _SweepErrors) -> None:
    """Every value of a swept key within its domain (and a level within +-MAX_LEVEL_DB)."""
    kind, domain, _ = SWEEPABLE[key]
    ok = _domain_ok(domain, arr, spec)
    if not ok.all():
        i = int(np.argmin(ok))
        sub = i if isinstance(raw, list) else None
        raise fail(f"{_DOMAIN_TEXT[domain]}, got {_show(kind, arr[i])}"
                   + ("" if sub is not None or arr.size == 1 else f" (value {i + 1} of {arr.size})"),
                   key, sub)
    if domain == "level" and not (np.abs(arr) <= MAX_LEVEL_DB).all():
        i = int(np.argmax(np.abs(arr) > MAX_LEVEL_DB))
        raise fail(f"a level must be within +-{MAX_LEVEL_DB:g} dB, got {arr[i]:g} dB", key,
                   i if isinstance(raw, list) else None)


def _noise_floor_axis(spec: Spec, mode: str, where: SourceMap) -> SweepAxis:
    """The spec's several noise floors as an implicit last grid axis (an error in zip mode)."""
    if mode == "zip":
        file, line = where.locate(("noise_floor",))
        raise SpecError(f"the spec gives {len(spec.noise_floor)} noise floors; a zip sweep needs one "
                        "(or add noise_floor to the sweep)", file=file, line=line, key="noise_floor")
    return SweepAxis("noise_floor", "noise_floor_db", "level", tuple(spec.noise_floor))


def _check_zip(axes: list, fail: _SweepErrors) -> None:
    """A zip sweep's lists have equal lengths."""
    n0 = len(axes[0].values)
    for a in axes[1:]:
        if len(a.values) != n0:
            raise fail(f"a zip sweep needs lists of equal length: {a.key} has {len(a.values)} values, "
                       f"{axes[0].key} has {n0}", a.key)


def _check_amplitudes(spec: Spec, axes: list, mode: str, fail: _SweepErrors) -> None:
    """amplitude.min <= amplitude.max at every point (the only cross-key rule besides dBFS)."""
    by_key = {a.key: np.asarray(a.values) for a in axes}
    if "amplitude.min" not in by_key and "amplitude.max" not in by_key:
        return
    lo = by_key.get("amplitude.min", np.array([spec.amplitude.min]))
    hi = by_key.get("amplitude.max", np.array([spec.amplitude.max]))
    if mode == "zip":
        lo, hi = np.broadcast_arrays(lo, hi)
        bad = np.flatnonzero(lo > hi)
        pair = (lo[bad[0]], hi[bad[0]]) if bad.size else None
    else:
        pair = (lo.max(), hi.min()) if lo.max() > hi.min() else None
    if pair is not None:
        key = "amplitude.min" if "amplitude.min" in by_key else "amplitude.max"
        raise fail(f"amplitude.min must be below amplitude.max at every point, got "
                   f"{format_quantity(pair[0], 'V')} > {format_quantity(pair[1], 'V')}", key)


def _validate_points(sweep: Sweep, data: dict, where: SourceMap) -> None:
    """The whole spec, validated as solve validates it (the rules across keys), at the first
    and last points and at the points where the axes take their extremes."""
    axes = sweep.axes
    lines = dict(where.lines)
    for a in axes:
        if ("sweep", a.key) in where.lines:
            lines[tuple(a.key.split("."))] = where.lines[("sweep", a.key)]
    point_where = SourceMap(where.file, lines)
    by_kind = {a.key: a.kind for a in axes}
    for name, idx in _checked_points(sweep):
        trial = _with_values(data, {a.key: a.values[i] for a, i in zip(axes, idx)}, by_kind=by_kind)
        try:
            validate_spec(trial, point_where)
        except SpecError as exc:
            if name is None:
                name = "the sweep point " + ", ".join(f"{a.key} = {_show(a.kind, a.values[i])}"
                                                      for a, i in zip(axes, idx))
            raise SpecError(f"{exc.message} (at {name})", file=exc.file, line=exc.line, key=exc.key,
                            value=exc.value) from None


#: a grid with at most this many corners (axes whose values are not all equal: 2^6) is
#: validated at every corner; beyond, at each axis's extremes with the others at theirs
MAX_CHECKED_CORNERS = 64


def _check_values(key: str, kind: str, arr: np.ndarray, raw: object, err) -> None:
    """Every value of a swept key through the check the key has in a spec
    (:func:`gyrocalc.spec.key_check`), with the same message.

    Each key's check accepts an interval (a lower and an upper limit; whole numbers are
    checked above for counts), so the smallest and the largest value decide for all of
    them: an axis of 10^6 values costs two checks.
    """
    check = key_check(key)
    if check is None or arr.size == 0:
        return
    for i in sorted({int(np.argmin(arr)), int(np.argmax(arr))}):
        x = float(arr[i])
        try:
            check(int(x) if kind == "count" or (x.is_integer() and abs(x) < 2**53) else x)
        except ValueError as exc:
            sub = i if isinstance(raw, list) else None
            where = "" if sub is not None or arr.size == 1 else f" (value {i + 1} of {arr.size})"
            raise err(sub, f"{exc}{where}") from None


def _checked_points(sweep: Sweep):
    """(name or None, index per axis) of the points the whole spec is validated at.

    The rules across keys (electrical target below 180 deg, amplitude.min <=
    amplitude.max, the read-out timing, the full scale above the signal, ...) are
    monotone in each key, so they hold at every point when they hold where each axis
    takes its smallest and largest value: every corner of a grid (up to
    :data:`MAX_CHECKED_CORNERS`), else each axis's extremes with the other axes at their
    smallest and at their largest; for a zip sweep the points where some axis is extreme.
    """
    import itertools

    axes = sweep.axes
    ext = [(int(np.argmin(a.values)), int(np.argmax(a.values))) for a in axes]
    if sweep.mode == "zip":
        n = sweep.size
        first, last = (0,) * len(axes), (n - 1,) * len(axes)
        points = [("the first point of the sweep", first), ("the last point of the sweep", last)]
        for i in sorted({j for e in ext for j in e}):
            points.append((None, (i,) * len(axes)))
    else:
        first = tuple(0 for _ in axes)
        last = tuple(len(a.values) - 1 for a in axes)
        points = [("the first point of the sweep", first), ("the last point of the sweep", last)]
        choices = [sorted(set(e)) for e in ext]
        if math.prod(len(c) for c in choices) <= MAX_CHECKED_CORNERS:
            points += [(None, idx) for idx in itertools.product(*choices)]
        else:
            lows, highs = tuple(e[0] for e in ext), tuple(e[1] for e in ext)
            for k, e in enumerate(ext):
                for base in (lows, highs):
                    for j in e:
                        points.append((None, base[:k] + (j,) + base[k + 1:]))
    seen = set()
    for name, idx in points:
        if idx not in seen:
            seen.add(idx)
            yield name, idx


def _with_values(data: dict, values: dict, by_kind: dict) -> dict:
    import copy

    out = copy.deepcopy(data)
    for key, v in values.items():
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {}) if isinstance(node.get(p), dict) or p not in node else node[p]
        node[parts[-1]] = int(v) if by_kind[key] == "count" else float(v)
    return out


def load_sweep(path: str | Path, overrides=(), *, max_points: int = MAX_POINTS) -> Sweep:
    """Load and validate a sweep file.

    Parameters
    ----------
    path : str or Path
        The YAML sweep file (a spec plus a ``sweep:`` block).
    overrides : sequence of str
        ``key.path=value`` overrides (``--set``), applied before validation; they can
        also change the sweep block (``sweep.correlation=[0, 0.5]``).

    Returns
    -------
    Sweep
    """
    data, where = load_document(path)
    data = apply_overrides(data, where, overrides)
    return sweep_from_document(data, where, source=where.file, max_points=max_points)


def sweep_from_document(data: dict, where: SourceMap | None = None, *, source: str | None = None,
                        max_points: int = MAX_POINTS) -> Sweep:
    """Validate a sweep document (a spec mapping with a ``sweep:`` block) into a :class:`Sweep`.

    Parameters
    ----------
    data : dict
        The document, overrides applied (it is not modified).
    where : SourceMap, optional
        Where its keys came from, for errors (default: ``<sweep>``).
    source : str, optional
        The name of the document in the rows' source (default: ``where.file``).
    """
    import copy

    where = where or SourceMap("<sweep>", {(): ("<sweep>", None)})
    if not isinstance(data, dict) or "sweep" not in data:
        raise SpecError("no sweep: block; a sweep file is a spec plus a mapping such as "
                        "'sweep: {noise_floor: {from: -70 dB, to: -110 dB, step: 1 dB}}'",
                        file=where.file, line=1)
    data = copy.deepcopy(plain_data(data))
    block = data.pop("sweep")
    spec = validate_spec(data, where)
    return build_sweep(spec, block, where, data, source=source or where.file, max_points=max_points)


# ---------------------------------------------------------------------------------------
# text of a chunk, vectorised: every cell is laid out in a fixed-width byte matrix (pad
# bytes 0), the columns are concatenated and the pads removed, so no Python code runs per
# cell or per row.

#: significant digits of floats in sweep output (like ``%.12g``)
DIGITS = 12  # fixed: the digits are made from four 3-digit groups
_FMT_ROWS = 20_000  # rows formatted at a time: ~15 MB of byte matrix
_B = {c: ord(c) for c in "0.-+e"}
_LUT3 = np.array([[ord(c) for c in f"{i:03d}"] for i in range(1000)], dtype=np.uint8)


_G_WIDTH = 1 + 5 + 2 * DIGITS + 5   # sign, "0.000", digits with point slots, "e+123"


def _g_bytes(x: np.ndarray, out: np.ndarray) -> None:
    """Write ``%.12g`` of a float array into ``out``, an (n, _G_WIDTH) uint8 matrix of zeros.

    A zero byte is no character. Trailing zeros are dropped as ``%g`` does; non-finite
    values leave the row empty; the last digit may differ from ``%.12g`` by one in rare
    half-way cases (double rounding), an error below 1e-11 relative.
    """
    x = np.asarray(x, dtype=float)
    finite = np.isfinite(x)
    ax = np.abs(x)
    ax[~finite] = 0.0
    nz = ax > 0
    e, m = _decimal(ax, nz)
    digits = _ascii_digits(m)
    _write_digits(out, digits, e, nz)
    sci = ~((e >= -4) & (e < DIGITS)) & nz
    if sci.any():
        _write_exponent(out, e, sci)
    out[:, 0] = (np.signbit(x) & nz) * np.uint8(_B["-"])
    if not finite.all():
        out[~finite] = 0


def _mantissa(ax, e):
    """The DIGITS-digit integer mantissa of |x| at decimal exponents ``e`` (as floats)."""
    s = DIGITS - 1 - e                       # split the power: 10^s overflows for tiny ax
    h = s // 2
    return np.rint(ax * _POW10[h + _POW0] * _POW10[s - h + _POW0])


def _decimal(ax, nz):
    """Decimal exponent and DIGITS-digit mantissa of |x| (ax >= 0; nz: ax > 0)."""
    with np.errstate(divide="ignore"):
        e = np.floor(np.log10(np.where(nz, ax, 1.0))).astype(np.int64)
    top = 10.0 ** (DIGITS - 1)
    m = _mantissa(ax, e)
    lo = nz & (m < top)                      # log10 rounded up: one decade too high
    if lo.any():
        e[lo] -= 1
        m[lo] = _mantissa(ax, e)[lo]
    hi = m >= 10.0 * top                     # rounding carried into a new digit
    if hi.any():
        e[hi] += 1
        m[hi] = np.rint(m[hi] / 10.0)
    return e, m


def _ascii_digits(m):
    """The mantissas' DIGITS ASCII digits, (n, DIGITS) uint8 (four 3-digit groups by table lookup)."""
    mi = m.astype(np.int64)
    hi6, lo6 = np.divmod(mi, 1_000_000)
    g = np.empty((m.size, 4), dtype=np.int32)
    g[:, 0], g[:, 1] = np.divmod(hi6.astype(np.int32), 1000)
    g[:, 2], g[:, 3] = np.divmod(lo6.astype(np.int32), 1000)
    return _LUT3V[g].view(np.uint8).reshape(m.size, DIGITS)


def _write_digits(out, digits, e, nz) -> None:
    """The digits and decimal point of each row (and 0.000 before small fixed numbers)."""
    sig = DIGITS
    last = sig - 1 - np.argmax(digits[:, ::-1] != _B["0"], axis=1)  # last non-zero digit
    nkeep = np.where(nz, last + 1, 1)
    fixed = (e >= -4) & (e < sig)
    p = np.where(fixed, e + 1, 1)            # digits before the decimal point
    q = _Q[:sig]
    ndig = np.where(fixed, np.maximum(nkeep, p), nkeep)
    body = out[:, 6:6 + 2 * sig]
    body[:, 0::2] = digits * (q < ndig[:, None])
    pp = np.where((p < nkeep) & (p >= 1), p - 1, -1)
    body[:, 1::2] = (q == pp[:, None]) * np.uint8(_B["."])
    small = fixed & (p <= 0)                 # 0.000ddd: "0." and -p zeros
    if small.any():
        lead = out[:, 1:6]
        lead[small, 0] = _B["0"]
        lead[small, 1] = _B["."]
        lead[:, 2:] = (small[:, None] & (_Q[:3] < (-p)[:, None])) * np.uint8(_B["0"])


def _write_exponent(out, e, sci) -> None:
    """The exponent ``e+dd`` (or ``e-ddd``) of the rows ``sci`` in scientific notation."""
    ae = np.abs(e[sci])
    ex = np.empty((ae.size, 5), dtype=np.uint8)
    ex[:, 0] = _B["e"]
    ex[:, 1] = np.where(e[sci] < 0, _B["-"], _B["+"])
    ex[:, 2] = np.where(ae >= 100, ae // 100 + _B["0"], 0)
    ex[:, 3] = (ae // 10) % 10 + _B["0"]
    ex[:, 4] = ae % 10 + _B["0"]
    out[sci, 6 + 2 * DIGITS:] = ex


_Q = np.arange(DIGITS)
_POW0 = 200  # half-exponents of the split power stay within +-170
_POW10 = np.array([float(f"1e{k}") for k in range(-_POW0, _POW0)])
_LUT3V = _LUT3.view("V3").ravel()


def _fill_const(out: np.ndarray, text: str) -> None:
    out[:] = np.frombuffer(text.encode("ascii"), dtype=np.uint8)


def _fill_text(out: np.ndarray, col, null: str) -> None:
    """A text column's cells: the name, quoted in JSON (``null`` given), or ``null`` where empty."""
    n = out.shape[0]
    v = np.broadcast_to(np.asarray(col, dtype=str), (n,))
    quote = null == "null"
    for name in np.unique(v):                 # a handful of names: one vectorised fill each
        text = (f'"{name}"' if quote else str(name)) if name else null
        if text:
            out[v == name, :len(text)] = np.frombuffer(text.encode("ascii"), dtype=np.uint8)


def _fill_cell(out: np.ndarray, name: str, col, null: str) -> None:
    n = out.shape[0]
    if name in _TEXT_COLUMNS:
        _fill_text(out, col, null)
        return
    if name in _BOOL_COLUMNS:  # True/1.0, False/0.0, or NaN (no answer: null)
        v = np.broadcast_to(np.asarray(col, dtype=float), (n,))
        out[v == 1, :4] = np.frombuffer(b"true", dtype=np.uint8)
        out[v == 0, :5] = np.frombuffer(b"false", dtype=np.uint8)
        if null:
            out[np.isnan(v), : len(null)] = np.frombuffer(null.encode("ascii"), dtype=np.uint8)
        return
    x = np.broadcast_to(np.asarray(col, dtype=float), (n,))
    _g_bytes(x, out[:, :_G_WIDTH])
    if null:
        bad = ~np.isfinite(x)
        if bad.any():
            out[bad, : len(null)] = np.frombuffer(null.encode("ascii"), dtype=np.uint8)


def format_chunk(cols: dict, columns, fmt: str = "csv") -> str:
    """Text of a chunk of rows: CSV lines (no header) or JSON lines.

    Floats are written as ``%.12g`` (:data:`DIGITS` significant digits; whole numbers such
    as ``adc_bits`` come out as integers), booleans as ``true``/``false``; NaN (an
    infeasible case's ``adc_bits`` etc.) is an empty CSV cell or a JSON ``null``. The
    formatting is vectorised over the chunk (no Python code per cell or row).

    Parameters
    ----------
    cols : dict of ndarray
        Columns of equal length, as from :meth:`Sweep.evaluate`.
    columns : sequence of str
        The columns to write, in order.
    fmt : {'csv', 'jsonl'}
    """
    if fmt not in ("csv", "jsonl"):
        raise ValueError(f"unknown format {fmt!r}")
    null = "" if fmt == "csv" else "null"
    layout = []                               # (kind, width, payload)
    for i, name in enumerate(columns):
        if fmt == "csv":
            if i:
                layout.append(("const", 1, ","))
        else:
            sep = ("{" if i == 0 else ", ") + f'"{name}": '
            layout.append(("const", len(sep), sep))
        cell = 5 if name in _BOOL_COLUMNS else _TEXT_COLUMNS[name] + 2 if name in _TEXT_COLUMNS else _G_WIDTH
        layout.append(("cell", cell, name))
    end = "\n" if fmt == "csv" else "}\n"
    layout.append(("const", len(end), end))
    width = sum(w for _, w, _ in layout)
    n_all = max(np.size(cols[c]) for c in columns)
    parts = []
    for start in range(0, n_all, _FMT_ROWS):
        sl = slice(start, min(start + _FMT_ROWS, n_all))
        buf = np.zeros((sl.stop - sl.start, width), dtype=np.uint8)
        at = 0
        for kind, w, what in layout:
            if kind == "const":
                _fill_const(buf[:, at:at + w], what)
            else:
                col = cols[what]
                _fill_cell(buf[:, at:at + w], what, col[sl] if np.ndim(col) else col, null)
            at += w
        flat = buf.ravel()
        parts.append(flat[flat != 0].tobytes().decode("ascii"))
    return "".join(parts)


def csv_header(columns) -> str:
    """The CSV header line."""
    return ",".join(columns) + "\n"


class _CallableModule(type(math)):
    """This module, callable: ``gyrocalc.sweep(path)`` runs :func:`sweep_rows` (the package's
    API function and this module share the name ``gyrocalc.sweep``)."""

    def __call__(self, sweep_file, overrides=()):
        return sweep_rows(sweep_file, overrides)

    __call__.__doc__ = sweep_rows.__doc__


import sys as _sys  # noqa: E402

_sys.modules[__name__].__class__ = _CallableModule
