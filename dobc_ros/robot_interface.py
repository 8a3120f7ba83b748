"""The robot interface (``robot_interface: joint_states``), without ROS: conversions and the command rules.

A robot speaks ros2_control's conventions (docs/ROBOTS.md, "The robot interface"):

* **state in**: ``sensor_msgs/msg/JointState`` on ``joint_states_topic`` (joint_state_broadcaster's
  ``/joint_states``). The controlled joints ``joints`` are matched by name: the message may carry more
  joints and any order. ``position`` -> q = x_1, ``velocity`` -> q' = x_2 (n = 2), each of length m in
  ``joints`` order; the sample's stamp is ``header.stamp``.
* **command out**: ``std_msgs/msg/Float64MultiArray`` on ``command_topic`` (forward_command_controller's
  ``/effort_controller/commands``): the saturated torque u, m entries in ``joints`` order.

The Float64MultiArray has no stamp. **Matching** (lockstep, :class:`CommandOrder`): the controller
publishes exactly one command per state sample stamp (a re-sent state is answered again on the dobc
topics but never on ``command_topic``), so the robot takes the first command it receives after
publishing sample k as the answer to sample k, steps, and publishes k + 1; a command that arrives while
no published sample waits for one is refused (``command without a state sample``). Real time
(:class:`CommandHold`): the newest command is applied with a zero-order hold from the tick after it
arrives, as forward_command_controller holds it; zero before the first.

Malformed messages raise :class:`dobc_ros.messages.MessageError` with ``<cause>: <detail>`` (the cause
keys the node's refusal counters): ``missing joint``, ``duplicate joint``, ``wrong size``, ``non-finite
value``, ``absurd magnitude``, ``malformed stamp``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dobc_ros.core.saturation import saturate
from dobc_ros.messages import MAGNITUDE_LIMIT, MessageError, ns_to_stamp, stamp_to_ns

Array = NDArray[np.float64]

#: the two values of ``robot_interface``
INTERFACES = ("dobc", "joint_states")


def _checked(what: str, values: Array) -> Array:
    if not np.all(np.isfinite(values)):
        raise MessageError(f"non-finite value: {what} {values.tolist()}")
    if np.any(np.abs(values) > MAGNITUDE_LIMIT):
        raise MessageError(f"absurd magnitude: {what} max {float(np.max(np.abs(values))):.3g} > {MAGNITUDE_LIMIT:g}")
    return values


def from_joint_state(msg: Any, joints: Sequence[str]) -> tuple[int, Array]:
    """A robot's JointState -> ``(stamp_ns, x)``, ``x = [q; q']`` of ``joints`` in that order, shape (2 m,).

    ``msg.name`` may list more joints than ``joints``, in any order; ``position`` and ``velocity`` must
    each have one entry per name.

    Raises
    ------
    MessageError
        A controlled joint missing or named twice, ``position``/``velocity`` not as long as ``name``,
        a non-finite or absurd value of a controlled joint, a stamp whose nanosec is not below 1e9.
    """
    names = list(msg.name)
    pos, vel = np.asarray(msg.position, dtype=float), np.asarray(msg.velocity, dtype=float)
    if pos.size != len(names) or vel.size != len(names):
        raise MessageError(f"wrong size: {len(names)} names, {pos.size} positions, {vel.size} velocities")
    index = []
    for j in joints:
        count = names.count(j)
        if count == 0:
            raise MessageError(f"missing joint: {j!r} not in {names[:8]}")
        if count > 1:
            raise MessageError(f"duplicate joint: {j!r} named {count} times")
        index.append(names.index(j))
    x = _checked("of joints", np.concatenate((pos[index], vel[index])))
    if not 0 <= int(msg.header.stamp.nanosec) < 1_000_000_000:
        raise MessageError(f"malformed stamp: nanosec {int(msg.header.stamp.nanosec)} is not < 1e9")
    return stamp_to_ns(msg.header.stamp), x


def to_joint_state(msg: Any, joints: Sequence[str], x: Array, effort: Array, stamp_ns: int) -> Any:
    """Fill a JointState ``msg`` as a robot publishes it: ``name = joints``, ``position = q``, ``velocity = q'``,
    ``effort`` (m,) [N m or N], stamped ``stamp_ns``; return it."""
    m = len(joints)
    ns_to_stamp(stamp_ns, msg.header.stamp)
    msg.name = list(joints)
    xs = np.asarray(x, dtype=float).tolist()
    msg.position, msg.velocity = xs[:m], xs[m:]
    msg.effort = np.asarray(effort, dtype=float).tolist()
    return msg


def to_command(msg: Any, u: Array) -> Any:
    """Fill a Float64MultiArray ``msg`` with the torques ``u`` (m,) in ``joints`` order (no layout: a flat
    vector, as forward_command_controller reads it); return it."""
    msg.data = np.asarray(u, dtype=float).tolist()
    return msg


def from_command(msg: Any, m: int) -> Array:
    """A Float64MultiArray command -> ``u``, shape (m,).

    Raises
    ------
    MessageError
        Not m entries, a non-finite or absurd entry.
    """
    u = np.asarray(msg.data, dtype=float)
    if u.size != m:
        raise MessageError(f"wrong size: {u.size} values, expected {m} (one per joint)")
    return _checked("in the command", u)


@dataclass
class CommandOrder:
    """Lockstep, the robot's side: which received command answers which published sample (module docstring)."""

    #: the stamp of the published sample that waits for its command, None when none waits
    waiting: int | None = None

    def published(self, stamp_ns: int) -> None:
        """Sample ``stamp_ns`` went out (a re-send of the waiting sample changes nothing)."""
        self.waiting = stamp_ns

    def answer(self) -> int | None:
        """A command arrived: the stamp of the sample it answers (then none waits), or None (refuse it)."""
        stamp, self.waiting = self.waiting, None
        return stamp


@dataclass
class CommandHold:
    """Real time, the robot's side: the newest command, held (zero-order hold); ``zeros`` before the first."""

    zeros: Array
    value: Array | None = None
    received: float | None = None
    count: int = 0

    def offer(self, u: Array, now: float) -> None:
        """Keep ``u`` (received at steady time ``now`` [s]) as the command applied from the next tick."""
        self.value, self.received, self.count = u, now, self.count + 1

    def input(self) -> Array:
        """The torque to apply over the next period."""
        return self.zeros if self.value is None else self.value

    def age(self, now: float) -> float:
        """Seconds since the newest command (-1 before the first)."""
        return -1.0 if self.received is None else now - self.received


@dataclass
class StaleStop:
    """The controller's safe stop on the robot interface: when the state goes stale it sends zero torque
    ONCE and then nothing until a fresh state sample is computed (a robot must not hold a torque)."""

    stopped: bool = False
    stops: int = field(default=0)

    def stale(self) -> bool:
        """The state is stale at a watchdog check: True once (publish the zero command now), then False."""
        if self.stopped:
            return False
        self.stopped, self.stops = True, self.stops + 1
        return True

    def fresh(self) -> None:
        """A fresh state sample is being computed: commanding again."""
        self.stopped = False


def saturate_command(v: Array, lower: Sequence[float], upper: Sequence[float]) -> Array:
    """The torque the controller sends in this mode: ``v`` clipped to ``[lower, upper]`` (eq. 40), shape (m,)."""
    return saturate(np.asarray(v, dtype=float), np.asarray(lower, dtype=float), np.asarray(upper, dtype=float))
