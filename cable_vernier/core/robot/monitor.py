"""The robot monitor without ROS: lengths of every winch in, matched by stamp; the pose, the
consistency flag and the predicted strains out. The ``cdpr_monitor`` node, the demo and
the benchmark all drive this class.

Matching by stamp, not by arrival: each winch keeps its latest samples (stamp, length,
sigma). A solve happens at the newest time every active winch has reached (the minimum of
their newest stamps); each winch's length there is interpolated between the two samples
around it (never extrapolated). A winch whose newest sample is older than ``max_age`` s
behind the newest of all has no length (not identified, stopped, lost), nor one whose two
samples around the time are further apart than ``max_gap``.

Each cable's EA is refined from the events its estimator accepted (``add_event``: drum
angle, table length, span, layer), taken at the configured strain e_c the statics gave at
their stamps (``strain_events``, ``stiffness``); the predicted strains use it.
"""
from __future__ import annotations

from bisect import bisect_left
from collections import deque
from dataclasses import dataclass, field
import math

import numpy as np

from cable_vernier.core.robot import consistency, kinematics, statics
from cable_vernier.core.robot.description import RobotDescription
from cable_vernier.core.robot.stiffness import StiffnessEstimator, StiffnessParams


@dataclass
class MonitorParams:
    alpha: float = 1e-4           # false-alarm probability of one chi-square test
    persistence: float = 0.05     # s of failing stamps before a flag
    release: float = 1.0          # s of passing stamps before the flag is cleared
    max_age: float = 0.5          # s behind the newest stamp: a winch has no length
    max_gap: float = 0.1          # s between two samples interpolated across
    period: float = 0.01          # s, least stamp interval between solves, less 1 ms (0: all)
    strain_period: float = 0.1    # s between strain predictions
    # m: strains only from a pose no cable misses by more: a suspended platform's tensions
    # change fast with its height, and lengths centimetres apart put it anywhere
    strain_residual: float = 0.02
    # s: an event between two strain predictions further apart is not used for the EA
    event_strain_gap: float = 0.5
    stiffness: StiffnessParams = field(default_factory=StiffnessParams)


@dataclass
class Solution:
    stamp: float
    fk: kinematics.ForwardResult
    test: consistency.Consistency
    lengths: np.ndarray           # the matched lengths (NaN: none)
    sigmas: np.ndarray            # the estimators' sigmas
    raised: bool = False          # the flag was raised at this solve
    strains: np.ndarray | None = None        # predicted, when computed at this solve
    strain_sigmas: np.ndarray | None = None
    # cable -> (length, sigma) predicted at the pose, for the cables without a length
    predicted: dict[int, tuple[float, float]] = field(default_factory=dict)


@dataclass
class _Buffer:
    stamps: deque = field(default_factory=lambda: deque(maxlen=256))
    lengths: deque = field(default_factory=lambda: deque(maxlen=256))
    sigmas: deque = field(default_factory=lambda: deque(maxlen=256))


