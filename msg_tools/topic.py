"""``msg-tools topic``: list, echo and hz, in the output format of ``ros2 topic``.

The text conversions (:func:`message_to_yaml`, :func:`message_to_csv`) follow
``rosidl_runtime_py.convert`` (not installable from wheels), walking a message
with ``get_fields_and_field_types()``: YAML block style via PyYAML with the
fields in ``.msg`` order (so floats print as ``repr``, empty sequences as
``[]``, strings quoted as ``yaml.dump`` quotes them), sequences longer than
``truncate_length`` cut with ``'...'``; ``echo`` puts ``---`` after each message.
A ``--field`` that selects a non-message value prints ``str(value)`` then
``---``, as ``ros2 topic echo`` does.

:class:`HzStats` is the rate estimator of ``ros2 topic hz`` (window of
inter-arrival times, a report at most once per second of arrival time).
"""

from __future__ import annotations

import array
import math
import sys
import time
from collections import OrderedDict, deque
from collections.abc import Sequence
from typing import Any, TextIO

import numpy as np
import yaml

from .errors import UsageError, WaitTimeout, check_positive
from .graph import DEFAULT_TIMEOUT, RosSession, absolute_name, import_message_class, subscription_qos

#: ``ros2 topic echo``'s default ``--truncate-length``
DEFAULT_TRUNCATE_LENGTH = 128
#: ``ros2 topic hz``'s default ``--window``
DEFAULT_WINDOW = 10000
#: subscription depth of echo and hz (deeper than ros2's 5 so a fast lockstep loop loses nothing)
ECHO_DEPTH = 100
_SEQUENCES = (list, tuple, array.array, np.ndarray)
_SCALARS = (bool, bytes, float, int, str, np.number)


# ------------------------------------------------------------------ message -> text

def _is_message(value: Any) -> bool:
    return hasattr(value, "get_fields_and_field_types")


def _truncated(items: Any, truncate_length: int | None) -> tuple[list[Any], bool]:
    items = list(items)
    if truncate_length is not None and len(items) > truncate_length:
        return items[:truncate_length], True
    return items, False


def _convert_value(value: Any, truncate_length: int | None) -> Any:
    if isinstance(value, bytes):
        head, cut = _truncated(value, truncate_length)
        return "".join(chr(c) for c in head) + ("..." if cut else "")
    if isinstance(value, str):
        return value[:truncate_length] + "..." if truncate_length is not None and len(value) > truncate_length else value
    if isinstance(value, _SEQUENCES):
        head, cut = _truncated(value, truncate_length)
        items = [_convert_value(v, truncate_length) for v in head] + (["..."] if cut else [])
        return tuple(items) if isinstance(value, tuple) else items
    if isinstance(value, dict):
        return type(value)((_convert_value(k, None), _convert_value(v, truncate_length)) for k, v in value.items())
    if isinstance(value, np.number):
        return value.item()
    if isinstance(value, (bool, float, int)):
        return value
    return message_to_ordereddict(value, truncate_length)


def message_to_ordereddict(msg: Any, truncate_length: int | None = None) -> OrderedDict[str, Any]:
    """The fields of ``msg`` in ``.msg`` order, nested messages as nested OrderedDicts, sequences as lists."""
    return OrderedDict((name, _convert_value(getattr(msg, name), truncate_length))
                       for name in msg.get_fields_and_field_types())


class _EchoDumper(yaml.Dumper):
    """``yaml.Dumper`` that writes an OrderedDict as a plain mapping in insertion order."""


def _represent_ordereddict(dumper: yaml.Dumper, data: OrderedDict[str, Any]) -> yaml.MappingNode:
    items = [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()]
    return yaml.MappingNode("tag:yaml.org,2002:map", items)


_EchoDumper.add_representer(OrderedDict, _represent_ordereddict)


def message_to_yaml(msg: Any, truncate_length: int | None = None) -> str:
    """``msg`` as block-style YAML, exactly as ``rosidl_runtime_py.message_to_yaml`` writes it (ends with a newline)."""
    return yaml.dump(message_to_ordereddict(msg, truncate_length), Dumper=_EchoDumper, allow_unicode=True,
                     width=sys.maxsize, default_flow_style=False)


