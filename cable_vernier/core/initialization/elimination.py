"""Section 5.3 as written: elimination by the predicted sensor and colour of the next event.

Hypotheses from the first event's (sensor, colour): every distinct event length having that
pair. Each next event must belong to the hypothesis' next distinct length in the direction
of motion, or the hypothesis is removed; events at the same travel (coincident rho, within
``coincidence_tolerance``) are one observation, which must contain every pair of that
length. One hypothesis left: identified; none: ``failed``.
"""
from __future__ import annotations

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization.base import Hypothesis, InitFilter
from cable_vernier.core.initialization.tables import check_travel, direction_of


class EliminationFilter(InitFilter):
    """Section 5.3 as written, vectorised over hypotheses.

    A hypothesis is a distinct event length (index into ``tables.distinct``) and the side of
    it the cable is on. The first event creates one hypothesis per distinct length having
    that (sensor, colour). Each later event must belong to the hypothesis' next distinct
    length in the direction of motion; events at the same travel (within
    ``coincidence_tolerance``) are one observation, which must contain every pair of that
    length. Odometry is used only for the direction and for grouping coincident events.
    """

    method = 'elimination'

    def __init__(self, config: WinchConfig, coincidence_tolerance: float = 1e-3) -> None:
        self.coincidence_tolerance = float(coincidence_tolerance)
        super().__init__(config)

    def reset(self) -> None:
        self.travel = 0.0
        self.direction = 0
        self.started = False
        self.index = np.zeros(0, dtype=np.int64)
        self.side = np.zeros(0, dtype=np.int64)
        self.matched = np.zeros(0, dtype=np.int64)
        self.group_travel = 0.0
        self.group_open = False
        self.group_codes: set[int] = set()
        self._declared: int | None = None
        self._failed = False

    def motion(self, travel: float) -> None:
        d = direction_of(travel - self.travel)
        if d != 0:
            self.direction = d
        self.travel = travel
        if abs(travel - self.group_travel) > self.coincidence_tolerance:
            # Moved away: a later event at the same travel (after a reversal) is new.
            self.group_open = False

    def on_event(self, travel: float, sensor: int, colour: int) -> None:
        travel = check_travel(travel)
        sensor = self.check_sensor(sensor)
        if self._failed:
            return
        t = self.tables
        code = t.observed_code(sensor, int(colour))
        same_group = self.started and self.group_open and \
            abs(travel - self.group_travel) <= self.coincidence_tolerance
        if same_group:
            self.motion(travel)
            if code is not None and code in self.group_codes:
                return      # the same detection twice: no new information
            self.add_to_group(code)
        else:
            d = direction_of(travel - (self.group_travel if self.started else 0.0))
            self.motion(travel)
            if d == 0:
                d = self.direction if self.direction != 0 else -1
            if not self.started:
                self.start(code, d, travel)
            else:
                self.next_group(code, d, travel)
        self.check()

    def start(self, code: int | None, d: int, travel: float) -> None:
        t = self.tables
        self.started = True
        self.group_travel = travel
        self.group_open = True
        self.group_codes = set()
        if code is None:
            self.index = np.zeros(0, dtype=np.int64)
        else:
            self.index = np.nonzero(t.codes[:, code])[0]
            self.group_codes.add(code)
        self.side = np.full(self.index.size, d, dtype=np.int64)
        self.matched = np.ones(self.index.size, dtype=np.int64)

    def add_to_group(self, code: int | None) -> None:
        t = self.tables
        if code is None:
            keep = np.zeros(self.index.size, dtype=bool)
        else:
            keep = t.codes[self.index, code]
            self.group_codes.add(code)
        self.keep(keep)
        self.matched += 1

    def next_group(self, code: int | None, d: int, travel: float) -> None:
        t = self.tables
        # The previous observation must have contained every pair of its length.
        complete = self.matched >= t.multiplicity[self.index]
        self.keep(complete)
        nxt = np.where(self.side == d, self.index + d, self.index)
        inside = (nxt >= 0) & (nxt < t.distinct.size)
        self.index = nxt
        self.keep(inside)
        self.side = np.full(self.index.size, d, dtype=np.int64)
        self.matched = np.zeros(self.index.size, dtype=np.int64)
        self.group_travel = travel
        self.group_open = True
        self.group_codes = set()
        self.add_to_group(code)

    def keep(self, mask: np.ndarray) -> None:
        self.index = self.index[mask]
        self.side = self.side[mask]
        self.matched = self.matched[mask]

    def check(self) -> None:
        if self.index.size == 0:
            self._failed = True
            self._declared = None
            return
        if self.index.size == 1 and self._declared is None:
            self._declared = int(self.index[0])
            self.anchor_travel = self.group_travel

    @property
    def identified(self) -> bool:
        return self._declared is not None and not self._failed

    @property
    def failed(self) -> bool:
        return self._failed

    def initial_length(self) -> float | None:
        if not self.identified:
            return None
        rho = float(self.tables.distinct[int(self.index[0])])
        return rho - self.group_travel

    def hypotheses(self) -> list[Hypothesis]:
        t = self.tables
        if self._failed or not self.started:
            return []
        d = self.direction if self.direction != 0 else -1
        p = 1.0 / self.index.size
        out = []
        for i, side in zip(self.index.tolist(), self.side.tolist()):
            rho = float(t.distinct[i])
            nxt = i + d if side == d else i
            out.append(Hypothesis(rho + self.travel - self.group_travel, p, t.event_at(nxt)))
        return out
