# DBC mapping of can_bridge: for each role the bridge needs, the message and signal of the
# DBC that carries it. This file maps the shipped DBC (its names are the roles' logical
# names); an integrator's DBC with other names gets its own mapping file (dbc_mapping
# parameter), the DBC itself unchanged. Roles marked optional may be left out;
# "if_present: true" skips a role whose signal the DBC does not have.
dbc: cable_vernier.dbc            # relative to this file (the dbc parameter overrides it)
roles:
  # drum encoder: wrapping counter (unsigned, scale 1), frame counter, velocity (rad/s)
  encoder_counts: {message: EncoderPosition, signal: Counts}
  encoder_sequence: {message: EncoderPosition, signal: Sequence}       # optional
  encoder_velocity: {message: EncoderPosition, signal: Velocity, if_present: true}
  # mast colour board: one frame per sensor and acquisition cycle
  colour_sensor: {message: ColourReading, signal: Sensor}              # 1 = lowest sensor
  colour_cycle: {message: ColourReading, signal: Cycle}
  colour_mode: {message: ColourReading, signal: Mode}                  # optional: 0 rgb, 1 class
  colour_fault: {message: ColourReading, signal: SensorFault}          # optional
  colour_red: {message: ColourReading, signal: Red}                    # red/green/blue and/or
  colour_green: {message: ColourReading, signal: Green}                # class_id
  colour_blue: {message: ColourReading, signal: Blue}
  colour_class_id: {message: ColourReading, signal: ClassId}
  # drive command (rad/s), sent by the bridge; optional (none for a CANopen drive)
  drive_velocity: {message: DriveVelocityCommand, signal: Velocity}
  # heartbeats: state (NMT-like, 5 = operational), error code, period (ms); optional per
  # device, but a device listed in the bridge's devices parameter needs its state
  encoder_heartbeat_state: {message: EncoderHeartbeat, signal: State}
  encoder_heartbeat_error: {message: EncoderHeartbeat, signal: Error}
  encoder_heartbeat_period_ms: {message: EncoderHeartbeat, signal: PeriodMs}
  colour_heartbeat_state: {message: ColourHeartbeat, signal: State}
  colour_heartbeat_error: {message: ColourHeartbeat, signal: Error}
  colour_heartbeat_period_ms: {message: ColourHeartbeat, signal: PeriodMs}
  drive_heartbeat_state: {message: DriveHeartbeat, signal: State}
  drive_heartbeat_error: {message: DriveHeartbeat, signal: Error}
  drive_heartbeat_period_ms: {message: DriveHeartbeat, signal: PeriodMs}
