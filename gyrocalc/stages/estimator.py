"""The angle estimator: ``alpha_hat = atan2(U_hat_1, U_hat_2)`` (spec section ``target``).

The estimator reads no key of its own: its error is what ``target.angle_error`` bounds.

Analytic face: the error model of the angle from the envelope estimates' moments, in
:mod:`gyrocalc.errormodel` (the seed's eqs. (7)-(9), (13) for the linear variance, its
worst case over the angle, the bias and the exact projected-normal statistics):
:func:`~gyrocalc.errormodel.linear_variance`,
:func:`~gyrocalc.errormodel.worst_case_variance`,
:func:`~gyrocalc.errormodel.angle_error`. They stay there and are not imported here:
``errormodel``'s Monte Carlo method reaches this module through ``montecarlo`` and
``readout``, so an import would close a circle.

Sample by sample (:meth:`Estimator.apply`): the wrapped error ``wrap(alpha_hat - alpha)``
in ``(-pi, pi]`` of every estimate; :class:`ErrorStatistics` accumulates them per grid
point (mean, spread, RMS and its standard error, and the envelope estimates' moments)
with Chan's pairwise update.

Pure and numpy-only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._angles import wrap_angle

__all__ = ["SECTION", "Estimator", "ErrorStatistics"]

#: the spec section this stage answers to
SECTION = "target"


@dataclass(frozen=True)
class Estimator:
    """The angle estimator of the grid's points.

    Attributes
    ----------
    alpha : numpy.ndarray
        ``(points,)`` the true electrical angles the errors are taken against [rad].
    """

    section: ClassVar[str] = SECTION
    alpha: np.ndarray

    def apply(self, samples, rng) -> None:
        """``samples.errors``: ``wrap(atan2(U_hat_1, U_hat_2) - alpha)``, shape (points, trials) [rad]."""
        est1, est2 = samples.estimates
        e = np.arctan2(est1, est2)
        e -= self.alpha[samples.rows][:, None]
        samples.errors = wrap_angle(e)


def _chan_update(mean, m2, rows, x, n_old):
    """Chan's pairwise update of the means and sums of squared deviations at ``rows``
    with the ``(rows, m)`` values ``x``, ``n_old`` values seen before."""
    m = x.shape[1]
    n_new = n_old + m
    batch_mean = x.mean(axis=1)
    d = x - batch_mean[:, None]
    delta = batch_mean - mean[rows]
    mean[rows] += delta * (m / n_new)
    m2[rows] += np.einsum("ij,ij->i", d, d) + delta * delta * (n_old * m / n_new)


class ErrorStatistics:
    """Per-point accumulators of the angle errors and the envelope estimates.

    Parameters
    ----------
    points : int
        The grid's number of points.
    """

    def __init__(self, points: int):
        self.n = np.zeros(points)
        self.mean = np.zeros(points)
        self.m2 = np.zeros(points)
        self.e2 = np.zeros(points)          # sums of e^2 and e^4 for the RMS and its standard error
        self.e4 = np.zeros(points)
        self.est_mean = np.zeros((2, points))   # the envelope estimates' mean and sum of squared deviations
        self.est_m2 = np.zeros((2, points))

    def add(self, samples) -> None:
        """Accumulate a batch's ``errors`` [rad] and ``estimates`` [V] at its rows."""
        rows, e = samples.rows, samples.errors
        e2 = e * e
        self.e2[rows] += e2.sum(axis=1)
        self.e4[rows] += np.einsum("ij,ij->i", e2, e2)
        n_old = self.n[rows]
        for i, u_hat in enumerate(samples.estimates):
            _chan_update(self.est_mean[i], self.est_m2[i], rows, u_hat, n_old)
        _chan_update(self.mean, self.m2, rows, e, n_old)
        self.n[rows] = n_old + e.shape[1]

    def summary(self, shape) -> dict:
        """The statistics over the trials as arrays of the grid's ``shape`` ``(n_amp, n_ang)``.

        Keys: ``mean_rad``, ``std_rad`` (``ddof=1``), ``rms_rad``, ``rms_se_rad`` (the
        standard error of the mean of e^2 carried to its square root), ``worst_rms_rad``,
        ``rms_over_angles_rad`` [rad]; ``est_mean_v`` [V] and ``est_var_v`` [V^2] of shape
        ``(2,) + shape``.
        """
        n = self.n
        std = np.sqrt(self.m2 / (n - 1.0))
        ms = self.e2 / n
        rms = np.sqrt(ms)
        # the standard error of a mean of e^2, carried to its square root
        with np.errstate(invalid="ignore", divide="ignore"):
            rms_se = np.where(rms > 0, np.sqrt(np.maximum(self.e4 / n - ms * ms, 0.0) / (n - 1.0)) / (2.0 * rms),
                              0.0)
        rms2 = rms.reshape(shape)
        return {
            "mean_rad": self.mean.reshape(shape),
            "std_rad": std.reshape(shape),
            "rms_rad": rms2,
            "rms_se_rad": rms_se.reshape(shape),
            "worst_rms_rad": float(rms2.max()),
            "rms_over_angles_rad": np.sqrt(np.mean(rms2 * rms2, axis=1)),
            "est_mean_v": self.est_mean.reshape((2,) + shape),
            "est_var_v": (self.est_m2 / (n - 1.0)).reshape((2,) + shape),
        }
