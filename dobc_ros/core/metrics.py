"""Tracking and effort metrics of a recorded run.

All integrals use the trapezoidal rule over the recorded samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .saturation import saturated_mask

Array = NDArray[np.float64]


@dataclass
class Metrics:
    """Metrics of one run (per output ``j`` / input ``i`` where shaped (m,)).

    Attributes
    ----------
    iae, ise, itae : ndarray, shape (m,)
        ``int |e_j| dt``, ``int e_j^2 dt``, ``int t |e_j| dt`` over the whole run.
    rms_after, max_after : ndarray, shape (m,)
        RMS and max of ``|e_j|`` for ``t >= transient``.
    effort : float
        ``int ||u||^2 dt`` (applied input).
    saturated_fraction : ndarray, shape (m,)
        Fraction of samples with ``v_i`` outside the band.
    duration : float
        Last recorded time [s].
    """

    iae: Array
    ise: Array
    itae: Array
    rms_after: Array
    max_after: Array
    effort: float
    saturated_fraction: Array
    duration: float
    transient: float

    def as_rows(self) -> list[tuple[str, list[float]]]:
        """``(name, values)`` rows for tables."""
        return [
            ("IAE", list(self.iae)), ("ISE", list(self.ise)), ("ITAE", list(self.itae)),
            (f"RMS e (t>={self.transient:g}s)", list(self.rms_after)),
            (f"max |e| (t>={self.transient:g}s)", list(self.max_after)),
            ("int ||u||^2 dt", [self.effort]), ("saturated fraction", list(self.saturated_fraction)),
        ]


def _trapz(y: Array, t: Array) -> Array:
    if t.size < 2:
        return np.zeros(y.shape[1:])
    dt = np.diff(t)
    return np.sum(0.5 * (y[1:] + y[:-1]) * dt.reshape((-1,) + (1,) * (y.ndim - 1)), axis=0)


def compute_metrics(t: Array, e: Array, u: Array, v: Array, lower: Array, upper: Array,
                    transient: float = 5.0) -> Metrics:
    """Compute :class:`Metrics`.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times [s], increasing.
    e : ndarray, shape (N, m)
        Tracking error ``y_d - y``.
    u, v : ndarray, shape (N, m)
        Applied and demanded input.
    lower, upper : ndarray, shape (m,)
        Saturation band.
    transient : float
        Start [s] of the window for the RMS/max metrics.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    a = np.abs(e)
    after = t >= transient
    tail = a[after] if after.any() else np.full((1, e.shape[1]), np.nan)
    return Metrics(
        iae=_trapz(a, t), ise=_trapz(e**2, t), itae=_trapz(t[:, None] * a, t),
        rms_after=np.sqrt(np.mean(tail**2, axis=0)), max_after=np.max(tail, axis=0),
        effort=float(_trapz(np.sum(np.asarray(u) ** 2, axis=1), t)),
        saturated_fraction=np.mean(saturated_mask(np.asarray(v), np.asarray(lower), np.asarray(upper)), axis=0),
        duration=float(t[-1]) if t.size else 0.0, transient=transient,
    )
