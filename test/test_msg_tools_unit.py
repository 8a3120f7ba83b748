"""msg-tools without a running ROS graph: echo/CSV text, hz statistics, parameter values and files,
bag export pairing from synthetic bags, and the CLI's error paths and layers."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rcl_interfaces.msg import ParameterType, ParameterValue

from dobc_ros.core import params_file
from dobc_ros.core.labels import reference_labels, state_labels, tracking_error_labels, vector_labels, weight_labels
from msg_tools import bag, cli, param, topic
from msg_tools.errors import BagError, NotFoundError, ToolError, UsageError

ROOT = Path(__file__).resolve().parents[1]
T_NS = 1_000_000


def joint_state(stamp_ns=0, names=(), position=()):
    from sensor_msgs.msg import JointState

    msg = JointState(name=list(names), position=[float(v) for v in position])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


# ------------------------------------------------------------------ echo text

STATE = joint_state(1_500_000_000, state_labels(2, 2), [0.0, 0.1, -0.1, 1e-05])


def test_echo_yaml_is_the_ros2_shape():
    assert topic.format_echo(STATE) == """\
header:
  stamp:
    sec: 1
    nanosec: 500000000
  frame_id: ''
name:
- x1_1
- x1_2
- x2_1
- x2_2
position:
- 0.0
- 0.1
- -0.1
- 1.0e-05
velocity: []
effort: []
---
"""


def test_echo_csv_is_the_ros2_shape():
    assert topic.format_echo(STATE, csv=True) == "1,500000000,,x1_1,x1_2,x2_1,x2_2,0.0,0.1,-0.1,1e-05,,\n"


def test_echo_field_prints_a_message_as_yaml_and_a_value_as_ros2_does():
    assert topic.format_echo(topic.select_field(STATE, topic.parse_field("header.stamp"))) == "sec: 1\nnanosec: 500000000\n---\n"
    assert topic.format_echo(topic.select_field(STATE, topic.parse_field("position"))) == \
        "array('d', [0.0, 0.1, -0.1, 1e-05])\n---\n"
    assert topic.format_echo(topic.select_field(STATE, topic.parse_field("name.1"))) == "x1_2\n---\n"


@pytest.mark.parametrize("field", ["nope", "header.nope", "position.9", "name.0.x"])
def test_echo_bad_field_is_a_usage_error(field):
    with pytest.raises(UsageError, match="invalid field"):
        topic.select_field(STATE, topic.parse_field(field))
    with pytest.raises(UsageError):
        topic.parse_field("..")


def test_echo_field_checked_on_a_default_message_tolerates_empty_sequences():
    from diagnostic_msgs.msg import DiagnosticArray

    assert topic.select_field(DiagnosticArray(), ["status", "0", "name"], prototype=True) is None
    with pytest.raises(UsageError, match="out of range"):
        topic.select_field(DiagnosticArray(), ["status", "0", "name"])
    with pytest.raises(UsageError, match="no 'nope'"):
        topic.select_field(DiagnosticArray(), ["nope"], prototype=True)


def test_echo_nested_sequences_strings_and_special_floats():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    d = DiagnosticArray(status=[DiagnosticStatus(name="dobc: plant", message="1", values=[KeyValue(key="k", value="v w")])])
    assert topic.message_to_yaml(d) == """\
header:
  stamp:
    sec: 0
    nanosec: 0
  frame_id: ''
status:
- level: "\\0"
  name: 'dobc: plant'
  message: '1'
  hardware_id: ''
  values:
  - key: k
    value: v w
