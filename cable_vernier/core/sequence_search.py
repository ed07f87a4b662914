"""Search for mark colour sequences that make automatic initialization short.

The objective is the mean cable travel until the section 5.3 elimination identifies the
length, on clean data, over a grid of initial lengths. On clean data the events seen from
an initial length L depend only on the interval between successive event lengths that
holds L, so one elimination run per interval gives the travel for every L of the grid
(``elimination_cost``): ~150 runs instead of 4001, exactly the same numbers as
``initialization.evaluate``.

The search is a seeded simulated annealing over window-unique sequences (every window of
n colours once at most), starting from the plain De Bruijn sequence; moves: recolour one
mark, swap two marks, reverse a segment, rotate the De Bruijn cycle.
"""
from __future__ import annotations

from dataclasses import dataclass
import logging
import math
import time
from typing import Any, Callable, Sequence

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization import (EliminationFilter, run_trial,
                                               simulate_events, tables_for)
from cable_vernier.core.sequences import de_bruijn, de_bruijn_cycle, is_window_unique

logger = logging.getLogger(__name__)


def elimination_cost(config: WinchConfig, lengths: np.ndarray, direction: str = 'coil',
                     max_travel: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """(travel until identified, events needed) for each initial length; NaN travel when
    not identified within ``max_travel`` (clean data, the elimination filter)."""
    t = tables_for(config)
    d = t.distinct
    lengths = np.asarray(lengths, dtype=float)
    if direction == 'coil':
        keys = np.searchsorted(d, lengths - 1e-9, side='left')
    elif direction == 'uncoil':
        keys = np.searchsorted(d, lengths + 1e-9, side='right')
    else:
        raise ValueError(f'direction must be coil or uncoil (got {direction!r})')
    sign = 1.0 if direction == 'coil' else -1.0
    filt = EliminationFilter(config)
    distance = np.full(lengths.size, np.nan)
    events = np.zeros(lengths.size, dtype=np.int64)
    for key in np.unique(keys):
        low = d[key - 1] if key > 0 else 0.0
        high = d[key] if key < d.size else t.rho_max
        if high <= low:
            continue
        mid = 0.5 * (low + high)
        stream = simulate_events(config, mid, direction=direction,
                                 max_travel=t.rho_max + 1.0)
        result = run_trial(filt, stream, mid, tolerance=1e-6)
        if not result.identified:
            continue
        members = keys == key
        distance[members] = result.distance + sign * (lengths[members] - mid)
        events[members] = result.events
    distance[distance > max_travel + 1e-9] = np.nan
    return distance, events


@dataclass(frozen=True)
class Geometry:
    """Everything but the sequence: mark spacing, sensor spacing, mast."""

    dc: Any
    dm: Any
    height: Any = None
    sensors: int | None = None

    def config(self, sequence: Sequence[int], window: int) -> WinchConfig:
        return WinchConfig.from_geometry(list(sequence), self.dc, self.dm,
                                         height=self.height, sensors=self.sensors,
                                         window=window)


@dataclass
class Score:
    sequence: tuple[int, ...]
    mean: float
    maximum: float
    variance: float
    unidentified: int

    @property
    def key(self) -> float:
        # Unidentified lengths dominate: a sequence must identify everything first.
        return self.mean + 1000.0 * self.unidentified

    def as_dict(self) -> dict:
        return {'sequence': ''.join(map(str, self.sequence)) if max(self.sequence) < 10
                else list(self.sequence), 'mean': self.mean, 'max': self.maximum,
                'variance': self.variance, 'unidentified': self.unidentified}


def score(sequence: Sequence[int], window: int, geometry: Geometry, lengths: np.ndarray,
          direction: str = 'coil') -> Score:
    distance, _ = elimination_cost(geometry.config(sequence, window), lengths, direction)
    ok = distance[~np.isnan(distance)]
    return Score(tuple(int(c) for c in sequence), float(ok.mean()) if ok.size else math.inf,
                 float(ok.max()) if ok.size else math.inf,
                 float(ok.var(ddof=1)) if ok.size > 1 else 0.0,
                 int(np.isnan(distance).sum()))


def mutate(sequence: list[int], colours: int, window: int, rng: np.random.Generator,
           cycle: list[int]) -> list[int]:
    """One random move; the result may break window uniqueness (checked by the caller)."""
    seq = list(sequence)
    move = int(rng.integers(0, 4))
    n = len(seq)
    if move == 0:
        i = int(rng.integers(0, n))
        choices = [c for c in range(1, colours + 1) if c != seq[i]]
        seq[i] = int(rng.choice(choices))
    elif move == 1:
        i, j = (int(v) for v in rng.choice(n, size=2, replace=False))
        seq[i], seq[j] = seq[j], seq[i]
    elif move == 2:
        i, j = sorted(int(v) for v in rng.choice(n + 1, size=2, replace=False))
        seq[i:j] = seq[i:j][::-1]
    else:
        shift = int(rng.integers(1, len(cycle)))
        rotated = cycle[shift:] + cycle[:shift]
        seq = (rotated + rotated[:window - 1])[:n]
    return seq


def search_sequence(colours: int, window: int, marks: int, geometry: Geometry,
                    lengths: np.ndarray, iterations: int = 500, budget: float = math.inf,
                    seed: int = 0, direction: str = 'coil',
                    progress: Callable[[int, Score, Score], None] | None = None
                    ) -> tuple[Score, Score, int]:
    """(De Bruijn baseline, best found, iterations done). Seeded; stops at ``iterations``
    or after ``budget`` seconds, whichever comes first."""
    rng = np.random.default_rng(seed)
    cycle = de_bruijn_cycle(colours, window)
    start = de_bruijn(colours, window, marks)
    baseline = score(start, window, geometry, lengths, direction)
    current = best = baseline
    temperature = 0.02 * baseline.mean if math.isfinite(baseline.mean) else 1.0
    began = time.monotonic()
    done = 0
    for done in range(1, iterations + 1):
        if time.monotonic() - began > budget:
            done -= 1
            break
        candidate = mutate(list(current.sequence), colours, window, rng, cycle)
        if not is_window_unique(candidate, window):
            continue
        trial = score(candidate, window, geometry, lengths, direction)
        # Simulated annealing with a temperature falling linearly to zero.
        temp = temperature * max(0.0, 1.0 - done / iterations)
        delta = trial.key - current.key
        if delta <= 0 or (temp > 0 and rng.random() < math.exp(-delta / temp)):
            current = trial
            if trial.key < best.key:
                best = trial
        if progress is not None:
            progress(done, current, best)
    return baseline, best, done
