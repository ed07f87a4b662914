"""A predicted strain between events (the robot monitor's statics, doc/robot.md).

Between two events the length is extrapolated from the drum angle, rho = rho_a + r d: a
strain that changes while the drum turns, as the load moves, is missed by de (rho + path)
(the free cable and the path to the exit stretch alike). Given a predicted strain e_p(t),
the published length adds that stretch since the reference time t_ref,

    rho(t) = rho_a + r d + (e_p(t) - e_p(t_ref)) (rho + path_length)

and at each event it is folded into the tracks' rho_a (with the variance of the change:
its relative uncertainty sigma_p / e_p times the change, squared), t_ref moving there,
so that the events' innovations hold only what the prediction missed. e_p between its
samples is interpolated, beyond the newest held (the prediction comes a little late).
The strain the events measure (the strain track) keeps doing what it did.
"""
from __future__ import annotations

from bisect import bisect_left
from collections import deque
import math
from typing import Iterable


class StrainPrior:
    __slots__ = ('stamps', 'strains', 'sigmas', 't_ref', 'e_ref', 'path_length', 'active')

    def __init__(self, path_length: float, memory: int = 256) -> None:
        self.path_length = path_length
        self.stamps: deque[float] = deque(maxlen=memory)
        self.strains: deque[float] = deque(maxlen=memory)
        self.sigmas: deque[float] = deque(maxlen=memory)
        self.t_ref: float | None = None
        self.e_ref = 0.0
        self.active = False

    def add(self, stamp: float, strain: float, sigma: float) -> bool:
        """One prediction; False (ignored) when not finite, or not after the last one."""
        if not (math.isfinite(stamp) and math.isfinite(strain) and math.isfinite(sigma)
                and sigma >= 0.0) or (self.stamps and stamp <= self.stamps[-1]):
            return False
        self.stamps.append(stamp)
        self.strains.append(strain)
        self.sigmas.append(sigma)
        self.active = True
        return True

    def at(self, t: float) -> float:
        stamps, strains = self.stamps, self.strains
        if t >= stamps[-1]:
            return strains[-1]
        k = bisect_left(stamps, t)
        if k == 0:
            return strains[0]
        t0, t1 = stamps[k - 1], stamps[k]
        return strains[k - 1] + (t - t0) / (t1 - t0) * (strains[k] - strains[k - 1])

    def restart(self) -> None:
        """Tracking (re)starts: no reference yet."""
        self.t_ref = None

    def stretch(self, t: float, length: float) -> float:
        """m the length has stretched since the reference (it starts at the first call)."""
        if self.t_ref is None:
            self.t_ref, self.e_ref = t, self.at(t)
            return 0.0
        return (self.at(t) - self.e_ref) * (length + self.path_length)

    def fold(self, tracks: Iterable, t: float) -> None:
        """At an event: the stretch since the reference into each track's rho_a."""
        if self.t_ref is None:
            self.t_ref, self.e_ref = t, self.at(t)
            return
        e = self.at(t)
        de = e - self.e_ref
        rel = self.sigmas[-1] / abs(self.strains[-1]) if self.strains[-1] else 0.0
        for track in tracks:
            dx = de * (track.rho_a + self.path_length)
            track.rho_a += dx
            track.P[0] += (rel * dx) ** 2
        self.t_ref, self.e_ref = t, e
