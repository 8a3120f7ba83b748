"""The component labels of every loop signal (``JointState.name``, CSV columns): the one place they are defined.

``x<i>_<j>`` is the (i-1)-th derivative of output j (the state, eq. 1), ``yd<k>_<j>`` the k-th derivative of
the reference of output j, ``<prefix>_<j>`` one component of an m-vector (``v``, ``u``, ``ur``, ``dhat``, ``wphi``).
"""

from __future__ import annotations


def state_labels(n: int, m: int) -> list[str]:
    """``["x1_1", ..., "x1_m", ..., "xn_m"]``: ``xi_j`` is the (i-1)-th derivative of output j; n m labels."""
    return [f"x{i + 1}_{j + 1}" for i in range(n) for j in range(m)]


def vector_labels(prefix: str, m: int) -> list[str]:
    """``prefix_1 .. prefix_m``."""
    return [f"{prefix}_{j + 1}" for j in range(m)]


def reference_labels(n: int, m: int) -> list[str]:
    """``ydk_j``: the k-th derivative (k = 0..n) of the reference of output j; (n+1) m labels, row-major."""
    return [f"yd{k}_{j + 1}" for k in range(n + 1) for j in range(m)]


def tracking_error_labels(m: int) -> list[str]:
    """``e_j`` then ``es_j`` (eqs. 23-24); 2 m labels."""
    return vector_labels("e", m) + vector_labels("es", m)


def weight_labels(r: int, m: int) -> list[str]:
    """``w_norm`` then ``W<rule>_<output>`` row-major; 1 + r m labels."""
    return ["w_norm"] + [f"W{i + 1}_{j + 1}" for i in range(r) for j in range(m)]


def fuzzy_term_labels(m: int) -> list[str]:
    """``wphi_1 .. wphi_m``: the fuzzy term W^T phi of the control law, eq. (48) (topic ``fuzzy_term``); m labels."""
    return vector_labels("wphi", m)
