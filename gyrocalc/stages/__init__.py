"""The read-out chain, one module per link, in the order the data flows.

    sensor -> front end -> converter -> demodulator -> estimator

:data:`CHAIN` lists the stage modules in that order. Each shares one small face:

``SECTION``
    The spec section the stage reads (``sensor``, ``front_end``, ``adc``, ``readout``,
    ``target``), named in the module's docstring.
a frozen dataclass of the stage's resolved parameters
    :class:`~gyrocalc.stages.sensor.Sensor`, :class:`~gyrocalc.stages.front_end.FrontEnd`,
    :class:`~gyrocalc.stages.converter.Converter`,
    :class:`~gyrocalc.stages.demodulator.Demodulator`,
    :class:`~gyrocalc.stages.estimator.Estimator`, each with ``section`` = ``SECTION``.
its analytic contribution
    Plain vectorised functions of the stage's figures, what the budget adds up: the
    per-sample noise of a density (front end), the LSB, the quantisation noise and the
    converter's own noise from its datasheet figures (converter), the sample phases, the
    noise gain and the timing (demodulator), the angle's error model (estimator, in
    :mod:`gyrocalc.errormodel`).
its sample-by-sample behaviour
    ``record.apply(samples, rng)``: acts in place on one batch's
    :class:`~gyrocalc.stages._samples.Samples` (in the converter's LSB units), reading
    what the stages before it left there and drawing its normals from ``rng`` in the
    chain's order. :func:`gyrocalc.readout.simulate_readout` composes the stages, the
    records' ``apply`` in :data:`CHAIN` order, batch by batch.

The systematic terms act in the stage they belong to: the quadrature wave in the sensor,
the gain mismatch and the offsets in the front end, the skew, the aperture jitter and the
INL in the converter's sampling; their first-order angle errors are the units of
:mod:`gyrocalc.contributors` (each with ``error()`` and ``inverse()``).

Pure and numpy-only.
"""

from __future__ import annotations

from . import converter, demodulator, estimator, front_end, sensor

__all__ = ["CHAIN", "sensor", "front_end", "converter", "demodulator", "estimator"]

#: the stage modules in the order the data flows through them
CHAIN = (sensor, front_end, converter, demodulator, estimator)
