"""The estimator's choices after an event: which track gives the length, what a rejected
event does, and the whole-mark shift evidence that drops a length (a mixin of
``estimator.LengthEstimator``, no state of its own).

Model choice: ``gating.model_switches`` (the strain model once it wins by strain_switch
nats, the plain one again within 1 nat); after a rejection: ``gating.after_rejection``
(end the confirmation, hand it to the strain model, or lose the length).
"""
from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

from cable_vernier.core.tracking.gating import after_rejection, model_switches
from cable_vernier.core.tracking.kalman import LengthTrack
from cable_vernier.core.tracking.outputs import VernierEvent

if TYPE_CHECKING:   # annotations only
    from collections import deque

    from cable_vernier.core.tracking.evidence import Evidence
    from cable_vernier.core.tracking.health import SensorHealth
    from cable_vernier.core.tracking.layers import LayerModel
    from cable_vernier.core.tracking.params import EstimatorParams

LOG = logging.getLogger('cable_vernier.core.tracking.estimator')


class Choices:
    """Track choice and rejections (the state is ``LengthEstimator``'s)."""

    params: 'EstimatorParams'
    counters: dict[str, int]
    dc: float
    layers: 'LayerModel'
    evidence: 'Evidence'
    health: 'SensorHealth'
    new_events: list[VernierEvent]
    _tracks: list[LengthTrack]
    _active: LengthTrack
    _travel: float
    _events_tracked: int
    _accepted: 'deque[tuple[float, float, int]]'

    if TYPE_CHECKING:
        def _unconfirmed(self, reason: str, stamp: float) -> None: ...

        def _lose(self, reason: str, stamp: float) -> None: ...

    def _strain_unsettled(self, theta: float, t: float) -> bool:
        """Before publishing an identified length: is it still uncertain through the strain?

        Until the strain model knows the length to ``declare_sigma`` the identification
        keeps confirming (one more event each time); once it does and the two models
        disagree beyond their uncertainty, the strain is significant: the strain model gives
        the length (and is confirmed by its own events first).
        """
        p = self.params
        plain, strained = self._tracks
        verdict = self.evidence.strain_verdict(plain, strained, self._active, theta,
                                               self._travel, p.length_noise, p.declare_sigma)
        if verdict == 'strain':
            self._switch(strained, t, f'strain {strained.e:.2e} significant before the '
                         'identified length was published')
            self.evidence.start_strained()
        return verdict != 'publish'

    def _select_track(self, t: float) -> None:
        """Use the strain model only when the events show the strain is significant
        (``gating.model_switches``)."""
        plain, strained = self._tracks
        evidence = self.evidence
        for track, reason in model_switches(plain, strained, self._active, self.params,
                                            self._events_tracked,
                                            evidence.left and not evidence.settling,
                                            # a change never seen explains misfits
                                            self.layers.unresolved(self._active)):
            self._switch(track, t, reason)

    def _switch(self, track: LengthTrack, t: float, reason: str) -> None:
        LOG.info('tracking with the %s model at t=%.3f: %s', track.name, t, reason)
        self.counters['model_switches'] += 1
        self._active = track
        self.evidence.renew()
        # The lengths kept for learning layer changes came from the other model.
        self._accepted.clear()
        track.crossing = None

    def _reject(self, t: float, sensor: int, mark: int, colour: int, rho: float,
                residual: float, reason: str) -> None:
        self.counters['events_rejected'] += 1
        self.new_events.append(VernierEvent(t, sensor, mark, colour, rho, residual, False,
                                            reason))
        active = self._active
        plain, strained = self._tracks
        action = after_rejection(plain, strained, active, self.health.ok(sensor - 1),
                                 self.evidence.left, self.params)
        if action == 'strain':
            self._switch(strained, t, f'{active.rejects} events in a row fit only with '
                         f'strain {strained.e:.2e} while confirming')
            self.evidence.settling = True
        elif action == 'unconfirmed':
            self._unconfirmed(f'{active.rejects} events in a row do not fit', t)
        elif action == 'lost':
            self._lose(f'{active.rejects} inconsistent events in a row from sensors '
                       f'{sorted(active.reject_sensors)}', t)

    def _shift_evidence(self, sensor: int, colour: int, theta: float, t: float) -> bool:
        """Add this event's colour evidence for the whole-mark shifts of the tracked length;
        True if one of them won (the length is then dropped).

        A length wrong by k marks predicts every event at the same travel as the right
        one, so timing never refutes it; only the colours of the marks do, and an
        identification or a confirmation by 2 events can leave it (the filter declares
        one with probability alpha). Wrong lengths were published for 4-18 s.
        """
        active = self._active
        won = self.evidence.colours(sensor, colour, active.predict(theta), active.e)
        if won is None:
            return False
        shift, worst = won
        self.counters['events_rejected'] += 1
        reason = (f'the colours favour the length {shift * self.dc:+.1f} m away '
                  f'({shift:+d} marks) by {worst:.1f} nats')
        self.new_events.append(VernierEvent(t, sensor, 0, colour, math.nan, math.nan,
                                            False, reason))
        if self.evidence.left:
            self._unconfirmed(reason, t)
        else:
            self._lose(reason, t)
        return True
