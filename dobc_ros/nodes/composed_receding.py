"""composed_receding: the plant simulator, the disturbance observer, the receding controller and the reference
generator in one process, on one executor (as :mod:`dobc_ros.nodes.composed`, with the receding-horizon controller
of :mod:`dobc_ros.nodes.receding_controller` in the adaptive fuzzy controller's place; beyond the paper).

``ros2 run dobc_ros composed_receding --ros-args -r __ns:=/dobc --params-file FILE`` (or ``dobc-launch --composed
--controller receding``). In real time the receding controller's plans are still made by its own child process
(:mod:`dobc_ros.plan_worker`), so the loop's one process never waits for a plan. What composition costs is as for
``composed``: a fault of one node ends all four, and they share one core.
"""

from __future__ import annotations

from dobc_ros.nodes.common import run_nodes
from dobc_ros.nodes.disturbance_observer import DisturbanceObserverNode
from dobc_ros.nodes.plant_simulator import PlantSimulator
from dobc_ros.nodes.receding_controller import RecedingControllerNode
from dobc_ros.nodes.reference_generator import ReferenceGenerator


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros composed_receding``."""
    return run_nodes([PlantSimulator, DisturbanceObserverNode, RecedingControllerNode, ReferenceGenerator], args)


if __name__ == "__main__":
    raise SystemExit(main())
