"""One short-lived ROS 2 session per ``msg-tools`` command, and the graph queries the commands share.

:class:`RosSession` owns an rclpy context, a hidden node (``_msg_tools_<pid>``,
not listed by ``node list``-style queries, no rosout, no parameter services)
and a single-threaded executor. It installs its own SIGINT/SIGTERM handlers
that only set a flag, so a command can finish cleanly (a recorder drains and
closes its bag) instead of being torn down inside a callback.

Every wait is bounded: discovery of a topic or a node gives up after a timeout
with :class:`~msg_tools.errors.NotFoundError`.
"""

from __future__ import annotations

import importlib
import os
import signal
import threading
import time
from collections.abc import Callable
from types import FrameType
from typing import Any

from .errors import NotFoundError, ToolError, UsageError

#: seconds to wait for a node, topic or service to be discovered
DEFAULT_TIMEOUT = 5.0
#: executor wait granularity: how quickly a signal or a deadline is noticed
POLL = 0.05


def absolute_name(name: str, what: str = "topic") -> str:
    """A fully qualified name: ``x/y`` becomes ``/x/y``.

    Raises
    ------
    UsageError
        ``name`` is not a valid ROS 2 name.
    """
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    full = name if name.startswith("/") else "/" + name
    try:
        validate_full_topic_name(full)
    except InvalidTopicNameException as exc:
        reason = str(exc).splitlines()[0] if str(exc) else "invalid"
        raise UsageError(f"invalid {what} name {name!r}: {reason}") from None
    return full


def is_hidden(name: str) -> bool:
    """A name with a token starting with ``_`` is hidden (``ros2 topic list`` leaves it out)."""
    return any(token.startswith("_") for token in name.split("/") if token)


def import_message_class(type_name: str) -> Any:
    """The rclpy message class of ``pkg/msg/Name`` (or ``pkg/Name``).

    Raises
    ------
    ToolError
        Malformed type name, or its package is not installed.
    """
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ToolError(f"malformed message type {type_name!r}")
    pkg, kind, name = parts
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError):
        raise ToolError(f"message type {type_name} is not installed (no Python module {pkg}.{kind}.{name})") from None


def subscription_qos(node: Any, topic: str, depth: int) -> Any:
    """Keep-last ``depth`` QoS compatible with every publisher of ``topic``.

    Reliable unless some publisher is best effort, transient-local only if
    every publisher is (the rule of ``ros2 topic echo`` and ``ros2 bag record``);
    reliable/volatile while no publisher is known.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    infos = node.get_publishers_info_by_topic(topic)
    best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos)
    latched = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class RosSession:
    """Context manager: rclpy context, hidden node and executor for one command.

    Parameters
    ----------
    handle_signals : bool
        Install SIGINT/SIGTERM handlers that set :attr:`stopped` (main thread only).
    """

    def __init__(self, handle_signals: bool = True) -> None:
        self.handle_signals = handle_signals
        self.stopped = False
        self._old_handlers: dict[int, Any] = {}
        self.context: Any = None
        self.node: Any = None
        self.executor: Any = None

    def __enter__(self) -> RosSession:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        if self.handle_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old_handlers[sig] = signal.signal(sig, self._on_signal)
        try:
            self.context = rclpy.Context()
            rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
            self.node = rclpy.create_node(f"_msg_tools_{os.getpid()}", context=self.context,
                                          start_parameter_services=False, enable_rosout=False)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except Exception:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        import rclpy

        if self.executor is not None:
            self.executor.shutdown(timeout_sec=1.0)
        if self.node is not None:
            self.node.destroy_node()
        if self.context is not None and self.context.ok():
            rclpy.shutdown(context=self.context)
        for sig, handler in self._old_handlers.items():
            signal.signal(sig, handler)
        self._old_handlers.clear()

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.stopped = True

    # ------------------------------------------------------------ spinning
    def spin_once(self, timeout: float = POLL) -> None:
        """Execute at most one ready callback, waiting up to ``timeout`` seconds."""
        self.executor.spin_once(timeout_sec=timeout)

    def spin_until(self, predicate: Callable[[], bool], timeout: float | None) -> bool:
        """Spin until ``predicate()`` holds (True), or ``timeout`` passes or a signal arrives (False)."""
        end = None if timeout is None else time.monotonic() + timeout
        while not predicate():
            if self.stopped or (end is not None and time.monotonic() >= end):
                return predicate()
            self.spin_once(POLL if end is None else max(0.0, min(POLL, end - time.monotonic())))
        return True

    def call(self, future: Any, timeout: float, what: str) -> Any:
        """Spin until ``future`` is done and return its result.

        Raises
        ------
        ToolError
            Not done within ``timeout`` (or interrupted), or the call raised.
        """
        from .errors import WaitTimeout

        if not self.spin_until(future.done, timeout):
            raise WaitTimeout(f"{what}: no answer within {timeout:g} s")
        exc = future.exception()
        if exc is not None:
            raise ToolError(f"{what}: {exc}")
        return future.result()

    # ------------------------------------------------------------ graph
    def topics(self, include_hidden: bool = False) -> dict[str, list[str]]:
        """Every topic in the graph and its types."""
        return {name: list(types) for name, types in self.node.get_topic_names_and_types()
                if include_hidden or not is_hidden(name)}

    def wait_for_topic(self, topic: str, timeout: float) -> str:
        """The type of ``topic`` once it is in the graph.

        Raises
        ------
        NotFoundError
            Not discovered within ``timeout`` seconds.
        ToolError
            The topic carries more than one type.
        """
        found: dict[str, list[str]] = {}

        def present() -> bool:
            found.update(self.topics(include_hidden=True))
            return topic in found

        if not self.spin_until(present, timeout):
            raise NotFoundError(f"topic {topic} not found (waited {timeout:g} s)")
        types = found[topic]
        if len(types) > 1:
            raise ToolError(f"topic {topic} carries more than one type: {', '.join(types)}")
        return types[0]

    def node_names(self) -> set[str]:
        """Fully qualified names of the visible (not hidden) nodes."""
        out = set()
        for name, ns in self.node.get_node_names_and_namespaces():
            full = (ns.rstrip("/") + "/" + name) if ns else "/" + name
            if not is_hidden(full):
                out.add(full)
        return out

    def wait_for_node(self, name: str, timeout: float) -> None:
        """Return once node ``name`` (fully qualified) is in the graph.

        Raises
        ------
        NotFoundError
            Not discovered within ``timeout`` seconds.
        """
        if not self.spin_until(lambda: name in self.node_names(), timeout):
            raise NotFoundError(f"node {name} not found (waited {timeout:g} s)")
