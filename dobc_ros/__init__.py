"""dobc_ros: disturbance-observer-based adaptive fuzzy tracking control (Chen, Chen & Wu 2014) on ROS 2."""

__version__ = "0.1.0"