"""
    assert topic.message_to_csv(d) == "0,0,,b'\\x00',dobc: plant,1,,k,v w"
    special = joint_state(0, ["a", "b", "c"], [math.inf, -math.inf, math.nan])
    assert "position:\n- .inf\n- -.inf\n- .nan\n" in topic.message_to_yaml(special)


def test_echo_truncates_long_sequences_like_ros2():
    msg = joint_state(0, [], range(6))
    assert "position:\n- 0.0\n- 1.0\n- '...'\n" in topic.format_echo(msg, truncate_length=2)
    assert topic.format_echo(msg, csv=True, truncate_length=2) == "0,0,,,0.0,1.0,...,,\n"
    assert topic.format_echo(msg, truncate_length=None).count("\n- ") == 6


# ------------------------------------------------------------------ hz

def test_hz_statistics_and_report_rule():
    s = topic.HzStats(window=3)
    assert s.stats() is None and s.due() is None
    for t in (0.0, 0.1, 0.3, 0.6, 1.0):  # intervals 0.1 0.2 0.3 0.4; window keeps the last 3
        s.add(int(1_000_000_000 + t * 1e9))
    rate, lo, hi, std, n = s.stats()
    assert n == 3 and lo == pytest.approx(0.2) and hi == pytest.approx(0.4)
    assert rate == pytest.approx(1 / 0.3) and std == pytest.approx(math.sqrt(2 / 3) * 0.1)
    assert s.due() is None  # ros2: the first check only arms the 1 s rule (at the last arrival, 2.0 s)
    s.add(int(2.9e9))
    assert s.due() is None and s.pending()  # less than 1 s of arrival time since
    s.add(int(3.0e9))
    assert s.due() is not None and s.due() is None and not s.pending()
    s.add(int(3.2e9))
    assert s.pending()
    s.add(int(0.5e9))  # the clock went back: start over
    assert s.stats() is None and s.count == 9
    with pytest.raises(UsageError):
        topic.HzStats(0)


def test_hz_line_format():
    assert topic.format_hz((49.98765, 0.0196, 0.0211, 0.000345, 120)) == \
        "average rate: 49.988\n\tmin: 0.020s max: 0.021s std dev: 0.00034s window: 120"


# ------------------------------------------------------------------ parameters

@pytest.mark.parametrize("text,declared,ptype,value", [
    ("60", ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE, 60.0),
    ("60", ParameterType.PARAMETER_NOT_SET, ParameterType.PARAMETER_INTEGER, 60),
    ("60", ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_INTEGER, 60),
    ("0.5", ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE, 0.5),
    ("[200, 150.5]", ParameterType.PARAMETER_DOUBLE_ARRAY, ParameterType.PARAMETER_DOUBLE_ARRAY, [200.0, 150.5]),
    ("[1, 2]", ParameterType.PARAMETER_NOT_SET, ParameterType.PARAMETER_INTEGER_ARRAY, [1, 2]),
    ("[]", ParameterType.PARAMETER_DOUBLE_ARRAY, ParameterType.PARAMETER_DOUBLE_ARRAY, []),
    ("[]", ParameterType.PARAMETER_NOT_SET, ParameterType.PARAMETER_BOOL_ARRAY, []),
    ("true", ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_BOOL, True),
    ("lockstep", ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_STRING, "lockstep"),
    ("[a, b]", ParameterType.PARAMETER_NOT_SET, ParameterType.PARAMETER_STRING_ARRAY, ["a", "b"]),
    ("[1, a]", ParameterType.PARAMETER_NOT_SET, ParameterType.PARAMETER_STRING, "[1, a]"),
    ("a: [", ParameterType.PARAMETER_NOT_SET, ParameterType.PARAMETER_STRING, "a: ["),
])
def test_set_value_parsing(text, declared, ptype, value):
    pv = param.to_parameter_value(param.parse_text(text), declared, text)
    assert pv.type == ptype and param.python_value(pv) == value
    assert type(param.python_value(pv)) is type(value)


def test_value_without_text_fallback_is_refused():
    with pytest.raises(UsageError):
        param.to_parameter_value({"a": 1})
    with pytest.raises(UsageError):
        param.to_parameter_value(None)


def test_get_prints_like_ros2():
    pv = param.to_parameter_value([200.0])
    assert param.format_get(pv) == "Double values are: array('d', [200.0])"
    assert param.format_get(param.to_parameter_value(50.0)) == "Double value is: 50.0"
    assert param.format_get(param.to_parameter_value("x")) == "String value is: x"
    assert param.format_get(ParameterValue()) == "Parameter not set."


def test_dump_text_nests_and_loads_back():
    values = {"gamma": 60.0, "k": [200.0], "qos.depth": 5, "qos.reliable": True, "plant": "chen2014_eq52"}
    text = param.dump_text("/dobc/adaptive_fuzzy_controller", values)
    assert text.startswith("/dobc/adaptive_fuzzy_controller:\n  ros__parameters:\n    gamma: 60.0\n    k:\n    - 200.0\n")
    assert param.matching_sections(params_file.parse_text(text), "/dobc/adaptive_fuzzy_controller") == values


def test_dump_of_schema_parameters_loads_with_load_params_file(tmp_path):
    from dobc_ros.core.config import SCHEMA, load_params_file, specs_for

    values = {s.name: s.default for s in specs_for("adaptive_fuzzy_controller")}
    f = tmp_path / "c.yaml"
    f.write_text(param.dump_text("/dobc/adaptive_fuzzy_controller", values))
    assert load_params_file(f) == values and set(values) <= set(SCHEMA)


def test_load_sections_match_like_rcl():
    doc = params_file.read(ROOT / "config" / "paper_sec5.yaml")
    got = param.matching_sections(doc, "/dobc/adaptive_fuzzy_controller")
    assert got["gamma"] == 50.0 and got["n"] == 2 and "observer_gain" not in got
    doc = {"/**": {"ros__parameters": {"a": 1, "b": 1}}, "/dobc/ctrl": {"ros__parameters": {"a": 2}},
           "/*/ctrl": {"ros__parameters": {"b": 3, "c": 3}}, "/other/*": {"ros__parameters": {"d": 4}},
           "ctrl": {"ros__parameters": {"e": 5}}, "/**/ctrl": {"ros__parameters": {"a": 6}}}
    doc = params_file.parse_text(yaml.safe_dump(doc, sort_keys=False))
    # file order, a later section winning (rcl's rule): the last /**/ctrl beats the exact /dobc/ctrl before it
    assert param.matching_sections(doc, "/dobc/ctrl") == {"a": 6, "b": 3, "c": 3}
    assert param.matching_sections(doc, "/ctrl") == {"a": 6, "b": 1, "e": 5}
    with pytest.raises(ToolError, match="no section"):
        param.matching_sections(params_file.parse_text("/x:\n  ros__parameters: {}\n"), "/dobc/ctrl")
    with pytest.raises(params_file.ParamsFileError, match="ros__parameters"):
        params_file.parse_text("/x:\n  gamma: 1\n")


# ------------------------------------------------------------------ synthetic bags

def _signals(k):
    """Distinct, known values of every loop topic at sample k (n = m = 2, r = 1)."""
    x = np.array([0.1, 0.2, 0.3, 0.4]) + k
    return {
        "state": (state_labels(2, 2), x),
        "reference": (reference_labels(2, 2), np.arange(6) * 0.01 + 10 * k),
        "tracking_error": (tracking_error_labels(2), np.array([0.5, 0.6, 0.7, 0.8]) + k),
        "command": (vector_labels("v", 2), np.array([1.0, 1.1]) + k),
        "applied_input": (vector_labels("u", 2), np.array([2.0, 2.1]) + k),
        "virtual_control": (vector_labels("ur", 2), np.array([3.0, 3.1]) + k),
        "disturbance_estimate": (vector_labels("dhat", 2), np.array([4.0, 4.1]) + k),
        "fuzzy_weights": (weight_labels(1, 2), np.array([5.0, 5.1, 5.2]) + k),
    }


def write_bag(path, messages, ns="/dobc"):
    """A rosbag2 MCAP bag of JointState messages ``(topic, stamp_ns, names, values)``, written in order."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = bag.typestore()
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    conns = {}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        for i, (name, stamp, names, values) in enumerate(messages):
            full = f"{ns}/{name}"
            if full not in conns:
                conns[full] = w.add_connection(full, JointState.__msgtype__, typestore=store)
            sec, nsec = divmod(stamp, 1_000_000_000)
            msg = JointState(header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=""), name=list(names),
                             position=np.asarray(values, dtype=float), velocity=np.zeros(0), effort=np.zeros(0))
            w.write(conns[full], 1_000_000 + i, store.serialize_cdr(msg, JointState.__msgtype__))
    return path


