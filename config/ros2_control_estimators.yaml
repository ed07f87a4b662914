# ROS 2 parameters file: winch estimators on a robot whose drums are driven by ros2_control
# (one velocity controller for the four drum joints, e.g. a JointGroupVelocityController or
# forward_command_controller named forward_velocity_controller with
# joints [drum1, drum2, drum3, drum4], and joint_state_broadcaster publishing /joint_states).
# Each estimator reads its drum from /joint_states (remap joint_states:=/joint_states) by its
# joint name, and auto-init commands that joint's entry of the controller's commands:
#   winch_estimator --ros-args -r __ns:=/winch1 -r joint_states:=/joint_states \
#     --params-file config/ros2_control_estimators.yaml
# (same for winch2..4). Restriction: a forward_command_controller applies a whole vector,
# so while one winch auto-initializes the other drums get auto_init.command_other_joints
# (0: held still); auto-initialize the winches one at a time, with the robot otherwise idle.
/winch1/winch_estimator:
  ros__parameters:
    config_file: paper29
    drum_joint: drum1
    auto_init.command_topic: /forward_velocity_controller/commands
    auto_init.command_joint_index: 0
    auto_init.command_joint_count: 4
    auto_init.command_other_joints: 0.0
/winch2/winch_estimator:
  ros__parameters:
    config_file: paper29
    drum_joint: drum2
    auto_init.command_topic: /forward_velocity_controller/commands
    auto_init.command_joint_index: 1
    auto_init.command_joint_count: 4
/winch3/winch_estimator:
  ros__parameters:
    config_file: paper29
    drum_joint: drum3
    auto_init.command_topic: /forward_velocity_controller/commands
    auto_init.command_joint_index: 2
    auto_init.command_joint_count: 4
/winch4/winch_estimator:
  ros__parameters:
    config_file: paper29
    drum_joint: drum4
    auto_init.command_topic: /forward_velocity_controller/commands
    auto_init.command_joint_index: 3
    auto_init.command_joint_count: 4
