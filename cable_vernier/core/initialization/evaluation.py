"""The evaluation loop of ``cable-vernier init-cost`` and ``core.sequence_search``.

A trial feeds one simulated stream (odometry before each event and at each turning point) to
a reset filter until it declares, fails or the motion ends. Its ``distance`` is the cable
moved, ``sum |delta odometry|``, until the declaration (section 5.3's identification
distance); ``events`` the detections fed. A declaration is ``wrong`` when ``|length - true
length| > wrong_tolerance`` (the tables' resolution: a wrong association is off by at least
one event step). ``summarize``: counts, and mean, sample variance (ddof 1), min and max of
the distance over the identified trials.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Iterable, Sequence

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization.base import InitFilter
from cable_vernier.core.initialization.factory import make_filter
from cable_vernier.core.initialization.robust import RobustFilter
from cable_vernier.core.initialization.stream import (SimEvent, simulate_events, Stream,
                                                      StreamNoise)
from cable_vernier.core.initialization.tables import tables_for


@dataclass(frozen=True)
class TrialResult:
    initial_length: float
    identified: bool
    wrong: bool
    failed: bool
    distance: float          # cable moved (odometry path) until identification
    events: int              # detections fed until identification


def run_trial(filt: InitFilter, stream: Stream, initial_length: float,
              tolerance: float) -> TrialResult:
    """Feed a stream (odometry before each event and at each turning point) until the
    filter declares a length, fails, or the motion ends."""
    filt.reset()
    items: list[tuple[float, int, object]] = [(a, 1, w) for a, w in stream.turns]
    items += [(e.along, 0, e) for e in stream.events]
    items.sort(key=lambda item: (item[0], item[1]))
    path = 0.0
    last = 0.0
    fed = 0
    for _, kind, item in items:
        if kind == 0:
            assert isinstance(item, SimEvent)
            travel = item.travel
            true_now = item.true_length
        else:
            assert isinstance(item, float)
            travel = item
            true_now = initial_length + travel / stream.scale
        path += abs(travel - last)
        last = travel
        filt.on_odometry(travel)
        if kind == 0:
            filt.on_event(travel, item.sensor, item.colour)  # type: ignore[union-attr]
            fed += 1
        if filt.failed:
            break
        if filt.identified:
            length = filt.length()
            wrong = length is None or abs(length - true_now) > tolerance
            return TrialResult(initial_length, True, wrong, False, path, fed)
    return TrialResult(initial_length, False, False, filt.failed, path, fed)


@dataclass
class Summary:
    trials: int
    identified: int
    wrong: int
    unidentified: int
    distance: dict[str, float]
    events: dict[str, float]

    def as_dict(self) -> dict:
        return {'trials': self.trials, 'identified': self.identified, 'wrong': self.wrong,
                'unidentified': self.unidentified, 'distance': self.distance,
                'events': self.events}


def summarize(results: Iterable[TrialResult]) -> Summary:
    results = list(results)
    ok = [r for r in results if r.identified]
    dist = np.array([r.distance for r in ok])
    ev = np.array([r.events for r in ok])
    nan = float('nan')
    return Summary(
        trials=len(results), identified=len(ok), wrong=sum(r.wrong for r in results),
        unidentified=len(results) - len(ok),
        distance={'mean': float(dist.mean()) if dist.size else nan,
                  'variance': float(dist.var(ddof=1)) if dist.size > 1 else nan,
                  'min': float(dist.min()) if dist.size else nan,
                  'max': float(dist.max()) if dist.size else nan},
        events={'mean': float(ev.mean()) if ev.size else nan,
                'max': float(ev.max()) if ev.size else nan})


def wrong_tolerance(config: WinchConfig) -> float:
    """A declared length further than this from the truth is a wrong declaration: half the
    smallest step between event lengths (a wrong association is off by at least one)."""
    return tables_for(config).resolution


def trial_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of trial ``index`` of seed ``seed``: independent of chunking."""
    return np.random.default_rng([int(seed), int(index)])


def evaluate(config: WinchConfig, method: str, lengths: Sequence[float],
             direction: str = 'coil', noise: StreamNoise = StreamNoise(),
             seeds: Sequence[int] = (0,), max_travel: float = 10.0,
             params: dict | None = None, prior_offset: float | None = None,
             prior_sigma: float | None = None,
             progress: Callable[[int, int], None] | None = None,
             indices: Sequence[int] | None = None) -> list[TrialResult]:
    """Every initial length x every seed through a fresh stream; one filter reused.

    ``indices`` (positions in ``lengths``) evaluates only part of the grid, with the same
    random streams as the whole (for parallel runs).
    """
    params = dict(params or {})
    if prior_offset is not None and method != 'robust':
        raise ValueError('a prior is only used by the robust filter')
    filt = make_filter(method, config, **params)
    tolerance = wrong_tolerance(config)
    chosen = range(len(lengths)) if indices is None else indices
    total = len(chosen) * len(seeds)
    results = []
    done = 0
    for seed in seeds:
        for i in chosen:
            length = float(lengths[i])
            stream = simulate_events(config, length, direction=direction,
                                     max_travel=max_travel, noise=noise,
                                     rng=trial_rng(seed, i))
            if prior_offset is not None:
                assert isinstance(filt, RobustFilter)
                filt.params = replace(filt.params, prior_length=length + prior_offset,
                                      prior_sigma=prior_sigma)
            results.append(run_trial(filt, stream, length, tolerance))
            done += 1
            if progress is not None:
                progress(done, total)
    return results
