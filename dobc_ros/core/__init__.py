"""Pure-numpy core of dobc_ros: plants, fuzzy system, observers, controllers,
saturation, references, integrators, metrics, configuration and the shared step
functions. Never imports rclpy."""
