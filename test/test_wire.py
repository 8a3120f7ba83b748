"""dobc_ros.ros.wire: the template codec writes what rclpy's serializer writes, and reads like from_msg.

The oracle is rclpy's own serialisation (``serialize_message`` / ``deserialize_message``) and
:func:`dobc_ros.messages.from_msg`: the codec must produce the same bytes and accept or refuse the same
messages with the same causes.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from dobc_ros.core.labels import reference_labels, state_labels, weight_labels  # noqa: E402
from dobc_ros.messages import MessageError, from_msg, to_msg  # noqa: E402
from dobc_ros.ros.wire import JointStateCodec  # noqa: E402

try:
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_HUMBLE)
except ImportError:  # the bag extra is optional
    typestore = None

LABEL_SETS = [state_labels(2, 2), reference_labels(2, 2), ["v_1"], weight_labels(9, 2)]


def _msg(values, labels, stamp_ns):
    return to_msg(JointState(), np.asarray(values, dtype=float), labels, stamp_ns)


@pytest.mark.parametrize("labels", LABEL_SETS, ids=lambda lb: f"{len(lb)} labels")
def test_encoded_bytes_deserialise_to_the_message(labels):
    """rclpy and rosbags (what bags are read with) both read the encoded bytes as the message to_msg fills."""
    rng = np.random.default_rng(len(labels))
    codec = JointStateCodec(labels)
    for stamp in (0, 1, 999_999_999, 1_797_357_715_473_267_459, 5 * 10**9 + 7):
        v = rng.normal(scale=1e3, size=len(labels))
        raw = codec.encode(v, stamp)
        assert deserialize_message(raw, JointState) == _msg(v, labels, stamp)
        if typestore is not None:
            m = typestore.deserialize_cdr(raw, "sensor_msgs/msg/JointState")
            assert (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, list(m.name), m.header.frame_id) == (stamp, labels, "")
            assert np.array_equal(m.position, v) and len(m.velocity) == len(m.effort) == 0


@pytest.mark.parametrize("labels", LABEL_SETS, ids=lambda lb: f"{len(lb)} labels")
def test_decode_round_trip_bit_exact(labels):
    codec = JointStateCodec(labels)
    v = np.random.default_rng(3).normal(size=len(labels)) * np.logspace(-300, 11, len(labels))
    stamp, got = codec.decode(bytes(serialize_message(_msg(v, labels, 123_456_789_012))))
    assert stamp == 123_456_789_012 and got.dtype == np.float64 and np.array_equal(got, v)
    got[0] = 1.0  # the values are the receiver's own (writable) array


def _cause(fn):
    try:
        fn()
    except MessageError as exc:
        return str(exc).split(":")[0]
    return None


@pytest.mark.parametrize("case", ["ok", "nan", "inf", "absurd", "wrong labels", "missing labels", "wrong size",
                                  "empty", "frame_id", "bad nanosec", "velocity"])
def test_decode_accepts_and_refuses_as_from_msg(case):
    labels = state_labels(2, 2)
    codec = JointStateCodec(labels)
    msg = _msg([0.1, -0.2, 0.3, 0.4], labels, 42)
    if case in ("nan", "inf", "absurd"):
        msg.position = [0.1, {"nan": float("nan"), "inf": float("-inf"), "absurd": 3e12}[case], 0.3, 0.4]
    elif case == "wrong labels":
        msg.name = ["a", "b", "c", "d"]
    elif case == "missing labels":
        msg.name = []
    elif case == "wrong size":
        msg.position, msg.name = [0.1, 0.2, 0.3], labels[:3]
    elif case == "empty":
        msg.position, msg.name = [], []
    elif case == "frame_id":
        msg.header.frame_id = "base"  # another publisher's layout: the slow path, same answer
    elif case == "bad nanosec":
        msg.header.stamp.nanosec = 1_500_000_000
    elif case == "velocity":
        msg.velocity = [1.0, 2.0, 3.0, 4.0]
    raw = bytes(serialize_message(msg))
    expected = _cause(lambda: from_msg(deserialize_message(raw, JointState), labels))
    assert _cause(lambda: codec.decode(raw)) == expected
    if case in ("ok", "nan", "inf", "absurd", "bad nanosec"):  # the same through the in-place path (own encoding)
        own = bytearray(codec.encode(np.asarray(msg.position, dtype=float), 0))
        own[4:12] = raw[4:12]
        assert _cause(lambda: codec.decode(bytes(own))) == expected
    assert (expected is None) == (case in ("ok", "frame_id", "velocity"))
    if expected is None:
        stamp, values = codec.decode(raw)
        assert (stamp, values.tolist()) == (42, [0.1, -0.2, 0.3, 0.4])
