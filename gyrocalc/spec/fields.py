"""The spec's field checks: values as written in, SI values out.

The same functions serve the pydantic-free fast path of :func:`gyrocalc.spec.validate_spec`
and the strict pydantic models of :mod:`gyrocalc.spec.models`; each raises ``ValueError``
(:class:`KeyedValueError` when it names a sub-key) with the expectation in words.
"""

from __future__ import annotations

import math
import sys
from dataclasses import MISSING, field

from ..errors import UnitError
from ..units import Level, _in_float_range, check_level_db, expected_text, parse_level, parse_quantity


NOISE_REFERENCES = ("full_scale", "full_scale_sine", "max_amplitude", "min_amplitude", "1 V")


class KeyedValueError(ValueError):
    """A validation failure that belongs to a sub-key of the model that raised it."""

    def __init__(self, key: str, message: str, value: object = None):
        super().__init__(message)
        self.key = key
        self.value = value


# ---------------------------------------------------------------------------------------
# Field checks: values as written in, SI values out. The same functions serve the fast
# path below and, through gyrocalc.spec.models, the pydantic models.


def _positive(kind: str):
    def check(v: object) -> float:
        x = parse_quantity(v, kind)
        if not x > 0:
            raise UnitError(f"must be positive, got {v!r}" if isinstance(v, str) else f"must be positive, got {v}")
        return x

    return check


def _plain_number(v: object) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UnitError(f"expected a number, got {v!r}")
    try:
        x = float(v)
    except OverflowError:
        raise UnitError(f"is beyond the float range (about 1.8e308), got {str(v)[:12]}...") from None
    if not math.isfinite(x):
        raise UnitError(f"must be finite, got {v}")
    return _in_float_range(x, x, v)


#: the largest |r| of a spec: the real quantiser's exact statistics sum a series in the
#: per-sample correlation rho whose terms fall as rho^n / n, to 1e-17; at |rho| = 0.9998
#: that takes about 137,000 terms, and beyond 0.99986 more than the 200,000 it allows
MAX_CORRELATION = 0.9998


def _correlation(v: object) -> float:
    x = _plain_number(v)
    if not -1.0 < x < 1.0:
        raise UnitError(f"must satisfy -1 < r < 1, got {v}")
    if abs(x) > MAX_CORRELATION:
        raise UnitError(f"must satisfy |r| <= {MAX_CORRELATION:g}: the real quantiser's exact statistics are a "
                        f"series in r that would need more than 200,000 terms beyond it, got {v}")
    return x


def _positive_number(v: object) -> float:
    x = _plain_number(v)
    if not x > 0:
        raise UnitError(f"must be positive, got {v}")
    return x


def _noise_ratio(v: object) -> float:
    x = _positive_number(v)
    if not 1e-6 <= x <= 1e6:
        raise UnitError(f"must be between 1e-6 and 1e6 (s2/s1: beyond that one channel is noiseless), got {v}")
    return x


def _nonnegative_number(v: object) -> float:
    x = _plain_number(v)
    if x < 0:
        raise UnitError(f"must be zero or positive, got {v}")
    return x


#: front-end gains beyond +-120 dB: no amplifier chain, and the products with amplitudes
#: and noise would leave the float range (a 1e300 gain made the sensitivity 0)
GAIN_RANGE = (1e-6, 1e6)
#: bits no ADC has (solve warns above 32 bits): an ADC cannot lose more than it has
MAX_ADC_BITS = 32


def _gain(v: object) -> float:
    x = _positive_number(v)
    lo, hi = GAIN_RANGE
    if not lo <= x <= hi:
        raise UnitError(f"must be between {lo:g} and {hi:g} V/V (+-120 dB; beyond that no front end), got {v}")
    return x


def _enob_loss(v: object) -> float:
    x = _nonnegative_number(v)
    if not x < MAX_ADC_BITS:
        raise UnitError(f"must be below {MAX_ADC_BITS} (an ADC cannot lose more bits than it has, and none has "
                        f"more than {MAX_ADC_BITS}), got {v}")
    return x


def _nonnegative(kind: str):
    def check(v: object) -> float:
        x = parse_quantity(v, kind)
        if x < 0:
            raise UnitError(f"must be zero or positive, got {v!r}" if isinstance(v, str) else
                            f"must be zero or positive, got {v}")
        return x

    return check


def _level_of(kind: str):
    def check(v: object) -> float:
        return check_level_db(parse_quantity(v, kind), v)

    return check


def _angle_any(v: object) -> float:
    x = parse_quantity(v, "angle")
    if not -4 * math.pi <= x <= 4 * math.pi:
        raise UnitError(f"must be within +-720 deg, got {v!r}")
    return x


