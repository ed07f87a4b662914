"""The estimator node's ``~/auto_init`` service: drive the drum until the length is identified.

``on_auto_init`` is a coroutine: the single-threaded executor keeps running the subscriptions
while it waits, and every exit path (identified, travel/time limit, stall, drive fault,
reset, node stop) goes through ``finish_auto_init``, which commands the drum to stop. A
part of ``EstimatorNode`` (``ros.estimator_node``), kept apart: it reads the node's
parameters (``auto_init.*``), pipeline and estimator, and publishes on its command topic.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

from rclpy.task import Future
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import Trigger


@dataclass
class AutoInit:
    """One running ~/auto_init request."""

    velocity: float                 # signed drum command, rad/s
    start_time: float               # node clock, s (when commanding started)
    start_angle: float | None
    future: Future
    restarts: int = 0               # estimator's init_restarts when auto-init started
    angles: deque = field(default_factory=deque)   # (stamp, angle) over the stall window
    waiting: bool = False           # no subscriber of drum_velocity_command yet
    joints_at_start: int = 0        # joint_states received when commanding began
    refused_at_start: int = 0       # inputs refused as bad input by then
    last_used: float | None = None  # node clock when a joint_states sample was last used


class AutoInitService:
    """The auto-init methods of EstimatorNode (a mixin: the node's attributes are used)."""

    auto: AutoInit | None
    p: dict[str, Any]
    pipeline: Any
    estimator: Any

    async def on_auto_init(self, request: Trigger.Request,
                           response: Trigger.Response) -> Trigger.Response:
        if self.auto is not None:
            response.success = False
            response.message = 'already running'
            return response
        known = self.known_length()
        if known is not None:
            response.success = True
            response.message = (f'already initialized: length {known:.4f} m (call ~/reset '
                                'first to identify it again)')
            return response
        self.length_prior_taken = False
        sign = -1.0 if self.p['auto_init.direction'] == 'coil' else 1.0
        try:
            self.auto = auto = AutoInit(
                velocity=sign * self.p['auto_init.velocity'], start_time=self.now(),
                start_angle=None, future=Future(),
                restarts=self.estimator.counters.get('init_restarts', 0), waiting=True)
            self.command_timer = self.create_timer(self.p['auto_init.command_period'],
                                                   self.guarded(self.auto_init_tick))
            self.auto_init_tick()
            success, message = await auto.future
        except Exception as exc:  # noqa: BLE001 - every call is answered
            self.internal_error(exc)
            success, message = False, f'internal error: {type(exc).__name__}: {exc}'
        response.success = success
        response.message = message
        return response

    def start_commanding(self) -> None:
        """A winch driver listens: start the drum and the limits from here."""
        auto = self.auto
        auto.waiting = False
        auto.start_time = self.now()
        auto.start_angle = self.pipeline.last_angle
        auto.angles.clear()
        auto.last_used = None
        auto.joints_at_start = self.pipeline.counters['joint_states']
        auto.refused_at_start = self.refused()
        self.get_logger().info(f'auto-init: driving the drum at {auto.velocity} rad/s')
        self.command(auto.velocity)

    def command(self, velocity: float) -> None:
        if self.command_array:
            data = [0.0] * self.p['auto_init.command_size']
            data[self.p['auto_init.command_index']] = float(velocity)
            self.command_pub.publish(Float64MultiArray(data=data))
        else:
            self.command_pub.publish(Float64(data=float(velocity)))

    def on_drive_fault(self, msg: String) -> None:
        self.drive_fault = msg.data
        if msg.data and self.auto is not None:
            self.finish_auto_init(False, f'drive fault: {msg.data}')

    def travel(self) -> float:
        auto = self.auto
        if auto is None or auto.start_angle is None or self.pipeline.last_angle is None:
            return 0.0
        return abs(self.pipeline.last_angle - auto.start_angle) * self.config.drum.radius

    def auto_init_tick(self) -> None:
        """Timer: keep commanding while running, and check limits when no sample comes."""
        auto = self.auto
        if auto is None:
            return
        if self.drive_fault:
            self.finish_auto_init(False, f'drive fault: {self.drive_fault}')
            return
        if auto.waiting:
            if self.command_pub.get_subscription_count() > 0:
                self.start_commanding()
            elif self.now() - auto.start_time > self.p['auto_init.match_timeout']:
                self.finish_auto_init(False, 'no winch driver: nothing subscribes '
                                      f'{self.command_pub.topic_name} after '
                                      f'{self.p["auto_init.match_timeout"]} s')
            return
        self.check_auto_init()
        if self.auto is not None:
            self.command(self.auto.velocity)

    def check_auto_init(self) -> None:
        auto = self.auto
        if auto is None or auto.waiting:
            return
        if auto.start_angle is None:
            auto.start_angle = self.pipeline.last_angle
        known = self.known_length()
        travel = self.travel()
        elapsed = self.now() - auto.start_time
        if known is not None:
            sigma = self.estimator.sigma or 0.0
            self.finish_auto_init(True, f'identified: length {known:.4f} m (sigma '
                                  f'{sigma * 1000:.1f} mm) after {travel:.3f} m of travel in '
                                  f'{elapsed:.1f} s')
            return
        restarts = self.estimator.counters.get('init_restarts', 0) - auto.restarts
        why = (f'; identification restarted {restarts} times (no length fitted the colours '
               'seen: check the sensors and the configuration)' if restarts else '')
        if travel > self.p['auto_init.max_travel']:
            self.finish_auto_init(False, f'travel limit: {travel:.3f} m moved (auto_init.'
                                  f'max_travel {self.p["auto_init.max_travel"]} m) without '
                                  'identifying the length' + why)
            return
        if elapsed > self.p['auto_init.timeout']:
            self.finish_auto_init(False, f'time limit: {elapsed:.1f} s (auto_init.timeout '
                                  f'{self.p["auto_init.timeout"]} s) without identifying the '
                                  f'length, {travel:.3f} m moved' + why)
            return
        window = self.p['auto_init.stall_timeout']
        now = self.now()
        if elapsed > window and (self.last_encoder_time is None
                                 or now - self.last_encoder_time > window):
            self.finish_auto_init(False, f'stall: no joint_states for {window} s while '
                                  'commanding the drum')
            return
        # Samples that arrive but are all refused (stale, far stamps) show nothing of the
        # drum: it must not turn blind until auto_init.timeout. Only with refusals, so that
        # samples held by the stamp ordering (a burst after a busy moment) do not count.
        if elapsed > 2 * window and self.refused() > auto.refused_at_start and (
                auto.last_used is None or now - auto.last_used > 2 * window):
            arrived = self.pipeline.counters['joint_states'] - auto.joints_at_start
            self.finish_auto_init(False, f'stall: no joint_states used for {2 * window:g} s '
                                  f'while commanding the drum ({arrived} arrived, none used: '
                                  f'last bad input: {self.pipeline.last_reason or "none"})')
            return
        # The drum's motion over the last `window` s of its own samples (their stamps), so a
        # busy receiver that reads them late does not see a stall.
        angles = auto.angles
        while len(angles) > 1 and angles[1][0] <= angles[-1][0] - window:
            angles.popleft()
        if len(angles) > 1 and angles[0][0] <= angles[-1][0] - window:
            span = angles[-1][0] - angles[0][0]
            moved = abs(angles[-1][1] - angles[0][1])
            if moved < 0.2 * abs(auto.velocity) * span:
                # A receiver far behind its inputs reads samples from before the command:
                # still a stop (the drum cannot be supervised), but say why.
                lag = now - angles[-1][0]
                why = (f' (the newest joint_states is stamped {lag:.1f} s before the node '
                       'clock: the inputs lag, e.g. an overloaded receiver)'
                       if lag > window else '')
                self.finish_auto_init(False, f'stall: drum moved {moved:.3f} rad in '
                                      f'{span:.2f} s while commanded {auto.velocity} rad/s'
                                      + why)

    def refused(self) -> int:
        """Inputs refused as bad input so far (every stream)."""
        c = self.pipeline.counters
        return (c['bad_joint_states'] + c['bad_color_readings'] + c['stamp_backwards']
                + c['stamp_late'] + c['stamp_far'])

    def finish_auto_init(self, success: bool, message: str) -> None:
        """The one exit of auto-init: stop the drum, then answer."""
        auto, self.auto = self.auto, None
        self.command(0.0)
        if self.command_timer is not None:
            self.destroy_timer(self.command_timer)
            self.command_timer = None
        if auto is None:
            return
        # One severity per call site: rclpy refuses a second one at the same site.
        if success:
            self.get_logger().info(f'auto-init: {message}')
        else:
            self.get_logger().error(f'auto-init: {message}')
        if not auto.future.done():
            auto.future.set_result((success, message))
