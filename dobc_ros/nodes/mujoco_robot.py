"""mujoco_robot: MuJoCo as a robot, speaking only the robot interface (ros2_control conventions).

``ros2 run dobc_ros mujoco_robot --ros-args --params-file config/two_link_urdf.yaml`` (or the console
script ``mujoco_robot``) steps :class:`dobc_ros.core.mujoco_plant.MujocoStepper` and

* publishes ``joint_states_topic`` (default ``/joint_states``: sensor_msgs/JointState with name = ``joints``,
  position, velocity, and effort = the actuator torque of the last step) at ``control_rate``;
* applies the newest ``command_topic`` (default ``/effort_controller/commands``: std_msgs/Float64MultiArray,
  one torque per joint in ``joints`` order) with a zero-order hold, inside ``saturation_lower/upper``;
* in lockstep publishes ``/clock`` and advances one period once the command for the current sample has
  arrived: the first command received after publishing sample k answers sample k
  (:class:`dobc_ros.robot_interface.CommandOrder`; the controller sends exactly one per sample);
  in real time it steps on its own wall-clock timer and holds the newest command (zero before the first).

It is the plant simulator with ``robot_interface`` fixed to ``joint_states`` and ``true_plant: mujoco``
required: one implementation (:class:`dobc_ros.nodes.plant_simulator.PlantSimulator`), so
``plant_simulator`` with ``true_plant: mujoco`` and ``robot_interface: joint_states`` runs the same code.
The node is named ``plant_simulator`` (it reads that node's section of a parameters file, e.g.
config/two_link_urdf.yaml's); rename it with ``-r __node:=<name>`` and key the parameters accordingly.
Exit codes as the plant simulator's: 0 at ``stop_time`` or when stopped, 1 bad parameters (one line on
stderr), 3 diverged.
"""

from __future__ import annotations

from dobc_ros.core.errors import ConfigError
from dobc_ros.core.robots import true_plant_name
from dobc_ros.nodes.common import run_nodes
from dobc_ros.nodes.plant_simulator import PlantSimulator


class MujocoRobot(PlantSimulator):
    """The plant simulator on the robot interface with MuJoCo (module docstring)."""

    INTERFACE = "joint_states"

    def check_plant(self) -> None:
        """Refuse a true plant other than MuJoCo (before anything is built)."""
        if true_plant_name(self.values) != "mujoco":
            raise ConfigError(f"mujoco_robot steps MuJoCo: set true_plant: mujoco and mjcf_file (true plant is "
                              f"{true_plant_name(self.values)!r}); plant_simulator runs other plants")


def main(args: list[str] | None = None) -> int:
    """Console entry point: ``ros2 run dobc_ros mujoco_robot``."""
    return run_nodes([MujocoRobot], args)


if __name__ == "__main__":
    raise SystemExit(main())
