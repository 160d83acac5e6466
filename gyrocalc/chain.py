"""Moved to gyrocalc.stages: the timing to :mod:`gyrocalc.stages.demodulator`, the noise
conversions to :mod:`gyrocalc.stages.front_end` and :mod:`gyrocalc.stages.converter`."""

from .stages.converter import (  # noqa: F401
    adc_noise_from_density,
    adc_noise_from_snr,
    nsd_of_noise,
    snr_of_noise,
)
from .stages.demodulator import (  # noqa: F401
    SCHEMES,
    ChainError,
    Timing,
    crest_phases,
    noise_gain,
    resolve_timing,
    scheme_phases,
    sine_phases,
)
from .stages.front_end import sample_noise_from_density  # noqa: F401
