"""Optimal sensor spacing dm (and mark spacing dc) by sweeping eq. (4) (paper section 5.2).

For every dm of an exact decimal grid the whole event table is built at once with numpy in
integer ticks (1/scale metre, scale the least common denominator of dc, h and the grid), so
coincident events are found exactly and a sweep of 10,000 dm values for 84 marks and up to 15
sensors takes a fraction of a second. Per dm: the sensor count kmax (floor(h/dm) unless
given), rho_max, the number of distinct event lengths, the smallest Δρ and how often it
occurs, the mean Δρ and its sample variance (ddof 1, as the paper and ``EventTable``).
The mast is taken with the paper's dead length b = h - dm, i.e. eq. (4) with no offset.

Besides the paper's figures each candidate gets ``travel``: the mean cable travel from a
length drawn uniformly in [rho_min, rho_max] back to the previous event, sum(Δρ²)/(2 sum(Δρ))
= (mean² + population variance)/(2 mean). It is the mean distance over which the length is
interpolated from the encoder alone, so it combines the paper's two criteria (low mean, flat
distribution) into the figure that matters for accuracy.

Ranking rules (``RULES``), all ties broken by smaller dm:
- ``travel`` (default): smallest mean travel since the last event, then smallest variance.
  Unlike variance alone it does not favour dm multiples of dc (every event coincides with
  another, all steps equal dc: variance 0 but few events).
- ``variance``: smallest variance of Δρ, then smallest mean. The paper's choice within one
  sensor count ("for a given dc we shall consider as possible optimal values of dm the ones
  having the lowest variances", Table 2): a flat Δρ distribution.
- ``min``: smallest minimal Δρ, then the most occurrences of it, then mean, then variance.
- ``count``: the most occurrences of the minimal Δρ, then smallest minimal Δρ, then
  variance (Table 1's "maximal number of minimal Δρ").
- ``mean``: smallest mean Δρ (most events over the range), then variance.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
import logging
import math
from typing import Callable, Iterable

import numpy as np

log = logging.getLogger(__name__)

RULES = ('travel', 'variance', 'min', 'count', 'mean')
SENTINEL = np.iinfo(np.int64).max
CHUNK_ELEMENTS = 1 << 21   # lattice points per numpy chunk (16 MB of int64)
MAX_TABLE = 1 << 24        # marks x sensors of one dm (a 128 MB row): beyond, refuse


@dataclass(frozen=True)
class Candidate:
    """The Δρ statistics of one (dc, dm) geometry."""

    dc: Fraction
    dm: Fraction
    sensors: int
    rho_max: Fraction
    distinct: int
    min_delta: Fraction
    min_count: int
    mean: float
    variance: float
    travel: float

    def to_dict(self) -> dict:
        return {'dc': float(self.dc), 'dm': float(self.dm), 'sensors': self.sensors,
                'rho_max': float(self.rho_max), 'distinct': self.distinct,
                'min_delta': float(self.min_delta), 'min_count': self.min_count,
                'mean': self.mean, 'variance': self.variance, 'travel': self.travel}


def lcm_denominators(*values: Fraction) -> int:
    scale = 1
    for v in values:
        scale = scale * v.denominator // math.gcd(scale, v.denominator)
    return scale


def grid_count(low: Fraction, high: Fraction, step: Fraction) -> int:
    """Number of exact grid values low, low + step, ... <= high."""
    if step <= 0:
        raise ValueError('step must be positive')
    if high < low:
        raise ValueError(f'empty range [{float(low)}, {float(high)}]')
    return int((high - low) // step) + 1


@dataclass(eq=False)
class Sweep:
    """The statistics of eq. (4) for many dm at one dc (aligned numpy arrays).

    ``dm`` and ``rho_max``/``min_delta`` are int64 ticks of 1/``scale`` m; ``mean`` and
    ``variance``, ``travel`` are float metres and m^2 (NaN with fewer than two or three
    events).
    """

    dc: Fraction
    marks: int
    height: Fraction
    scale: int
    dm: np.ndarray
    sensors: np.ndarray
    rho_max: np.ndarray
    distinct: np.ndarray
    min_delta: np.ndarray
    min_count: np.ndarray
    mean: np.ndarray
    variance: np.ndarray
    travel: np.ndarray

    def __len__(self) -> int:
        return int(self.dm.size)

    def dm_metres(self) -> np.ndarray:
        return self.dm / self.scale

    def candidate(self, i: int) -> Candidate:
        return Candidate(
            dc=self.dc, dm=Fraction(int(self.dm[i]), self.scale),
            sensors=int(self.sensors[i]), rho_max=Fraction(int(self.rho_max[i]), self.scale),
            distinct=int(self.distinct[i]),
            min_delta=Fraction(int(self.min_delta[i]), self.scale),
            min_count=int(self.min_count[i]), mean=float(self.mean[i]),
            variance=float(self.variance[i]), travel=float(self.travel[i]))

    def index_of(self, dm: Fraction) -> int | None:
        ticks = Fraction(dm) * self.scale
        if ticks.denominator != 1:
            return None
        hits = np.flatnonzero(self.dm == int(ticks))
        return int(hits[0]) if hits.size else None

    def order(self, rule: str = 'travel') -> np.ndarray:
        """Indices of the sweep, best first, by ``rule`` (see the module docstring)."""
        if rule not in RULES:
            raise ValueError(f'unknown rule {rule!r} (expected one of {RULES})')
        usable = np.flatnonzero(self.distinct >= 3)
        var = self.variance[usable]
        travel = self.travel[usable]
        mean = self.mean[usable]
        mind = self.min_delta[usable]
        cnt = self.min_count[usable]
        dm = self.dm[usable]
        # np.lexsort sorts by the LAST key first.
        keys = {
            'travel': (dm, var, travel),
            'variance': (dm, mean, var),
            'min': (dm, var, mean, -cnt, mind),
            'count': (dm, var, mind, -cnt),
            'mean': (dm, var, mean),
        }[rule]
        return usable[np.lexsort(keys)]

    def ranked(self, rule: str = 'travel', top: int | None = None) -> list[Candidate]:
        order = self.order(rule)
        if top is not None:
            order = order[:top]
        return [self.candidate(int(i)) for i in order]

    def best_per_sensor_count(self, rule: str = 'travel') -> list[Candidate]:
        """The best dm for each sensor count present, ascending by sensor count."""
        best: dict[int, int] = {}
        for i in self.order(rule):
            best.setdefault(int(self.sensors[i]), int(i))
        return [self.candidate(best[s]) for s in sorted(best)]


def _chunk_stats(dc_t: int, dm_t: np.ndarray, kmax: np.ndarray, marks: int,
                 scale: int) -> tuple[np.ndarray, ...]:
    n = dm_t.size
    bmax = int(kmax.max())
    a = np.arange(marks, dtype=np.int64) * dc_t
    b = np.arange(bmax, dtype=np.int64)
    rho = a[None, :, None] + b[None, None, :] * dm_t[:, None, None]
    rho = np.where(b[None, None, :] >= kmax[:, None, None], SENTINEL, rho)
    rho[:, 0, 0] = SENTINEL           # (k1 = K, k = 1): rho = 0 is not an event
    rho = rho.reshape(n, marks * bmax)
    rho.sort(axis=1)
    points = (rho < SENTINEL).sum(axis=1)
    rows = np.arange(n)
    rho_min = rho[:, 0]
    rho_max = rho[rows, np.maximum(points - 1, 0)]
    d = np.diff(rho, axis=1)
    step = (rho[:, 1:] < SENTINEL) & (d > 0)
    steps = step.sum(axis=1)
    masked = np.where(step, d, SENTINEL)
    min_delta = masked.min(axis=1)
    min_count = (masked == min_delta[:, None]).sum(axis=1)
    min_delta = np.where(steps > 0, min_delta, 0)
    min_count = np.where(steps > 0, min_count, 0)
    with np.errstate(invalid='ignore', divide='ignore'):
        mean_t = (rho_max - rho_min) / steps
        dev = np.where(step, d - mean_t[:, None], 0.0)
        variance = (dev * dev).sum(axis=1) / (steps - 1) / (scale * scale)
        sizes = np.where(step, d, 0).astype(np.float64)
        travel = (sizes * sizes).sum(axis=1) / (2.0 * (rho_max - rho_min)) / scale
    mean = mean_t / scale
    mean = np.where(steps > 0, mean, np.nan)
    variance = np.where(steps > 1, variance, np.nan)
    travel = np.where(steps > 0, travel, np.nan)
    return rho_max, steps + (points > 0), min_delta, min_count, mean, variance, travel


def sweep_dm(dc: Fraction, marks: int, height: Fraction, dm_min: Fraction, dm_max: Fraction,
             dm_step: Fraction, sensors: int | None = None,
             progress: Callable[[int, int], None] | None = None) -> Sweep:
    """Eq. (4) statistics for dm = dm_min, dm_min + dm_step, ... <= dm_max (exact decimals).

    kmax = floor(height/dm), or ``sensors`` for every dm (then dm values whose sensors do not
    fit in the mast, sensors*dm > height, are left out).
    """
    dc, height = Fraction(dc), Fraction(height)
    dm_min, dm_max, dm_step = Fraction(dm_min), Fraction(dm_max), Fraction(dm_step)
    if dc <= 0 or height <= 0 or dm_min <= 0:
        raise ValueError('dc, height and dm_min must be positive')
    if marks < 1:
        raise ValueError('marks must be at least 1')
    count = grid_count(dm_min, dm_max, dm_step)
    scale = lcm_denominators(dc, height, dm_min, dm_step)
    dm_t = int(dm_min * scale) + np.arange(count, dtype=np.int64) * int(dm_step * scale)
    h_t = int(height * scale)
    if sensors is None:
        keep = dm_t <= h_t
        kmax = h_t // np.maximum(dm_t, 1)
    else:
        if sensors < 1:
            raise ValueError('sensors must be at least 1')
        keep = dm_t * sensors <= h_t
        kmax = np.full(count, sensors, dtype=np.int64)
    dm_t, kmax = dm_t[keep], kmax[keep]
    if dm_t.size == 0:
        raise ValueError('no dm of the sweep fits in the mast')
    if marks * int(kmax.max()) > MAX_TABLE:
        raise ValueError(f'{marks} marks x {int(kmax.max())} sensors is too large an event '
                         'table; raise dm_min')
    top = (marks - 1) * int(dc * scale) + int((kmax - 1).max()) * int(dm_t.max())
    if top >= 2 ** 62:
        raise ValueError(f'lengths too fine for int64 ticks (scale {scale} per metre)')
    dc_t = int(dc * scale)
    # One group per sensor count, so rows of few sensors are not padded to the largest.
    results = [np.empty(dm_t.size, dtype=np.int64) for _ in range(4)] + [
        np.empty(dm_t.size) for _ in range(3)]
    done = 0
    for k in np.unique(kmax):
        rows = np.flatnonzero(kmax == k)
        chunk = max(1, CHUNK_ELEMENTS // (marks * int(k)))
        for start in range(0, rows.size, chunk):
            part = rows[start:start + chunk]
            for out, arr in zip(results, _chunk_stats(dc_t, dm_t[part], kmax[part], marks,
                                                      scale)):
                out[part] = arr
            done += part.size
            if progress is not None:
                progress(done, int(dm_t.size))
    rho_max, distinct, min_delta, min_count, mean, variance, travel = results
    log.debug('swept %d dm values at dc %s (scale %d)', dm_t.size, dc, scale)
    return Sweep(dc, marks, height, scale, dm_t, kmax, rho_max, distinct, min_delta,
                 min_count, mean, variance, travel)


def default_dm_range(height: Fraction, sensors: int | None, step: Fraction,
                     max_sensors: int = 15) -> tuple[Fraction, Fraction]:
    """]h/(S+1), h/S] for S sensors (section 5.2), else [h/(max_sensors+1), h/2] on the grid.

    The lower end is rounded up and the upper end down to multiples of ``step``.
    """
    height, step = Fraction(height), Fraction(step)
    if sensors is not None:
        low = height / (sensors + 1)
        first = (low // step + 1) * step   # exclusive: h/(S+1) has S+1 sensors
        last = (height / sensors) // step * step
    else:
        first = math.ceil(height / (max_sensors + 1) / step) * step
        last = (height / 2) // step * step
    return Fraction(first), Fraction(last)


def sweep_dc(marks: int, height: Fraction, rho_target: Fraction, dc_values: Iterable[Fraction],
             dm_min: Fraction, dm_max: Fraction, dm_step: Fraction,
             sensors: int | None = None, rule: str = 'travel',
             progress: Callable[[int, int], None] | None = None) -> list[Candidate]:
    """For each dc, the best dm (by ``rule``) whose range rho_max reaches ``rho_target``.

    Returns one candidate per dc that can reach the target, ranked by the same rule.
    """
    rho_target = Fraction(rho_target)
    dcs = list(dc_values)
    best: list[Candidate] = []
    for n, dc in enumerate(dcs, 1):
        try:
            sweep = sweep_dm(dc, marks, height, dm_min, dm_max, dm_step, sensors)
        except ValueError:
            continue
        reach = sweep.rho_max >= math.ceil(rho_target * sweep.scale)
        for i in sweep.order(rule):
            if reach[i]:
                best.append(sweep.candidate(int(i)))
                break
        if progress is not None:
            progress(n, len(dcs))
    return rank_candidates(best, rule)


def rank_candidates(candidates: list[Candidate], rule: str = 'travel') -> list[Candidate]:
    """Candidates of several sweeps ranked with the same rule as ``Sweep.order``."""
    if rule not in RULES:
        raise ValueError(f'unknown rule {rule!r} (expected one of {RULES})')
    keys: dict[str, Callable[[Candidate], tuple]] = {
        'travel': lambda c: (c.travel, c.variance, c.dc, c.dm),
        'variance': lambda c: (c.variance, c.mean, c.dc, c.dm),
        'min': lambda c: (c.min_delta, -c.min_count, c.mean, c.variance, c.dc, c.dm),
        'count': lambda c: (-c.min_count, c.min_delta, c.variance, c.dc, c.dm),
        'mean': lambda c: (c.mean, c.variance, c.dc, c.dm),
    }
    usable = [c for c in candidates if c.distinct >= 3]
    return sorted(usable, key=keys[rule])


def grid(low: Fraction, high: Fraction, step: Fraction) -> list[Fraction]:
    """Exact decimal grid low, low + step, ... <= high."""
    low, high, step = Fraction(low), Fraction(high), Fraction(step)
    return [low + i * step for i in range(grid_count(low, high, step))]


@dataclass(frozen=True)
class VernierRatio:
    """A dm with dm/dc = p/q, q = p -+ 1: the closest fraction is 1/1 (section 5.2)."""

    dc: Fraction
    dm: Fraction
    p: int
    q: int
    sensors: int

    @property
    def min_delta(self) -> Fraction:
        """dc/q = |dm - dc|: the step from (k1, k) to (k1 + 1, k + 1)."""
        return self.dc / self.q


def vernier_ratios(dc: Fraction, height: Fraction, max_sensors: int = 15) -> list[VernierRatio]:
    """The dm of section 5.2 with the most minimal steps: dm = dc*p/(p - 1) or dc*p/(p + 1).

    With dm/dc = p/q and q = p -+ 1 (p, q >= 2) the fraction closest to dm/dc is 1/1, so
    the events of (k1, k) and (k1 + 1, k + 1) are dc/q apart for every pair in range: the
    largest possible number of minimal steps. Kept when q <= kmax = floor(h/dm) (the paper's
    "p - 1 lower or equal to the number of sensors") and 2 <= kmax <= max_sensors; when
    q < kmax some events also coincide (the paper's 23 for dm 2.4). Ascending by dm.
    """
    dc, height = Fraction(dc), Fraction(height)
    out = []
    for p in range(2, 4 * max_sensors + 2):
        for q in (p - 1, p + 1):
            if q < 2:
                continue
            dm = dc * p / q
            if dm > height:
                continue
            kmax = int(height // dm)
            if 2 <= kmax <= max_sensors and q <= kmax:
                out.append(VernierRatio(dc, dm, p, q, kmax))
    return sorted(out, key=lambda r: r.dm)
