"""``winch_estimator``: the cable length of one winch, in the winch's namespace.

Subscribes ``joint_states`` (the drum joint ``drum_joint``) and ``color_readings`` (one Image
column, a row per mast sensor), feeds the core LengthEstimator and publishes ``cable_length``
(JointState: name [cable_name], position [m], velocity [m/s], stamped with the joint_states
sample it comes from), ``cable_length_sigma`` (JointState: name [cable_name], position [the
length's standard deviation, m], the stamp of the cable_length it goes with; published with
a length when it changed by SIGMA_CHANGE since the last one published or SIGMA_PERIOD s of
stamps passed, so that a robot of many winches does not double its messages), ``vernier_events``
(Float64MultiArray, see EVENT_FIELDS) and ``/diagnostics``. Subscribes ``strain_prior``
(JointState: position [strain], effort [its sigma], stamped; cdpr_monitor's prediction from
the platform statics): the length follows it between events; and ``length_prior``
(JointState: position [length], effort [sigma], stamped; cdpr_monitor's prediction from
the other cables): while the length is not known, the first one since the last ~/reset or
~/auto_init becomes the identification's prior (the warm-start path: published only once
the events confirm it). Services ``~/auto_init`` and
``~/reset`` (std_srvs/Trigger); parameter ``initial_length`` sets the length by hand. All
timing uses the node clock (use_sim_time).

``~/auto_init`` is a coroutine: the single-threaded executor keeps running the subscriptions
while it waits, and every exit path (identified, travel/time limit, stall, reset, node stop)
goes through ``finish_auto_init`` which commands the drum to stop.
"""
from __future__ import annotations

from collections import deque
import math
from pathlib import Path
import sys
import time
from typing import Any

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.bag.fast_cdr import CableLengthEncoder
from cable_vernier.calibration_file import apply_calibration
from cable_vernier.core.errors import ConfigError
from cable_vernier.pipeline.node_parameters import (ALL_NODE_SPECS, CONFIG_FILE,
                                                    estimator_params, geometry_specs,
                                                    ROS_BUILTIN)
from cable_vernier.ros.params import declare_all, load_winch_config, validate_change
from cable_vernier.pipeline.diagnostics import diagnostic_status, ERROR, WARN
from cable_vernier.pipeline.state_file import read_state, StateFileError, StateWriter
from cable_vernier.pipeline.strain_prior import strain_prior_of
from cable_vernier.pipeline.winch import EVENT_FIELDS, event_rows, Output, WinchPipeline
from cable_vernier.ros.estimator_auto_init import AutoInit, AutoInitService
from cable_vernier.ros.node_clock import NodeClock
from cable_vernier.ros.node_inputs import (input_decoder, input_events, no_publisher_events,
                                           no_subscription_events)
from cable_vernier.ros.runner import run_nodes
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import ClockChange, JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import Trigger


# cable_length_sigma: published when the sigma changed by this fraction, or after this long
SIGMA_CHANGE = 0.05
SIGMA_PERIOD = 0.1       # s of stamps


