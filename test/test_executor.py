"""The node processes' run loop (dobc_ros.ros.executor), in-process."""

import pytest


def test_a_publish_that_races_the_interrupt_is_not_a_bug():
    """run_nodes: an error a callback raises because SIGINT shut the context down is an interrupt (exit 0), not a bug
    (exit 70, SOFTWARE); the same error with the context still up, or another error, stays a bug."""
    pytest.importorskip("rclpy")
    from dobc_ros.ros.executor import raced_shutdown

    raced = RuntimeError("Failed to publish: publisher's context is invalid, at /project/src/rcl/publisher.c:427")
    assert raced_shutdown(raced, context_ok=False)
    assert not raced_shutdown(raced, context_ok=True)
    assert not raced_shutdown(ValueError("shapes (2,) and (3,) not aligned"), context_ok=False)