class RobotMonitor:
    def __init__(self, robot: RobotDescription, params: MonitorParams | None = None) -> None:
        self.robot = robot
        self.params = params or MonitorParams()
        self.buffers = [_Buffer() for _ in robot.cables]
        self.watch = consistency.ConsistencyWatch(self.params.persistence,
                                                  self.params.release)
        self.last_solved = -math.inf
        self.last_strain = -math.inf
        self.pose: kinematics.Pose | None = None
        self.last: Solution | None = None
        self.strains: np.ndarray | None = None
        self.strain_sigmas: np.ndarray | None = None
        # EA refined online from the strains measured at events (``add_strain``); the
        # predicted strains use it. Configured strains e_c = T / EA_conf of the last pose:
        self.stiffness = StiffnessEstimator(robot, self.params.stiffness)
        self.configured_strains: np.ndarray | None = None
        # e_c of the recent strain predictions, for the events (``add_event``), and the
        # events that wait for the predictions to pass their stamp
        self.configured_history: deque = deque(maxlen=256)
        self.pending_events: list[deque] = [deque(maxlen=1000) for _ in robot.cables]
        self.counters = {'samples': 0, 'refused': 0, 'solves': 0, 'undetermined': 0,
                         'inconsistent': 0, 'flags': 0, 'events_without_strain': 0}

    def add(self, winch: int, stamp: float, length: float, sigma: float) -> Solution | None:
        """One length sample of winch ``winch`` (index in the description); the solution
        it completes, if any."""
        b = self.buffers[winch]
        if not (math.isfinite(stamp) and math.isfinite(length) and math.isfinite(sigma)
                and sigma > 0) or (b.stamps and stamp <= b.stamps[-1]):
            self.counters['refused'] += 1
            return None
        b.stamps.append(stamp)
        b.lengths.append(length)
        b.sigmas.append(sigma)
        self.counters['samples'] += 1
        return self.solve()

    def add_strain(self, winch: int, stamp: float, strain: float, sigma: float) -> bool:
        """The strain winch ``winch``'s estimator measured at its events (from the events
        alone: ``stiffness`` module doc), against the strain the statics gave at the
        configured EA at the last pose: refines that cable's EA. True when used."""
        if self.configured_strains is None:
            return False
        return self.stiffness.add(winch, stamp, float(self.configured_strains[winch]),
                                  strain, sigma)

    def add_event(self, winch: int, stamp: float, theta: float, nominal: float, span: float,
                  layer: int, sensor: int) -> None:
        """One event winch ``winch``'s estimator accepted (``VernierEvent``: drum angle, table
        length, span, layer): refines that cable's EA (``strain_events``) once the strain the
        statics gave at the configured EA is known at its stamp."""
        if math.isfinite(stamp):
            self.pending_events[winch].append((stamp, theta, nominal, span, layer, sensor))
            self._events_at_strains()

    def _events_at_strains(self) -> None:
        """The pending events at e_c interpolated at their stamps (between two predictions
        at most ``event_strain_gap`` apart; older than the history, or in a gap: dropped)."""
        history = self.configured_history
        if not history:
            return
        newest = history[-1][0]
        gap = self.params.event_strain_gap
        for winch, pending in enumerate(self.pending_events):
            while pending and pending[0][0] <= newest:
                stamp, theta, nominal, span, layer, sensor = pending.popleft()
                k = bisect_left(history, (stamp,))      # history[k-1] < stamp <= history[k]
                if k >= len(history) or (k == 0 and history[0][0] != stamp):
                    self.counters['events_without_strain'] += 1
                    continue
                t1, e1 = history[k]
                if t1 == stamp:
                    e = e1[winch]
                else:
                    t0, e0 = history[k - 1]
                    if t1 - t0 > gap:
                        self.counters['events_without_strain'] += 1
                        continue
                    e = e0[winch] + (stamp - t0) / (t1 - t0) * (e1[winch] - e0[winch])
                self.stiffness.add_event(winch, theta, nominal, span, layer, sensor, float(e))

    def solve(self) -> Solution | None:
        newest = [b.stamps[-1] if b.stamps else -math.inf for b in self.buffers]
        latest = max(newest)
        active = [i for i, t in enumerate(newest) if t >= latest - self.params.max_age]
        t = min(newest[i] for i in active)
        # (1 ms of slack: stamps of a 100 Hz winch come 9.99 ms apart as often as 10.01)
        if t <= self.last_solved or t - self.last_solved < self.params.period - 1e-3:
            return None
        self.last_solved = t
        n = len(self.buffers)
        lengths = np.full(n, math.nan)
        sigmas = np.full(n, math.nan)
        for i in active:
            lengths[i], sigmas[i] = self._at(self.buffers[i], t)
        return self._solve(t, lengths, sigmas)

    def _at(self, b: _Buffer, t: float) -> tuple[float, float]:
        stamps = b.stamps
        if t == stamps[-1]:
            return b.lengths[-1], b.sigmas[-1]
        k = bisect_left(stamps, t)      # stamps[k - 1] < t <= stamps[k]
        if k == 0 or k >= len(stamps):
            return math.nan, math.nan
        if stamps[k] == t:
            return b.lengths[k], b.sigmas[k]
        t0, t1 = stamps[k - 1], stamps[k]
        if t1 - t0 > self.params.max_gap:
            return math.nan, math.nan
        f = (t - t0) / (t1 - t0)
        return (b.lengths[k - 1] + f * (b.lengths[k] - b.lengths[k - 1]),
                max(b.sigmas[k - 1], b.sigmas[k]))

    def _solve(self, t: float, lengths: np.ndarray, sigmas: np.ndarray) -> Solution:
        robot = self.robot
        fit = robot.fit_sigmas(sigmas)
        fk = kinematics.forward(robot, lengths, fit, start=self.pose)
        test = consistency.test(fk, self.params.alpha, robot.names)
        if (not fk.determined or not test.consistent) and self.pose is not None:
            # From the last pose it may have ended in another solution (after a wrong
            # length, say): from home again, kept only if that one is consistent (a platform
            # turned over fits the same lengths as well: never preferred on the fit alone).
            again = kinematics.forward(robot, lengths, fit)
            again_test = consistency.test(again, self.params.alpha, robot.names)
            if again.determined and (not fk.determined or (again_test.tested
                                                           and again_test.consistent)):
                fk, test = again, again_test
        self.counters['solves'] += 1
        if fk.determined:
            self.pose = fk.pose
        else:
            self.counters['undetermined'] += 1
        if not test.consistent:
            self.counters['inconsistent'] += 1
        raised = self.watch.update(t, test)
        self.counters['flags'] += raised
        solution = Solution(t, fk, test, lengths, sigmas, raised)
        # Strains only from a pose every cable is near: lengths far apart (a wrong mark, or
        # cables moved one by one) put the platform anywhere, and its statics with it; and
        # only from lengths that agree within their sigmas (the test passed): residuals of
        # centimetres are no rigid platform's (after auto-init they fitted one 9 m above the
        # platform, its strains five times the cables').
        if fk.determined and fk.redundancy > 0 and test.consistent \
                and float(np.max(np.abs(fk.residuals))) <= self.params.strain_residual \
                and t - self.last_strain >= self.params.strain_period:
            self.last_strain = t
            e_c = statics.strains(robot, fk.pose)
            e = var = None
            if e_c is not None:
                self.configured_strains = e_c
                if not self.configured_history or t > self.configured_history[-1][0]:
                    self.configured_history.append((t, e_c))
                    self._events_at_strains()
                ea = self.stiffness.stiffness
                e = e_c * robot.stiffness / ea
                var = statics.strain_covariance(robot, fk.pose, fk.covariance, stiffness=ea,
                                                stiffness_sigma=self.stiffness.relative_sigma)
            if e is not None and var is not None:
                self.strains, self.strain_sigmas = e, np.sqrt(var)
                solution.strains, solution.strain_sigmas = self.strains, self.strain_sigmas
        missing = [i for i in range(len(robot.cables)) if i not in fk.used]
        if missing and fk.determined and test.consistent and not self.watch.flagged:
            solution.predicted = self.predict(fk, missing)
        self.last = solution
        return solution

    def predict(self, fk: kinematics.ForwardResult, cables: list[int]
                ) -> dict[int, tuple[float, float]]:
        """The lengths of ``cables`` at the pose, each with its sigma: the pose's covariance
        through the cable's Jacobian row, and the geometry's."""
        robot = self.robot
        lengths = kinematics.lengths(robot, fk.pose)
        j = kinematics.jacobian(robot, fk.pose)
        out = {}
        for i in cables:
            var = float(j[i] @ fk.covariance @ j[i]) + robot.geometry_sigma ** 2
            out[i] = (float(lengths[i]), math.sqrt(var))
        return out
