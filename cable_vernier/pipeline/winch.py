"""One winch's message pipeline without rclpy: messages -> StampOrder -> LengthEstimator.

The live estimator node and offline bag replay both use this class, so a replayed bag feeds
the estimator the same inputs in the same order (``core.input_order.StampOrder``) and gives
the lengths the node published. Messages may be rclpy's or rosbags' (same field names).
"""
from __future__ import annotations

from typing import Any

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.estimator import (EstimatorParams, LengthEstimator, LengthSample,
                                          VernierEvent)
from cable_vernier.core.input_order import COLOURS, ENCODER, StampOrder
from cable_vernier.pipeline.conversions import image_to_readings, joint_state_to_angle
from cable_vernier.pipeline.diagnostics import ERROR, OK, WARN
from cable_vernier.pipeline.strain_prior import StrainPriorGate

# s: an input stamped further than this from the receiver's clock is refused (node default)
DEFAULT_STAMP_TOLERANCE = 5.0
DEFAULT_MAX_SKEW = 0.1   # s, StampOrder: a stream lagging more no longer holds the other
# Per stream: its message counter and its bad-input counter (also the topic in reasons).
_STREAM_COUNTERS = {ENCODER: ('joint_states', 'bad_joint_states'),
                    COLOURS: ('color_readings', 'bad_color_readings')}
# One row of vernier_events per matched event; accepted is 1.0 or 0.0; theta, nominal,
# span, layer (VernierEvent) are for cdpr_monitor's stiffness refinement.
EVENT_FIELDS = ('stamp', 'sensor', 'mark', 'colour', 'rho', 'residual', 'accepted',
                'theta', 'nominal', 'span', 'layer')


def event_rows(events: list[VernierEvent]) -> list[float]:
    """The data of a vernier_events message: one row of EVENT_FIELDS per event."""
    data: list[float] = []
    for e in events:
        data += [float(e.stamp), float(e.sensor), float(e.mark), float(e.colour),
                 float(e.rho), float(e.residual), 1.0 if e.accepted else 0.0,
                 float(e.theta), float(e.nominal), float(e.span), float(e.layer)]
    return data


class Output:
    """What one input released: lengths (each with the header of its joint_states message)
    and the matched sensor events."""

    __slots__ = ('lengths', 'events')

    def __init__(self, lengths: list[tuple[LengthSample, Any]] | None = None,
                 events: list[VernierEvent] | None = None) -> None:
        # a plain slotted class: one is made per input message (replay runs at kHz rates)
        self.lengths = [] if lengths is None else lengths
        self.events = [] if events is None else events

    def extend(self, other: 'Output') -> None:
        self.lengths += other.lengths
        self.events += other.events

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Output):
            return NotImplemented
        return list(self.lengths) == list(other.lengths) and \
            list(self.events) == list(other.events)

    def __repr__(self) -> str:
        return f'Output(lengths={list(self.lengths)!r}, events={list(self.events)!r})'


class _Nothing(Output):
    """What most inputs release: one shared, read-only empty Output (an ``extend`` of it or
    any assignment raises, instead of changing every later result)."""

    __slots__ = ()
    lengths = ()  # type: ignore[assignment]
    events = ()  # type: ignore[assignment]

    def __init__(self) -> None:
        pass


NOTHING = _Nothing()


