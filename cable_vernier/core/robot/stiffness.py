"""Each cable's stiffness refined online from the strain measured at events.

The statics predict a cable's strain from its tension and its configured EA,
e_c = T / EA_conf. If the true stiffness is EA = EA_conf / k, the strain is k e_c: one
unknown scale per cable, k (the compliance relative to the configured one). Given pairs
(e_c at the pose, e_m measured by the winch's estimator at its events, sigma_m), a scalar
Kalman filter per cable estimates k:

    prior         k = 1, var(k) = stiffness_sigma^2        (the description's EA)
    between       var(k) += drift^2 dt                     (EA drifts: creep, temperature)
    measurement   e_m = k e_c + v,   var(v) = sigma_m^2

A measurement is used only when e_c is at least ``min_strain`` (an unloaded cable says
nothing about its EA), at most one per ``period`` s per cable (the estimator's strain is
correlated from event to event: its diagnostics give about one value a second), and not
when its innovation is beyond ``gate`` sigmas (a cable jumping a mark, an estimator that
just restarted). The refined EA is EA_conf / k with relative sigma sqrt(var(k)) / k.

What e_m must be: the strain seen by the events alone. The estimator's strain track is
pulled towards the predicted strain at every event once ``strain_prior`` is given
(``core/tracking/strain_prior.py``): its strain then confirms whatever EA predicted it,
and fed back here would keep k at 1 with a shrinking variance. ``RobotMonitor.add_strain``
takes it from the winch's diagnostics (doc/robot.md, "Stiffness online").
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from cable_vernier.core.robot.description import RobotDescription


@dataclass
class StiffnessParams:
    min_strain: float = 5e-5      # e_c below this: the cable is too slack to tell its EA
    period: float = 1.0           # s, least interval between two measurements of a cable
    gate: float = 4.0             # sigmas: an innovation beyond is refused
    drift: float = 1e-4           # 1/sqrt(s): random walk of k (EA changes slowly)
    min_sigma: float = 0.02       # least relative sigma of one measurement (model errors)


class StiffnessEstimator:
    def __init__(self, robot: RobotDescription, params: StiffnessParams | None = None) -> None:
        self.robot = robot
        self.params = params or StiffnessParams()
        n = len(robot.cables)
        self.k = np.ones(n)
        self.var = np.array([c.stiffness_sigma ** 2 for c in robot.cables])
        self.stamps = np.full(n, -math.inf)
        self.counters = {'used': 0, 'refused': 0, 'gated': 0}

    def add(self, cable: int, stamp: float, predicted: float, measured: float,
            sigma: float) -> bool:
        """One pair for ``cable``: ``predicted`` strain at the configured EA (T / EA_conf),
        ``measured`` strain with its ``sigma``. True when it was used."""
        p = self.params
        if not (math.isfinite(stamp) and math.isfinite(predicted) and math.isfinite(measured)
                and math.isfinite(sigma) and sigma > 0.0) or predicted < p.min_strain \
                or stamp - self.stamps[cable] < p.period:
            self.counters['refused'] += 1
            return False
        if math.isfinite(self.stamps[cable]):
            self.var[cable] += p.drift ** 2 * (stamp - self.stamps[cable])
        k, var = self.k[cable], self.var[cable]
        r = max(sigma, p.min_sigma * abs(measured)) ** 2
        s = predicted * predicted * var + r
        y = measured - k * predicted
        if y * y > p.gate ** 2 * s:
            self.counters['gated'] += 1
            return False
        gain = var * predicted / s
        self.k[cable] = k + gain * y
        self.var[cable] = (1.0 - gain * predicted) * var
        self.stamps[cable] = stamp
        self.counters['used'] += 1
        return True

    @property
    def stiffness(self) -> np.ndarray:
        """EA per cable, refined (N)."""
        return self.robot.stiffness / self.k

    @property
    def relative_sigma(self) -> np.ndarray:
        """Relative uncertainty of each refined EA (what stiffness_sigma was at the start)."""
        return np.sqrt(self.var) / self.k