def message_to_csv(msg: Any, truncate_length: int | None = None) -> str:
    """``msg`` as one line of comma-separated values, as ``rosidl_runtime_py.message_to_csv`` writes it."""

    def to_string(value: Any) -> str:
        if isinstance(value, _SEQUENCES):
            head, cut = _truncated(value, truncate_length)
            return ",".join([to_string(v) for v in head] + (["..."] if cut else []))
        if isinstance(value, _SCALARS):
            if truncate_length is not None and isinstance(value, str) and len(value) > truncate_length:
                value = value[:truncate_length] + "..."
            elif truncate_length is not None and isinstance(value, bytes) and len(value) > truncate_length:
                value = value[:truncate_length] + b"..."
            return str(value)
        return message_to_csv(value, truncate_length)

    return ",".join(to_string(getattr(msg, name)) for name in msg.get_fields_and_field_types())


def parse_field(field: str | None) -> list[str]:
    """``"header.stamp"`` -> ``["header", "stamp"]``; ``None`` -> ``[]``.

    Raises
    ------
    UsageError
        Nothing but dots.
    """
    if field is None:
        return []
    path = [p for p in field.split(".") if p]
    if not path:
        raise UsageError(f"invalid field {field!r}")
    return path


def select_field(msg: Any, path: Sequence[str], prototype: bool = False) -> Any:
    """The sub-field of ``msg`` at ``path``; an all-digit token indexes a sequence (``position.0``).

    With ``prototype`` (``msg`` is a default-constructed message, to check
    ``path`` before any message arrives) an index into an empty sequence ends
    the check instead of failing.

    Raises
    ------
    UsageError
        No such field (the message names what it has), or an index out of range.
    """
    value = msg
    for i, token in enumerate(path):
        where = ".".join(path[:i + 1])
        if token.isdigit() and isinstance(value, _SEQUENCES):
            if prototype and len(value) == 0:
                return None
            if int(token) >= len(value):
                raise UsageError(f"invalid field {'.'.join(path)!r}: {where} is out of range (length {len(value)})")
            value = value[int(token)]
        elif _is_message(value) and token in value.get_fields_and_field_types():
            value = getattr(value, token)
        else:
            have = ", ".join(value.get_fields_and_field_types()) if _is_message(value) else "not a message"
            raise UsageError(f"invalid field {'.'.join(path)!r}: no {token!r} in {'.'.join(path[:i]) or 'the message'} ({have})")
    return value


def format_echo(value: Any, csv: bool = False, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH) -> str:
    """What ``ros2 topic echo`` prints for one (sub-)message, including the trailing newline(s)."""
    if not _is_message(value):
        return f"{value}\n---\n"
    if csv:
        return message_to_csv(value, truncate_length) + "\n"
    return message_to_yaml(value, truncate_length) + "---\n"


# ------------------------------------------------------------------ hz statistics

class HzStats:
    """Receive-rate statistics over the last ``window`` inter-arrival times (``ros2 topic hz``).

    Parameters
    ----------
    window : int
        Number of intervals kept (>= 1).
    """

    def __init__(self, window: int = DEFAULT_WINDOW) -> None:
        if window < 1:
            raise UsageError(f"window must be a positive integer, got {window}")
        self.window = window
        self.times: deque[int] = deque(maxlen=window)
        self.count = 0
        self._t0 = -1
        self._tn = 0
        self._last_printed = 0
        self._reported = -1

    def add(self, t_ns: int) -> None:
        """Record one arrival at ``t_ns`` (a clock going backwards restarts the statistics)."""
        self.count += 1
        if self._t0 < 0 or self._t0 > t_ns:
            self._t0 = self._tn = t_ns
            self.times.clear()
            return
        self.times.append(t_ns - self._tn)
        self._tn = t_ns

    def stats(self) -> tuple[float, float, float, float, int] | None:
        """``(rate [Hz], min [s], max [s], std dev [s], window)`` of the current window, or None without intervals."""
        if not self.times:
            return None
        t = np.asarray(self.times, dtype=float)
        mean = float(t.mean())
        rate = 1e9 / mean if mean > 0 else 0.0
        std = math.sqrt(float(np.mean((t - mean) ** 2)))
        return rate, float(t.min()) * 1e-9, float(t.max()) * 1e-9, std * 1e-9, len(t)

    def due(self) -> tuple[float, float, float, float, int] | None:
        """The stats if a report is due (ros2's rule: at most one per second of arrival time), else None."""
        if not self.times:
            return None
        if self._last_printed == 0:
            self._last_printed = self._tn
            return None
        if self._tn < self._last_printed + 1_000_000_000:
            return None
        self._last_printed = self._tn
        return self.report()

    def report(self) -> tuple[float, float, float, float, int] | None:
        """The stats now, marking them reported."""
        self._reported = self._tn
        return self.stats()

    def pending(self) -> bool:
        """Intervals arrived since the last report."""
        return bool(self.times) and self._tn != self._reported


