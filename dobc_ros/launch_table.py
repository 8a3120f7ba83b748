"""The one table both launchers are generated from: which processes and nodes run, with which arguments.

``dobc-launch`` (no ROS distro needed) and ``launch/dobc.launch.py`` (for a
ROS 2 distro) both call :func:`node_table` (and the launch file
:func:`processes` and :func:`parameter_overrides`), so they cannot disagree.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

NODE_NAMES = ("plant_simulator", "disturbance_observer", "adaptive_fuzzy_controller", "reference_generator")
#: the controllers a run can use in the controller's place: the paper's, or the receding-horizon one (beyond the
#: paper, :mod:`dobc_ros.nodes.receding_controller`)
CONTROLLERS = ("adaptive_fuzzy_controller", "receding_controller")
PACKAGE = "dobc_ros"
DEFAULT_NAMESPACE = "/dobc"
#: the node whose exit ends a run (at ``stop_time``, or when the loop diverges)
PLANT = "plant_simulator"
#: the executable that runs the four nodes in one process (:mod:`dobc_ros.nodes.composed`)
COMPOSED = "composed"
#: the one-process executable of each controller (:mod:`dobc_ros.nodes.composed_receding` for the receding one)
COMPOSED_BY_CONTROLLER = {"adaptive_fuzzy_controller": COMPOSED, "receding_controller": "composed_receding"}
#: the nodes' DDS transports: Fast DDS's own (shared memory + UDP), or UDP on 127.0.0.1 only (a shipped profile)
TRANSPORTS = ("default", "udp-loopback")
#: the shipped Fast DDS participant profile of ``udp-loopback`` (in ``config/``)
UDP_LOOPBACK_PROFILE = "fastdds_udp_loopback.xml"
#: distros whose rmw_fastrtps is on Fast DDS 2 (profiles file variable ``FASTRTPS_DEFAULT_PROFILES_FILE``)
FAST_DDS_2_DISTROS = ("humble", "iron", "jazzy")


def profile_variable(environ: Mapping[str, str]) -> str:
    """The variable naming a Fast DDS XML profiles file for the ROS 2 in use.

    Fast DDS 2 (Jazzy and older) reads ``FASTRTPS_DEFAULT_PROFILES_FILE`` only; Fast DDS 3 (Kilted on) reads
    ``FASTDDS_DEFAULT_PROFILES_FILE`` (and the old name with a deprecation warning per participant). The distro is
    ``ROS_DISTRO`` where a ROS 2 install is sourced, otherwise the installed wheels (``ros-jazzy-*`` names Jazzy's).
    """
    distro = environ.get("ROS_DISTRO", "").strip().lower()
    if not distro:
        try:
            from importlib.metadata import PackageNotFoundError, distribution
            distribution("ros-jazzy-rmw-fastrtps-cpp")
            distro = "jazzy"
        except PackageNotFoundError:
            distro = "kilted"
    return "FASTRTPS_DEFAULT_PROFILES_FILE" if distro in FAST_DDS_2_DISTROS else "FASTDDS_DEFAULT_PROFILES_FILE"


def transport_variables(transport: str, environ: Mapping[str, str]) -> dict[str, str]:
    """The environment variables a node process gets for ``transport`` on top of ``environ`` (none for ``"default"``).

    ``"udp-loopback"``: the Fast DDS profiles variable (:func:`profile_variable`) names the installed
    :data:`UDP_LOOPBACK_PROFILE` (one UDPv4 transport allowed on 127.0.0.1 only, no shared memory), and
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``, because under ``LOCALHOST`` rmw_fastrtps sets its own transports
    (shared memory and UDP) and ignores a profile's; the profile's interface allowlist keeps the traffic on this
    machine. A ``ROS_LOCALHOST_ONLY`` in ``environ`` (deprecated; honoured where set to 1) is set to 0.
    Why: with shared memory, a participant that joins can stall a node process's deliveries for ~335 ms
    (docs/PERFORMANCE.md, "The cause, in Fast DDS"; measured without it in "Joiners without shared memory").

    Raises
    ------
    ValueError
        ``transport`` is not one of :data:`TRANSPORTS`.
    dobc_ros.core.errors.ConfigError
        The profile is not installed.
    """
    if transport not in TRANSPORTS:
        raise ValueError(f"transport must be one of {', '.join(TRANSPORTS)}, got {transport!r}")
    if transport == "default":
        return {}
    from .configs import shipped_config
    out = {profile_variable(environ): str(shipped_config(UDP_LOOPBACK_PROFILE)), "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    if "ROS_LOCALHOST_ONLY" in environ:
        out["ROS_LOCALHOST_ONLY"] = "0"
    return out


@dataclass
class NodeEntry:
    """One node: its executable (== node name) and the parameters the launcher adds to the file's."""

    name: str
    parameters: dict[str, object] = field(default_factory=dict)


@dataclass
class Process:
    """One OS process of a run.

    Attributes
    ----------
    executable : str
        The console script in ``lib/dobc_ros`` (what ``ros2 run dobc_ros <executable>`` starts).
    nodes : list of NodeEntry
        The nodes it creates: one, or the four of :data:`COMPOSED`.
    ends_run : bool
        Its exit ends the run (the plant's process); the exit of any other one before that is a failure.
    """

    executable: str
    nodes: list[NodeEntry]
    ends_run: bool


def layout_problem(values: Mapping[str, object], controller: str) -> str | None:
    """Why the validated parameter set ``values`` cannot run with ``controller`` (one of :data:`CONTROLLERS`), or
    None: the receding controller publishes no virtual control and no fuzzy term, so the observer must be driven
    by the applied input (``observer_drive: applied_input``) without ``observer_fuzzy_drive``."""
    if controller not in CONTROLLERS:
        return f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}"
    if controller == "receding_controller":
        if values.get("observer_drive") != "applied_input":
            return (f"the receding_controller publishes no virtual control: the observer needs observer_drive: "
                    f"applied_input, the config has {values.get('observer_drive')!r}")
        if values.get("observer_fuzzy_drive"):
            return "the receding_controller publishes no fuzzy_term: observer_fuzzy_drive must be false"
    return None


