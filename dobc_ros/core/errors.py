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


def error_line(prog: str, exc: DobcError | OSError) -> str:
    """The one-line report a command-line layer prints for ``exc``: ``<prog>: error: <reason>``.

    An ``OSError`` is reported as ``<file>: <strerror>`` (the traceback-free form of
    what the OS said); the package's own errors by their message.
    """
    if isinstance(exc, OSError):
        return f"{prog}: error: {exc.filename}: {exc.strerror}"
    return f"{prog}: error: {exc}"
