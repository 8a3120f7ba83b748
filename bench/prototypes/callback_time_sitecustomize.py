"""Callback time probe (issue 15): put this file's folder first on PYTHONPATH as ``sitecustomize.py``.

In every Python process started with ``DOBC_CBT=<prefix>`` set, it adds up the time spent inside each
subscription callback, each timer callback and each ``Publisher.publish`` (by node and topic), and inside
the methods listed in ``DOBC_CBT_FUNCS`` (``module:Class:method`` separated by spaces); at exit it writes
``<prefix>.<pid>``: total us, calls, us per call, name, largest first. Time is ``perf_counter_ns`` (wall,
~0.1 us per reading; so preemption counts) or, with ``DOBC_CBT_CPU=1``, ``thread_time_ns`` (CPU, ~1 us per
reading here: nested wrappers then add ~2 us per call each). Inclusive times: a method inside a callback is
also in the callback's. Not for production: it patches rclpy. Used as::

    mkdir -p /tmp/cbt && cp bench/prototypes/callback_time_sitecustomize.py /tmp/cbt/sitecustomize.py
    DOBC_CBT=/tmp/cbt/out DOBC_CBT_FUNCS="dobc_ros.nodes.common:DobcNode:now dobc_ros.nodes.common:DobcNode:receive" \\
        PYTHONPATH=/tmp/cbt dobc-launch --mode realtime --composed --duration 8 --quiet
    cat /tmp/cbt/out.*

With another source tree: ``PYTHONPATH=/tmp/cbt:/tmp/tree`` and ``--config`` given (the tree has no installed
configs). Measured with it: docs/PERFORMANCE.md, "A diet of the hot path, measured from outside".
"""

from __future__ import annotations

import os

_out = os.environ.get("DOBC_CBT")
if _out:
    import atexit
    import collections
    import importlib
    import inspect
    import time
    from typing import Any

    import rclpy.node
    import rclpy.publisher

    ACC: dict[str, list[int]] = collections.defaultdict(lambda: [0, 0])
    _clock = time.thread_time_ns if os.environ.get("DOBC_CBT_CPU") else time.perf_counter_ns

    def _wrap(key: str, fn: Any) -> Any:
        acc = ACC[key]

        def timed(*args: Any, **kwargs: Any) -> Any:
            t = _clock()
            try:
                return fn(*args, **kwargs)
            finally:
                acc[0] += _clock() - t
                acc[1] += 1

        try:
            timed.__signature__ = inspect.signature(fn)  # type: ignore[attr-defined]  # rclpy inspects timer callbacks
        except (TypeError, ValueError):
            pass
        return timed

    _create_subscription = rclpy.node.Node.create_subscription
    _create_timer = rclpy.node.Node.create_timer
    _publish = rclpy.publisher.Publisher.publish

    def _subscription(self: Any, msg_type: Any, topic: str, callback: Any, *args: Any, **kwargs: Any) -> Any:
        return _create_subscription(self, msg_type, topic, _wrap(f"{self.get_name()} sub {topic}", callback), *args, **kwargs)

    def _timer(self: Any, period: float, callback: Any, *args: Any, **kwargs: Any) -> Any:
        wrapped = _wrap(f"{self.get_name()} timer {period:g}", callback) if callback is not None else None
        return _create_timer(self, period, wrapped, *args, **kwargs)

    def _publish_timed(self: Any, msg: Any) -> Any:
        t = _clock()
        try:
            return _publish(self, msg)
        finally:
            acc = ACC["publish " + self.topic_name]
            acc[0] += _clock() - t
            acc[1] += 1

    rclpy.node.Node.create_subscription = _subscription  # type: ignore[method-assign]
    rclpy.node.Node.create_timer = _timer  # type: ignore[method-assign]
    rclpy.publisher.Publisher.publish = _publish_timed  # type: ignore[method-assign]
    for _spec in os.environ.get("DOBC_CBT_FUNCS", "").split():
        _mod, _cls, _fn = _spec.split(":")
        _owner = getattr(importlib.import_module(_mod), _cls)
        setattr(_owner, _fn, _wrap(f"fn {_cls}.{_fn}", getattr(_owner, _fn)))

    def _dump() -> None:
        rows = sorted(((k, v) for k, v in ACC.items() if v[1]), key=lambda kv: -kv[1][0])
        with open(f"{_out}.{os.getpid()}", "w") as f:
            for key, (ns, n) in rows:
                f.write(f"{ns / 1e3:12.0f} us {n:8d} calls {ns / n / 1e3:8.2f} us/call  {key}\n")

    atexit.register(_dump)
