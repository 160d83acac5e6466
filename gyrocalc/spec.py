"""The YAML spec: strict models, defaults, line-accurate errors and the JSON Schema.

A spec is read with :func:`load_spec` (a file, the packaged default, or a mapping),
optionally patched by ``--set key=value`` overrides, and validated by the pydantic v2
models below, which forbid unknown keys. Every failure becomes a :class:`SpecError`
naming file, line, dotted key, the value as written and what was expected::

    error: design.yaml:7: amplitude.min: must be below amplitude.max (2 V), got 5 V

Quantities are parsed by :mod:`gyrocalc.units`; the model holds SI floats.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    WithJsonSchema,
    model_validator,
)

from .errors import SpecError, UnitError
from .units import Level, expected_text, format_quantity, parse_level, parse_quantity

__all__ = [
    "Spec",
    "Target",
    "Sensor",
    "Amplitude",
    "Adc",
    "FrontEnd",
    "SourceMap",
    "load_spec",
    "load_document",
    "validate_spec",
    "spec_json_schema",
    "parse_range",
    "DEFAULT_SPEC",
    "NOISE_REFERENCES",
]

SCHEMA_URL = "https://gyrocalc.invalid/schema/spec.json"  # only an identifier, never fetched
NOISE_REFERENCES = ("full_scale", "max_amplitude", "min_amplitude", "1 V")


class KeyedValueError(ValueError):
    """A validation failure that belongs to a sub-key of the model that raised it."""

    def __init__(self, key: str, message: str, value: object = None):
        super().__init__(message)
        self.key = key
        self.value = value


# ---------------------------------------------------------------------------------------
# Field types: strings with units in, SI floats out.


def _quantity_schema(kind: str, description: str) -> WithJsonSchema:
    return WithJsonSchema(
        {
            "anyOf": [{"type": "number"}, {"type": "string"}],
            "description": f"{description}; {expected_text(kind)}, a bare number is SI",
        }
    )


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
    x = float(v)
    if not math.isfinite(x):
        raise UnitError(f"must be finite, got {v}")
    return x


def _correlation(v: object) -> float:
    x = _plain_number(v)
    if not -1.0 < x < 1.0:
        raise UnitError(f"must satisfy -1 < r < 1, got {v}")
    return x


def _positive_number(v: object) -> float:
    x = _plain_number(v)
    if not x > 0:
        raise UnitError(f"must be positive, got {v}")
    return x


def _nonnegative_number(v: object) -> float:
    x = _plain_number(v)
    if x < 0:
        raise UnitError(f"must be zero or positive, got {v}")
    return x


def _positive_int(v: object) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise UnitError(f"expected a whole number >= 1, got {v!r}")
    return v


def parse_range(v: object, kind: str, *, allow_log: bool = False) -> tuple[float, ...]:
    """Expand one value, a list, or a range mapping into a tuple of SI values.

    A range is ``{from: X, to: Y, step: S}`` (S's sign is taken from the direction, the
    end is included when it falls on the grid) or ``{from: X, to: Y, num: N}``
    (N points, ends included), with ``scale: log`` for geometric spacing when
    ``allow_log``. Raises :class:`KeyedValueError` or :class:`UnitError`.
    """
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
            raise KeyedValueError("step", "a range needs exactly one of 'step' or 'num'")
        if "num" in v:
            num = v["num"]
            if isinstance(num, bool) or not isinstance(num, int) or num < 1:
                raise KeyedValueError("num", f"expected a whole number >= 1, got {num!r}", num)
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
        n = math.floor(abs(hi - lo) / step * (1 + 1e-12) + 1e-9)
        if n > 10_000_000:
            raise KeyedValueError("step", f"gives {n + 1} points, more than 10^7", v["step"])
        sign = 1.0 if hi >= lo else -1.0
        return tuple(lo + sign * step * i for i in range(n + 1))
    if isinstance(v, list):
        if not v:
            raise UnitError("expected at least one value, got an empty list")
        out = []
        for i, item in enumerate(v):
            try:
                out.append(parse_quantity(item, kind))
            except UnitError as exc:
                raise KeyedValueError(f"[{i}]", str(exc), item) from None
        return tuple(out)
    return (parse_quantity(v, kind),)


def _keyed(key: str, value: object, kind: str) -> float:
    try:
        return parse_quantity(value, kind)
    except UnitError as exc:
        raise KeyedValueError(key, str(exc), value) from None


def _noise_floors(v: object) -> tuple[float, ...]:
    return parse_range(v, "level")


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


PositiveAngle = Annotated[float, BeforeValidator(_positive("angle")),
                          _quantity_schema("angle", "allowed angle error")]
PositiveVoltage = Annotated[float, BeforeValidator(_positive("voltage")),
                            _quantity_schema("voltage", "a voltage")]
PositiveFrequency = Annotated[float, BeforeValidator(_positive("frequency")),
                              _quantity_schema("frequency", "a bandwidth")]
Correlation = Annotated[float, BeforeValidator(_correlation),
                        WithJsonSchema({"type": "number", "exclusiveMinimum": -1, "exclusiveMaximum": 1})]
PositiveNumber = Annotated[float, BeforeValidator(_positive_number),
                           WithJsonSchema({"type": "number", "exclusiveMinimum": 0})]
NonNegativeNumber = Annotated[float, BeforeValidator(_nonnegative_number),
                              WithJsonSchema({"type": "number", "minimum": 0})]
PositiveInt = Annotated[int, BeforeValidator(_positive_int),
                        WithJsonSchema({"type": "integer", "minimum": 1})]
LevelField = Annotated[Level, BeforeValidator(_level), WithJsonSchema({
    "anyOf": [{"type": "string", "pattern": r"^\s*[0-9.eE+-]+\s*(sigma|σ)\s*$"},
              {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1}],
    "description": "'k sigma' or a two-sided coverage probability such as 0.9973"})]
_LEVEL_SCHEMA = {"anyOf": [{"type": "number"}, {"type": "string"}]}
NoiseFloors = Annotated[tuple[float, ...], BeforeValidator(_noise_floors), WithJsonSchema({
    "description": "noise floor(s) in dB against noise_reference: one level ('-100 dB'), "
                   "a list, or a range {from, to, step}",
    "anyOf": [
        _LEVEL_SCHEMA,
        {"type": "array", "items": _LEVEL_SCHEMA, "minItems": 1},
        {"type": "object", "required": ["from", "to"], "additionalProperties": False,
         "properties": {"from": _LEVEL_SCHEMA, "to": _LEVEL_SCHEMA, "step": _LEVEL_SCHEMA,
                        "num": {"type": "integer", "minimum": 1}}},
    ]})]
NoiseReference = Annotated[str, BeforeValidator(_noise_reference),
                           WithJsonSchema({"enum": list(NOISE_REFERENCES)})]


class _Strict(BaseModel):
    # defer_build: the validators are built once, for Spec, at the first validation,
    # instead of once per model at import (~40 ms of start-up)
    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True, defer_build=True)


class Target(_Strict):
    """The angle-accuracy target."""

    angle_error: PositiveAngle = Field(description="allowed angle error at `level` [rad]")
    level: LevelField = Field(default_factory=lambda: parse_level("1 sigma"))
    angle: Literal["electrical", "rotation"] = Field(
        default="electrical",
        description="electrical: the seed's alpha; rotation: the case rotation psi, alpha = n K psi")

    @model_validator(mode="after")
    def _below_half_turn(self):
        if self.angle_error >= math.pi:
            raise KeyedValueError("angle_error", f"must be below 180 deg (any angle is within 180 deg), "
                                  f"got {math.degrees(self.angle_error):g} deg")
        return self


class Sensor(_Strict):
    """Resonator data used to convert a rotation-angle target (DESIGN.md section 1)."""

    mode_number: PositiveInt = 2
    angular_gain: PositiveNumber = Field(default=0.277, description="Bryan's angular gain K, 0 < K <= 1")

    @model_validator(mode="after")
    def _bryan_factor(self):
        if self.angular_gain > 1:
            raise KeyedValueError("angular_gain", f"Bryan's factor is at most 1 (0.277 for a hemisphere at n = 2), "
                                  f"got {self.angular_gain:g}")
        return self


class Amplitude(_Strict):
    """Envelope amplitude range at the input stage (pick-off). [V]"""

    min: PositiveVoltage
    max: PositiveVoltage

    @model_validator(mode="after")
    def _ordered(self):
        if self.min > self.max:
            raise KeyedValueError("min", f"must be below amplitude.max ({format_quantity(self.max, 'V')}), "
                                  f"got {format_quantity(self.min, 'V')}")
        return self


class Adc(_Strict):
    """The ADC: bipolar, spanning -full_scale..+full_scale."""

    full_scale: PositiveVoltage | None = Field(
        default=None, description="peak input [V]; default front_end.gain * amplitude.max")
    enob_loss: NonNegativeNumber = Field(default=0.0, description="bits lost to non-idealities")
    samples_per_estimate: PositiveInt = Field(default=1, description="M samples per envelope estimate")


class FrontEnd(_Strict):
    """The analog front end between pick-off and ADC."""

    gain: PositiveNumber = Field(default=1.0, description="V/V from pick-off to ADC input")
    bandwidth: PositiveFrequency | None = Field(
        default=None, description="noise bandwidth [Hz]; adds sensitivity as a density")


class Spec(_Strict):
    """A gyrocalc spec: target, amplitudes, noise and read-out chain (SI units inside)."""

    target: Target
    sensor: Sensor = Field(default_factory=Sensor)
    amplitude: Amplitude
    noise_floor: NoiseFloors
    noise_reference: NoiseReference = "full_scale"
    correlation: Correlation
    channel_noise_ratio: PositiveNumber = Field(default=1.0, description="s2/s1")
    adc: Adc = Field(default_factory=Adc)
    front_end: FrontEnd = Field(default_factory=FrontEnd)

    @model_validator(mode="after")
    def _consistent(self):
        if self.target_electrical_rad >= math.pi:
            raise KeyedValueError("target.angle_error", "the electrical target n K psi must be below 180 deg, got "
                                  f"{math.degrees(self.target_electrical_rad):g} deg")
        if self.noise_reference == "full_scale":
            for i, nf in enumerate(self.noise_floor):
                if nf > 0:
                    key = "" if len(self.noise_floor) == 1 else f"[{i}]"
                    raise KeyedValueError(f"noise_floor{key}", f"a noise floor in dBFS must be 0 dB or below, "
                                          f"got {nf:g} dB", f"{nf:g} dB")
        return self

    # ---- derived values, SI, referred to the ADC input unless named otherwise -------------
    @property
    def full_scale_v(self) -> float:
        """ADC full scale (peak). [V]"""
        fs = self.adc.full_scale
        return self.front_end.gain * self.amplitude.max if fs is None else fs

    @property
    def target_electrical_rad(self) -> float:
        """Allowed electrical-angle error at the target level, alpha* = n K psi*. [rad]"""
        t = self.target.angle_error
        if self.target.angle == "rotation":
            return self.sensor.mode_number * self.sensor.angular_gain * t
        return t

    @property
    def target_sigma_rad(self) -> float:
        """Allowed 1-sigma electrical-angle error, alpha* / k. [rad]"""
        return self.target_electrical_rad / self.target.level.k

    @property
    def reference_v(self) -> float:
        """The voltage that 0 dB of noise floor means, at the ADC input. [V]"""
        g = self.front_end.gain
        return {
            "full_scale": self.full_scale_v,
            "max_amplitude": g * self.amplitude.max,
            "min_amplitude": g * self.amplitude.min,
            "1 V": 1.0,
        }[self.noise_reference]


# ---------------------------------------------------------------------------------------
# YAML with line numbers


@dataclass(frozen=True)
class SourceMap:
    """Where each key of a loaded document came from: path tuple -> (file, line)."""

    file: str
    lines: dict

    def locate(self, path: tuple) -> tuple[str, int | None]:
        path = tuple(path)
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return self.lines.get((), (self.file, None))


def _construct(node, path, lines, file, loader):
    if isinstance(node, yaml.MappingNode):
        out = {}
        for knode, vnode in node.value:
            key = loader.construct_object(knode, deep=True)
            if isinstance(key, (list, dict)) or key is None:
                raise SpecError(f"a key must be a name, got {key!r}", file=file,
                                line=knode.start_mark.line + 1, key=".".join(map(str, path)) or None)
            key = str(key)
            if key in out:
                raise SpecError("duplicate key", file=file, line=knode.start_mark.line + 1,
                                key=".".join(map(str, path + (key,))))
            lines[path + (key,)] = (file, knode.start_mark.line + 1)
            out[key] = _construct(vnode, path + (key,), lines, file, loader)
        return out
    if isinstance(node, yaml.SequenceNode):
        out = []
        for i, item in enumerate(node.value):
            lines[path + (i,)] = (file, item.start_mark.line + 1)
            out.append(_construct(item, path + (i,), lines, file, loader))
        return out
    return loader.construct_object(node, deep=True)


def _parse_yaml(text: str, file: str) -> tuple[Any, SourceMap]:
    lines: dict = {(): (file, 1)}
    loader = None
    try:
        loader = yaml.SafeLoader(text)
        node = loader.get_single_node()
        if node is None:
            raise SpecError("the file is empty; expected a mapping of spec keys (target, amplitude, ...)",
                            file=file, line=1)
        data = _construct(node, (), lines, file, loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SpecError(f"invalid YAML: {problem}", file=file,
                        line=mark.line + 1 if mark else None) from None
    finally:
        if loader is not None:
            loader.dispose()
    return data, SourceMap(file, lines)


def load_document(path: str | Path | None) -> tuple[dict, SourceMap]:
    """Read a YAML spec file (or the packaged default) into a mapping and its line map."""
    if path is None:
        text = resources.files("gyrocalc").joinpath("data/default.yaml").read_text(encoding="utf-8")
        file = DEFAULT_SPEC
    else:
        file = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise SpecError("no such file", file=file) from None
        except IsADirectoryError:
            raise SpecError("is a directory, expected a YAML file", file=file) from None
        except UnicodeDecodeError:
            raise SpecError("is not UTF-8 text, expected a YAML file", file=file) from None
        except OSError as exc:
            raise SpecError(f"cannot read: {exc.strerror}", file=file) from None
    data, where = _parse_yaml(text, file)
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"a {type(data).__name__} ({data!r})"
        raise SpecError(f"the document is {kind}; expected a mapping of spec keys (target, amplitude, ...)",
                        file=file, line=1)
    return data, where


DEFAULT_SPEC = "<packaged default spec>"


def apply_overrides(data: dict, where: SourceMap, overrides: list[str] | tuple[str, ...]) -> dict:
    """Apply ``key.path=value`` overrides (values parsed as YAML) to a spec mapping."""
    data = _deep_copy(data)
    for item in overrides:
        if "=" not in item:
            raise SpecError(f"expected key=value, got {item!r}", file="--set")
        key, text = item.split("=", 1)
        key = key.strip()
        try:
            value = yaml.safe_load(text) if text.strip() else None
        except yaml.YAMLError:
            value = text
        parts = key.split(".")
        if not all(parts):
            raise SpecError(f"expected a dotted key such as amplitude.min, got {key!r}", file="--set")
        node = data
        for i, p in enumerate(parts[:-1]):
            child = node.get(p)
            if child is None:
                child = node[p] = {}
            elif not isinstance(child, dict):
                raise SpecError(f"{'.'.join(parts[:i + 1])} is not a mapping", file="--set", key=key)
            node = child
        node[parts[-1]] = value
        where.lines[tuple(parts)] = ("--set", None)
        _mark_subtree(where, tuple(parts), value)
    return data


def _mark_subtree(where: SourceMap, path: tuple, value: object) -> None:
    for k in [k for k in where.lines if len(k) > len(path) and k[: len(path)] == path]:
        del where.lines[k]
    if isinstance(value, dict):
        for k, v in value.items():
            where.lines[path + (str(k),)] = ("--set", None)
            _mark_subtree(where, path + (str(k),), v)


def _deep_copy(v):
    if isinstance(v, dict):
        return {k: _deep_copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_deep_copy(x) for x in v]
    return v


# ---------------------------------------------------------------------------------------
# Validation errors -> SpecError


def _did_you_mean(key: str, candidates) -> str:
    close = difflib.get_close_matches(key, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _model_at(path: tuple) -> type[BaseModel] | None:
    model: Any = Spec
    for p in path:
        field = model.model_fields.get(p) if isinstance(p, str) else None
        if field is None:
            return None
        ann = field.annotation
        candidates = [ann, *getattr(ann, "__args__", ())]
        model = next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None)
        if model is None:
            return None
    return model


def _show(value: object) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _get(data: object, path: tuple) -> object:
    for p in path:
        if isinstance(data, dict) and p in data:
            data = data[p]
        elif isinstance(data, list) and isinstance(p, int) and p < len(data):
            data = data[p]
        else:
            return None
    return data


def _translate(exc: ValidationError, data: dict, where: SourceMap) -> SpecError:
    errors = exc.errors(include_url=False)
    # a misspelt key also shows up as a missing one: report the misspelling
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc = tuple(err["loc"])
    kind = err["type"]
    value = err.get("input")
    ctx_error = (err.get("ctx") or {}).get("error")
    if isinstance(ctx_error, KeyedValueError):
        sub = tuple(int(p[1:-1]) if p.startswith("[") else p
                    for p in ctx_error.key.replace("[", ".[").split(".") if p)
        loc = loc + sub
        value = ctx_error.value if ctx_error.value is not None else _get(data, loc)
        message = str(ctx_error)
    elif kind == "extra_forbidden":
        model = _model_at(loc[:-1])
        names = list(model.model_fields) if model else []
        message = (f"unknown key{_did_you_mean(str(loc[-1]), names)}"
                   + (f" (known keys: {', '.join(names)})" if names else ""))
        value = None
    elif kind == "missing":
        message = "required key is missing"
        model = _model_at(loc)
        if model is not None:
            message += f" (a mapping with {', '.join(k for k, f in model.model_fields.items() if f.is_required())})"
        value = None
    elif kind in ("model_type", "model_attributes_type", "dict_type"):
        model = _model_at(loc)
        keys = ", ".join(model.model_fields) if model else ""
        message = f"expected a mapping with keys {keys}, got {_show(value)}"
        value = None
    elif kind == "literal_error":
        message = f"expected {err['ctx']['expected']}, got {_show(value)}"
        value = None
    elif ctx_error is not None:
        message = str(ctx_error)
        value = None
    else:
        message = f"{err['msg']}, got {_show(value)}"
        value = None
    # pydantic reports errors of model validators at the model; point to the key itself
    key = ".".join(f"[{p}]" if isinstance(p, int) else p for p in loc).replace(".[", "[")
    file, line = where.locate(loc)
    return SpecError(message, file=file, line=line, key=key or None, value=value)


def validate_spec(data: dict, where: SourceMap | None = None) -> Spec:
    """Validate a spec mapping, raising :class:`SpecError` located in the source."""
    where = where or SourceMap("<spec>", {(): ("<spec>", None)})
    try:
        return Spec.model_validate(data)
    except ValidationError as exc:
        raise _translate(exc, data, where) from None


def load_spec(path: str | Path | None = None, overrides=(), *, extra_blocks=()) -> Spec:
    """Load, override and validate a spec.

    Parameters
    ----------
    path : str or Path or None
        The YAML spec file; None for the packaged default.
    overrides : sequence of str
        ``key.path=value`` strings; the value is parsed as YAML.
    extra_blocks : sequence of str
        Top-level keys that are not part of a spec and are removed before validation
        (``sweep``, ``design``); use :func:`load_with_blocks` to get them back.
    """
    return load_with_blocks(path, overrides, extra_blocks=extra_blocks)[0]


def load_with_blocks(path, overrides=(), *, extra_blocks=()):
    """Like :func:`load_spec` but also return the extra blocks and the source map."""
    data, where = load_document(path)
    data = apply_overrides(data, where, overrides)
    blocks = {k: data.pop(k) for k in extra_blocks if k in data}
    return validate_spec(data, where), blocks, where


def spec_json_schema() -> dict:
    """JSON Schema of the spec file, for editors (yaml-language-server)."""
    schema = Spec.model_json_schema(mode="validation")
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "gyrocalc spec"
    # Sweep and design files are specs with one more block; accept them here so an
    # editor checks the spec part of all three kinds of file.
    schema.setdefault("properties", {})["sweep"] = {"type": "object", "description": "gyrocalc sweep block"}
    schema["properties"]["design"] = {"type": "object", "description": "gyrocalc design block"}
    return schema