def _positive_int(v: object) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise UnitError(f"expected a whole number >= 1, got {v!r}")
    return v


def _int_at_most(limit: int, why: str):
    def check(v: object) -> int:
        n = _positive_int(v)
        if n > limit:
            raise UnitError(f"must be at most {limit:g} ({why}), got {v!r}")
        return n

    return check


def parse_range(v: object, kind: str, *, allow_log: bool = False, max_values: int | None = None,
                why: str = "limit MAX_RANGE_VALUES") -> tuple[float, ...]:
    """Expand one value, a list, or a range mapping into a tuple of SI values.

    A range is ``{from: X, to: Y, step: S}`` (S's sign is taken from the direction, the
    end is included when it falls on the grid) or ``{from: X, to: Y, num: N}``
    (N points, ends included), with ``scale: log`` for geometric spacing when
    ``allow_log``. More than ``max_values`` values (default
    :data:`~gyrocalc.limits.MAX_RANGE_VALUES`) are refused before any is made, the
    error naming ``why``. Raises :class:`KeyedValueError` or :class:`UnitError`.
    """
    if max_values is None:
        from ..limits import MAX_RANGE_VALUES as max_values
    if isinstance(v, dict):
        allowed = {"from", "to", "step", "num"} | ({"scale"} if allow_log else set())
        for k in v:
            if k not in allowed:
                raise KeyedValueError(str(k), f"unknown key in a range{_did_you_mean(str(k), allowed)}; "
                                      f"expected {', '.join(sorted(allowed))}", v[k])
        for k in ("from", "to"):
            if k not in v:
                raise KeyedValueError(k, "a range needs 'from' and 'to'")
        lo = _keyed(k := "from", v[k], kind)
        hi = _keyed(k := "to", v[k], kind)
        scale = v.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise KeyedValueError("scale", f"expected 'linear' or 'log', got {scale!r}", scale)
        if ("step" in v) == ("num" in v):
            raise KeyedValueError("", f"a range needs exactly one of 'step' or 'num', got {v!r}")
        if "num" in v:
            num = v["num"]
            if isinstance(num, bool) or not isinstance(num, int) or num < 1:
                raise KeyedValueError("num", f"expected a whole number >= 1, got {num!r}", num)
            if num > max_values:
                raise KeyedValueError("num", f"must be at most {max_values:,} ({why}), got {num:,}", num)
            if scale == "log":
                if not (lo > 0 and hi > 0):
                    raise KeyedValueError("from", f"a log range needs positive ends, got {v['from']!r}..{v['to']!r}")
                return tuple(lo * (hi / lo) ** (i / (num - 1)) if num > 1 else lo for i in range(num))
            return tuple(lo + (hi - lo) * i / (num - 1) if num > 1 else lo for i in range(num))
        if scale == "log":
            raise KeyedValueError("scale", "a log range takes 'num', not 'step'")
        step = abs(_keyed("step", v["step"], kind))
        if step == 0:
            raise KeyedValueError("step", f"must be non-zero, got {v['step']!r}", v["step"])
        if step < sys.float_info.min:
            raise KeyedValueError("step", f"is subnormal (below 2.2e-308): the range cannot be stepped, "
                                  f"got {v['step']!r}", v["step"])
        span = abs(hi - lo) / step
        if not span < max_values:  # also inf (overflow of the division)
            raise KeyedValueError("step", f"gives {span + 1:.3g} values, more than {max_values:,} ({why})",
                                  v["step"])
        n = math.floor(span * (1 + 1e-12) + 1e-9)
        sign = 1.0 if hi >= lo else -1.0
        return tuple(lo + sign * step * i for i in range(n + 1))
    if isinstance(v, list):
        if not v:
            raise UnitError("expected at least one value, got an empty list")
        if len(v) > max_values:
            raise UnitError(f"{len(v):,} values, more than {max_values:,} ({why})")
        out = []
        for i, item in enumerate(v):
            try:
                out.append(parse_quantity(item, kind))
            except UnitError as exc:
                raise KeyedValueError(f"[{i}]", str(exc), item) from None
        return tuple(out)
    return (parse_quantity(v, kind),)


