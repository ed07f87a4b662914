"""Search for mark colour sequences that make automatic initialization short.

Two objectives, each the mean cable travel until identification over a grid of initial
lengths:

- ``elimination`` (clean data): on clean data the events seen from an initial length L
  depend only on the interval between successive event lengths that holds L, so one
  elimination run per interval gives the travel for every L of the grid
  (``elimination_cost``): ~150 runs instead of 4001, exactly the same numbers as
  ``initialization.evaluate``.
- ``noisy`` (sensors that misread and miss): the competitors that survive longest in the
  robust filter are the true length shifted by whole marks; they predict every event at the
  same travel, so only colours (and the ends of the cable) separate them.
  ``shift_evidence_cost`` accumulates the expected log-likelihood ratio of the truth against
  every whole-mark shift along the events of each interval and stops where the shifts'
  posterior mass falls below alpha. It is a fast deterministic stand-in for the robust filter
  (which it underestimates by ~0.2-0.4 m on paper29): a ranking, checked with ``init-cost``.

The search is a seeded simulated annealing over window-unique sequences (every window of
n colours once at most), starting from the plain De Bruijn sequence (or a given one);
moves: recolour one mark, swap two marks, reverse a segment, rotate the De Bruijn cycle,
swap two segments between visits of one (n-1)-window (keeps every window, so it walks
among full-length De Bruijn sequences, where the other moves rarely stay window-unique),
rotate a cyclic sequence, reverse the whole sequence.
"""
from __future__ import annotations

from dataclasses import dataclass
import logging
import math
import time
from typing import Any, Callable, Iterator, Sequence

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization import (RATE_FLOOR, EliminationFilter, run_trial,
                                               simulate_events, tables_for)
from cable_vernier.core.sequences import de_bruijn, de_bruijn_cycle, is_window_unique

logger = logging.getLogger(__name__)


