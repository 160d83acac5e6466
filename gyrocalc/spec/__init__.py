"""The YAML spec: strict models, defaults, line-accurate errors and the JSON Schema.

A spec is read with :func:`load_spec` (a file, the packaged default, or a mapping),
optionally patched by ``--set key=value`` overrides, and validated into the frozen
dataclass :class:`Spec`. The section dataclasses here declare the keys, defaults and
checks; :mod:`gyrocalc.spec.models` builds strict pydantic v2 models from them (unknown keys
forbidden) that decide anything the pydantic-free fast path declines and give the JSON
Schema. Every failure becomes a :class:`SpecError` naming file, line, dotted key, the
value as written and what was expected::

    error: design.yaml:7: amplitude.min: must be below amplitude.max (2 V), got 5 V

Quantities are parsed by :mod:`gyrocalc.units`; the dataclasses hold SI floats.

The package, in the order a spec flows through it:

* :mod:`~gyrocalc.spec.document`: YAML with line numbers (:class:`SourceMap`), standard
  input, ``--set`` overrides;
* :mod:`~gyrocalc.spec.fields`: the field checks (a value as written in, SI out);
* :mod:`~gyrocalc.spec.sections`: the section dataclasses and the quantities derived
  from them (timing, full scale, noise reference, the per-estimate target);
* :mod:`~gyrocalc.spec.validate`: the fast path, then the pydantic models for anything
  it doubts; :func:`load_spec`;
* :mod:`~gyrocalc.spec.models`: the strict pydantic v2 models and the JSON Schema
  (imported only when needed).
"""

from __future__ import annotations

from .document import (DEFAULT_SPEC, STDIN, SourceMap, apply_overrides, load_document, override_source, parse_value,
                       read_spec_text, set_key)
from .fields import MAX_ADC_BITS, NOISE_REFERENCES, KeyedValueError, parse_range, plain_data, range_count
from .sections import (SECTIONS, NOISE_KEYS, TARGET_KEYS, Adc, Allocation, AllanTarget, Amplitude, FrontEnd, PhaseTerm,
                       Readout, Sensor, Spec, Systematics, Target, Term, electrical_target, full_scale, key_check,
                       noise_per_estimate, reference, spec_timing, target_kind, target_per_estimate)
from .validate import check_dbfs, check_full_scale, load_spec, load_with_blocks, resolve, spec_json_schema, validate_spec

__all__ = [
    "Spec",
    "Target",
    "Sensor",
    "Amplitude",
    "Adc",
    "FrontEnd",
    "Readout",
    "Systematics",
    "Allocation",
    "Term",
    "PhaseTerm",
    "AllanTarget",
    "SourceMap",
    "load_spec",
    "load_document",
    "validate_spec",
    "spec_json_schema",
    "parse_range",
    "DEFAULT_SPEC",
    "NOISE_REFERENCES",
    "SECTIONS",
    "STDIN",
    "MAX_ADC_BITS",
    "KeyedValueError",
    "apply_overrides",
    "check_dbfs",
    "check_full_scale",
    "electrical_target",
    "full_scale",
    "key_check",
    "load_with_blocks",
    "override_source",
    "parse_value",
    "plain_data",
    "range_count",
    "read_spec_text",
    "reference",
    "resolve",
    "set_key",
    "spec_timing",
    "target_kind",
    "noise_per_estimate",
    "NOISE_KEYS",
    "TARGET_KEYS",
    "target_per_estimate",
]
