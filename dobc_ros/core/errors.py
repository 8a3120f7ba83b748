"""The package's own error types.

Every failure the core can diagnose raises one of these, so that a command-line
layer can print a one-line reason and return an exit code without a traceback.
"""

from __future__ import annotations


class DobcError(Exception):
    """Base class of every error raised by :mod:`dobc_ros`."""


class ConfigError(DobcError, ValueError):
    """A parameter file or parameter value is malformed or violates a condition."""


class SingularGainError(DobcError, ArithmeticError):
    """G(x) is singular where the Section 4 controller needs its inverse (eq. 30)."""


class DivergenceError(DobcError, RuntimeError):
    """The closed loop left its admissible region (non-finite or out-of-bound state).

    Attributes
    ----------
    t : float
        Time [s] of the first sample that failed the check.
    cause : str
        Human-readable cause, e.g. ``"non-finite state x2_1"``.
    """

    def __init__(self, t: float, cause: str) -> None:
        super().__init__(f"diverged at t={t:.6g}: {cause}")
        self.t = t
        self.cause = cause