class WinchPipeline:
    """joint_states + color_readings messages of one winch -> lengths and events."""

    def __init__(self, config: WinchConfig, drum_joint: str = 'drum',
                 params: EstimatorParams | None = None, max_skew: float = DEFAULT_MAX_SKEW,
                 stamp_tolerance: float = 0.0) -> None:
        self.config = config
        self.drum_joint = drum_joint
        self.estimator = LengthEstimator(config, params)
        self.order = StampOrder(max_skew)
        # Inputs stamped further than this from the receiver's clock are refused (0: no check):
        # one sample stamped a day ahead would otherwise become the reference every correct
        # input after it is rejected against.
        self.stamp_tolerance = stamp_tolerance
        self.counters = {'joint_states': 0, 'color_readings': 0, 'bad_joint_states': 0,
                         'bad_color_readings': 0, 'stamp_backwards': 0, 'stamp_late': 0,
                         'stamp_far': 0, 'joint_states_used': 0, 'clock_jumps': 0}
        self.last_reason = ''
        self.last_angle: float | None = None      # latest angle given to the estimator
        self.last_stamp: float | None = None
        # strain_prior, given by stamp (live and in replay alike: pipeline.strain_prior)
        self.strain_gate = StrainPriorGate(self.estimator, self.counters)

    def bad(self, counter: str, reason: str) -> Output:
        self.counters[counter] += 1
        self.last_reason = reason
        return Output()

    def on_joint_state(self, msg: Any, now: float | None = None) -> Output:
        """One joint_states message; ``now`` is the receiver's clock (s) for the stamp check
        (the node's clock live, the bag's receive time in replay; None: no check)."""
        result = joint_state_to_angle(msg, self.drum_joint)
        return self.on_angle(result, None if isinstance(result, str) else msg.header, now)

    def on_color_readings(self, msg: Any, now: float | None = None) -> Output:
        return self.on_readings(image_to_readings(msg, self.config.mast.sensors), now)

    def on_angle(self, result: tuple[float, float] | str, header: Any,
                 now: float | None = None) -> Output:
        """A joint_states message converted (``joint_state_to_angle``'s result; replay
        converts many at once); ``header`` is passed to its lengths."""
        return self.on_converted(ENCODER, result, header, now)

    def on_readings(self, result: tuple[float, Any] | str, now: float | None = None) -> Output:
        """A color_readings message converted (``image_to_readings``'s result)."""
        return self.on_converted(COLOURS, result, None, now)

    def on_converted(self, stream: int, result: tuple[float, Any] | str, extra: Any,
                     now: float | None = None) -> Output:
        """One converted message of ``stream`` (ENCODER: joint_states, ``extra`` its header;
        COLOURS: color_readings): counted, its stamp checked against ``now``, then into
        the stamp order; what that releases goes to the estimator."""
        topic, bad = _STREAM_COUNTERS[stream]
        counters = self.counters
        counters[topic] += 1
        if isinstance(result, str):
            return self.bad(bad, result)
        stamp, value = result
        tolerance = self.stamp_tolerance
        if now is not None and tolerance > 0.0 and abs(stamp - now) > tolerance:
            return self.bad('stamp_far', f'{topic} stamp {stamp:.6f} s is {stamp - now:+.3f} s '
                            f'from the clock (stamp_tolerance {tolerance:g} s)')
        released, rejected = self.order.push(stream, stamp, value, extra)
        if rejected is None:
            return self.run(released)
        if rejected == 'backwards':
            return self.bad('stamp_backwards', f'{topic} stamp {stamp:.6f} s goes backwards')
        return self.bad('stamp_late', f'{topic} stamp {stamp:.6f} s arrived after newer '
                        'inputs of the other stream were processed')

    def flush(self) -> Output:
        """Process everything held back (a stream went silent, or the end of a bag)."""
        return self.run(self.order.flush())

    def run(self, items) -> Output:
        """The released inputs through the estimator, in order."""
        if not items:
            return NOTHING
        est = self.estimator
        lengths: list[tuple[LengthSample, Any]] = []
        events: list[VernierEvent] = []
        used = 0
        gate = self.strain_gate
        for stamp, stream, _, value, extra in items:
            if gate.due < stamp:
                gate.release(stamp)
            if stream == ENCODER:
                sample = est.on_encoder(stamp, value)
                used += 1
                self.last_angle = value
                self.last_stamp = stamp
                if sample is not None:
                    lengths.append((sample, extra))
            else:
                est.on_colours(stamp, value)
            if est.new_events:
                events += est.pop_events()
        if used:
            self.counters['joint_states_used'] += used
        if lengths or events:
            return Output(lengths, events)
        return NOTHING

    def reset(self) -> None:
        self.estimator.reset()
        self.order.reset()

    def clock_jumped_back(self) -> None:
        """The receiver's clock went back (a bag played in a loop, a simulator restarted under
        use_sim_time): the inputs before and after belong to different runs, so the stamp
        ordering restarts and the length is forgotten (a new identification confirms it)."""
        self.counters['clock_jumps'] += 1
        self.last_angle = None
        self.last_stamp = None
        self.strain_gate.clear()
        self.reset()

    def diagnostic(self, counters: dict[str, int] | None = None
                   ) -> tuple[int, str, dict[str, Any]]:
        """Level (diagnostic_msgs/DiagnosticStatus: 0 OK, 1 WARN, 2 ERROR), message and values
        of this winch's status: OK when tracking, WARN while initializing or with a failed
        sensor, ERROR when lost. The node and bag replay both report this."""
        est = self.estimator
        state = str(getattr(est.state, 'value', est.state))
        health = list(est.sensor_health())
        failed = [i + 1 for i, h in enumerate(health) if h != 'ok']
        length, sigma = est.length, est.sigma
        if state == 'lost':
            level, message = ERROR, 'lost: length no longer trusted'
        elif state == 'tracking':
            level = OK
            message = 'tracking: ' + ('waiting for the first encoder sample' if length is None
                                      else f'{length:.4f} m')
            if sigma is not None:
                message += f' ± {sigma * 1000:.1f} mm'
        elif state == 'initializing':
            level, message = WARN, f'initializing: {est.hypotheses_alive} hypotheses alive'
        else:
            level, message = WARN, 'uninitialized: length unknown'
        if failed:
            level = max(level, WARN)
            message += '; failed sensor ' + ', '.join(f'{k} ({health[k - 1]})' for k in failed)
        status = est.status()
        for warning in ('calibration_warning', 'sparse_warning'):
            if status.get(warning):
                level = max(level, WARN)
                message += '; ' + str(status[warning])
        values: dict[str, Any] = {'state': state, 'length': length, 'sigma': sigma,
                                  'radius': est.radius, 'hypotheses_alive': est.hypotheses_alive,
                                  'strain': est.strain}
        for k, h in enumerate(health, start=1):
            values[f'sensor_{k}'] = h
        values.update(self.counters if counters is None else counters)
        values['last_bad_input'] = self.last_reason
        for key, value in est.counters.items():
            values[f'estimator.{key}'] = value
        for key, value in status.items():
            values.setdefault(f'estimator.{key}', value)
        return level, message, values
