"""Fuzzy logic system with Gaussian memberships, eqs. (5)-(6).

The output is ``Y(Z) = W^T phi(Z)`` with the normalised fuzzy basis functions

    phi_j(Z) = prod_i mu_{j,i}(z_i) / sum_k prod_i mu_{k,i}(z_i)

and Gaussian sets ``mu(z) = exp(-0.5 (z - c)^2 / sigma^2)``. The paper's
Section 6 uses 7 centres ``{-1.5, ..., 1.5}`` and ``sigma^2 = 4``.

The basis is computed in the log domain (a soft-max over the rule
log-activations), so it stays finite and sums to one even when every
membership underflows to zero in floating point.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

RULE_LAYOUTS = ("diagonal", "grid")


class FuzzySystem:
    """Normalised Gaussian fuzzy basis ``phi: R^l -> R^r``.

    Parameters
    ----------
    n_inputs : int
        Number of inputs ``l`` (``n * m`` when ``Z = x``).
    centres : array_like, shape (s,)
        Centres of the ``s`` fuzzy sets, shared by every input.
    widths : array_like, shape (s,) or (1,)
        Standard deviations ``sigma`` of the sets, > 0 (broadcast if length 1).
    layout : {"diagonal", "grid"}
        ``"diagonal"``: rule ``j`` puts every input in set ``j`` (``r = s``, the
        paper's reading, matching ``Lambda = 0.01 I_7``). ``"grid"``: every
        combination of sets (``r = s ** l``).
    """

    def __init__(self, n_inputs: int, centres: Array, widths: Array, layout: str = "diagonal") -> None:
        c = np.asarray(centres, dtype=float).ravel()
        w = np.asarray(widths, dtype=float).ravel()
        if c.size == 0:
            raise ValueError("fuzzy centres must not be empty")
        if w.size == 1:
            w = np.full(c.size, w[0])
        if w.size != c.size:
            raise ValueError(f"fuzzy widths must have length 1 or {c.size}, got {w.size}")
        if not np.all(w > 0) or not np.all(np.isfinite(w)) or not np.all(np.isfinite(c)):
            raise ValueError("fuzzy widths must be finite and > 0, centres finite")
        if layout not in RULE_LAYOUTS:
            raise ValueError(f"fuzzy rule layout must be one of {RULE_LAYOUTS}, got {layout!r}")
        self.n_inputs = int(n_inputs)
        self.centres = c
        self.widths = w
        self.layout = layout
        if layout == "diagonal":
            self._index = np.tile(np.arange(c.size)[:, None], (1, self.n_inputs))
        else:
            self._index = np.array(list(itertools.product(range(c.size), repeat=self.n_inputs)))
        # per rule and input: centre and 1/(2 sigma^2)
        self._c = c[self._index]
        self._a = 0.5 / (w[self._index] ** 2)

    @property
    def n_rules(self) -> int:
        """Number of rules ``r``."""
        return int(self._index.shape[0])

    def memberships(self, z: Array) -> Array:
        """Membership values ``mu_j(z_i)``, shape (s, l), eq. (5) factors."""
        z = np.asarray(z, dtype=float)
        return np.exp(-0.5 * (z[None, :] - self.centres[:, None]) ** 2 / self.widths[:, None] ** 2)

    def basis(self, z: Array) -> Array:
        """Normalised fuzzy basis ``phi(z)``, eq. (5).

        Parameters
        ----------
        z : ndarray, shape (l,)
            Input vector (the state ``x`` in this package).

        Returns
        -------
        ndarray, shape (r,)
            Non-negative, sums to 1.
        """
        z = np.asarray(z, dtype=float)
        logact = -np.sum(self._a * (z[None, :] - self._c) ** 2, axis=1)
        logact -= logact.max()
        act = np.exp(logact)
        return act / act.sum()

    def output(self, W: Array, z: Array) -> Array:
        """Fuzzy approximation ``W^T phi(z)``, eq. (6); ``W`` shape (r, m), result (m,)."""
        return np.asarray(W).T @ self.basis(z)
