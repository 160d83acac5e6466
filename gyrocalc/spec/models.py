"""The pydantic v2 models of the spec, built from the dataclasses of :mod:`gyrocalc.spec.sections`.

Each section dataclass (Target, Sensor, Amplitude, Adc, FrontEnd, Spec) becomes a strict
pydantic model (unknown keys forbidden, frozen) whose fields carry the same checks (as
``BeforeValidator``) and JSON Schema (as ``WithJsonSchema``) and whose cross-field rules
are the dataclass's ``_check``. These models decide every spec the fast path of
:func:`gyrocalc.spec.validate_spec` declines, word its errors (file, line, key, value,
expectation) and give ``gyrocalc schema``.

Imported only when needed: pydantic's import and model build are most of a terminal
query's start-up.
"""

from __future__ import annotations

from dataclasses import MISSING, fields
from typing import Annotated, Any, Optional

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    WithJsonSchema,
    create_model,
    model_validator,
)

from ..errors import SpecError
from ..units import Level
from .document import SourceMap
from .fields import KeyedValueError, _did_you_mean, _positive, _positive_int, _positive_number
from .sections import Spec

__all__ = ["SpecModel", "validate_with_pydantic", "translate_error", "PositiveVoltage", "PositiveNumber", "PositiveInt"]

_CONFIG = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)

# Reusable field types for other strict blocks (the design block of gyrocalc.checks).
PositiveVoltage = Annotated[float, BeforeValidator(_positive("voltage")),
                            WithJsonSchema({"anyOf": [{"type": "number"}, {"type": "string"}]})]
PositiveNumber = Annotated[float, BeforeValidator(_positive_number),
                           WithJsonSchema({"type": "number", "exclusiveMinimum": 0})]
PositiveInt = Annotated[int, BeforeValidator(_positive_int), WithJsonSchema({"type": "integer", "minimum": 1})]

_MODELS: dict[type, type[BaseModel]] = {}
# the dataclasses' annotations are strings (postponed evaluation); None-ness is the
# field's `nullable`
_TYPES = {"int": int, "float": float, "str": str, "Level": Level, "tuple[float, ...]": tuple[float, ...],
          "float | None": float, "int | None": int, "str | None": str, "tuple[float, ...] | None": tuple[float, ...],
          "bool": bool}


def _model_for(cls) -> type[BaseModel]:
    """The strict pydantic model of a section dataclass (built once)."""
    if cls in _MODELS:
        return _MODELS[cls]
    spec_fields: dict[str, Any] = {}
    for f in fields(cls):
        md = f.metadata
        if md.get("internal"):
            continue
        if "section" in md:
            sub = _model_for(md["section"])
            if md.get("nullable"):
                spec_fields[f.name] = (Optional[sub], Field(default=None))
            else:
                spec_fields[f.name] = (sub, ... if f.default_factory is MISSING else Field(default_factory=sub))
            continue
        ann = Annotated[_TYPES[f.type], BeforeValidator(md["check"]), WithJsonSchema(md["schema"])]
        if md["nullable"]:
            ann = Optional[ann]
        desc = md["schema"].get("description")
        if f.default is MISSING:
            spec_fields[f.name] = (ann, Field(description=desc))
        elif isinstance(f.default, Level):  # not JSON: the schema states the default as written
            spec_fields[f.name] = (ann, Field(default_factory=lambda d=f.default: d, description=desc))
        else:
            spec_fields[f.name] = (ann, Field(default=f.default, description=desc))

    def _cross(self):
        cls._check(self)
        return self

    validators = {"_cross": model_validator(mode="after")(_cross)} if hasattr(cls, "_check") else {}
    model = create_model(cls.__name__, __config__=_CONFIG, __doc__=cls.__doc__, __validators__=validators,
                         **spec_fields)
    _MODELS[cls] = model
    return model


SpecModel = _model_for(Spec)


def _to_dataclass(cls, model: BaseModel):
    kwargs = {}
    for f in fields(cls):
        if f.metadata.get("internal"):
            continue
        v = getattr(model, f.name)
        kwargs[f.name] = (_to_dataclass(f.metadata["section"], v) if "section" in f.metadata and v is not None
                          else v)
    return cls(**kwargs)


def validate_with_pydantic(data: dict, where: SourceMap) -> Spec:
    """Validate with the pydantic models; a located :class:`SpecError` on failure."""
    try:
        model = SpecModel.model_validate(data)
    except ValidationError as exc:
        raise translate_error(exc, data, where) from None
    return _to_dataclass(Spec, model)


# ---------------------------------------------------------------------------------------
# Validation errors -> SpecError


def _model_at(path: tuple, root: type[BaseModel]) -> type[BaseModel] | None:
    model: Any = root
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


def translate_error(exc: ValidationError, data: dict, where: SourceMap, *, root: type[BaseModel] = None,
                    prefix: tuple = ()) -> SpecError:
    """The first error of a pydantic validation as a located one-line :class:`SpecError`.

    ``root`` is the model that validated ``data`` (default the spec), found at key path
    ``prefix`` of the document (e.g. ``("design",)``).
    """
    root = root or SpecModel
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
        model = _model_at(loc[:-1], root)
        names = list(model.model_fields) if model else []
        message = (f"unknown key{_did_you_mean(str(loc[-1]), names)}"
                   + (f" (known keys: {', '.join(names)})" if names else ""))
        value = None
    elif kind == "missing":
        message = "required key is missing"
        model = _model_at(loc, root)
        if model is not None:
            message += f" (a mapping with {', '.join(k for k, f in model.model_fields.items() if f.is_required())})"
        value = None
    elif kind in ("model_type", "model_attributes_type", "dict_type"):
        model = _model_at(loc, root)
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
    loc = tuple(prefix) + loc
    key = ".".join(f"[{p}]" if isinstance(p, int) else p for p in loc).replace(".[", "[")
    file, line = where.locate(loc)
    return SpecError(message, file=file, line=line, key=key or None, value=value)


