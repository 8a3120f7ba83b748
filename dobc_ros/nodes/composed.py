"""composed: the four nodes in one process, on one executor (ROS 2 composition).

``ros2 run dobc_ros composed --ros-args -r __ns:=/dobc --params-file FILE`` (or
``dobc-launch --composed``) creates the plant simulator, the disturbance
observer, the adaptive fuzzy controller and the reference generator in one
process and spins them on one executor (:func:`dobc_ros.ros.executor.make_executor`).
They are the same node classes, with the same names, topics, parameters and
``/diagnostics`` as in their own processes; only the transport differs: the
messages between them stay inside one DDS participant, so a control step needs
no process wake-ups. What it costs: a fault of one node ends all four (no
isolation, no per-node respawn), and the four share one core. Measured in
docs/PERFORMANCE.md.

The process ends when the first node finishes (the plant at ``stop_time``), with
that node's exit code (:func:`dobc_ros.ros.executor.run_nodes`).
"""

from __future__ import annotations

from dobc_ros.nodes.adaptive_fuzzy_controller import AdaptiveFuzzyControllerNode
from dobc_ros.nodes.common import run_nodes
from dobc_ros.nodes.disturbance_observer import DisturbanceObserverNode
from dobc_ros.nodes.plant_simulator import PlantSimulator
from dobc_ros.nodes.reference_generator import ReferenceGenerator


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros composed``."""
    return run_nodes([PlantSimulator, DisturbanceObserverNode, AdaptiveFuzzyControllerNode, ReferenceGenerator], args)


if __name__ == "__main__":
    raise SystemExit(main())
