"""Forward queries: the angle error of given noisy envelopes by each method (``gyrocalc error``).

The inverse problem (a target to the electronics) is :mod:`gyrocalc.budget`'s; here the
envelopes U1 = A sin(alpha), U2 = A cos(alpha) and the noise on them are given, and
:func:`gyrocalc.errormodel.angle_error` gives the bias, spread and RMS of
alpha = atan2(U1, U2) by each method, side by side, with the warnings that compare them.
Pure: no printing; :mod:`gyrocalc.report` formats the result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["ErrorQuery", "ForwardErrors", "forward_errors"]


@dataclass(frozen=True)
class ErrorQuery:
    """A forward query: the noiseless envelopes, the noise on them and the Monte Carlo controls.

    Attributes
    ----------
    u1_v, u2_v : float
        Noiseless envelopes of channels 1 and 2, seed eq. (1). [V]
    sigma1_v, sigma2_v : float
        Noise standard deviations on U1 and U2, seed eq. (2). [V]
    correlation : float
        Correlation r of the two noises, -1 < r < 1. [-]
    seed : int
        Monte Carlo seed.
    digits : int
        Monte Carlo: significant digits for adaptive stopping (JCGM 101 7.9).
    trials : int or None
        Monte Carlo: a fixed number of trials instead of the adaptive run.
    max_trials : int
        Monte Carlo: the cap of the adaptive run.
    """

    u1_v: float
    u2_v: float
    sigma1_v: float
    sigma2_v: float
    correlation: float = 0.0
    seed: int = 0
    digits: int = 2
    trials: int | None = None
    max_trials: int = 10_000_000

    def inputs(self) -> dict:
        """The query as reported: the envelopes, their amplitude A [V] and angle alpha [rad], the noise."""
        v1, v2 = self.u1_v, self.u2_v
        return {"u1_v": v1, "u2_v": v2, "amplitude_v": math.hypot(v1, v2), "angle_rad": math.atan2(v1, v2),
                "sigma1_v": self.sigma1_v, "sigma2_v": self.sigma2_v, "correlation": self.correlation}


@dataclass(frozen=True)
class ForwardErrors:
    """The angle error of one query by each method asked for.

    Attributes
    ----------
    query : ErrorQuery
        What was asked.
    results : dict
        :class:`~gyrocalc.errormodel.AngleError` by method name, in the order asked. [rad]
    warnings : tuple of str
        The linear model far from the exact std; Monte Carlo stopped at its cap.
    """

    query: ErrorQuery
    results: dict = field(default_factory=dict)
    warnings: tuple = ()

    @property
    def methods(self) -> tuple:
        """The methods, in the order asked."""
        return tuple(self.results)

    def as_dict(self) -> dict:
        """The JSON/YAML mapping: ``inputs``, one entry per method (``-`` written ``_``), ``warnings``."""
        data = {"inputs": self.query.inputs()}
        for m, res in self.results.items():
            entry = {"mean_rad": float(res.mean_rad), "std_rad": float(res.std_rad), "rms_rad": float(res.rms_rad)}
            if res.trials is not None:
                entry.update(mean_se_rad=float(res.mean_se_rad), std_se_rad=float(res.std_se_rad),
                             rms_se_rad=float(res.rms_se_rad), trials=int(res.trials))
            data[m.replace("-", "_")] = entry
        data["warnings"] = list(self.warnings)
        return data


def forward_errors(query: ErrorQuery, methods) -> ForwardErrors:
    """The angle error of ``query`` by each of ``methods``.

    Parameters
    ----------
    query : ErrorQuery
        The envelopes, the noise and the Monte Carlo controls.
    methods : sequence of str
        Methods of :func:`gyrocalc.errormodel.angle_error`: ``linear`` (seed (8), (9),
        (13)), ``second-order``, ``exact`` (seed (3), (4)), ``mc``, ``crb``,
        ``crb-known-amplitude``.

    Returns
    -------
    ForwardErrors
        The results by method and the warnings comparing them.
    """
    from .errormodel import angle_error

    q = query
    results = {}
    for m in methods:
        results[m] = angle_error(q.u1_v, q.u2_v, q.sigma1_v, q.sigma2_v, q.correlation, method=m, seed=q.seed,
                                 digits=q.digits, trials=q.trials, max_trials=q.max_trials)
    return ForwardErrors(q, results, tuple(_warnings(q, results)))


def _warnings(query: ErrorQuery, results: dict) -> list:
    """The linear model (13) more than 1 % from the exact std; Monte Carlo stopped at its cap."""
    warnings = []
    if "linear" in results and "exact" in results:
        lin, ex = float(results["linear"].std_rad), float(results["exact"].std_rad)
        if abs(lin / ex - 1) > 0.01:
            warnings.append(f"the linear model (13) is off by {100 * (lin / ex - 1):+.1f} % from the exact std "
                            "here: the noise is too large for the first-order expansion")
    if "mc" in results and query.trials is None and not bool((results["mc"].trials < query.max_trials).all()):
        warnings.append(f"Monte Carlo hit --max-trials ({query.max_trials}) before reaching {query.digits} digits")
    return warnings
