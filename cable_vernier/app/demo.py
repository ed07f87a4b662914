"""The live demo: a simulated CDPR with N winches on a real ROS graph.

Every winch is a winch_sim and a winch_estimator node in its namespace (built by the bring-up
code), all spun in one executor with a driver node that plays the robot controller:

1. auto-initialization: the driver calls ``~/auto_init`` on every estimator at once and waits
   for the answers (the estimators drive their winches through drum_velocity_command);
2. tracking: the platform follows a trajectory; the driver commands each drum so that the
   cable follows the inverse kinematics (feed-forward on the nominal radius plus a
   proportional term on the simulator's true length, as a perfect position loop would), and
   records the estimator's cable_length, the true length and the drum angle per sample.

At the end, per winch: the length found, the cable travel it needed, RMS and max error of the
estimated length against the truth over the tracking phase, and the encoder-only error (the
true length at the start of tracking plus nominal radius times drum angle) on the same samples.

The robot (``robot``, a description of config/robots/, doc/robot.md) is physical: a
``robot_sim`` node sends each simulated winch the strain of its cable under the statics of
the platform where the controller holds it, with the TRUE stiffness (the configured EA
times 1 + STIFFNESS_ERROR). A ``cdpr_monitor`` node gives the platform pose
and flags inconsistent cables; a fault (``fault``) relays one estimator's published length
with an offset or a slip from ``fault_at`` s of tracking on.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import sys
import time
from typing import Any, Callable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.app.bringup import BringupSpec, create_nodes, WinchSpec
from cable_vernier.app.can_path import create_nodes_via_can
from cable_vernier.app.demo_statistics import platform_statistics, statistics
from cable_vernier.config_file import load_robot
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.kinematics import Trajectory
from cable_vernier.core.robot import kinematics, statics
from cable_vernier.core.robot.description import RobotDescription
from cable_vernier.core.robot.simulation import PlatformSimulation
from cable_vernier.ros.monitor_node import MonitorNode
from cable_vernier.ros.robot_sim_node import RobotSimNode
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger


# The simulated truth's stiffness against the configured one, per winch (cyclic).
STIFFNESS_ERROR = (0.07, -0.05, 0.04, -0.08, 0.06, -0.03, 0.02, -0.06)


@dataclass(frozen=True)
class Fault:
    winch: str
    kind: str          # 'offset' (m) or 'slip' (m/s)
    value: float
    at: float          # s of tracking

    def error(self, t: float) -> float:
        """What the faulty length has added at tracking time t."""
        if t < self.at:
            return 0.0
        return self.value if self.kind == 'offset' else self.value * (t - self.at)


def parse_fault(text: str, at: float) -> Fault:
    """``WINCH:offset=M`` or ``WINCH:slip=M_PER_S``."""
    winch, _, rest = text.partition(':')
    kind, _, value = rest.partition('=')
    try:
        number = float(value)
    except ValueError:
        number = float('nan')
    if not winch or kind not in ('offset', 'slip') or not np.isfinite(number):
        raise ConfigError('--fault', f'must be WINCH:offset=M or WINCH:slip=M_PER_S (got '
                          f'{text!r})')
    return Fault(winch, kind, number, at)


@dataclass
class DemoOptions:
    winches: int | None = None      # the first N winches of the robot (None: all)
    duration: float = 45.0          # s of tracking after the auto-initialization
    rate: float = 100.0             # Hz, simulators
    control_rate: float = 50.0      # Hz, driver commands
    init_velocity: float = 4.0      # rad/s of the drums during auto-init
    init_timeout: float = 40.0      # s
    config: str = 'paper29'
    seed: int = 0
    period: float = 40.0            # s, platform trajectory period
    blend: float = 6.0              # s to bring the cables from their init end to the path
    gain: float = 2.0               # 1/s, proportional term of the cable position loop
    via: str = 'ros'                # 'ros': winch_sim topics; 'can': through can_bridge (DBC
    #                                 devices); 'canopen': CiA 406 encoders, CiA 402 drives
    robot: str = 'cdpr4'            # robot description (config/robots/)
    strain_prior: bool = True       # the estimators follow the monitor's predicted strain
    # Until the monitor predicts it, each estimator takes the statics of the platform where
    # the controller parks it (configured EA) as the strain, with this relative sigma: the
    # EA's 10 % (stiffness_sigma) and the load changing by some 10 % while the path starts
    # (an assumption, not measured on the simulator); 0: off.
    nominal_strain_sigma: float = 0.2
    # the identification's events fitted again once the length is known (the radius over
    # the identification's travel, not the layer's prior: init_events.py)
    init_refit_events: int = 64
    length_prior: bool = True       # the monitor offers predicted lengths to identification
    fault: Fault | None = None

    @property
    def via_protocol(self) -> str:
        return 'canopen' if self.via == 'canopen' else 'dbc'


@dataclass
class WinchRecord:
    name: str
    anchor: np.ndarray
    attachment: np.ndarray
    truth: dict[int, float] = field(default_factory=dict)       # stamp ns -> true length
    angle: dict[int, float] = field(default_factory=dict)       # stamp ns -> drum angle
    estimate: list[tuple[int, float]] = field(default_factory=list)
    true_now: float | None = None
    init_answer: Any = None
    init_start_length: float | None = None
    init_end_length: float | None = None
    init_time: float | None = None
    track_start_ns: int | None = None
    blend_from: float | None = None


def cable_target(trajectory: Trajectory, anchor: np.ndarray, attachment: np.ndarray,
                 t: float, blend: float, blend_from: float | None) -> float:
    """The cable length the controller wants at tracking time t: the path's, blended in
    over ``blend`` s from ``blend_from`` (where auto-init left the cable)."""
    path = float(trajectory.lengths(t, anchor[None], attachment[None])[0])
    start = float(trajectory.lengths(0.0, anchor[None], attachment[None])[0])
    w = max(0.0, 1.0 - t / blend)
    w = w * w * (3 - 2 * w)      # smooth
    return path + w * ((blend_from if blend_from is not None else start) - start)


def cable_speed(trajectory: Trajectory, anchor: np.ndarray, attachment: np.ndarray, t: float,
                blend: float, blend_from: float | None, true_length: float, gain: float,
                dt: float = 0.02) -> float:
    """The cable speed commanded at t: feed-forward on the target's rate plus ``gain``
    times the error of the true length (a perfect position loop)."""
    target = cable_target(trajectory, anchor, attachment, t, blend, blend_from)
    rate = (cable_target(trajectory, anchor, attachment, t + dt, blend, blend_from)
            - cable_target(trajectory, anchor, attachment, t - dt, blend, blend_from)) \
        / (2 * dt) if t > dt else 0.0
    return rate + gain * (target - true_length)


class DemoDriver(Node):
    """Calls the services, commands the drums along the trajectory, records the data."""

    def __init__(self, records: list[WinchRecord], options: DemoOptions, radius: float,
                 trajectory: Trajectory, **kwargs: Any) -> None:
        super().__init__('cdpr_demo_driver', **kwargs)
        fault = options.fault
        self.records = records
        self.options = options
        self.radius = radius
        self.trajectory = trajectory
        self.tracking_since: float | None = None
        self.commands = {}
        self.init_clients = {}
        for r in records:
            ns = f'/{r.name}'
            self.create_subscription(JointState, f'{ns}/true_cable_length',
                                     self.recorder(r, 'truth'), 1000)
            self.create_subscription(JointState, f'{ns}/joint_states',
                                     self.recorder(r, 'angle'), 1000)
            # the estimator's own length (a fault is added after it, for the monitor)
            own = 'cable_length_raw' if fault is not None and fault.winch == r.name \
                else 'cable_length'
            self.create_subscription(JointState, f'{ns}/{own}',
                                     self.recorder(r, 'estimate'), 1000)
            self.commands[r.name] = self.create_publisher(
                Float64, f'{ns}/drum_velocity_command', 10)
            self.init_clients[r.name] = self.create_client(Trigger,
                                                           f'{ns}/winch_estimator/auto_init')
        self.create_timer(1.0 / options.control_rate, self.control)

    def recorder(self, r: WinchRecord, what: str) -> Callable[[JointState], None]:
        def record(msg: JointState) -> None:
            ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if what == 'truth':
                r.truth[ns] = msg.position[0]
                r.true_now = msg.position[0]
            elif what == 'angle':
                r.angle[ns] = msg.position[0]
            elif self.tracking_since is not None:
                r.estimate.append((ns, msg.position[0]))
        return record

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def platform(self) -> kinematics.Pose:
        """Where the controller holds the platform: the path's start until tracking."""
        t = 0.0 if self.tracking_since is None else self.now() - self.tracking_since
        return kinematics.Pose(self.trajectory.position(t))

    def start_tracking(self) -> None:
        self.tracking_since = self.now()
        for r in self.records:
            r.blend_from = r.true_now

    def control(self) -> None:
        if self.tracking_since is None:
            return
        t = self.now() - self.tracking_since
        for r in self.records:
            if r.true_now is None:
                continue
            speed = cable_speed(self.trajectory, r.anchor, r.attachment, t, self.options.blend,
                                r.blend_from, r.true_now, self.options.gain)
            self.commands[r.name].publish(Float64(data=speed / self.radius))

    def stop_all(self) -> None:
        self.tracking_since = None
        for publisher in self.commands.values():
            publisher.publish(Float64(data=0.0))


class Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, total: float, stream=sys.stderr, width: int = 30) -> None:
        self.total = total
        self.stream = stream
        self.width = width
        self.last = 0.0
        self.tty = hasattr(stream, 'isatty') and stream.isatty()

    def show(self, done: float, text: str, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self.last < (0.25 if self.tty else 5.0):
            return
        self.last = now
        fraction = max(0.0, min(1.0, done / self.total))
        bar = '#' * int(fraction * self.width)
        line = f'[{bar:<{self.width}}] {fraction * 100:3.0f}%  {text}'
        self.stream.write(('\r' + line + '\033[K') if self.tty else line + '\n')
        self.stream.flush()

    def end(self) -> None:
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()


class FaultRelay(Node):
    """Passes one estimator's length on with the fault added (from ``fault.at`` s of
    tracking, by the sample's stamp)."""

    def __init__(self, fault: Fault, driver: DemoDriver, **kwargs: Any) -> None:
        super().__init__('fault_relay', **kwargs)
        self.fault = fault
        self.driver = driver
        self.injected_at: float | None = None     # node clock, s
        ns = f'/{fault.winch}'
        self.pub = self.create_publisher(JointState, f'{ns}/cable_length', 1000)
        self.create_subscription(JointState, f'{ns}/cable_length_raw', self.relay, 1000)

    def relay(self, msg: JointState) -> None:
        since = self.driver.tracking_since
        if since is not None and msg.position:
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 - since
            added = self.fault.error(t)
            if t >= self.fault.at and self.injected_at is None:
                self.injected_at = since + self.fault.at
            msg.position = [msg.position[0] + added]
        self.pub.publish(msg)


def nominal_strains(robot: RobotDescription, pose: kinematics.Pose,
                    relative_sigma: float) -> list[tuple[float, float]]:
    """Each cable's strain T / EA under the statics of the platform at ``pose`` with the
    configured stiffness, and its sigma: what an integrator knows of the load before the
    monitor has a pose (``estimator.strain_nominal``); (0, 0), off, outside the
    wrench-feasible workspace."""
    e = statics.strains(robot, pose)
    if e is None or relative_sigma <= 0.0:
        return [(0.0, 0.0)] * len(robot.cables)
    return [(float(v), relative_sigma * abs(float(v))) for v in e]


def demo_spec(options: DemoOptions, lengths: np.ndarray, names: list[str],
              strains: np.ndarray, nominal: list[tuple[float, float]]) -> BringupSpec:
    winches = []
    for i, name in enumerate(names):
        winches.append(WinchSpec(
            name=name,
            estimator={'cable_name': f'cable{i + 1}', 'auto_init.velocity': options.init_velocity,
                       # a short cable is identified paying out (coiling could empty it)
                       'auto_init.direction': 'coil' if lengths[i] > 12.0 else 'uncoil',
                       'auto_init.timeout': options.init_timeout, 'auto_init.max_travel': 30.0,
                       'diagnostics_period': 1.0,
                       # What an integrator knows of the drum: the cable on it at length 0
                       # and the path to the mast (the simulator's defaults), so the layer
                       # changes are predicted.
                       'estimator.coiled_at_zero': 62.0, 'estimator.path_length': 16.0,
                       # the monitor's length priors (sigma of millimetres) start tracking,
                       # published once the events confirm them (doc/robot.md)
                       'estimator.prior_track_sigma': 0.01 if options.length_prior else 0.0,
                       'estimator.strain_nominal': nominal[i][0],
                       'estimator.strain_nominal_sigma': nominal[i][1],
                       'estimator.init_refit_events': options.init_refit_events},
            sim={'cable_name': f'cable{i + 1}', 'rate': options.rate,
                 'sim.initial_length': float(round(lengths[i], 4)),
                 'sim.seed': options.seed + i + 1,
                 'sim.drum.radius_error': [0.004, -0.003, 0.002, -0.005][i % 4],
                 'sim.sensors.miss': 0.02, 'sim.sensors.jitter': 0.002,
                 # the marks' noise per passage, not per step: the live demo's timing
                 # (when auto-init starts, late ticks) then moves no mark (doc/can.md)
                 'sim.sensors.keyed_passages': True,
                 # the strain comes from the robot's statics (robot_sim), from the start
                 'sim.strain.static': float(strains[i])}))
    return BringupSpec(winches=winches, common={'config_file': options.config})


def demo_robot(options: DemoOptions) -> RobotDescription:
    robot = load_robot(options.robot)
    n = len(robot.cables) if options.winches is None else options.winches
    if not 1 <= n <= len(robot.cables):
        raise ConfigError('--winches', f'the robot {robot.name} has {len(robot.cables)} '
                          f'winches (got {n})')
    if options.fault is not None and options.fault.winch not in robot.names[:n]:
        raise ConfigError('--fault', f'no winch {options.fault.winch!r} in the robot '
                          f'({", ".join(robot.names[:n])})')
    if options.fault is not None and options.via != 'ros':
        raise ConfigError('--fault', f'not with --via {options.via} (the fault relays an '
                          'estimator of the ROS path)')
    from dataclasses import replace
    return replace(robot, cables=robot.cables[:n]) if n < len(robot.cables) else robot


@dataclass
class DemoSetup:
    """What the live demo and the lockstep demo (``app.demo_lockstep``) share."""

    robot: RobotDescription
    trajectory: Trajectory
    stiffness_error: np.ndarray
    spec: BringupSpec


def demo_setup(options: DemoOptions) -> DemoSetup:
    robot = demo_robot(options)
    n = len(robot.cables)
    trajectory = Trajectory.around(robot.home, period=options.period)
    start_lengths = trajectory.lengths(0.0, robot.exits, robot.attachments)
    stiffness_error = np.array([STIFFNESS_ERROR[i % len(STIFFNESS_ERROR)] for i in range(n)])
    start_strains = PlatformSimulation(robot, stiffness_error).update(
        kinematics.Pose(trajectory.position(0.0)))
    if start_strains is None:
        start_strains = np.zeros(n)
    nominal = nominal_strains(robot, kinematics.Pose(trajectory.position(0.0)),
                              options.nominal_strain_sigma if options.strain_prior else 0.0)
    spec = demo_spec(options, start_lengths, robot.names, start_strains, nominal)
    return DemoSetup(robot, trajectory, stiffness_error, spec)


def run_demo(options: DemoOptions, progress: Progress | None = None) -> dict[str, Any]:
    """Run the whole demo; returns per-winch results (and the error series for plotting)."""
    setup = demo_setup(options)
    robot, trajectory, spec = setup.robot, setup.trajectory, setup.spec
    stiffness_error = setup.stiffness_error
    anchors = robot.exits
    attachments = robot.attachments
    records = [WinchRecord(w.name, anchors[i], attachments[i]) for i, w in
               enumerate(spec.winches)]
    total = options.init_timeout + options.duration
    progress = progress or Progress(total)
    fault = options.fault

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=context)
    nodes = []
    try:
        if options.via in ('can', 'canopen'):   # sim -> CAN (virtual bus) -> can_bridge
            nodes = create_nodes_via_can(spec, context=context, protocol=options.via_protocol)
        else:                        # the faulty winch's estimator publishes cable_length_raw
            from dataclasses import replace
            if fault is not None:
                spec = replace(spec, winches=[
                    replace(w, remap={'cable_length': 'cable_length_raw'})
                    if w.name == fault.winch else w for w in spec.winches])
            nodes = create_nodes(spec, context=context)
        for node in nodes:     # the progress bar and the table tell the story
            node.get_logger().set_level(LoggingSeverity.WARN)
        radius = float(nodes[0].config.drum.radius)
        driver = DemoDriver(records, options, radius, trajectory, context=context)
        monitor = MonitorNode(context=context, parameter_overrides=[
            Parameter('robot', value=options.robot),
            Parameter('publish_strain_prior', value=options.strain_prior),
            Parameter('publish_length_prior', value=options.length_prior)],
            robot_description=robot, record=True, start_parameter_services=False)
        robot_sim = RobotSimNode(robot, stiffness_error, driver.platform, context=context,
                                 start_parameter_services=False)
        extra = [driver, monitor, robot_sim]
        relay = None
        if fault is not None:
            relay = FaultRelay(fault, driver, context=context)
            extra.append(relay)
        for node in extra[1:]:
            node.get_logger().set_level(LoggingSeverity.FATAL if node is monitor
                                        else LoggingSeverity.WARN)
        nodes += extra
        for node in nodes:
            executor.add_node(node)
        wall0 = time.monotonic()
        for r in records:
            if not driver.init_clients[r.name].wait_for_service(timeout_sec=10.0):
                raise RuntimeError(f'{r.name}: auto_init service not found')
        while any(r.true_now is None for r in records):
            executor.spin_once(timeout_sec=0.05)
        # 1. auto-init on every winch at once.
        futures = {}
        for r in records:
            r.init_start_length = r.true_now
            futures[r.name] = driver.init_clients[r.name].call_async(Trigger.Request())
        init0 = time.monotonic()
        while not all(f.done() for f in futures.values()):
            executor.spin_once(timeout_sec=0.05)
            for r in records:
                if futures[r.name].done() and r.init_answer is None:
                    r.init_answer = futures[r.name].result()
                    r.init_end_length = r.true_now
                    r.init_time = time.monotonic() - init0
            done = sum(f.done() for f in futures.values())
            progress.show(time.monotonic() - init0, f'auto-init: {done}/{len(records)} '
                          'winches identified or stopped')
            if time.monotonic() - init0 > options.init_timeout + 15.0:
                raise RuntimeError('auto-init did not answer')
        for r in records:
            if r.init_answer is None:
                r.init_answer = futures[r.name].result()
                r.init_end_length = r.true_now
                r.init_time = time.monotonic() - init0
        init_wall = time.monotonic() - init0
        # 2. tracking along the trajectory.
        progress.total = init_wall + options.duration
        driver.start_tracking()
        track0 = time.monotonic()
        while time.monotonic() - track0 < options.duration:
            executor.spin_once(timeout_sec=0.05)
            progress.show(init_wall + time.monotonic() - track0,
                          f'tracking {time.monotonic() - track0:4.0f}/{options.duration:.0f} s')
        progress.show(progress.total, 'done', force=True)
        progress.end()
        since_ns = int(round(driver.tracking_since * 1e9))
        driver.stop_all()
        executor.spin_once(timeout_sec=0.05)
        results = []
        estimators = {n.get_namespace().strip('/'): n for n in nodes
                      if n.get_name() == 'winch_estimator'}
        # While the cables blend from where auto-init left them to the path, they are not
        # those of one platform: the monitor is judged from the end of the blend on.
        judged_ns = since_ns + int(options.blend * 1e9)
        worst = {name: 0.0 for name in robot.names}
        for stamp, w in monitor.normalized:
            if stamp >= judged_ns:
                for i, value in w.items():
                    worst[robot.names[i]] = max(worst[robot.names[i]], abs(value))
        for r in records:
            answer = r.init_answer
            stats = statistics(r, radius)
            found = None
            if answer.success and 'length ' in answer.message:
                found = float(answer.message.split('length ')[1].split(' m')[0])
            results.append({
                'name': r.name, 'initialized': bool(answer.success),
                'init_message': answer.message, 'length_found': found,
                'init_travel': (abs(r.init_end_length - r.init_start_length)
                                if answer.success else None),
                'init_time': r.init_time,
                'worst_normalized_residual': worst[r.name],
                'counters': dict(estimators[r.name].counters),
                'estimator': dict(estimators[r.name].estimator.counters),
                **stats})
        fault_ns = since_ns + int(fault.at * 1e9) if fault is not None else None
        platform = platform_statistics(robot, records, monitor.poses, judged_ns, fault_ns)
        faults, false_flags = [], 0
        flags = [(stamp, named) for stamp, named in monitor.flag_events if stamp >= judged_ns]
        # A flag raised while the TRUE cables disagree (by more than 10 mm: the process fell
        # behind and the drives stopped on late commands) is a right flag, not a false one.
        misfit = platform_statistics(robot, records, monitor.poses, judged_ns).get(
            'truth_misfit', [])

        def truth_disagrees(stamp: int) -> bool:
            near = [m for s, m in misfit if abs(s - stamp) <= 200_000_000]
            return bool(near) and max(near) > 0.01
        disagreeing = [f for f in flags if truth_disagrees(f[0])]
        flags = [f for f in flags if not truth_disagrees(f[0])]
        if fault is not None:
            after = [(stamp, named) for stamp, named in flags if stamp >= fault_ns]
            faults.append({'winch': fault.winch, 'kind': fault.kind, 'value': fault.value,
                           'injected_at': fault.at,
                           'flagged_at': (after[0][0] - since_ns) * 1e-9 if after else None,
                           'named': any(name == fault.winch for stamp, name in
                                        monitor.named_events if stamp >= fault_ns)})
            false_flags = sum(1 for stamp, _ in flags if stamp < fault_ns)
        else:
            false_flags = len(flags)
        return {'winches': results, 'wall_time': time.monotonic() - wall0,
                'options': options, 'robot': robot.name, 'platform': platform,
                'faults': faults, 'false_flags': false_flags,
                'flags_true_cables_disagreeing': len(disagreeing),
                'judged_from': options.blend}
    finally:
        for node in nodes:
            stop = getattr(node, 'stop', None)
            if stop is not None and context.ok():
                stop()
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
