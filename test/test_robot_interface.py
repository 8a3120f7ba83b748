"""The robot interface's pure parts (dobc_ros/robot_interface.py): JointState by name, the command, the rules.

No ROS graph: the message classes are filled and read as a node does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from dobc_ros.messages import MessageError
from dobc_ros.robot_interface import (
    CommandHold,
    CommandOrder,
    StaleStop,
    from_command,
    from_joint_state,
    saturate_command,
    to_command,
    to_joint_state,
)

JOINTS = ["shoulder", "elbow"]


def robot_msg(names: list[str], pos: list[float], vel: list[float], sec: int = 3, nanosec: int = 250) -> JointState:
    msg = JointState(name=names, position=pos, velocity=vel)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return msg


def test_joints_are_matched_by_name_with_extra_joints_in_any_order() -> None:
    # what a robot with a gripper and a wheel publishes, in its own order
    msg = robot_msg(["wheel", "elbow", "gripper", "shoulder"], [9.0, 0.2, 7.0, 0.1], [-9.0, -0.4, -7.0, -0.3])
    stamp, x = from_joint_state(msg, JOINTS)
    assert stamp == 3_000_000_250
    assert x.tolist() == [0.1, 0.2, -0.3, -0.4]  # [q_shoulder, q_elbow, q'_shoulder, q'_elbow]
    assert from_joint_state(msg, ["elbow", "shoulder"])[1].tolist() == [0.2, 0.1, -0.4, -0.3]


def test_effort_may_be_empty_and_is_ignored() -> None:
    msg = robot_msg(JOINTS, [0.1, 0.2], [0.3, 0.4])
    msg.effort = []
    assert from_joint_state(msg, JOINTS)[1].tolist() == [0.1, 0.2, 0.3, 0.4]


@pytest.mark.parametrize(("names", "pos", "vel", "cause"), [
    (["shoulder", "wrist"], [0.1, 0.2], [0.0, 0.0], "missing joint"),
    (["shoulder", "elbow", "elbow"], [0.1, 0.2, 0.3], [0.0, 0.0, 0.0], "duplicate joint"),
    (["shoulder", "elbow"], [0.1], [0.0, 0.0], "wrong size"),
    (["shoulder", "elbow"], [0.1, 0.2], [], "wrong size"),  # a robot that publishes no velocity
    (["shoulder", "elbow"], [0.1, math.nan], [0.0, 0.0], "non-finite value"),
    (["shoulder", "elbow"], [0.1, 0.2], [math.inf, 0.0], "non-finite value"),
    (["shoulder", "elbow"], [0.1, 0.2], [1e13, 0.0], "absurd magnitude"),
])
def test_a_bad_robot_message_is_refused_with_its_cause(names: list[str], pos: list[float], vel: list[float],
                                                       cause: str) -> None:
    with pytest.raises(MessageError) as info:
        from_joint_state(robot_msg(names, pos, vel), JOINTS)
    assert str(info.value).split(":")[0] == cause


def test_a_non_finite_value_of_a_joint_we_do_not_control_is_not_our_business() -> None:
    msg = robot_msg(["wheel", "shoulder", "elbow"], [math.nan, 0.1, 0.2], [math.nan, 0.0, 0.0])
    assert from_joint_state(msg, JOINTS)[1].tolist() == [0.1, 0.2, 0.0, 0.0]


def test_the_robot_message_round_trips_and_carries_effort() -> None:
    x = np.array([0.1, -0.2, 0.3, -0.4])
    msg = to_joint_state(JointState(), JOINTS, x, np.array([1.5, -2.5]), 12_000_000_001)
    assert list(msg.name) == JOINTS and list(msg.effort) == [1.5, -2.5]
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 1)
    stamp, back = from_joint_state(msg, JOINTS)
    assert stamp == 12_000_000_001 and back.tolist() == x.tolist()


def test_command_message() -> None:
    msg = to_command(Float64MultiArray(), np.array([3.0, -4.0]))
    assert list(msg.data) == [3.0, -4.0] and not msg.layout.dim  # flat, as forward_command_controller reads it
    assert from_command(msg, 2).tolist() == [3.0, -4.0]
    for data, cause in (([1.0], "wrong size"), ([1.0, math.nan], "non-finite value")):
        with pytest.raises(MessageError, match=f"^{cause}"):
            from_command(Float64MultiArray(data=data), 2)


def test_the_controller_saturates_its_command_itself() -> None:
    assert saturate_command(np.array([50.0, -30.0]), [-40.0, -20.0], [40.0, 20.0]).tolist() == [40.0, -20.0]
    assert saturate_command(np.array([1.0, -2.0]), [-40.0, -20.0], [40.0, 20.0]).tolist() == [1.0, -2.0]


def test_command_order_one_command_answers_the_sample_that_waits() -> None:
    order = CommandOrder()
    assert order.answer() is None  # a command before any state: refused
    order.published(0)
    order.published(0)  # a re-send of the waiting sample
    assert order.answer() == 0
    assert order.answer() is None  # a second command for sample 0 would be taken for nothing: refused
    order.published(10)
    assert order.answer() == 10


def test_command_hold_is_a_zero_order_hold_with_zero_before_the_first() -> None:
    hold = CommandHold(np.zeros(2))
    assert hold.input().tolist() == [0.0, 0.0] and hold.age(5.0) == -1.0
    hold.offer(np.array([1.0, 2.0]), 1.0)
    assert hold.input().tolist() == [1.0, 2.0] and hold.age(1.5) == 0.5
    assert hold.input().tolist() == [1.0, 2.0]  # held, however old


def test_stale_stop_sends_one_zero_command_then_silence_until_fresh() -> None:
    stop = StaleStop()
    assert [stop.stale() for _ in range(5)] == [True, False, False, False, False]
    stop.fresh()
    assert stop.stale() is True and stop.stops == 2


def test_the_robot_interface_needs_the_joints_named_and_n_2():
    from dobc_ros.core.config import validate
    from dobc_ros.core.errors import ConfigError

    values, _ = validate({"robot_interface": "joint_states", "joints": ["a", "b"]})
    assert values["joints"] == ["a", "b"] and values["joint_states_topic"] == "/joint_states"
    assert values["command_topic"] == "/effort_controller/commands"
    for over, needle in (({}, "needs joints"), ({"joints": ["a"]}, "needs joints"),
                         ({"joints": ["a", "b"], "n": 3, "initial_state": [0.0] * 6, "k": [1.0, 2.0]}, "n = 2")):
        with pytest.raises(ConfigError, match=needle):
            validate({"robot_interface": "joint_states", **over})
    with pytest.raises(ConfigError, match="one of dobc, joint_states"):
        validate({"robot_interface": "ros2_control"})


@pytest.mark.parametrize("size", [1, 4, 64, 65, 500])
def test_check_values_refuses_every_bad_value_wherever_it_is(size):
    """Every non-finite or absurd value is refused, at every position and size, with its cause; the limit itself passes."""
    from dobc_ros.messages import MAGNITUDE_LIMIT, check_values

    check_values(np.zeros(size))
    check_values(np.full(size, MAGNITUDE_LIMIT))  # at the limit: accepted (its sum overflows nothing: 500e12)
    check_values(np.full(size, -MAGNITUDE_LIMIT))
    for pos in sorted({0, size // 2, size - 1}):
        for bad, cause in ((math.nan, "non-finite value"), (math.inf, "non-finite value"), (-math.inf, "non-finite value"),
                           (1.01 * MAGNITUDE_LIMIT, "absurd magnitude"), (-1e300, "absurd magnitude")):
            v = np.ones(size)
            v[pos] = bad
            with pytest.raises(MessageError, match=f"^{cause}"):
                check_values(v)
    check_values(np.zeros(0))  # nothing to refuse
    with pytest.raises(MessageError, match="^absurd magnitude"):  # finite values whose sum overflows: still refused
        check_values(np.array([1e308, 1e308]))
