"""launch/dobc.launch.py: its arguments, its exit handling, and that it runs what ``dobc-launch`` runs.

``launch``/``launch_ros`` are not on PyPI, so CI checks the file three ways without them: its syntax tree
(every argument declared with a description, the exit handler registered on each node, no node table of its
own), and a run of its functions against small stand-ins for the launch API that record what the file builds
(the nodes, their parameters, the exit handlers' answers). Where the real ``launch``, ``launch_ros`` and colcon
are importable (a ROS 2 distro, or the upstream sources installed by hand), the last tests load the
description with the real API and run it with ``LaunchService`` on a colcon-built workspace.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import shutil
import subprocess
import sys
import types
from pathlib import Path

import pytest
import yaml

from dobc_ros.launch_table import NODE_NAMES, PLANT, node_table

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / "launch" / "dobc.launch.py"
ARGUMENTS = {"config", "mode", "duration", "composed", "external_plant", "managed", "autostart", "namespace", "transport",
             "controller"}
MANAGED = ("disturbance_observer", "adaptive_fuzzy_controller")


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and (getattr(n.func, "id", None) == name or getattr(n.func, "attr", None) == name)]


def _kw(call: ast.Call, name: str) -> ast.expr | None:
    return next((k.value for k in call.keywords if k.arg == name), None)


@pytest.fixture(scope="module")
def tree() -> ast.Module:
    return ast.parse(LAUNCH_FILE.read_text(), filename=str(LAUNCH_FILE))


# ------------------------------------------------------------------ the syntax tree

def test_every_argument_is_declared_with_a_description(tree):
    declared = {}
    for call in _calls(tree, "DeclareLaunchArgument"):
        assert isinstance(call.args[0], ast.Constant), ast.unparse(call)
        desc = _kw(call, "description")
        assert isinstance(desc, ast.Constant), f"{call.args[0].value}: no description (a string literal)"
        assert len(desc.value) > 15, f"{call.args[0].value}: description {desc.value!r} says nothing"
        declared[call.args[0].value] = call
    assert set(declared) == ARGUMENTS
    used = {c.args[0].value for c in _calls(tree, "LaunchConfiguration") if isinstance(c.args[0], ast.Constant)}
    flags = {c.args[1].value for c in _calls(tree, "_flag")}
    assert used | flags == ARGUMENTS, "an argument is declared but never read, or read but never declared"
    for flag in ("composed", "external_plant", "managed", "autostart"):
        assert ast.literal_eval(_kw(declared[flag], "choices")) == ["true", "false"]
        assert ast.literal_eval(_kw(declared[flag], "default_value")) == ("true" if flag == "autostart" else "false")
    assert ast.literal_eval(_kw(declared["mode"], "choices")) == ["lockstep", "realtime"]


def _is_node_class(func: ast.expr) -> bool:
    """``Node``, or ``(LifecycleNode if ... else Node)``: the one constructor call of the loop."""
    if isinstance(func, ast.IfExp):
        return {getattr(func.body, "id", None), getattr(func.orelse, "id", None)} == {"LifecycleNode", "Node"}
    return getattr(func, "id", None) == "Node"


def test_an_exit_handler_is_registered_on_every_node_it_starts(tree):
    nodes = [n for n in ast.walk(tree) if isinstance(n, ast.Assign) and isinstance(n.value, ast.Call)
             and _is_node_class(n.value.func)]
    ctors = [c for c in ast.walk(tree) if isinstance(c, ast.Call) and _is_node_class(c.func)]
    assert len(nodes) == 1 and len(ctors) == 1, "one Node(...) (or LifecycleNode) in the loop over the processes"
    assert not _calls(tree, "LifecycleNode"), "a LifecycleNode built elsewhere would have no exit handler"
    node_var = nodes[0].targets[0].id
    handlers = [c for c in _calls(tree, "OnProcessExit") if isinstance(_kw(c, "target_action"), ast.Name)
                and _kw(c, "target_action").id == node_var]
    assert len(handlers) == 1, "OnProcessExit(target_action=<the Node>) missing"
    assert any(handlers[0] in ast.walk(r) for r in _calls(tree, "RegisterEventHandler"))
    assert _kw(handlers[0], "on_exit") is not None
    # the clean end is a Shutdown, the failure an exception (LaunchService.run() then returns 1)
    assert _calls(tree, "Shutdown") and any(isinstance(n, ast.Raise) for n in ast.walk(tree))


def test_the_node_table_comes_from_launch_table(tree):
    imports = {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module == "dobc_ros.launch_table"
               for a in n.names}
    assert {"processes", "parameter_overrides"} <= imports
    literals = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    own = literals & {*NODE_NAMES, "stop_time", "use_sim_time", "start_after_subscribers", "time_mode"}
    assert not own, f"the launch file names nodes or launcher parameters itself: {own}"


# ------------------------------------------------------------------ the file's functions on stand-ins

class _Recorded:
    """A stand-in for a launch class: keeps its constructor's arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration(_Recorded):
    def perform(self, context):
        return context.launch_configurations[self.args[0]]


