"""The one table both launchers are generated from: which nodes run, and with which arguments.

``dobc-launch`` (no ROS distro needed) and ``launch/dobc.launch.py`` (for a
ROS 2 distro) both call :func:`node_table`, so they cannot disagree.
"""

from __future__ import annotations

from dataclasses import dataclass, field

NODE_NAMES = ("plant_simulator", "disturbance_observer", "adaptive_fuzzy_controller", "reference_generator")
PACKAGE = "dobc_ros"
DEFAULT_NAMESPACE = "/dobc"


@dataclass
class NodeEntry:
    """One node: its executable (== node name) and the parameters the launcher adds to the file's."""

    name: str
    parameters: dict[str, object] = field(default_factory=dict)


def node_table(mode: str, duration: float, recorders: int = 0) -> list[NodeEntry]:
    """The four nodes for ``mode`` (``lockstep``/``realtime``), running ``duration`` simulated seconds.

    The plant gets ``stop_time`` and, in lockstep, waits for ``3 + recorders``
    state subscribers; in lockstep the other three follow the plant's ``/clock``
    (``use_sim_time``).
    """
    entries = []
    for name in NODE_NAMES:
        params: dict[str, object] = {"time_mode": mode}
        if name == "plant_simulator":
            params["stop_time"] = float(duration)
            params["start_after_subscribers"] = 3 + recorders
        elif mode == "lockstep":
            params["use_sim_time"] = True
        entries.append(NodeEntry(name, params))
    return entries
