"""A predicted strain between events (the robot monitor's statics, doc/robot.md).

Between two events the length is extrapolated from the drum angle, rho = rho_a + r d: a
strain that changes while the drum turns, as the load moves, is missed by de (rho + path)
(the free cable and the path to the exit stretch alike). Given a predicted strain e_p(t),
the published length adds that stretch since the reference time t_ref,

    rho(t) = rho_a + r d + (e_p(t) - e_p(t_ref)) (rho + path_length)

and at each event it is folded into the tracks' rho_a (with the variance of the change:
its relative uncertainty sigma_p / e_p times the change, squared), t_ref moving there,
so that the events' innovations hold only what the prediction missed. The strain track
(``kalman``: events see rho - e L) starts at e = e_p with var(e) = sigma_p^2 instead of
0 and strain_sigma^2 (or takes e_p at the first event after the predictions began, its
length as it is), and its e follows e_p's changes, with e_p as a measurement of e at
each event (the events alone hardly tell e from the length). Once seeded, the strain
track gives the length (``LengthEstimator._track_event``): a static strain
shifts every event by e L alike, which the plain model takes for the length (a bias of
millimetres the events cannot show), while the prediction tells it. e_p
between its samples is interpolated, beyond the newest held (the prediction comes a
little late).

A nominal strain (``estimator.strain_nominal`` with ``strain_nominal_sigma``: the strain
T/EA the cable carries at the load it is configured for, e.g. the statics of the platform
where it is parked) stands for the prediction until the first one comes: the strain track
is seeded from it, so a static strain is not left to the strain-free model, whose events
are each shifted by e L with L from mark to mark (millimetres on the demo's cables).
The nominal is constant and one number: it is not a measurement at every event. The first
prediction is a better value of the same strain, not a change of it: it is not folded as
a stretch but taken as a measurement of e (the tracks' covariance carries it to rho_a).
"""
from __future__ import annotations

from bisect import bisect_left
from collections import deque
import math
from typing import Iterable


class StrainPrior:
    __slots__ = ('stamps', 'strains', 'sigmas', 't_ref', 'e_ref', 'path_length', 'active',
                 'seeded', 'nominal', 'nominal_sigma')

    def __init__(self, path_length: float, memory: int = 256, nominal: float = 0.0,
                 nominal_sigma: float = 0.0) -> None:
        """``nominal_sigma`` > 0: the nominal strain stands for the prediction until the
        first one (module doc)."""
        self.path_length = path_length
        self.nominal = nominal
        self.nominal_sigma = nominal_sigma
        self.stamps: deque[float] = deque(maxlen=memory)
        self.strains: deque[float] = deque(maxlen=memory)
        self.sigmas: deque[float] = deque(maxlen=memory)
        self.t_ref: float | None = None
        self.e_ref = 0.0
        self.active = nominal_sigma > 0.0
        self.seeded = False         # the strain track started from the prediction

    def add(self, stamp: float, strain: float, sigma: float) -> bool:
        """One prediction; False (ignored) when not finite, or not after the last one."""
        if not (math.isfinite(stamp) and math.isfinite(strain) and math.isfinite(sigma)
                and sigma >= 0.0) or (self.stamps and stamp <= self.stamps[-1]):
            return False
        if not self.stamps and self.t_ref is not None:
            # the nominal was in use: the prediction replaces it, from here on its
            # changes are stretch (``fold`` measures e with it at the next event)
            self.e_ref = strain
        self.stamps.append(stamp)
        self.strains.append(strain)
        self.sigmas.append(sigma)
        self.active = True
        return True

    @property
    def sigma(self) -> float:
        return self.sigmas[-1] if self.sigmas else self.nominal_sigma

    def at(self, t: float) -> float:
        stamps, strains = self.stamps, self.strains
        if not stamps:
            return self.nominal
        if t >= stamps[-1]:
            return strains[-1]
        k = bisect_left(stamps, t)
        if k == 0:
            return strains[0]
        t0, t1 = stamps[k - 1], stamps[k]
        return strains[k - 1] + (t - t0) / (t1 - t0) * (strains[k] - strains[k - 1])

    def restart(self) -> None:
        """Tracking (re)starts: no reference yet."""
        self.t_ref = None
        self.seeded = False

    def stretch(self, t: float, length: float) -> float:
        """m the length has stretched since the reference (it starts at the first call)."""
        if self.t_ref is None:
            self.t_ref, self.e_ref = t, self.at(t)
            return 0.0
        return (self.at(t) - self.e_ref) * (length + self.path_length)

    def seed(self, tracks: Iterable, t: float, lever: float) -> None:
        """Tracking starts at ``t`` from an event of lever ``lever`` (0: a length set by
        hand): the strain track at the predicted strain (``LengthTrack.start``'s P with
        var(e) = sigma_p^2), the length read from the event stretched by e_p L."""
        e = self.at(t)
        var_p = self.sigma ** 2
        for track in tracks:
            if track.strain:
                var_e = track.P[5]
                track.e = e
                track.rho_a += e * lever
                track.P[0] += lever * lever * (var_p - var_e)
                track.P[2] = lever * var_p
                track.P[5] = var_p
        self.t_ref, self.e_ref = t, e
        self.seeded = True

    def fold(self, tracks: Iterable, t: float) -> None:
        """At an event: the stretch since the reference into each track's rho_a."""
        if not self.seeded:        # the predictions began after tracking did
            e = self.at(t)
            var_p = self.sigma ** 2
            for track in tracks:
                if track.strain:        # e set anew: uncorrelated with the rest
                    track.e = e
                    track.P[2] = track.P[4] = 0.0
                    track.P[5] = var_p
            self.t_ref, self.e_ref = t, e
            self.seeded = True
            return
        e = self.at(t)
        de = e - self.e_ref
        if not self.stamps:         # the nominal: constant, and not a measurement per event
            self.t_ref = t
            return
        rel = self.sigmas[-1] / abs(self.strains[-1]) if self.strains[-1] else 0.0
        var_p = self.sigmas[-1] ** 2
        for track in tracks:
            dx = de * (track.rho_a + self.path_length)
            track.rho_a += dx
            track.P[0] += (rel * dx) ** 2
            if track.strain:
                track.e += de
                track.P[5] += (rel * de) ** 2
                self._measure(track, e, var_p)
        self.t_ref, self.e_ref = t, e

    @staticmethod
    def _measure(track, e: float, var_p: float) -> None:
        """The prediction as a measurement of the strain track's e (H = [0, 0, 1]):
        rho_a and e are nearly one unknown to the events (e L with L about the same for
        every event), so without it e wanders and the length with it. Its errors are those
        of EA, the same at every event: trusted more than it should be, but an EA 10 % off
        moves e L by a tenth of a millimetre on these cables."""
        p00, p01, p02, p11, p12, p22 = track.P
        s = p22 + var_p
        if s <= 0.0:
            return
        k0, k1, k2 = p02 / s, p12 / s, p22 / s
        y = e - track.e
        track.rho_a += k0 * y
        track.r += k1 * y
        track.e += k2 * y
        track.P = [p00 - k0 * p02, p01 - k0 * p12, p02 - k0 * p22, p11 - k1 * p12,
                   p12 - k1 * p22, max(0.0, p22 - k2 * p22)]
