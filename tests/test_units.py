import math

import pytest

from gyrocalc.errors import UnitError
from gyrocalc.units import format_quantity, parse_amplitude_range, parse_level, parse_quantity


@pytest.mark.parametrize(
    "text, kind, si",
    [
        ("0.01 deg", "angle", 0.01 * math.pi / 180),
        ("36 arcsec", "angle", 36 / 3600 * math.pi / 180),  # = 0.01 deg
        ("0.6 arcmin", "angle", 0.01 * math.pi / 180),     # = 0.01 deg
        ("5 urad", "angle", 5e-6),
        ("5 µrad", "angle", 5e-6),
        ("2 mrad", "angle", 2e-3),
        (0.25, "angle", 0.25),                             # bare number: rad
        ("200 mV", "voltage", 0.2),
        ("200mV", "voltage", 0.2),
        ("3 uV", "voltage", 3e-6),
        ("7 nV", "voltage", 7e-9),
        ("2", "voltage", 2.0),
        ("5 nV/sqrt(Hz)", "density", 5e-9),
        ("5 nV/rtHz", "density", 5e-9),
        ("100 Hz", "frequency", 100.0),
        ("1.5 kHz", "frequency", 1500.0),
        ("-100 dB", "level", -100.0),
        ("-100 dBFS", "level", -100.0),
        (-90, "level", -90.0),
        ("1e-3 V", "voltage", 1e-3),
        # rates: 112.5 deg/h = 112.5 / 3600 deg/s = 0.03125 deg/s = 5.45415e-4 rad/s
        ("112.5 deg/h", "rate", 0.03125 * math.pi / 180),
        ("112.5 °/h", "rate", 0.03125 * math.pi / 180),
        ("112.5 deg/hr", "rate", 0.03125 * math.pi / 180),
        ("112.5 dph", "rate", 0.03125 * math.pi / 180),
        ("0.03125 deg/s", "rate", 0.03125 * math.pi / 180),
        ("0.03125 °/s", "rate", 0.03125 * math.pi / 180),
        ("112.5 arcsec/s", "rate", 0.03125 * math.pi / 180),  # 112.5 arcsec = 0.03125 deg
        ("405000 arcsec/h", "rate", 0.03125 * math.pi / 180),  # 112.5 * 3600 arcsec/h
        ("2 mrad/s", "rate", 2e-3),
        ("2 urad/s", "rate", 2e-6),
        ("2 µrad/s", "rate", 2e-6),
        ("2 μrad/s", "rate", 2e-6),                          # Greek mu, not the micro sign
        (0.5, "rate", 0.5),                                  # bare number: rad/s
        # angle densities
        ("0.001 deg/sqrt(Hz)", "angle_density", 0.001 * math.pi / 180),
        ("0.001 deg/rtHz", "angle_density", 0.001 * math.pi / 180),
        ("0.001 °/√Hz", "angle_density", 0.001 * math.pi / 180),
        ("3.6 arcsec/sqrt(Hz)", "angle_density", 0.001 * math.pi / 180),  # 3.6 arcsec = 0.001 deg
        ("0.06 arcmin/rtHz", "angle_density", 0.001 * math.pi / 180),    # 0.06 arcmin = 0.001 deg
        ("5 urad/sqrt(Hz)", "angle_density", 5e-6),
        ("5 µrad/√Hz", "angle_density", 5e-6),
        ("5 mrad/rtHz", "angle_density", 5e-3),
        ("5 rad/sqrt(Hz)", "angle_density", 5.0),
        (2e-4, "angle_density", 2e-4),                       # bare number: rad/sqrt(Hz)
    ],
)
def test_parse_quantity(text, kind, si):
    assert parse_quantity(text, kind) == pytest.approx(si, rel=1e-15)


def test_unknown_unit_lists_the_accepted_ones():
    with pytest.raises(UnitError, match=r"unknown unit 'furlong'.*units: V, mV, uV, nV.*got '3 furlong'"):
        parse_quantity("3 furlong", "voltage")


