"""Launch the winches of a bring-up file on a full ROS 2 install (one process per node).

    ros2 launch cable_vernier cable_vernier.launch.py bringup:=/path/to/bringup.yaml

Same file format as ``cable-vernier bringup`` (config/bringup_cdpr4.yaml), checked by the
same parser; each winch gets a winch_estimator (and a winch_sim unless ``sim: false``) in its
namespace. With ``can: {mode: real, ...}`` (config/bringup_cdpr4_can.yaml) the estimators
and one can_bridge with the parameters ``cable-vernier bringup`` gives it. ``mode:
simulated`` is for ``cable-vernier bringup`` only: the simulated devices and the bridge
share an in-process virtual bus. The file's ``monitor`` section starts cdpr_monitor with its
parameters; ``robot:=cdpr4`` (a robot description, doc/robot.md) starts it too, or replaces
the section's robot.
"""
from cable_vernier.core.errors import ConfigError
from cable_vernier.app.bringup import bridge_parameters, load_bringup
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def nodes_of(context):
    path = LaunchConfiguration('bringup').perform(context)
    spec = load_bringup(path)
    if spec.can is not None and spec.can.mode != 'real':
        raise ConfigError(f'{path}: can.mode', 'simulated runs in one process: use '
                          f'`cable-vernier bringup {path}`')
    actions = []
    for winch in spec.winches:
        actions.append(Node(package='cable_vernier', executable='winch_estimator',
                            namespace=winch.name, output='screen',
                            remappings=list(winch.remap.items()),
                            parameters=[{**spec.common, **winch.estimator}]))
        if winch.sim is not None:
            actions.append(Node(package='cable_vernier', executable='winch_sim',
                                namespace=winch.name, output='screen',
                                parameters=[{**spec.common, **winch.sim}]))
    if spec.can is not None:
        actions.append(Node(package='cable_vernier', executable='can_bridge', namespace='/',
                            output='screen', parameters=[bridge_parameters(spec)]))
    monitor = dict(spec.monitor or {})     # the file's `monitor` section
    robot = LaunchConfiguration('robot').perform(context)
    if robot:
        monitor['robot'] = robot
    if monitor:
        actions.append(Node(package='cable_vernier', executable='cdpr_monitor', namespace='/',
                            output='screen', parameters=[monitor]))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('bringup', default_value='bringup_cdpr4',
                              description='bring-up file: a path or a name in config/'),
        DeclareLaunchArgument('robot', default_value='',
                              description='robot description (config/robots/): also start '
                              'cdpr_monitor (or replace the robot of the file\'s monitor '
                              'section); empty: as the file says'),
        OpaqueFunction(function=nodes_of),
    ])
