"""A node's /diagnostics: level and message, refused and accepted messages, and the values its parts add."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from dobc_ros.ros.topics import DIAGNOSTICS_QOS, TOPIC_DIAGNOSTICS

#: a refusal's cause (the counter key and the log rate-limit key) is at most this long
CAUSE_CHARS = 48


class RateLimitedLogger:
    """At most one log line per second per cause."""

    def __init__(self, logger: Any, interval: float = 1.0) -> None:
        self._logger = logger
        self._interval = interval
        self._last: dict[str, float] = {}
        self.suppressed: dict[str, int] = {}

    def warn(self, cause: str, text: str, level: str = "warning") -> None:
        """Log ``text`` unless ``cause`` was logged less than a second ago (then count it)."""
        now = time.monotonic()
        if now - self._last.get(cause, -1e9) >= self._interval:
            extra = self.suppressed.pop(cause, 0)
            text += f" ({extra} more suppressed)" if extra else ""
            if level == "error":  # one call site per severity: rclpy keys its log call sites by the caller's line
                self._logger.error(text)
            elif level == "info":
                self._logger.info(text)
            else:
                self._logger.warning(text)
            self._last[cause] = now
        else:
            self.suppressed[cause] = self.suppressed.get(cause, 0) + 1


class Diagnostics:
    """Counters of refused/accepted messages (a :class:`dobc_ros.sync.Counters`), the status, and the 1 Hz
    /diagnostics publisher; ``sources`` are called at each publication for more values (timing, latency)."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.rejected: dict[str, int] = {}
        self.accepted: dict[str, int] = {}
        self.values: dict[str, str] = {}
        self.level = DiagnosticStatus.OK
        self.message = "ok"
        self.sources: list[Callable[[], dict[str, str]]] = []
        self.ratelog = RateLimitedLogger(node.get_logger())
        self._pub = node.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, DIAGNOSTICS_QOS)

    def reject(self, topic: str, why: str) -> None:
        """Count and (rate-limited) log a refused message. ``why`` is ``<cause>: <detail>``; the cause (at most
        :data:`CAUSE_CHARS` characters) keys the counter and the log rate limit, the detail never does."""
        key = f"{topic}: {why.split(':')[0][:CAUSE_CHARS]}"
        self.rejected[key] = self.rejected.get(key, 0) + 1
        self.ratelog.warn(key, f"rejected message on {topic}: {why}")

    def count_old(self, topic: str) -> None:
        """Count (without a log line) a lockstep sample older than the one being processed."""
        self.rejected[f"{topic}: old sample"] = self.rejected.get(f"{topic}: old sample", 0) + 1

    def accept(self, topic: str) -> None:
        """Count a message that passed every check (``accepted[<topic>]``)."""
        self.accepted[topic] = self.accepted.get(topic, 0) + 1

    def set_status(self, level: bytes, message: str) -> None:
        """Set the level and message; a change is logged (rate-limited per message) and stamped exactly:
        ``status_since`` (wall time [s] of the change) and ``status_changes`` (how many so far)."""
        if message != self.message:
            name = {DiagnosticStatus.OK: "info", DiagnosticStatus.WARN: "warning"}.get(level, "error")
            self.ratelog.warn(f"status {message}", f"status: {message}", name)
            self.values["status_since"] = f"{time.time():.6f}"
            self.values["status_changes"] = str(int(self.values.get("status_changes", "0")) + 1)
        self.level, self.message = level, message

    def publish(self) -> None:
        """Publish one DiagnosticArray with every value, counter and source."""
        for source in self.sources:
            self.values.update(source())
        arr = DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        st = DiagnosticStatus(level=self.level, name=self.node.get_fully_qualified_name(), message=self.message,
                              hardware_id="dobc_ros")
        values = dict(self.values)
        values.update({f"rejected[{k}]": str(v) for k, v in self.rejected.items()})
        values.update({f"accepted[{k}]": str(v) for k, v in self.accepted.items()})
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr.status = [st]
        self._pub.publish(arr)
