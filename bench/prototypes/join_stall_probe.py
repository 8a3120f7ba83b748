"""Join-stall probe (issue 15, goal 3): does a subscriber joining stall a bare periodic rclpy loop?

The loop (a child process, SCHED_FIFO 20 through ``chrt``): one 1 kHz steady-clock timer on the nodes' executor
(``dobc``: :func:`dobc_ros.ros.executor.make_executor`) or rclpy's SingleThreadedExecutor (``single``), publishing a
4-value JointState (the loop's QoS); it reports its timer's gaps. The parent, at normal scheduling, starts a plain
rclpy subscriber of that topic every 2 s, each living 1.5 s, and prints when. A gap of more than 5 periods a
second or two after a start (when the joiner is discovered) would be a join stall of rclpy + Fast DDS itself.

Usage::

    ROS_DOMAIN_ID=173 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST python bench/prototypes/join_stall_probe.py 6 dobc
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

#: a plain rclpy subscriber of /t: argv[1] = seconds to live, argv[2] = its reader's depth (default 100)
JOINER = r'''
import rclpy, time, sys
from sensor_msgs.msg import JointState
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
rclpy.init()
n = rclpy.create_node("joiner")
n.create_subscription(JointState, "/t", lambda m: None,
                      QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                                 depth=int(sys.argv[2]) if len(sys.argv) > 2 else 100))
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    rclpy.spin_once(n, timeout_sec=0.05)
'''


def loop(seconds: float, executor_kind: str) -> None:
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from dobc_ros.ros.executor import make_executor

    rclpy.init()
    node = rclpy.create_node("pub")
    pub = node.create_publisher(JointState, "/t", QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                                                             history=HistoryPolicy.KEEP_LAST, depth=100))
    msg = JointState(name=["a", "b", "c", "d"], position=[0.0] * 4)
    stamps: list[float] = []

    def tick() -> None:
        stamps.append(time.time())
        pub.publish(msg)

    node.create_timer(1e-3, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    ex = make_executor() if executor_kind == "dobc" else rclpy.executors.SingleThreadedExecutor()
    ex.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.1)
    s = np.array(stamps)
    g = np.diff(s)
    print(f"{type(ex).__name__}: ticks {len(s)}, gap p50 {np.median(g) * 1e3:.3f} ms, max {g.max() * 1e3:.2f} ms")
    print("gaps > 5 ms at epoch mod 1000 [s], length [ms]:",
          [(round(float(s[i + 1]) % 1000, 3), round(float(g[i]) * 1e3, 1)) for i in range(len(g)) if g[i] > 5e-3][:30])


def parent(joins: int, executor_kind: str) -> None:
    seconds = 2.0 + 2.0 * joins + 2.0
    lp = subprocess.Popen(["chrt", "-f", "20", sys.executable, __file__, "loop", str(seconds), executor_kind])
    time.sleep(2.0)
    starts = []
    for _ in range(joins):
        starts.append(round(time.time() % 1000, 3))
        subprocess.Popen([sys.executable, "-c", JOINER, "1.5"])
        time.sleep(2.0)
    lp.wait()
    print("joiners started at epoch mod 1000 [s]:", starts)


if __name__ == "__main__":
    if sys.argv[1] == "loop":
        loop(float(sys.argv[2]), sys.argv[3])
    else:
        parent(int(sys.argv[1]), sys.argv[2] if len(sys.argv) > 2 else "dobc")
    os._exit(0)
