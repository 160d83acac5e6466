"""The samples of one batch as they pass down the chain (the stages' shared working record).

Pure and numpy-only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Buffers", "Samples"]


@dataclass
class Samples:
    """One batch: ``points x trials x M`` samples per channel, in the converter's LSB units.

    Each stage's ``apply(samples, rng)`` reads what the stages before it left here and
    writes its own output (the arrays ``z1``, ``z2`` in place).

    Attributes
    ----------
    rows : slice
        The batch's grid points.
    z1, z2 : numpy.ndarray
        ``(points, trials, M)`` the channels' samples [LSB]: the analog samples, then the
        codes.
    w : numpy.ndarray
        A work array of the same shape.
    mask : numpy.ndarray
        A boolean work array of the same shape.
    jitter : numpy.ndarray or None
        A work array for the aperture jitter's normals (None without jitter).
    carriers : (numpy.ndarray, numpy.ndarray) or None
        The sensor's noiseless carriers, ``(points, M)`` each [LSB].
    waves : (Wave, Wave) or None
        The sensor's standing waves, with systematics.
    inputs : (AnalogInput, AnalogInput) or None
        The front end's noiseless inputs to the converter, with systematics.
    clipped : int
        Samples of the batch (both channels) whose code saturation changed.
    estimates : (numpy.ndarray, numpy.ndarray) or None
        ``(points, trials)`` the envelope estimates ``U_hat_1``, ``U_hat_2`` [V].
    errors : numpy.ndarray or None
        ``(points, trials)`` the wrapped angle errors [rad].
    """

    rows: slice
    z1: np.ndarray
    z2: np.ndarray
    w: np.ndarray
    mask: np.ndarray
    jitter: np.ndarray | None = None
    carriers: tuple | None = None
    waves: tuple | None = None
    inputs: tuple | None = None
    clipped: int = 0
    estimates: tuple | None = None
    errors: np.ndarray | None = None


class Buffers:
    """The work arrays every batch's :class:`Samples` are views of (allocated once).

    Parameters
    ----------
    capacity : int
        The most samples per channel in a batch.
    jitter : bool
        Whether to hold a work array for the aperture jitter's normals.
    """

    def __init__(self, capacity: int, jitter: bool = False):
        self.z1 = np.empty(capacity)
        self.z2 = np.empty(capacity)
        self.w = np.empty(capacity)
        self.mask = np.empty(capacity, dtype=bool)
        self.jitter = np.empty(capacity) if jitter else None

    def batch(self, rows: slice, trials: int, samples_per_estimate: int) -> Samples:
        """The :class:`Samples` of the grid points ``rows`` x ``trials`` x M."""
        shape = (rows.stop - rows.start, trials, samples_per_estimate)
        size = shape[0] * shape[1] * shape[2]
        views = (a[:size].reshape(shape) for a in (self.z1, self.z2, self.w, self.mask))
        jitter = self.jitter[:size].reshape(shape) if self.jitter is not None else None
        return Samples(rows, *views, jitter=jitter)
