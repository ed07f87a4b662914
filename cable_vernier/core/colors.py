"""Colour classification: raw RGB of each sensor -> palette colour id, or 0 (no mark).

With hysteresis: a reading enters a colour only within ``enter`` of that palette colour (a
fraction of the smallest distance between two reference colours, the background included)
and leaves it only beyond ``leave``, so noise at a mark's edge does not chatter. Sensors
that already output class ids are accepted too (``classify_ids``). Pure Python on the
per-sample path: a handful of integer operations per sensor, no numpy allocation.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

from cable_vernier.core.config import Colour


class ColourClassifier:
    """Stateful classifier for ``sensors`` sensors (one hysteresis state per sensor)."""

    def __init__(self, palette: Sequence[Colour], sensors: int,
                 background: tuple[int, int, int] = (25, 25, 25),
                 enter: float = 0.35, leave: float = 0.5) -> None:
        if not 0.0 < enter <= leave < 1.0:
            raise ValueError('need 0 < enter <= leave < 1')
        self.ids = [c.id for c in palette]
        self.rgb = [tuple(int(v) for v in c.rgb) for c in palette]
        self.id_set = set(self.ids)
        self.sensors = sensors
        self.background = tuple(int(v) for v in background)
        refs = self.rgb + [self.background]
        separation = min(
            sum((a - b) ** 2 for a, b in zip(p, q))
            for i, p in enumerate(refs) for q in refs[i + 1:]) ** 0.5 if len(refs) > 1 else 255
        self.enter2 = (enter * separation) ** 2
        self.leave2 = (leave * separation) ** 2
        self.state = [0] * sensors
        self._state_rgb: list[tuple[int, int, int] | None] = [None] * sensors
        # A channel value within ``box`` of the background in every channel, 3 box^2 <=
        # enter2, is quiet on all three at once: the bytes of that common range, for
        # classify_uint8 (None when the background's channels are too far apart).
        box = int(math.sqrt(self.enter2 / 3.0)) + 1
        while box >= 0 and 3 * box * box > self.enter2:
            box -= 1
        low, high = max(self.background) - box, min(self.background) + box
        self._quiet_bytes = (bytes(range(max(low, 0), min(high, 255) + 1))
                             if box >= 0 and low <= high else None)

    def reset(self) -> None:
        self.state = [0] * self.sensors
        self._state_rgb = [None] * self.sensors

    def classify_rgb(self, rows: Sequence[Sequence[int]]) -> list[int]:
        """One reading per sensor, rows of (r, g, b) ints -> colour ids (0 = no mark)."""
        state = self.state
        state_rgb = self._state_rgb
        br, bg, bb = self.background
        quiet = self.enter2
        leave = self.leave2
        for i, (r, g, b) in enumerate(rows):
            current = state[i]
            if current:
                cr, cg, cb = state_rgb[i]
                dr, dg, db = r - cr, g - cg, b - cb
                if dr * dr + dg * dg + db * db <= leave:
                    continue
                state[i] = 0
                state_rgb[i] = None
            else:
                dr, dg, db = r - br, g - bg, b - bb
                if dr * dr + dg * dg + db * db <= quiet:
                    continue              # the common case: plain cable, no mark
            best = 0
            best_d = self.enter2
            for cid, (pr, pg, pb) in zip(self.ids, self.rgb):
                dist = (r - pr) ** 2 + (g - pg) ** 2 + (b - pb) ** 2
                if dist <= best_d:
                    best, best_d = cid, dist
            if best:
                state[i] = best
                self._state_rgb[i] = self.rgb[self.ids.index(best)]
        return list(state)

    def classify_uint8(self, readings: Any) -> list[int]:
        """``classify_rgb`` of a (sensors, 3) uint8 numpy array. The common case costs no
        conversion: with no mark open and every byte in the quiet range (see __init__),
        each sensor is within ``enter`` of the background, so every id stays 0."""
        quiet = self._quiet_bytes
        if quiet is not None and not any(self.state) and \
                not readings.tobytes().translate(None, quiet):
            return [0] * self.sensors
        return self.classify_rgb(readings.tolist())

    def classify_ids(self, ids: Sequence[int]) -> tuple[list[int], int]:
        """Class ids from sensors that classify themselves; unknown ids become 0.

        Returns the ids and how many readings were not palette ids (bad input).
        """
        out = []
        bad = 0
        for value in ids:
            v = int(value)
            if v != 0 and v not in self.id_set:
                bad += 1
                v = 0
            out.append(v)
        self.state = list(out)
        return out, bad
