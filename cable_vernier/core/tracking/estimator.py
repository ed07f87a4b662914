"""LengthEstimator: one winch's cable length, the state machine composing the parts.

    uninitialized -> initializing -> tracking -> lost (-> initializing again)

Every transition is logged with its reason (``transitions``). Initializing: the encoder
odometry (travel = (theta - theta_0) r_odo, fed every 2 mm, only up to the colour stream's
time) and the events go to an identification filter (``core.initialization``); its length
is snapped to the event's table length and brought to now. Tracking: two length tracks
(``kalman``), strain fixed at 0 and estimated; each event is matched to the nearest table
event of its colour (``mark_index``) and gated,

    |y| <= gate = min(gate_max_fraction dc, max(gate_min, gate_sigmas sqrt(S))),

the event log-likelihoods (forgotten by score_memory per event) choose the track giving the
length: the strain model once it wins by strain_switch nats, the plain one again within
1 nat. ``lost_after`` rejections in a row from 2 sensors lose the length. An identified
length is published once confirmed (``evidence``). Identification glue: ``identify``; gates:
``gating``; model choice and rejections: ``choices``; layers: ``layers``; sensor health:
``health``; colour pulses: ``pulses``; parameters: ``params``; read-outs (length, sigma,
status): ``readout``.
"""
from __future__ import annotations

from collections import deque
from dataclasses import replace
import logging
import math
from typing import Any

from cable_vernier.core.colors import ColourClassifier
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.events import EventTable
from cable_vernier.core.tracking.calibration import Calibration
from cable_vernier.core.tracking.choices import Choices
from cable_vernier.core.tracking.evidence import Evidence
from cable_vernier.core.tracking.feed import feed
from cable_vernier.core.tracking.gating import Gate, GeometryDoubt
from cable_vernier.core.tracking.health import SensorHealth
from cable_vernier.core.tracking.identify import Identification
from cable_vernier.core.tracking.init_events import refit
from cable_vernier.core.tracking.kalman import LengthTrack
from cable_vernier.core.tracking.layers import LayerModel
from cable_vernier.core.tracking.mark_index import MarkIndex
from cable_vernier.core.tracking.params import EstimatorParams
from cable_vernier.core.tracking.outputs import (EstimatorState, FeedResult, LengthSample,
                                                 VernierEvent)
from cable_vernier.core.tracking.readout import Readout
from cable_vernier.core.tracking.strain_prior import StrainPrior
from cable_vernier.core.tracking.pulses import (angle_at, classify, PulseDetector, PulseEnd,
                                                Stuck)

LOG = logging.getLogger(__name__)
# tuple.__new__: a LengthSample without the named tuple's Python-level __new__ (per sample)
_new_sample = tuple.__new__
_isfinite = math.isfinite
_UNINITIALIZED = EstimatorState.UNINITIALIZED
# s: colour readings further apart than this are checked for a drum that turned too far in
# between to see marks (at 1 kHz and 500 Hz they are not: the check costs a lookup)
SPARSE_CHECK_GAP = 0.0025


