"""numpy <-> message conversions for every dobc_ros topic (fills the message objects it is given: no rclpy import).

Every loop topic carries a ``sensor_msgs/msg/JointState``:

* ``header.stamp`` is the stamp of the state sample the values belong to
  (simulation time in lockstep, ROS time in real time), so signals pair up,
  staleness shows and bags align;
* ``name`` labels every component (``x1_2``, ``dhat_1``, ``yd2_1``, ...), so
  ``echo`` output names them and a consumer can check the layout;
* ``position`` holds the float64 values, any length (any ``n`` and ``m``).

JointState is the one message in ROS 2's common_interfaces that has a stamp,
per-element names and a variable-length float64 array; std_msgs'
``Float64MultiArray`` has no header, and geometry_msgs' stamped types are fixed
3-vectors. ``velocity`` and ``effort`` stay empty.

Malformed messages raise :class:`MessageError` with the reason, written
``<cause>: <detail>``: the cause (the text before the first colon) is one of a
fixed set (``empty message``, ``wrong size``, ``missing labels``, ``labels do
not match``, ``non-finite value``, ``absurd magnitude``, ``malformed stamp``), so a node can count
and rate-limit refusals per cause; the detail names the values. The labels are
:mod:`dobc_ros.core.labels`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: values whose magnitude exceeds this are refused as absurd (they would overflow the math)
MAGNITUDE_LIMIT = 1e12


class MessageError(ValueError):
    """A message that cannot be used: wrong size, wrong labels, non-finite or absurd values."""


# ------------------------------------------------------------------ stamps

def stamp_to_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int, stamp: Any) -> Any:
    """Fill a ``builtin_interfaces/Time`` from integer nanoseconds (>= 0) and return it."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)
    return stamp


# ------------------------------------------------------------------ conversions

def to_msg(msg: Any, values: Array, labels: Sequence[str], stamp_ns: int) -> Any:
    """Fill a JointState ``msg`` with ``values`` (shape (k,)), ``labels`` and the stamp; return it."""
    ns_to_stamp(stamp_ns, msg.header.stamp)
    msg.name = list(labels)
    msg.position = np.asarray(values, dtype=float).ravel().tolist()
    return msg


def check_values(values: Array) -> None:
    """Refuse non-finite values and values above :data:`MAGNITUDE_LIMIT` in magnitude (shape (k,)).

    Raises
    ------
    MessageError
        ``non-finite value`` or ``absurd magnitude``.
    """
    peak = float(np.max(np.abs(values))) if values.size else 0.0
    if not peak <= MAGNITUDE_LIMIT:  # NaN compares false: one reduction for both checks
        if not np.all(np.isfinite(values)):
            raise MessageError("non-finite value")
        raise MessageError(f"absurd magnitude: {peak:.3g} > {MAGNITUDE_LIMIT:g}")


def from_msg(msg: Any, labels: Sequence[str]) -> tuple[int, Array]:
    """Check and unpack a JointState: returns ``(stamp_ns, values)``.

    Raises
    ------
    MessageError
        Empty, wrong size, labels missing or not matching ``labels``, values
        non-finite or above :data:`MAGNITUDE_LIMIT` in magnitude, or a stamp
        whose nanosec is not below 1e9.
    """
    values = np.asarray(msg.position, dtype=float)
    if values.size == 0:
        raise MessageError("empty message")
    if values.size != len(labels):
        raise MessageError(f"wrong size: {values.size} values, expected {len(labels)}")
    names = list(msg.name)
    if names != list(labels):
        if not names:
            raise MessageError("missing labels")
        raise MessageError(f"labels do not match: got {names[:4]}..., expected {list(labels)[:4]}...")
    check_values(values)
    if not 0 <= int(msg.header.stamp.nanosec) < 1_000_000_000:
        raise MessageError(f"malformed stamp: nanosec {int(msg.header.stamp.nanosec)} is not < 1e9")
    return stamp_to_ns(msg.header.stamp), values
