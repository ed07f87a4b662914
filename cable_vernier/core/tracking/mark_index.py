"""Mark geometry: where each mark faces each sensor, and the lookups the tracker needs.

Marks k1 = 1..K (mark K nearest the platform) dc apart, sensors k = 1..kmax dm apart, dead
length b from mark K to the attachment point B, mast height h:

    L(k1)        = (K - k1) dc + b                   the mark's distance from B at rest
    rho(k1, k)   = (K - k1) dc + (k - 1) dm + offset  eq. (4): the length at the event
                 = L(k1) + k dm - h                   (offset = b - h + dm)

With a uniformly stretched free cable (strain e) the event happens at rho + e L(k1) (eq. 3):
the events of one mark on two sensors stay dm apart, those of two marks on one sensor are
(1 + e) dc apart.

``lever`` and ``event_rho`` are the one place of these formulas (``core.events`` builds its
integer tables with ``event_rho``); ``MarkIndex`` holds the float tables of one winch.
"""
from __future__ import annotations

from bisect import bisect_left
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from cable_vernier.core.config import WinchConfig
    from cable_vernier.core.events import EventTable


def lever(marks: Any, k1: Any, dc: Any, b: Any) -> Any:
    """L(k1) = (K - k1) dc + b (numbers or numpy arrays)."""
    return (marks - k1) * dc + b


def event_rho(marks: Any, k1: Any, sensor: Any, dc: Any, dm: Any, offset: Any) -> Any:
    """rho(k1, k) = (K - k1) dc + (k - 1) dm + offset (numbers or numpy arrays)."""
    return (marks - k1) * dc + (sensor - 1) * dm + offset


class MarkIndex:
    """The sensor events of one winch as floats (m), for matching by colour and length.

    ``by_key``: (sensor, colour) -> (ascending rho, marks); ``by_sensor``: sensor ->
    (ascending rho, colour, lever L); ``rho``/``sensor``/``mark``: the whole table,
    ascending rho.
    """

    def __init__(self, config: 'WinchConfig', table: 'EventTable') -> None:
        self.marks = config.cable.marks
        self.dc = float(config.cable.mark_spacing)
        self.dm = float(config.mast.sensor_spacing)
        self.h = float(config.mast.height)
        self.b = float(config.cable.dead_length)
        sequence = config.cable.sequence
        rho = (table.rho / table.scale).astype(float)
        self.by_key: dict[tuple[int, int], tuple[list[float], list[int]]] = {}
        for r, m, s in zip(rho.tolist(), table.mark.tolist(), table.sensor.tolist()):
            key = (int(s), int(sequence[int(m) - 1]))
            rl, ml = self.by_key.setdefault(key, ([], []))
            rl.append(float(r))
            ml.append(int(m))
        self.rho: list[float] = rho.tolist()
        self.sensor = [int(s) for s in table.sensor.tolist()]
        self.mark = [int(m) for m in table.mark.tolist()]
        self.by_sensor: dict[int, tuple[list[float], list[int], list[float]]] = {}
        for r, m, s in zip(self.rho, self.mark, self.sensor):
            rl, cl, ll = self.by_sensor.setdefault(s, ([], [], []))
            rl.append(r)
            cl.append(int(sequence[m - 1]))
            ll.append(self.lever(m))
        self.rho_min = float(rho[0])
        self.rho_max = float(rho[-1])

    def lever(self, mark: int) -> float:
        """L(k1) of a mark, m."""
        return lever(self.marks, mark, self.dc, self.b)

    def lever_at(self, rho: float, sensor: int) -> float:
        """L of the mark facing ``sensor`` at length ``rho``: rho + h - k dm."""
        return rho + self.h - sensor * self.dm

    def event_length(self, i: int, e: float) -> float:
        """Length of table event ``i`` under strain ``e``: rho + e L."""
        return self.rho[i] + e * self.lever(self.mark[i])

    def index_above(self, rho: float) -> int:
        """Index of the first table event above ``rho``."""
        lo, hi = 0, len(self.rho)
        while lo < hi:
            mid = (lo + hi) // 2
            if self.rho[mid] <= rho:
                lo = mid + 1
            else:
                hi = mid
        return lo

    def nearest(self, rhos: list[float], marks: list[int], e: float, rho: float
                ) -> tuple[int, float]:
        """(index, residual) of the candidate event nearest ``rho`` under strain ``e``."""
        best = 0
        best_res = float('inf')
        for i, r in enumerate(rhos):
            res = r + e * self.lever(marks[i]) - rho
            if abs(res) < abs(best_res):
                best, best_res = i, res
        return best, best_res

    def colour_at(self, sensor: int, rho: float, e: float) -> int | None:
        """Colour of the mark ``sensor`` sees at length ``rho`` (strain ``e``), None if
        no mark is within a quarter of dc."""
        rl, cl, ll = self.by_sensor.get(sensor, ((), (), ()))
        i = bisect_left(rl, rho)
        best, best_gap = None, 0.25 * self.dc
        for j in (i - 1, i):
            if 0 <= j < len(rl):
                gap = abs(rl[j] + e * ll[j] - rho)
                if gap < best_gap:
                    best, best_gap = cl[j], gap
        return best
