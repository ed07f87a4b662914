"""Automatic initialization of the cable length from sensor events (paper sections 3, 5.3).

At power-up only drum increments are known. A filter is fed, in time order, the odometry
``travel`` (signed change of the cable length since the filter started, m: negative while
coiling) and sensor events (sensor 1..kmax, colour id, travel at the event). It reports the
hypotheses still alive and, once one is certain, the identified length.

Three filters share that interface (``make_filter``):

- ``window`` (section 3): n successive colours seen by one sensor identify the mark.
- ``elimination`` (section 5.3 as written): hypotheses from the first event's sensor and
  colour; each next event must have the sensor and colour predicted by the hypothesis, or
  the hypothesis is removed. Events at the same travel (coincident rho) are one observation.
- ``robust``: a likelihood over the initial length on a fine grid, with misread, missed and
  spurious detections and a relative odometry error; uses the travel between events and the
  absence of predicted events as evidence; any motion (coil, pay out, stop, reverse). It
  declares only when the posterior of the best hypothesis reaches 1 - alpha, and ends
  ``failed`` when no hypothesis explains the data under its error model.

Also here: a small event-stream simulator (``simulate_events``) and the evaluation loop
used by ``cable-vernier init-cost`` (``evaluate``). The physical winch simulator is
``core/simulator.py``; this one only draws detections.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from functools import lru_cache
import logging
import math
from typing import Callable, Iterable, Sequence

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.events import EventTable

logger = logging.getLogger(__name__)

METHODS = ('window', 'elimination', 'robust')
# Rates are floored so that the clean model (0, 0, 0) stays a finite likelihood: one
# contradiction then costs ~20 nats, far below any alpha, which is elimination.
RATE_FLOOR = 1e-9


# -------------------------------------------------------------------------------------
# Geometry tables shared by the filters (computed once per configuration)
# -------------------------------------------------------------------------------------
class InitTables:
    """Event table of a configuration laid out for the filters.

    ``rho`` (float m, ascending, one entry per (mark, sensor) pair), ``sensor``, ``colour``;
    ``distinct`` (float m) and, per distinct length, a boolean row over (sensor, colour)
    codes (``codes``) with the number of pairs (``multiplicity``).
    """

    def __init__(self, config: WinchConfig) -> None:
        table = EventTable.from_config(config)
        self.table = table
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
        self.distinct_ticks: np.ndarray = table.distinct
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
        self.rho_min = float(self.distinct[0])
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
        if i < 0 or i >= self.distinct.size:
            return None
        return (float(self.distinct[i]), int(self.first_sensor[i]),
                int(self.first_colour[i]))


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


# -------------------------------------------------------------------------------------
# The interface
# -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Hypothesis:
    """One candidate: current cable length, posterior probability, next predicted event
    (rho, sensor, colour) in the current direction of motion (None: none predicted)."""

    length: float
    probability: float
    next_event: tuple[float, int, int] | None


class InitFilter(ABC):
    """Common interface of the initialization filters (see the module docstring)."""

    method = 'base'

    def __init__(self, config: WinchConfig) -> None:
        self.config = config
        self.tables = tables_for(config)
        self.reset()

    @abstractmethod
    def reset(self) -> None:
        """Forget everything: travel 0 is the current position."""

    def on_odometry(self, travel: float) -> None:
        """Travel (m, signed change of the cable length since the start) from the encoder."""
        self.motion(check_travel(travel))

    def motion(self, travel: float) -> None:
        """What the paper's filters do with a (checked) travel: they override this."""
        raise NotImplementedError

    @abstractmethod
    def on_event(self, travel: float, sensor: int, colour: int) -> None:
        """A mark centre seen by ``sensor`` (1-based) with ``colour`` at odometry ``travel``."""

    @property
    @abstractmethod
    def identified(self) -> bool:
        """A length has been declared (and not contradicted since)."""

    @property
    @abstractmethod
    def failed(self) -> bool:
        """No hypothesis explains the events: the length is unidentified, never guessed."""

    @abstractmethod
    def initial_length(self) -> float | None:
        """The identified length at travel 0, else None."""

    @abstractmethod
    def hypotheses(self) -> list[Hypothesis]:
        """Alive hypotheses, most probable first."""

    def length(self) -> float | None:
        """The identified current length (at the latest travel), else None."""
        start = self.initial_length()
        return None if start is None else start + self.travel

    # Used by sigma() of the paper's filters, which have no error model of their own.
    event_sigma = 0.005
    odometry_sigma_rel = 0.01

    def sigma(self) -> float | None:
        """Standard deviation of ``length()``, m (None until identified): a detection's
        position error plus 1 % of the travel since the identifying event."""
        if not self.identified:
            return None
        return self.event_sigma + self.odometry_sigma_rel * abs(self.travel - self.anchor_travel)

    anchor_travel: float = 0.0

    travel: float = 0.0

    def check_sensor(self, sensor: int) -> int:
        if isinstance(sensor, bool) or int(sensor) != sensor:
            raise ValueError(f'sensor must be an integer (got {sensor!r})')
        value = int(sensor)
        if not 1 <= value <= self.tables.sensors:
            raise ValueError(f'sensor {value} is not in 1..{self.tables.sensors}')
        return value


