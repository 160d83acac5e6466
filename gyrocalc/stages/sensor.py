"""The sensor: the two pick-offs of the standing wave (spec sections ``sensor`` and ``amplitude``).

A wave of envelope amplitude ``A`` at electrical angle ``alpha`` puts the signed envelopes
``U1 = A sin(alpha)`` and ``U2 = A cos(alpha)`` on the two pick-offs; each carries
``U_i cos(theta)`` at the carrier phase ``theta``. A quadrature standing wave of relative
amplitude q (at 90 degrees of electrical angle, in time quadrature) adds ``Q_i sin(theta)``
with ``Q1 = q U2`` and ``Q2 = -q U1``.

Analytic face: the envelopes of the grid (:attr:`Sensor.u1`, :attr:`Sensor.u2`); the
error model of the angle they give is the estimator's (:mod:`gyrocalc.errormodel`).

Sample by sample (:meth:`Sensor.apply`): the noiseless carriers at the sample instants,
``U_i c_k`` in LSB units; with systematics, each channel's :class:`Wave`, which the front
end conditions and the converter samples at its own (skewed, jittered) phases.

Pure and numpy-only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

__all__ = ["SECTION", "Wave", "Sensor"]

#: the spec section this stage reads (and ``amplitude``, the range of A)
SECTION = "sensor"


@dataclass(frozen=True)
class Wave:
    """One channel's standing waves for a batch of points: ``u cos(theta) + q v sin(theta)``.

    Attributes
    ----------
    u : numpy.ndarray
        The main wave's signed envelope on this channel, shape (points, 1) [V].
    q : float
        The quadrature wave's signed coefficient (``q`` on channel 1, ``-q`` on 2) [-].
    v : numpy.ndarray
        The envelope the quadrature wave is proportional to (``U2`` on channel 1, ``U1``
        on 2), shape (points, 1) [V].
    """

    u: np.ndarray
    q: float
    v: np.ndarray

    def at(self, cos_lsb, sin_lsb):
        """The waves at instants of ``cos theta_k / LSB``, ``sin theta_k / LSB``, shape (points, M) [LSB]."""
        return self.u * cos_lsb + self.q * self.v * sin_lsb

    def scaled(self, gain) -> "Wave":
        """The waves times a gain [-] (both the main and the quadrature wave)."""
        return Wave(gain * self.u, gain * self.q, self.v)


@dataclass(frozen=True)
class Sensor:
    """The grid of wave states simulated, every amplitude x every angle.

    Attributes
    ----------
    amplitude_v : numpy.ndarray
        ``(n_amp,)`` envelope amplitudes A at the ADC input [V].
    angle_rad : numpy.ndarray
        ``(n_ang,)`` true electrical angles alpha [rad].
    u1, u2, alpha : numpy.ndarray
        ``(n_amp * n_ang,)`` the grid's envelopes ``A sin(alpha)``, ``A cos(alpha)`` [V]
        and angles [rad], amplitude-major.
    carrier_lsb : numpy.ndarray or None
        The carrier per unit envelope at the M instants in LSB units, ``c_k / LSB``
        (the demodulator's signal); None with systematics (the waves are sampled by the
        converter) [1/V].
    quadrature : float
        q, the quadrature wave's amplitude over A [-].
    """

    section: ClassVar[str] = SECTION
    amplitude_v: np.ndarray
    angle_rad: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    alpha: np.ndarray
    carrier_lsb: np.ndarray | None = None
    quadrature: float = 0.0

    @classmethod
    def grid(cls, amplitude_v, angles_rad) -> "Sensor":
        """Every amplitude [V] x every angle [rad] (1-D float arrays)."""
        aa, gg = np.meshgrid(amplitude_v, angles_rad, indexing="ij")
        return cls(amplitude_v, angles_rad, (aa * np.sin(gg)).reshape(-1), (aa * np.cos(gg)).reshape(-1),
                   gg.reshape(-1))

    @property
    def shape(self) -> tuple:
        """``(n_amp, n_ang)``."""
        return (self.amplitude_v.size, self.angle_rad.size)

    @property
    def points(self) -> int:
        """The grid's number of (amplitude, angle) points."""
        return self.alpha.size

    def apply(self, samples, rng) -> None:
        """The batch's noiseless signal: ``samples.carriers``, or ``samples.waves`` with systematics.

        The carriers are ``U_i c_k / LSB``, shape (points, M) each [LSB]; draws nothing.
        """
        uu1, uu2 = self.u1[samples.rows][:, None], self.u2[samples.rows][:, None]   # (g, 1)
        if self.carrier_lsb is not None:
            samples.carriers = (uu1 * self.carrier_lsb, uu2 * self.carrier_lsb)
        else:
            samples.waves = (Wave(uu1, self.quadrature, uu2), Wave(uu2, -self.quadrature, uu1))
