"""Fixed-step integrators.

Two pieces: a classical fourth-order Runge-Kutta step for general right-hand
sides, and the exact zero-order-hold solution of a linear system
``x' = -A x + c`` with symmetric positive-definite ``A`` and constant ``c``,
which the sampled observer (eq. 46) and adaptive law (eq. 51) use so that they
stay stable at any sample period.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
RHS = Callable[[float, Array], Array]


def rk4_step(f: RHS, t: float, x: Array, h: float) -> Array:
    """Advance ``x' = f(t, x)`` by one classical RK4 step.

    Parameters
    ----------
    f : callable
        Right-hand side ``f(t, x) -> dx/dt`` with the shape of ``x``.
    t : float
        Current time [s].
    x : ndarray, shape (N,)
        Current state.
    h : float
        Step size [s], > 0.

    Returns
    -------
    ndarray, shape (N,)
        State at ``t + h``. Local error is O(h^5).
    """
    half = 0.5 * h
    k1 = f(t, x)
    k2 = f(t + half, x + half * k1)
    k3 = f(t + half, x + half * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


class LinearZOH:
    """Exact discretisation of ``x' = -A x + c`` over a period ``T`` with ``c`` held.

    ``x(T) = e^{-AT} x(0) + A^{-1} (I - e^{-AT}) c``, computed through the
    eigen-decomposition of the symmetric positive-definite ``A``; ``expm1`` keeps
    it accurate when ``A T`` is tiny (the paper's ``beta * Lambda`` is 2e-5).

    The two matrices ``Phi = e^{-AT}`` and ``Gamma = A^{-1} (I - e^{-AT})`` are
    formed once, so a call costs two matrix products; for a diagonal ``A`` (the
    paper's ``K = 200 I`` and ``beta Lambda``) only their diagonals are kept and a
    call costs two element-wise products.

    Parameters
    ----------
    A : ndarray, shape (N, N)
        Symmetric positive-definite matrix.
    T : float
        Period [s], > 0.
    """

    def __init__(self, A: Array, T: float) -> None:
        A = np.asarray(A, dtype=float)
        d = np.diag(A)
        self.diagonal = bool(np.count_nonzero(A - np.diag(d)) == 0)
        if self.diagonal:  # no eigen-decomposition needed (and none of an r x r matrix for a big rule grid)
            lam, Q = d, None
        else:
            lam, Q = np.linalg.eigh(A)
        if lam.min() <= 0.0:
            raise ValueError("LinearZOH needs a positive-definite matrix")
        decay = np.exp(-lam * T)
        gain = -np.expm1(-lam * T) / lam
        if Q is not None:
            self._Phi, self._Gamma = (Q * decay) @ Q.T, (Q * gain) @ Q.T
        self._decay, self._gain = decay, gain
        self._decay_col, self._gain_col = decay[:, None], gain[:, None]

    def __call__(self, x0: Array, c: Array) -> Array:
        """Return ``x(T)`` from ``x(0) = x0`` with input ``c``; shapes (N,) or (N, k)."""
        x0 = np.asarray(x0, dtype=float)
        if self.diagonal:
            if x0.ndim == 1:
                return self._decay * x0 + self._gain * c
            return self._decay_col * x0 + self._gain_col * c
        return self._Phi @ x0 + self._Gamma @ np.asarray(c, dtype=float)
