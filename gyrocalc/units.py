"""Strict parsing of quantities with units.

Every quantity in a spec file or on the command line is a string with a unit
(``"0.01 deg"``, ``"200 mV"``, ``"-100 dB"``, ``"5 nV/sqrt(Hz)"``, ``"112.5 deg/h"``,
``"0.001 deg/sqrt(Hz)"``) or a bare number, which means the SI unit of its kind (rad, V,
Hz, V/sqrt(Hz), rad/s, rad/sqrt(Hz); dB for levels). A carrier's amplitude (kind
``amplitude``) is its peak; ``"1.4 Vrms"`` and ``"4 Vpp"`` say otherwise.
Parsing returns floats in SI units. An unknown unit, a unit of the wrong kind, a
non-finite value or a malformed string raises :class:`UnitError`, whose message lists
the units that are accepted.

This module is pure: no printing, no I/O.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass

from .errors import UnitError

__all__ = [
    "ANGLE",
    "VOLTAGE",
    "AMPLITUDE",
    "FREQUENCY",
    "DENSITY",
    "RATE",
    "ANGLE_DENSITY",
    "LEVEL",
    "KINDS",
    "Level",
    "parse_quantity",
    "parse_level",
    "parse_amplitude_range",
    "format_quantity",
]

_MICRO = ("u", "µ", "μ")


def _with_micro(table: dict[str, float], base: str, factor: float) -> None:
    for m in _MICRO:
        table[m + base] = factor


ANGLE: dict[str, float] = {
    "rad": 1.0,
    "mrad": 1e-3,
    "deg": math.pi / 180.0,
    "degree": math.pi / 180.0,
    "degrees": math.pi / 180.0,
    "°": math.pi / 180.0,
    "arcmin": math.pi / 180.0 / 60.0,
    "′": math.pi / 180.0 / 60.0,
    "arcsec": math.pi / 180.0 / 3600.0,
    "″": math.pi / 180.0 / 3600.0,
}
_with_micro(ANGLE, "rad", 1e-6)

VOLTAGE: dict[str, float] = {"V": 1.0, "mV": 1e-3, "nV": 1e-9, "kV": 1e3}
_with_micro(VOLTAGE, "V", 1e-6)

#: how an amplitude's suffix converts to the peak value: rms x sqrt(2), peak-to-peak / 2
#: (a sine carrier's envelope; a plain unit is the peak)
AMPLITUDE_FORMS: dict[str, float] = {"pk": 1.0, "peak": 1.0, "rms": math.sqrt(2.0), "pp": 0.5, "p-p": 0.5}

#: envelope amplitudes of the carrier: a plain voltage is the peak; ``Vpk``, ``Vrms``,
#: ``Vpp`` (also ``V pk``, ``V rms``, ``V pp``) say which value of the sine is written
AMPLITUDE: dict[str, float] = dict(VOLTAGE)
for _v, _f in VOLTAGE.items():
    for _form, _c in AMPLITUDE_FORMS.items():
        AMPLITUDE[_v + _form] = AMPLITUDE[_v + " " + _form] = _f * _c

FREQUENCY: dict[str, float] = {"Hz": 1.0, "kHz": 1e3, "MHz": 1e6, "mHz": 1e-3}

DENSITY: dict[str, float] = {}
for _v, _f in VOLTAGE.items():
    for _root in ("/sqrt(Hz)", "/rtHz", "/√Hz"):
        DENSITY[_v + _root] = _f

_DEG = math.pi / 180.0
_ARCSEC = _DEG / 3600.0

#: angular rate; "dph" is the gyro trade's degrees per hour
RATE: dict[str, float] = {
    "rad/s": 1.0,
    "mrad/s": 1e-3,
    "deg/s": _DEG,
    "°/s": _DEG,
    "deg/h": _DEG / 3600.0,
    "°/h": _DEG / 3600.0,
    "deg/hr": _DEG / 3600.0,
    "dph": _DEG / 3600.0,
    "arcsec/s": _ARCSEC,
    "arcsec/h": _ARCSEC / 3600.0,
}
_with_micro(RATE, "rad/s", 1e-6)

#: angle noise density: every angle unit over sqrt(Hz)
ANGLE_DENSITY: dict[str, float] = {}
for _a, _f in ANGLE.items():
    for _root in ("/sqrt(Hz)", "/rtHz", "/√Hz"):
        ANGLE_DENSITY[_a + _root] = _f

#: angle random walk N (IEEE Std 952: white rate noise, sigma_Omega(tau) = N / sqrt(tau)):
#: an angle over the root of a time; SI rad/sqrt(s). 1 deg/sqrt(h) = (pi/180) / 60 rad/sqrt(s).
ARW: dict[str, float] = {}
for _a, _f in ANGLE.items():
    for _t, _sec in (("s", 1.0), ("h", 3600.0), ("hr", 3600.0)):
        for _root in (f"/sqrt({_t})", f"/√{_t}", f"/rt({_t})", f"/rt{_t}"):
            ARW[_a + _root] = _f / math.sqrt(_sec)

#: rate noise density (a white rate noise's root PSD, the datasheet convention
#: 1 deg/h/sqrt(Hz) = 1/60 deg/sqrt(h)): every rate unit over sqrt(Hz); SI rad/s/sqrt(Hz)
RATE_DENSITY: dict[str, float] = {}
for _r, _f in RATE.items():
    for _root in ("/sqrt(Hz)", "/rtHz", "/√Hz"):
        RATE_DENSITY[_r + _root] = _f

LEVEL: dict[str, float] = {"dB": 1.0, "dBFS": 1.0}

TIME: dict[str, float] = {"s": 1.0, "ms": 1e-3, "ns": 1e-9, "ps": 1e-12, "min": 60.0, "h": 3600.0}
_with_micro(TIME, "s", 1e-6)

#: an ADC's noise spectral density against a full-scale sine, per hertz
LEVEL_DENSITY: dict[str, float] = {"dBFS/Hz": 1.0, "dB/Hz": 1.0}

#: a dimensionless ratio (gain mismatch, quadrature)
RATIO: dict[str, float] = {"%": 1e-2, "ppm": 1e-6, "ppb": 1e-9}

#: in LSB of the ADC's own resolution (transition noise)
LSB: dict[str, float] = {"LSB": 1.0, "LSB rms": 1.0, "LSBrms": 1.0}

#: kind name -> (unit table, SI unit name, example)
KINDS: dict[str, tuple[dict[str, float], str, str]] = {
    "angle": (ANGLE, "rad", "0.01 deg"),
    "voltage": (VOLTAGE, "V", "200 mV"),
    "amplitude": (AMPLITUDE, "V", "200 mV"),
    "frequency": (FREQUENCY, "Hz", "100 Hz"),
    "density": (DENSITY, "V/sqrt(Hz)", "5 nV/sqrt(Hz)"),
    "rate": (RATE, "rad/s", "112.5 deg/h"),
    "angle_density": (ANGLE_DENSITY, "rad/sqrt(Hz)", "0.001 deg/sqrt(Hz)"),
    "arw": (ARW, "rad/sqrt(s)", "0.005 deg/sqrt(h)"),
    "rate_density": (RATE_DENSITY, "rad/s/sqrt(Hz)", "0.3 deg/h/sqrt(Hz)"),
    "level": (LEVEL, "dB", "-100 dB"),
    "time": (TIME, "s", "1 s"),
    "level_density": (LEVEL_DENSITY, "dBFS/Hz", "-150 dBFS/Hz"),
    "lsb": (LSB, "LSB", "0.5 LSB"),
    "ratio": (RATIO, "", "150 ppm"),
}

# The short list shown in error messages (aliases such as µ or rtHz are accepted too).
_SHOWN = {
    "angle": "rad, mrad, urad, deg (degree, °), arcmin (′), arcsec (″)",
    "voltage": "V, mV, uV, nV",
    "amplitude": "V, mV, uV, nV as the peak; Vpk, Vrms, Vpp, mVrms, ... (rms x sqrt(2), peak-to-peak / 2)",
    "frequency": "Hz, kHz, MHz",
    "density": "V/sqrt(Hz), mV/sqrt(Hz), uV/sqrt(Hz), nV/sqrt(Hz)",
    "rate": "rad/s, mrad/s, urad/s, deg/s, deg/h, arcsec/s, arcsec/h",
    "angle_density": "rad/sqrt(Hz), mrad/sqrt(Hz), urad/sqrt(Hz), deg/sqrt(Hz), arcmin/sqrt(Hz), "
                     "arcsec/sqrt(Hz)",
    "arw": "deg/sqrt(h), arcsec/sqrt(h), arcmin/sqrt(h), rad/sqrt(s), mrad/sqrt(s), urad/sqrt(s), deg/sqrt(s) "
           "(also deg/√h, deg/rt(h))",
    "rate_density": "rad/s/sqrt(Hz), deg/s/sqrt(Hz), deg/h/sqrt(Hz), arcsec/h/sqrt(Hz), arcsec/s/sqrt(Hz)",
    "level": "dB",
    "time": "s, ms, us, ns, min, h",
    "level_density": "dBFS/Hz",
    "lsb": "LSB",
    "ratio": "ppm, %, ppb, or a bare number",
}

_NUMBER = r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
_QUANTITY = re.compile(rf"^\s*({_NUMBER})\s*(.*?)\s*$")


def _ascii_hint(text: str) -> str:
    """``"only the ASCII digits 0-9 make a number; "`` when ``text`` has other digits
    (full-width, Arabic-Indic, ...: Python's float() takes them, gyrocalc does not)."""
    if any(c.isdigit() and not c.isascii() for c in text):
        return "only the ASCII digits 0-9 make a number; "
    return ""


def _describe(value: object) -> str:
    return repr(value) if isinstance(value, str) else str(value)


#: how a kind is named in messages, where its key is not plain words
_NAMES = {"arw": "angle random walk", "rate_density": "rate noise density"}


def expected_text(kind: str) -> str:
    """The "expected ..." part of an error message for a quantity of ``kind``."""
    _, _, example = KINDS[kind]
    name = _NAMES.get(kind, kind)
    article = "an" if name[0] in "aeiou" else "a"
    return f"expected {article} {name} such as '{example}' (units: {_SHOWN[kind]})"


#: where peak, rms and peak-to-peak voltages are accepted (a plain voltage refuses them)
AMPLITUDE_KEYS = "amplitude.min, amplitude.max, --amplitude, --u1, --u2"


def _unit_kind(unit: str) -> str | None:
    for name, (table, _, _) in KINDS.items():
        if unit in table:
            return name
    return None


def parse_quantity(value: object, kind: str) -> float:
    """Parse a quantity of ``kind`` into its SI value.

    Parameters
    ----------
    value : str or float or int
        ``"200 mV"``, ``"-100 dB"``, ``"36 arcsec"``, ``"112.5 deg/h"``, or a bare
        number in the SI unit of ``kind`` (rad, V, Hz, V/sqrt(Hz), rad/s, rad/sqrt(Hz),
        dB).
    kind : str
        One of :data:`KINDS`: 'angle', 'voltage', 'amplitude', 'frequency', 'density',
        'rate', 'angle_density', 'arw' (angle random walk), 'rate_density', 'level', 'time', 'level_density', 'lsb', 'ratio'.
        'amplitude' is a carrier's envelope amplitude: a plain voltage is its peak, and
        ``Vpk``, ``Vrms`` (x sqrt(2)) and ``Vpp`` (/ 2) are accepted too; a plain
        'voltage' (noise, offsets, full scale) refuses those suffixes.

    Returns
    -------
    float
        The value in SI units. [rad], [V] (an amplitude's peak), [Hz], [V/sqrt(Hz)],
        [rad/s], [rad/sqrt(Hz)] or [dB]

    Raises
    ------
    UnitError
        On a malformed string, an unknown unit, a unit of another kind, a boolean or
        a NaN or infinite value.
    """
    if kind not in KINDS:  # a programming error, before any check of the value
        raise KeyError(kind)
    if isinstance(value, bool) or value is None:
        raise UnitError(f"{expected_text(kind)}, got {_describe(value)}")
    if isinstance(value, (int, float)):
        number, factor = _plain_number(value), 1.0
    elif isinstance(value, str):
        number, factor = _number_and_unit(value, kind)
    else:
        raise UnitError(f"{expected_text(kind)}, got {type(value).__name__} {_describe(value)}")
    _check_finite(number, value)
    return _in_float_range(number, number * factor, value)


def _plain_number(value: int | float) -> float:
    """A bare number (already in SI units) as a float; refused beyond the float range."""
    try:
        return float(value)
    except OverflowError:
        raise UnitError(f"is beyond the float range (about 1.8e308), got {str(value)[:12]}...") from None


def _number_and_unit(value: str, kind: str) -> tuple[float, float]:
    """The number written in ``value`` and the SI factor of its unit (1 for none).

    Raises :class:`UnitError` for a spelled-out NaN or infinity or a malformed string.
    """
    text = value.strip()
    if text.lower() in {"nan", "inf", "+inf", "-inf", "infinity", "-infinity"}:
        raise UnitError(f"must be finite, got {_describe(value)}")
    m = _QUANTITY.match(text)
    if not m:
        raise UnitError(f"{_ascii_hint(text)}{expected_text(kind)}, got {_describe(value)}")
    number = float(m.group(1))
    unit = m.group(2)
    if unit == "":
        return number, 1.0
    return number, _unit_factor(unit, kind, value)


def _unit_factor(unit: str, kind: str, value: str) -> float:
    """The SI factor of ``unit`` for a quantity of ``kind``.

    Raises :class:`UnitError` for an amplitude form on a plain voltage, a unit of
    another kind, or an unknown unit, with the units that are accepted.
    """
    table, _, _ = KINDS[kind]
    if unit in table:
        return table[unit]
    other = _unit_kind(unit)
    if kind == "voltage" and other == "amplitude":
        raise UnitError(f"{unit!r} (an rms, peak or peak-to-peak value) is accepted only for the carrier's "
                        f"amplitudes ({AMPLITUDE_KEYS}); here write a plain voltage such as '200 mV' "
                        f"(units: {_SHOWN['voltage']}), got {_describe(value)}")
    if other is not None:
        raise UnitError(
            f"{unit!r} is a unit of {_NAMES.get(other, other)}, {expected_text(kind)}, got {_describe(value)}"
        )
    raise UnitError(f"unknown unit {unit!r}, {expected_text(kind)}, got {_describe(value)}")


def _check_finite(number: float, value: object) -> None:
    """Refuse a NaN or infinite ``number`` (the one written in ``value``)."""
    if not math.isfinite(number):
        if isinstance(value, str) and "inf" not in value.lower():
            raise UnitError(f"is beyond the float range (about 1.8e308), got {_describe(value)}")
        raise UnitError(f"must be finite, got {_describe(value)}")


#: levels in dB beyond this are amplitude ratios of 10^50 or 10^-50: no noise floor or
#: margin, and 10^(x/20) and its square stay well inside the float range
MAX_LEVEL_DB = 1000.0


def check_level_db(x: float, value: object) -> float:
    """A level [dB] within +-:data:`MAX_LEVEL_DB`."""
    if not -MAX_LEVEL_DB <= x <= MAX_LEVEL_DB:
        raise UnitError(f"must be within +-{MAX_LEVEL_DB:g} dB (an amplitude ratio of 10^{MAX_LEVEL_DB / 20:g}), "
                        f"got {_describe(value)}")
    return x


def _in_float_range(number: float, x: float, value: object) -> float:
    """``x`` (the SI value of ``value``), refused when it overflowed, underflowed or is subnormal."""
    if not math.isfinite(x):
        raise UnitError(f"is beyond the float range (about 1.8e308) in SI units, got {_describe(value)}")
    written = str(value).split("e")[0].split("E")[0] if isinstance(value, str) else ""
    if x == 0.0 and (number != 0.0 or re.search(r"[1-9]", written)):
        raise UnitError(f"underflows to 0 (below the smallest float, about 5e-324), got {_describe(value)}")
    if x != 0.0 and abs(x) < sys.float_info.min:
        raise UnitError(f"is subnormal (below 2.2e-308, the smallest normal float), got {_describe(value)}")
    return x


@dataclass(frozen=True)
class Level:
    """The statistical level at which an angle-error target is stated.

    Attributes
    ----------
    k : float
        Coverage factor: the target is ``k`` standard deviations. [-]
    coverage : float or None
        Two-sided coverage probability when the level was given as one, else None. [-]
    text : str
        The level as written, normalised (``"1 sigma"``, ``"0.9973"``).
    """

    k: float
    coverage: float | None
    text: str


_SIGMA = re.compile(rf"^\s*({_NUMBER})\s*(?:sigma|σ|s)\s*$", re.IGNORECASE)


def parse_level(value: object) -> Level:
    """Parse a target level: ``"1 sigma"``, ``"3 sigma"`` or a coverage probability.

    A coverage probability p in (0, 1) is converted to a coverage factor with the
    normal quantile, k = Phi^-1((1 + p) / 2) (two-sided), so 0.9973 gives k = 3.0.

    Parameters
    ----------
    value : str or float
        ``"k sigma"`` with k > 0, or a probability in (0, 1).

    Returns
    -------
    Level
    """
    if isinstance(value, bool) or value is None:
        raise UnitError(f"expected 'k sigma' (e.g. '3 sigma') or a coverage probability in (0, 1), got {value}")
    if isinstance(value, str):
        m = _SIGMA.match(value)
        if m:
            return _sigma_level(float(m.group(1)), value)
        p = _probability_text(value)
    elif isinstance(value, (int, float)):
        p = _probability_number(value)
    else:
        raise UnitError(f"expected 'k sigma' or a coverage probability in (0, 1), got {value!r}")
    return _coverage_level(p, value)


def _sigma_level(k: float, value: str) -> Level:
    """The level ``k`` sigma [-] written as ``value``; ``k`` must be positive and finite."""
    if not (math.isfinite(k) and k > 0):
        raise UnitError(f"the number of sigmas must be positive, got {value!r}")
    return Level(k=k, coverage=None, text=f"{k:g} sigma")


def _probability_text(value: str) -> float:
    """The coverage probability written as the plain number ``value`` (ASCII digits only). [-]"""
    try:
        if not re.fullmatch(rf"\s*{_NUMBER}\s*", value):  # float() also takes non-ASCII digits and 'inf'
            raise ValueError(value)
        return float(value)
    except ValueError:
        raise UnitError(
            f"{_ascii_hint(value)}expected 'k sigma' (e.g. '3 sigma') or a coverage probability in (0, 1), "
            f"got {value!r}"
        ) from None


def _probability_number(value: int | float) -> float:
    """The coverage probability given as a number, as a float. [-]"""
    try:
        return float(value)
    except OverflowError:
        raise UnitError(f"a coverage probability must be in (0, 1), got {str(value)[:12]}... "
                        "(beyond the float range)") from None


def _coverage_level(p: float, value: object) -> Level:
    """The level of the two-sided coverage probability ``p`` in (0, 1): k = Phi^-1((1 + p) / 2). [-]"""
    if not (math.isfinite(p) and 0.0 < p < 1.0):
        raise UnitError(f"a coverage probability must be in (0, 1), got {value!r}")
    from statistics import NormalDist  # only here: the statistics module is slow to import

    k = NormalDist().inv_cdf(0.5 + 0.5 * p)
    if not k >= 1e-6:  # p below ~8e-7: the target would be a vanishing fraction of sigma
        raise UnitError(f"a coverage probability this small means nothing as a target, got {value!r}")
    return Level(k=k, coverage=p, text=f"{p:g}")


def parse_amplitude_range(text: str) -> tuple[float, float]:
    """Parse ``"50 mV..2 V"`` (or ``"35 mVrms..1.4 Vrms"``) into (min, max) peak volts. [V]"""
    if not isinstance(text, str) or ".." not in text:
        raise UnitError(f"expected a range such as '50 mV..2 V', got {text!r}")
    lo, hi = text.split("..", 1)
    return parse_quantity(lo, "amplitude"), parse_quantity(hi, "amplitude")


_PREFIXES = [(1e9, "G"), (1e6, "M"), (1e3, "k"), (1.0, ""), (1e-3, "m"), (1e-6, "µ"), (1e-9, "n"),
             (1e-12, "p")]

#: below this magnitude (in the SI unit, relative to unity) a formatted value is numerically
#: zero and prints as 0: no double-precision result of gyrocalc is meaningful this small
ZERO_BELOW = 1e-15


def format_quantity(x: float, unit: str, digits: int = 4) -> str:
    """Format an SI value with an engineering prefix: ``format_quantity(2e-4, 'V') -> '200 µV'``.

    Prefixes run from p to G: smaller values stay in p (``0.05 pV``), and below
    :data:`ZERO_BELOW` of unity the value is numerically zero and prints as ``0 V``.
    """
    if x is None or not math.isfinite(x):
        return "—"
    ax = abs(x)
    if ax < ZERO_BELOW:
        return f"0 {unit}"
    for scale, prefix in _PREFIXES:
        if ax >= scale * 0.9995:
            return f"{x / scale:.{digits}g} {prefix}{unit}"
    scale, prefix = _PREFIXES[-1]
    return f"{x / scale:.{digits}g} {prefix}{unit}"


def format_angle(x: float, digits: int = 4) -> str:
    """Format an angle [rad] in the most readable of deg, arcsec and µrad.

    deg from 0.1 deg, arcsec down to 0.01 arcsec, µrad below; ``0`` for
    |x| < :data:`ZERO_BELOW` rad (numerically zero).
    """
    if x is None or not math.isfinite(x):
        return "—"
    if abs(x) < ZERO_BELOW:
        return "0"
    deg = math.degrees(x)
    if abs(deg) >= 0.1:
        return f"{deg:.{digits}g} deg"
    if abs(deg) * 3600 >= 0.01:
        return f"{deg * 3600:.{digits}g} arcsec"
    return f"{x * 1e6:.{digits}g} µrad"
