"""The converter: the ADC that samples both channels (spec section ``adc``).

Analytic face: the step (:func:`lsb`), the ideal quantiser's SNR (:func:`ideal_snr_db`),
the quantisation noise of one estimate (:func:`quantisation_noise`), the converter's own
per-sample noise from whichever datasheet figure is given (SNR, NSD, volts, LSB:
:func:`adc_sample_noise`, :func:`adc_noise_from_snr`, :func:`adc_noise_from_density`)
and back (:func:`snr_of_noise`, :func:`nsd_of_noise`).

Sample by sample (:meth:`Converter.apply`): the converter's own Gaussian noise, the
analog input sampled at the converter's instants (:class:`SampleInstants`: skew, aperture
jitter, the sampled phases; only with systematics), the cubic INL, the real mid-tread
quantiser (round half to even) and its clipping. The samples are held in LSB units.

Pure and numpy-only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

__all__ = [
    "SECTION",
    "lsb",
    "ideal_snr_db",
    "quantisation_noise",
    "adc_sample_noise",
    "adc_noise_from_snr",
    "adc_noise_from_density",
    "snr_of_noise",
    "nsd_of_noise",
    "SampleInstants",
    "Converter",
]

#: the spec section this stage reads
SECTION = "adc"


# ---------------------------------------------------------------------------------------
# Analytic face: step, quantisation noise, datasheet figures


def lsb(bits, full_scale_v, enob_loss=0.0):
    """Step of an N-bit bipolar ADC spanning -FS..+FS: 2 FS / 2^(N - enob_loss). [V]"""
    bits = np.asarray(bits, dtype=float)
    return 2.0 * np.asarray(full_scale_v, dtype=float) / np.exp2(bits - enob_loss)


def ideal_snr_db(bits):
    """SNR of an ideal quantiser of ``bits`` bits for a full-scale sine, 6.02 N + 1.76,
    the datasheet rule (exactly 20 log10(2^N sqrt(3/2)), 0.01 dB more at 15 bits). [dB]"""
    return 6.02 * bits + 1.76


def quantisation_noise(bits, full_scale_v, enob_loss=0.0, samples_per_estimate=1):
    """Quantisation noise of one envelope estimate, LSB / sqrt(12) / sqrt(M). [V rms]

    Valid when the analog noise dithers the quantiser (n >~ LSB/2); below that the error
    is a deterministic function of the input (see ``gyrocalc simulate``).
    """
    return lsb(bits, full_scale_v, enob_loss) / np.sqrt(12.0 * np.asarray(samples_per_estimate, dtype=float))


def adc_sample_noise(bits, full_scale_v, enob_loss, *, adc_noise_v=0.0, adc_noise_lsb=0.0, adc_snr_db=np.nan):
    """The ADC's own per-sample noise at a resolution, from whichever datasheet figure is given.

    NaN where a datasheet SNR is better than the ideal quantiser of ``bits`` allows (an
    ADC of that resolution cannot have it). [V rms]
    """
    step = lsb(bits, full_scale_v, enob_loss)
    fixed = np.sqrt(np.asarray(adc_noise_v, dtype=float) ** 2 + (np.asarray(adc_noise_lsb, dtype=float) * step) ** 2)
    snr = np.asarray(adc_snr_db, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(snr), adc_noise_from_snr(np.where(np.isfinite(snr), snr, 0.0),
                                                              full_scale_v, step), fixed)


def adc_noise_from_snr(snr_db, full_scale_v, lsb_v):
    """The ADC's own per-sample noise from its datasheet SNR (dBFS, full-scale sine).

    The SNR counts every noise, quantisation included: the total is
    ``(FS / sqrt 2) 10^(-SNR/20)`` and the ADC's own part what is left after
    ``LSB^2 / 12``; NaN where the SNR is better than the ideal quantiser's (that many
    bits cannot have it). [V rms]
    """
    total = np.asarray(full_scale_v, dtype=float) / math.sqrt(2.0) * 10.0 ** (-np.asarray(snr_db, dtype=float) / 20.0)
    rest = total * total - np.asarray(lsb_v, dtype=float) ** 2 / 12.0
    with np.errstate(invalid="ignore"):
        return np.where(rest >= 0, np.sqrt(np.maximum(rest, 0.0)), np.nan)


def adc_noise_from_density(nsd_dbfs_hz, full_scale_v, sample_rate_hz):
    """The ADC's per-sample noise from its noise spectral density (dBFS/Hz, full-scale sine).

    ``(FS / sqrt 2) 10^(NSD/20) sqrt(f_s / 2)``: the density against the full-scale
    sine's rms, over the Nyquist band. [V rms]
    """
    return (np.asarray(full_scale_v, dtype=float) / math.sqrt(2.0)
            * 10.0 ** (np.asarray(nsd_dbfs_hz, dtype=float) / 20.0) * np.sqrt(0.5 * np.asarray(sample_rate_hz, float)))


def snr_of_noise(noise_v, lsb_v, full_scale_v):
    """SNR (dBFS, full-scale sine) of an ADC with per-sample noise ``noise_v`` and step ``lsb_v``. [dB]"""
    total = np.sqrt(np.asarray(noise_v, dtype=float) ** 2 + np.asarray(lsb_v, dtype=float) ** 2 / 12.0)
    return 20.0 * np.log10(np.asarray(full_scale_v, dtype=float) / math.sqrt(2.0) / total)


def nsd_of_noise(noise_v, full_scale_v, sample_rate_hz):
    """Noise spectral density (dBFS/Hz, full-scale sine) of a per-sample noise over f_s / 2. [dB/Hz]"""
    with np.errstate(divide="ignore"):
        return (20.0 * np.log10(np.asarray(noise_v, dtype=float) / (np.asarray(full_scale_v, dtype=float)
                                                                    / math.sqrt(2.0)))
                - 10.0 * np.log10(0.5 * np.asarray(sample_rate_hz, dtype=float)))


# ---------------------------------------------------------------------------------------
# Sample by sample


@dataclass(frozen=True)
class SampleInstants:
    """The converter's sampling instants with systematics: the sampled phases' tables.

    Channel i is sampled at ``theta_k + b_i``: ``b_2 = phi_e`` (the demodulation phase
    error), ``b_1 = phi_e + 2 pi f0 dt`` (skew dt), and channel 1 moves by an independent
    Gaussian ``omega0 j_k`` at every sample (aperture jitter).

    Attributes
    ----------
    cos1, sin1, cos2, sin2 : numpy.ndarray
        ``cos(theta_k + b_i) / LSB`` and ``sin(theta_k + b_i) / LSB``, shape (M,) [1/V].
    jitter_rad : float
        ``2 pi f0`` times the aperture jitter: channel 1's phase jitter, 0 for none [rad rms].
    """

    cos1: np.ndarray
    sin1: np.ndarray
    cos2: np.ndarray
    sin2: np.ndarray
    jitter_rad: float = 0.0

    @classmethod
    def of(cls, theta, *, signal_lsb, lsb_v, phase_rad=(0.0, 0.0), jitter_rad=0.0) -> "SampleInstants":
        """The tables for sample phases ``theta`` [rad] (None: the signal values suffice).

        ``signal_lsb`` is ``c_k / LSB`` [1/V], ``phase_rad`` the pair ``(b_1, b_2)`` [rad].
        Without phases (gain, offsets and INL only) the cosines are the signal values
        and the sines zero.
        """
        if theta is None:
            zero = np.zeros(signal_lsb.size)
            return cls(signal_lsb, zero, signal_lsb, zero, jitter_rad)
        b1, b2 = phase_rad
        return cls(np.cos(theta + b1) / lsb_v, np.sin(theta + b1) / lsb_v,
                   np.cos(theta + b2) / lsb_v, np.sin(theta + b2) / lsb_v, jitter_rad)

    def sample(self, samples, rng) -> None:
        """Add the analog inputs ``samples.inputs`` at these instants to the samples [LSB].

        Channel 2 first, then channel 1 (whose jitter normals are drawn here, after the
        converter's own noise).
        """
        in1, in2 = samples.inputs
        samples.z2 += in2.sampled(self.cos2, self.sin2)[:, None, :]
        if not self.jitter_rad:
            samples.z1 += in1.sampled(self.cos1, self.sin1)[:, None, :]
            return
        j = samples.jitter
        rng.standard_normal(out=j)
        j *= self.jitter_rad
        # channel 1 at theta_k + b1 + omega0 j_k: rotate the (cos, sin) pair by j
        cj, sj = np.cos(j), np.sin(j)
        wave = in1.wave.scaled(in1.gain)
        a_cos = wave.u[:, None, :] * self.cos1 + (wave.q * wave.v)[:, None, :] * self.sin1   # x at j = 0
        a_sin = (wave.q * wave.v)[:, None, :] * self.cos1 - wave.u[:, None, :] * self.sin1   # its d/dj
        samples.z1 += a_cos * cj + a_sin * sj
        samples.z1 += in1.offset()[None, None, :]


@dataclass(frozen=True)
class Converter:
    """The converter's resolved parameters, in the units of the samples (LSB).

    Bits lost to non-idealities are simulated as the budget models them: an ideal
    quantiser of the effective resolution ``N - enob_loss`` over the same full scale.

    Attributes
    ----------
    lsb_v : float
        ``2 FS / 2^(N - enob_loss)`` [V].
    code_min, code_max : float
        The quantiser's end codes, ``-floor(L/2)`` and ``ceil(L/2) - 1`` for
        ``L = 2^(N - enob_loss)`` levels [LSB].
    own_noise_lsb : float
        The converter's own per-sample Gaussian noise (thermal and transition), 0 for
        none [LSB rms].
    inl_lsb : float
        ``c3 LSB^2``: the cubic INL ``x + c3 x^3`` in LSB units, 0 for none [1/LSB^2].
    sampling : SampleInstants or None
        The sampling instants with systematics; None without them.
    """

    section: ClassVar[str] = SECTION
    lsb_v: float
    code_min: float
    code_max: float
    own_noise_lsb: float = 0.0
    inl_lsb: float = 0.0
    sampling: SampleInstants | None = None

    @classmethod
    def of(cls, bits, full_scale_v, enob_loss=0.0, own_noise_v=0.0) -> "Converter":
        """The converter of ``bits`` [bit] over ``-full_scale_v .. +full_scale_v`` [V]
        with ``enob_loss`` [bit] and its own per-sample noise ``own_noise_v`` [V rms]."""
        levels = 2.0 ** (bits - enob_loss)
        step = 2.0 * full_scale_v / levels
        return cls(step, -math.floor(levels / 2.0), math.ceil(levels / 2.0) - 1.0, own_noise_v / step)

    def apply(self, samples, rng) -> None:
        """Convert the samples in place: own noise, sampling (systematics), INL, rounding, clipping.

        The own noise draws the channel-1 then the channel-2 normals (only when it is
        non-zero); ``samples.clipped`` counts the samples whose code saturation changed.
        """
        if self.own_noise_lsb > 0.0:
            # ADC noise, independent between the channels and the samples
            for z in (samples.z1, samples.z2):
                rng.standard_normal(out=samples.w)
                samples.w *= self.own_noise_lsb
                z += samples.w
        if samples.inputs is not None:
            self.sampling.sample(samples, rng)
        if self.inl_lsb:
            for z in (samples.z1, samples.z2):
                np.multiply(z, z, out=samples.w)
                samples.w *= z
                samples.w *= self.inl_lsb
                z += samples.w
        for z in (samples.z1, samples.z2):
            samples.clipped += self.quantise(z, samples.mask)

    def quantise(self, z, mask) -> int:
        """Round ``z`` [LSB] to codes in place (half to even), clip to the end codes;
        the number of samples that saturated (``mask`` is a boolean work array)."""
        np.rint(z, out=z)
        np.greater(z, self.code_max, out=mask)
        clipped = int(np.count_nonzero(mask))
        np.less(z, self.code_min, out=mask)
        clipped += int(np.count_nonzero(mask))
        np.clip(z, self.code_min, self.code_max, out=z)
        return clipped