def format_hz(stats: tuple[float, float, float, float, int]) -> str:
    """The two lines ``ros2 topic hz`` prints."""
    rate, lo, hi, std, n = stats
    return f"average rate: {rate:.3f}\n\tmin: {lo:.3f}s max: {hi:.3f}s std dev: {std:.5f}s window: {n}"


# ------------------------------------------------------------------ the commands (cores: they raise ToolError)

def list_topics(session: RosSession, show_types: bool = False, spin_time: float = 1.0,
                include_hidden: bool = False) -> list[str]:
    """The lines of ``topic list``: sorted names, with ``[types]`` if ``show_types``."""
    session.spin_until(lambda: False, spin_time)  # let discovery settle
    topics = session.topics(include_hidden)
    return [f"{name} [{', '.join(types)}]" if show_types else name for name, types in sorted(topics.items())]


def echo(session: RosSession, topic: str, *, once: bool = False, csv: bool = False, field: str | None = None,
         timeout: float = DEFAULT_TIMEOUT, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH,
         out: TextIO | None = None) -> int:
    """Print messages of ``topic`` until interrupted (or the first one with ``once``); return how many.

    Raises
    ------
    NotFoundError
        ``topic`` not discovered within ``timeout``.
    UsageError
        Bad topic name or ``field``.
    WaitTimeout
        ``once`` and no message within ``timeout`` after subscribing.
    """
    out = out or sys.stdout
    name = absolute_name(topic)
    path = parse_field(field)
    cls = import_message_class(session.wait_for_topic(name, timeout))
    select_field(cls(), path, prototype=True)  # a bad field name fails now, not at the first message
    printed = 0

    def on_message(msg: Any) -> None:
        nonlocal printed
        if once and printed:
            return
        out.write(format_echo(select_field(msg, path), csv, truncate_length))
        out.flush()
        printed += 1

    session.node.create_subscription(cls, name, on_message, subscription_qos(session.node, name, ECHO_DEPTH))
    if once:
        if not session.spin_until(lambda: printed > 0, timeout) and not session.stopped:
            raise WaitTimeout(f"no message on {name} within {timeout:g} s")
        return printed
    session.spin_until(lambda: False, None)
    return printed


def hz(session: RosSession, topic: str, *, window: int = DEFAULT_WINDOW, duration: float | None = None,
       timeout: float = DEFAULT_TIMEOUT, out: TextIO | None = None) -> HzStats:
    """Print the receive rate of ``topic`` once per second until interrupted or ``duration`` s; return the stats.

    The messages are not deserialised; the arrival time is the middleware's
    receive timestamp.

    Raises
    ------
    NotFoundError
        ``topic`` not discovered within ``timeout``.
    WaitTimeout
        ``duration`` given and fewer than two messages arrived in it.
    """
    check_positive(duration, "duration")
    out = out or sys.stdout
    name = absolute_name(topic)
    stats = HzStats(window)
    cls = import_message_class(session.wait_for_topic(name, timeout))
    clock = session.node.get_clock()

    def on_message(_raw: bytes, info: dict[str, Any]) -> None:
        stats.add(int(info.get("received_timestamp") or 0) or clock.now().nanoseconds)

    session.node.create_subscription(cls, name, on_message, subscription_qos(session.node, name, ECHO_DEPTH), raw=True)
    end = None if duration is None else time.monotonic() + duration

    def report() -> bool:
        due = stats.due()
        if due is not None:
            print(format_hz(due), file=out, flush=True)
        return end is not None and time.monotonic() >= end

    session.spin_until(report, None)
    if duration is not None and not session.stopped:
        if stats.count < 2:
            raise WaitTimeout(f"{stats.count} message(s) on {name} in {duration:g} s: no rate")
        if stats.pending():
            print(format_hz(stats.report()), file=out, flush=True)  # type: ignore[arg-type]
    return stats

