"""Pure-numpy core of dobc_ros: plants, fuzzy system, observers, controllers,
saturation, references, integrators, metrics, configuration and the shared step
functions. Never imports rclpy."""

from . import plant_library as _plant_library  # noqa: F401  (registers the plant library in BUILTIN_PLANTS)
from . import robots as _robots  # noqa: F401  (registers urdf and mujoco in BUILTIN_PLANTS; no pin/mujoco import)
