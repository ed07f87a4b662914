"""Beyond the paper: a likelihood filter over the initial length L0 on a grid.

Per hypothesis L0 (grid step ``grid_step``, range 0..rho_max), the log-likelihood ratio
against "every detection is spurious":

    score(L0) = log prior(L0) + sum over crossed pairs of log q
                + sum over matched detections of log(1 + (1 - q) g / (q lambda))
    g = P(colour) N(error; 0, sigma),  P(colour) = 1 - r or r / (colours - 1)
    sigma^2 = event_sigma^2 + (odometry_sigma_rel * path)^2 + grid_step^2 / 4
    lambda = s / (1 - s) * pairs per metre / (sensors * colours)
    prior = log((1 - outlier) N(L0; prior_length, prior_sigma) + outlier / span)

A detection is matched to the nearest pair of its sensor within the gate ``min(5 sigma,
dc / 4)``; a crossing is charged one gate after it is passed (a late detection is not a
miss). Hypotheses more than ``prune`` nats below the best are dropped. Declared when the
mass within ``min(resolution, 8 sigma)`` of the best reaches 1 - alpha (and, with a prior,
the events alone give it 1 - prior_confirm), at the latest detection confirmed as a mark
(``anchor``); ``failed`` by the tail test of ``robust_model``.
"""
from __future__ import annotations

from dataclasses import dataclass
import logging
import math

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization.base import Hypothesis, InitFilter
from cable_vernier.core.initialization.robust_model import (RATE_FLOOR, poisson_tail,
                                                            RobustParams)
from cable_vernier.core.initialization.tables import check_travel, direction_of

logger = logging.getLogger(__name__)


@dataclass
class Observation:
    """A detection as fed (kept to find the anchor of a declaration)."""

    travel: float
    sensor: int
    colour: int


class RobustFilter(InitFilter):
    """Posterior over the initial length L0 on a grid, scored against an error model (the
    equations are in the module docstring). Each grid point is a hypothesis about L0, the
    length at travel 0; the posterior of the best is the mass of the grid points around it.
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
        self.observations.append(Observation(travel, sensor, int(colour)))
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
        nearest = self.tables.nearest(sensor, x)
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
        t = self.tables
        gate = self.gate()
        travel = np.array([obs.travel for obs in self.observations])
        sensor = np.array([obs.sensor for obs in self.observations], dtype=np.int64)
        colour = np.array([obs.colour for obs in self.observations], dtype=np.int64)
        # Each detection's nearest pair of its sensor (as ``match``), sensor by sensor.
        ok = np.zeros(travel.size, dtype=bool)
        pair = np.zeros(travel.size)
        for k in np.unique(sensor).tolist():
            rho = t.by_sensor_rho[k - 1]
            if rho.size == 0:
                continue
            sel = np.flatnonzero(sensor == k)
            x = L0 + travel[sel]
            nearest = t.nearest(k, x)
            ok[sel] = ((np.abs(x - rho[nearest]) <= gate)
                       & (t.by_sensor_colour[k - 1][nearest] == colour[sel]))
            pair[sel] = rho[nearest]
        matched = [(float(pair[i]), float(travel[i])) for i in np.flatnonzero(ok).tolist()]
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
