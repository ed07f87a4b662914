"""``cdpr_monitor``: the platform pose from every winch's cable length, the consistency of
the cables, and each cable's strain predicted from the platform's statics (doc/robot.md).

Subscribes, for every winch of the robot description (``robot``), ``/<winch>/cable_length``
and ``/<winch>/cable_length_sigma`` (what winch_estimator publishes) and ``/diagnostics``
(each winch's level and message, reported back in the monitor's own status). A length goes
with the latest sigma received (the estimator publishes it when it changed by 5 % or every
0.1 s); lengths before any sigma are counted (``without_sigma``), not used. Samples of
different winches are matched by stamp, not by arrival (``core.robot.monitor``). With
``refine_stiffness`` it subscribes each ``/<winch>/vernier_events`` too: the accepted events'
drum angle, table length and span refine that cable's EA (``core.robot.strain_events``), and
the predicted strains use it once the events know it (doc/robot.md, "Stiffness online";
``/diagnostics`` gives ``<winch>.stiffness``, ``.stiffness_sigma``, ``.stiffness_status``).
Publishes:

- ``platform_pose`` (geometry_msgs/PoseWithCovarianceStamped, frame ``frame_id``): the pose
  and its covariance (x, y, z, rotation about X, Y, Z; the translational model's rotation
  rows and columns are 0: the orientation is fixed by the model), at the matched stamp;
- ``platform_residuals`` (sensor_msgs/JointState): name = the winches with a length,
  position = residual L_i - l_i (m), velocity = normalized residual w_i, effort = the sigma
  used (m);
- ``/<winch>/strain_prior`` (sensor_msgs/JointState): name [winch], position [strain
  predicted from statics], effort [its sigma], every ``strain_period`` s of stamps;
- ``/<winch>/length_prior`` (sensor_msgs/JointState): for a winch without a length while
  the others fix the pose (consistently): name [winch], position [its predicted length],
  effort [its sigma], every ``length_prior_period`` s of stamps;
- ``/diagnostics``: status ``cdpr_monitor: consistency``, ERROR while the cables are flagged
  inconsistent (the message names the winch where the redundancy allows it), WARN when the
  pose is not determined or cannot be tested, OK otherwise.

Throughput (8 winches at 1 kHz are 8000 lengths/s): the lengths and sigmas are taken as
serialized messages and parsed in place (``stamp_and_first``), every sample is buffered
(``core.robot.monitor``: a few microseconds) and the pose is solved at most once per
``period`` s of stamps (default 0.01: 100 solves/s whatever the winches' rate); the
program spins in rclpy's EventsExecutor (``make_executor``). Measured side by side with a
bare subscriber: bench/bench_monitor.py.
"""
from __future__ import annotations

from array import array
from collections import deque
import math
import struct
import sys
from typing import Any

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.bag.fast_cdr import parse_joint_state
from cable_vernier.config_file import load_robot
from cable_vernier.core.robot.description import RobotDescription
from cable_vernier.core.robot.kinematics import quaternion
from cable_vernier.core.robot.monitor import MonitorParams, RobotMonitor, Solution
from cable_vernier.pipeline.diagnostics import diagnostic_status, ERROR, OK, WARN
from cable_vernier.pipeline.parameters import ParamSpec
from cable_vernier.ros.params import declare_all
from cable_vernier.ros.runner import run_nodes
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped
import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

