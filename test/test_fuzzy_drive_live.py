"""``observer_fuzzy_drive: true`` in the node suite (beyond the paper, docs/BEYOND_THE_PAPER.md §2).

The controller publishes W_k^T phi_k on ``fuzzy_term`` and the observer adds it to its drive, joined like
``virtual_control``; a lockstep run of ``config/paper_sec5_beyond.yaml`` must then equal ``dobc-sim --mode
sampled`` on every CSV column, as the paper's scheme does. Without the option no ``fuzzy_term`` topic exists; a
parameters file that gives the option to the observer and not to the controller is refused at start.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from numpy.testing import assert_allclose

from dobc_ros.core.config import load_params_file, validate
from dobc_ros.core.errors import ConfigError
from dobc_ros.core.records import read_csv
from dobc_ros.core.simulate import simulate
from dobc_ros.launch_table import node_table, parameter_overrides

from ros_helpers import ROOT, Processes, node_cmd, wait_for

BEYOND = ROOT / "config" / "paper_sec5_beyond.yaml"
WORKING = ROOT / "config" / "paper_sec5_working.yaml"
CONTROLLER_LINE = "    observer_fuzzy_drive: true                  # BEYOND: the controller publishes"
pytestmark = pytest.mark.timeout(180)


def _mismatched(tmp_path: Path, replacement: str) -> Path:
    """paper_sec5_beyond.yaml with the controller's ``observer_fuzzy_drive`` line replaced (the observer keeps true)."""
    text = BEYOND.read_text()
    assert text.count(CONTROLLER_LINE) == 1
    path = tmp_path / "mismatch.yaml"
    path.write_text(text.replace(CONTROLLER_LINE, replacement))
    return path


def test_the_shipped_config_gives_the_option_to_both_nodes():
    assert load_params_file(BEYOND)["observer_fuzzy_drive"] is True
    assert "observer_fuzzy_drive" not in load_params_file(WORKING)


@pytest.mark.parametrize("replacement, why", [("    observer_fuzzy_drive: false  #", "but False for /dobc/adaptive_fuzzy_controller"),
                                              ("    #", "but False (its default: not given to it) for /dobc/adaptive_fuzzy_controller")])
