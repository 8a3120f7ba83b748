"""Creating and spinning the nodes of one process: the executor choice, sliced spinning, exit codes."""

from __future__ import annotations

import gc
import inspect
import os
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.task import Future

from dobc_ros.core.errors import ConfigError
from dobc_ros.exit_codes import ExitCode

#: longest single wait of :func:`spin_until` [s]
SPIN_SLICE = 0.5


class FinishingNode(Protocol):
    """A node that says when it is done (``finished`` holds its exit code) and publishes a last /diagnostics."""

    finished: Future

    def publish_diagnostics(self, final: bool = False) -> None: ...


def plain_callback(fn: Callable[[], Any]) -> Callable[[], Any]:
    """``fn`` as a plain function of no arguments with a precomputed signature, for a timer.

    rclpy's EventsExecutor (rclpy 9.1) calls ``inspect.signature`` on a timer's callback at every call (to see
    whether it takes a TimerInfo); for a bound method that costs ~3-30 us (load-dependent), for this wrapper a
    few attribute reads. Three timers run at the control rate (the plant's clock, two watchdogs)."""
    def call() -> Any:
        return fn()
    call.__signature__ = inspect.Signature()  # type: ignore[attr-defined]
    return call


def freeze_startup_objects() -> None:
    """Collect once, then move every object alive (modules, classes, the nodes: ~10^5 after the imports) to the
    permanent generation (``gc.freeze``): a full collection no longer walks them. Without this, Python's
    generation-2 collections paused a composed real-time process for 14-29 ms (measured with gc.callbacks,
    docs/PERFORMANCE.md), more than 5 periods at 200 Hz; cycles created later are still collected."""
    gc.collect()
    gc.freeze()


def make_executor() -> Any:
    """rclpy's EventsExecutor (default), or the SingleThreadedExecutor with ``DOBC_EXECUTOR=single``.

    The EventsExecutor was chosen from the measurements in docs/PERFORMANCE.md ("Executors"): about 2x the
    lockstep throughput, and in real time the only one that holds 1 kHz here. Any other value is an error.
    """
    choice = os.environ.get("DOBC_EXECUTOR", "events")
    if choice == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if choice == "single":
        return rclpy.executors.SingleThreadedExecutor()
    raise ConfigError(f"DOBC_EXECUTOR must be 'events' or 'single', got {choice!r}")


def spin_until(executor: Any, future: Future) -> None:
    """Spin ``executor`` until ``future`` is done or the context shuts down, in slices of :data:`SPIN_SLICE` s:
    rclpy's EventsExecutor (rclpy 9.1, Kilted) never dispatches anything when spun without a timeout (it
    busy-waits and ignores SIGINT); slicing costs nothing measurable with either executor (docs/PERFORMANCE.md)."""
    while rclpy.ok() and not future.done():
        executor.spin_until_future_complete(future, timeout_sec=SPIN_SLICE)


def _spin_first(nodes: Sequence[FinishingNode]) -> int:
    executor = make_executor()
    first: Future = Future()

    def pass_on(done: Future) -> None:
        if not first.done():
            first.set_result(done.result())

    for node in nodes:
        executor.add_node(node)
        node.finished.add_done_callback(pass_on)
    spin_until(executor, first)
    if first.done():
        _drain(nodes)
    return int(first.result() or 0) if first.done() else ExitCode.OK


def _drain(nodes: Sequence[FinishingNode], seconds: float = 1.0) -> None:
    """Wait (up to ``seconds`` in all) until every node's publishers are acknowledged: in a composed process the
    first node to finish ends the others, whose last messages (the controller's last command) must still go out."""
    end = time.monotonic() + seconds
    for node in nodes:
        for pub in getattr(node, "publishers", []):
            try:
                pub.wait_for_all_acked(Duration(seconds=max(0.0, end - time.monotonic())))
            except Exception:  # noqa: BLE001 - best effort at shutdown
                pass


def raced_shutdown(exc: BaseException, context_ok: bool) -> bool:
    """Whether ``exc``, raised out of a callback, is only the interrupt's doing: SIGINT makes rclpy shut the context
    down, and a callback already running then fails to publish with "context is invalid" (seen once in CI: the plant
    stopped mid-step, exit 70 instead of 0). Only with the context no longer ``ok``."""
    return not context_ok and "context is invalid" in str(exc)


def run_nodes(factories: Sequence[Callable[[], FinishingNode]], args: list[str] | None = None) -> int:
    """Create the nodes in one process and spin them on one executor until the first finishes; its code is
    returned (:class:`ExitCode`: OK finished or interrupted, ERROR bad parameters, DIVERGED, SOFTWARE a bug).
    One factory is one node's process; several are the composed process (:mod:`dobc_ros.nodes.composed`)."""
    rclpy.init(args=args)
    nodes: list[FinishingNode] = []
    code: int = ExitCode.OK
    try:
        for factory in factories:
            nodes.append(factory())
        freeze_startup_objects()
        code = _spin_first(nodes)
    except (ConfigError, InvalidParameterValueException, InvalidParameterTypeException) as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = ExitCode.ERROR
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        code = ExitCode.OK
    except Exception as exc:  # noqa: BLE001 - a bug: say so with the traceback and a distinct exit code
        if raced_shutdown(exc, rclpy.ok()):
            code = ExitCode.OK  # interrupted: the signal shut the context down while a callback was publishing
        else:
            traceback.print_exc()
            code = ExitCode.SOFTWARE
    finally:
        for node in nodes:
            try:
                node.publish_diagnostics(final=True)
            except Exception:  # noqa: BLE001 - the context may already be invalid at shutdown
                pass
            if isinstance(node, Node):
                node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return int(code)
