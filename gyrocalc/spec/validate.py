"""From a spec document to the frozen :class:`~gyrocalc.spec.sections.Spec`.

The fast path builds the dataclasses directly; anything it doubts goes to the
pydantic models (:mod:`gyrocalc.spec.models`), which decide and word the error.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, fields
from pathlib import Path

from ..errors import SpecError, UnitError
from ..units import format_quantity
from .document import SourceMap, apply_overrides, load_document
from .fields import _noise_reference, plain_data
from .sections import TARGET_KEYS, Spec, full_scale, reference, spec_timing, target_kind, target_per_estimate


class _NotFast(Exception):
    """The fast path declines: the pydantic models decide (and word the error)."""


def _build_fast(cls, data):
    """Validate a mapping against a section without pydantic; _NotFast on any doubt."""
    if not isinstance(data, dict):
        raise _NotFast
    known = {f.name: f for f in fields(cls) if not f.metadata.get("internal")}
    if any(k not in known for k in data):
        raise _NotFast
    kwargs = {}
    for name, f in known.items():
        if name not in data:
            if f.default is MISSING and f.default_factory is MISSING:
                raise _NotFast
            continue
        v = data[name]
        md = f.metadata
        if "section" in md:
            kwargs[name] = _build_fast(md["section"], v)
        elif v is None and md["nullable"]:
            kwargs[name] = None
        else:
            try:
                kwargs[name] = md["check"](v)
            except ValueError:
                raise _NotFast from None
    obj = cls(**kwargs)
    check = getattr(obj, "_check", None)
    if check is not None:
        try:
            check()
        except ValueError:
            raise _NotFast from None
    return obj




# ---------------------------------------------------------------------------------------
# Validation


def _dbfs_values(v, path):
    if isinstance(v, str):
        if v.strip().lower().endswith("dbfs"):
            yield path, v
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from _dbfs_values(x, path + (i,))
    elif isinstance(v, dict):
        for k in ("from", "to", "step"):
            if k in v:
                yield from _dbfs_values(v[k], path + (k,))


def check_dbfs(value, noise_reference, where: SourceMap, path: tuple) -> None:
    """A level written in dBFS must be against the full scale (noise_reference: full_scale)."""
    try:
        ref = _noise_reference(noise_reference)
    except UnitError:
        return  # the reference's own error is reported by the validation
    if ref == "full_scale":
        return
    for p, v in _dbfs_values(value, path):
        file, line = where.locate(p)
        raise SpecError(f"is in dBFS, but noise_reference is {ref!r}: write dB (re {ref}) or set noise_reference: "
                        f"full_scale, got {v!r}", file=file, line=line,
                        key=".".join(str(x) if not isinstance(x, int) else f"[{x}]" for x in p).replace(".[", "["),
                        value=v)


def validate_spec(data: dict, where: SourceMap | None = None, *, allow_clipping: bool = False) -> Spec:
    """Validate a spec mapping, raising :class:`SpecError` located in the source.

    The section dataclasses below define the keys, defaults and checks; the strict
    pydantic v2 models of :mod:`gyrocalc.spec.models` are built from them. A spec is first
    tried on a fast path that applies the same checks without importing pydantic (its
    import and model build cost more start-up than all the rest of a terminal query);
    anything the fast path doubts goes to the pydantic models, which decide and word the
    error. A property test checks that the two agree on random and mutated specs.

    A full scale below the largest signal (G A_max > FS) is refused (:func:`check_full_scale`:
    no bits meet a target when the signal's peaks clip), unless ``allow_clipping``: a
    design under check is judged on it instead (its clipping check fails).
    """
    where = where or SourceMap("<spec>", {(): ("<spec>", None)})
    data = plain_data(data)
    check_dbfs(data.get("noise_floor") if isinstance(data, dict) else None,
               data.get("noise_reference", "full_scale") if isinstance(data, dict) else "full_scale",
               where, ("noise_floor",))
    try:
        spec = _build_fast(Spec, data)
    except _NotFast:
        from .models import validate_with_pydantic

        spec = validate_with_pydantic(data, where)
    if not allow_clipping:
        check_full_scale(spec, where)
    return resolve(spec)


#: the keys whose values make the largest signal at the ADC and its full scale
_SIGNAL_KEYS = (("adc", "full_scale"), ("front_end", "gain"), ("amplitude", "max"))


def check_full_scale(spec: Spec, where: SourceMap) -> None:
    """Refuse a full scale below the largest signal, G A_max > FS: the signal's peaks
    clip at the largest amplitude, and no number of bits meets a target there (solve,
    sweep and simulate refuse it; ``check`` reports it as a failed clipping check).

    The error is located at whichever of adc.full_scale, front_end.gain and
    amplitude.max was set on the command line (``--set``, a flag), else at adc.full_scale.
    """
    fs = spec.adc.full_scale
    if fs is None:
        return
    g, a_max = spec.front_end.gain, spec.amplitude.max
    signal = g * a_max
    if not signal > fs * (1.0 + 1e-12):
        return

    def volts(x):
        return format_quantity(x, "V") if 1e-12 <= x < 1e12 else f"{x:g} V"

    located = [(k, where.locate(k)) for k in _SIGNAL_KEYS]
    key, (file, line) = next(((k, w) for k, w in located if k in where.lines and str(w[0]).startswith("--")),
                             located[0])
    shown = {"adc": volts(fs), "front_end": f"{g:g}", "amplitude": volts(a_max)}
    raise SpecError(f"adc.full_scale ({volts(fs)}) is below the largest signal at the ADC, "
                    f"front_end.gain x amplitude.max = {g:g} x {volts(a_max)} = "
                    f"{volts(signal)}: the signal's peaks would clip at the largest amplitude; "
                    f"raise adc.full_scale or lower the gain or amplitude.max, got {shown[key[0]]}",
                    file=file, line=line, key=".".join(key))


def resolve(spec: Spec) -> Spec:
    """Fill in what the read-out chain implies: M from the rates, the noise floor from a density.

    The result has ``adc.samples_per_estimate`` set (1 by default) and ``noise_floor``
    a tuple of levels: where ``front_end.noise_density`` e_n is given, the envelope
    estimate's noise at the ADC is ``G e_n sqrt(B_d)`` (:class:`gyrocalc.stages.demodulator.Timing`),
    stated in dB against ``noise_reference``. Idempotent.
    """
    from dataclasses import replace

    t = spec_timing(spec)
    adc = replace(spec.adc, samples_per_estimate=t.samples_per_estimate)
    nf = spec.noise_floor
    if spec.front_end.noise_density is not None:
        sigma = spec.front_end.gain * spec.front_end.noise_density * math.sqrt(t.density_bandwidth_hz)
        ref = reference(spec.noise_reference, full_scale(spec.adc.full_scale, spec.front_end.gain, spec.amplitude.max),
                        spec.front_end.gain, spec.amplitude.min, spec.amplitude.max)
        nf = (20.0 * math.log10(sigma / ref),)
    target = spec.target
    if not target.given:
        target = replace(target, given=tuple(k for k in TARGET_KEYS if getattr(target, k) is not None))
    if target_kind(target) != "angle_error" and not target.accuracy:
        # a pure noise target: its per-estimate sigma stands in for the angle error
        target = replace(target, angle_error=target_per_estimate(target, t.estimate_rate_hz))
    return replace(spec, adc=adc, noise_floor=nf, target=target)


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
    from .models import SpecModel

    schema = SpecModel.model_json_schema(mode="validation")
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "gyrocalc spec"
    # Sweep and design files are specs with one more block; accept them here so an
    # editor checks the spec part of all three kinds of file.
    schema.setdefault("properties", {})["sweep"] = {"type": "object", "description": "gyrocalc sweep block"}
    schema["properties"]["design"] = {"type": "object", "description": "gyrocalc design block"}
    return schema
