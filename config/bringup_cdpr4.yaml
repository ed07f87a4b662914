# cable-vernier bring-up file: the four winches of a CDPR (frame 20 m x 20 m x 15 m), an
# estimator and a simulated winch per winch, each in its namespace (/winch1 ... /winch4).
#   cable-vernier bringup config/bringup_cdpr4.yaml
#   ros2 launch cable_vernier cable_vernier.launch.py bringup:=config/bringup_cdpr4.yaml
# Keys: `common` (parameters given to every node that declares them), `winches` (list of
# {name, estimator, sim}); `sim: false` runs no simulator for that winch (real hardware);
# `monitor` (optional: a cdpr_monitor over the winches, its parameters; doc/robot.md).
# Parameter names are those of the nodes (README, section ROS 2 nodes); nested mappings
# are joined with dots (auto_init: {velocity: 4.0} is auto_init.velocity).
common:
  config_file: paper29       # winch geometry, config/paper29.yaml
  drum_joint: drum           # joint of the drum in joint_states
  rate: 100.0                # Hz, simulator step/publish rate
winches:
  - name: winch1
    estimator:
      cable_name: cable1
      auto_init: {velocity: 3.0, direction: coil, max_travel: 20.0, timeout: 60.0}
    sim:
      cable_name: cable1
      sim: {initial_length: 14.893, seed: 1}
  - name: winch2
    estimator:
      cable_name: cable2
      auto_init: {velocity: 3.0, direction: coil}
    sim:
      cable_name: cable2
      sim: {initial_length: 18.325, seed: 2}
  - name: winch3
    estimator:
      cable_name: cable3
      auto_init: {velocity: 3.0, direction: coil}
    sim:
      cable_name: cable3
      sim: {initial_length: 19.819, seed: 3}
  - name: winch4
    estimator:
      cable_name: cable4
      auto_init: {velocity: 3.0, direction: coil}
    sim:
      cable_name: cable4
      sim: {initial_length: 16.698, seed: 4}
monitor:                     # /cdpr_monitor: platform pose, cable consistency, priors
  robot: cdpr4               # config/robots/cdpr4.yaml: winch1..winch4 of this file
  period: 0.01               # s of stamps between two solves (pose and consistency test)
  # The simulated winches above are not attached to one platform: each drum moves on its
  # own (auto-init coils them one by one), so once they moved the monitor reports the
  # cables inconsistent (ERROR on /diagnostics), and priors from the robot's kinematics and
  # statics would be wrong for them. On the robot, where the cables hold one platform,
  # leave both priors on (their default: true).
  publish_strain_prior: false
  publish_length_prior: false
