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
gets var_common on top: until an offset is known, the length's sigma says so. The trend
held at zero is not known either: print errors independent per mark make one of slope a,
var(a) = sigma_m^2 / sum (L(k1) - mean L)^2, which moves the events near the length rho by
a (rho + mean sensor depth - mean L); the published variance gets that too
(``scale_variance``). On the independent winch model (marks sigma 3 mm, seed 0) the marks
seen held a trend of -8.5e-5 (2 of its sigmas): the length, right on average to the common
shift, was off by up to +-2.5 mm along the cable (1.3 mm RMS about its mean).

Confirming: while an identified length waits for its confirmation (``evidence``), its events
keep the method's own noise R = sigma_event^2. The confirmation refutes whole Vernier steps
(>= 0.1 m) and a strain of centimetres, which offsets of millimetres do not make; widened by
the unknown offsets, the strain model took more events to know the length to declare_sigma
(the first length published 2 s later on paper29_60m, a slow 16 s run never published).
Once published, the widened R applies (on paper29_60m_tolerances the published sigma was
1.8-3.7 mm, median over the first 2 m of travel). Learned by default: the priors are the
mast's and the cable's build tolerances (``estimator.sensor_offset_sigma`` 2 mm,
``mark_error_sigma`` 1.5 mm).

Checked against the events: tolerances stated smaller than ``estimator.sensor_offset_check``
/ ``mark_error_check`` (0, known exactly, included) are tested against those wider ones. A
second calibration with the wider priors learns from the same pairs, and each pair adds to
the evidence for it the log-ratio of the two predictive densities,

    evidence += ln N(y_w; 0, s_w) - ln N(y; 0, s)     (held at >= -calibration_alarm),

y, s this calibration's innovation and variance, y_w, s_w the wider one's: the log Bayes
factor of the wider tolerances, whose priors pay for their freedom (under the stated ones it
drifts down). Once it exceeds ``calibration_alarm`` nats the stated tolerances are
contradicted: ``warning`` says so and names the sensor and the mark furthest from their
stated values, and the wider calibration, with what it learned, replaces this one (the
tracker uses its offsets from the next event on, and the published sigma its common shift).
Stated exactly and wrong, the strain model fitted the mast's errors (a strain of -4e-4,
compression, over a trend of the sensor offsets) and gave the length 20 mm off while the
strain-free model stayed within 2 mm.
"""
from __future__ import annotations

import logging
import math
from typing import Any, Mapping, NamedTuple

import numpy as np

LOG = logging.getLogger(__name__)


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
                 event_sigma: float, max_travel: float, levers: list[float],
                 check_sigmas: tuple[float, float] = (0.0, 0.0), alarm: float = 0.0,
                 depth: float = 0.0) -> None:
        """``check_sigmas`` (sensor, mark) and ``alarm`` (nats, 0: off): the wider tolerances
        the stated ones are tested against (module doc); ``depth``: the sensors' mean
        distance below the mast exit, m (an event of lever L is at L - depth on average)."""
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
        self.depth = depth
        spread = np.array(levers, dtype=float) - (float(np.mean(levers)) if levers else 0.0)
        self._lever_mean = float(np.mean(levers)) if levers else 0.0
        self._spread = float(spread @ spread)
        self.alarm = alarm
        wide = (max(sensor_sigma, check_sigmas[0]), max(mark_sigma, check_sigmas[1]))
        self._check_sigmas = wide if alarm > 0.0 and wide != (sensor_sigma, mark_sigma) else None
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
        self.evidence = 0.0           # nats for the wider tolerances (``_check``)
        self.warning = ''             # why the stated tolerances were found wrong
        self.wider: Calibration | None = None
        if self._check_sigmas is not None:
            self.wider = Calibration(self.sensors, self.marks, *self._check_sigmas,
                                     self.event_sigma, self.max_travel, self.levers)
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

    def scale_variance(self, length: float) -> float:
        """Variance of the length ``length`` from the print errors' trend held at zero
        (module doc), m^2."""
        if self._spread <= 0.0:
            return 0.0
        arm = length + self.depth - self._lever_mean
        return self.mark_sigma ** 2 / self._spread * arm * arm if self.enabled else 0.0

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
        noise = (2.0 * self.event_sigma ** 2 + d * d * var_r
                 + length_noise * abs(travel - travel_i))
        ph, y, s = self._innovation(h, z, noise)
        if self.wider is not None:
            self._check(h, z, noise, y, s)
        if not self.enabled:
            return
        if y * y > self.outlier ** 2 * s:
            self.refused += 1
            return
        self._update(ph, y, s)

    def _innovation(self, h: np.ndarray, z: float, noise: float
                    ) -> tuple[np.ndarray, float, float]:
        """P h, y = z - h' x and s = h' P h + noise of a pair observation."""
        ph = self.P @ h
        return ph, z - float(h @ self.x), float(h @ ph) + noise

    def _update(self, ph: np.ndarray, y: float, s: float) -> None:
        self.x = self.x + ph * (y / s)
        self.P = self.P - np.outer(ph, ph) / s
        self.pairs += 1
        self._changed()

    def _check(self, h: np.ndarray, z: float, noise: float, y: float, s: float) -> None:
        """The pair through the wider calibration, and the evidence for it (module doc)."""
        wider = self.wider
        ph_w, y_w, s_w = wider._innovation(h, z, noise)
        if y_w * y_w > self.outlier ** 2 * s_w:
            wider.refused += 1        # an outlier for both: no evidence either way
            return
        wider._update(ph_w, y_w, s_w)
        self.evidence = max(-self.alarm, self.evidence + 0.5 * (
            y * y / s - y_w * y_w / s_w + math.log(s / s_w)))
        if self.evidence > self.alarm:
            self._adopt(wider)

    def _adopt(self, wider: 'Calibration') -> None:
        """The stated tolerances are contradicted: the wider calibration replaces them."""
        sensor = max(range(self.sensors), key=lambda k: abs(wider._mean[k]))
        mark = max(range(self.marks), key=lambda j: abs(wider._mean[self.sensors + j]))
        offsets, errors = wider.sensor_offsets(), wider.mark_errors()
        self.warning = (
            f'the events contradict the stated mast and cable tolerances (sensor offsets '
            f'{self.sensor_sigma * 1e3:.1f} mm, mark errors {self.mark_sigma * 1e3:.1f} mm) '
            f'by {self.evidence:.1f} nats over {wider.pairs} pairs: sensor {sensor + 1} '
            f'{offsets[sensor][0] * 1e3:+.1f} +- {offsets[sensor][1] * 1e3:.1f} mm, mark '
            f'{mark + 1} {errors[mark][0] * 1e3:+.1f} +- {errors[mark][1] * 1e3:.1f} mm; '
            f'learned from now on with {wider.sensor_sigma * 1e3:.1f} / '
            f'{wider.mark_sigma * 1e3:.1f} mm')
        LOG.warning('%s', self.warning)
        self.sensor_sigma, self.mark_sigma = wider.sensor_sigma, wider.mark_sigma
        self.enabled = True
        self.x, self.P = wider.x.copy(), wider.P.copy()
        self.pairs, self.refused = wider.pairs, wider.refused
        self.wider = None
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