# -------------------------------------------------------------------------------------
# Section 3: a window of n colours seen by one sensor
# -------------------------------------------------------------------------------------
class WindowFilter(InitFilter):
    """Section 3: the first sensor to see n successive marks identifies its last mark.

    Marks pass a sensor in increasing mark number while coiling (rho decreasing), so the
    colours seen are the sequence read forwards; paying out reads it backwards. A reversal
    restarts every sensor's run (the marks would be seen again). A window absent from the
    sequence, or a mark that cannot be at that sensor, ends ``failed``.
    """

    method = 'window'

    def reset(self) -> None:
        self.travel = 0.0
        self.direction = 0
        self.runs: list[list[int]] = [[] for _ in range(self.tables.sensors)]
        self.last_travel: list[float] = [0.0] * self.tables.sensors
        self._failed = False
        self._initial: float | None = None
        self.sensor_used: int | None = None

    def motion(self, travel: float) -> None:
        d = direction_of(travel - self.travel)
        if d != 0 and self.direction != 0 and d != self.direction:
            self.runs = [[] for _ in range(self.tables.sensors)]
        if d != 0:
            self.direction = d
        self.travel = travel

    def on_event(self, travel: float, sensor: int, colour: int) -> None:
        travel = check_travel(travel)
        sensor = self.check_sensor(sensor)
        self.motion(travel)
        if self._initial is not None or self._failed:
            return
        if self.direction == 0:
            self.direction = -1     # no motion seen yet: the paper's procedure coils
        run = self.runs[sensor - 1]
        run.append(int(colour))
        self.last_travel[sensor - 1] = travel
        n = self.tables.window
        if len(run) < n:
            return
        seen = run[-n:] if self.direction < 0 else run[-n:][::-1]
        marks = self.matches(seen)
        if len(marks) != 1:
            # A unique-window sequence has at most one match: none means impossible data.
            self._failed = True
            logger.info('window %s of sensor %d is not on the cable', seen, sensor)
            return
        first = marks[0]
        mark = first + n - 1 if self.direction < 0 else first
        t = self.tables
        rho = (t.marks - mark) * t.dc + (sensor - 1) * t.dm + t.offset
        if rho <= 0 or rho > t.rho_max + 1e-9:
            self._failed = True
            return
        self._initial = rho - travel
        self.anchor_travel = travel
        self.sensor_used = sensor

    def matches(self, colours: Sequence[int]) -> list[int]:
        """1-based first marks of the windows equal to ``colours`` (read forwards)."""
        seq = self.tables.sequence
        n = len(colours)
        if n > seq.size:
            return []
        windows = np.lib.stride_tricks.sliding_window_view(seq, n)
        hits = np.nonzero((windows == np.asarray(colours)).all(axis=1))[0]
        return [int(h) + 1 for h in hits]

    @property
    def identified(self) -> bool:
        return self._initial is not None

    @property
    def failed(self) -> bool:
        return self._failed

    def initial_length(self) -> float | None:
        return self._initial

    def hypotheses(self) -> list[Hypothesis]:
        t = self.tables
        if self._failed:
            return []
        d = self.direction if self.direction != 0 else -1
        if self._initial is not None:
            x = self._initial + self.travel
            return [Hypothesis(x, 1.0, t.next_pair(x, d))]
        # Candidates of the sensor with the longest run: marks whose colours fit it.
        best = max(range(t.sensors), key=lambda k: len(self.runs[k]))
        run = self.runs[best][-(t.window - 1):] if self.runs[best] else []
        if not run:
            return []
        seen = run if d < 0 else run[::-1]
        out = []
        for first in self.matches(seen):
            mark = first + len(seen) - 1 if d < 0 else first
            rho = (t.marks - mark) * t.dc + best * t.dm + t.offset
            if rho <= 0:
                continue
            x = rho + self.travel - self.last_travel[best]
            nxt_mark = mark + 1 if d < 0 else mark - 1
            nxt = None
            if 1 <= nxt_mark <= t.marks:
                nxt = (rho + d * t.dc, best + 1, int(t.sequence[nxt_mark - 1]))
            out.append((x, nxt))
        p = 1.0 / len(out) if out else 0.0
        return [Hypothesis(x, p, nxt) for x, nxt in out]


