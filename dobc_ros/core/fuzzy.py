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

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

RULE_LAYOUTS = ("diagonal", "grid")

_add, _min = np.add.reduce, np.minimum.reduce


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
        self._n_rules = c.size if layout == "diagonal" else c.size ** self.n_inputs
        # per set: centre (as a column) and 1/(2 sigma^2)
        self._c_col = c[:, None]
        self._a_set = 0.5 / w ** 2
        self._a_col = self._a_set[:, None]
        # the same factors tiled to the (s, l) table: a same-shape product is cheaper than a broadcast one
        self._a_table = np.repeat(self._a_col, self.n_inputs, axis=1)

    @property
    def n_rules(self) -> int:
        """Number of rules ``r``."""
        return int(self._n_rules)

    def memberships(self, z: Array) -> Array:
        """Membership values ``mu_j(z_i)``, shape (s, l), eq. (5) factors."""
        z = np.asarray(z, dtype=float)
        return np.exp(-0.5 * (z[None, :] - self.centres[:, None]) ** 2 / self.widths[:, None] ** 2)

    def basis(self, z: Array) -> Array:
        """Normalised fuzzy basis ``phi(z)``, eq. (5).

        Both layouts work on the ``(s, l)`` table of log-memberships
        ``-(z_i - c_k)^2 / (2 sigma_k^2)`` rather than on the ``(r, l)`` table
        of rule factors:

        * diagonal: rule ``k`` sums row ``k`` of the table;
        * grid: the normalised product over every combination factorises,
          ``phi = kron(p_1, ..., p_l)`` with ``p_i`` input ``i``'s memberships
          normalised over its sets, so the cost is ``O(s l + r)`` instead of
          ``O(r l)``. Each ``p_i`` is a soft-max, so no factor underflows to 0/0.

        Parameters
        ----------
        z : ndarray, shape (l,)
            Input vector (the state ``x`` in this package).

        Returns
        -------
        ndarray, shape (r,)
            Non-negative, sums to 1.
        """
        d = np.asarray(z, dtype=float) - self._c_col          # (s, l)
        d *= d
        logmu = np.multiply(self._a_table, d, out=d)           # minus the log-memberships
        # the ufuncs' reduce directly: the ndarray.sum/min wrappers cost more than the arithmetic here
        if self.layout == "diagonal":
            logact = _add(logmu, axis=1)
            act = np.exp(min(logact.tolist()) - logact)        # the min is exact either way; Python's is cheaper
            act /= _add(act)
            return act
        p = np.exp(_min(logmu, axis=0) - logmu)                # (s, l), column maxima 1
        p /= _add(p, axis=0)
        phi = p[:, 0]
        for i in range(1, self.n_inputs):
            phi = np.multiply.outer(phi, p[:, i]).ravel()
        return phi

    def output(self, W: Array, z: Array) -> Array:
        """Fuzzy approximation ``W^T phi(z)``, eq. (6); ``W`` shape (r, m), result (m,)."""
        return np.asarray(W).T @ self.basis(z)
