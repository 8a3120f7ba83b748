"""ROS 2 launch file for the dobc_ros nodes (for users with a ROS 2 distro).

    ros2 launch dobc_ros dobc.launch.py                              # the default scenario, 25 s lockstep
    ros2 launch dobc_ros dobc.launch.py config:=/path/params.yaml mode:=realtime duration:=10
    ros2 launch dobc_ros dobc.launch.py composed:=true                # the four nodes in one process
    ros2 launch dobc_ros dobc.launch.py external_plant:=true          # every node but the plant simulator
    ros2 launch dobc_ros dobc.launch.py managed:=true                 # controller and observer as lifecycle nodes
    ros2 launch dobc_ros dobc.launch.py transport:=udp-loopback       # no shared memory (see below)
    ros2 launch dobc_ros dobc.launch.py controller:=receding config:=.../receding_working.yaml  # beyond the paper
                                                                      # (with composed:=true: composed_receding)
    ros2 launch dobc_ros dobc.launch.py --show-args                   # every argument, documented

It runs what ``dobc-launch`` runs: the processes, nodes and launcher
parameters come from :mod:`dobc_ros.launch_table` (:func:`~dobc_ros.launch_table.processes`,
:func:`~dobc_ros.launch_table.parameter_overrides`), given to each node after
the user's file, as ``dobc-launch`` does. Record with ``ros2 bag record -a``.

How it ends: the plant's exit ends the launch (the other nodes get SIGINT).
At ``stop_time`` (exit 0) the launch exits 0. If the plant exits with another
code (3: the loop diverged), or any other node exits while the run is up, the
launch logs that process's name and code and exits 1: ``ros2 launch``
returns what ``LaunchService.run()`` returns, which is 0 or 1 (1 when an
exception was raised in the launch), so the plant's own code cannot be passed
through; ``dobc-launch`` passes it through. Ctrl-C stops every node and the
launch exits 0 (``launch`` sets no code for SIGINT). With ``external_plant:=true``
no process ends the run by itself: it runs until Ctrl-C, or a node exits.

``managed:=true`` starts the controller and the observer as managed (lifecycle) nodes (``managed: true``,
:mod:`dobc_ros.ros.lifecycle`), as launch_ros ``LifecycleNode`` actions; with ``autostart:=true`` (the default)
the launch emits ``configure`` for each and ``activate`` once it has reached ``inactive`` from ``configuring``
(a launch_ros ``ChangeState`` event on an ``OnStateTransition``, handled once: a later deactivate, cleanup or
configure by hand is left alone). ``autostart:=false`` leaves them unconfigured for ``ros2 lifecycle set``. With
``composed:=true`` the nodes are managed but not driven (a ``LifecycleNode`` action names one node; its process
holds four): drive them with ``ros2 lifecycle set``; ``autostart:=true`` is then refused.

``transport:=udp-loopback`` gives every node process the variables of
:func:`dobc_ros.launch_table.transport_variables` (the shipped Fast DDS profile ``fastdds_udp_loopback.xml``: UDP on
127.0.0.1 only, no shared memory, so that a tool joining the graph stalls the nodes far less often;
docs/PERFORMANCE.md), as
``dobc-launch --transport udp-loopback`` does.
"""

import contextlib
import os
import tempfile

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit, OnShutdown
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition

from dobc_ros.configs import DEFAULT_CONFIG
from dobc_ros.core.config import SCHEMA
from dobc_ros.exit_codes import ExitCode
from dobc_ros.launch_table import DEFAULT_NAMESPACE, PACKAGE, TRANSPORTS, parameter_overrides, processes, transport_variables


class RunFailed(RuntimeError):
    """Raised in the launch to end it with exit status 1 (the only non-zero status ``LaunchService.run()`` returns)."""


def _describe(code):
    try:
        return f"code {code}: {ExitCode(code).name.lower()}"
    except ValueError:
        return f"code {code}" if code >= 0 else f"signal {-code}"


def _on_exit(name, ends_run):
    """The OnProcessExit callback of process ``name``: Shutdown at a clean end, RunFailed at a failure."""

    def handle(event, context):
        if context.is_shutdown:
            return None  # stopped by the launch (Ctrl-C, or the plant's end): nothing more to do
        if ends_run and event.returncode == 0:
            return [Shutdown(reason=f"{name} finished (stop_time reached)")]
        what = "ended the run" if ends_run else "exited while the run was up"
        raise RunFailed(f"{name} {what} with {_describe(event.returncode)}")

    return handle


def _remove(path):
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


def _flag(context, name):
    value = LaunchConfiguration(name).perform(context).strip().lower()
    if value not in ("true", "false"):
        raise RunFailed(f"{name}:={value!r}: give true or false")
    return value == "true"


