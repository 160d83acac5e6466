"""gyrocalc: read-out electronics requirements for wave gyroscopes (HRG/CVG).

The angle of a whole-angle wave gyroscope is alpha = atan2(U1, U2) from two pick-off
envelope amplitudes; noise on them becomes angle error. gyrocalc inverts that error
model into ADC resolution and input-stage sensitivity.

Public API (loaded lazily, so ``import gyrocalc`` is cheap: no numpy until a function
runs)::

    gyrocalc.solve(spec)                      # spec: Spec, mapping or path -> Solution
    gyrocalc.check(design)                    # design file or mapping -> DesignReport
    gyrocalc.sweep(sweep_file)                # sweep file or mapping -> rows {column: array}
    gyrocalc.simulate(amplitude_v, angles_rad, noise_v=..., correlation=..., adc_bits=...,
                      full_scale_v=...)       # -> SimulationResult (= simulate_readout)
    gyrocalc.load_spec(path, overrides=())   # -> Spec
    gyrocalc.angle_error(u1, u2, s1, s2, r, method="linear")   # -> AngleError

A path may be ``-`` (standard input); ``overrides`` are ``--set``-style ``"key=value"``
strings. Bad input raises :class:`GyrocalcError` (:class:`SpecError` naming file, line
and key; both are ``ValueError``); an argument of the wrong type (``solve(1)``: an int
is not taken as a file descriptor) :class:`InputTypeError`, a SpecError and a
``TypeError``. ``gyrocalc.sweep`` is also the module :mod:`gyrocalc.sweep`; calling it runs
:func:`gyrocalc.sweep.sweep_rows`.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["solve", "check", "sweep", "simulate", "simulate_readout", "load_spec", "angle_error", "Spec",
           "Solution", "AngleError", "DesignReport", "SimulationResult", "GyrocalcError", "SpecError", "UnitError", "InputTypeError"]

_LAZY = {
    "load_spec": "gyrocalc.spec",
    "Spec": "gyrocalc.spec",
    "Solution": "gyrocalc.budget",
    "angle_error": "gyrocalc.errormodel",
    "AngleError": "gyrocalc.errormodel",
    "simulate_readout": "gyrocalc.readout",
    "SimulationResult": "gyrocalc.readout",
    "DesignReport": "gyrocalc.checks",
    "GyrocalcError": "gyrocalc.errors",
    "SpecError": "gyrocalc.errors",
    "UnitError": "gyrocalc.errors",
    "InputTypeError": "gyrocalc.errors",
}


def solve(spec=None):
    """Solve a spec: a :class:`~gyrocalc.spec.Spec`, a mapping of spec keys, or a YAML path.

    Parameters
    ----------
    spec : Spec or Mapping or str or os.PathLike or None
        The spec; a path (``-``: standard input) is read as YAML; None: the packaged
        default spec.

    Returns
    -------
    gyrocalc.budget.Solution

    Raises
    ------
    SpecError
        When the spec does not validate.
    InputTypeError
        When ``spec`` is none of the above (an int is not a file descriptor here); a
        SpecError and a TypeError.
    """
    from ._api import document_source
    from .budget import solve as _solve
    from .spec import Spec, load_spec, validate_spec

    spec = document_source(spec, "spec", spec_class=Spec)
    if isinstance(spec, Spec):
        return _solve(spec)
    if isinstance(spec, dict):
        return _solve(validate_spec(spec))
    return _solve(load_spec(spec), source=str(spec))


def check(design, overrides=()):
    """Check a chosen design against its spec, as `gyrocalc check` does for one file.

    Parameters
    ----------
    design : str or os.PathLike or Mapping
        A design file (a spec plus a ``design:`` block; ``-`` for standard input) or the
        same document as a mapping.
    overrides : sequence of str, optional
        ``key.path=value`` strings (``--set``), applied before validation; they may set
        ``design.*`` keys.

    Returns
    -------
    gyrocalc.checks.DesignReport
        ``.passed`` and the individual ``.checks`` (angle error against the target less
        the margin [rad], clipping [V], dither, linear model, systematic terms).

    Raises
    ------
    SpecError
        When the document does not validate.
    InputTypeError
        When ``design`` is neither a path nor a mapping (a SpecError and a TypeError).
    """
    from ._api import document_source
    from .checks import check_design, design_from_document, load_design
    from .spec import SourceMap, apply_overrides

    design = document_source(design, "design", default=False)
    if isinstance(design, dict):
        where = SourceMap("<design>", {(): ("<design>", None)})
        spec, block = design_from_document(apply_overrides(design, where, overrides), where)
        return check_design(spec, block, source="<design>")
    spec, block = load_design(design, overrides)
    return check_design(spec, block, source="<stdin>" if str(design) == "-" else str(design))


def simulate(amplitude_v, angles_rad, **chain):
    """Simulate the two-channel read-out sample by sample: :func:`gyrocalc.simulate_readout`.

    A thin alias of :func:`gyrocalc.readout.simulate_readout` (the engine of `gyrocalc
    simulate`, which also chooses the angles and compares with the exact model).

    Parameters
    ----------
    amplitude_v : float or array_like
        Envelope amplitude(s) A at the ADC input [V], 1-D.
    angles_rad : float or array_like
        True electrical angle(s) alpha [rad], 1-D.
    **chain
        The keywords of :func:`~gyrocalc.readout.simulate_readout`: ``noise_v`` [V rms per
        estimate], ``correlation``, ``adc_bits``, ``full_scale_v`` [V], optionally
        ``enob_loss``, ``samples_per_estimate``, ``phases``, ``adc_noise_v``,
        ``systematics``, ``trials``, ``seed``, ...

    Returns
    -------
    gyrocalc.readout.SimulationResult
        Per (amplitude, angle): ``mean_rad``, ``std_rad``, ``rms_rad`` and their standard
        errors [rad], and the clipped fraction.
    """
    from .readout import simulate_readout

    return simulate_readout(amplitude_v, angles_rad, **chain)


def __getattr__(name):
    if name == "sweep":
        # the module gyrocalc.sweep, callable: gyrocalc.sweep(path) is sweep_rows(path)
        # (a function of that name here would be replaced by the submodule on its import)
        import importlib

        return importlib.import_module("gyrocalc.sweep")
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'gyrocalc' has no attribute {name!r}")
