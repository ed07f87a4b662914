# cable-vernier bring-up file: four winches driven through ros2_control (no simulator).
#   cable-vernier bringup config/bringup_ros2_control.yaml
#   ros2 launch cable_vernier cable_vernier.launch.py bringup:=config/bringup_ros2_control.yaml
# The drums are the joints drum1..drum4 of the robot's ros2_control hardware interface:
# joint_state_broadcaster publishes their angles on /joint_states (each estimator picks its
# `drum_joint`), and one velocity_controllers/JointGroupVelocityController named
# winch_velocity_controller, with joints [drum1, drum2, drum3, drum4], takes the drum
# velocities on /winch_velocity_controller/commands (std_msgs/Float64MultiArray, rad/s).
# The colour boards publish /winchN/color_readings (their own driver, or can_bridge).
# Restriction (doc/nodes.md, "Drums driven by ros2_control"): while one winch auto-initializes,
# the controller's other entries are sent 0 rad/s, so the other drums are held still; give
# each drum its own controller (command_size: 1) if they must keep moving.
common:
  config_file: paper29       # winch geometry, config/paper29.yaml
  auto_init:
    command_topic: /winch_velocity_controller/commands
    command_type: float64_array
    command_size: 4
winches:
  - name: winch1
    estimator: {cable_name: cable1, drum_joint: drum1, auto_init: {command_index: 0}}
    sim: false
    remap: {joint_states: /joint_states}
  - name: winch2
    estimator: {cable_name: cable2, drum_joint: drum2, auto_init: {command_index: 1}}
    sim: false
    remap: {joint_states: /joint_states}
  - name: winch3
    estimator: {cable_name: cable3, drum_joint: drum3, auto_init: {command_index: 2}}
    sim: false
    remap: {joint_states: /joint_states}
  - name: winch4
    estimator: {cable_name: cable4, drum_joint: drum4, auto_init: {command_index: 3}}
    sim: false
    remap: {joint_states: /joint_states}