def test_a_file_where_the_observer_and_the_controller_disagree_is_refused(tmp_path, replacement, why):
    """Observer true, controller false (given, or not given: its default): the controller would publish no W^T phi
    and the lockstep observer would wait for it forever. dobc-sim and dobc-launch refuse the file with one line."""
    path = _mismatched(tmp_path, replacement)
    with pytest.raises(ConfigError, match="observer_fuzzy_drive") as exc:
        load_params_file(path)
    assert why in str(exc.value)
    for tool in ("dobc_ros.launcher", "dobc_ros.sim"):
        extra = ["--mode", "lockstep"] if tool == "dobc_ros.launcher" else ["--mode", "sampled", "-o", str(tmp_path / "x.csv")]
        p = subprocess.run([sys.executable, "-m", tool, "--config", str(path), "--duration", "1", "--quiet", *extra],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 1, p.stdout + p.stderr
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and "observer_fuzzy_drive" in lines[0] and why in lines[0], p.stderr


def test_the_start_gate_does_not_wait_for_a_recorder_of_the_fuzzy_term():
    """The plant's start gate asks a recorder for every loop topic but ``fuzzy_term``: a recorder of the loop topics
    (this file's collector, a bag for ``bag export``) must not hold the start of a run with the option; one missing
    from any other loop topic still does."""
    from dobc_ros.ros.topics import LOOP_TOPICS, TOPIC_FUZZY_TERM, recorders_matched

    def graph(recorded: set[str], commander: str = "adaptive_fuzzy_controller") -> SimpleNamespace:
        return SimpleNamespace(get_namespace=lambda: "/dobc", get_subscriptions_info_by_topic=lambda topic: (
            [SimpleNamespace(node_name="recorder")] if topic.rsplit("/", 1)[-1] in recorded else []),
            get_publishers_info_by_topic=lambda topic: [SimpleNamespace(node_name=commander)])

    assert TOPIC_FUZZY_TERM not in LOOP_TOPICS
    assert recorders_matched(graph(set(LOOP_TOPICS)), 1)
    assert not recorders_matched(graph(set(LOOP_TOPICS) - {"virtual_control"} | {TOPIC_FUZZY_TERM}), 1)
    # the receding controller's layout has no virtual_control, tracking_error or fuzzy_weights: not asked for
    receding = {"reference", "state", "disturbance_estimate", "command", "applied_input"}
    assert recorders_matched(graph(receding, "receding_controller"), 1)
    assert not recorders_matched(graph(receding), 1)  # the paper's controller's layout asks for all
    assert not recorders_matched(graph(receding - {"applied_input"}, "receding_controller"), 1)


@pytest.mark.parametrize("layout", ["processes", "composed"])
def test_lockstep_with_the_fuzzy_drive_matches_sampled_simulation(tmp_path, layout):
    """The four nodes (one process each, or ``composed``) in lockstep with paper_sec5_beyond.yaml, 1 s: every CSV
    column equals dobc-sim's sampled run to 1e-9; the run without the option differs (so the nodes used W^T phi)."""
    import yaml

    out = tmp_path / "lockstep.csv"
    entries = node_table("lockstep", 1.0, recorders=1)
    launcher = tmp_path / "launcher.yaml"  # the launch table's values, keyed by each node's full name
    launcher.write_text(yaml.safe_dump(parameter_overrides(entries)))
    with Processes(logdir=tmp_path) as procs:
        col = procs.start("collector", [sys.executable, str(ROOT / "test" / "collector.py"), str(out), "120"])
        names = [e.name for e in entries] if layout == "processes" else ["composed"]
        for name in names:
            procs.start(name, node_cmd(name, "--params-file", str(BEYOND), "--params-file", str(launcher)))
        plant = procs.procs[names[0]]
        assert wait_for(lambda: plant.poll() is not None, 150), procs.log(names[0])
        assert plant.returncode == 0, procs.log(names[0]) + (procs.log("disturbance_observer") if layout == "processes" else "")
        col.wait(30)
    cols, data = read_csv(out)
    values, _ = validate(load_params_file(BEYOND))
    sim = simulate(values, "sampled", 1.0)
    assert cols == sim.columns and data.shape == sim.data.shape == (1001, 18)
    assert_allclose(data, sim.data, rtol=0, atol=1e-9)
    paper = simulate({**values, "observer_fuzzy_drive": False}, "sampled", 1.0)
    dhat = [sim.columns.index("dhat_1"), sim.columns.index("dhat_2")]
    assert abs(paper.data[:, dhat] - data[:, dhat]).max() > 0.1  # the option changes D-hat by W^T phi ~ 0.2


def test_the_fuzzy_term_topic_exists_with_the_option_only(tmp_path):
    """Two controllers, one per namespace: with paper_sec5_working.yaml (option false) no ``fuzzy_term``; with
    paper_sec5_beyond.yaml, ``fuzzy_term`` (sensor_msgs/msg/JointState)."""
    with Processes(logdir=tmp_path) as procs:
        for ns, cfg in (("/plain", WORKING), ("/beyond", BEYOND)):
            procs.start(ns[1:], node_cmd("adaptive_fuzzy_controller", "--params-file", str(cfg), "-p", "use_sim_time:=true",
                                         namespace=ns))
        listed = ""

        def both_up() -> bool:
            nonlocal listed
            p = subprocess.run([sys.executable, "-m", "msg_tools.cli", "topic", "list", "-t"], env=procs.env,
                               capture_output=True, text=True, timeout=60)
            listed = p.stdout
            return all(t in listed for t in ("/plain/command", "/plain/fuzzy_weights", "/beyond/command", "/beyond/fuzzy_term"))

        assert wait_for(both_up, 60), listed + procs.log("plain") + procs.log("beyond")
    topics = dict(line.split(None, 1) for line in listed.splitlines() if line.strip())
    assert "/plain/fuzzy_term" not in topics, listed
    assert topics.get("/beyond/fuzzy_term", "").strip("[] ") == "sensor_msgs/msg/JointState", listed
    assert not any(t.endswith("/fuzzy_term") for t in topics if not t.startswith("/beyond/")), listed


def test_nodes_started_by_hand_that_disagree_say_why_the_loop_waits(tmp_path):
    """No parameters file check sees nodes started with different values (here: the controller's option set false by
    a second file keyed by its full name): the lockstep observer waits for a ``fuzzy_term`` no node publishes, and
    says so on /diagnostics (ERROR, logged) once the plant re-sends the unanswered state."""
    ctrl_false = tmp_path / "ctrl_false.yaml"
    ctrl_false.write_text("/dobc/adaptive_fuzzy_controller:\n  ros__parameters:\n    observer_fuzzy_drive: false\n")
    with Processes(logdir=tmp_path) as procs:
        for entry in node_table("lockstep", 1.0):
            overrides = [a for k, v in entry.parameters.items() for a in ("-p", f"{k}:={v}")]
            extra = ["--params-file", str(ctrl_false)] if entry.name == "adaptive_fuzzy_controller" else []
            procs.start(entry.name, node_cmd(entry.name, "--params-file", str(BEYOND), *extra, *overrides))
        said = wait_for(lambda: "no node publishes it" in procs.log("disturbance_observer"), 60)
        log = procs.log("disturbance_observer")
        assert said, log + procs.log("plant_simulator")
        assert procs.procs["plant_simulator"].poll() is None  # the loop waits (stop_time 1 s is never reached)
    assert "[ERROR]" in log and "the controller must run with observer_fuzzy_drive: true" in log, log
