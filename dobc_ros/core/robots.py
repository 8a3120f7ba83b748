"""Robot plants: ``urdf`` (a nominal model) and ``mujoco`` (a true plant), their parameters and checks.

One parameter file says "the controller's model is the URDF, the simulated robot
is MuJoCo" with two parameters (docs/ROBOTS.md):

- ``plant`` (every node): the model the observer and the controller know, e.g. ``urdf``;
- ``true_plant`` (plant_simulator only): the plant the simulator steps; ``""`` (the
  default) is ``plant`` itself, as before; any plant name or ``mujoco``.

``mujoco`` is a true plant only: its ``F``, ``G`` exist (:class:`.mujoco_plant.MujocoPlant`)
but it is the robot, not the controller's knowledge, so ``plant: mujoco`` is refused.

Importing this module registers both names in :data:`.plants.BUILTIN_PLANTS`;
neither Pinocchio nor MuJoCo is imported until a model is built.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .mujoco_plant import WRENCH_PROFILES, MujocoPlant, Wrench
from .plants import BUILTIN_PLANTS
from .urdf_model import UrdfPlant

ROBOT_PLANTS = {UrdfPlant.name: UrdfPlant, MujocoPlant.name: MujocoPlant}
BUILTIN_PLANTS.update(ROBOT_PLANTS)


def joints_spec() -> Any:
    """The schema entry of ``joints`` (a :class:`.config.ParamSpec`, kind ``string_array``), the controlled joints in
    order: :data:`.config.SCHEMA` ``["joints"]``, declared by every node (an empty list means every movable joint of
    the URDF in depth-first order and the MJCF's actuated joints in actuator order)."""
    from .config import SCHEMA  # late: config imports this module

    return SCHEMA["joints"]

#: the parameters each robot plant's constructor takes from the parameter set
URDF_PARAMETERS = ("urdf_file", "robot_description", "joints", "gravity")
MUJOCO_PARAMETERS = ("mjcf_file", "joints", "use_mjcf_timestep", "wrench_body", "wrench", "wrench_profile",
                     "wrench_frequency", "wrench_start", "wrench_duration")


#: ``package://dobc_ros/<path>``: a file shipped with this package (the models)
PACKAGE_URI = "package://dobc_ros/"


def resolve_model_path(path: str) -> str:
    """The file a model parameter names.

    A plain path is used as given (absolute, or relative to the working directory).
    ``package://dobc_ros/<rel>`` is the first existing of: ``<rel>`` in this source checkout,
    ``<prefix>/share/dobc_ros/<rel>`` for the prefix this package is installed in (pip: the
    environment; colcon: ``install/dobc_ros``; setup.py installs ``models/`` there), for
    ``sys.prefix`` and for each entry of ``AMENT_PREFIX_PATH`` (a sourced ROS 2 workspace).
    ``package://`` of another package is refused: this core does not read the ament index.

    Raises
    ------
    ConfigError
        Another package's URI, or a ``package://dobc_ros/`` file that is in neither place.
    """
    if not path.startswith("package://"):
        return path
    if not path.startswith(PACKAGE_URI):
        raise ConfigError(f"{path}: only package://dobc_ros/ URIs are resolved here; give a file path")
    rel = path[len(PACKAGE_URI):]
    here = Path(__file__).resolve().parents  # <prefix>/lib/pythonX.Y/site-packages/dobc_ros/core/robots.py
    prefixes = [here[5]] if len(here) > 5 else []
    prefixes += [Path(sys.prefix)] + [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for root in [here[2]] + [p / "share" / "dobc_ros" for p in prefixes]:
        if (root / rel).is_file():
            return str(root / rel)
    raise ConfigError(f"{path}: no {rel} in this checkout, in <prefix>/share/dobc_ros of the install prefix, "
                      f"sys.prefix or AMENT_PREFIX_PATH")


def true_plant_name(values: Mapping[str, Any]) -> str:
    """The plant the simulator steps: ``true_plant``, or ``plant`` when it is empty."""
    return str(values.get("true_plant") or values["plant"])


def robot_parameters(name: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """Constructor keyword arguments of plant ``name`` beyond the :class:`~.plants.Plant` ones ({} for other plants)."""
    if name == UrdfPlant.name:
        return {"urdf_file": resolve_model_path(values["urdf_file"]), "robot_description": values["robot_description"],
                "joints": list(values.get("joints") or []), "gravity": list(values["gravity"])}
    if name == MujocoPlant.name:
        wrench = Wrench(str(values["wrench_body"]), tuple(float(v) for v in values["wrench"]), str(values["wrench_profile"]),
                        float(values["wrench_frequency"]), float(values["wrench_start"]), float(values["wrench_duration"]))
        return {"mjcf_file": resolve_model_path(values["mjcf_file"]), "joints": list(values.get("joints") or []), "wrench": wrench,
                "timestep": 0.0 if values["use_mjcf_timestep"] else float(values["integration_step"])}
    return {}


def robot_cross_check(values: Mapping[str, Any], names: Iterable[str]) -> list[str]:
    """Conditions linking the robot parameters, for those of ``names`` present (as :func:`.config.cross_check`).

    The model files themselves (a URDF source missing or doubled, a file that does not
    parse, joints, actuators) are checked where the plant is built, by the node that builds
    it: the plant simulator with ``true_plant: mujoco`` needs no URDF.

    Raises
    ------
    ConfigError
        ``plant: mujoco``; a robot plant with ``n != 2`` or ``len(joints) != m``;
        ``wrench`` not of length 6; a wrench without a body.
    """
    names = set(names)
    n, m = int(values["n"]), int(values["m"])
    plant, true = str(values["plant"]), true_plant_name(values)
    if "plant" in names and plant == MujocoPlant.name:
        raise ConfigError("plant 'mujoco' is a true plant only: set plant to the controller's model (e.g. urdf) "
                          "and true_plant: mujoco on the plant_simulator")
    used = {plant} | ({true} if "true_plant" in names else set())
    robots = sorted(used & set(ROBOT_PLANTS))
    for r in robots:
        if n != 2:
            raise ConfigError(f"plant {r!r} is a second-order (n = 2) mechanical plant; the parameters say n={n}")
        if values.get("joints") and len(values["joints"]) != m:
            raise ConfigError(f"joints must list m = {m} joint names for plant {r!r}, got {len(values['joints'])}")
    if "robot_interface" in names and values["robot_interface"] == "joint_states":
        if n != 2:
            raise ConfigError(f"robot_interface joint_states carries q and q' (n = 2); the parameters say n={n}")
        if len(values.get("joints") or []) != m:
            raise ConfigError(f"robot_interface joint_states needs joints: the m = {m} controlled joint names in order "
                              f"(the names the robot's JointState uses), got {list(values.get('joints') or [])}")
    if "gravity" in names and len(values["gravity"]) != 3:
        raise ConfigError(f"gravity must have 3 entries [m/s^2], got {len(values['gravity'])}")
    if "wrench" in names:
        if len(values["wrench"]) != 6:
            raise ConfigError(f"wrench must have 6 entries [f_x, f_y, f_z, tau_x, tau_y, tau_z], got {len(values['wrench'])}")
        if any(values["wrench"]) and not values["wrench_body"]:
            raise ConfigError("wrench is set but wrench_body (the MJCF body it acts on) is empty")
    if "wrench_profile" in names and values["wrench_profile"] not in WRENCH_PROFILES:
        raise ConfigError(f"wrench_profile must be one of {', '.join(WRENCH_PROFILES)}")
    return []
