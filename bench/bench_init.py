"""Initialization filters: throughput against naive per-hypothesis Python loops, same run.

Prints one JSON object:
- robust: events/s through the robust filter with every grid hypothesis alive (pruning
  off), against a plain-Python loop over the same hypotheses computing the same gains;
- odometry: microseconds per ``on_odometry`` call, the drum coiling in 2 mm steps over 3 m
  from every hypothesis alive (what the estimator feeds while identifying), the filter
  against ``init_reference.PlainRobustFilter`` (the same filter without its odometry
  shortcuts: every crossing count over every hypothesis, every update in full), same run;
  both must end in the same state;
- elimination: seconds for the 4001-length grid of the section 5.3 example (coil, clean
  data, stream simulation included) with the vectorised filter and with a naive
  list-of-hypotheses filter on the same streams, and the per-interval evaluator of
  optimize-sequence (same numbers, one run per event interval).
"""
from __future__ import annotations

import bisect
from fractions import Fraction
import json
import math
import time

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization import (RobustFilter, RobustParams, evaluate,
                                               run_trial, simulate_events, tables_for)
from cable_vernier.core.sequence_search import elimination_cost
from init_reference import PlainRobustFilter

SEQ = '12312112213222323313111333212'


def config() -> WinchConfig:
    return WinchConfig.from_geometry(SEQ, 2, Fraction('1.6'), sensors=6)


def event_list(cfg: WinchConfig, count: int) -> list[tuple[float, int, int]]:
    """Detections spread over 0.5 m of coiling (random sensors and colours): few enough
    metres that every initial length stays physically possible."""
    rng = np.random.default_rng(0)
    t = tables_for(cfg)
    travel = np.sort(rng.uniform(-0.5, 0.0, count))[::-1]
    return [(float(x), int(rng.integers(1, t.sensors + 1)), int(rng.choice(t.palette)))
            for x in travel]


def robust_vectorised(cfg: WinchConfig, events: list[tuple[float, int, int]]) -> float:
    filt = RobustFilter(cfg, RobustParams(prune=1e12, fail_p=0.0))
    began = time.perf_counter()
    for travel, sensor, colour in events:
        filt.on_event(travel, sensor, colour)
    elapsed = time.perf_counter() - began
    assert filt.L0.size >= 0.99 * int(tables_for(cfg).rho_max / 0.01)   # all alive
    return len(events) / elapsed


def robust_naive(cfg: WinchConfig, events: list[tuple[float, int, int]]) -> float:
    """The same per-detection gain, one hypothesis at a time in Python."""
    t = tables_for(cfg)
    p = RobustParams()
    grid = [0.005 + 0.01 * i for i in range(int(t.rho_max / 0.01))]
    score = [0.0] * len(grid)
    rho = [list(map(float, r)) for r in t.by_sensor_rho]
    col = [list(map(int, c)) for c in t.by_sensor_colour]
    q, r = p.miss, p.misread
    lam = p.spurious / (1 - p.spurious) * t.pairs_per_metre / (t.sensors * t.colours)
    began = time.perf_counter()
    for travel, sensor, colour in events:
        rs, cs = rho[sensor - 1], col[sensor - 1]
        sigma = 0.007
        for i, l0 in enumerate(grid):
            x = l0 + travel
            j = bisect.bisect_left(rs, x)
            best = min((k for k in (j - 1, j) if 0 <= k < len(rs)),
                       key=lambda k: abs(rs[k] - x))
            err = x - rs[best]
            if abs(err) <= 5 * sigma:
                pc = 1 - r if cs[best] == colour else r / (t.colours - 1)
                g = pc * math.exp(-0.5 * (err / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))
                score[i] += math.log1p((1 - q) * g / (q * lam))
    return len(events) / (time.perf_counter() - began)


def odometry_cost(cfg: WinchConfig, cls: type, steps: int = 1500) -> tuple[float, RobustFilter]:
    """(microseconds per on_odometry call, the filter after them)."""
    filt = cls(cfg, RobustParams())
    filt.reset()
    travels = (-0.002 * np.arange(1, steps + 1)).tolist()
    began = time.perf_counter()
    for travel in travels:
        filt.on_odometry(travel)
    return (time.perf_counter() - began) / steps * 1e6, filt


