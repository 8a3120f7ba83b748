"""A state-dependent model of the lumped disturbance, learned on line from the observer's estimates.

The receding-horizon controller (:mod:`dobc_ros.analysis.receding`) with
``model="nominal"`` holds the observer's ``Dhat(t_k)`` constant over its
horizon; on the printed band that fails for horizons over 2 s, even with the
exact ``dF + d`` held (docs/BEYOND_THE_PAPER.md section 6.2): the lumped
disturbance changes with the state along the predicted path. This module is
what the paper's fuzzy system is meant to provide, in the simplest form a
control engineer would try first: a linear-in-parameters model

    D(x) ~ Theta^T psi(x),   psi(x) = [1, x_i, x_i x_j (i <= j)]   (quadratic monomials of the full state;
                                                                 or every monomial up to another degree)

fitted by recursive least squares with exponential forgetting to the pairs
``(x(t), Dhat(t))`` the controller already has (measured state, observer
estimate): nothing about the form of eq. (52)'s ``dF`` and ``d`` is used
beyond their being smooth in ``x``. The basis is generic, not chosen from the
plant's formulas (those are sines of products of two states, whose first Taylor
term is a product: the quadratic basis holds such terms, as it holds any
smooth function's second-order expansion). Forgetting follows the slow change
of ``d`` with ``t`` (the ``sqrt(t)`` of eq. (52)).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.labels import state_labels
from ..core.records import columns_of, read_csv

Array = NDArray[np.float64]


def monomials(size: int, degree: int) -> list[tuple[int, ...]]:
    """The index tuples of the monomials of degree 1 to ``degree`` in ``size`` variables (``(i, j)``, ``i <= j``,
    for a product ``x_i x_j``), in :func:`polynomial_features` order."""
    return [c for d in range(1, degree + 1) for c in itertools.combinations_with_replacement(range(size), d)]


def polynomial_features(x: Any, degree: int = 2) -> Any:
    """``psi(x)``: the constant and every monomial of ``x`` up to ``degree`` (:func:`monomials` order).

    Works on a numpy vector (returns an ndarray) and on a CasADi SX/MX column (returns a column of the same
    type), so the solver's model and the on-line fit use one definition."""
    if isinstance(x, np.ndarray):
        v = np.asarray(x, dtype=float).ravel()
        return np.concatenate([[1.0], [float(np.prod(v[list(c)])) for c in monomials(v.size, degree)]])
    import casadi as ca

    terms = [ca.DM(1.0)]
    for c in monomials(int(x.shape[0]), degree):
        term = x[c[0]]
        for i in c[1:]:
            term = term * x[i]
        terms.append(term)
    return ca.vertcat(*terms)


def quadratic_features(x: Any) -> Any:
    """``psi(x) = [1, x_i, x_i x_j (i <= j)]``: :func:`polynomial_features` of degree 2."""
    return polynomial_features(x, 2)


def feature_count(size: int, degree: int = 2) -> int:
    """Length of :func:`polynomial_features` for a state of ``size`` entries: ``C(size + degree, degree)``."""
    return math.comb(size + degree, degree)


