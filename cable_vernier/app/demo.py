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
"""
from __future__ import annotations

from dataclasses import dataclass, field
import sys
import time
from typing import Any, Callable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.app.bringup import BringupSpec, create_nodes, WinchSpec
from cable_vernier.app.can_path import create_nodes_via_can
from cable_vernier.core.kinematics import Frame, Trajectory
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger


@dataclass
class DemoOptions:
    winches: int = 4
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


class DemoDriver(Node):
    """Calls the services, commands the drums along the trajectory, records the data."""

    def __init__(self, records: list[WinchRecord], options: DemoOptions, radius: float,
                 trajectory: Trajectory, **kwargs: Any) -> None:
        super().__init__('cdpr_demo_driver', **kwargs)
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
            self.create_subscription(JointState, f'{ns}/cable_length',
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

    def start_tracking(self) -> None:
        self.tracking_since = self.now()
        for r in self.records:
            r.blend_from = r.true_now

    def target(self, r: WinchRecord, t: float) -> float:
        """The cable length the controller wants at tracking time t (blended in)."""
        path = float(self.trajectory.lengths(t, r.anchor[None], r.attachment[None])[0])
        start = float(self.trajectory.lengths(0.0, r.anchor[None], r.attachment[None])[0])
        w = max(0.0, 1.0 - t / self.options.blend)
        w = w * w * (3 - 2 * w)      # smooth
        return path + w * ((r.blend_from if r.blend_from is not None else start) - start)

    def control(self) -> None:
        if self.tracking_since is None:
            return
        t = self.now() - self.tracking_since
        dt = 0.02
        for r in self.records:
            if r.true_now is None:
                continue
            target = self.target(r, t)
            rate = (self.target(r, t + dt) - self.target(r, t - dt)) / (2 * dt) if t > dt \
                else 0.0
            speed = rate + self.options.gain * (target - r.true_now)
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


def demo_spec(options: DemoOptions, lengths: np.ndarray) -> BringupSpec:
    winches = []
    for i in range(options.winches):
        name = f'winch{i + 1}'
        winches.append(WinchSpec(
            name=name,
            estimator={'cable_name': f'cable{i + 1}', 'auto_init.velocity': options.init_velocity,
                       'auto_init.timeout': options.init_timeout, 'auto_init.max_travel': 30.0,
                       'diagnostics_period': 1.0,
                       # What an integrator knows of the drum: the cable on it at length 0
                       # and the path to the mast (the simulator's defaults), so the layer
                       # changes are predicted.
                       'estimator.coiled_at_zero': 62.0, 'estimator.path_length': 16.0},
            sim={'cable_name': f'cable{i + 1}', 'rate': options.rate,
                 'sim.initial_length': float(round(lengths[i], 4)),
                 'sim.seed': options.seed + i + 1,
                 'sim.drum.radius_error': [0.004, -0.003, 0.002, -0.005][i % 4],
                 'sim.sensors.miss': 0.02, 'sim.sensors.jitter': 0.002,
                 'sim.strain.amplitude': 0.0003, 'sim.strain.period': 30.0}))
    return BringupSpec(winches=winches, common={'config_file': options.config})


def statistics(r: WinchRecord, radius: float) -> dict[str, Any]:
    """Errors over the tracking phase against the truth, and the encoder-only baseline."""
    # Over CAN (--via can) the bridge stamps at reception, not with the simulator's stamps:
    # there the truth is interpolated at the estimate's stamp (an exact stamp is used as is).
    truth_ns = np.array(sorted(r.truth), dtype=np.int64)
    if truth_ns.size < 2:
        return {'samples': 0}
    truth_len = np.array([r.truth[ns] for ns in truth_ns])
    truth_t = (truth_ns - truth_ns[0]).astype(float)

    def true(ns: int) -> float:
        return r.truth[ns] if ns in r.truth else float(np.interp(
            ns - truth_ns[0], truth_t, truth_len))
    pairs = [(ns, est) for ns, est in r.estimate
             if ns in r.angle and truth_ns[0] <= ns <= truth_ns[-1]]
    if not pairs:
        return {'samples': 0}
    first = pairs[0][0]
    base_length, base_angle = true(first), r.angle[first]
    times = np.array([(ns - first) * 1e-9 for ns, _ in pairs])
    error = np.array([est - true(ns) for ns, est in pairs])
    encoder = np.array([base_length + radius * (r.angle[ns] - base_angle) - true(ns)
                        for ns, _ in pairs])
    return {'samples': len(pairs), 'times': times, 'error': error, 'encoder_error': encoder,
            'rms': float(np.sqrt(np.mean(error ** 2))), 'max': float(np.max(np.abs(error))),
            'encoder_only_rms': float(np.sqrt(np.mean(encoder ** 2))),
            'encoder_only_max': float(np.max(np.abs(encoder)))}


def run_demo(options: DemoOptions, progress: Progress | None = None) -> dict[str, Any]:
    """Run the whole demo; returns per-winch results (and the error series for plotting)."""
    frame = Frame()
    anchors = frame.anchors(options.winches)
    attachments = frame.attachments(options.winches)
    trajectory = Trajectory.around(frame.centre(), period=options.period)
    start_lengths = trajectory.lengths(0.0, anchors, attachments)
    spec = demo_spec(options, start_lengths)
    records = [WinchRecord(w.name, anchors[i], attachments[i]) for i, w in
               enumerate(spec.winches)]
    total = options.init_timeout + options.duration
    progress = progress or Progress(total)

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=context)
    nodes = []
    try:
        if options.via in ('can', 'canopen'):   # sim -> CAN (virtual bus) -> can_bridge
            nodes = create_nodes_via_can(spec, context=context, protocol=options.via_protocol)
        else:
            nodes = create_nodes(spec, context=context)
        for node in nodes:     # the progress bar and the table tell the story
            node.get_logger().set_level(LoggingSeverity.WARN)
        radius = float(nodes[0].config.drum.radius)
        driver = DemoDriver(records, options, radius, trajectory, context=context)
        nodes.append(driver)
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
        driver.stop_all()
        executor.spin_once(timeout_sec=0.05)
        results = []
        estimators = {n.get_namespace().strip('/'): n for n in nodes
                      if n.get_name() == 'winch_estimator'}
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
                'counters': dict(estimators[r.name].counters),
                'estimator': dict(estimators[r.name].estimator.counters),
                **stats})
        return {'winches': results, 'wall_time': time.monotonic() - wall0,
                'options': options}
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
