"""The sensor-event table of eq. (4): every cable length at which a mark faces a sensor.

rho = (K - k1)*dc + (k - 1)*dm (+ offset when the dead length is not h - dm; the formula is
``core.tracking.mark_index.event_rho``, beside the mark lever L(k1) = (K - k1) dc + b), marks
k1 = 1..K (mark K nearest the platform), sensors k = 1..kmax (sensor 1 lowest). Only
rho > 0 counts: the pair (K, 1) at rho = 0 is not an event (DESIGN.md section 2).

Lengths are integers in ticks of 1/scale metre, scale being the least common denominator of
dc, dm and offset, so coincident events are found exactly (2.4*5 == 2*6).
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
import math
from typing import TYPE_CHECKING

import numpy as np

from cable_vernier.core.tracking.mark_index import event_rho

if TYPE_CHECKING:
    from cable_vernier.core.config import WinchConfig


@dataclass(frozen=True)
class Delta:
    """One Δrho value between successive distinct event lengths and how often it occurs."""

    value: Fraction
    count: int


@dataclass(frozen=True)
class Coincidence:
    """Several (mark, sensor) pairs at the same cable length: one event, not several."""

    rho: Fraction
    pairs: tuple[tuple[int, int], ...]


def common_scale(*values: Fraction) -> int:
    scale = 1
    for v in values:
        scale = scale * v.denominator // math.gcd(scale, v.denominator)
    return scale


class EventTable:
    """All sensor events of one winch geometry, sorted by cable length.

    Arrays (aligned, ascending rho): ``rho`` (int64 ticks), ``mark`` (k1), ``sensor`` (k).
    ``distinct`` holds the distinct rho values (ticks), ``first`` the index in ``rho`` of the
    first pair of each distinct value.
    """

    def __init__(self, marks: int, dc: Fraction, dm: Fraction, sensors: int,
                 offset: Fraction = Fraction(0)) -> None:
        if marks < 1 or sensors < 1:
            raise ValueError('marks and sensors must be at least 1')
        if dc <= 0 or dm <= 0:
            raise ValueError('dc and dm must be positive')
        self.marks = marks
        self.sensors = sensors
        self.dc = Fraction(dc)
        self.dm = Fraction(dm)
        self.offset = Fraction(offset)
        self.scale = common_scale(self.dc, self.dm, self.offset)
        dc_t = int(self.dc * self.scale)
        dm_t = int(self.dm * self.scale)
        off_t = int(self.offset * self.scale)
        k1, k = np.meshgrid(np.arange(1, marks + 1, dtype=np.int64),
                            np.arange(1, sensors + 1, dtype=np.int64), indexing='ij')
        rho = event_rho(marks, k1, k, dc_t, dm_t, off_t)
        keep = rho > 0
        rho, k1, k = rho[keep], k1[keep], k[keep]
        # Ties: lowest sensor first, so listings are stable.
        order = np.lexsort((k, rho))
        self.rho: np.ndarray = rho[order]
        self.mark: np.ndarray = k1[order]
        self.sensor: np.ndarray = k[order]
        self.distinct, self.first, self.multiplicity = np.unique(
            self.rho, return_index=True, return_counts=True)

    @classmethod
    def from_config(cls, config: 'WinchConfig') -> 'EventTable':
        return cls(config.cable.marks, config.cable.mark_spacing, config.mast.sensor_spacing,
                   config.mast.sensors, config.rho_offset)

    # Lengths -----------------------------------------------------------------------------
    def to_metres(self, ticks: int | np.ndarray) -> Fraction | np.ndarray:
        if isinstance(ticks, np.ndarray):
            return ticks / self.scale
        return Fraction(int(ticks), self.scale)

    def to_ticks(self, length: Fraction) -> int:
        ticks = Fraction(length) * self.scale
        if ticks.denominator != 1:
            raise ValueError(f'{length} is not a multiple of 1/{self.scale} m')
        return int(ticks)

    @property
    def count(self) -> int:
        """Number of distinct event lengths."""
        return int(self.distinct.size)

    @property
    def rho_min(self) -> Fraction:
        return Fraction(int(self.distinct[0]), self.scale)

    @property
    def rho_max(self) -> Fraction:
        return Fraction(int(self.distinct[-1]), self.scale)

    def distinct_metres(self) -> np.ndarray:
        return self.distinct / self.scale

    # Steps between events ----------------------------------------------------------------
    def delta_ticks(self) -> np.ndarray:
        return np.diff(self.distinct)

    def deltas(self) -> list[Delta]:
        values, counts = np.unique(self.delta_ticks(), return_counts=True)
        return [Delta(Fraction(int(v), self.scale), int(c)) for v, c in zip(values, counts)]

    @property
    def mean_delta(self) -> float:
        if self.count < 2:
            return math.nan
        return float(self.distinct[-1] - self.distinct[0]) / (self.count - 1) / self.scale

    @property
    def variance_delta(self) -> float:
        """Sample variance (ddof = 1) of the steps, as in the paper."""
        steps = self.delta_ticks()
        if steps.size < 2:
            return math.nan
        return float(np.var(steps / self.scale, ddof=1))

    # Coincidences ------------------------------------------------------------------------
    def coincidences(self) -> list[Coincidence]:
        out = []
        for start, n in zip(self.first[self.multiplicity > 1],
                            self.multiplicity[self.multiplicity > 1]):
            sl = slice(int(start), int(start + n))
            out.append(Coincidence(
                Fraction(int(self.rho[start]), self.scale),
                tuple((int(a), int(b)) for a, b in zip(self.mark[sl], self.sensor[sl]))))
        return out

    def pairs_at(self, rho: Fraction) -> tuple[tuple[int, int], ...]:
        """The (mark, sensor) pairs whose event is at exactly ``rho`` metres (may be empty)."""
        ticks = Fraction(rho) * self.scale
        if ticks.denominator != 1:
            return ()
        i = int(np.searchsorted(self.distinct, int(ticks)))
        if i >= self.count or self.distinct[i] != int(ticks):
            return ()
        start, n = int(self.first[i]), int(self.multiplicity[i])
        return tuple((int(a), int(b)) for a, b in
                     zip(self.mark[start:start + n], self.sensor[start:start + n]))

    def summary(self) -> dict:
        """The JSON shape of ``cable-vernier events`` (lengths in metres)."""
        return {
            'sensors': self.sensors,
            'distinct': self.count,
            'rho_min': float(self.rho_min),
            'rho_max': float(self.rho_max),
            'delta_rho': [{'value': float(d.value), 'count': d.count} for d in self.deltas()],
            'mean': self.mean_delta,
            'variance': self.variance_delta,
            'coincident': sum(len(c.pairs) - 1 for c in self.coincidences()),
        }