class RecursiveLeastSquares:
    """Exponentially weighted recursive least squares for ``y ~ Theta^T psi`` with vector outputs.

    Minimises ``sum_k lam^(K-k) ||y_k - Theta^T psi_k||^2 + lam^K / p0 ||Theta||_F^2`` (one covariance for
    every output, as every output has the same regressor).

    Parameters
    ----------
    features : int
        Length of ``psi``.
    outputs : int
        Length of ``y``.
    forgetting : float
        ``lam`` in (0, 1]; the memory is about ``1 / (1 - lam)`` updates.
    p0 : float
        Initial covariance ``P = p0 I`` (a ridge of ``1 / p0`` on ``Theta``).
    max_eigenvalue : float, optional
        Forgetting without excitation winds the covariance up (``lam^-k`` in the directions no regressor
        visits); its eigenvalues are clipped to this (default ``p0``: never above the initial covariance). Only
        the unexcited directions are touched; scaling the whole ``P`` down instead would also stop the
        learning in the excited ones.
    """

    def __init__(self, features: int, outputs: int, forgetting: float, p0: float = 100.0,
                 max_eigenvalue: float | None = None):
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting must be in (0, 1], got {forgetting}")
        self.theta = np.zeros((features, outputs))
        self.P = p0 * np.eye(features)
        self.forgetting = float(forgetting)
        self.max_eigenvalue = float(p0 if max_eigenvalue is None else max_eigenvalue)

    def update(self, psi: Array, y: Array) -> bool:
        """One observation ``y`` (outputs,) at regressor ``psi`` (features,); returns whether it was used.

        An observation that is not finite, or whose update would not be (a state escaping towards the divergence
        bound makes quadratic features overflow), leaves the fit as it was: such a row carries no information
        about the states the controller works in, and one non-finite entry would end the fit for good."""
        psi = np.asarray(psi, dtype=float)
        y = np.asarray(y, dtype=float)
        if not (np.all(np.isfinite(psi)) and np.all(np.isfinite(y))):
            return False
        with np.errstate(all="ignore"):
            Ppsi = self.P @ psi
            gain = Ppsi / (self.forgetting + psi @ Ppsi)
            theta = self.theta + np.outer(gain, y - psi @ self.theta)
            P = (self.P - np.outer(gain, Ppsi)) / self.forgetting
        if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(P))):
            return False
        self.theta = theta
        self.P = 0.5 * (P + P.T)
        if self.forgetting < 1.0:
            w, V = np.linalg.eigh(self.P)
            if w[-1] > self.max_eigenvalue:
                self.P = (V * np.minimum(w, self.max_eigenvalue)) @ V.T
        return True

    def predict(self, psi: Array) -> Array:
        """``Theta^T psi``, shape (outputs,)."""
        return np.asarray(psi, dtype=float) @ self.theta


def replayed_fit(states: Array, estimates: Array, spacing: float, memory: float, degree: int = 2,
                 p0: float = 100.0) -> RecursiveLeastSquares:
    """The fit after the pairs ``(x, Dhat)`` of an earlier run's log: an identification run, replayed.

    What a controller that has run the task once before can start from: the same recursive least squares as in
    the run (same basis, same memory in seconds), fed the logged pairs in their order, one update per row.

    Parameters
    ----------
    states : ndarray, shape (K, n*m)
        Measured states of the log.
    estimates : ndarray, shape (K, m)
        The observer's ``Dhat`` at those states (its log, not the true ``dF + d``).
    spacing : float
        Time between two rows [s]; the forgetting per row is ``1 - spacing / memory``.
    memory : float
        Memory of the fit [s] (``RecedingSettings.learn_memory``).
    degree : int
        Highest degree of the monomials of ``psi``.
    p0 : float
        Initial covariance, as :class:`RecursiveLeastSquares`.

    Returns
    -------
    RecursiveLeastSquares
        Its ``forgetting`` is the replay's; a run that continues the fit at another spacing sets its own.
    """
    states, estimates = np.atleast_2d(np.asarray(states, dtype=float)), np.atleast_2d(np.asarray(estimates, dtype=float))
    if states.shape[0] != estimates.shape[0] or not states.shape[0]:
        raise ValueError(f"need as many states as estimates (> 0), got {states.shape[0]} and {estimates.shape[0]}")
    if not 0.0 < spacing < memory:
        raise ValueError(f"need 0 < spacing < memory, got {spacing} and {memory}")
    fit = RecursiveLeastSquares(feature_count(states.shape[1], degree), estimates.shape[1], 1.0 - spacing / memory, p0)
    with np.errstate(all="ignore"):  # a non-finite row gives non-finite features, which update refuses
        for x, dhat in zip(states, estimates):
            fit.update(polynomial_features(x, degree), dhat)
    return fit


def replayed_fit_from_csv(path: str | Path, memory: float, degree: int = 2) -> RecursiveLeastSquares:
    """:func:`replayed_fit` of a run's CSV (dobc-sim's columns ``t``, ``x<i>_<j>``, ``dhat_<j>``; e.g. a case of
    docs/ablations/beyond/receding/run.py), its rows' spacing taken from ``t`` (the median step)."""
    columns, data = read_csv(path)
    estimates = columns_of(columns, data, "dhat")
    m = estimates.shape[1]
    n = sum(1 for c in columns if c.startswith("x") and c[1:].replace("_", "").isdigit()) // max(m, 1)
    states = data[:, [columns.index(c) for c in state_labels(n, m)]]  # by name, in the state's order
    return replayed_fit(states, estimates, float(np.median(np.diff(data[:, 0]))), memory, degree)