def range_count(v: object, kind: str) -> int | None:
    """How many values :func:`parse_range` would give for ``v``, without making them.

    None when that cannot be told cheaply (a malformed range: :func:`parse_range` says
    what is wrong). Lets a caller refuse a product of ranges before building any.
    """
    if isinstance(v, list):
        return len(v)
    if not isinstance(v, dict):
        return 1
    num = v.get("num")
    if isinstance(num, int) and not isinstance(num, bool) and "step" not in v:
        return num
    try:
        lo, hi = parse_quantity(v["from"], kind), parse_quantity(v["to"], kind)
        step = abs(parse_quantity(v["step"], kind))
    except (KeyError, TypeError, ValueError):
        return None
    if not step >= sys.float_info.min:
        return None
    span = abs(hi - lo) / step
    return math.floor(span * (1 + 1e-12) + 1e-9) + 1 if math.isfinite(span) and span < 2**62 else 2**62


def plain_data(v: object) -> object:
    """``v`` with numpy scalars and arrays made Python numbers and lists (a spec given as a
    mapping from Python); anything else as it is."""
    if isinstance(v, dict):
        return {k: plain_data(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [plain_data(x) for x in v]
    mod = type(v).__module__
    if mod == "numpy" or mod.startswith("numpy."):
        import numpy as np

        if isinstance(v, np.ndarray):
            return plain_data(v.item() if v.ndim == 0 else v.tolist())
        if isinstance(v, np.generic):
            return v.item()
    return v


def _keyed(key: str, value: object, kind: str) -> float:
    try:
        return parse_quantity(value, kind)
    except UnitError as exc:
        raise KeyedValueError(key, str(exc), value) from None


def _noise_floors(v: object) -> tuple[float, ...]:
    from ..limits import MAX_NOISE_FLOORS

    values = parse_range(v, "level", max_values=MAX_NOISE_FLOORS,
                         why="limit MAX_NOISE_FLOORS: one solve case each; sweep more with `gyrocalc sweep`")
    for i, x in enumerate(values):
        try:
            check_level_db(x, f"{x:g} dB")
        except UnitError as exc:
            if len(values) == 1:
                raise
            raise KeyedValueError(f"[{i}]" if isinstance(v, list) else "", str(exc), x) from None
    return values


def _level(v: object) -> Level:
    if isinstance(v, Level):
        return v
    return parse_level(v)


def _noise_reference(v: object) -> str:
    if v in NOISE_REFERENCES:
        return v
    if isinstance(v, str) and v.replace(" ", "").lower() in ("1v", "dbv"):
        return "1 V"
    raise UnitError(f"expected one of {', '.join(repr(x) for x in NOISE_REFERENCES)}, got {v!r}")


def _choice(*options: str):
    def check(v: object) -> str:
        if v in options:
            return v
        expected = " or ".join(repr(o) for o in options) if len(options) == 2 else \
            "one of " + ", ".join(repr(o) for o in options)
        raise UnitError(f"expected {expected}, got {v!r}")

    return check


_NUMBER = {"anyOf": [{"type": "number"}, {"type": "string"}]}


def _quantity(kind: str, description: str) -> dict:
    return {"anyOf": [{"type": "number"}, {"type": "string"}],
            "description": f"{description}; {expected_text(kind)}, a bare number is SI"}


def _f(check, description: str = "", *, schema: dict, default=MISSING, nullable: bool = False):
    """A spec field: its check, JSON Schema and default (MISSING: required)."""
    schema = dict(schema)
    if description:
        schema["description"] = description + (f" — {schema['description']}" if "description" in schema else "")
    meta = {"check": check, "schema": schema, "nullable": nullable}
    return field(default=default, metadata=meta)


def _section(cls, required: bool = False):
    """A nested section of the spec (a mapping in YAML)."""
    meta = {"section": cls}
    return field(metadata=meta) if required else field(default_factory=cls, metadata=meta)




def _did_you_mean(key: str, candidates) -> str:
    import difflib

    close = difflib.get_close_matches(key, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _fraction(v: object) -> float:
    x = _plain_number(v)
    if not 0.0 < x < 1.0:
        raise UnitError(f"must be a fraction between 0 and 1 (exclusive), got {v}")
    return x


def _share(v: object) -> float:
    x = _plain_number(v)
    if not 0.0 <= x <= 1.0:
        raise UnitError(f"must be a fraction of the systematic budget, 0 to 1, got {v}")
    return x


def _noise_share(v: object) -> float:
    x = _plain_number(v)
    if not 0.0 <= x < 1.0:
        raise UnitError(f"must be a fraction of the noise's variance, at least 0 and below 1, got {v}")
    return x


def _boolean(v: object) -> bool:
    if isinstance(v, bool):
        return v
    raise UnitError(f"expected true or false, got {v!r}")


def _positive_ratio(v: object) -> float:
    x = parse_quantity(v, "ratio")
    if not 0.0 < x < 1.0:
        raise UnitError(f"must be a ratio between 0 and 1 such as '1 %', got {v!r}")
    return x