DEFAULTS = MonitorParams()
NODE_SPECS = [
    ParamSpec('robot', 'cdpr4', '', 'robot description (a path, or a name in '
              'config/robots/)', read_only=True),
    ParamSpec('frame_id', 'world', '', 'frame_id of platform_pose'),
    ParamSpec('alpha', DEFAULTS.alpha, '', 'false-alarm probability of one chi-square test',
              1e-15, 0.5, True),
    ParamSpec('persistence', DEFAULTS.persistence, 's', 'failing stamps before the cables '
              'are flagged inconsistent', 0.0, 60.0, True),
    ParamSpec('release', DEFAULTS.release, 's', 'passing stamps before the flag is cleared',
              0.0, 3600.0, True),
    ParamSpec('max_age', DEFAULTS.max_age, 's', 'a winch whose newest length is this far '
              'behind the newest of all has no length', 0.001, 60.0, True),
    ParamSpec('max_gap', DEFAULTS.max_gap, 's', 'no interpolation across samples further '
              'apart', 0.0001, 60.0, True),
    ParamSpec('period', DEFAULTS.period, 's', 'least stamp interval between two solves '
              '(0: at every matched stamp); every solve runs the consistency test, so a '
              'fault is tested at most this long of stamps after every winch has a sample '
              'carrying it, and flagged persistence later', 0.0, 60.0, True),
    ParamSpec('strain_period', DEFAULTS.strain_period, 's', 'stamp interval between two '
              'strain predictions', 0.0, 60.0, True),
    ParamSpec('strain_residual', DEFAULTS.strain_residual, 'm', 'strains are predicted only '
              'from a pose no cable misses by more', 0.0, 100.0, True),
    ParamSpec('publish_strain_prior', True, '', 'publish /<winch>/strain_prior (the '
              'estimators follow it between events)', read_only=True),
    ParamSpec('refine_stiffness', True, '', 'refine each cable\'s EA from the events its '
              'estimator accepted (/<winch>/vernier_events; doc/robot.md, "Stiffness '
              'online"); the predicted strains then use it', read_only=True),
    ParamSpec('publish_length_prior', True, '', 'publish /<winch>/length_prior for the '
              'winches without a length once the others fix the pose (a prior for their '
              'identification)', read_only=True),
    ParamSpec('length_prior_period', 1.0, 's', 'stamp interval between two length priors '
              'of one winch', 0.0, 3600.0, True),
    ParamSpec('diagnostics_period', 1.0, 's', 'period of /diagnostics', 0.01, 3600.0, True),
    ParamSpec('queue_depth', 1000, '', 'depth of the length subscriptions', 1, 100000, True),
]


_DOUBLE = struct.Struct('<d')
_EVENT_KEYS = ('stamp', 'sensor', 'accepted', 'theta', 'nominal', 'span', 'layer')


def events_columns(msg: Any) -> list[dict[str, float]] | None:
    """The accepted rows of a vernier_events message that carry a drum angle, by the
    labels of its second dimension (EVENT_FIELDS); None when it has not those columns."""
    dims = msg.layout.dim
    if len(dims) != 2:
        return None
    labels = dims[1].label.split(',')
    width = dims[1].size
    if width != len(labels) or any(k not in labels for k in _EVENT_KEYS) or \
            len(msg.data) % max(width, 1):
        return None
    index = {k: labels.index(k) for k in _EVENT_KEYS}
    data = msg.data
    rows = []
    for start in range(0, len(data), width):
        row = {k: float(data[start + j]) for k, j in index.items()}
        if row['accepted'] == 1.0 and math.isfinite(row['theta']):
            rows.append(row)
    return rows


def stamp_and_first(raw: bytes) -> tuple[int, float] | None:
    """(header stamp in ns, position[0]) of a sensor_msgs/JointState's serialized bytes;
    None when it has no position. Parsed in place (fast_cdr, a few microseconds) instead of
    building the message object (rclpy: about 16 us); bytes fast_cdr does not recognise
    exactly go through rclpy's deserializer, so the value is the same either way."""
    parsed = parse_joint_state(raw)
    if parsed is not None:
        sec, nanosec, _, _, arrays = parsed
        offset, count = arrays[0]
        if not count:
            return None
        return sec * 1_000_000_000 + nanosec, _DOUBLE.unpack_from(raw, offset)[0]
    msg = deserialize_message(raw, JointState)
    if not len(msg.position):
        return None
    stamp = msg.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec, float(msg.position[0])