def test_unit_of_the_wrong_kind_says_which_kind():
    with pytest.raises(UnitError, match=r"'deg' is a unit of angle, expected a voltage"):
        parse_quantity("3 deg", "voltage")


@pytest.mark.parametrize(
    "text, kind, message",
    [
        ("3 deg", "rate", r"'deg' is a unit of angle, expected a rate such as '112\.5 deg/h' "
                          r"\(units: rad/s, mrad/s, urad/s, deg/s, deg/h, arcsec/s, arcsec/h\), got '3 deg'"),
        ("3 deg/h", "angle", r"'deg/h' is a unit of rate, expected an angle"),
        ("3 deg/sqrt(Hz)", "rate", r"'deg/sqrt\(Hz\)' is a unit of angle_density, expected a rate"),
        ("3 nV/sqrt(Hz)", "angle_density",
         r"'nV/sqrt\(Hz\)' is a unit of density, expected an angle_density such as '0\.001 deg/sqrt\(Hz\)' "
         r"\(units: rad/sqrt\(Hz\), mrad/sqrt\(Hz\), urad/sqrt\(Hz\), deg/sqrt\(Hz\), arcmin/sqrt\(Hz\), "
         r"arcsec/sqrt\(Hz\)\), got '3 nV/sqrt\(Hz\)'"),
        ("3 deg/min", "rate", r"unknown unit 'deg/min', expected a rate .*units: rad/s.*got '3 deg/min'"),
        ("3 deg/s/rtHz", "angle_density", r"'deg/s/rtHz' is a unit of rate noise density, expected an angle_density .*units: rad/sqrt"),
        ("3 DEG/H", "rate", r"unknown unit 'DEG/H'"),  # strict: units are case-sensitive
    ],
)
def test_rate_and_angle_density_errors_list_the_units(text, kind, message):
    with pytest.raises(UnitError, match=message):
        parse_quantity(text, kind)


@pytest.mark.parametrize("kind", ["rate", "angle_density"])
@pytest.mark.parametrize("bad", ["nan", "inf", float("nan"), True, None, "abc", "", "deg/h"])
def test_rate_and_angle_density_reject_non_finite_and_malformed(bad, kind):
    with pytest.raises(UnitError):
        parse_quantity(bad, kind)


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", float("nan"), float("inf"), True, None, "abc", "", [1]])
def test_rejects_non_finite_and_malformed(bad):
    with pytest.raises(UnitError):
        parse_quantity(bad, "voltage")


def test_levels():
    assert parse_level("1 sigma").k == 1.0
    assert parse_level("3 sigma").k == 3.0
    assert parse_level("2.5σ").k == 2.5
    # Two-sided normal coverage of +-3 sigma is 0.99730020 (erf(3/sqrt 2), tables), so
    # 0.9973 is k = 2.99998 (Phi^-1(0.99865) from the tables: 2.99998).
    lv = parse_level(0.9973)
    assert lv.coverage == 0.9973
    assert lv.k == pytest.approx(2.999977, abs=2e-6)
    # 0.95 -> 1.959964 (the textbook 1.96)
    assert parse_level("0.95").k == pytest.approx(1.959964, abs=1e-6)


@pytest.mark.parametrize("bad", [0, 1, 1.5, -0.2, "0 sigma", "-1 sigma", "many sigma", True])
def test_bad_levels(bad):
    with pytest.raises(UnitError):
        parse_level(bad)


def test_amplitude_range():
    assert parse_amplitude_range("50 mV..2 V") == (pytest.approx(0.05), 2.0)
    with pytest.raises(UnitError, match="range such as"):
        parse_amplitude_range("50 mV")


def test_format_quantity():
    assert format_quantity(2e-4, "V") == "200 µV"
    assert format_quantity(2.5, "V") == "2.5 V"
    assert format_quantity(3.1865e-5, "V") == "31.86 µV" or format_quantity(3.1865e-5, "V") == "31.87 µV"
