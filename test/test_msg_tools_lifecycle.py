"""msg_tools/lifecycle.py without a node: the transition names, the choice among the available ones, the output
formats of ``ros2 lifecycle``, and the CLI's usage errors (exit 2 before any ROS call)."""

from __future__ import annotations

import pytest

from dobc_ros.exit_codes import ExitCode
from msg_tools import cli
from msg_tools.errors import ToolError, UsageError
from msg_tools.lifecycle import TRANSITIONS, Transition, choose, format_state, format_transitions, parse_transition

#: what rcl offers from ``active`` (lifecycle_msgs ids: deactivate 4, active_shutdown 7)
FROM_ACTIVE = [Transition(4, "deactivate", "active", "deactivating"), Transition(7, "shutdown", "active", "shuttingdown")]


@pytest.mark.parametrize("text, label", [("configure", "configure"), (" Activate ", "activate"), ("SHUTDOWN", "shutdown"),
                                         ("cleanup", "cleanup"), ("deactivate", "deactivate")])
def test_transition_names_are_read_without_case_or_blanks(text, label):
    assert parse_transition(text) == label


@pytest.mark.parametrize("text", ["", "start", "configured", "active", "1", "de-activate"])
def test_other_names_are_usage_errors_that_list_the_valid_ones(text):
    with pytest.raises(UsageError) as err:
        parse_transition(text)
    assert all(t in str(err.value) for t in TRANSITIONS)
    assert err.value.exit_code == ExitCode.USAGE


def test_choose_takes_the_available_transition_by_label_or_id():
    assert choose(FROM_ACTIVE, "shutdown", "active").id == 7
    assert choose(FROM_ACTIVE, "4", "active").label == "deactivate"


def test_a_transition_not_available_from_the_state_is_refused_with_the_available_ones():
    with pytest.raises(ToolError) as err:
        choose(FROM_ACTIVE, "configure", "active")
    text = str(err.value)
    assert "not available from state active" in text and "deactivate [4]" in text and "shutdown [7]" in text
    with pytest.raises(ToolError, match="available: none"):
        choose([], "activate", "finalized")


def test_output_is_what_ros2_lifecycle_prints():
    assert format_state("inactive", 2) == "inactive [2]"
    assert format_transitions(FROM_ACTIVE[:1]) == ["- deactivate [4]\n\tStart: active\n\tGoal: deactivating"]


def test_cli_refuses_an_unknown_transition_before_looking_for_the_node(capsys):
    assert cli.main(["lifecycle", "set", "/dobc/adaptive_fuzzy_controller", "start", "--timeout", "0.1"]) == ExitCode.USAGE
    assert "unknown transition 'start'" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["lifecycle"], ["lifecycle", "get"], ["lifecycle", "set", "/n"], ["lifecycle", "nodes"]])
def test_cli_usage_errors(argv, capsys):
    assert cli.main(argv) == ExitCode.USAGE


def test_cli_bad_node_name_is_a_usage_error(capsys):
    assert cli.main(["lifecycle", "get", "/bad name", "--timeout", "0.1"]) == ExitCode.USAGE
    assert "invalid node name" in capsys.readouterr().err
