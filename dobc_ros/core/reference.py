"""Reference signals ``y_d(t)`` with analytic derivatives.

Every reference returns, for a time ``t``, the array ``Y`` of shape
``(order + 1, m)`` with ``Y[k] = d^k y_d / dt^k``. The controller needs
derivatives up to ``n`` (``tau`` uses ``y_d^(n)``, eq. 31).
"""

from __future__ import annotations

from math import comb

import numpy as np
from numpy.polynomial import polynomial as P
from numpy.typing import NDArray

Array = NDArray[np.float64]


class SumOfSines:
    """``y_j(t) = offset_j + sum_q a_jq sin(w_jq t + p_jq)``.

    Parameters
    ----------
    amplitudes, frequencies, phases : ndarray, shape (m, q)
        Amplitudes [output units], angular frequencies [rad/s], phases [rad].
    offsets : ndarray, shape (m,)
        Constant offsets.
    """

    def __init__(self, amplitudes: Array, frequencies: Array, phases: Array, offsets: Array) -> None:
        self.a = np.atleast_2d(np.asarray(amplitudes, dtype=float))
        self.w = np.atleast_2d(np.asarray(frequencies, dtype=float))
        self.p = np.atleast_2d(np.asarray(phases, dtype=float))
        self.offsets = np.asarray(offsets, dtype=float).ravel()
        if not (self.a.shape == self.w.shape == self.p.shape) or self.offsets.size != self.a.shape[0]:
            raise ValueError("sum-of-sines reference: amplitudes, frequencies, phases must be (m, q), offsets (m,)")
        self.m = self.a.shape[0]
        self._orders: dict[int, tuple[Array, Array]] = {}

    def _order_terms(self, order: int) -> tuple[Array, Array]:
        """``a w^k`` and ``k pi / 2`` for ``k = 0..order``, shapes (order + 1, m, q); computed once per order."""
        terms = self._orders.get(order)
        if terms is None:
            k = np.arange(order + 1)[:, None, None]
            terms = (self.a * self.w ** k, 0.5 * np.pi * k + np.zeros_like(self.w))
            self._orders[order] = terms
        return terms

    def __call__(self, t: float, order: int) -> Array:
        """Return ``Y``, shape (order + 1, m), ``Y[k]`` the k-th derivative at ``t``.

        ``d^k/dt^k sin(w t + p) = w^k sin(w t + p + k pi/2)``: one ``sin`` over all
        orders at once, shape (order + 1, m, q), summed over the q sines.
        """
        amp, shift = self._order_terms(order)
        out: Array = np.add.reduce(amp * np.sin((self.w * t + self.p) + shift), axis=2)
        out[0] += self.offsets
        return out

    def table(self, times: Array, order: int) -> Array:
        """:meth:`__call__` at many times in one evaluation; shape (len(times), order + 1, m).

        ``table(ts, order)[i]`` equals ``self(ts[i], order)`` (the same element-wise
        operations); the sampled simulator evaluates the reference on its time grid
        in blocks this way.
        """
        amp, shift = self._order_terms(order)
        t = np.asarray(times, dtype=float)[:, None, None, None]
        out: Array = np.add.reduce(amp * np.sin((self.w * t + self.p) + shift), axis=3)
        out[:, 0] += self.offsets
        return out

    def loop(self, t: float, order: int) -> Array:
        """:meth:`__call__` computed order by order (the reference implementation the tests compare with)."""
        out = np.empty((order + 1, self.m))
        arg = self.w * t + self.p
        for k in range(order + 1):
            out[k] = np.sum(self.a * self.w**k * np.sin(arg + 0.5 * np.pi * k), axis=1)
        out[0] += self.offsets
        return out


def chen2014_reference() -> SumOfSines:
    """Section 6: ``y1d = 0.5 (1.6 sin t - sin 0.5t)``, ``y2d = 0.5 (sin t + sin 0.5t)``."""
    return SumOfSines(
        amplitudes=np.array([[0.8, -0.5], [0.5, 0.5]]),
        frequencies=np.array([[1.0, 0.5], [1.0, 0.5]]),
        phases=np.zeros((2, 2)),
        offsets=np.zeros(2),
    )


def smoothstep_polynomial(order: int) -> Array:
    """Coefficients (ascending) of the smoothstep ``S_N`` on [0, 1] with ``N = order``.

    ``S_N(0) = 0``, ``S_N(1) = 1`` and its first ``N`` derivatives vanish at both
    ends, so a step built from it is ``C^N``.
    """
    N = order
    coeffs = np.zeros(2 * N + 2)
    for k in range(N + 1):
        coeffs[N + 1 + k] = comb(N + k, k) * comb(2 * N + 1, N - k) * (-1) ** k
    return coeffs


class SmoothStep:
    """Steps from ``start_j`` to ``end_j`` over ``[t0, t0 + rise]``, ``C^order`` smooth.

    Parameters
    ----------
    start, end : ndarray, shape (m,)
        Levels before and after the step.
    t0 : float
        Start time [s].
    rise : float
        Rise time [s], > 0.
    smoothness : int
        The step is ``C^smoothness``; use at least the plant order ``n``.
    """

    def __init__(self, start: Array, end: Array, t0: float, rise: float, smoothness: int) -> None:
        self.start = np.asarray(start, dtype=float).ravel()
        self.end = np.asarray(end, dtype=float).ravel()
        if self.start.shape != self.end.shape or rise <= 0:
            raise ValueError("smooth-step reference: start/end must match and rise must be > 0")
        self.m = self.start.size
        self.t0 = float(t0)
        self.rise = float(rise)
        self._poly: list[np.ndarray] = [smoothstep_polynomial(smoothness)]
        for _ in range(2 * smoothness + 1):
            self._poly.append(P.polyder(self._poly[-1]))

    def __call__(self, t: float, order: int) -> Array:
        """Return ``Y``, shape (order + 1, m), ``Y[k]`` the k-th derivative at ``t``."""
        out = np.zeros((order + 1, self.m))
        s = (t - self.t0) / self.rise
        span = self.end - self.start
        if s >= 1.0:
            out[0] = self.end
        elif s <= 0.0:
            out[0] = self.start
        else:
            for k in range(order + 1):
                coeffs = self._poly[k] if k < len(self._poly) else np.zeros(1)
                out[k] = span * P.polyval(s, coeffs) / self.rise**k
            out[0] += self.start
        return out