class EstimatorNode(AutoInitService, Node):
    """One winch: joint_states + color_readings -> cable_length, diagnostics, events."""

    def __init__(self, node_name: str = 'winch_estimator', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.config = load_winch_config(self)
        self.specs = {s.name: s for s in ALL_NODE_SPECS}
        self.p = declare_all(self, ALL_NODE_SPECS)
        unknown = sorted(set(getattr(self, '_parameter_overrides', {})) - set(self.specs)
                         - set(ROS_BUILTIN) - {s.name for s in geometry_specs(self.config)}
                         - {CONFIG_FILE.name})
        if unknown:   # (a /** entry of a parameters file serves every node)
            self.get_logger().warn('parameters winch_estimator does not have, ignored: '
                                   + ', '.join(unknown))
        self.add_on_set_parameters_callback(validate_change(self.specs))
        self.add_post_set_parameters_callback(self.on_parameters_set)
        self.pipeline = WinchPipeline(self.config, self.p['drum_joint'],
                                      estimator_params(self.p), self.p['max_skew'],
                                      self.p['stamp_tolerance'])
        self.estimator = self.pipeline.estimator
        if self.p['calibration_file']:
            # (a file that does not fit the winch stops the node: ConfigError)
            apply_calibration(self.estimator, self.p['calibration_file'])
            self.get_logger().info(f'calibration from {self.p["calibration_file"]}')
        self.counters = self.pipeline.counters
        self.counters.update({'lengths_published': 0, 'strain_priors': 0,
                              'bad_strain_priors': 0, 'length_priors_used': 0,
                              'bad_length_priors': 0, 'state_file_errors': 0,
                              'internal_errors': 0})
        self.last_internal_error = ''
        self.reported_reason = ''
        self.warned_at = -math.inf
        self.clock = self.get_clock()
        self.node_clock = NodeClock(self.clock)
        # cable_length and cable_length_sigma published as CDR bytes, by replay's encoder
        self.encoder = CableLengthEncoder(self.p['cable_name'])
        self.sigma_sent = (-math.inf, 0.0)     # (stamp, sigma) last published
        self.seen_stamp: float | None = None
        # The clock is read per message only while auto-init runs; otherwise the timers
        # notice silence by counting messages (cheaper at kHz rates).
        self.last_encoder_time: float | None = None    # node clock, s
        self.flush_seen = -1                           # input count at the last flush tick
        self.diag_seen = 0                             # joint_states count at the last check
        self.diag_used = 0                             # ... and of those used
        self.last_used_time: float | None = None       # node clock when one was last used
        self.auto: AutoInit | None = None
        self.stopped = False

        depth = self.p['queue_depth']
        qos = QoSProfile(depth=depth)
        if self.p['best_effort_inputs']:
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        # Event handlers only on the inputs (``node_inputs``): each costs every wake-up.
        quiet = {'event_callbacks': no_publisher_events()}
        self.length_pub = self.create_publisher(JointState, 'cable_length', 100, **quiet)
        self.sigma_pub = self.create_publisher(JointState, 'cable_length_sigma', 100, **quiet)
        self.events_pub = self.create_publisher(Float64MultiArray, 'vernier_events', 100,
                                                **quiet)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10, **quiet)
        self.command_array = self.p['auto_init.command_type'] == 'float64_array'
        if self.command_array and not (self.p['auto_init.command_index']
                                       < self.p['auto_init.command_size']):
            raise ConfigError('auto_init.command_index', f'{self.p["auto_init.command_index"]} '
                              'is not an entry of an array of auto_init.command_size '
                              f'{self.p["auto_init.command_size"]}')
        self.command_pub = self.create_publisher(
            Float64MultiArray if self.command_array else Float64,
            self.p['auto_init.command_topic'], 10, **quiet)
        self.decode_joint = input_decoder(JointState, 'sensor_msgs/msg/JointState')
        self.decode_image = input_decoder(Image, 'sensor_msgs/msg/Image')
        logger = self.get_logger()
        self.create_subscription(JointState, 'joint_states', self.on_joint_state, qos,
                                 event_callbacks=input_events(logger, 'joint_states'),
                                 raw=True)
        self.create_subscription(Image, 'color_readings', self.on_color_readings, qos,
                                 event_callbacks=input_events(logger, 'color_readings'),
                                 raw=True)
        squiet = {'event_callbacks': no_subscription_events()}
        self.create_subscription(JointState, 'strain_prior', self.on_strain_prior, 10, **squiet)
        self.create_subscription(JointState, 'length_prior', self.on_length_prior, 10, **squiet)
        self.length_prior_taken = False
        self.recent_angles: deque = deque(maxlen=512)    # (stamp, angle) of the inputs used
        # a CANopen drive's fault, from can_bridge (latched): auto-init fails with its reason
        self.create_subscription(String, 'drive_fault', self.on_drive_fault, QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL), **squiet)
        self.drive_fault = ''
        # Its own group: while the coroutine waits, the default (mutually exclusive) group
        # stays free for the subscriptions and timers that drive it to completion.
        self.create_service(Trigger, '~/auto_init', self.on_auto_init,
                            callback_group=ReentrantCallbackGroup())
        self.create_service(Trigger, '~/reset', self.answered(self.on_reset))
        self.create_timer(self.p['diagnostics_period'], self.publish_diagnostics)
        self.create_timer(self.p['max_skew'], self.guarded(self.flush_tick))
        self.command_timer = None     # only while auto-init runs: fewer entities to wait on
        self.state_path = Path(self.p['state_file']) if self.p['state_file'] else None
        self.state_writer = None if self.state_path is None else \
            StateWriter(self.state_path, self.p['cable_name'])
        if self.state_path is not None:
            self.create_timer(self.p['state_save_period'], self.guarded(self.save_state))
        # use_sim_time: a bag played in a loop or a restarted simulator sends the clock back.
        self.jump_handle = self.clock.create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(seconds=-1e-3),
                          on_clock_change=True),
            post_callback=self.guarded(self.on_clock_jump))
        self.node_clock.system = not self.clock.ros_time_is_active   # (as of now)
        if self.p['initial_length'] > 0.0:
            self.estimator.set_length(self.p['initial_length'], self.p['initial_length_sigma'])
            self.get_logger().info(f'length set by hand: {self.p["initial_length"]} m')
        else:
            self.warm_start()

    # --- inputs -------------------------------------------------------------------------

    def now(self) -> float:
        return self.node_clock.now()

    def on_joint_state(self, raw: bytes) -> None:
        """A joint_states message as CDR bytes (``node_inputs``)."""
        try:
            self.process_output(self.pipeline.on_joint_state(self.decode_joint(raw),
                                                             self.node_clock.now()))
        except Exception as exc:  # noqa: BLE001 - see internal_error
            self.internal_error(exc)

    def on_color_readings(self, raw: bytes) -> None:
        try:
            self.process_output(self.pipeline.on_color_readings(self.decode_image(raw),
                                                                self.node_clock.now()))
        except Exception as exc:  # noqa: BLE001 - see internal_error
            self.internal_error(exc)

    def on_strain_prior(self, msg: JointState) -> None:
        self.pipeline.strain_gate.add(strain_prior_of(msg), self.pipeline.last_stamp)

    def on_length_prior(self, msg: JointState) -> None:
        """One prior per identification: a wrong one costs one confirmation, not a loop."""
        if self.length_prior_taken or self.known_length() is not None:
            return
        if not msg.position or not msg.effort or not self.recent_angles:
            self.counters['bad_length_priors'] += 1
            return
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        angle = None
        for t, a in reversed(self.recent_angles):     # the drum angle at the prior's stamp
            if t <= stamp:
                angle = a
                break
        if angle is None:
            self.counters['bad_length_priors'] += 1
            return
        self.length_prior_taken = True
        self.counters['length_priors_used'] += 1
        self.estimator.set_prior(float(msg.position[0]), float(msg.effort[0]), angle)
        self.get_logger().info(f'length prior from the robot: {msg.position[0]:.4f} m '
                               f'(sigma {msg.effort[0] * 1000:.1f} mm)')

    def internal_error(self, exc: Exception) -> None:
        """A bug below must not take the node (and the robot's length) down: count, log,
        report on /diagnostics, and answer a running auto-init (the drum is stopped)."""
        self.counters['internal_errors'] = self.counters.get('internal_errors', 0) + 1
        self.last_internal_error = f'{type(exc).__name__}: {exc}'
        self.get_logger().error(f'internal error: {self.last_internal_error}',
                                throttle_duration_sec=5.0)
        if self.auto is not None:
            try:
                self.finish_auto_init(False, f'internal error: {self.last_internal_error}')
            except Exception:  # noqa: BLE001 - the stop command went first; keep the node up
                self.auto = None

    def guarded(self, callback):
        """A timer or clock callback whose exceptions are internal errors, never fatal."""
        def run(*args):
            try:
                return callback(*args)
            except Exception as exc:  # noqa: BLE001 - see internal_error
                self.internal_error(exc)
        return run

    def answered(self, service):
        """A service callback that always answers: an exception is success false."""
        def run(request, response):
            try:
                return service(request, response)
            except Exception as exc:  # noqa: BLE001 - see internal_error
                self.internal_error(exc)
                response.success = False
                response.message = f'internal error: {type(exc).__name__}: {exc}'
                return response
        return run

    def on_clock_jump(self, jump) -> None:
        """Post-jump callback of the node clock (ROS time: /clock went back or the time source
        changed). A backward jump forgets the length: the inputs before and after belong to
        different runs."""
        self.node_clock.changed(jump.clock_change)
        delta = jump.delta.nanoseconds * 1e-9
        changed = jump.clock_change in (ClockChange.ROS_TIME_ACTIVATED,
                                        ClockChange.ROS_TIME_DEACTIVATED)
        if delta >= 0.0 and not changed:
            return
        self.get_logger().warn(f'clock jumped {delta:+.3f} s: stamp ordering restarted, '
                               'length forgotten')
        if self.auto is not None:
            self.finish_auto_init(False, f'aborted: the node clock jumped {delta:+.3f} s')
        self.pipeline.clock_jumped_back()
        self.last_encoder_time = None
        self.last_used_time = None

    def flush_tick(self) -> None:
        """Timer: release inputs held for the other stream once both went silent."""
        counters = self.pipeline.counters
        seen = counters['joint_states'] + counters['color_readings']
        if self.pipeline.order.pending and seen == self.flush_seen:
            self.process_output(self.pipeline.flush())
        self.flush_seen = seen

    def process_output(self, out: Output) -> None:
        pipeline = self.pipeline
        counters = pipeline.counters
        if pipeline.last_reason != self.reported_reason:
            self.reported_reason = pipeline.last_reason
            # Throttled here: rclpy's throttle walks the stack on every call, and the reason
            # (with its stamp) changes per input, so a node behind its inputs got slower.
            wall = time.monotonic()
            if wall - self.warned_at >= 5.0:
                self.warned_at = wall
                self.get_logger().warn(f'bad input: {pipeline.last_reason}')
        if pipeline.last_stamp is not None and pipeline.last_stamp != self.seen_stamp:
            self.seen_stamp = pipeline.last_stamp
            self.recent_angles.append((pipeline.last_stamp, pipeline.last_angle))
            auto = self.auto
            if auto is not None:
                self.last_encoder_time = auto.last_used = self.now()
                # Only samples stamped after the command began say how the drum answers it:
                # a backlog (a receiver just started, or behind) is not a stall. A receiver
                # behind by L s judges L s later; past stamp_tolerance its inputs are refused.
                if not auto.waiting and pipeline.last_stamp >= auto.start_time:
                    auto.angles.append((pipeline.last_stamp, pipeline.last_angle))
        encoder = self.encoder
        for sample, header in out.lengths:
            sec, nanosec = header.stamp.sec, header.stamp.nanosec
            frame_id = header.frame_id
            self.length_pub.publish(encoder.length(sec, nanosec, frame_id,
                                                   float(sample.length),
                                                   float(sample.velocity)))
            counters['lengths_published'] += 1
            stamp, sent = self.sigma_sent
            sigma = float(sample.sigma)
            if abs(sigma - sent) > SIGMA_CHANGE * sent or sample.stamp - stamp >= SIGMA_PERIOD:
                self.sigma_sent = (sample.stamp, sigma)
                self.sigma_pub.publish(encoder.sigma(sec, nanosec, frame_id, sigma))
        if out.events:
            self.publish_events(out.events)
        if self.auto is not None:
            self.check_auto_init()

    def publish_events(self, events) -> None:
        msg = Float64MultiArray()
        width = len(EVENT_FIELDS)
        msg.layout.dim = [
            MultiArrayDimension(label='event', size=len(events), stride=len(events) * width),
            MultiArrayDimension(label=','.join(EVENT_FIELDS), size=width, stride=width)]
        msg.data = event_rows(events)
        self.events_pub.publish(msg)

    # --- parameters ---------------------------------------------------------------------

    def on_parameters_set(self, parameters) -> None:
        for parameter in parameters:
            if parameter.name in self.p:
                self.p[parameter.name] = parameter.value
            if parameter.name == 'initial_length' and parameter.value > 0.0:
                self.estimator.set_length(float(parameter.value),
                                          self.p['initial_length_sigma'])
                self.get_logger().info(f'length set by hand: {parameter.value} m')

    # --- services -----------------------------------------------------------------------

    def known_length(self) -> float | None:
        state = str(getattr(self.estimator.state, 'value', self.estimator.state))
        return self.estimator.length if state == 'tracking' else None

    def on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self.auto is not None:
            self.finish_auto_init(False, 'aborted by ~/reset')
        self.pipeline.reset()
        self.length_prior_taken = False
        self.last_internal_error = ''
        self.save_state(force=True)
        response.success = True
        response.message = 'length forgotten'
        return response

    # --- state file ---------------------------------------------------------------------

    def warm_start(self) -> None:
        if self.state_path is None or not self.state_path.exists():
            return
        try:
            found = read_state(self.state_path, self.estimator)
        except StateFileError as exc:
            self.counters['state_file_errors'] += 1
            self.get_logger().warn(f'state file {self.state_path} ignored: {exc}')
            return
        if found is None:
            return
        length, angle, drum_restored = found
        if not drum_restored:
            self.get_logger().warn(f'state file {self.state_path}: drum model from another '
                                   'drum configuration ignored')
        self.estimator.set_prior(length, self.p['warm_start_sigma'], angle)
        self.get_logger().info(f'warm start from {self.state_path}: length {length} m at '
                               f'angle {angle} rad')

    def save_state(self, force: bool = False) -> None:
        if self.state_writer is None:
            return
        length = self.known_length()
        if length is None and not force:
            return
        try:
            self.state_writer.write(self.estimator, length, self.pipeline.last_angle,
                                    self.now())
        except OSError as exc:
            self.counters['state_file_errors'] += 1
            self.get_logger().warn(f'cannot write state file: {exc}', throttle_duration_sec=60)

    # --- diagnostics --------------------------------------------------------------------

    def diagnostic_status(self) -> DiagnosticStatus:
        level, message, values = self.pipeline.diagnostic(self.counters)
        if self.auto is not None:
            message += '; auto-init running'
        now = self.now()
        counters = self.pipeline.counters
        count, used = counters['joint_states'], counters['joint_states_used']
        if count != self.diag_seen:
            self.diag_seen = count
            self.last_encoder_time = now
        if used != self.diag_used or self.last_used_time is None:
            self.diag_used = used
            self.last_used_time = now
        timeout = self.p['input_timeout']
        if self.last_encoder_time is None or now - self.last_encoder_time > timeout:
            level = max(level, WARN)
            message += '; no joint_states'
        elif now - self.last_used_time > timeout:
            level = max(level, WARN)
            message += (f'; joint_states arrive but none was used for {timeout:g} s (last bad '
                        f'input: {self.pipeline.last_reason or "none"})')
        if self.last_internal_error:
            level = max(level, ERROR)
            message += f'; internal error: {self.last_internal_error}'
        values['auto_init_running'] = self.auto is not None
        values['auto_init_waiting'] = self.auto is not None and self.auto.waiting
        values['auto_init_travel'] = self.travel() if self.auto is not None else None
        values['last_internal_error'] = self.last_internal_error
        return diagnostic_status(DiagnosticStatus, KeyValue, level,
                                 f'{self.get_fully_qualified_name()}: cable length', message,
                                 self.p['cable_name'], values)

    def publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        try:
            msg.status = [self.diagnostic_status()]
        except Exception as exc:  # noqa: BLE001 - still say something on /diagnostics
            msg.status = [diagnostic_status(
                DiagnosticStatus, KeyValue, ERROR,
                f'{self.get_fully_qualified_name()}: cable length',
                f'internal error: {type(exc).__name__}: {exc}', self.p['cable_name'], {})]
        self.diag_pub.publish(msg)

    # --- shutdown -----------------------------------------------------------------------

    def stop(self) -> None:
        """Before the context goes down: stop the drum and keep the state."""
        if self.stopped:
            return
        self.stopped = True
        if self.auto is not None:
            self.finish_auto_init(False, 'node shutting down')
        self.save_state()

    def destroy_node(self) -> None:
        if self.context.ok():
            self.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_nodes('winch_estimator', lambda: [EstimatorNode()], args=args)


if __name__ == '__main__':
    sys.exit(main())