@pytest.fixture
def run_bag(tmp_path):
    """Samples 0..3: 1 re-sends command (the last one counts), 2 has no reference, 3 has no fuzzy_weights."""
    msgs = []
    for k in range(4):
        for name, (names, values) in _signals(k).items():
            if (k, name) in ((2, "reference"), (3, "fuzzy_weights")):
                continue
            if (k, name) == (1, "command"):
                msgs.append((name, k * T_NS, names, values - 100))  # superseded by the re-sent one below
            msgs.append((name, k * T_NS, names, values))
    return write_bag(tmp_path / "run", msgs)


def test_export_pairs_rows_by_stamp(run_bag):
    columns, data = bag.export_rows(run_bag)
    from dobc_ros.core.simulate import csv_columns

    assert columns == csv_columns(2, 2) and data.shape == (3, 18)
    for k, row in enumerate(data):
        s = _signals(k)
        x, e = s["state"][1], s["tracking_error"][1][:2]
        yd = s["reference"][1][:2] if k != 2 else e + x[:2]
        want = np.concatenate(([k * 1e-3], x, yd, e, s["command"][1], s["applied_input"][1], s["virtual_control"][1],
                               s["disturbance_estimate"][1], s["fuzzy_weights"][1][:1]))
        np.testing.assert_array_equal(row, want)