def elimination_cost(config: WinchConfig, lengths: np.ndarray, direction: str = 'coil',
                     max_travel: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """(travel until identified, events needed) for each initial length; NaN travel when
    not identified within ``max_travel`` (clean data, the elimination filter)."""
    t = tables_for(config)
    lengths = np.asarray(lengths, dtype=float)
    sign = 1.0 if direction == 'coil' else -1.0
    filt = EliminationFilter(config)
    distance = np.full(lengths.size, np.nan)
    events = np.zeros(lengths.size, dtype=np.int64)
    for members, mid in intervals(config, lengths, direction):
        stream = simulate_events(config, mid, direction=direction,
                                 max_travel=t.rho_max + 1.0)
        result = run_trial(filt, stream, mid, tolerance=1e-6)
        if not result.identified:
            continue
        distance[members] = result.distance + sign * (lengths[members] - mid)
        events[members] = result.events
    distance[distance > max_travel + 1e-9] = np.nan
    return distance, events


def intervals(config: WinchConfig, lengths: np.ndarray, direction: str
              ) -> Iterator[tuple[np.ndarray, float]]:
    """(lengths in it, its midpoint) for each interval between successive event lengths that
    holds some of ``lengths``: on clean data every length of an interval sees the same
    events, the midpoint's shifted by the distance to it."""
    t = tables_for(config)
    d = t.distinct
    keys = interval_keys(d, lengths, direction)
    for key in np.unique(keys):
        low = d[key - 1] if key > 0 else 0.0
        high = d[key] if key < d.size else t.rho_max
        if high > low:
            yield keys == key, 0.5 * (low + high)


def interval_keys(distinct: np.ndarray, lengths: np.ndarray, direction: str) -> np.ndarray:
    """Index of the interval between event lengths that holds each initial length."""
    if direction == 'coil':
        return np.searchsorted(distinct, lengths - 1e-9, side='left')
    if direction == 'uncoil':
        return np.searchsorted(distinct, lengths + 1e-9, side='right')
    raise ValueError(f'direction must be coil or uncoil (got {direction!r})')


def shift_partners(config: WinchConfig) -> tuple[np.ndarray, np.ndarray]:
    """(shifts j, partner[i, k]): the pair on the same sensor as pair i, j_k marks further
    along the cable (rho + j_k dc), or -1 when the cable has no such mark. Exact ticks."""
    t = tables_for(config)
    dc_ticks = int(round(t.dc * t.scale))
    shifts = np.array([j for j in range(-t.marks, t.marks + 1) if j], dtype=np.int64)
    index = {(int(s), int(r)): i for i, (s, r) in enumerate(zip(t.sensor, t.rho_ticks))}
    partner = np.full((t.rho.size, shifts.size), -1, dtype=np.int64)
    for i, (s, r) in enumerate(zip(t.sensor, t.rho_ticks)):
        for k, j in enumerate(shifts):
            partner[i, k] = index.get((int(s), int(r) + int(j) * dc_ticks), -1)
    return shifts, partner


def shift_evidence_cost(config: WinchConfig, lengths: np.ndarray, misread: float = 0.05,
                        miss: float = 0.05, spurious: float = 0.01, alpha: float = 1e-6,
                        direction: str = 'coil', max_travel: float = 10.0, draws: int = 0,
                        seed: int = 0) -> np.ndarray:
    """Travel until the whole-mark shifts of the truth hold less than alpha of the posterior,
    for each initial length (``draws`` > 0: one row per noise draw); NaN when not within
    ``max_travel``.

    Evidence (nats) of the truth against a shift, per event: a detection scores its colour
    under both (right colour ln(1 - r), another ln(r/(C-1))); one the shift has no mark for
    (1 - miss) ln(1/spurious); a mark the shift predicts where the truth has none ln(1/miss);
    a shift that leaves the cable's physical range is dead. ``draws`` = 0 uses the expected
    evidence (deterministic, ~0.3 m under the robust filter on paper29); ``draws`` > 0 draws
    misses and misreads (seeded: every sequence sees the same draws, ~0.1 m under the
    filter). Spurious detections and timing are left out: a ranking of sequences, checked
    with ``init-cost --method robust``.
    """
    t = tables_for(config)
    r = max(misread, RATE_FLOOR)
    q = max(miss, RATE_FLOOR)
    colours = max(t.colours, 2)
    right, wrong = math.log(1 - r), math.log(r / (colours - 1))
    gain_colour = (1 - q) * ((1 - r) - r / (colours - 1)) * (right - wrong)
    gain_unexplained = (1 - q) * math.log(1 / max(spurious, RATE_FLOOR))
    gain_silent = math.log(1 / q)
    dead = 50.0
    threshold = alpha / (1 - alpha)
    shifts, partner = shift_partners(config)
    exists = partner >= 0
    partner_colour = np.where(exists, t.colour[np.maximum(partner, 0)], -1)
    # partner at shift -j: the truth's pair behind a competitor's pair (shifts symmetric)
    back = partner[:, ::-1]
    rng = np.random.default_rng(seed)
    rows_out = max(int(draws), 1)
    lengths = np.asarray(lengths, dtype=float)
    sign = 1.0 if direction == 'coil' else -1.0
    distance = np.full((rows_out, lengths.size), np.nan)
    for members, mid in intervals(config, lengths, direction):
        start = mid + shifts * t.dc                     # competitors' initial lengths
        alive = (start >= 0) & (start <= t.rho_max)
        count = int(alive.sum())
        if count == 0:
            continue
        travel = sign * (mid - t.rho)                   # where the truth passes each pair
        seen = np.nonzero((travel > 0) & (travel < max_travel))[0]
        colour = t.colour[seen]
        other = partner_colour[seen][:, alive]          # events x shifts
        has = exists[seen][:, alive]
        if draws > 0:
            missed = rng.random((draws, seen.size)) < q
            misread_now = rng.random((draws, seen.size)) < r
            step = rng.integers(1, colours, size=(draws, seen.size))
            index = np.searchsorted(t.palette, colour)
            observed = t.palette[np.where(misread_now, (index + step) % colours, index)]
            truth = np.where(observed == colour, right, wrong)
            shifted = np.where(observed[:, :, None] == other[None], right, wrong)
            gain = np.where(has[None], truth[:, :, None] - shifted, gain_unexplained)
            gain = np.where(missed[:, :, None], 0.0, gain)
        else:
            gain = np.where(has, np.where(other == colour[:, None], 0.0, gain_colour),
                            gain_unexplained)[None]
        blocks = [gain]
        where = [travel[seen]]
        for column, k in enumerate(np.nonzero(alive)[0]):
            # the competitor's own pairs with no truth pair behind them: a silent mark
            x = sign * (start[k] - t.rho)
            silent = (x > 0) & (x < max_travel) & (back[:, k] < 0)
            end = start[k] if direction == 'coil' else t.rho_max - start[k]
            extra = [(xs, gain_silent) for xs in x[silent]]
            if end < max_travel:
                extra.append((end, dead))               # it leaves the physical range
            if extra:
                block = np.zeros((rows_out, len(extra), count))
                block[:, :, column] = [g for _, g in extra]
                blocks.append(block)
                where.append(np.array([xs for xs, _ in extra]))
        at = np.concatenate(where)
        order = np.argsort(at, kind='stable')
        evidence = np.broadcast_to(np.concatenate(
            [np.broadcast_to(b, (rows_out,) + b.shape[1:]) for b in blocks], axis=1),
            (rows_out, at.size, count))
        mass = np.exp(-np.cumsum(evidence[:, order], axis=1)).sum(axis=2)
        reached = mass <= threshold
        for row in np.nonzero(reached.any(axis=1))[0]:
            found = at[order][int(reached[row].argmax())]
            distance[row, members] = found + sign * (lengths[members] - mid)
    distance[distance > max_travel + 1e-9] = np.nan
    return distance if draws > 0 else distance[0]


@dataclass(frozen=True)
class Geometry:
    """Everything but the sequence: mark spacing, sensor spacing, mast; or a whole winch
    configuration (``base``: palette, dead length, drum) whose sequence is replaced."""

    dc: Any = None
    dm: Any = None
    height: Any = None
    sensors: int | None = None
    base: WinchConfig | None = None

    def config(self, sequence: Sequence[int], window: int) -> WinchConfig:
        if self.base is not None:
            return self.base.with_sequence(list(sequence), window)
        return WinchConfig.from_geometry(list(sequence), self.dc, self.dm,
                                         height=self.height, sensors=self.sensors,
                                         window=window)


@dataclass(frozen=True)
class Objective:
    """What a sequence is scored on: ``elimination`` (clean data, exact) or ``noisy``
    (``shift_evidence_cost`` under these rates and alpha, ``draws`` noise draws per interval
    with ``seed``, the same for every sequence)."""

    kind: str = 'elimination'
    misread: float = 0.05
    miss: float = 0.05
    spurious: float = 0.01
    alpha: float = 1e-6
    max_travel: float = 10.0
    draws: int = 8
    seed: int = 0

    def __post_init__(self) -> None:
        if self.kind not in OBJECTIVES:
            raise ValueError(f'objective must be one of {OBJECTIVES} (got {self.kind!r})')
        if not 0.0 < self.alpha < 1.0:
            raise ValueError(f'alpha must be in (0, 1) (got {self.alpha!r})')
        for name in ('misread', 'miss', 'spurious'):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f'{name} must be in [0, 1)')
        if not self.max_travel > 0:
            raise ValueError('max_travel must be positive')
        if int(self.draws) != self.draws or self.draws < 0:
            raise ValueError('draws must be an integer >= 0')


