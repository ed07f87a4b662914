"""Sensor mounting offsets and mark print errors, learned online from the events.

A sensor mounted o_k above k dm and a mark printed m_k1 beyond (K - k1) dc + b move the
event of (k1, k) by (eq. 3 with the errors, cf. ``core.sim_tolerances``)

    c(k1, k) = o_k + m_k1:      rho_event = rho(k1, k) + e L(k1) + c(k1, k).

The method's redundancy observes them: one mark is seen by several sensors dm apart (their
o_k differ by what the odometry between the events says), and one sensor sees several marks
(their m_k1 differ likewise). Two events i, j accepted in a row on one layer (not inside an
uncertain layer change, where the radius is a blend), with the drum radius r of the track
between them, give

    z = r (theta_j - theta_i) - (rho_j + e L_j - rho_i - e L_i) = c_j - c_i + n,
    var(n) = 2 sigma_event^2 + (theta_j - theta_i)^2 var(r) + qL |s_j - s_i|,

a linear observation h' x of x = [o_1..o_kmax, m_1..m_K] (h: +1 at o_kj, m_k1j, -1 at
o_ki, m_k1i). x has the prior N(0, diag(sigma_o^2, sigma_m^2)) and is updated by a Kalman
step per pair (covariance form, so a zero prior keeps its part fixed); an observation more
than ``outlier`` sigmas from its prediction is not used.

Mark errors growing along the cable, m_k1 = a (L(k1) - mean L), are a strain a and nothing
tells them apart: the marks are held to sum (L(k1) - mean L) m_k1 = 0 (a prior of zero
variance in that direction), so a strain stays the strain model's to find instead of being
learned as print errors (a 1 % strain is 0.2 m over the cable; it made healthy sensors
'dead'). (Trying a free strain state instead left the mast's scale free: the sensor offsets
then drifted along k dm, trading against the drum radius.) Only differences are observed: the
common shift of every c (an error of h or b) keeps its prior, var_common = w' P w with w
the mean over sensors plus the mean over marks. The tracker then uses each event at
rho + c with R = sigma_event^2 + (var c - var_common), and the published length variance
gets var_common on top: until an offset is known, the length's sigma says so.

Confirming: while an identified length waits for its confirmation (``evidence``), its events
keep the method's own noise R = sigma_event^2. The confirmation refutes whole Vernier steps
(>= 0.1 m) and a strain of centimetres, which offsets of millimetres do not make; widened by
the unknown offsets, the strain model took more events to know the length to declare_sigma
(the first length published 2 s later on paper29_60m, a slow 16 s run never published).
Once published, the widened R applies (on paper29_60m_tolerances the published sigma was
1.8-3.7 mm, median over the first 2 m of travel). Learned by default: the priors are the
mast's and the cable's build tolerances (``estimator.sensor_offset_sigma`` 2 mm,
``mark_error_sigma`` 1.5 mm).
"""
from __future__ import annotations

import math
from typing import Any, Mapping, NamedTuple

import numpy as np


class EventNoise(NamedTuple):
    """The tracker's noise for one event (``kalman.Noise``) with the calibration's part."""

    length_noise: float
    radius_noise: float
    strain_noise: float
    event_sigma: float


