"""ROS 2 launch file for the four dobc_ros nodes (for users with a ROS 2 distro).

    ros2 launch dobc_ros dobc.launch.py config:=/path/params.yaml mode:=lockstep duration:=25.0

It is generated from the same node table as ``dobc-launch``
(:func:`dobc_ros.launch_table.node_table`); record with ``ros2 bag record -a``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from dobc_ros.launch_table import DEFAULT_NAMESPACE, PACKAGE, node_table


def _nodes(context, *args, **kwargs):
    config = LaunchConfiguration("config").perform(context)
    mode = LaunchConfiguration("mode").perform(context)
    duration = float(LaunchConfiguration("duration").perform(context))
    return [Node(package=PACKAGE, executable=e.name, name=e.name, namespace=DEFAULT_NAMESPACE, output="screen",
                 parameters=[config, e.parameters]) for e in node_table(mode, duration)]


def generate_launch_description():
    default = os.path.join(get_package_share_directory(PACKAGE), "config", "paper_sec5_working.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("config", default_value=default, description="ROS 2 parameters file"),
        DeclareLaunchArgument("mode", default_value="lockstep", description="lockstep or realtime"),
        DeclareLaunchArgument("duration", default_value="25.0", description="simulated seconds (0 = until stopped)"),
        OpaqueFunction(function=_nodes),
    ])