OBJECTIVES = ('elimination', 'noisy')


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
          direction: str = 'coil', objective: Objective = Objective()) -> Score:
    config = geometry.config(sequence, window)
    if objective.kind == 'noisy':
        distance = shift_evidence_cost(config, lengths, objective.misread, objective.miss,
                                       objective.spurious, objective.alpha, direction,
                                       objective.max_travel, objective.draws,
                                       objective.seed).reshape(-1)
    else:
        distance, _ = elimination_cost(config, lengths, direction)
    ok = distance[~np.isnan(distance)]
    return Score(tuple(int(c) for c in sequence), float(ok.mean()) if ok.size else math.inf,
                 float(ok.max()) if ok.size else math.inf,
                 float(ok.var(ddof=1)) if ok.size > 1 else 0.0,
                 int(np.isnan(distance).sum()))


def swap_segments(sequence: list[int], window: int, rng: np.random.Generator) -> list[int]:
    """Swap the two stretches between three visits of one (window-1)-colour context.

    Every window of ``window`` colours is kept (each stretch starts and ends in the same
    context: an Euler-circuit transposition), so a De Bruijn sequence stays one. The
    sequence is returned unchanged when no context occurs three times.
    """
    n = window - 1
    seen: dict[tuple[int, ...], list[int]] = {}
    for p in range(len(sequence) - n + 1):
        seen.setdefault(tuple(sequence[p:p + n]), []).append(p)
    triples = [v for v in seen.values() if len(v) >= 3]
    if not triples or n == 0:
        return list(sequence)
    visits = triples[int(rng.integers(0, len(triples)))]
    a, b, c = sorted(int(v) for v in rng.choice(visits, size=3, replace=False))
    return sequence[:a] + sequence[b:c] + sequence[a:b] + sequence[c:]