def _load_with_stand_ins(monkeypatch) -> types.ModuleType:
    mods = {name: types.ModuleType(name) for name in (
        "launch", "launch.actions", "launch.event_handlers", "launch.events", "launch.substitutions", "launch_ros",
        "launch_ros.actions", "launch_ros.event_handlers", "launch_ros.events", "launch_ros.events.lifecycle",
        "ament_index_python", "ament_index_python.packages")}
    mods["launch"].LaunchDescription = lambda entities: list(entities)
    for cls in ("DeclareLaunchArgument", "EmitEvent", "OpaqueFunction", "RegisterEventHandler", "Shutdown"):
        setattr(mods["launch.actions"], cls, type(cls, (_Recorded,), {}))
    mods["launch.events"].matches_action = lambda action: ("matches", action)
    mods["launch_ros.actions"].LifecycleNode = type("LifecycleNode", (_Recorded,), {})
    mods["launch_ros.event_handlers"].OnStateTransition = type("OnStateTransition", (_Recorded,), {})
    mods["launch_ros.events.lifecycle"].ChangeState = type("ChangeState", (_Recorded,), {})
    for cls in ("OnProcessExit", "OnShutdown"):
        setattr(mods["launch.event_handlers"], cls, type(cls, (_Recorded,), {}))
    mods["launch.substitutions"].LaunchConfiguration = _LaunchConfiguration
    mods["launch_ros.actions"].Node = type("Node", (_Recorded,), {})
    mods["ament_index_python.packages"].get_package_share_directory = lambda pkg: f"/opt/share/{pkg}"
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("dobc_launch_file", LAUNCH_FILE)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _Context:
    def __init__(self, **configurations):
        self.launch_configurations = configurations
        self.is_shutdown = False


