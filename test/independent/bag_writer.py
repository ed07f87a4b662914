"""Bags of the independent winch model, written with the official `mcap` / `mcap-ros2-support`
writer (its own CDR serializer from the message definitions below), not with cable_vernier's
bag code: a rosbag2 directory of one MCAP file and a metadata.yaml written here."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap_ros2.writer import Writer

# ROS 2 Jazzy message definitions, in the concatenated form rosbag2 stores as MCAP schemas.
_TIME = 'MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n'
_HEADER = 'MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n'
_SEP = '=' * 80 + '\n'
JOINT_STATE = ('std_msgs/Header header\nstring[] name\nfloat64[] position\n'
               'float64[] velocity\nfloat64[] effort\n' + _SEP + _HEADER + _SEP + _TIME)
IMAGE = ('std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n'
         'uint8 is_bigendian\nuint32 step\nuint8[] data\n' + _SEP + _HEADER + _SEP + _TIME)

EPOCH_NS = 1_766_000_000 * 10 ** 9      # stamps start here (an ordinary wall-clock time)
RECEIVE_DELAY_NS = 300_000              # receive time = stamp + 0.3 ms

_QOS = ('- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n'
        '  deadline: {sec: 2147483647, nsec: 4294967295}\n'
        '  lifespan: {sec: 2147483647, nsec: 4294967295}\n  liveliness: 1\n'
        '  liveliness_lease_duration: {sec: 2147483647, nsec: 4294967295}\n'
        '  avoid_ros_namespace_conventions: false\n')


def _header(ns: int, frame: str) -> dict:
    return {'stamp': {'sec': ns // 10 ** 9, 'nanosec': ns % 10 ** 9}, 'frame_id': frame}


def _metadata(name: str, topics: dict[str, tuple[str, int]], start: int,
              end: int) -> str:
    lines = ['rosbag2_bagfile_information:', '  version: 9', '  storage_identifier: mcap',
             f'  duration: {{nanoseconds: {end - start}}}',
             f'  starting_time: {{nanoseconds_since_epoch: {start}}}',
             f'  message_count: {sum(c for _, c in topics.values())}',
             '  topics_with_message_count:']
    for topic, (msgtype, count) in topics.items():
        qos = ''.join('        ' + line + '\n' for line in _QOS.splitlines())
        lines += ['    - topic_metadata:', f'        name: {topic}',
                  f'        type: {msgtype}', '        serialization_format: cdr',
                  '        offered_qos_profiles:', qos.rstrip('\n'),
                  '        type_description_hash: ""',
                  f'      message_count: {count}']
    lines += ['  compression_format: ""', '  compression_mode: ""',
              '  relative_file_paths:', f'    - {name}',
              '  files:', f'    - path: {name}',
              f'      starting_time: {{nanoseconds_since_epoch: {start}}}',
              f'      duration: {{nanoseconds: {end - start}}}',
              f'      message_count: {sum(c for _, c in topics.values())}',
              '  custom_data: ~', '  ros_distro: jazzy', '']
    return '\n'.join(lines)


def write_bag(path: str | Path, run, namespace: str = '/winch1', drum_joint: str = 'drum',
              cable_name: str = 'cable', frame_id: str = 'winch1', truth_every: int = 5
              ) -> Path:
    """Write `run` (winch_model.Run) as a rosbag2 bag directory: NS/joint_states
    (JointState of `drum_joint`), NS/color_readings (Image rgb8, one row per sensor, row 0 =
    sensor 1), one of each per sample, and NS/true_cable_length (JointState of `cable_name`)
    every `truth_every` samples (replay interpolates it), all stamped at the sample's
    acquisition time."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=False)
    name = path.name + '_0.mcap'
    stamps = EPOCH_NS + np.rint(run.times * 1e9).astype(np.int64)
    sensors = run.rgb.shape[1]
    topics = {f'{namespace}/joint_states': ('sensor_msgs/msg/JointState', stamps.size),
              f'{namespace}/color_readings': ('sensor_msgs/msg/Image', stamps.size),
              f'{namespace}/true_cable_length': ('sensor_msgs/msg/JointState',
                                                 len(range(0, stamps.size, truth_every)))}
    velocity = np.gradient(run.angle, run.times)
    with open(path / name, 'wb') as stream:
        writer = Writer(stream)
        joint = writer.register_msgdef('sensor_msgs/msg/JointState', JOINT_STATE)
        image = writer.register_msgdef('sensor_msgs/msg/Image', IMAGE)
        for i, ns in enumerate(stamps.tolist()):
            header = _header(ns, frame_id)
            t = ns + RECEIVE_DELAY_NS
            writer.write_message(f'{namespace}/joint_states', joint, {
                'header': header, 'name': [drum_joint], 'position': [float(run.angle[i])],
                'velocity': [float(velocity[i])], 'effort': [0.0]}, log_time=t,
                publish_time=ns)
            writer.write_message(f'{namespace}/color_readings', image, {
                'header': header, 'height': sensors, 'width': 1, 'encoding': 'rgb8',
                'is_bigendian': 0, 'step': 3, 'data': run.rgb[i].tobytes()},
                log_time=t + 1000, publish_time=ns)
            if i % truth_every:
                continue
            writer.write_message(f'{namespace}/true_cable_length', joint, {
                'header': header, 'name': [cable_name], 'position': [float(run.length[i])],
                'velocity': [float(run.velocity[i])], 'effort': [0.0]}, log_time=t + 2000,
                publish_time=ns)
        writer.finish()
    (path / 'metadata.yaml').write_text(
        _metadata(name, topics, int(stamps[0]), int(stamps[-1]) + RECEIVE_DELAY_NS + 2000))
    return path
