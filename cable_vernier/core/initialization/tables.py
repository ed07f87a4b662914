"""The event table of a winch laid out for the initialization filters.

Built on ``core.events.EventTable`` (eq. (4), exact ticks): ``rho = (K - k1)*dc + (k - 1)*dm
+ b`` for marks k1 = 1..K and sensors k = 1..kmax, only rho > 0. Here in float metres, with
per-pair colours ``colour = sequence[k1 - 1]``, the (sensor, colour) code of a pair
``(k - 1)*colours + index(colour)``, and per distinct length the codes of its pairs (a
coincident event is one observation of all of them).

``resolution = max(min(min step, dc) / 2, 1 mm)``: two associations of a detection differ by
at least one event step, so a length within half of it of the truth is the right one.
"""
from __future__ import annotations

from functools import lru_cache
import math

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.events import EventTable


class InitTables:
    """Event table of a configuration laid out for the filters.

    ``rho`` (float m, ascending, one entry per (mark, sensor) pair), ``sensor``, ``colour``;
    ``distinct`` (float m) and, per distinct length, a boolean row over (sensor, colour)
    codes (``codes``) with the number of pairs (``multiplicity``).
    """

    def __init__(self, config: WinchConfig) -> None:
        table = EventTable.from_config(config)
        self.scale = table.scale
        self.sensors = config.mast.sensors
        self.marks = config.cable.marks
        self.sequence = np.asarray(config.cable.sequence, dtype=np.int64)
        self.window = config.cable.window
        self.dc = float(config.cable.mark_spacing)
        self.dm = float(config.mast.sensor_spacing)
        self.offset = float(config.rho_offset)
        palette = sorted({c.id for c in config.palette} | set(config.cable.sequence))
        self.palette = np.asarray(palette, dtype=np.int64)
        self.colour_index = {c: i for i, c in enumerate(palette)}
        self.colours = len(palette)
        self.rho_ticks: np.ndarray = table.rho
        self.rho: np.ndarray = table.rho / table.scale
        self.mark: np.ndarray = table.mark
        self.sensor: np.ndarray = table.sensor
        self.colour: np.ndarray = self.sequence[table.mark - 1]
        self.distinct: np.ndarray = table.distinct / table.scale
        self.multiplicity: np.ndarray = table.multiplicity
        n = self.distinct.size
        self.codes = np.zeros((n, self.sensors * self.colours), dtype=bool)
        group = np.searchsorted(table.distinct, table.rho)
        self.group = group
        self.codes[group, self.code(self.sensor, self.colour)] = True
        # First pair (lowest sensor) of each distinct length: the reported next event.
        self.first_sensor = table.sensor[table.first]
        self.first_colour = self.colour[table.first]
        self.rho_max = float(self.distinct[-1])
        steps = np.diff(self.distinct)
        self.min_step = float(steps.min()) if steps.size else self.dc
        # Two associations of a detection differ by at least one event step: a length
        # within half of it of the truth is the right one.
        self.resolution = max(min(self.min_step, self.dc) / 2, 1e-3)
        # Per sensor: the pair lengths (ascending) and their colours.
        self.by_sensor_rho = [self.rho[self.sensor == k] for k in range(1, self.sensors + 1)]
        self.by_sensor_colour = [self.colour[self.sensor == k]
                                 for k in range(1, self.sensors + 1)]
        self.pairs_per_metre = self.rho.size / max(self.rho_max, 1e-9)

    def code(self, sensor: np.ndarray | int, colour: np.ndarray | int) -> np.ndarray | int:
        """(sensor, colour id) -> column of ``codes``; colour ids must be known."""
        if isinstance(colour, np.ndarray):
            index = np.searchsorted(self.palette, colour)
        else:
            index = self.colour_index[int(colour)]
        return (sensor - 1) * self.colours + index

    def observed_code(self, sensor: int, colour: int) -> int | None:
        if colour not in self.colour_index:
            return None
        return int(self.code(sensor, colour))

    def next_pair(self, position: float, direction: int) -> tuple[float, int, int] | None:
        """The next distinct event beyond ``position`` in ``direction`` (-1 coil)."""
        if direction < 0:
            i = int(np.searchsorted(self.distinct, position, side='left')) - 1
        else:
            i = int(np.searchsorted(self.distinct, position, side='right'))
        return self.event_at(i)

    def event_at(self, i: int) -> tuple[float, int, int] | None:
        """(rho, lowest sensor, its colour) of distinct event ``i``; None outside the table."""
        if i < 0 or i >= self.distinct.size:
            return None
        return (float(self.distinct[i]), int(self.first_sensor[i]),
                int(self.first_colour[i]))

    def pair_rho(self, mark: int, sensor: int) -> float:
        """Eq. (4) in float metres: the length at which ``mark`` faces ``sensor``."""
        return (self.marks - mark) * self.dc + (sensor - 1) * self.dm + self.offset

    def nearest(self, sensor: int, x: np.ndarray) -> np.ndarray:
        """For each length of ``x``, the index in ``by_sensor_rho[sensor - 1]`` of the
        nearest pair of ``sensor`` (the lower one on a tie); the sensor must have pairs."""
        rho = self.by_sensor_rho[sensor - 1]
        j = np.searchsorted(rho, x)
        lo = np.clip(j - 1, 0, rho.size - 1)
        hi = np.clip(j, 0, rho.size - 1)
        return np.where(np.abs(x - rho[lo]) <= np.abs(x - rho[hi]), lo, hi)


@lru_cache(maxsize=32)
def tables_for(config: WinchConfig) -> InitTables:
    return InitTables(config)


def direction_of(delta: float) -> int:
    return 1 if delta > 0 else (-1 if delta < 0 else 0)


def check_travel(travel: float) -> float:
    value = float(travel)
    if not math.isfinite(value):
        raise ValueError(f'travel must be finite (got {travel!r})')
    return value