def _run(monkeypatch, **overrides):
    """generate_launch_description() with its defaults and ``overrides``; the actions its OpaqueFunction returns."""
    module = _load_with_stand_ins(monkeypatch)
    entities = module.generate_launch_description()
    declared = {e.args[0]: e.kwargs["default_value"] for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    (opaque,) = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    context = _Context(**(declared | overrides))
    return module, context, opaque.kwargs["function"](context), declared


def _nodes_and_handlers(actions):
    nodes = [a for a in actions if type(a).__name__ in ("Node", "LifecycleNode")]
    handlers = {id(h.args[0].kwargs["target_action"]): h.args[0].kwargs["on_exit"] for h in actions
                if type(h).__name__ == "RegisterEventHandler" and type(h.args[0]).__name__ == "OnProcessExit"}
    return nodes, handlers


def _overrides(node) -> dict:
    config, overrides = node.kwargs["parameters"]
    return yaml.safe_load(Path(overrides).read_text())


def test_default_config_is_the_installed_default_scenario(monkeypatch):
    _, _, _, declared = _run(monkeypatch)
    assert declared["config"] == "/opt/share/dobc_ros/config/paper_sec5_working.yaml"
    assert (ROOT / "config" / "paper_sec5_working.yaml").is_file()  # and setup.py installs config/*.yaml there
    assert declared["mode"] == "lockstep" and declared["duration"] == "25.0" and declared["namespace"] == "/dobc"


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_separate_processes_are_the_nodes_and_parameters_of_dobc_launch(monkeypatch, tmp_path, mode):
    from dobc_ros.launcher import Launch

    _, _, actions, _ = _run(monkeypatch, mode=mode, duration="5", config=str(tmp_path / "p.yaml"))
    nodes, handlers = _nodes_and_handlers(actions)
    assert [n.kwargs["executable"] for n in nodes] == list(NODE_NAMES)
    assert [n.kwargs["name"] for n in nodes] == list(NODE_NAMES)
    assert all(n.kwargs["package"] == "dobc_ros" and n.kwargs["namespace"] == "/dobc" for n in nodes)
    assert all(n.kwargs["parameters"][0] == str(tmp_path / "p.yaml") for n in nodes)  # the user's file first
    doc = _overrides(nodes[0])
    assert all(_overrides(n) == doc for n in nodes)
    # what the README promises, written out here, and what dobc-launch gives each node
    sim_time = {"use_sim_time": True} if mode == "lockstep" else {}
    assert doc["/dobc/plant_simulator"]["ros__parameters"] == {"time_mode": mode, "stop_time": 5.0,
                                                                "start_after_subscribers": 3}
    for name in NODE_NAMES[1:]:
        assert doc[f"/dobc/{name}"]["ros__parameters"] == {"time_mode": mode, **sim_time}
    launcher = Launch(str(tmp_path / "p.yaml"), mode, 5.0)
    assert {f"/dobc/{n}": {"ros__parameters": e.parameters} for n, e in launcher.entries.items()} == doc
    assert set(handlers) == {id(n) for n in nodes}


def test_composed_is_one_process_named_by_its_nodes(monkeypatch):
    _, _, actions, _ = _run(monkeypatch, composed="true", duration="2")
    nodes, handlers = _nodes_and_handlers(actions)
    assert [n.kwargs["executable"] for n in nodes] == ["composed"]
    assert "name" not in nodes[0].kwargs  # a name would rename all four nodes to one
    assert set(_overrides(nodes[0])) == {f"/dobc/{n}" for n in NODE_NAMES}
    assert set(handlers) == {id(nodes[0])}


def test_external_plant_starts_every_node_but_the_plant(monkeypatch):
    _, _, actions, _ = _run(monkeypatch, external_plant="true", mode="lockstep")
    nodes, _ = _nodes_and_handlers(actions)
    assert [n.kwargs["executable"] for n in nodes] == list(NODE_NAMES[1:])
    assert all(p["ros__parameters"]["use_sim_time"] for p in _overrides(nodes[0]).values())


@pytest.mark.parametrize("composed", ["false", "true"])
def test_udp_loopback_gives_every_process_the_launchers_transport_variables(monkeypatch, composed):
    from dobc_ros.launch_table import profile_variable, transport_variables

    monkeypatch.setenv("ROS_LOCALHOST_ONLY", "1")  # a deprecated export Jazzy would still honour: turned off
    _, _, actions, declared = _run(monkeypatch, transport="udp-loopback", composed=composed)
    nodes, _ = _nodes_and_handlers(actions)
    want = transport_variables("udp-loopback", {"ROS_LOCALHOST_ONLY": "1"})
    assert nodes and all(n.kwargs["additional_env"] == want for n in nodes)
    assert want["ROS_LOCALHOST_ONLY"] == "0" and want["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert Path(want[profile_variable({})]).is_file()
    # the default leaves the processes' environment alone (the user's shell decides, as ros2 launch does)
    assert declared["transport"] == "default"
    nodes, _ = _nodes_and_handlers(_run(monkeypatch, composed=composed)[2])
    assert all("additional_env" not in n.kwargs for n in nodes)


def test_the_profile_variable_follows_the_fast_dds_of_the_distro():
    import importlib.metadata

    from dobc_ros.launch_table import profile_variable, transport_variables

    assert profile_variable({"ROS_DISTRO": "jazzy"}) == "FASTRTPS_DEFAULT_PROFILES_FILE"  # Fast DDS 2.14
    assert profile_variable({"ROS_DISTRO": "humble"}) == "FASTRTPS_DEFAULT_PROFILES_FILE"
    assert profile_variable({"ROS_DISTRO": "kilted"}) == "FASTDDS_DEFAULT_PROFILES_FILE"  # Fast DDS 3
    assert profile_variable({"ROS_DISTRO": "rolling"}) == "FASTDDS_DEFAULT_PROFILES_FILE"
    try:  # without ROS_DISTRO (pip wheels): the installed wheels decide
        importlib.metadata.distribution("ros-jazzy-rmw-fastrtps-cpp")
        wheels = "FASTRTPS_DEFAULT_PROFILES_FILE"
    except importlib.metadata.PackageNotFoundError:
        wheels = "FASTDDS_DEFAULT_PROFILES_FILE"
    assert profile_variable({}) == wheels
    assert set(transport_variables("udp-loopback", {"ROS_DISTRO": "jazzy"})) == {"FASTRTPS_DEFAULT_PROFILES_FILE",
                                                                                 "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    assert transport_variables("default", {"ROS_LOCALHOST_ONLY": "1"}) == {}
    with pytest.raises(ValueError, match="must be one of"):
        transport_variables("shm", {})


@pytest.mark.parametrize("bad", [{"composed": "true", "external_plant": "true"}, {"composed": "yes"},
                                 {"duration": "five"}, {"managed": "1"}, {"managed": "true", "autostart": "maybe"},
                                 {"transport": "shm"}])
def test_bad_arguments_end_the_launch_with_an_error(monkeypatch, bad):
    with pytest.raises(RuntimeError):
        _run(monkeypatch, **bad)


def test_exit_handlers_shut_down_at_the_plants_end_and_fail_otherwise(monkeypatch):
    module, context, actions, _ = _run(monkeypatch, duration="5")
    nodes, handlers = _nodes_and_handlers(actions)
    by_name = {n.kwargs["name"]: handlers[id(n)] for n in nodes}
    event = types.SimpleNamespace
    done = by_name[PLANT](event(returncode=0), context)
    assert [type(a).__name__ for a in done] == ["Shutdown"] and "stop_time" in done[0].kwargs["reason"]
    with pytest.raises(module.RunFailed, match=r"plant_simulator ended the run with code 3: diverged"):
        by_name[PLANT](event(returncode=3), context)
    # another node ending while the run is up (even with 0) is a failure; during the shutdown it is not
    with pytest.raises(module.RunFailed, match=r"adaptive_fuzzy_controller exited while the run was up with signal 9"):
        by_name["adaptive_fuzzy_controller"](event(returncode=-9), context)
    with pytest.raises(module.RunFailed):
        by_name["reference_generator"](event(returncode=0), context)
    context.is_shutdown = True
    assert by_name["adaptive_fuzzy_controller"](event(returncode=-2), context) is None
    assert by_name[PLANT](event(returncode=3), context) is None


def test_the_overrides_file_is_removed_at_shutdown(monkeypatch):
    _, context, actions, _ = _run(monkeypatch)
    nodes, _ = _nodes_and_handlers(actions)
    path = Path(nodes[0].kwargs["parameters"][1])
    (on_shutdown,) = [a.args[0].kwargs["on_shutdown"] for a in actions if type(a).__name__ == "RegisterEventHandler"
                      and type(a.args[0]).__name__ == "OnShutdown"]
    assert path.is_file()
    on_shutdown(None, context)
    assert not path.exists()
    on_shutdown(None, context)  # a second Shutdown event is harmless


def _emitted(action) -> tuple[object, int]:
    """The (matched node, transition id) of an ``EmitEvent(ChangeState(...))`` stand-in."""
    assert type(action).__name__ == "EmitEvent"
    event = action.kwargs["event"]
    assert type(event).__name__ == "ChangeState"
    return event.kwargs["lifecycle_node_matcher"][1], event.kwargs["transition_id"]


def test_managed_starts_the_controller_and_observer_as_lifecycle_nodes_and_autostarts_them(monkeypatch, tmp_path):
    from lifecycle_msgs.msg import Transition

    from dobc_ros.launcher import Launch

    _, _, actions, _ = _run(monkeypatch, managed="true", duration="5", config=str(tmp_path / "p.yaml"))
    nodes, handlers = _nodes_and_handlers(actions)
    assert {n.kwargs["name"]: type(n).__name__ for n in nodes} == {
        "plant_simulator": "Node", "reference_generator": "Node",
        "disturbance_observer": "LifecycleNode", "adaptive_fuzzy_controller": "LifecycleNode"}
    assert set(handlers) == {id(n) for n in nodes}  # the exit handlers stay on every node
    doc = _overrides(nodes[0])
    assert [n for n in NODE_NAMES if doc[f"/dobc/{n}"]["ros__parameters"].get("managed") is True] == list(MANAGED)
    # dobc-launch --managed gives the same parameters
    launcher = Launch(str(tmp_path / "p.yaml"), "lockstep", 5.0, managed=True)
    assert {f"/dobc/{n}": {"ros__parameters": e.parameters} for n, e in launcher.entries.items()} == doc
    lifecycle = [n for n in nodes if type(n).__name__ == "LifecycleNode"]
    configures = [_emitted(a) for a in actions if type(a).__name__ == "EmitEvent"]
    assert configures == [(n, Transition.TRANSITION_CONFIGURE) for n in lifecycle]
    on_inactive = [a.args[0] for a in actions if type(a).__name__ == "RegisterEventHandler"
                   and type(a.args[0]).__name__ == "OnStateTransition"]
    assert [h.kwargs["target_lifecycle_node"] for h in on_inactive] == lifecycle
    for h in on_inactive:  # activate after configure only (not after a deactivate), and only once
        assert (h.kwargs["start_state"], h.kwargs["goal_state"], h.kwargs["handle_once"]) == ("configuring", "inactive", True)
        assert [_emitted(e) for e in h.kwargs["entities"]] == [(h.kwargs["target_lifecycle_node"], Transition.TRANSITION_ACTIVATE)]
    # each configure comes after its node (whose action registers the ChangeState handler) and its activate handler
    for node in lifecycle:
        emit = next(i for i, a in enumerate(actions) if type(a).__name__ == "EmitEvent" and _emitted(a)[0] is node)
        assert actions.index(node) < emit and any(
            type(a).__name__ == "RegisterEventHandler" and a.args[0].kwargs.get("target_lifecycle_node") is node
            for a in actions[:emit])


def test_managed_without_autostart_only_sets_the_parameter(monkeypatch):
    _, _, actions, _ = _run(monkeypatch, managed="true", autostart="false")
    nodes, _ = _nodes_and_handlers(actions)
    assert sum(type(n).__name__ == "LifecycleNode" for n in nodes) == 2
    assert not [a for a in actions if type(a).__name__ == "EmitEvent"]
    assert not [a for a in actions if type(a).__name__ == "RegisterEventHandler" and type(a.args[0]).__name__ == "OnStateTransition"]


def test_managed_composed_sets_the_parameter_and_refuses_autostart(monkeypatch):
    with pytest.raises(RuntimeError, match="autostart:=true drives one-node processes"):  # the file's RunFailed
        _run(monkeypatch, managed="true", composed="true")
    _, _, actions, _ = _run(monkeypatch, managed="true", composed="true", autostart="false")
    nodes, _ = _nodes_and_handlers(actions)
    assert [type(n).__name__ for n in nodes] == ["Node"]
    doc = _overrides(nodes[0])
    assert [n for n in NODE_NAMES if doc[f"/dobc/{n}"]["ros__parameters"].get("managed")] == list(MANAGED)


def test_unmanaged_is_unchanged(monkeypatch):
    _, _, actions, _ = _run(monkeypatch, autostart="true")
    nodes, _ = _nodes_and_handlers(actions)
    assert all(type(n).__name__ == "Node" for n in nodes)
    assert not any("managed" in p["ros__parameters"] for p in _overrides(nodes[0]).values())
    assert not [a for a in actions if type(a).__name__ == "EmitEvent"]


def test_node_table_is_what_the_plant_needs():
    """The table itself, written out (not recomputed): lockstep waits for 3 subscribers plus the recorders."""
    plant, *others = node_table("lockstep", 2.5, recorders=1)
    assert (plant.name, plant.parameters) == (PLANT, {"time_mode": "lockstep", "stop_time": 2.5,
                                                      "start_after_subscribers": 4})
    assert [o.parameters for o in others] == [{"time_mode": "lockstep", "use_sim_time": True}] * 3
    assert all("use_sim_time" not in e.parameters for e in node_table("realtime", 1.0))


# ------------------------------------------------------------------ the real launch API (skipped without it)

HAVE_LAUNCH = all(importlib.util.find_spec(m) is not None for m in ("launch", "launch_ros"))
COLCON = shutil.which("colcon") or shutil.which("colcon", path=str(Path(sys.executable).parent))
needs_launch = pytest.mark.skipif(not HAVE_LAUNCH, reason="launch/launch_ros not importable (not on PyPI)")


@needs_launch
def test_real_launch_api_loads_the_description(tmp_path, monkeypatch):
    from launch import LaunchContext
    from launch.launch_description_sources import get_launch_description_from_python_launch_file

    index = tmp_path / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True)
    (index / "dobc_ros").touch()  # the package's ament index entry, as setup.py installs it
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    description = get_launch_description_from_python_launch_file(str(LAUNCH_FILE))
    args = {a.name: a for a in description.get_launch_arguments()}
    assert set(args) == ARGUMENTS and all(len(a.description) > 15 for a in args.values())
    assert args["config"].default_value[0].text == str(tmp_path / "share" / "dobc_ros" / "config" / "paper_sec5_working.yaml")
    context = LaunchContext()
    context.launch_configurations.update({"config": "/tmp/x.yaml", "mode": "lockstep", "duration": "1",
                                          "composed": "false", "external_plant": "false", "managed": "false",
                                          "autostart": "true", "namespace": "/dobc", "transport": "udp-loopback"})
    (opaque,) = [e for e in description.entities if type(e).__name__ == "OpaqueFunction"]
    actions = opaque.execute(context)
    nodes = [a for a in actions if type(a).__name__ == "Node"]
    assert [n.node_executable for n in nodes] == list(NODE_NAMES)
    assert sum(type(a).__name__ == "RegisterEventHandler" for a in actions) == len(nodes) + 1
    # the transport's variables reach the real Node actions (launch's ExecuteProcess additional_env)
    from dobc_ros.launch_table import transport_variables

    want = transport_variables("udp-loopback", os.environ)
    for n in nodes:
        got = {"".join(s.perform(context) for s in k): "".join(s.perform(context) for s in v) for k, v in n.additional_env}
        assert got == want, got


@pytest.mark.live
@needs_launch
@pytest.mark.skipif(COLCON is None, reason="colcon not installed")
@pytest.mark.timeout(300)
def test_real_launch_service_ends_with_the_plant(tmp_path):
    """A colcon-built workspace run by LaunchService, as ``ros2 launch`` runs it: 0 at stop_time, 1 on divergence."""
    import os

    from ros_helpers import fresh_domain_id, ros_env

    src = tmp_path / "ws" / "src" / "dobc_ros"
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                            capture_output=True, text=True).stdout.split()
    for f in listed:
        if (ROOT / f).is_file():  # the work tree as it is (a file deleted but not yet committed is gone)
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, src / f)
    b = subprocess.run([str(COLCON), "build"], cwd=tmp_path / "ws", capture_output=True, text=True, timeout=300)
    assert b.returncode == 0, b.stdout + b.stderr
    prefix = tmp_path / "ws" / "install" / "dobc_ros"
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = os.environ | ros_env(fresh_domain_id()) | {
        "AMENT_PREFIX_PATH": f"{prefix}:{os.environ.get('AMENT_PREFIX_PATH', '')}".rstrip(":"),
        "PYTHONPATH": f"{site}:{os.environ.get('PYTHONPATH', '')}".rstrip(":")}
    run = ("import sys; from launch import LaunchDescription, LaunchService;"
           "from launch.actions import IncludeLaunchDescription;"
           "from launch.launch_description_sources import PythonLaunchDescriptionSource as S;"
           "ls = LaunchService(argv=sys.argv[2:]);"
           "ls.include_launch_description(LaunchDescription([IncludeLaunchDescription(S(sys.argv[1]),"
           " launch_arguments=[a.split(':=') for a in sys.argv[2:]])]));"
           "sys.exit(ls.run())")
    launch_file = str(prefix / "share" / "dobc_ros" / "launch" / "dobc.launch.py")
    ok = subprocess.run([sys.executable, "-c", run, launch_file, "duration:=2"], env=env, capture_output=True,
                        text=True, timeout=120)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "process[plant_simulator-1] was required: shutting down launched system" in ok.stdout + ok.stderr
    bad = subprocess.run([sys.executable, "-c", run, launch_file, "duration:=5",
                          f"config:={ROOT / 'config' / 'paper_sec5.yaml'}"], env=env, capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 1, bad.stdout + bad.stderr
    assert "plant_simulator ended the run with code 3: diverged" in bad.stdout + bad.stderr
