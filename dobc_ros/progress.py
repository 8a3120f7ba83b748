"""Progress bars on a terminal (tqdm), off when stderr is not a TTY, with ``--quiet``, or without tqdm.

Every command draws at most one bar on stderr; a pipe, a log file or CI sees
nothing extra. tqdm is an optional dependency (``pip install dobc_ros[progress]``);
without it the commands run exactly as with the bar off.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from types import TracebackType
from typing import Any, TextIO


def tqdm_available() -> bool:
    """Whether tqdm can be imported."""
    return importlib.util.find_spec("tqdm") is not None


def wanted(quiet: bool = False, stream: TextIO | None = None) -> bool:
    """A bar is drawn: not ``quiet``, ``stream`` (default stderr) is a terminal, tqdm is installed."""
    s = sys.stderr if stream is None else stream
    return not quiet and bool(getattr(s, "isatty", lambda: False)()) and tqdm_available()


def _columns() -> int:
    """The width of the terminal on stderr; 0 when it reports none (tqdm would then draw nothing)."""
    try:
        return os.get_terminal_size(sys.stderr.fileno()).columns
    except (OSError, ValueError):
        return 0


class Bar:
    """A tqdm bar on stderr, or nothing at all when ``enabled`` is false.

    Parameters
    ----------
    total : float
        The count at completion (samples, runs).
    desc : str
        Label at the left.
    unit : str
        Unit of the count (``step``, ``run``); tqdm shows the rate as ``<unit>/s`` and the ETA.
    enabled : bool
        False: every method does nothing.
    """

    def __init__(self, total: float, desc: str, unit: str, enabled: bool) -> None:
        self._bar: Any = None
        if enabled:
            from tqdm import tqdm  # type: ignore[import-untyped, unused-ignore]

            sized = _columns() > 0  # a terminal that reports no size (a fresh pseudo-terminal) gets 80 x 24
            self._bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=True, mininterval=0.2,
                             dynamic_ncols=sized, ncols=None if sized else 80, nrows=None if sized else 24)

    @property
    def active(self) -> bool:
        """A bar is being drawn."""
        return self._bar is not None

    def update_to(self, n: float, note: str = "") -> None:
        """Set the count to ``n`` (never backwards) and the text after the bar."""
        if self._bar is None:
            return
        if note:
            self._bar.set_postfix_str(note, refresh=False)  # shown by the update's refresh
        if n > self._bar.n:
            self._bar.update(n - self._bar.n)

    def advance(self, k: float = 1, note: str = "") -> None:
        """Add ``k`` to the count."""
        if self._bar is not None:
            self.update_to(self._bar.n + k, note)

    def close(self) -> None:
        """Finish the bar's line."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Bar:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()
