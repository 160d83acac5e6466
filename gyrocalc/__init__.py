"""gyrocalc: read-out electronics requirements for wave gyroscopes (HRG/CVG).

The angle of a whole-angle wave gyroscope is alpha = atan2(U1, U2) from two pick-off
envelope amplitudes; noise on them becomes angle error. gyrocalc inverts that error
model into ADC resolution and input-stage sensitivity.

Public API (loaded lazily, so ``import gyrocalc`` is cheap)::

    gyrocalc.solve(spec)                      # spec: Spec, mapping or path -> Solution
    gyrocalc.load_spec(path, overrides=())   # -> Spec
    gyrocalc.angle_error(u1, u2, s1, s2, r, method="linear")   # -> AngleError
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["solve", "load_spec", "angle_error", "Spec", "Solution", "AngleError", "GyrocalcError",
           "SpecError", "UnitError"]

_LAZY = {
    "load_spec": "gyrocalc.spec",
    "Spec": "gyrocalc.spec",
    "Solution": "gyrocalc.budget",
    "angle_error": "gyrocalc.errormodel",
    "AngleError": "gyrocalc.errormodel",
    "GyrocalcError": "gyrocalc.errors",
    "SpecError": "gyrocalc.errors",
    "UnitError": "gyrocalc.errors",
}


def solve(spec):
    """Solve a spec: a :class:`~gyrocalc.spec.Spec`, a mapping of spec keys, or a YAML path.

    Returns
    -------
    gyrocalc.budget.Solution
    """
    from .budget import solve as _solve
    from .spec import Spec, load_spec, validate_spec

    if isinstance(spec, Spec):
        return _solve(spec)
    if isinstance(spec, dict):
        return _solve(validate_spec(spec))
    return _solve(load_spec(spec), source=str(spec))


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'gyrocalc' has no attribute {name!r}")