def test_export_cli_writes_the_dobc_sim_csv(run_bag, tmp_path, capsys):
    from dobc_ros.core.records import read_csv

    out = tmp_path / "run.csv"
    assert cli.main(["bag", "export", str(run_bag), "-o", str(out)]) == 0
    assert "exported 3 samples" in capsys.readouterr().out
    columns, data = read_csv(out)
    np.testing.assert_array_equal(data, bag.export_rows(run_bag)[1])


def test_export_general_n_m_from_labels(tmp_path):
    n, m, r = 3, 1, 2
    sig = {"state": state_labels(n, m), "reference": reference_labels(n, m), "tracking_error": tracking_error_labels(m),
           "command": vector_labels("v", m), "applied_input": vector_labels("u", m), "virtual_control": vector_labels("ur", m),
           "disturbance_estimate": vector_labels("dhat", m), "fuzzy_weights": weight_labels(r, m)}
    msgs = [(name, 0, labels, np.arange(len(labels), dtype=float)) for name, labels in sig.items()]
    columns, data = bag.export_rows(write_bag(tmp_path / "b", msgs, ns="/robot"), namespace="robot")
    assert columns == ["t", "x1_1", "x2_1", "x3_1", "yd_1", "e_1", "v_1", "u_1", "ur_1", "dhat_1", "w_norm"]
    np.testing.assert_array_equal(data, [[0.0, 0, 1, 2, 0, 0, 0, 0, 0, 0, 0]])


def test_export_errors(tmp_path, run_bag):
    s = _signals(0)
    only_state = write_bag(tmp_path / "a", [("state", 0, *s["state"])])
    with pytest.raises(BagError, match="no messages on: tracking_error"):
        bag.export_rows(only_state)
    with pytest.raises(BagError, match="not a dobc_ros run"):
        bag.export_rows(write_bag(tmp_path / "b", [("command", 0, *s["command"])]))
    bad = write_bag(tmp_path / "c", [(name, 0, labels[:-1] + ["zz"] if name == "command" else labels, v)
                                     for name, (labels, v) in s.items()])
    with pytest.raises(BagError, match="command labels"):
        bag.export_rows(bad)
    with pytest.raises(BagError, match="topic /x/state"):
        bag.export_rows(run_bag, namespace="/x")
    with pytest.raises(BagError, match="cannot read bag"):
        bag.export_rows(tmp_path / "missing")


def test_info_lists_topics_counts_duration(run_bag, capsys):
    text = bag.info(run_bag)
    assert "Storage id:        mcap" in text and "Messages:          31" in text
    assert "Duration:          0.000000030s" in text
    assert "Topic: /dobc/command | Type: sensor_msgs/msg/JointState | Count: 5 | Serialization Format: cdr" in text
    assert cli.main(["bag", "info", str(run_bag)]) == 0 and "Topic information: Topic: /dobc/applied_input" in capsys.readouterr().out


