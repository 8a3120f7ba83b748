"""A robot the controller was not written for: its own dynamics, its own rate, only /joint_states and a command.

Run as ``python test/independent_robot.py OUT.json SECONDS [--rate HZ] [--silent-after S]``. Nothing of
dobc_ros is imported: this is what a robot driver looks like from the outside.

* Dynamics (plain numpy, written here from the textbook form of a planar two-link arm with viscous joint
  damping and an offset payload angle; not the project's plant code, and other numbers than its model):
  ``M(q) q'' + c(q, q') + b q' = tau``, integrated with semi-implicit Euler at 1 kHz inside each period.
* It publishes ``/joint_states`` (sensor_msgs/JointState, stamped with the system clock) at ``--rate``
  with four joints in a shuffled order: ``gripper`` and ``base_yaw`` (not controlled: they move on
  their own) around ``elbow`` and ``shoulder``; position, velocity and effort.
* It takes ``/effort_controller/commands`` (std_msgs/Float64MultiArray, [tau_shoulder, tau_elbow]),
  clips each to its own limits and holds it (what ros2_control's forward_command_controller does).
* ``--silent-after S``: stops publishing (the robot's driver froze) after S s but keeps listening.
* ``--partial-every N``: every N-th sample also publishes a JointState of the gripper alone (as a robot whose
  gripper has its own broadcaster does): a message without the controlled joints, which must be refused.

At the end it writes OUT.json: the published states (t, q, q'), every command received (t, data),
and the time it went silent.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

M1, M2, L1, LC1, LC2, I1, I2, OFFSET = 1.2, 2.3, 1.0, 0.5, 0.6, 0.15, 0.3, 0.5  # kg, m, kg m^2, rad
DAMPING = np.array([0.4, 0.3])  # N m s/rad
LIMIT = np.array([40.0, 20.0])  # N m
SUBSTEP = 0.001  # s


def acceleration(q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """q'' of the arm: M(q) q'' = tau - c(q, q') - b q'."""
    a = M2 * L1 * LC2
    cos, sin = math.cos(q[1] - OFFSET), math.sin(q[1] - OFFSET)
    m22 = I2 + M2 * LC2 ** 2
    m12 = m22 + a * cos
    m11 = I1 + M1 * LC1 ** 2 + I2 + M2 * (L1 ** 2 + LC2 ** 2) + 2 * a * cos
    c = np.array([-a * sin * (2 * dq[0] * dq[1] + dq[1] ** 2), a * sin * dq[0] ** 2])
    rhs = tau - c - DAMPING * dq
    return np.linalg.solve(np.array([[m11, m12], [m12, m22]]), rhs)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("seconds", type=float)
    ap.add_argument("--rate", type=float, default=250.0)
    ap.add_argument("--silent-after", type=float, default=math.inf)
    ap.add_argument("--partial-every", type=int, default=0)
    a = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("independent_robot")
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)
    pub = node.create_publisher(JointState, "/joint_states", qos)
    q, dq, tau = np.zeros(2), np.zeros(2), np.zeros(2)
    log: dict = {"states": [], "commands": [], "silent_at": None}
    t0 = time.monotonic()

    def on_command(msg: Float64MultiArray) -> None:
        nonlocal tau
        data = list(msg.data)
        log["commands"].append([time.monotonic() - t0, data])
        if len(data) == 2 and all(math.isfinite(v) for v in data):
            tau = np.clip(np.array(data), -LIMIT, LIMIT)

    node.create_subscription(Float64MultiArray, "/effort_controller/commands", on_command, qos)
    period = 1.0 / a.rate
    substeps = max(1, int(round(period / SUBSTEP)))
    state = {"k": 0}

    def tick() -> None:
        nonlocal q, dq
        t = time.monotonic() - t0
        if t >= a.silent_after:
            if log["silent_at"] is None:
                log["silent_at"] = t
            return
        if state["k"] > 0:  # the first sample is the initial state
            h = period / substeps
            for _ in range(substeps):
                dq = dq + h * acceleration(q, dq, tau)
                q = q + h * dq
        state["k"] += 1
        msg = JointState()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.name = ["gripper", "elbow", "base_yaw", "shoulder"]
        msg.position = [0.01 * math.sin(t), float(q[1]), 0.3, float(q[0])]
        msg.velocity = [0.01 * math.cos(t), float(dq[1]), 0.0, float(dq[0])]
        msg.effort = [0.0, float(tau[1]), 0.0, float(tau[0])]
        pub.publish(msg)
        if a.partial_every and state["k"] % a.partial_every == 0:
            gripper = JointState(name=["gripper"], position=[0.0], velocity=[0.0], effort=[0.0])
            gripper.header.stamp = msg.header.stamp
            pub.publish(gripper)
        log["states"].append([t, float(q[0]), float(q[1]), float(dq[0]), float(dq[1])])

    # wait until three subscribers (observer, controller, reference generator) and the command publisher are up
    while (pub.get_subscription_count() < 3 or node.count_publishers("/effort_controller/commands") < 1) \
            and time.monotonic() - t0 < 60:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)
    t0 = time.monotonic()
    node.create_timer(period, tick)
    end = t0 + a.seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    with open(a.out, "w") as fh:
        json.dump(log, fh)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
