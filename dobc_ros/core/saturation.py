"""Non-symmetric input saturation, eq. (40)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def saturate(v: Array, lower: Array, upper: Array) -> Array:
    """Apply eq. (40) element-wise: ``u_i = min(max(v_i, lower_i), upper_i)``.

    The paper writes the band as ``-u_i,min <= v_i <= u_i,max``; here the band is
    given directly by its ends, ``lower = -u_min`` and ``upper = u_max``, so the
    sign convention that makes the printed limits ambiguous cannot arise.

    Parameters
    ----------
    v : ndarray, shape (m,)
        Demanded input.
    lower, upper : ndarray, shape (m,)
        Band ends, ``lower <= upper``. ``-inf`` / ``+inf`` disable a side.

    Returns
    -------
    ndarray, shape (m,)
        Applied input ``u``.
    """
    return np.minimum(np.maximum(v, lower), upper)


def saturated_mask(v: Array, lower: Array, upper: Array) -> NDArray[np.bool_]:
    """Boolean mask, shape (m,) or (N, m), of the entries of ``v`` outside the band."""
    return (v > upper) | (v < lower)
