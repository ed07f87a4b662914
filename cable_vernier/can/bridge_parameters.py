"""The ``can_bridge`` node's parameters: one table, read by the node and the docs."""
from __future__ import annotations

from cable_vernier.can.codec import DEVICES
from cable_vernier.pipeline.parameters import ParamSpec

PARAMETERS = [ParamSpec(*spec, read_only=True) for spec in [
    ('interface', 'socketcan', '', 'python-can interface (socketcan, virtual, pcan, kvaser, '
     'slcan, ...)'),
    ('channel', 'can0', '', 'python-can channel of the interface'),
    ('bitrate', 500000, 'bit/s', 'bitrate passed to the interface (0: leave it as set up; '
     'socketcan takes it from `ip link`)', 0, 10_000_000),
    ('dbc', '', '', 'DBC file of the frames (empty: the one the mapping file names)'),
    ('dbc_mapping', '', '', 'YAML mapping each role the bridge needs to a message and signal '
     'of the DBC (empty: config/cable_vernier_mapping.yaml, the shipped DBC\'s names)'),
    ('winches', [''], '', 'namespace of each winch served (relative to the node; "" = the '
     "node's own namespace)"),
    ('winch_ids', [0], '', 'winch id of each winch on the bus (0..15, added to the DBC base '
     'IDs)'),
    ('config_files', ['paper29'], '', 'winch YAML of each winch (path or name in config/; one '
     'entry serves all winches): sensors and encoder counts per revolution'),
    ('devices', list(DEVICES), '', 'devices whose heartbeat is expected on every winch'),
    ('drum_joint', 'drum', '', 'joint name of the drum in joint_states'),
    ('frame_id', 'mast', '', 'frame_id of color_readings (the mast frame)'),
    ('heartbeat_period', 1.0, 's', 'heartbeat period assumed until a device announces its own',
     0.001, 3600.0),
    ('heartbeat_tolerance', 1.5, '', 'a device is silent when no heartbeat came for this many '
     'periods', 1.0, 100.0),
    ('reconnect_min', 0.5, 's', 'first delay before reopening a failed bus (then doubled)',
     0.01, 3600.0),
    ('reconnect_max', 10.0, 's', 'longest delay between two attempts to reopen the bus',
     0.01, 3600.0),
    ('diagnostics_period', 1.0, 's', 'period of /diagnostics', 0.01, 3600.0),
    ('queue_limit', 100000, 'frames', 'frames waiting for the executor beyond which new ones '
     'are dropped (and counted)', 10, 10_000_000),
    ('canopen_encoder_ids', [0], '', 'CANopen node-ID of each winch\'s CiA 406 encoder (one '
     'per winch; 0: that encoder is a DBC device; [0]: no CANopen encoder)'),
    ('canopen_encoder_eds', [''], '', 'EDS file of each CANopen encoder (path or name in '
     'config/; one entry serves all; "": the shipped cia406_encoder.eds)'),
    ('canopen_drive_ids', [0], '', 'CANopen node-ID of each winch\'s CiA 402 drive (one per '
     'winch; 0: that drive is a DBC device; [0]: no CANopen drive)'),
    ('canopen_drive_eds', [''], '', 'EDS file of each CANopen drive (path or name in config/; '
     'one entry serves all; "": the shipped cia402_drive.eds)'),
    ('canopen_heartbeat_period', 0.1, 's', 'heartbeat period written into every CANopen '
     'device (0x1017)', 0.001, 65.0),
    ('canopen_startup_timeout', 3.0, 's', 'how long start-up waits for the CANopen devices to '
     'be configured (a wrong device or resolution then stops the node; a device that does '
     'not answer is retried every second)', 0.0, 3600.0),
    ('encoder_restart_service', 'winch_estimator/reset', '', 'std_srvs/Trigger called, '
     'relative to the winch namespace, when a CANopen encoder restarted: joint_states resume '
     'once it answered ("": resume at once; only for encoders that keep their count across '
     'a power cycle)'),
]]
