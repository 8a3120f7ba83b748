"""ROS 2 glue that is not a node: topics and QoS, parameters, diagnostics, the executor (imports rclpy)."""