def test_plot_writes_the_figures_and_metrics(run_bag, tmp_path, capsys):
    out = tmp_path / "fig"
    assert cli.main(["bag", "plot", str(run_bag), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "lower [-2.0, -1.5], upper [1.8, 1.2] (from the paper's defaults)" in text
    names = sorted(p.name for p in out.iterdir())
    assert names == ["fig1_y1.png", "fig2_y2.png", "fig3_errors.png", "fig4_u1.png", "fig5_u2.png", "fig6_w_norm.png", "metrics.md"]
    cfg = tmp_path / "c.yaml"
    cfg.write_text("/**:\n  ros__parameters:\n    saturation_lower: [-1.0, -1.0]\n    saturation_upper: [1.0, 1.0]\n")
    assert cli.main(["bag", "plot", str(run_bag), "-o", str(out), "--config", str(cfg)]) == 0
    assert f"lower [-1.0, -1.0], upper [1.0, 1.0] (from {cfg})" in capsys.readouterr().out


# ------------------------------------------------------------------ CLI layers and error paths

@pytest.mark.parametrize("argv", [
    [], ["topic"], ["topic", "echo"], ["topic", "hz", "/x", "--window", "0"], ["topic", "echo", "/x", "--timeout", "-1"],
    ["bag", "export", "b"], ["param", "set", "/n", "gamma"], ["nope"], ["topic", "echo", "/x", "--bogus"],
])
def test_bad_arguments_exit_2(argv, capsys):
    assert cli.main(argv) == 2
    assert "usage:" in capsys.readouterr().err


def test_help_exits_0(capsys):
    assert cli.main(["--help"]) == 0 and "topic" in capsys.readouterr().out


def test_invalid_values_exit_2_with_one_line(capsys, tmp_path):
    assert cli.bag_record(str(tmp_path / "b"), ()) == 2
    assert cli.bag_record(str(tmp_path / "b"), ["/a"], all_topics=True) == 2
    assert cli.topic_echo("bad name!") == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(line.startswith("msg-tools: error: ") for line in err)


def test_command_layer_returns_1_and_one_line_for_core_errors(tmp_path, capsys):
    assert cli.bag_export(str(tmp_path / "missing"), str(tmp_path / "x.csv")) == 1
    assert cli.bag_info(str(tmp_path / "missing")) == 1
    assert cli.param_load("/n", str(tmp_path / "missing.yaml")) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(line.startswith("msg-tools: error: ") for line in err)


def test_core_raises_tool_errors(tmp_path):
    with pytest.raises(ToolError):
        bag.info(tmp_path / "missing")
    with pytest.raises(ToolError, match="not installed"):
        from msg_tools.graph import import_message_class

        import_message_class("nope_msgs/msg/X")
    assert issubclass(NotFoundError, ToolError) and UsageError.exit_code == 2 and NotFoundError.exit_code == 1


@pytest.fixture
def empty_domain(monkeypatch):
    """An in-process rclpy session in a domain of its own, on loopback."""
    from ros_helpers import fresh_domain_id

    monkeypatch.setenv("ROS_DOMAIN_ID", str(fresh_domain_id()))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)


@pytest.mark.parametrize("argv,what", [
    (["topic", "echo", "/nothing", "--once"], "topic /nothing not found"),
    (["topic", "hz", "/nothing"], "topic /nothing not found"),
    (["bag", "record", "/nothing", "-o", "{tmp}/b"], "topic(s) not found (waited 1 s): /nothing"),
    (["param", "get", "/dobc/nobody", "gamma"], "node /dobc/nobody not found"),
    (["param", "set", "/dobc/nobody", "gamma", "60"], "node /dobc/nobody not found"),
])
def test_missing_topic_or_node_exits_1_quickly(empty_domain, argv, what, tmp_path, capsys):
    argv = [a.format(tmp=tmp_path) for a in argv] + ["--timeout", "1"]
    start = time.monotonic()
    assert cli.main(argv) == 1
    assert time.monotonic() - start < 4
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and what in err
    assert not (tmp_path / "b").exists()  # a failed record leaves no bag behind

