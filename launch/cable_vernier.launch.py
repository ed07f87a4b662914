"""Launch the winches of a bring-up file on a full ROS 2 install (one process per node).

    ros2 launch cable_vernier cable_vernier.launch.py bringup:=/path/to/bringup.yaml

Same file format as ``cable-vernier bringup`` (config/bringup_cdpr4.yaml), checked by the
same parser; each winch gets a winch_estimator (and a winch_sim unless ``sim: false``) in its
namespace.
"""
from cable_vernier.ros.bringup import load_bringup
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def nodes_of(context):
    spec = load_bringup(LaunchConfiguration('bringup').perform(context))
    actions = []
    for winch in spec.winches:
        actions.append(Node(package='cable_vernier', executable='winch_estimator',
                            namespace=winch.name, output='screen',
                            parameters=[{**spec.common, **winch.estimator}]))
        if winch.sim is not None:
            actions.append(Node(package='cable_vernier', executable='winch_sim',
                                namespace=winch.name, output='screen',
                                parameters=[{**spec.common, **winch.sim}]))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('bringup', default_value='bringup_cdpr4',
                              description='bring-up file: a path or a name in config/'),
        OpaqueFunction(function=nodes_of),
    ])