def rotate_cyclic(sequence: list[int], window: int, rng: np.random.Generator) -> list[int]:
    """Another cut of a sequence that closes on itself (last window-1 = first window-1,
    as a linearised De Bruijn cycle); other sequences are returned unchanged."""
    n = window - 1
    period = len(sequence) - n
    if n <= 0 or period < 2 or sequence[:n] != sequence[period:]:
        return list(sequence)
    cycle = sequence[:period]
    k = int(rng.integers(1, period))
    rotated = cycle[k:] + cycle[:k]
    return rotated + rotated[:n]


def mutate(sequence: list[int], colours: int, window: int, rng: np.random.Generator,
           cycle: list[int]) -> list[int]:
    """One random move; the result may break window uniqueness (checked by the caller)."""
    seq = list(sequence)
    n = len(seq)
    # A full-length sequence (every window used once) stays window-unique only under the
    # window-keeping moves 4-6; the others would be rejected.
    full = n == colours ** window + window - 1
    move = int(rng.integers(4, 7)) if full else int(rng.integers(0, 7))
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
    elif move == 3:
        shift = int(rng.integers(1, len(cycle)))
        rotated = cycle[shift:] + cycle[:shift]
        seq = (rotated + rotated[:window - 1])[:n]
    elif move == 4:
        seq = swap_segments(seq, window, rng)
    elif move == 5:
        seq = rotate_cyclic(seq, window, rng)
    else:
        seq = seq[::-1]
    return seq


def search_sequence(colours: int, window: int, marks: int, geometry: Geometry,
                    lengths: np.ndarray, iterations: int = 500, budget: float = math.inf,
                    seed: int = 0, direction: str = 'coil',
                    progress: Callable[[int, Score, Score], None] | None = None,
                    objective: Objective = Objective(),
                    start: Sequence[int] | None = None,
                    temperature: float = 0.02) -> tuple[Score, Score, int]:
    """(baseline, best found, iterations done). The baseline, where the search starts, is
    ``start`` or the plain De Bruijn sequence. ``temperature``: the annealing's initial
    temperature as a fraction of the baseline's mean, falling linearly to zero. Seeded;
    stops at ``iterations`` or after ``budget`` seconds, whichever comes first."""
    rng = np.random.default_rng(seed)
    cycle = de_bruijn_cycle(colours, window)
    first = list(start) if start is not None else de_bruijn(colours, window, marks)
    baseline = score(first, window, geometry, lengths, direction, objective)
    current = best = baseline
    temperature = temperature * baseline.mean if math.isfinite(baseline.mean) else 1.0
    began = time.monotonic()
    done = 0
    for done in range(1, iterations + 1):
        if time.monotonic() - began > budget:
            done -= 1
            break
        candidate = mutate(list(current.sequence), colours, window, rng, cycle)
        if candidate == list(current.sequence) or not is_window_unique(candidate, window):
            continue
        trial = score(candidate, window, geometry, lengths, direction, objective)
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
