# cable-vernier bring-up file: the four winches of the CDPR (frame 20 m x 20 m x 15 m) with
# their encoders, mast colour boards and drives on one CAN bus (config/cable_vernier.dbc):
# an estimator per winch (/winch1 ... /winch4) and one can_bridge (/can_bridge) for the bus.
#   cable-vernier bringup config/bringup_cdpr4_can.yaml
# Rehearse it without the robot: set `mode: simulated` and delete interface, channel and
# bitrate (simulated devices on an in-process virtual bus; never point them at the robot's
# bus); the winches then get simulators with default parameters, or their `sim:` sections.
# Keys: README, section "ROS 2 nodes, bring-up and the live demo", "Bring-up over CAN".
common:
  config_file: paper29       # winch geometry, config/paper29.yaml: the bridge decodes with
                             # its sensor count and encoder counts per revolution too
  drum_joint: drum           # joint of the drum in joint_states (one for the whole bus)
can:
  mode: real                 # real: estimators + can_bridge, no simulator
  interface: socketcan       # python-can interface (socketcan, pcan, kvaser, slcan, ...)
  channel: can0              # python-can channel (set the bitrate with `ip link` on socketcan)
  bitrate: 500000            # bit/s, passed to the interface (0: leave it as set up)
  bridge:                    # other can_bridge parameters (README, section CAN)
    heartbeat_tolerance: 1.5 # a device is silent after 1.5 heartbeat periods
    diagnostics_period: 1.0  # s
winches:
  - name: winch1
    winch_id: 0              # the id set on this winch's devices (default: position in list)
    estimator:
      cable_name: cable1
      auto_init: {velocity: 3.0, direction: coil, max_travel: 20.0, timeout: 60.0}
  - name: winch2
    winch_id: 1
    estimator:
      cable_name: cable2
      auto_init: {velocity: 3.0, direction: coil, max_travel: 20.0, timeout: 60.0}
  - name: winch3
    winch_id: 2
    estimator:
      cable_name: cable3
      auto_init: {velocity: 3.0, direction: coil, max_travel: 20.0, timeout: 60.0}
  - name: winch4
    winch_id: 3
    estimator:
      cable_name: cable4
      auto_init: {velocity: 3.0, direction: coil, max_travel: 20.0, timeout: 60.0}
