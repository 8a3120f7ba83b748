"""Fixed-step integrators.

Two pieces: a classical fourth-order Runge-Kutta step (for general right-hand
sides on arrays, and the same step on the four floats of a plant's float form),
and the exact zero-order-hold solution of a linear system
``x' = -A x + c`` with symmetric positive-definite ``A`` and constant ``c``,
which the sampled observer (eq. 46) and adaptive law (eq. 51) use so that they
stay stable at any sample period.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
RHS = Callable[..., Array]


def rk4_step(f: RHS, t: float, x: Array, h: float, *args: Any) -> Array:
    """Advance ``x' = f(t, x, *args)`` by one classical RK4 step.

    Parameters
    ----------
    f : callable
        Right-hand side ``f(t, x, *args) -> dx/dt`` with the shape of ``x``.
    t : float
        Current time [s].
    x : ndarray, shape (N,)
        Current state.
    h : float
        Step size [s], > 0.
    *args
        Held arguments passed on to ``f`` (e.g. the ZOH input ``u``), so that no
        closure is needed per step.

    Returns
    -------
    ndarray, shape (N,)
        State at ``t + h``. Local error is O(h^5).
    """
    half = 0.5 * h
    k1 = f(t, x, *args)
    k2 = f(t + half, x + half * k1, *args)
    k3 = f(t + half, x + half * k2, *args)
    k4 = f(t + h, x + h * k3, *args)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_floats(f: Callable[..., tuple[float, ...]]) -> Callable[..., tuple[float, float, float, float]]:
    """:func:`rk4_step` on four floats for ``x' = f(t, x, u, p)``: returns ``step(t, x, u, p, h)``.

    ``step`` performs the same operations in the same order as :func:`rk4_step`
    (IEEE double either way, so the same result bit for bit), unrolled on
    scalars: no numpy call per stage, several times cheaper for a 4-state plant
    (a plant's float form, :attr:`~dobc_ros.core.plants.Plant.dynamics_floats`).
    Only arithmetic on floats and tuples, and ``f`` bound as a closure variable,
    so that numba compiles this very function around a compiled ``f`` and caches
    what calls it (:mod:`dobc_ros.core.compiled`). :func:`rk4_step` is the general
    path (any state size, any right-hand side).

    Parameters
    ----------
    f : callable
        ``f(t, x, u, p) -> (dx0, dx1, dx2, dx3)`` for a state ``x`` of 4 floats,
        held input ``u`` and held parameters ``p`` (sequences of float).

    Returns
    -------
    callable
        ``step(t, x, u, p, h) -> x(t + h)`` (tuple of 4 floats) for the time ``t``
        [s] and step ``h`` [s] > 0.
    """

    def rk4_step_floats(t: float, x: Sequence[float], u: Sequence[float], p: Sequence[float],
                        h: float) -> tuple[float, float, float, float]:
        half = 0.5 * h
        x0, x1, x2, x3 = x
        a0, a1, a2, a3 = f(t, x, u, p)
        b0, b1, b2, b3 = f(t + half, (x0 + half * a0, x1 + half * a1, x2 + half * a2, x3 + half * a3), u, p)
        c0, c1, c2, c3 = f(t + half, (x0 + half * b0, x1 + half * b1, x2 + half * b2, x3 + half * b3), u, p)
        d0, d1, d2, d3 = f(t + h, (x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3), u, p)
        h6 = h / 6.0
        return (x0 + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0), x1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
                x2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2), x3 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3))

    return rk4_step_floats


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
        #: for a diagonal ``A``: ``diag(Phi)`` and ``diag(Gamma)`` as columns, shape (N, 1), so that a caller
        #: with a matrix state can compute ``x(T) = decay_col * x0 + gain_col * c`` inline (what ``__call__`` does)
        self.decay_col: Array | None = self._decay_col if self.diagonal else None
        self.gain_col: Array | None = self._gain_col if self.diagonal else None
        #: for a diagonal ``A``: the diagonals of Phi and Gamma as Python floats (element-wise callers); else empty
        self.decay_list: list[float] = decay.tolist() if self.diagonal else []
        self.gain_list: list[float] = gain.tolist() if self.diagonal else []

    def __call__(self, x0: Array, c: Array) -> Array:
        """Return ``x(T)`` from ``x(0) = x0`` with input ``c``; shapes (N,) or (N, k)."""
        x0 = np.asarray(x0, dtype=float)
        if self.diagonal:
            if x0.ndim == 1:
                return self._decay * x0 + self._gain * c
            return self._decay_col * x0 + self._gain_col * c
        return self._Phi @ x0 + self._Gamma @ np.asarray(c, dtype=float)