# -------------------------------------------------------------------------------------
# Section 5.3: elimination by the predicted sensor and colour of the next event
# -------------------------------------------------------------------------------------
class EliminationFilter(InitFilter):
    """Section 5.3 as written, vectorised over hypotheses.

    A hypothesis is a distinct event length (index into ``tables.distinct``) and the side of
    it the cable is on. The first event creates one hypothesis per distinct length having
    that (sensor, colour). Each later event must belong to the hypothesis' next distinct
    length in the direction of motion; events at the same travel (within
    ``coincidence_tolerance``) are one observation, which must contain every pair of that
    length. Odometry is used only for the direction and for grouping coincident events.
    """

    method = 'elimination'

    def __init__(self, config: WinchConfig, coincidence_tolerance: float = 1e-3) -> None:
        self.coincidence_tolerance = float(coincidence_tolerance)
        super().__init__(config)

    def reset(self) -> None:
        self.travel = 0.0
        self.direction = 0
        self.started = False
        self.index = np.zeros(0, dtype=np.int64)
        self.side = np.zeros(0, dtype=np.int64)
        self.matched = np.zeros(0, dtype=np.int64)
        self.group_travel = 0.0
        self.group_open = False
        self.group_codes: set[int] = set()
        self.events = 0
        self._declared: int | None = None
        self._failed = False

    def motion(self, travel: float) -> None:
        d = direction_of(travel - self.travel)
        if d != 0:
            self.direction = d
        self.travel = travel
        if abs(travel - self.group_travel) > self.coincidence_tolerance:
            # Moved away: a later event at the same travel (after a reversal) is new.
            self.group_open = False

    def on_event(self, travel: float, sensor: int, colour: int) -> None:
        travel = check_travel(travel)
        sensor = self.check_sensor(sensor)
        if self._failed:
            return
        t = self.tables
        code = t.observed_code(sensor, int(colour))
        self.events += 1
        same_group = self.started and self.group_open and \
            abs(travel - self.group_travel) <= self.coincidence_tolerance
        if same_group:
            self.motion(travel)
            if code is not None and code in self.group_codes:
                return      # the same detection twice: no new information
            self.add_to_group(code)
        else:
            d = direction_of(travel - (self.group_travel if self.started else 0.0))
            self.motion(travel)
            if d == 0:
                d = self.direction if self.direction != 0 else -1
            if not self.started:
                self.start(code, d, travel)
            else:
                self.next_group(code, d, travel)
        self.check()

    def start(self, code: int | None, d: int, travel: float) -> None:
        t = self.tables
        self.started = True
        self.group_travel = travel
        self.group_open = True
        self.group_codes = set()
        if code is None:
            self.index = np.zeros(0, dtype=np.int64)
        else:
            self.index = np.nonzero(t.codes[:, code])[0]
            self.group_codes.add(code)
        self.side = np.full(self.index.size, d, dtype=np.int64)
        self.matched = np.ones(self.index.size, dtype=np.int64)

    def add_to_group(self, code: int | None) -> None:
        t = self.tables
        if code is None:
            keep = np.zeros(self.index.size, dtype=bool)
        else:
            keep = t.codes[self.index, code]
            self.group_codes.add(code)
        self.keep(keep)
        self.matched += 1

    def next_group(self, code: int | None, d: int, travel: float) -> None:
        t = self.tables
        # The previous observation must have contained every pair of its length.
        complete = self.matched >= t.multiplicity[self.index]
        self.keep(complete)
        nxt = np.where(self.side == d, self.index + d, self.index)
        inside = (nxt >= 0) & (nxt < t.distinct.size)
        self.index = nxt
        self.keep(inside)
        self.side = np.full(self.index.size, d, dtype=np.int64)
        self.matched = np.zeros(self.index.size, dtype=np.int64)
        self.group_travel = travel
        self.group_open = True
        self.group_codes = set()
        self.add_to_group(code)

    def keep(self, mask: np.ndarray) -> None:
        self.index = self.index[mask]
        self.side = self.side[mask]
        self.matched = self.matched[mask]

    def check(self) -> None:
        if self.index.size == 0:
            self._failed = True
            self._declared = None
            return
        if self.index.size == 1 and self._declared is None:
            self._declared = int(self.index[0])
            self.anchor_travel = self.group_travel

    @property
    def identified(self) -> bool:
        return self._declared is not None and not self._failed

    @property
    def failed(self) -> bool:
        return self._failed

    def initial_length(self) -> float | None:
        if not self.identified:
            return None
        rho = float(self.tables.distinct[int(self.index[0])])
        return rho - self.group_travel

    def hypotheses(self) -> list[Hypothesis]:
        t = self.tables
        if self._failed or not self.started:
            return []
        d = self.direction if self.direction != 0 else -1
        p = 1.0 / self.index.size
        out = []
        for i, side in zip(self.index.tolist(), self.side.tolist()):
            rho = float(t.distinct[i])
            nxt = i + d if side == d else i
            event = None
            if 0 <= nxt < t.distinct.size:
                event = (float(t.distinct[nxt]), int(t.first_sensor[nxt]),
                         int(t.first_colour[nxt]))
            out.append(Hypothesis(rho + self.travel - self.group_travel, p, event))
        return out