class NaiveElimination:
    """Section 5.3 with a Python list of hypotheses and a loop over them per event; the
    same grouping of coincident events as EliminationFilter, driven by the same streams."""

    def __init__(self, cfg: WinchConfig, tolerance: float = 1e-3) -> None:
        t = tables_for(cfg)
        self.distinct = [float(v) for v in t.distinct]
        self.pairs: list[set[tuple[int, int]]] = [set() for _ in self.distinct]
        for group, sensor, colour in zip(t.group, t.sensor, t.colour):
            self.pairs[int(group)].add((int(sensor), int(colour)))
        self.tolerance = tolerance
        self.reset()

    def reset(self) -> None:
        self.travel = 0.0
        self.direction = -1
        self.alive: list[list[int]] | None = None      # [index, side, matched]
        self.group_travel = 0.0
        self.open = False
        self.declared = False

    def on_odometry(self, travel: float) -> None:
        if travel != self.travel:
            self.direction = 1 if travel > self.travel else -1
        self.travel = travel
        if abs(travel - self.group_travel) > self.tolerance:
            self.open = False

    def on_event(self, travel: float, sensor: int, colour: int) -> None:
        self.on_odometry(travel)
        obs = (sensor, colour)
        if self.alive is None:
            self.alive = [[i, self.direction, 1] for i, p in enumerate(self.pairs) if obs in p]
        elif self.open:
            self.alive = [[i, s, m + 1] for i, s, m in self.alive if obs in self.pairs[i]]
        else:
            d = self.direction
            survivors = []
            for i, s, m in self.alive:
                if m < len(self.pairs[i]):
                    continue
                j = i + d if s == d else i
                if 0 <= j < len(self.pairs) and obs in self.pairs[j]:
                    survivors.append([j, d, 1])
            self.alive = survivors
        self.group_travel = travel
        self.open = True
        if len(self.alive) == 1:
            self.declared = True

    @property
    def identified(self) -> bool:
        return self.declared and bool(self.alive)

    @property
    def failed(self) -> bool:
        return self.alive is not None and not self.alive

    def length(self) -> float | None:
        if not self.identified or not self.alive:
            return None
        return self.distinct[self.alive[0][0]] + self.travel - self.group_travel


def elimination_naive(cfg: WinchConfig, lengths: np.ndarray) -> tuple[float, float]:
    """(seconds, mean distance) of the naive filter on the same streams as evaluate()."""
    filt = NaiveElimination(cfg)
    began = time.perf_counter()
    distances = []
    for length in lengths:
        stream = simulate_events(cfg, float(length), max_travel=10.0)
        result = run_trial(filt, stream, float(length), 0.1)  # type: ignore[arg-type]
        distances.append(result.distance)
    return time.perf_counter() - began, float(np.mean(distances))


def main() -> None:
    cfg = config()
    events = event_list(cfg, 300)
    fast = robust_vectorised(cfg, events)
    slow = robust_naive(cfg, events[:20])
    lengths = 10 + 0.01 * np.arange(4001)
    began = time.perf_counter()
    results = evaluate(cfg, 'elimination', lengths)
    vectorised = time.perf_counter() - began
    began = time.perf_counter()
    elimination_cost(cfg, lengths)
    interval = time.perf_counter() - began
    naive, naive_mean = elimination_naive(cfg, lengths)
    odometry_us, fast_filter = odometry_cost(cfg, RobustFilter)
    plain_us, plain_filter = odometry_cost(cfg, PlainRobustFilter)
    same = (np.array_equal(fast_filter.score, plain_filter.score)
            and np.array_equal(fast_filter.L0, plain_filter.L0))
    print(json.dumps({
        'robust': {'hypotheses': int(tables_for(cfg).rho_max / 0.01), 'events': len(events),
                   'events_per_s': fast, 'naive_events_per_s': slow,
                   'speedup': fast / slow},
        'odometry': {'hypotheses': int(fast_filter.L0.size), 'step_m': 0.002,
                     'us_per_call': odometry_us, 'plain_us_per_call': plain_us,
                     'speedup': plain_us / odometry_us, 'same_state': bool(same)},
        'elimination_4001': {'seconds': vectorised, 'interval_seconds': interval,
                             'naive_seconds': naive, 'speedup_vs_naive': naive / vectorised,
                             'mean_distance': float(np.mean([r.distance for r in results])),
                             'naive_mean_distance': naive_mean},
    }, indent=2))


if __name__ == '__main__':
    main()
