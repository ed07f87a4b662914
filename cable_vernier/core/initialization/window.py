"""Section 3: n successive colours seen by one sensor identify the mark.

Marks pass a sensor in increasing mark number while coiling (rho decreasing), so the colours
seen are the sequence read forwards; paying out reads it backwards. The window's last mark
k1 at sensor k is at ``rho = (K - k1)*dc + (k - 1)*dm + b`` and ``L0 = rho - travel``. A
reversal restarts every run; a window absent from the sequence, or a mark that cannot be at
that sensor, ends ``failed``.
"""
from __future__ import annotations

import logging
from typing import Sequence

import numpy as np

from cable_vernier.core.initialization.base import Hypothesis, InitFilter
from cable_vernier.core.initialization.tables import check_travel, direction_of

logger = logging.getLogger(__name__)


class WindowFilter(InitFilter):
    """Section 3: the first sensor to see n successive marks identifies its last mark.

    Marks pass a sensor in increasing mark number while coiling (rho decreasing), so the
    colours seen are the sequence read forwards; paying out reads it backwards. A reversal
    restarts every sensor's run (the marks would be seen again). A window absent from the
    sequence, or a mark that cannot be at that sensor, ends ``failed``.
    """

    method = 'window'

    def reset(self) -> None:
        self.travel = 0.0
        self.direction = 0
        self.runs: list[list[int]] = [[] for _ in range(self.tables.sensors)]
        self.last_travel: list[float] = [0.0] * self.tables.sensors
        self._failed = False
        self._initial: float | None = None

    def motion(self, travel: float) -> None:
        d = direction_of(travel - self.travel)
        if d != 0 and self.direction != 0 and d != self.direction:
            self.runs = [[] for _ in range(self.tables.sensors)]
        if d != 0:
            self.direction = d
        self.travel = travel

    def on_event(self, travel: float, sensor: int, colour: int) -> None:
        travel = check_travel(travel)
        sensor = self.check_sensor(sensor)
        self.motion(travel)
        if self._initial is not None or self._failed:
            return
        if self.direction == 0:
            self.direction = -1     # no motion seen yet: the paper's procedure coils
        run = self.runs[sensor - 1]
        run.append(int(colour))
        self.last_travel[sensor - 1] = travel
        n = self.tables.window
        if len(run) < n:
            return
        seen = run[-n:] if self.direction < 0 else run[-n:][::-1]
        marks = self.matches(seen)
        if len(marks) != 1:
            # A unique-window sequence has at most one match: none means impossible data.
            self._failed = True
            logger.info('window %s of sensor %d is not on the cable', seen, sensor)
            return
        first = marks[0]
        mark = first + n - 1 if self.direction < 0 else first
        t = self.tables
        rho = t.pair_rho(mark, sensor)
        if rho <= 0 or rho > t.rho_max + 1e-9:
            self._failed = True
            return
        self._initial = rho - travel
        self.anchor_travel = travel

    def matches(self, colours: Sequence[int]) -> list[int]:
        """1-based first marks of the windows equal to ``colours`` (read forwards)."""
        seq = self.tables.sequence
        n = len(colours)
        if n > seq.size:
            return []
        windows = np.lib.stride_tricks.sliding_window_view(seq, n)
        hits = np.nonzero((windows == np.asarray(colours)).all(axis=1))[0]
        return [int(h) + 1 for h in hits]

    @property
    def identified(self) -> bool:
        return self._initial is not None

    @property
    def failed(self) -> bool:
        return self._failed

    def initial_length(self) -> float | None:
        return self._initial

    def hypotheses(self) -> list[Hypothesis]:
        t = self.tables
        if self._failed:
            return []
        d = self.direction if self.direction != 0 else -1
        if self._initial is not None:
            x = self._initial + self.travel
            return [Hypothesis(x, 1.0, t.next_pair(x, d))]
        # Candidates of the sensor with the longest run: marks whose colours fit it.
        best = max(range(t.sensors), key=lambda k: len(self.runs[k]))
        run = self.runs[best][-(t.window - 1):] if self.runs[best] else []
        if not run:
            return []
        seen = run if d < 0 else run[::-1]
        out = []
        for first in self.matches(seen):
            mark = first + len(seen) - 1 if d < 0 else first
            rho = t.pair_rho(mark, best + 1)
            if rho <= 0:
                continue
            x = rho + self.travel - self.last_travel[best]
            nxt_mark = mark + 1 if d < 0 else mark - 1
            nxt = None
            if 1 <= nxt_mark <= t.marks:
                nxt = (rho + d * t.dc, best + 1, int(t.sequence[nxt_mark - 1]))
            out.append((x, nxt))
        p = 1.0 / len(out) if out else 0.0
        return [Hypothesis(x, p, nxt) for x, nxt in out]