# -------------------------------------------------------------------------------------
# Beyond the paper: a likelihood filter over the initial length
# -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RobustParams:
    """Error model and decision rule of the robust filter.

    misread: probability that a detected mark reports another colour (uniform among the
    others). miss: probability that a mark passing a sensor is not detected. spurious:
    fraction of detections that are not a mark at all (any sensor, any colour, anywhere).
    odometry_sigma_rel: relative standard deviation of the travel (drum radius error).
    event_sigma: standard deviation of the position of a detection, m. alpha: a length is
    declared when the posterior of the best hypothesis is at least 1 - alpha.
    prior_length / prior_sigma: warm start (length at travel 0 saved before a restart);
    prior_outlier is the probability that this prior is wrong (the cable moved while
    off), so the prior is a Gaussian mixed with a uniform: it can favour a length by a
    bounded ratio only, the events must fit it and bring the rest. Given a wrong prior the
    wrong declarations are bounded by ``prior_confirm`` (None: not checked): the events alone
    (flat prior) must give the hypothesis 1 - prior_confirm. At least
    ``prior_min_matches`` detections must be matched with their colour.
    grid_step: spacing of the initial-length grid, m. prune: hypotheses more than this
    many nats below the best are dropped. length_min / length_max: what is known of the
    initial length (default the physical range 0..rho_max). fail_p: the data are declared
    impossible (``failed``) when the best hypothesis needs more errors than its model allows at
    this tail probability.
    """

    misread: float = 0.05
    miss: float = 0.05
    spurious: float = 0.01
    odometry_sigma_rel: float = 0.01
    alpha: float = 1e-6
    prior_length: float | None = None
    prior_sigma: float | None = None
    prior_outlier: float = 0.01
    prior_min_matches: int = 1
    prior_confirm: float | None = 1e-4
    event_sigma: float = 0.005
    grid_step: float = 0.01
    prune: float = 50.0
    fail_p: float = 1e-9
    length_min: float | None = None
    length_max: float | None = None

    def __post_init__(self) -> None:
        for name in ('misread', 'miss', 'spurious'):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f'{name} must be in [0, 1) (got {value!r})')
        if not 0.0 < self.alpha < 1.0:
            raise ValueError(f'alpha must be in (0, 1) (got {self.alpha!r})')
        for name in ('odometry_sigma_rel',):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'{name} must be >= 0')
        for name in ('event_sigma', 'grid_step', 'prune'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'{name} must be positive')
        if (self.prior_length is None) != (self.prior_sigma is None):
            raise ValueError('give both prior_length and prior_sigma, or neither')
        if self.prior_sigma is not None and not self.prior_sigma > 0:
            raise ValueError('prior_sigma must be positive')
        if self.prior_length is not None and not math.isfinite(self.prior_length):
            raise ValueError('prior_length must be finite')
        if not 0.0 < self.prior_outlier < 1.0:
            raise ValueError('prior_outlier must be in (0, 1)')
        if self.prior_confirm is not None and not 0.0 < self.prior_confirm < 1.0:
            raise ValueError('prior_confirm must be in (0, 1) or None')
        if int(self.prior_min_matches) != self.prior_min_matches or self.prior_min_matches < 1:
            raise ValueError('prior_min_matches must be an integer >= 1')
        if (self.length_min is not None and self.length_max is not None
                and not self.length_min < self.length_max):
            raise ValueError('length_min must be below length_max')

    @classmethod
    def clean(cls, **kwargs: float) -> 'RobustParams':
        """The error-free model (rates floored at 1e-9): behaves like elimination."""
        return cls(misread=0.0, miss=0.0, spurious=0.0, **kwargs)  # type: ignore[arg-type]


@dataclass
class Observation:
    travel: float
    sensor: int
    colour: int
    path: float


def poisson_tail(k: float, mean: float) -> float:
    """P(X >= k) for X ~ Poisson(mean), accurate far into the tail."""
    if k <= 0:
        return 1.0
    if mean <= 0:
        return 0.0
    k_int = int(math.ceil(k))

    def term(j: int) -> float:
        return math.exp(-mean + j * math.log(mean) - math.lgamma(j + 1))

    if k_int > mean:
        # Upper tail summed directly (terms fall off quickly beyond the mean).
        total = 0.0
        for j in range(k_int, k_int + 400):
            t = term(j)
            total += t
            if t < total * 1e-16:
                break
        return min(1.0, total)
    return max(0.0, 1.0 - sum(term(j) for j in range(k_int)))