class Calibration:
    """The offsets o_k (sensors) and errors m_k1 (marks) with their covariance ``P``."""

    outlier = 4.0     # sigmas beyond which a pair is not used (a spurious or shifted pulse)

    def __init__(self, sensors: int, marks: int, sensor_sigma: float, mark_sigma: float,
                 event_sigma: float, max_travel: float, levers: list[float]) -> None:
        self.sensors = sensors
        self.marks = marks
        self.sensor_sigma = sensor_sigma
        self.mark_sigma = mark_sigma
        self.event_sigma = event_sigma
        self.max_travel = max_travel
        self.levers = levers          # L(k1), index k1 - 1
        self.enabled = sensor_sigma > 0.0 or mark_sigma > 0.0
        n = sensors + marks
        w = np.zeros(n)
        w[:sensors] = 1.0 / sensors
        w[sensors:] = 1.0 / marks
        self._w = w
        self.clear()

    def clear(self) -> None:
        """Back to the prior."""
        prior = [self.sensor_sigma ** 2] * self.sensors + [self.mark_sigma ** 2] * self.marks
        self.x = np.zeros(self.sensors + self.marks)
        self.P = np.diag(prior)
        if self.mark_sigma > 0.0:
            # no strain-like trend along the cable: P = (I - u u') P (I - u u')
            u = np.zeros(self.sensors + self.marks)
            levers = np.array(self.levers, dtype=float)
            u[self.sensors:] = levers - levers.mean()
            if np.linalg.norm(u) > 0.0:
                pu = self.P @ u
                self.P = self.P - np.outer(pu, pu) / float(u @ pu)
        self.pairs = 0                # observations used
        self.refused = 0              # observations beyond ``outlier`` sigmas
        self._changed()
        self.forget_last()

    def forget_last(self) -> None:
        """The next event starts no pair (a new track, a layer change, a model switch)."""
        self._last: tuple[Any, ...] | None = None

    def _changed(self) -> None:
        w = self._w
        self.common_variance = float(w @ self.P @ w)
        self._mean = self.x.tolist()
        self._var = np.diag(self.P).tolist()
        self._cov = self.P[:self.sensors, self.sensors:].tolist()

    # Use ---------------------------------------------------------------------------------
    def correction(self, mark: int, sensor: int) -> float:
        """c(k1, k) = o_k + m_k1, m."""
        return self._mean[sensor - 1] + self._mean[self.sensors + mark - 1]

    def variance(self, mark: int, sensor: int) -> float:
        """var c(k1, k) beyond the common shift (what differs from event to event), m^2."""
        k = sensor - 1
        j = mark - 1
        var = self._var[k] + self._var[self.sensors + j] + 2.0 * self._cov[k][j]
        return max(0.0, var - self.common_variance)

    def corrected(self, sensor: int, rhos: list[float], marks: list[int]) -> list[float]:
        """The candidate event lengths of ``sensor`` with their corrections."""
        o = self._mean[sensor - 1]
        base = self.sensors - 1
        mean = self._mean
        return [r + o + mean[base + m] for r, m in zip(rhos, marks)]

    def noise(self, kf: Any, mark: int, sensor: int) -> EventNoise:
        """The tracker's noise for an event of (mark, sensor)."""
        sigma = math.sqrt(kf.event_sigma ** 2 + self.variance(mark, sensor))
        return EventNoise(kf.length_noise, kf.radius_noise, kf.strain_noise, sigma)

    # Learning ----------------------------------------------------------------------------
    def observe(self, mark: int, sensor: int, rho: float, theta: float, r: float,
                var_r: float, travel: float, segment: tuple[Any, ...],
                length_noise: float) -> None:
        """An accepted event: nominal length ``rho`` (+ e L, without c) at drum angle
        ``theta``; ``r``, ``var_r`` the track's radius; ``segment`` the same between two
        events that may be paired (one layer, no model switch)."""
        last = self._last
        self._last = (mark, sensor, rho, theta, travel, segment)
        if last is None or last[5] != segment or abs(travel - last[4]) > self.max_travel:
            return
        mark_i, sensor_i, rho_i, theta_i, travel_i, _ = last
        d = theta - theta_i
        z = r * d - (rho - rho_i)
        h = np.zeros(self.sensors + self.marks)
        h[sensor - 1] += 1.0
        h[self.sensors + mark - 1] += 1.0
        h[sensor_i - 1] -= 1.0
        h[self.sensors + mark_i - 1] -= 1.0
        if not h.any():
            return                    # the same mark on the same sensor: nothing to learn
        ph = self.P @ h
        s = float(h @ ph) + (2.0 * self.event_sigma ** 2 + d * d * var_r
                             + length_noise * abs(travel - travel_i))
        y = z - float(h @ self.x)
        if y * y > self.outlier ** 2 * s:
            self.refused += 1
            return
        self.x = self.x + ph * (y / s)
        self.P = self.P - np.outer(ph, ph) / s
        self.pairs += 1
        self._changed()

    # Read-out and storage ----------------------------------------------------------------
    def sensor_offsets(self) -> list[tuple[float, float]]:
        """(o_k, sigma) per sensor, m."""
        return [(self._mean[k], math.sqrt(max(self._var[k], 0.0)))
                for k in range(self.sensors)]

    def mark_errors(self) -> list[tuple[float, float]]:
        """(m_k1, sigma) per mark, m."""
        n = self.sensors
        return [(self._mean[n + j], math.sqrt(max(self._var[n + j], 0.0)))
                for j in range(self.marks)]

    def to_dict(self) -> dict[str, Any]:
        """What a state or calibration file keeps (plain lists, m and m^2)."""
        return {'sensors': self.sensors, 'marks': self.marks, 'pairs': self.pairs,
                'sensor_offsets': [v for v, _ in self.sensor_offsets()],
                'sensor_offset_sigmas': [s for _, s in self.sensor_offsets()],
                'mark_errors': [v for v, _ in self.mark_errors()],
                'mark_error_sigmas': [s for _, s in self.mark_errors()],
                'covariance': self.P.tolist()}

    def load(self, data: Mapping[str, Any]) -> None:
        """Start from a stored calibration (``to_dict``); ValueError when it does not fit
        this winch. Without ``covariance`` the sigmas are taken as independent."""
        if data.get('sensors') != self.sensors or data.get('marks') != self.marks:
            raise ValueError(f'calibration for {data.get("sensors")} sensors and '
                             f'{data.get("marks")} marks, the winch has {self.sensors} and '
                             f'{self.marks}')
        n = self.sensors + self.marks
        x = np.array(list(data['sensor_offsets']) + list(data['mark_errors']), dtype=float)
        if 'covariance' in data and data['covariance'] is not None:
            P = np.array(data['covariance'], dtype=float)
        else:
            sigmas = list(data['sensor_offset_sigmas']) + list(data['mark_error_sigmas'])
            P = np.diag(np.array(sigmas, dtype=float) ** 2)
        finite = bool(np.all(np.isfinite(x))) and bool(np.all(np.isfinite(P)))
        if x.shape != (n,) or P.shape != (n, n) or not finite:
            raise ValueError('calibration values of the wrong shape or not finite')
        if np.any(np.abs(x) > 0.5) or np.any(np.diag(P) < 0.0):
            raise ValueError('calibration offsets beyond 0.5 m or negative variances')
        self.x = x
        self.P = 0.5 * (P + P.T)
        self.pairs = int(data.get('pairs', 0))
        self._changed()
        self.forget_last()
