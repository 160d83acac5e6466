"""The front end: gain, analog noise and its correlation (spec section ``front_end``).

The front end amplifies the pick-offs by its gain G (the simulator works at the ADC
input, after G) and adds Gaussian analog noise, white in time, of standard deviation
``s`` on channel 1 and ``c s`` on channel 2, correlated ``r`` between the channels at the
same instant (the spec's top-level ``correlation`` and ``channel_noise_ratio``).

Analytic face: the per-sample noise of a white density limited to the Nyquist band
(:func:`sample_noise_from_density`); the per-estimate to per-sample conversion is the
demodulator's noise gain (:meth:`gyrocalc.stages.demodulator.Demodulator.sample_noise`).

Sample by sample (:meth:`FrontEnd.apply`): the correlated analog noise, plus the sensor's
carriers; with systematics, the channel-1 gain mismatch and the coherent and DC offsets
(:class:`AnalogInput`), which the converter samples at its own instants.

Pure and numpy-only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .sensor import Wave

__all__ = ["SECTION", "sample_noise_from_density", "AnalogInput", "Terms", "FrontEnd"]

#: the spec section this stage reads
SECTION = "front_end"


def sample_noise_from_density(density_v, sample_rate_hz):
    """Per-sample noise of a white density limited to the Nyquist band: e sqrt(f_s / 2). [V rms]"""
    return np.asarray(density_v, dtype=float) * np.sqrt(0.5 * np.asarray(sample_rate_hz, dtype=float))


@dataclass(frozen=True)
class AnalogInput:
    """One channel's noiseless input to the converter: ``gain * wave + offsets``.

    Attributes
    ----------
    wave : Wave
        The sensor's standing waves on this channel (for a batch of points).
    gain : float
        The channel's gain relative to channel 2's (``1 + epsilon`` on channel 1) [-].
    coherent_lsb : numpy.ndarray
        The coherent offset ``o_i c_k`` in LSB units, shape (M,) [LSB].
    dc_lsb : float
        The DC offset ``d_i`` in LSB units [LSB].
    """

    wave: Wave
    gain: float
    coherent_lsb: np.ndarray
    dc_lsb: float

    def sampled(self, cos_lsb, sin_lsb):
        """The input at instants of ``cos theta / LSB``, ``sin theta / LSB``, shape (points, M) [LSB]."""
        return self.gain * self.wave.at(cos_lsb, sin_lsb) + self.coherent_lsb + self.dc_lsb

    def offset(self):
        """The offsets alone, ``o_i c_k + d_i``, shape (M,) [LSB]."""
        return self.coherent_lsb + self.dc_lsb


@dataclass(frozen=True)
class Terms:
    """The front end's systematic terms, in LSB units.

    Attributes
    ----------
    gain_mismatch : float
        epsilon: channel 1's gain over channel 2's, minus 1 [-].
    coherent_lsb : (numpy.ndarray, numpy.ndarray)
        ``o_i c_k / LSB`` of both channels, shape (M,) each [LSB].
    dc_lsb : (float, float)
        ``d_i / LSB`` of both channels [LSB].
    """

    gain_mismatch: float
    coherent_lsb: tuple
    dc_lsb: tuple


@dataclass(frozen=True)
class FrontEnd:
    """The front end's resolved parameters for the simulator.

    Attributes
    ----------
    sample_noise_v : (float, float)
        The per-sample analog noise of channel 1 and channel 2 [V rms].
    correlation : float
        r between the channels' noises at the same instant, ``|r| < 1`` [-].
    lsb_v : float
        The unit of the samples (the converter's LSB) [V].
    terms : Terms or None
        Gain mismatch and offsets; None without systematics.
    """

    section: ClassVar[str] = SECTION
    sample_noise_v: tuple
    correlation: float
    lsb_v: float
    terms: Terms | None = None

    @property
    def noise_lsb(self):
        """``(s1, c21, c22)`` [LSB]: channel 1's noise, and channel 2's as ``c21 z1 + c22 z2``
        (the Cholesky factor of the correlation) for independent unit normals z."""
        sn1, sn2 = self.sample_noise_v
        r = self.correlation
        return sn1 / self.lsb_v, sn2 * r / self.lsb_v, sn2 * math.sqrt(1.0 - r * r) / self.lsb_v

    def apply(self, samples, rng) -> None:
        """The analog samples: correlated noise (channel-1 then channel-2 normals) [LSB].

        Without systematics the sensor's carriers are added here; with them the noiseless
        inputs (:class:`AnalogInput`) go to the converter in ``samples.inputs``.
        """
        n11, n21, n22 = self.noise_lsb
        z1, z2 = samples.z1, samples.z2
        rng.standard_normal(out=z1)
        rng.standard_normal(out=z2)
        # analog noise in LSB units, correlated r between channels
        z2 *= n22
        np.multiply(z1, n21, out=samples.w)
        z2 += samples.w
        z1 *= n11
        if self.terms is None:
            z1 += samples.carriers[0][:, None, :]
            z2 += samples.carriers[1][:, None, :]
            return
        t = self.terms
        w1, w2 = samples.waves
        samples.inputs = (AnalogInput(w1, 1.0 + t.gain_mismatch, t.coherent_lsb[0], t.dc_lsb[0]),
                          AnalogInput(w2, 1.0, t.coherent_lsb[1], t.dc_lsb[1]))
