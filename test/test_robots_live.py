"""The robot interface live (issue 13 §1, §4): /joint_states in, Float64MultiArray out, real DDS on loopback.

* an independent robot (test/independent_robot.py: its own dynamics, rate, joint order and extra joints;
  nothing of dobc_ros) is controlled through the contract alone, and a frozen driver gets one zero command;
* MuJoCo in lockstep: two four-node runs give identical CSVs, equal to dobc-sim to 1e-9, with the plant
  simulator speaking the robot interface and with the standalone ``mujoco_robot`` beside
  ``dobc-launch --external-plant``;
* bad input: a joint that does not exist, an MJCF whose motors do not match ``joints``: a one-line error,
  exit 1, nothing left running.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from dobc_ros.core.build import build_reference
from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.records import read_csv
from dobc_ros.core.simulate import simulate

from ros_helpers import ROOT, Processes, fresh_domain_id, node_cmd, wait_for

pytest.importorskip("rclpy")
pytestmark = pytest.mark.timeout(300)
CONFIG = ROOT / "config" / "two_link_urdf.yaml"
MANIPULATOR = ROOT / "config" / "manipulator.yaml"
LOOP = ("disturbance_observer", "adaptive_fuzzy_controller", "reference_generator")


def _robot_params(tmp_path: Path, rate: float, stale_after: int = 5) -> Path:
    """manipulator.yaml's gains and reference on the robot interface in real time, at the robot's rate."""
    doc = yaml.safe_load(MANIPULATOR.read_text())
    doc["/**"]["ros__parameters"].update(robot_interface="joint_states", joints=["shoulder", "elbow"], control_rate=rate,
                                         time_mode="realtime", stale_after_periods=stale_after)
    doc["/**/adaptive_fuzzy_controller"]["ros__parameters"].update(saturation_lower=[-40.0, -20.0],
                                                                    saturation_upper=[40.0, 20.0])
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _run_independent(tmp_path: Path, seconds: float, silent_after: float | None = None, rate: float = 100.0,
                     stale_after: int = 5, partial_every: int = 0) -> tuple[dict, Processes]:
    params = _robot_params(tmp_path, rate, stale_after)
    out = tmp_path / "robot.json"
    with Processes(logdir=tmp_path) as procs:
        for name in LOOP:
            procs.start(name, node_cmd(name, "--params-file", str(params)))
        extra = ["--silent-after", str(silent_after)] if silent_after is not None else []
        extra += ["--partial-every", str(partial_every)]
        robot = procs.start("robot", [sys.executable, str(ROOT / "test" / "independent_robot.py"), str(out), str(seconds),
                                      "--rate", str(rate), *extra])
        assert robot.wait(seconds + 90) == 0, procs.log("robot")
    return json.loads(out.read_text()), procs


def _tracking_rms(log: dict, after: float) -> np.ndarray:
    """RMS of q_d - q per joint over the samples after ``after`` s (y_d(t) with t from the first state)."""
    values, _ = validate(load_params_file(MANIPULATOR))
    ref = build_reference(values)
    st = np.array(log["states"])
    t = st[:, 0] - st[0, 0]
    keep = t > after
    qd = np.array([ref(tk, 2)[0] for tk in t[keep]])
    return np.sqrt(np.mean((qd - st[keep][:, 1:3]) ** 2, axis=0))


def test_the_controller_controls_a_robot_it_was_not_written_for(tmp_path):
    """Real time, the robot at 100 Hz: the loop runs on the contract alone and tracks the reference; the robot's
    partial JointState messages (the gripper alone) are refused."""
    log, procs = _run_independent(tmp_path, 8.0, partial_every=50)
    states, commands = log["states"], log["commands"]
    assert len(states) > 400, len(states)  # 800 at 100 Hz when the robot's own process keeps its rate
    # most state samples are answered: in real time the controller skips a sample that is more than 2 periods
    # old when it gets to it (measured at 250 Hz, load ~9: 86 % and 97 % of the samples answered, 43 % at load ~8
    # in a run where the robot itself managed 1124 of 2000 samples; hence 100 Hz)
    assert len(commands) > 0.5 * len(states), (len(commands), len(states))
    data = np.array([c[1] for c in commands])
    assert data.shape[1] == 2 and np.all(np.abs(data) <= [40.0, 20.0])  # the saturated torque, in joints order
    rms = _tracking_rms(log, 3.0)
    # left alone the arm stays at q = 0 and the error is the reference itself (RMS 0.68 / 0.56 rad over 3-8 s);
    # controlled, at most a fifth of that (measured: 0.014 / 0.021 rad at load ~9, 0.065 / 0.052 at load ~11:
    # the real-time loop's latency grows with the load); a swapped joint order or a lost command stream fails it
    assert np.all(rms < 0.15), rms
    # the gripper's own JointState (every 50th sample) carries no controlled joint: refused with the cause, never used
    for node in LOOP:
        assert "rejected message on state: missing joint: 'shoulder' not in ['gripper']" in procs.log(node), procs.log(node)


def test_a_frozen_robot_gets_one_zero_command_then_silence(tmp_path):
    """The robot's driver stops publishing at 4 s: after the answers still in flight, one zero command, then none.

    stale_after_periods = 10 (100 ms at 100 Hz): with 20 ms a load-made gap in the robot's publishing before the
    freeze already stopped the loop once (seen at load ~10: a zero, the late states answered, then the real stop).
    """
    log, procs = _run_independent(tmp_path, 7.0, silent_after=4.0, stale_after=10)
    silent = log["silent_at"]
    assert silent is not None
    commands = log["commands"]
    last = max(i for i, c in enumerate(commands) if any(v != 0.0 for v in c[1]))  # the last torque sent
    assert commands[last][0] < silent + 1.0, commands[last:]  # the answers still in flight
    tail = commands[last + 1:]
    assert len(tail) == 1 and tail[0][1] == [0.0, 0.0], tail  # one zero command, then silence
    # stale = no state received for more than 10 periods of 10 ms (one monotonic clock for every process here);
    # the upper bound allows for the robot's own process stalling (seen: 1.1 s at load ~8, its states stopped too)
    last_state = log["states"][-1][0]
    assert 0.1 <= tail[0][0] - last_state < 2.0, (last_state, tail)
    assert 7.0 - tail[0][0] > 2.0  # silence was watched for > 2 s
    ctrl = procs.log("adaptive_fuzzy_controller")
    assert "status: no state for more than 10 periods: zero torque sent once, not commanding" in ctrl, ctrl


def _launch(tmp_path: Path, name: str, *args: str, domain: int | None = None, config: Path = CONFIG
            ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "dobc_ros.launcher", "--config", str(config), "--quiet",
                           "--domain-id", str(domain if domain is not None else fresh_domain_id()),
                           "--log-dir", str(tmp_path / f"logs-{name}"), *args],
                          cwd=tmp_path, capture_output=True, text=True, timeout=240)


def test_mujoco_lockstep_on_the_robot_interface_is_deterministic_and_equals_dobc_sim(tmp_path):
    """Run 1: dobc-launch (the plant simulator speaks the robot interface, MuJoCo inside). Run 2: dobc-launch
    --external-plant with the standalone ``mujoco_robot`` beside it. Identical CSVs, = dobc-sim to 1e-9."""
    pytest.importorskip("mujoco")
    pytest.importorskip("pinocchio")
    one = tmp_path / "one.csv"
    p = _launch(tmp_path, "one", "--duration", "1", "--csv", str(one))
    assert p.returncode == 0, p.stderr + p.stdout
    assert "[dobc.plant_simulator]: robot interface" in (tmp_path / "logs-one" / "plant_simulator.log").read_text()
    two = tmp_path / "two.csv"
    domain = fresh_domain_id()
    stop = tmp_path / "stop.yaml"
    stop.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"stop_time": 1.0, "start_after_subscribers": 4}}}))
    with Processes(domain_id=domain, logdir=tmp_path) as procs:
        robot = procs.start("mujoco_robot", [sys.executable, "-m", "dobc_ros.nodes.mujoco_robot", "--ros-args", "-r",
                                             "__ns:=/dobc", "--params-file", str(CONFIG), "--params-file", str(stop)])
        p = _launch(tmp_path, "two", "--duration", "1", "--csv", str(two), "--external-plant", domain=domain)
        assert p.returncode == 0, p.stderr + p.stdout + procs.log("mujoco_robot")
        assert robot.wait(30) == 0, procs.log("mujoco_robot")
    cols1, d1 = read_csv(one)
    cols2, d2 = read_csv(two)
    res = simulate(validate(load_params_file(CONFIG))[0], "sampled", 1.0)
    assert cols1 == cols2 == res.columns and d1.shape == d2.shape == res.data.shape == (1001, 18)
    assert one.read_bytes() == two.read_bytes()
    assert_allclose(d1, res.data, rtol=0, atol=1e-9)


def _one_line_exit_1(cmd: list[str], cwd: Path, needle: str) -> None:
    with Processes(logdir=cwd) as procs:
        p = procs.start("bad", cmd)
        assert wait_for(lambda: p.poll() is not None, 60), procs.log("bad")
    assert p.returncode == 1, procs.log("bad")
    errors = [line for line in procs.log("bad").splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and needle in errors[0], procs.log("bad")


def test_bad_robot_input_is_a_one_line_error_and_exit_1(tmp_path):
    pytest.importorskip("mujoco")
    pytest.importorskip("pinocchio")
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"joints": ["shoulder", "wrist"]}}}))
    # the robot: a joint its MJCF does not have
    _one_line_exit_1([sys.executable, "-m", "dobc_ros.nodes.mujoco_robot", "--ros-args", "--params-file", str(CONFIG),
                      "--params-file", str(wrong)], tmp_path, "joint 'wrist' is not in the MJCF")
    # the controller: a joint its URDF does not have
    _one_line_exit_1(node_cmd("adaptive_fuzzy_controller", "--params-file", str(CONFIG), "--params-file", str(wrong)),
                     tmp_path, "'wrist' is not a movable joint of the URDF")
    # an MJCF with one motor for two joints
    mjcf = (ROOT / "models" / "two_link_arm.xml").read_text()
    start = mjcf.index("<actuator>")
    one_motor = mjcf[:start] + '<actuator><motor joint="shoulder"/></actuator>' + mjcf[mjcf.index("</actuator>") + 11:]
    (tmp_path / "one_motor.xml").write_text(one_motor)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"/**/plant_simulator": {"ros__parameters": {"mjcf_file": str(tmp_path / "one_motor.xml")}}}))
    _one_line_exit_1([sys.executable, "-m", "dobc_ros.nodes.mujoco_robot", "--ros-args", "--params-file", str(CONFIG),
                      "--params-file", str(bad)], tmp_path, "has 1 actuators but joints lists 2")
    # the whole suite: dobc-launch ends with exit 1 and leaves nothing running
    cfg = tmp_path / "suite.yaml"
    doc = yaml.safe_load(CONFIG.read_text())
    doc["/**"]["ros__parameters"]["joints"] = ["shoulder", "wrist"]
    cfg.write_text(yaml.safe_dump(doc))
    p = subprocess.run([sys.executable, "-m", "dobc_ros.launcher", "--config", str(cfg), "--quiet", "--duration", "1",
                        "--domain-id", str(fresh_domain_id())], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert p.returncode == 1, p.stderr + p.stdout
    lines = p.stderr.strip().splitlines()  # each node that builds the joints says it in one line
    errors = [line for line in lines if line.startswith("error:")]
    assert errors and all(line.startswith("error: joint 'wrist' is not ") for line in errors), p.stderr
    left = subprocess.run(["pgrep", "-f", str(cfg)], capture_output=True, text=True)
    assert left.stdout.strip() == "", left.stdout


def test_mujoco_in_real_time_on_the_robot_interface(tmp_path):
    """dobc-launch --mode realtime on the example at 200 Hz (5 MuJoCo steps per period): the robot holds the newest
    command between samples; the loop tracks once the start-up transient is over (at 1 kHz this loaded 2-core host
    falls behind: max |e| after 3 s 0.17 / 0.37 rad in one run, 0.012 / 0.010 in another, see ROBOTS.md)."""
    pytest.importorskip("mujoco")
    pytest.importorskip("pinocchio")
    out = tmp_path / "rt.csv"
    doc = yaml.safe_load(CONFIG.read_text())
    doc["/**"]["ros__parameters"]["control_rate"] = 200.0
    config = tmp_path / "rt.yaml"
    config.write_text(yaml.safe_dump(doc))
    p = _launch(tmp_path, "rt", "--mode", "realtime", "--duration", "4", "--csv", str(out), config=config)
    assert p.returncode == 0, p.stderr + p.stdout
    cols, data = read_csv(out)
    # the samples every topic has (the controller skips a sample more than 2 periods old): 800 when all are answered
    assert len(data) > 200, len(data)
    t = data[:, 0] - data[0, 0]
    e = data[:, [cols.index("e_1"), cols.index("e_2")]]
    late = np.abs(e[t > 3.0]).max(axis=0)
    assert np.all(late < 0.3), late  # the reference's amplitude is ~1 rad; lockstep: 0.0014 / 0.0041 rad
