"""The robust filter as first written, before its odometry shortcuts: every crossing count
over every hypothesis, every update in full. The reference of
test/test_initialization_fast.py and the baseline of bench_init.py's odometry figures."""
from __future__ import annotations

import numpy as np

from cable_vernier.core.initialization import direction_of, RobustFilter


class PlainRobustFilter(RobustFilter):
    """The filter as first written: every count over every hypothesis, every update full."""

    def count_between(self, a, b):
        lo, hi = (a, b) if a <= b else (b, a)
        rho = self.tables.rho
        return (np.searchsorted(rho, self.L0 + hi, side='right')
                - np.searchsorted(rho, self.L0 + lo, side='right'))

    def charge_segment(self, end):
        d = self.direction
        if d == 0:
            return
        if (end - self.segment_start) * d <= 0:
            count = np.zeros(self.L0.size, dtype=np.int64)
        else:
            count = self.count_between(self.segment_start, end)
        new = count - self.charged
        if np.any(new):
            self.score += self.log_q * new
            self.crossed += new
            self.charged = count

    def move(self, travel):
        d = direction_of(travel - self.travel)
        if d == 0:
            return
        if self.direction != 0 and d != self.direction:
            self.charge_segment(self.travel)
            self.segment_start = self.travel
            self.charged = np.zeros(self.L0.size, dtype=np.int64)
        self.direction = d
        self.path += abs(travel - self.travel)
        self.travel = travel
        self.charge_segment(travel - d * self.gate())
        x = self.L0 + travel
        margin = self.gate()
        self.keep((x >= -margin) & (x <= self.tables.rho_max + margin))

    def unchanged_since_last_update(self):
        return False