def _processes(context, *args, **kwargs):
    config = LaunchConfiguration("config").perform(context)
    mode = LaunchConfiguration("mode").perform(context)
    namespace = LaunchConfiguration("namespace").perform(context)
    try:
        duration = float(LaunchConfiguration("duration").perform(context))
        controller = f"{LaunchConfiguration('controller').perform(context)}_controller"
        table = processes(mode, duration, composed=_flag(context, "composed"),
                          external_plant=_flag(context, "external_plant"), controller=controller)
    except ValueError as exc:
        raise RunFailed(str(exc)) from None
    managed, autostart = _flag(context, "managed"), _flag(context, "autostart")
    try:
        env = transport_variables(LaunchConfiguration("transport").perform(context), os.environ)
    except ValueError as exc:
        raise RunFailed(str(exc)) from None
    if managed and autostart and len(table) == 1 and len(table[0].nodes) > 1:
        raise RunFailed("autostart:=true drives one-node processes: with composed:=true give autostart:=false and "
                        "drive the managed nodes with ros2 lifecycle set")
    for entry in (n for p in table for n in p.nodes if managed and n.name in SCHEMA["managed"].nodes):
        entry.parameters["managed"] = True
    # the launcher's own values, keyed by each node's full name (as dobc-launch passes them)
    fd, overrides = tempfile.mkstemp(prefix="dobc-launch-", suffix=".yaml")
    with os.fdopen(fd, "w") as fh:
        yaml.safe_dump(parameter_overrides([n for p in table for n in p.nodes], namespace), fh)
    actions = [RegisterEventHandler(OnShutdown(on_shutdown=lambda event, ctx: _remove(overrides)))]
    for proc in table:
        # a one-node process is named after its node; the composed process names its four nodes itself
        name = {"name": proc.nodes[0].name} if len(proc.nodes) == 1 else {}
        lifecycle = bool(name) and proc.nodes[0].parameters.get("managed") is True
        node = (LifecycleNode if lifecycle else Node)(package=PACKAGE, executable=proc.executable, namespace=namespace,
                                                      output="screen", parameters=[config, overrides],
                                                      **name, **({"additional_env": env} if env else {}))
        actions += [node, RegisterEventHandler(OnProcessExit(target_action=node,
                                                             on_exit=_on_exit(proc.executable, proc.ends_run)))]
        if lifecycle and autostart:
            actions += _autostart(node)
    return actions


def _change(node, transition_id):
    return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node), transition_id=transition_id))


def _autostart(node):
    """configure now; activate once the node has reached inactive from configuring (once)."""
    activate = OnStateTransition(target_lifecycle_node=node, start_state="configuring", goal_state="inactive",
                                 entities=[_change(node, Transition.TRANSITION_ACTIVATE)], handle_once=True)
    return [RegisterEventHandler(activate), _change(node, Transition.TRANSITION_CONFIGURE)]


def generate_launch_description():
    # the installed share/dobc_ros/config copy of the default scenario (dobc_ros.configs names it)
    default_config = os.path.join(get_package_share_directory(PACKAGE), "config", DEFAULT_CONFIG)
    return LaunchDescription([
        DeclareLaunchArgument("config", default_value=default_config,
                              description="ROS 2 parameters file of the scenario (default: the installed package's "
                                          "default scenario)"),
        DeclareLaunchArgument("mode", default_value="lockstep", choices=["lockstep", "realtime"],
                              description="lockstep: the plant advances once every node has answered (sim time); "
                                          "realtime: wall-clock rate"),
        DeclareLaunchArgument("duration", default_value="25.0",
                              description="simulated seconds: the plant's stop_time, whose end ends the launch"),
        DeclareLaunchArgument("composed", default_value="false", choices=["true", "false"],
                              description="run the four nodes in one process (ros2 run dobc_ros composed): "
                                          "faster, but a fault of one node ends all four"),
        DeclareLaunchArgument("controller", default_value="adaptive_fuzzy", choices=["adaptive_fuzzy", "receding"],
                              description="adaptive_fuzzy: the paper's controller; receding: the receding-horizon "
                                          "controller (beyond the paper: knows the band; needs casadi and "
                                          "observer_drive: applied_input)"),
        DeclareLaunchArgument("external_plant", default_value="false", choices=["true", "false"],
                              description="run every node but the plant simulator (a robot or another simulator "
                                          "is the plant); the launch then runs until Ctrl-C"),
        DeclareLaunchArgument("managed", default_value="false", choices=["true", "false"],
                              description="start the controller and the observer as managed (lifecycle) nodes, "
                                          "unconfigured (managed: true); see autostart"),
        DeclareLaunchArgument("autostart", default_value="true", choices=["true", "false"],
                              description="with managed:=true: configure the managed nodes, then activate them once "
                                          "inactive; false leaves them unconfigured for ros2 lifecycle set"),
        DeclareLaunchArgument("namespace", default_value=DEFAULT_NAMESPACE, description="namespace of the nodes"),
        DeclareLaunchArgument("transport", default_value="default", choices=list(TRANSPORTS),
                              description="DDS transports of the nodes: Fast DDS's default (shared memory + UDP), or "
                                          "udp-loopback (UDP on 127.0.0.1 only: joining tools stall the nodes far less often)"),
        OpaqueFunction(function=_processes),
    ])