def node_table(mode: str, duration: float, recorders: int = 0,
               controller: str = "adaptive_fuzzy_controller") -> list[NodeEntry]:
    """The four nodes for ``mode`` (``lockstep``/``realtime``), running ``duration`` simulated seconds, with
    ``controller`` (one of :data:`CONTROLLERS`) as the controller.

    The plant gets ``stop_time`` and, in lockstep, waits for ``3 + recorders``
    state subscribers; in lockstep the other three follow the plant's ``/clock``
    (``use_sim_time``).
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    entries = []
    for name in (controller if n == "adaptive_fuzzy_controller" else n for n in NODE_NAMES):
        params: dict[str, object] = {"time_mode": mode}
        if name == PLANT:
            params["stop_time"] = float(duration)
            params["start_after_subscribers"] = 3 + recorders
        elif mode == "lockstep":
            params["use_sim_time"] = True
        entries.append(NodeEntry(name, params))
    return entries


def processes(mode: str, duration: float, recorders: int = 0, composed: bool = False,
              external_plant: bool = False, controller: str = "adaptive_fuzzy_controller") -> list[Process]:
    """The processes of a run: one per node of :func:`node_table`, or the one composed process of the controller
    (:data:`COMPOSED_BY_CONTROLLER`).

    ``external_plant`` leaves the plant simulator out (a robot or another
    simulator publishes the state, and ``/clock`` in lockstep); then no process
    ends the run by itself.

    Raises
    ------
    ValueError
        ``composed`` with ``external_plant`` (the composed process always creates the plant).
    """
    if composed and external_plant:
        raise ValueError("composed and external_plant exclude each other: the composed process always runs the plant")
    entries = node_table(mode, duration, recorders, controller)
    if composed:
        return [Process(COMPOSED_BY_CONTROLLER[controller], entries, ends_run=True)]
    return [Process(e.name, [e], ends_run=e.name == PLANT) for e in entries if not (external_plant and e.name == PLANT)]


def parameter_overrides(entries: list[NodeEntry], namespace: str = DEFAULT_NAMESPACE) -> dict[str, object]:
    """The launcher's parameters as a ROS 2 parameters-file document, keyed by each node's full name.

    Given after the user's file (``--params-file USER --params-file THIS``): rcl
    lets a node-specific key of the user's file beat a wildcard (``-p``, or a
    launch ``Node``'s dict without a name), but not an exact key given later.
    """
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return {f"{ns}/{e.name}": {"ros__parameters": dict(e.parameters)} for e in entries}
