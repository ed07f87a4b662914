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
takes it from the winch's diagnostics (doc/robot.md, "Stiffness online"); the pairs are
for a strain measured directly (a load cell, a strain gauge).

The events' own measurement (``strain_events``: a least squares per cable over its accepted
events, k_ev with sigma_ev, independent of the predicted strain) is combined with the
filter's k (its prior and any pairs) as two independent estimates:

    k = (k_f / var_f + k_ev / sigma_ev^2) / (1 / var_f + 1 / sigma_ev^2),
    var(k) = 1 / (1 / var_f + 1 / sigma_ev^2)

and only when it is safe (``status`` says which): the events must know k at least as well
as the filter (sigma_ev <= ``max_sigma_ratio`` sqrt(var_f): else the data cannot tell and
the configured EA stays), agree with it within ``gate`` sigmas (both sigmas), and the EA
found must stay within ``max_change`` of the filter's (relative); otherwise the filter's k
(the configured EA without pairs) is kept and the reason is reported.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from cable_vernier.core.robot.description import RobotDescription
from cable_vernier.core.robot.strain_events import EventFit, EventFitParams, StrainEvents


@dataclass
class StiffnessParams:
    min_strain: float = 5e-5      # e_c below this: the cable is too slack to tell its EA
    period: float = 1.0           # s, least interval between two measurements of a cable
    gate: float = 4.0             # sigmas: an innovation beyond is refused
    drift: float = 1e-4           # 1/sqrt(s): random walk of k (EA changes slowly)
    min_sigma: float = 0.02       # least relative sigma of one measurement (model errors)
    # the events' least squares (module doc)
    events: EventFitParams = field(default_factory=EventFitParams)
    refit_every: int = 10         # new events of a cable between two fits
    max_sigma_ratio: float = 1.0  # sigma_ev above this times the filter's: cannot tell
    max_change: float = 0.3       # relative change of EA beyond which the fit is refused


class StiffnessEstimator:
    def __init__(self, robot: RobotDescription, params: StiffnessParams | None = None) -> None:
        self.robot = robot
        self.params = params or StiffnessParams()
        n = len(robot.cables)
        self.k = np.ones(n)
        self.var = np.array([c.stiffness_sigma ** 2 for c in robot.cables])
        self.stamps = np.full(n, -math.inf)
        self.counters = {'used': 0, 'refused': 0, 'gated': 0, 'events': 0, 'event_fits': 0}
        self.events = [StrainEvents(self.params.events) for _ in range(n)]
        self.fits: list[EventFit | None] = [None] * n
        self._new_events = [0] * n
        self.status = ['configured: no events'] * n
        self._fused = [(None, None)] * n     # (k, var) from the events, when accepted

    def add_event(self, cable: int, theta: float, nominal: float, span: float, layer: int,
                  sensor: int, configured_strain: float) -> bool:
        """One accepted event of ``cable`` (``strain_events``) with the strain the statics
        gave at the configured EA at its stamp; refits every ``refit_every`` events."""
        if not self.events[cable].add(theta, nominal, span, layer, sensor, configured_strain):
            return False
        self.counters['events'] += 1
        self._new_events[cable] += 1
        if self._new_events[cable] >= self.params.refit_every:
            self._new_events[cable] = 0
            self.refit(cable)
        return True

    def refit(self, cable: int) -> None:
        p = self.params
        fit = self.events[cable].fit()
        self.fits[cable] = fit
        self._fused[cable] = (None, None)
        if fit is None:
            self.status[cable] = (f'configured: {len(self.events[cable].rows)} events, '
                                  'no fit yet')
            return
        self.counters['event_fits'] += 1
        k, var = self.k[cable], self.var[cable]
        if fit.sigma > p.max_sigma_ratio * math.sqrt(var):
            self.status[cable] = (f'configured: the events cannot tell (sigma {fit.sigma:.3f}'
                                  f' > {p.max_sigma_ratio * math.sqrt(var):.3f})')
            return
        if (fit.k - k) ** 2 > p.gate ** 2 * (fit.sigma ** 2 + var):
            self.status[cable] = (f'configured: the events disagree (k {fit.k:.3f} +- '
                                  f'{fit.sigma:.3f} against {k:.3f})')
            return
        w0, w1 = 1.0 / var, 1.0 / fit.sigma ** 2
        fused = (w0 * k + w1 * fit.k) / (w0 + w1)
        if not fused > 0.0 or abs(k / fused - 1.0) > p.max_change:
            self.status[cable] = f'configured: refused, EA change beyond {p.max_change:g}'
            return
        self._fused[cable] = (fused, 1.0 / (w0 + w1))
        self.status[cable] = (f'refined from {fit.events} events: EA x {k / fused:.3f} '
                              f'+- {math.sqrt(1.0 / (w0 + w1)) / fused:.3f}')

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

    def scale(self) -> tuple[np.ndarray, np.ndarray]:
        """(k, var(k)) per cable: the filter's, with the events' fit where accepted."""
        k, var = self.k.copy(), self.var.copy()
        for i, (fk, fv) in enumerate(self._fused):
            if fk is not None:
                k[i], var[i] = fk, fv
        return k, var

    @property
    def stiffness(self) -> np.ndarray:
        """EA per cable, refined (N)."""
        return self.robot.stiffness / self.scale()[0]

    @property
    def relative_sigma(self) -> np.ndarray:
        """Relative uncertainty of each refined EA (what stiffness_sigma was at the start)."""
        k, var = self.scale()
        return np.sqrt(var) / k