class RobustFilter(InitFilter):
    """Posterior over the initial length L0 on a grid, scored against an error model.

    Each grid point is a hypothesis about L0 (the length at travel 0). Its log-likelihood
    ratio against "every detection is spurious" is the sum over the (mark, sensor) pairs
    its path has crossed of log q (the mark was missed) plus, for a detection matched to a
    crossing (same sensor, within a gate of the predicted position), the gain
    log(1 + (1-q) g / (q lambda)), g being the colour probability times the Gaussian of the
    position error. Crossings are charged one gate after they are passed, so a detection
    slightly late is not a miss. Hypotheses far below the best are pruned. The posterior of
    the best hypothesis is the mass of the grid points around it.
    """

    method = 'robust'

    def __init__(self, config: WinchConfig, params: RobustParams | None = None) -> None:
        self.params = params if params is not None else RobustParams()
        super().__init__(config)

    # Set-up ------------------------------------------------------------------------------
    def reset(self) -> None:
        p = self.params
        t = self.tables
        self.q = max(p.miss, RATE_FLOOR)
        self.r = max(p.misread, RATE_FLOOR)
        spurious = max(p.spurious, RATE_FLOOR)
        self.log_q = math.log(self.q)
        # Spurious detections per metre of travel, per (sensor, colour).
        rate = spurious / (1.0 - spurious) * t.pairs_per_metre
        self.spurious_density = rate / (t.sensors * t.colours)
        self.spurious_rate = rate
        self.colour_ok = math.log(1.0 - self.r)
        self.colour_bad = math.log(self.r / max(t.colours - 1, 1))
        step = p.grid_step
        low = 0.0 if p.length_min is None else max(0.0, p.length_min)
        high = t.rho_max if p.length_max is None else min(t.rho_max, p.length_max)
        self.L0 = np.arange(low + step / 2, high + step / 2, step)
        self.prior = self.log_prior(self.L0)
        self.score = self.prior.copy()
        n = self.L0.size
        self.charged = np.zeros(n, dtype=np.int64)      # crossings charged, current segment
        self.crossed = np.zeros(n, dtype=np.int64)      # crossings charged, all segments
        self.assoc = np.zeros(n, dtype=np.int64)        # detections matched to a crossing
        self.misread = np.zeros(n, dtype=np.int64)      # ... with another colour
        self.travel = 0.0
        self.path = 0.0
        self.direction = 0
        self.segment_start = 0.0
        self.observations: list[Observation] = []
        self._declared: tuple[float, float, float] | None = None  # (rho, travel, L0)
        self._failed = False
        self._posterior = 0.0
        self.pruned_mass = 0.0
        # Odometry alone mostly changes nothing: ``_version`` counts the changes of the
        # scores and of the hypothesis set, and ``_quiet`` keeps what the last full update
        # concluded while they stay the same (see ``update``).
        self._version = 0
        self._quiet: tuple[int, int, int, int] | None = None
        self._segment = 0
        self._edges: tuple[int, np.ndarray, float, np.ndarray] | None = None

    def log_prior(self, L0: np.ndarray) -> np.ndarray:
        p = self.params
        if p.prior_length is None or p.prior_sigma is None:
            return np.zeros(L0.size)
        span = max(float(L0[-1] - L0[0]), self.params.grid_step) if L0.size else 1.0
        z = (L0 - p.prior_length) / p.prior_sigma
        gauss = np.exp(-0.5 * z * z) / (p.prior_sigma * math.sqrt(2 * math.pi))
        return np.log((1 - p.prior_outlier) * gauss + p.prior_outlier / span)

    def sigma_now(self) -> float:
        p = self.params
        return math.sqrt(p.event_sigma ** 2 + (p.odometry_sigma_rel * self.path) ** 2
                         + p.grid_step ** 2 / 4)

    def gate(self) -> float:
        # Never wider than a quarter of the mark spacing, so that one detection cannot be
        # matched to two marks of its sensor.
        return min(5.0 * self.sigma_now(), self.tables.dc / 4)

    # Crossings -----------------------------------------------------------------------
    def count_between(self, a: float, b: float) -> np.ndarray:
        """Pairs with rho in (L0 + min(a,b), L0 + max(a,b)] for every hypothesis."""
        lo, hi = (a, b) if a <= b else (b, a)
        rho = self.tables.rho
        n = self.L0.size
        # searchsorted(rho, L0 + x, 'right') (how many rho <= each key) with the same
        # comparisons, but the ~200 rho searched among the ~6000 sorted keys: bincount of
        # the first key >= each rho, cumulated; both bounds in one cumulative sum.
        above_lo = np.bincount(np.searchsorted(self.L0 + lo, rho, side='left'), minlength=n + 1)
        above_hi = np.bincount(np.searchsorted(self.L0 + hi, rho, side='left'), minlength=n + 1)
        return np.cumsum((above_hi - above_lo)[:n])

    def charge_segment(self, end: float) -> None:
        """Charge the crossings of the current segment up to travel ``end``."""
        d = self.direction
        if d == 0:
            return
        if (end - self.segment_start) * d <= 0:
            self._edges = None
            self.charge(np.zeros(self.L0.size, dtype=np.int64) - self.charged)
            return
        # edges[j]: the first hypothesis whose L0 + end reaches pair j (L0 ascending). Those
        # between the previous edges and these crossed pair j since the last charge: the
        # same comparisons as count_between, done on ~200 pairs instead of every hypothesis.
        edges = np.searchsorted(self.L0 + end, self.tables.rho, side='left')
        cache = self._edges
        self._edges = (self._segment, self.L0, end, edges)
        if (cache is None or cache[0] != self._segment or cache[1] is not self.L0
                or (end - cache[2]) * d < 0):
            self.charge(self.count_between(self.segment_start, end) - self.charged)
            return
        first, stop = (cache[3], edges) if d < 0 else (edges, cache[3])
        crossed = stop > first
        if not crossed.any():
            return
        starts = first[crossed]
        runs = stop[crossed] - starts
        # every index of every run [start, stop), run after run
        offsets = np.arange(int(runs.sum())) - np.repeat(np.cumsum(runs) - runs, runs)
        hypotheses, times = np.unique(np.repeat(starts, runs) + offsets, return_counts=True)
        # Only these hypotheses change: the others would add log_q * 0 (no change).
        self.score[hypotheses] += self.log_q * times
        self.crossed[hypotheses] += times
        self.charged[hypotheses] += times
        self._version += 1

    def charge(self, new: np.ndarray) -> None:
        if np.any(new):
            self.score += self.log_q * new
            self.crossed += new
            self.charged = self.charged + new
            self._version += 1

    def move(self, travel: float) -> None:
        d = direction_of(travel - self.travel)
        if d == 0:
            return
        if self.direction != 0 and d != self.direction:
            # Reversal: the finished segment is charged in full, a new one starts.
            self.charge_segment(self.travel)
            self.segment_start = self.travel
            self.charged = np.zeros(self.L0.size, dtype=np.int64)
            self._segment += 1
        self.direction = d
        self.path += abs(travel - self.travel)
        self.travel = travel
        self.charge_segment(travel - d * self.gate())
        # Hypotheses that would have left the physical range are impossible (L0 ascending:
        # when the first and the last are inside, all are).
        margin = self.gate()
        L0 = self.L0
        top = self.tables.rho_max + margin
        if L0.size and L0[0] + travel >= -margin and L0[-1] + travel <= top:
            return
        x = L0 + travel
        self.keep((x >= -margin) & (x <= top))

    # Interface -----------------------------------------------------------------------
    def on_odometry(self, travel: float) -> None:
        if self._failed:
            return
        self.move(check_travel(travel))
        self.update()

    def on_event(self, travel: float, sensor: int, colour: int) -> None:
        travel = check_travel(travel)
        sensor = self.check_sensor(sensor)
        if self._failed:
            return
        self.move(travel)
        self.observations.append(Observation(travel, sensor, int(colour), self.path))
        if self.L0.size:
            matched, good, gain = self.match(self.L0, travel, sensor, int(colour))
            self.score += gain
            self.assoc += matched
            self.misread += matched & ~good
            self._version += 1
        self.update()

    def match(self, L0: np.ndarray, travel: float, sensor: int,
              colour: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each hypothesis: detection matched?, right colour?, log-likelihood gain."""
        rho = self.tables.by_sensor_rho[sensor - 1]
        colours = self.tables.by_sensor_colour[sensor - 1]
        x = L0 + travel
        if rho.size == 0:
            zeros = np.zeros(L0.size, dtype=bool)
            return zeros, zeros, np.zeros(L0.size)
        j = np.searchsorted(rho, x)
        lo = np.clip(j - 1, 0, rho.size - 1)
        hi = np.clip(j, 0, rho.size - 1)
        nearest = np.where(np.abs(x - rho[lo]) <= np.abs(x - rho[hi]), lo, hi)
        error = x - rho[nearest]
        sigma = self.sigma_now()
        matched = np.abs(error) <= self.gate()
        good = colours[nearest] == colour
        log_colour = np.where(good, self.colour_ok, self.colour_bad)
        log_g = (log_colour - 0.5 * (error / sigma) ** 2
                 - math.log(sigma * math.sqrt(2 * math.pi)))
        ratio = math.log(1 - self.q) - math.log(self.q * self.spurious_density) + log_g
        gain = np.where(matched, np.logaddexp(0.0, ratio), 0.0)
        return matched, good, gain

    def keep(self, mask: np.ndarray) -> None:
        if mask.all():
            return
        self._version += 1
        self.L0 = self.L0[mask]
        self.score = self.score[mask]
        self.prior = self.prior[mask]
        self.charged = self.charged[mask]
        self.crossed = self.crossed[mask]
        self.assoc = self.assoc[mask]
        self.misread = self.misread[mask]

    def expected_errors(self, i: int) -> tuple[float, float]:
        """(errors needed by hypothesis i, errors its model expects)."""
        n_obs = len(self.observations)
        assoc = int(self.assoc[i])
        missed = max(0, int(self.crossed[i]) - assoc)
        unmatched = max(0, n_obs - assoc)
        errors = missed + int(self.misread[i]) + unmatched
        expected = (self.q * max(int(self.crossed[i]), assoc) + self.r * assoc
                    + self.spurious_rate * self.path)
        return float(errors), float(expected)

    def unchanged_since_last_update(self) -> bool:
        """Whether a full update would conclude what the last one did.

        True when neither the scores nor the hypotheses changed since an update that
        declared, or that found the posterior below 1 - alpha and the hypotheses within the
        declaration radius are still the same. The path may have grown meanwhile: that only
        raises the errors the model expects (the failure test gets easier to pass) and
        widens the radius (checked at the ends of the cluster).
        """
        quiet = self._quiet
        if quiet is None or quiet[0] != self._version:
            return False
        if self._declared is not None:
            return True
        _, b, first, last = quiet
        L0 = self.L0
        centre = L0[b]
        radius = min(self.tables.resolution, 8.0 * self.sigma_now())
        return (abs(L0[first] - centre) <= radius and abs(L0[last] - centre) <= radius
                and (first == 0 or abs(L0[first - 1] - centre) > radius)
                and (last == L0.size - 1 or abs(L0[last + 1] - centre) > radius))

    def update(self) -> None:
        if self.L0.size == 0:
            self._failed = True
            self._declared = None
            return
        if self.unchanged_since_last_update():
            return
        self._quiet = None
        best = float(self.score.max())
        low = self.score < best - self.params.prune
        if low.any():
            self.pruned_mass += float(np.exp(self.score[low] - best).sum())
            self.keep(~low)
        b = int(np.argmax(self.score))
        errors, expected = self.expected_errors(b)
        tail = poisson_tail(errors, expected)
        if tail < self.params.fail_p:
            logger.info('no hypothesis explains the events (%d errors, %.3g expected)',
                        errors, expected)
            self._failed = True
            self._declared = None
            return
        if self._declared is not None:
            self._quiet = (self._version, b, 0, 0)
            return
        weights = np.exp(self.score - best)
        total = float(weights.sum()) + self.pruned_mass
        # The declared hypothesis is "the initial length is within the resolution of the
        # declared one" (any other association is at least one event step away): its
        # posterior includes the cluster's timing spread to 8 sigma (past the 5 sigma gate,
        # ~1e-5 of it after one event), never another association's tail.
        radius = min(self.tables.resolution, 8.0 * self.sigma_now())
        near = np.abs(self.L0 - self.L0[b]) <= radius
        self._posterior = float(weights[near].sum()) / total
        if self._posterior < 1.0 - self.params.alpha:
            inside = np.flatnonzero(near)
            self._quiet = (self._version, b, int(inside[0]), int(inside[-1]))
            return
        if tail < 1e-3:
            return      # the best explanation is itself doubtful: wait for more data
        if self.params.prior_length is not None:
            # The prior is a mixture with a uniform outlier part, so it favours one length
            # over another by at most (1 - eps) peak / (eps / span): the events must fit
            # the declared length and bring the rest of ln(1/alpha). That bounds the
            # wrong declarations overall (alpha), not those given a wrong prior, which
            # can reach alpha times that ratio: prior_confirm is their own budget, the
            # posterior under the prior's outlier part alone (flat).
            if int(self.assoc[b]) - int(self.misread[b]) < self.params.prior_min_matches:
                return
            if self.params.prior_confirm is not None:
                evidence = self.score - self.prior
                flat = np.exp(evidence - float(evidence.max()))
                if (float(flat[near].sum()) / float(flat.sum())
                        < 1.0 - self.params.prior_confirm):
                    return
        anchor = self.anchor(float(self.L0[b]))
        if anchor is not None:
            self._declared = (anchor[0], anchor[1], float(self.L0[b]))

    def anchor(self, L0: float) -> tuple[float, float] | None:
        """(rho, travel) of the latest detection that is surely a mark under L0.

        A detection matched with the right colour can still be spurious (anywhere within
        the gate); a real one agrees with the previous real one: the travel between them
        equals the distance between their marks' event lengths, within the odometry and
        detection noise. The latest detection so confirmed is the anchor.
        """
        p = self.params
        gate = self.gate()
        matched: list[tuple[float, float]] = []
        for obs in self.observations:
            rho = self.tables.by_sensor_rho[obs.sensor - 1]
            colours = self.tables.by_sensor_colour[obs.sensor - 1]
            if rho.size == 0:
                continue
            x = L0 + obs.travel
            j = int(np.argmin(np.abs(rho - x)))
            if abs(rho[j] - x) <= gate and colours[j] == obs.colour:
                matched.append((float(rho[j]), obs.travel))
        for k in range(len(matched) - 1, 0, -1):
            rho_k, t_k = matched[k]
            for i in range(k - 1, max(k - 4, -1), -1):
                rho_i, t_i = matched[i]
                slack = 3.0 * (p.odometry_sigma_rel * abs(t_k - t_i)
                               + math.sqrt(2.0) * p.event_sigma) + p.grid_step
                if abs((rho_k - rho_i) - (t_k - t_i)) <= slack:
                    return rho_k, t_k
        if matched:
            # No second detection confirms one yet: the latest one still anchors if, under
            # the model, it is a spurious detection inside the gate with probability below
            # alpha (the clean model; or a detection right on its predicted position).
            rho_k, t_k = matched[-1]
            sigma = self.sigma_now()
            error = (L0 + t_k) - rho_k
            real = ((1 - self.q) * math.exp(self.colour_ok) * math.exp(-0.5 * (error / sigma) ** 2)
                    / (sigma * math.sqrt(2 * math.pi)))
            fake = self.q * self.spurious_density
            if fake / (real + fake) <= p.alpha:
                return rho_k, t_k
        return None

    @property
    def identified(self) -> bool:
        return self._declared is not None and not self._failed

    @property
    def failed(self) -> bool:
        return self._failed

    @property
    def posterior(self) -> float:
        """Posterior probability of the best hypothesis at the last update."""
        return self._posterior

    def initial_length(self) -> float | None:
        if not self.identified or self._declared is None:
            return None
        rho, travel, _ = self._declared
        return rho - travel

    def sigma(self) -> float | None:
        if not self.identified or self._declared is None:
            return None
        p = self.params
        moved = abs(self.travel - self._declared[1])
        return math.sqrt(p.event_sigma ** 2 + (p.odometry_sigma_rel * moved) ** 2)

    def hypotheses(self, limit: int = 50) -> list[Hypothesis]:
        if self._failed or self.L0.size == 0:
            return []
        order = np.argsort(-self.score)
        weights = np.exp(self.score - self.score[order[0]])
        total = float(weights.sum()) + self.pruned_mass
        radius = self.gate()
        taken = np.zeros(self.L0.size, dtype=bool)
        out = []
        d = self.direction if self.direction != 0 else -1
        for i in order:
            if taken[i]:
                continue
            near = (np.abs(self.L0 - self.L0[i]) <= radius) & ~taken
            taken |= near
            x = float(self.L0[i]) + self.travel
            # An event within the gate behind x is the one just seen, not the next.
            out.append(Hypothesis(x, float(weights[near].sum()) / total,
                                  self.tables.next_pair(x + d * radius, d)))
            if len(out) >= limit:
                break
        return out


# -------------------------------------------------------------------------------------
# Factory
# -------------------------------------------------------------------------------------
def make_filter(method: str, config: WinchConfig, **params: object) -> InitFilter:
    """A filter by name: 'window', 'elimination' (``coincidence_tolerance``) or 'robust'
    (keyword arguments of RobustParams, or ``params=RobustParams(...)``).

    The paper's filters have no error model: RobustParams names given to them (misread,
    prior_length, ...) are accepted and ignored, so a caller can switch methods with one
    set of parameters; any other name is an error.
    """
    robust_names = set(RobustParams.__dataclass_fields__) | {'params'}
    if method in ('window', 'elimination'):
        own = {'coincidence_tolerance'} if method == 'elimination' else set()
        unknown = sorted(set(params) - own - robust_names)
        if unknown:
            raise ValueError(f'{method} does not take {unknown}')
        kept = {k: v for k, v in params.items() if k in own}
        if method == 'window':
            return WindowFilter(config)
        return EliminationFilter(config, **kept)  # type: ignore[arg-type]
    if method == 'robust':
        given = params.pop('params', None)
        if given is not None:
            if not isinstance(given, RobustParams):
                raise ValueError('params must be a RobustParams')
            robust = replace(given, **params) if params else given  # type: ignore[arg-type]
        else:
            unknown = sorted(set(params) - robust_names)
            if unknown:
                raise ValueError(f'robust does not take {unknown}')
            robust = RobustParams(**params)  # type: ignore[arg-type]
        return RobustFilter(config, robust)
    raise ValueError(f'unknown method {method!r} (expected one of {", ".join(METHODS)})')


# -------------------------------------------------------------------------------------
# Event-stream simulation for evaluation
# -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StreamNoise:
    """Error rates of simulated detections.

    misread: a detection reports another colour (uniform among the others). miss: a mark
    passes unseen. spurious: fraction of detections that are not marks (Poisson along the
    travel, any sensor, any colour). jitter: standard deviation of a detection's position,
    m. odometry_error: standard deviation of the relative scale error of the odometry,
    drawn once per stream (a wrong drum radius).
    """

    misread: float = 0.0
    miss: float = 0.0
    spurious: float = 0.0
    jitter: float = 0.0
    odometry_error: float = 0.0

    @property
    def clean(self) -> bool:
        return not (self.misread or self.miss or self.spurious or self.jitter
                    or self.odometry_error)


@dataclass(frozen=True)
class SimEvent:
    """A simulated detection: odometry travel, sensor, colour; ground truth alongside."""

    travel: float
    sensor: int
    colour: int
    true_length: float
    spurious: bool = False
    along: float = 0.0      # true cable moved since the start (path length) at the event


@dataclass
class Stream:
    events: list[SimEvent]
    final_travel: float                 # odometry at the end of the motion
    turns: list[tuple[float, float]] = field(default_factory=list)  # (along, odometry)
    scale: float = 1.0                  # odometry / true travel


def simulate_events(config: WinchConfig, initial_length: float,
                    path: Sequence[float] | None = None, direction: str = 'coil',
                    max_travel: float = 10.0, noise: StreamNoise = StreamNoise(),
                    seed: int = 0, rng: np.random.Generator | None = None) -> Stream:
    """Detections for a cable starting at ``initial_length`` and moving along ``path``.

    ``path`` lists true travel waypoints from 0 (for example [0, -1, 0.5, -4]: coil 1 m,
    pay out 1.5 m, coil 4.5 m); by default one straight move of ``max_travel`` in
    ``direction`` ('coil' or 'uncoil'). The cable stops at the physical range [0, rho_max].
    Travel is reported as the odometry sees it (true travel times 1 + a scale error).
    """
    t = tables_for(config)
    if rng is None:
        rng = np.random.default_rng(seed)
    if path is None:
        if direction not in ('coil', 'uncoil'):
            raise ValueError(f'direction must be coil or uncoil (got {direction!r})')
        path = [0.0, -max_travel if direction == 'coil' else max_travel]
    points = [float(p) for p in path]
    if not points or points[0] != 0.0:
        points = [0.0] + points
    # Stop at the ends of the physical range.
    low, high = -initial_length, t.rho_max - initial_length
    clipped = [0.0]
    for p in points[1:]:
        clipped.append(min(max(p, low), high))
        if clipped[-1] != p:
            break
    scale = 1.0 + (rng.normal(0.0, noise.odometry_error) if noise.odometry_error else 0.0)
    palette = t.palette
    out: list[tuple[float, SimEvent]] = []     # (true path position, event)
    turns: list[tuple[float, float]] = []
    walked = 0.0
    for a, b in zip(clipped[:-1], clipped[1:]):
        if a == b:
            continue
        lo, hi = sorted((initial_length + a, initial_length + b))
        # A mark exactly at a turning point (or at the start) is not passed: 1 nm margin
        # so that float rounding of the grid does not decide it.
        inside = np.nonzero((t.rho > lo + 1e-9) & (t.rho < hi - 1e-9))[0]
        for i in inside:
            if noise.miss and rng.random() < noise.miss:
                continue
            colour = int(t.colour[i])
            if noise.misread and rng.random() < noise.misread:
                others = palette[palette != colour]
                colour = int(rng.choice(others))
            true_x = float(t.rho[i]) + (rng.normal(0.0, noise.jitter) if noise.jitter
                                        else 0.0)
            true_travel = true_x - initial_length
            along = walked + abs(true_travel - a)
            out.append((along, SimEvent(true_travel * scale, int(t.sensor[i]), colour,
                                        true_x, False, along)))
        if noise.spurious:
            rate = noise.spurious / (1 - noise.spurious) * t.pairs_per_metre
            for _ in range(int(rng.poisson(rate * abs(b - a)))):
                u = float(rng.uniform(0, 1))
                true_travel = a + u * (b - a)
                along = walked + u * abs(b - a)
                out.append((along, SimEvent(
                    true_travel * scale, int(rng.integers(1, t.sensors + 1)),
                    int(rng.choice(palette)), initial_length + true_travel, True, along)))
        walked += abs(b - a)
        turns.append((walked, b * scale))
    out.sort(key=lambda item: item[0])
    return Stream([e for _, e in out], clipped[-1] * scale, turns, scale)


# -------------------------------------------------------------------------------------
# Evaluation (init-cost)
# -------------------------------------------------------------------------------------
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