class LengthEstimator(Readout, Choices):
    """One winch's cable length from the drum angle and the colour sensors (what can be
    read of it: ``readout.Readout``)."""

    # the identification glue (a subclass may record or falsify its filters)
    identification_type: type[Identification] = Identification

    def __init__(self, config: WinchConfig, params: EstimatorParams | None = None) -> None:
        self.config = config
        self.params = p = params if params is not None else EstimatorParams()
        self.sensors = config.mast.sensors
        self.marks = config.cable.marks
        self.dc = float(config.cable.mark_spacing)
        self.h = float(config.mast.height)
        self.mark_width = float(config.cable.mark_width)
        self.nominal_radius = config.drum.radius
        self.cable_diameter = config.drum.cable_diameter
        self.path_length = p.path_length if p.path_length is not None else self.h
        self.index = MarkIndex(config, EventTable.from_config(config))
        self.evidence = Evidence(self.index, len(config.palette), p.misread, p.confirm_events,
                                 p.shift_alarm, p.shift_confirm)
        self.rho_min = self.index.rho_min
        self.rho_max = self.index.rho_max
        self.classifier = ColourClassifier(config.palette, self.sensors, p.background,
                                           p.colour_enter, p.colour_leave)
        self.layers = LayerModel(config.drum, p.coiled_at_zero, self.path_length,
                                 p.boundary_sigma, p.radius_sigma_rel, p.blend_min,
                                 p.event_sigma, p.layer_pitch_sigma_rel, p.turns_sigma,
                                 p.turns_sigma_nested)
        # read per input (params is frozen)
        self._max_velocity = p.max_velocity
        self._jump_tolerance = p.jump_tolerance
        self._colour_latency = p.colour_latency
        self.transitions: list[tuple[float, str, str, str]] = []
        self.counters: dict[str, int] = {}
        # coiled_at_zero given but contradicted by the events (kept across resets)
        self.pulses = PulseDetector(self.sensors, self.mark_width, self.nominal_radius,
                                    config.drum.counts_per_rev, p.glint_time,
                                    4.0 * math.sqrt(6.0) * p.event_sigma)
        self.geometry_dropped = False
        self.identify = self.identification_type(config, p, self.index, self.layers)
        self.gate = Gate(p, self.index, self.layers)
        self.doubt = GeometryDoubt()
        # learned once, kept across resets (a property of the mast and the cable)
        self.calibration = Calibration(self.sensors, self.marks, p.sensor_offset_sigma,
                                       p.mark_error_sigma, p.event_sigma, p.calibration_travel,
                                       [self.index.lever(m) for m in range(1, self.marks + 1)],
                                       (p.sensor_offset_check, p.mark_error_check),
                                       p.calibration_alarm, self.h - config.mast.sensor_spacing
                                       * (self.sensors + 1) / 2.0)
        self.strain_prior = StrainPrior(self.path_length, nominal=p.strain_nominal,
                                        nominal_sigma=p.strain_nominal_sigma)
        self.reset()

    # Public API --------------------------------------------------------------------------
    def reset(self) -> None:
        p = self.params
        self.state = EstimatorState.UNINITIALIZED
        self.counters = {k: 0 for k in (
            'encoder_samples', 'colour_readings', 'events_used', 'events_rejected',
            'events_during_init', 'pulses_discarded', 'bad_input', 'colour_too_old',
            'colour_dropped', 'encoder_jumps', 'lost', 'init_restarts', 'layer_changes',
            'sensor_failures', 'model_switches', 'colour_flicker', 'pulses_sparse')}
        self.sparse_warning = ''      # set by a 'sparse' pulse, cleared by the next event
        self._times: deque[float] = deque(maxlen=p.encoder_buffer)
        self._angles: deque[float] = deque(maxlen=p.encoder_buffer)
        self._pending: deque[tuple[float, Any]] = deque()
        self._last_colour_stamp = -math.inf
        self.pulses.reset()
        self.new_events: list[VernierEvent] = []   # since the last pop_events (read only)
        self.classifier.reset()
        self.layers.reset()
        # What the tracking filters use: the radius walks faster without layer geometry.
        self._kf = (p if self.layers.bounds
                    else replace(p, radius_noise=max(p.radius_noise, p.radius_noise_no_layers)))
        self.health = SensorHealth(self.sensors, self.index, p.health_margin, p.dead_after,
                                   self.mark_width, self.counters)
        self._clear_tracking()
        self._velocity = 0.0
        self._last_reason = ''
        self._anchor_at_first_sample = False
        self.identify.reset()

    def _clear_tracking(self) -> None:
        self.strain_prior.restart()
        self._tracking = False        # the tracking filters run (confirming or tracking)
        self.evidence.clear()
        self._events_tracked = 0
        self._tracks = [LengthTrack('no strain', False), LengthTrack('strain', True)]
        self._active = self._tracks[0]
        self._travel = 0.0            # m of cable travelled in total while tracking
        self._accepted: deque[tuple[float, float, int]] = deque(maxlen=24)
        self.doubt.clear()
        self.health.clear_position()
        self.calibration.forget_last()

    def pop_events(self) -> list[VernierEvent]:
        out = self.new_events
        self.new_events = []
        return out

    def set_length(self, length: float, sigma: float = 0.001) -> None:
        """Manual initialization: the length now (at the latest encoder sample)."""
        if not (isinstance(length, (int, float)) and isinstance(sigma, (int, float))
                and math.isfinite(length) and math.isfinite(sigma) and sigma > 0):
            self.counters['bad_input'] += 1
            return
        theta = self._angles[-1] if self._angles else 0.0
        t = self._times[-1] if self._times else 0.0
        self._start_tracking(float(length), float(sigma), theta, t, 'set_length')
        # Before any encoder sample the length is the one at the first sample.
        self._anchor_at_first_sample = not self._angles

    def set_strain_prior(self, stamp: float, strain: float, sigma: float) -> bool:
        """A predicted strain of the cable at ``stamp`` (``strain_prior``): the published
        length follows it between events."""
        return self.strain_prior.add(float(stamp), float(strain), float(sigma))

    def set_prior(self, length: float, sigma: float, angle: float) -> None:
        """Warm start: the length was ``length`` +- ``sigma`` at drum angle ``angle``."""
        if not all(isinstance(v, (int, float)) and math.isfinite(v)
                   for v in (length, sigma, angle)) or not sigma > 0:
            self.counters['bad_input'] += 1
            return
        if sigma <= self.params.prior_track_sigma:
            t = self._times[-1] if self._times else 0.0
            r, _ = self.layers.prior(self.layers.layer_of(length))
            theta = self._angles[-1] if self._angles else angle
            # Tracked from the prior but published only once events fit it: a state file
            # goes stale when the drum turned while the node was down (0.3 m off was
            # published for seconds before the length was lost).
            self._start_tracking(length + r * (theta - angle), sigma, theta, t, 'prior',
                                 confirm=True, settle_strain=False)
            return
        self.identify.prior = (length, sigma, angle)
        if self._angles:
            self._start_filter(self._times[-1], 'prior given')

    # Transitions -------------------------------------------------------------------------
    def _transition(self, new: EstimatorState, reason: str, stamp: float) -> None:
        old = self.state
        self.state = new
        self._last_reason = reason
        self.transitions.append((stamp, old.value, new.value, reason))
        if len(self.transitions) > 1000:
            del self.transitions[:500]
        LOG.info('estimator %s -> %s at t=%.3f: %s', old.value, new.value, stamp, reason)

    def _start_filter(self, stamp: float, reason: str) -> None:
        self._new_filter()
        self._transition(EstimatorState.INITIALIZING, reason, stamp)

    def _new_filter(self) -> None:
        self.identify.start(self._theta_now())
        self._init_events = deque(maxlen=max(1, self.params.init_refit_events))

    def _start_tracking(self, length: float, sigma: float, theta: float, stamp: float,
                        reason: str, lever: float = 0.0, confirm: bool = False,
                        settle_strain: bool = True) -> None:
        p = self.params
        self._clear_tracking()
        self._tracking = True
        layer = self.layers.layer_of(length)
        r, var_r = self.layers.prior(layer)
        for track in self._tracks:
            track.start(length, sigma * sigma, theta, stamp, r, var_r, p.strain_sigma ** 2,
                        0.0, layer, lever)
            self.layers.track_bounds(track, self._theta_now())
            track.pos = sum(1 for b in track.bounds if length < b)
            here, _, _ = track.steps[track.pos]
            if here < 0:
                track.set_radius(*self.layers.step_radius(track.pos, track))
        if self.strain_prior.active:
            self.strain_prior.seed(self._tracks, stamp, lever)
        self.identify.stop()
        self.health.place(length, self._active.e)
        if confirm and p.confirm_events > 0:
            # Identified: published once the next events fit it (a wrong identification, or
            # a strain that moved every event, shows there, not in the published length).
            self.evidence.start(reason, settle_strain)
            LOG.info('length identified at t=%.3f (%s): confirming', stamp, reason)
            return
        self._transition(EstimatorState.TRACKING, reason, stamp)

    def _unconfirmed(self, reason: str, stamp: float) -> None:
        """The identified length did not survive its confirmation: identify again."""
        self.counters['init_restarts'] += 1
        self._clear_tracking()
        self._new_filter()
        self._transition(EstimatorState.INITIALIZING, f'identification not confirmed: {reason}',
                         stamp)

    def _lose(self, reason: str, stamp: float) -> None:
        self.counters['lost'] += 1
        self.identify.last_length = self.length
        self._clear_tracking()
        self._new_filter()
        self._transition(EstimatorState.LOST, reason, stamp)

    # Encoder -----------------------------------------------------------------------------
    def on_encoder(self, stamp: float, angle: float) -> LengthSample | None:
        try:
            stamp = float(stamp)
            angle = float(angle)
        except (TypeError, ValueError):
            self.counters['bad_input'] += 1
            return None
        if not (_isfinite(stamp) and _isfinite(angle)):
            self.counters['bad_input'] += 1
            return None
        times = self._times
        if times:
            last_t = times[-1]
            if stamp <= last_t:
                self.counters['bad_input'] += 1
                return None
            dt = stamp - last_t
            dtheta = angle - self._angles[-1]
            if abs(dtheta) > self._max_velocity * dt + self._jump_tolerance:
                self._encoder_jump(stamp, angle, dtheta, dt)
                return None
            self._velocity = 0.8 * self._velocity + 0.2 * dtheta / dt
        else:
            dtheta = 0.0
        times.append(stamp)
        self._angles.append(angle)
        self.counters['encoder_samples'] += 1
        if self._anchor_at_first_sample:
            self._anchor_at_first_sample = False
            for track in self._tracks:
                track.theta_a = angle
                track.t_a = stamp
        if self.state is _UNINITIALIZED:
            self._start_filter(stamp, 'first encoder sample')
        tracking = self._tracking
        if tracking:
            self._travel += abs(dtheta) * self._active.r
            if self.layers.bounds:
                for track in self._tracks:
                    bounds = track.bounds
                    pos = track.pos
                    rho = track.predict(angle)
                    if ((pos < len(bounds) and rho < bounds[pos])
                            or (pos > 0 and rho > bounds[pos - 1])):
                        self._cross_layers(track, angle)
        pending = self._pending
        if pending:
            while pending and pending[0][0] <= stamp:
                t, ids = pending.popleft()
                self._colour_at(t, ids)
            tracking = self._tracking
        if tracking and not self.evidence.left:
            track = self._active
            rho = track.predict(angle)
            if self.strain_prior.active:
                rho += self.strain_prior.stretch(stamp, rho)
            health = self.health
            if not health.lo <= rho <= health.hi:
                health.check(rho, track.e, self._travel)
            return _new_sample(LengthSample, (stamp, rho, track.r * self._velocity,
                                              self._sigma_at(angle)))
        if self.identify.filter is not None and not self.pulses.on:
            # Odometry only up to the colour stream's time and never inside a pulse, so an
            # event (a pulse centre, in the past) never goes back on the filter's travel.
            latest = angle
            if self._last_colour_stamp < stamp:
                angle = angle_at(self._times, self._angles, self._last_colour_stamp)
                if angle is None:
                    return None
            self.identify.odometry(angle, latest)
        return None

    def _encoder_jump(self, stamp: float, angle: float, dtheta: float, dt: float) -> None:
        self.counters['encoder_jumps'] += 1
        # Angles before the jump are not comparable with those after it.
        self._times.clear()
        self._angles.clear()
        self._times.append(stamp)
        self._angles.append(angle)
        self._pending.clear()
        self.pulses.reset()
        if self._tracking and not self.evidence.left:
            self._lose(f'encoder jump of {dtheta:.3f} rad in {dt:.4f} s', stamp)
        elif self._tracking:
            self._unconfirmed('encoder jump while confirming', stamp)
        elif self.state != EstimatorState.UNINITIALIZED:
            # Odometry since the filter started is meaningless now: start it again.
            self.counters['init_restarts'] += 1
            self._new_filter()
            self._transition(self.state, 'encoder jump: identification restarted', stamp)

    def _cross_layers(self, track: LengthTrack, angle: float) -> None:
        """Step the radius when the length crosses thresholds of layer changes."""
        active = track is self._active
        changes = self.layers.check_crossing(track, angle, self._times[-1], self._travel,
                                             self._kf, active and not self.evidence.left)
        if active:
            self.counters['layer_changes'] += changes

    def _theta_now(self) -> float | None:
        return self._angles[-1] if self._angles else None

    # Sensor health -----------------------------------------------------------------------
    # Colour readings ---------------------------------------------------------------------
    def on_colours(self, stamp: float, readings: Any) -> None:
        try:
            stamp = float(stamp) - self._colour_latency
        except (TypeError, ValueError):
            self.counters['bad_input'] += 1
            return
        if not _isfinite(stamp) or stamp <= self._last_colour_stamp:
            self.counters['bad_input'] += 1
            return
        ids, bad = classify(self.classifier, self.sensors, readings)
        if bad:
            self.counters['bad_input'] += bad
        if ids is None:
            self.counters['bad_input'] += 1
            return
        self._last_colour_stamp = stamp
        self.counters['colour_readings'] += 1
        times = self._times
        if times and stamp <= times[-1]:
            self._colour_at(stamp, ids)
            return
        if len(self._pending) >= self.params.colour_buffer:
            self._pending.popleft()
            self.counters['colour_dropped'] += 1
        self._pending.append((stamp, ids))

    def _colour_at(self, t: float, ids: list[int]) -> None:
        pulses = self.pulses
        if t - pulses.t_prev > SPARSE_CHECK_GAP and self._tracking:
            self._check_sparse(t, pulses.t_prev)
        if not pulses.on and not any(ids):
            pulses.t_prev = t         # the common case: no mark anywhere, nothing open
            return
        theta = angle_at(self._times, self._angles, t)
        if theta is None:
            self.counters['colour_too_old'] += 1
            return
        radius = self._r if self._tracking else self.identify.radius
        max_angle = (self.params.stuck_travel + self.mark_width) / radius
        for found in pulses.reading(t, theta, ids, max_angle, self._times, self._angles):
            if isinstance(found, Stuck):
                self.health.set(found.k, 'stuck', found.reason)
            else:
                self._end_pulse(found)
        self.counters['colour_flicker'] = pulses.flicker

    def _check_sparse(self, t: float, t_prev: float) -> None:
        """Readings far apart (a low rate, a stall): if the drum turned more in between than a
        pulse's edge may fall between readings, no sensor can have seen the marks passed."""
        times, angles = self._times, self._angles
        now = angle_at(times, angles, t)
        before = angle_at(times, angles, t_prev)
        if now is not None and (before is None or
                                abs(now - before) > self.pulses.max_edge_angle):
            self.health.unobserved(self._travel)

    def _end_pulse(self, end: PulseEnd) -> None:
        k = end.k
        if end.void != 'stuck':
            # The sensor sees marks: an event discarded below (no motion, a reversal inside
            # the mark) is not a missed one.
            self.health.saw_mark(k, self._travel)
        if end.void:
            self.counters['pulses_discarded'] += 1
            if end.void == 'sparse':
                self.counters['pulses_sparse'] += 1
                limit = self.pulses.max_edge_angle * self.nominal_radius * 1000.0
                self.sparse_warning = (
                    'colour readings too sparse for the drum speed: marks give no events (an '
                    f'edge fell more than {limit:.1f} mm of cable between two readings); '
                    'lower the speed or raise the colour rate')
            return
        self.sparse_warning = ''
        self._on_event(end.stamp, k + 1, end.colour, end.theta)

    # Events ------------------------------------------------------------------------------
    def _on_event(self, t: float, sensor: int, colour: int, theta: float) -> None:
        state = self.state
        if self._tracking:
            self._track_event(t, sensor, colour, theta)
            return
        identify = self.identify
        if identify.filter is None:
            return
        self.counters['events_during_init'] += 1
        identified, failed = identify.event(sensor, colour, theta)
        self._init_events.append((t, sensor, colour, theta))
        if state == EstimatorState.LOST:
            self._transition(EstimatorState.INITIALIZING, 'first event after loss', t)
        self.new_events.append(VernierEvent(t, sensor, 0, colour, math.nan, math.nan, False,
                                            'initializing'))
        if identified:
            found = identify.identified(sensor, colour, theta, self._angles[-1])
            if found is not None:
                length, sigma, lever = found
                self._start_tracking(length, sigma, self._angles[-1], self._times[-1],
                                     f'identified after {self.counters["events_during_init"]} '
                                     'events', lever, confirm=True)
                if self.params.init_refit_events:      # (init_events.py)
                    refit(self._tracks, self._init_events, self.gate, theta, self._angles[-1],
                          self._times[-1], self._kf, self.strain_prior.seeded)
        elif failed:
            self.counters['init_restarts'] += 1
            self._new_filter()
            self._transition(EstimatorState.INITIALIZING,
                             'identification failed (no consistent hypothesis): restarted', t)

    def _track_event(self, t: float, sensor: int, colour: int, theta: float) -> None:
        """An event while tracking: gated by both tracks (``gating``), then used or
        rejected by the active one."""
        k = sensor - 1
        if self.strain_prior.active:
            self.strain_prior.fold(self._tracks, t)
        self.health.saw_mark(k, self._travel)
        candidates = self.index.by_key.get((sensor, colour))
        if not candidates:
            self._reject(t, sensor, 0, colour, math.nan, math.nan, 'no such event')
            return
        rhos, marks = candidates
        healthy = self.health.ok(k)
        if healthy and self._shift_evidence(sensor, colour, theta, t):
            return
        calibration = self.calibration
        kf = self._kf
        nominal = rhos
        if calibration.enabled:
            # The events where the learned offsets put them; what is left unknown widens
            # their noise once the length is published (``calibration``: confirming).
            rhos = calibration.corrected(sensor, rhos, marks)
            if not self.evidence.left:
                near, _ = self.index.nearest(rhos, marks, self._active.e,
                                             self._active.predict(theta))
                kf = calibration.noise(kf, marks[near], sensor)
        gated = self.gate.gate_tracks(self._tracks, self._active, sensor, theta, t, rhos,
                                      marks, self._travel, kf, healthy, self._theta_now())
        results = gated.results
        self.counters['layer_changes'] += gated.layer_changes
        if self.layers.jumps:
            self.layers.register_jump(self._active)
        wrong = self.doubt.observe(gated, sensor, self._travel)
        if wrong is not None and not self.layers.refit_far(
                self._active, self._tracks, theta, results[self._active.name][2], t,
                self._travel, self._kf, self._theta_now()):
            # No drum of the configured kind fits: go on as without geometry.
            self._drop_layer_geometry(wrong, t)
        if self.strain_prior.seeded and not self.evidence.left:
            # The robot predicts the strain: its e L on the events is known, not to be
            # inferred from them (a static strain looks to the plain model like a length).
            if self._active is not self._tracks[1]:
                self._switch(self._tracks[1], t, 'strain predicted by the robot')
        else:
            self._select_track(t)
        best, L, res, gate, ok = results[self._active.name]
        mark = marks[best]
        rho_event = rhos[best] + self._active.e * L
        if not ok:
            self._reject(t, sensor, mark, colour, rho_event, res,
                         f'outside the gate ({res:+.4f} m, gate {gate:.4f} m)')
            return
        if not healthy:
            self.health.set(k, 'ok', 'consistent event')
        self.counters['events_used'] += 1
        self.new_events.append(VernierEvent(
            t, sensor, mark, colour, rho_event, res, True, 'used', theta, nominal[best],
            self.path_length + nominal[best] - L, self._active.steps[self._active.pos][0]))
        self._events_tracked += 1
        evidence = self.evidence
        if evidence.left and evidence.fitted() and not self._strain_unsettled(theta, t):
            self._transition(EstimatorState.TRACKING, f'{evidence.reason}, confirmed by '
                             f'{self.params.confirm_events} events', t)
            if self.strain_prior.seeded and self._active is not self._tracks[1]:
                # (seeded while confirming: the first published length is the strain one's)
                self._switch(self._tracks[1], t, 'strain predicted by the robot')
            # Expected events count from here: those passed while confirming were not
            # checked (counted all at once, a long confirmation made healthy sensors dead).
            self.health.place(self._active.predict(theta), self._active.e)
        active = self._active
        here, _, _ = active.steps[active.pos]
        # The event's own length, not the filtered one: just past a change the filter still
        # lags on the old radius, and the sides' lines then met 0.14 m (3 sigma) off.
        self._accepted.append((theta, rho_event, here))
        if here >= 0 and not self.evidence.left:
            # Not from an unconfirmed identification: a wrong one (or a strained cable
            # under the strain-free model) fits its radius to the wrong events, and the
            # next identification's odometry would use it (20 % off was seen).
            self.layers.learn_radius(here, active, self._tracks, self._theta_now())
        if ((calibration.enabled or calibration.wider is not None) and healthy
                and not self.evidence.left and here >= 0):
            # (inside an uncertain layer change the radius is a blend, not the odometry's)
            c = self.counters
            calibration.observe(mark, sensor, nominal[best] + active.e * L, theta, active.r,
                                active.radius_variance, self._travel,
                                (here, active.name, c['layer_changes'], c['model_switches'],
                                 self.geometry_dropped), kf.length_noise)
        drop = self.layers.refit(active, self._accepted, self._tracks, self._theta_now())
        if drop is not None:
            self._drop_layer_geometry(drop, self._times[-1] if self._times else 0.0)
        elif self.layers.bounds:
            self._kf = self.params            # changes kept: the radius walks slowly
        self.health.limits(self._active.e)

    def _drop_layer_geometry(self, reason: str, stamp: float) -> None:
        """The layer changes predicted from ``coiled_at_zero`` do not fit the events (a wrong
        value): from now on they are learned from the events, as without drum geometry.

        Trusting them would step the radius where the cable does not change layer and miss
        the real changes: a length error growing ~3 % of the travel with a sigma that does
        not know it, until the events are rejected as outliers.
        """
        p = self.params
        LOG.warning('drum geometry does not fit the events (%s): coiled_at_zero %.3f m is '
                    'not used from now on, layer changes are learned from the events',
                    reason, p.coiled_at_zero if p.coiled_at_zero is not None else math.nan)
        self._last_reason = f'layer geometry dropped at t={stamp:.3f}: {reason}'
        self._kf = replace(p, radius_noise=max(p.radius_noise, p.radius_noise_no_layers))
        self._accepted.clear()
        self.layers.drop(self._tracks, self._theta_now())
        self.geometry_dropped = True

    # Batch input -------------------------------------------------------------------------
    def feed(self, kinds: Any, stamps: Any, refs: Any, angles: Any, rows: Any) -> FeedResult:
        """Inputs in their processing order through ``on_encoder`` / ``on_colours``
        (``tracking.feed``: a driver loop, no second implementation)."""
        return feed(self, kinds, stamps, refs, angles, rows)