class MonitorNode(Node):
    """``robot_description`` (in-process users): the robot itself instead of the file the
    ``robot`` parameter names; ``record``: keep every pose and normalized residual (the
    demo's figures; unbounded, so not for a long-running node)."""

    def __init__(self, node_name: str = 'cdpr_monitor',
                 robot_description: RobotDescription | None = None, record: bool = False,
                 **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.p = declare_all(self, NODE_SPECS)
        self.robot = robot_description or load_robot(self.p['robot'])
        self.record = record
        self.poses: list = []            # (stamp ns, position, R), when recording
        self.normalized: list = []       # (stamp ns, {cable: w_i}), when recording
        # (stamp ns, winch named or None) of each flag raised, and each winch named
        self.flag_events: deque = deque(maxlen=1000)
        self.named_events: deque = deque(maxlen=1000)
        self.last_named: int | None = None
        self.monitor = RobotMonitor(self.robot, MonitorParams(
            alpha=self.p['alpha'], persistence=self.p['persistence'],
            release=self.p['release'], max_age=self.p['max_age'], max_gap=self.p['max_gap'],
            period=self.p['period'], strain_period=self.p['strain_period'],
            strain_residual=self.p['strain_residual']))
        self.counters = {'lengths': 0, 'sigmas': 0, 'without_sigma': 0, 'poses': 0,
                         'length_priors': 0, 'undecodable': 0, 'events': 0}
        self.sigmas: list[float | None] = [None for _ in self.robot.cables]
        self.winch_status: dict[str, tuple[int, str]] = {}
        self.pose_pub = self.create_publisher(PoseWithCovarianceStamped, 'platform_pose', 100)
        self.residual_pub = self.create_publisher(JointState, 'platform_residuals', 100)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.strain_pubs = []
        self.prior_pubs = []
        self.prior_sent: dict[int, float] = {}     # winch -> stamp of its last length prior
        depth = self.p['queue_depth']
        # Serialized messages (raw): 8 winches at 1 kHz are 8000 callbacks/s, and building
        # each JointState would cost more than everything the monitor does with it.
        for i, name in enumerate(self.robot.names):
            self.create_subscription(JointState, f'/{name}/cable_length_sigma',
                                     self.on_sigma(i), depth, raw=True)
            self.create_subscription(JointState, f'/{name}/cable_length',
                                     self.on_length(i), depth, raw=True)
            self.strain_pubs.append(self.create_publisher(JointState, f'/{name}/strain_prior',
                                                          10))
            self.prior_pubs.append(self.create_publisher(JointState, f'/{name}/length_prior',
                                                         10))
            if self.p['refine_stiffness']:
                self.create_subscription(Float64MultiArray, f'/{name}/vernier_events',
                                         self.on_events(i), 100)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, 100)
        self.create_timer(self.p['diagnostics_period'], self.publish_diagnostics)

    # The estimator publishes its sigma only when it changed by 5 % or every 0.1 s: a
    # length goes with the latest sigma received.
    def decode(self, raw: bytes) -> tuple[int, float] | None:
        try:
            return stamp_and_first(raw)
        except Exception:  # noqa: BLE001 - bytes that are no JointState: counted
            self.counters['undecodable'] += 1
            return None

    def on_sigma(self, i: int):
        def callback(raw: bytes) -> None:
            sample = self.decode(raw)
            if sample is not None:
                self.counters['sigmas'] += 1
                self.sigmas[i] = sample[1]
        return callback

    def on_length(self, i: int):
        counters = self.counters
        sigmas = self.sigmas

        def callback(raw: bytes) -> None:
            sample = self.decode(raw)
            if sample is None:
                return
            counters['lengths'] += 1
            sigma = sigmas[i]
            if sigma is None:
                counters['without_sigma'] += 1
                return
            self.feed(i, sample[0], sample[1], sigma)
        return callback

    def on_events(self, i: int):
        def callback(msg: Float64MultiArray) -> None:
            columns = events_columns(msg)
            if columns is None:
                self.counters['undecodable'] += 1
                return
            for row in columns:
                self.counters['events'] += 1
                self.monitor.add_event(i, row['stamp'], row['theta'], row['nominal'],
                                       row['span'], int(row['layer']), int(row['sensor']))
        return callback

    def feed(self, i: int, ns: int, length: float, sigma: float) -> None:
        solution = self.monitor.add(i, ns * 1e-9, length, sigma)
        if solution is not None:
            self.publish(solution)

    def publish(self, s: Solution) -> None:
        sec = int(s.stamp // 1)
        nanosec = int(round((s.stamp - sec) * 1e9))
        if nanosec >= 1_000_000_000:
            sec, nanosec = sec + 1, nanosec - 1_000_000_000
        stamp_ns = sec * 1_000_000_000 + nanosec
        watch = self.monitor.watch
        if s.raised:
            self.get_logger().error(f'cables inconsistent: {s.test.message}')
            self.flag_events.append((stamp_ns, self.robot.names[watch.named]
                                     if watch.named is not None else None))
        if watch.named != self.last_named:
            self.last_named = watch.named
            if watch.named is not None:
                self.named_events.append((stamp_ns, self.robot.names[watch.named]))
        if self.record and s.fk.determined:
            self.poses.append((stamp_ns, s.fk.pose.position, s.fk.pose.orientation))
            self.normalized.append((stamp_ns, s.test.normalized))
        if not s.fk.determined:
            return
        msg = PoseWithCovarianceStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        msg.header.frame_id = self.p['frame_id']
        p = s.fk.pose.position
        msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (
            float(p[0]), float(p[1]), float(p[2]))
        q = quaternion(s.fk.pose.orientation)
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in q)
        c = s.fk.covariance
        n = c.shape[0]
        cov = np.zeros((6, 6))
        cov[:n, :n] = c
        msg.pose.covariance = cov.ravel()
        self.pose_pub.publish(msg)
        self.counters['poses'] += 1
        res = JointState()
        res.header = msg.header
        names = self.robot.names
        res.name = [names[i] for i in s.fk.used]
        # (array('d') is taken as is; a list is checked element by element)
        res.position = array('d', s.fk.residuals.tolist())
        res.velocity = array('d', [s.test.normalized.get(i, 0.0) for i in s.fk.used])
        res.effort = array('d', s.fk.sigmas.tolist())
        self.residual_pub.publish(res)
        if self.p['publish_length_prior']:
            for i, (length, sigma) in s.predicted.items():
                if s.stamp - self.prior_sent.get(i, -1e18) < self.p['length_prior_period']:
                    continue
                self.prior_sent[i] = s.stamp
                prior = JointState()
                prior.header = msg.header
                prior.name = [names[i]]
                prior.position = [length]
                prior.effort = [sigma]
                self.prior_pubs[i].publish(prior)
                self.counters['length_priors'] += 1
        if s.strains is not None and self.p['publish_strain_prior']:
            for i, pub in enumerate(self.strain_pubs):
                strain = JointState()
                strain.header = msg.header
                strain.name = [names[i]]
                strain.position = [float(s.strains[i])]
                strain.velocity = [0.0]
                strain.effort = [float(s.strain_sigmas[i])]
                pub.publish(strain)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            for name in self.robot.names:
                if status.name.startswith(f'/{name}/'):
                    level = status.level if isinstance(status.level, int) else \
                        int.from_bytes(status.level, 'little')
                    self.winch_status[name] = (level, status.message)

    def diagnostic_status(self) -> DiagnosticStatus:
        m = self.monitor
        last = m.last
        values: dict[str, Any] = dict(m.counters)
        values.update(self.counters)
        if last is None:
            level, message = WARN, 'no lengths yet'
        else:
            test = last.test
            values.update({'chi2': test.chi2, 'redundancy': test.dof,
                           'worst_normalized_residual': test.worst_normalized,
                           'worst_winch': self.robot.names[test.worst]
                           if test.worst is not None else ''})
            missing = [self.robot.names[i] for i in range(len(self.robot.cables))
                       if i not in last.fk.used]
            values['winches_without_length'] = ','.join(missing)
            if m.watch.flagged:
                level = ERROR
                named = m.watch.named
                message = (f'cables inconsistent: {self.robot.names[named]} disagrees'
                           if named is not None else 'cables inconsistent: winch not named')
                message += f' ({test.message})'
                values['suspect'] = self.robot.names[named] if named is not None else ''
                if test.offset is not None:
                    values['suspect_offset'] = test.offset
            elif not last.fk.determined:
                level, message = WARN, f'pose not determined: {last.fk.reason}'
            elif not test.tested:
                level, message = WARN, f'pose determined, consistency {test.message}'
            else:
                level, message = OK, test.message
        stiffness = m.stiffness
        values['stiffness_events'] = stiffness.counters['events']
        for i, (name, ea, rel) in enumerate(zip(self.robot.names, stiffness.stiffness,
                                                stiffness.relative_sigma)):
            values[f'{name}.stiffness'] = float(ea)
            values[f'{name}.stiffness_sigma'] = float(rel)
            values[f'{name}.stiffness_status'] = stiffness.status[i] \
                if self.p['refine_stiffness'] else 'configured: refine_stiffness off'
        for name, (lv, text) in self.winch_status.items():
            values[f'{name}.level'] = lv
            values[f'{name}.message'] = text
        return diagnostic_status(DiagnosticStatus, KeyValue, level,
                                 f'{self.get_fully_qualified_name()}: consistency', message,
                                 self.robot.name, values)

    def publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        self.diag_pub.publish(msg)


def make_executor(context: Any = None) -> Any:
    """The executor cdpr_monitor spins in: rclpy's EventsExecutor (its C++ event queue costs
    a fraction of the SingleThreadedExecutor's per-message wait-set rebuild, which alone
    could not take 8 winches at 1 kHz on a loaded machine: bench/bench_monitor.py)."""
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


def main(args: list[str] | None = None) -> int:
    return run_nodes('cdpr_monitor', lambda: [MonitorNode()], args=args,
                     executor_factory=make_executor)


if __name__ == '__main__':
    sys.exit(main())
