"""Join-delivery probe (issue 15, goal 3): does a joining participant stop a *subscriber's* deliveries?

``bench/rt_joiners.py`` runs with a scratch probe in each node process (publishes, subscription callbacks and
the main thread's frames, every ~1 ms) showed that the watchdog trips at a join are windows of ~335 ms in which a
whole node process gets no subscription callback while its timers run and its executor idles, and the plant
publishes on time. ``join_stall_probe.py`` watched a publisher's timer, which stays on time; this one watches a
subscriber. Two child processes under ``chrt -f 20``: a publisher of a 4-value JointState at ``--rate`` (the
nodes' executor and loop QoS) and a subscriber (``--executor events``: the nodes' EventsExecutor, or
``single``: rclpy's SingleThreadedExecutor) that records every arrival (raw, as the nodes take them), with
``--extra K`` more publishers and subscriptions on its node (a node's endpoint count). The parent, at normal
scheduling, starts ``--joins`` plain rclpy subscribers of the topic, one every ``--every`` s, each living 2 s.
Printed: the subscriber's arrival gaps above 5 periods, and the joins' start times (both on the epoch clock).

Usage::

    ROS_DOMAIN_ID=173 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST python bench/prototypes/join_delivery_probe.py \\
        --executor events --joins 8
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np
from join_stall_probe import JOINER  # the same joiner (this directory is on sys.path when run as a script)


def _executor(kind: str):  # noqa: ANN202 - rclpy's executors are untyped
    import rclpy

    from dobc_ros.ros.executor import make_executor
    return make_executor() if kind == "events" else rclpy.executors.SingleThreadedExecutor()


def _spin(ex, seconds: float) -> None:  # noqa: ANN001
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.1)


def publisher(seconds: float, rate: float) -> None:
    import rclpy
    from rclpy.clock import Clock, ClockType
    from sensor_msgs.msg import JointState

    from dobc_ros.ros.topics import LOOP_QOS
    rclpy.init()
    node = rclpy.create_node("pub")
    pub = node.create_publisher(JointState, "/t", LOOP_QOS)
    msg = JointState(name=["a", "b", "c", "d"], position=[0.0] * 4)
    node.create_timer(1.0 / rate, lambda: pub.publish(msg), clock=Clock(clock_type=ClockType.STEADY_TIME))
    ex = _executor("events")
    ex.add_node(node)
    _spin(ex, seconds)


def subscriber(seconds: float, rate: float, kind: str, extra: int) -> None:
    import rclpy
    from sensor_msgs.msg import JointState

    from dobc_ros.ros.topics import LOOP_QOS
    rclpy.init()
    node = rclpy.create_node("sub")
    arrivals: list[float] = []
    node.create_subscription(JointState, "/t", lambda m: arrivals.append(time.time()), LOOP_QOS, raw=True)
    for i in range(extra):
        node.create_publisher(JointState, f"/extra_pub_{i}", LOOP_QOS)
        node.create_subscription(JointState, f"/extra_sub_{i}", lambda m: None, LOOP_QOS, raw=True)
    ex = _executor(kind)
    ex.add_node(node)
    _spin(ex, seconds)
    a = np.array(arrivals[int(rate):])  # after the first second
    g = np.diff(a)
    limit = 5.0 / rate
    print(f"subscriber ({kind}, {extra} extra endpoint pairs): {len(a)} arrivals, gap p50 {np.median(g) * 1e3:.3f} ms, "
          f"max {g.max() * 1e3:.1f} ms; gaps > 5 periods at epoch mod 1000 [s] (end of gap), length [ms]:",
          [(round(float(a[i + 1]) % 1000, 3), round(float(g[i]) * 1e3, 1)) for i in range(len(g)) if g[i] > limit][:40],
          flush=True)


def parent(a: argparse.Namespace) -> None:
    seconds = 3.0 + a.every * a.joins + 3.0
    me = [sys.executable, __file__]
    pub = subprocess.Popen(["chrt", "-f", "20", *me, "--role", "pub", "--seconds", str(seconds + 1), "--rate", str(a.rate)])
    sub = subprocess.Popen(["chrt", "-f", "20", *me, "--role", "sub", "--seconds", str(seconds), "--rate", str(a.rate),
                            "--executor", a.executor, "--extra", str(a.extra)])
    time.sleep(3.0)
    starts = []
    joiners = []
    for _ in range(a.joins):
        starts.append(round(time.time() % 1000, 3))
        joiners.append(subprocess.Popen([sys.executable, "-c", JOINER, "2.0", "10"]))
        time.sleep(a.every)
    sub.wait()
    pub.wait()
    for j in joiners:
        j.wait()
    print("joiners started at epoch mod 1000 [s]:", starts, flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--role", choices=["parent", "pub", "sub"], default="parent")
    ap.add_argument("--seconds", type=float, default=0.0)
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--executor", choices=["events", "single"], default="events")
    ap.add_argument("--extra", type=int, default=0)
    ap.add_argument("--joins", type=int, default=8)
    ap.add_argument("--every", type=float, default=3.0)
    args = ap.parse_args()
    if args.role == "pub":
        publisher(args.seconds, args.rate)
    elif args.role == "sub":
        subscriber(args.seconds, args.rate, args.executor, args.extra)
    else:
        parent(args)
    os._exit(0)
