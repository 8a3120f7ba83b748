"""Error types of ``msg-tools``.

The cores (:mod:`msg_tools.topic`, :mod:`msg_tools.bag`, :mod:`msg_tools.param`)
raise these; :mod:`msg_tools.cli` turns them into one line on stderr and an
exit code (:attr:`ToolError.exit_code`, one of :class:`dobc_ros.exit_codes.ExitCode`).
"""

from __future__ import annotations

from dobc_ros.exit_codes import ExitCode


class ToolError(Exception):
    """A command failed; the message is the one-line reason."""

    exit_code: int = ExitCode.ERROR


class UsageError(ToolError):
    """An argument has an invalid value (a malformed topic or node name, a bad number ...)."""

    exit_code: int = ExitCode.USAGE


class NotFoundError(ToolError):
    """A node, topic, parameter or service was not found within the discovery timeout."""


class WaitTimeout(ToolError):
    """Something did not happen in time (a service answer, a first message)."""


class BagError(ToolError):
    """A bag cannot be written, read or exported."""


def check_positive(value: float | None, what: str) -> None:
    """Raise :class:`UsageError` unless ``value`` is None or > 0."""
    if value is not None and not value > 0:
        raise UsageError(f"{what} must be > 0, got {value:g}")
