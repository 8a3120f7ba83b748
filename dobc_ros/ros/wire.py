"""JointState on the wire without per-message conversion: a serialised template per label set (issue 15).

Every loop message of one topic has the same labels, an empty ``frame_id`` and empty ``velocity`` /
``effort``: only the stamp and the ``position`` values change. :class:`JointStateCodec` writes one such
message in CDR once (:func:`cdr_template`; rclpy deserialises it to the same message, tested) and then

* :meth:`~JointStateCodec.encode` writes the stamp and the values into a copy of those bytes (no Python
  message object, no Python-to-C conversion of the label strings, no serialisation), for
  ``Publisher.publish(bytes)``;
* :meth:`~JointStateCodec.decode` reads a message taken raw (``create_subscription(..., raw=True)``): when
  everything but the stamp and the values is byte-for-byte the template's (same labels, empty frame_id,
  velocity, effort, the same CDR encapsulation), stamp and values are read in place; anything else is
  deserialised and checked by :func:`dobc_ros.messages.from_msg` as before, so a foreign publisher's message
  (another frame_id, other labels, a big-endian peer) is accepted or refused exactly as before, with the same
  causes.

Both paths apply the same value checks (:func:`dobc_ros.messages.check_values`), so a value is accepted or
refused the same way; the values are float64 both ways, so lockstep stays bit-exact.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from dobc_ros.messages import Array, MessageError, check_values, from_msg

_STAMP = struct.Struct("<iI")


def _align(buf: bytearray, n: int) -> None:
    """Zero padding up to a multiple of ``n`` bytes, counted after the 4-byte encapsulation header (CDR)."""
    buf += bytes(-(len(buf) - 4) % n)


def cdr_template(labels: Sequence[str]) -> tuple[bytes, int]:
    """A little-endian CDR JointState with ``labels``, zero values, stamp 0, empty frame_id, velocity and effort
    (padding zeroed), and the byte offset of ``position[0]``.

    Written here rather than taken from ``rclpy.serialization.serialize_message``, whose buffer carries
    uninitialised padding and trailing bytes (rosbags refuses such a message: "CDR message size mismatch").
    """
    buf = bytearray(b"\x00\x01\x00\x00")  # CDR_LE, no options
    buf += _STAMP.pack(0, 0)
    buf += struct.pack("<I", 1) + b"\x00"  # frame_id ""
    _align(buf, 4)
    buf += struct.pack("<I", len(labels))
    for name in labels:
        data = name.encode() + b"\x00"
        buf += struct.pack("<I", len(data)) + data
        _align(buf, 4)
    buf += struct.pack("<I", len(labels))
    _align(buf, 8)
    at = len(buf)
    buf += bytes(8 * len(labels))
    buf += struct.pack("<II", 0, 0)  # velocity, effort: empty
    return bytes(buf), at


class JointStateCodec:
    """Serialised JointState messages of one label set (shape of ``values``: ``(len(labels),)``).

    Parameters
    ----------
    labels : sequence of str
        The ``name`` of every message of this topic (:mod:`dobc_ros.core.labels`).
    """

    def __init__(self, labels: Sequence[str]) -> None:
        self.labels = list(labels)
        self.template, self.values_at = cdr_template(self.labels)
        k = len(self.labels)
        self._end = self.values_at + 8 * k
        self._fixed_head = self.template[12:self.values_at]  # frame_id, names, position length (and padding)
        self._fixed_tail = self.template[self._end:]  # empty velocity and effort

    def encode(self, values: Array, stamp_ns: int) -> bytes:
        """The serialised message with ``values`` (shape (k,), float64) stamped ``stamp_ns`` (>= 0)."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        v = np.ascontiguousarray(values, dtype="<f8").reshape(-1)
        if v.size != len(self.labels):
            raise ValueError(f"{v.size} values for {len(self.labels)} labels")
        return b"".join((self.template[:4], _STAMP.pack(sec, nsec), self._fixed_head, v.tobytes(), self._fixed_tail))

    def decode(self, raw: bytes) -> tuple[int, Array]:
        """``(stamp_ns, values)`` of a serialised JointState, checked as :func:`dobc_ros.messages.from_msg` does.

        Raises
        ------
        MessageError
            As :func:`dobc_ros.messages.from_msg`.
        """
        if (len(raw) == len(self.template) and raw[:4] == self.template[:4]
                and raw[12:self.values_at] == self._fixed_head and raw[self._end:] == self._fixed_tail):
            sec, nsec = _STAMP.unpack_from(raw, 4)
            if not 0 <= nsec < 1_000_000_000:
                raise MessageError(f"malformed stamp: nanosec {nsec} is not < 1e9")
            values = np.frombuffer(raw, dtype="<f8", count=len(self.labels), offset=self.values_at).astype(float)
            check_values(values)
            return sec * 1_000_000_000 + nsec, values
        return from_msg(deserialize_message(raw, JointState), self.labels)


def decode_any(raw: bytes | Any, codec: JointStateCodec) -> tuple[int, Array]:
    """:meth:`JointStateCodec.decode` for raw bytes, :func:`dobc_ros.messages.from_msg` for a message object."""
    return codec.decode(raw) if isinstance(raw, bytes) else from_msg(raw, codec.labels)
