"""Sensor health: 'ok', 'dead' (missed expected events) or 'stuck' (a mark that does not move).

While the length is known, every table event the length passes is expected on its sensor:
the sensor misses it when the length is past it by more than ``health_margin`` (under the
strain e, the event is at rho + e L) and the sensor saw no mark over

    window = 2 health_margin + mark_width + 0.05 m  of cable travel.

A mark passed while the colour readings were too sparse to see it (``unobserved``: the drum
turned more between two readings than a pulse's edge may fall between) is no miss.
``dead_after`` misses in a row make it 'dead'; a mark seen over more than ``stuck_travel``,
or a colour that appeared while the drum stood still and outlasted ``glint_time``, makes it
'stuck' (set by the pulse detector's findings; a shorter one is a glint, discarded). Either
way its events are ignored until one of them fits again ('ok').
"""
from __future__ import annotations

import logging
import math

from cable_vernier.core.tracking.mark_index import MarkIndex

LOG = logging.getLogger(__name__)


class SensorHealth:
    """The health of every sensor and the expected events around the tracked length.

    ``lo``/``hi``: lengths between which no expected event is passed (checked on the
    1 kHz path before calling ``check``).
    """

    def __init__(self, sensors: int, index: MarkIndex, margin: float, dead_after: int,
                 mark_width: float, counters: dict[str, int]) -> None:
        self.index = index
        self.margin = margin
        self.dead_after = dead_after
        self.window = 2.0 * margin + mark_width + 0.05
        self.counters = counters          # the estimator's: 'sensor_failures'
        self.state = ['ok'] * sensors
        self.missed = [0] * sensors
        self.last_missed = [-1] * sensors     # event index last counted as missed
        self.pulse_travel = [-math.inf] * sensors   # travel at the last mark seen
        self.clear_position()

    def clear_position(self) -> None:
        """No length known: nothing expected."""
        self.position = 0                 # index of the first table event above the length
        self.lo = math.inf
        self.hi = -math.inf

    def place(self, rho: float, e: float) -> None:
        """A new length: expect the events from there on."""
        self.position = self.index.index_above(rho)
        self.limits(e)

    def ok(self, k: int) -> bool:
        return self.state[k] == 'ok'

    def saw_mark(self, k: int, travel: float) -> None:
        """Sensor ``k`` (0-based) saw a mark: it is not missing events."""
        self.pulse_travel[k] = travel
        self.missed[k] = 0

    def unobserved(self, travel: float) -> None:
        """The colour readings were too sparse to see a mark (the drum moved more between two
        of them than a pulse may span between readings): a mark passed then is not a miss."""
        self.pulse_travel = [travel] * len(self.pulse_travel)

    def check(self, rho: float, e: float, travel: float) -> None:
        """Count expected events each sensor missed once the length is past them."""
        if self.lo <= rho <= self.hi:
            return
        index = self.index
        i = self.position
        n = len(index.rho)
        margin = self.margin
        while i < n and rho > index.event_length(i, e) + margin:
            self._expected(i, travel)
            i += 1
        while i > 0 and rho < index.event_length(i - 1, e) - margin:
            i -= 1
            self._expected(i, travel)
        self.position = i
        self.limits(e)

    def limits(self, e: float) -> None:
        """``lo``/``hi`` around the current position (cached for the 1 kHz path)."""
        i = self.position
        index = self.index
        margin = self.margin
        self.hi = index.event_length(i, e) + margin if i < len(index.rho) else math.inf
        self.lo = index.event_length(i - 1, e) - margin if i > 0 else -math.inf

    def _expected(self, i: int, travel: float) -> None:
        k = self.index.sensor[i] - 1
        if travel - self.pulse_travel[k] <= self.window:
            return
        if self.last_missed[k] == i:
            # The cable going back and forth over one mark that this sensor does not see
            # (a dirty mark) is one missed mark, not one per passage.
            return
        self.last_missed[k] = i
        self.missed[k] += 1
        if self.missed[k] >= self.dead_after and self.state[k] == 'ok':
            self.set(k, 'dead', f'missed {self.missed[k]} expected events')

    def set(self, k: int, value: str, reason: str) -> None:
        if self.state[k] == value:
            return
        if value != 'ok':
            self.counters['sensor_failures'] += 1
            LOG.warning('sensor %d %s: %s', k + 1, value, reason)
        else:
            LOG.info('sensor %d recovered: %s', k + 1, reason)
        self.state[k] = value
