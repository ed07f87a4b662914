"""The length track: a Kalman filter on x = [rho_a, r, e] at an anchor drum angle theta_a.

    x = [rho_a, r, e]'     length at the anchor (m), effective drum radius d(rho)/d(theta)
                           (m/rad), cable strain (free cable stretched uniformly)

        [p00 p01 p02]
    P = [p01 p11 p12]      kept as its upper triangle [p00, p01, p02, p11, p12, p22]
        [p02 p12 p22]

Length between events (the drum angle theta, d = theta - theta_a):

    rho(theta) = rho_a + r d                          = [1, d, 0] x
    var(theta) = [1, d, 0] P [1, d, 0]' + qL * moved  (moved: m of cable since the anchor)

Predict (move the anchor to theta):

        [1 d 0]                        [qL*moved     0          0   ]
    F = [0 1 0]    x = F x,  P = F P F' + Q,  Q = [   0      qr*moved     0   ]
        [0 0 1]                        [   0         0      qe*dt ]

Event of mark k1 (lever L = (K - k1) dc + b) at the anchor, by eq. (3) with the strain:

    z = rho_nominal = rho - e L,   H = [1, 0, -L],   R = event_sigma^2
    y = z - H x,   S = H P H' + R,   K = P H' / S,   x = x + K y,   P = P - K S K'

(before the anchor is moved, ``innovation`` uses H = [1, d, -L] and adds qL * moved).
``strain`` False fixes e = 0: its variance stays 0, so updates never move it.

Every product is written out in scalars in a fixed order: the replay must give the same
floats as the live node, run after run (golden outputs).
"""
from __future__ import annotations

import math
from typing import Protocol


class Noise(Protocol):
    """The parameters the track reads (EstimatorParams, or its copy for no drum geometry)."""

    length_noise: float       # qL, m^2 per m travelled
    radius_noise: float       # qr, m^2 per m travelled
    strain_noise: float       # qe, per s
    event_sigma: float        # sqrt(R), m


class LengthTrack:
    """One Kalman filter on [rho_a, r, e] (see the module doc), with its place in the
    layer model: ``bounds`` (decreasing lengths, at this track's strain, where the radius
    steps), ``steps`` (what lies below each: layer or -1 inside a change, change index,
    fraction), ``pos`` (how many bounds lie above the length), ``layer`` and ``crossing``
    (the layer change last crossed, until it is refitted)."""

    __slots__ = ('rho_a', 'theta_a', 't_a', 'r', 'e', 'P', 'travel_a', 'layer', 'score',
                 'rejects', 'reject_sensors', 'strain', 'crossing', 'name', 'bounds',
                 'steps', 'pos', 'fits', 'misfits')

    def __init__(self, name: str, strain: bool) -> None:
        self.name = name
        self.strain = strain
        self.bounds: list[float] = []
        self.steps: list[tuple[int, int, float]] = [(0, -1, 0.0)]
        self.pos = 0
        self.start(math.nan, 1.0, 0.0, 0.0, 0.1, 1e-6, 0.0, 0.0, 0)

    def start(self, length: float, var: float, theta: float, stamp: float, r: float,
              var_r: float, var_e: float, travel: float, layer: int,
              lever: float = 0.0) -> None:
        """Start at ``length``; ``lever`` is the L of the event that gave it, if any.

        A length identified from an event is its nominal rho = rho - e L: with the strain
        model the true length is uncertain by L * sigma_e too, correlated with e:

            P = [[var + L^2 var_e, 0, L var_e], [0, var_r, 0], [L var_e, 0, var_e]]
        """
        self.rho_a = length
        self.theta_a = theta
        self.t_a = stamp
        self.r = r
        self.e = 0.0
        if self.strain:
            self.P = [var + lever * lever * var_e, 0.0, lever * var_e, var_r, 0.0, var_e]
        else:
            self.P = [var, 0.0, 0.0, var_r, 0.0, 0.0]
        self.travel_a = travel        # total travel at the anchor
        self.layer = layer
        self.score = 0.0              # event log-likelihood, forgotten (model choice)
        self.rejects = 0
        self.reject_sensors: set[int] = set()
        self.fits = 0                 # events accepted / rejected since the start
        self.misfits = 0
        self.crossing: tuple[int, int] | None = None

    def predict(self, theta: float) -> float:
        """rho(theta) = rho_a + r (theta - theta_a)."""
        return self.rho_a + self.r * (theta - self.theta_a)

    def variance(self, theta: float, travel: float, length_noise: float) -> float:
        """var(theta) = [1, d, 0] P [1, d, 0]' + qL (travel - travel_a)."""
        p00, p01, _, p11, _, _ = self.P
        d = theta - self.theta_a
        return p00 + 2.0 * d * p01 + d * d * p11 + length_noise * (travel - self.travel_a)

    def move_anchor(self, theta: float, stamp: float, travel: float, params: Noise) -> None:
        """Predict the state to drum angle ``theta``: x = F x, P = F P F' + Q."""
        d = theta - self.theta_a
        p00, p01, p02, p11, p12, p22 = self.P
        moved = max(0.0, travel - self.travel_a)
        self.P = [p00 + 2.0 * d * p01 + d * d * p11 + params.length_noise * moved,
                  p01 + d * p11, p02 + d * p12, p11 + params.radius_noise * moved, p12,
                  p22 + (params.strain_noise * max(0.0, stamp - self.t_a) if self.strain
                         else 0.0)]
        self.rho_a += self.r * d
        self.theta_a = theta
        self.t_a = stamp
        self.travel_a = travel

    def innovation(self, theta: float, rho_nominal: float, L: float, travel: float,
                   params: Noise) -> tuple[float, float]:
        """(y, S) of an event at ``theta`` from the current anchor: H = [1, d, -L],
        y = rho_nominal + e L - rho(theta), S = H P H' + qL * moved + R."""
        d = theta - self.theta_a
        p00, p01, p02, p11, p12, p22 = self.P
        ph0 = p00 + d * p01 - L * p02             # P H'
        ph1 = p01 + d * p11 - L * p12
        ph2 = p02 + d * p12 - L * p22
        s = (ph0 + d * ph1 - L * ph2 + params.length_noise * max(0.0, travel - self.travel_a)
             + params.event_sigma ** 2)
        residual = rho_nominal + self.e * L - self.predict(theta)
        return residual, s

    def update(self, theta: float, stamp: float, rho_nominal: float, L: float, travel: float,
               params: Noise) -> None:
        """Move the anchor to the event, then the update with H = [1, 0, -L]."""
        self.move_anchor(theta, stamp, travel, params)
        p00, p01, p02, p11, p12, p22 = self.P
        a0 = p00 - L * p02                        # P H' = K S
        a1 = p01 - L * p12
        a2 = p02 - L * p22
        s = a0 - L * a2 + params.event_sigma ** 2     # S = H P H' + R
        innovation = rho_nominal - (self.rho_a - self.e * L)     # y = z - H x
        self.rho_a += a0 / s * innovation         # x = x + K y
        self.r += a1 / s * innovation
        self.e += a2 / s * innovation
        self.P = [p00 - a0 * a0 / s, p01 - a0 * a1 / s, p02 - a0 * a2 / s,   # P - K S K'
                  p11 - a1 * a1 / s, p12 - a1 * a2 / s, max(0.0, p22 - a2 * a2 / s)]

    def step_radius(self, r_new: float, var_new: float, angle_var: float) -> None:
        """At a layer threshold (anchor on it): the radius beyond it, r = r_new with
        var(r) = var_new, decorrelated; an angle uncertainty ``angle_var`` of where the
        change is becomes a length variance (r_new - r)^2 angle_var."""
        p00, _, p02, _, _, p22 = self.P
        self.P = [p00 + (r_new - self.r) ** 2 * angle_var, 0.0, p02, var_new, 0.0, p22]
        self.r = r_new

    def jump_radius(self, dr: float, var_length: float, var_r_min: float) -> None:
        """A layer change detected from the events (anchor on it): r += dr, the length
        variance grows by ``var_length``, var(r) at least ``var_r_min``, decorrelated."""
        self.r += dr
        self.P[0] += var_length
        self.P[3] = max(self.P[3], var_r_min)
        self.P[1] = self.P[4] = 0.0

    def set_radius(self, r: float, var_r: float) -> None:
        """r and var(r) set, their correlations kept (a blended radius at the start)."""
        self.r = r
        self.P[3] = var_r

    def widen_radius(self, var_r_min: float) -> None:
        """var(r) at least ``var_r_min`` (the radius no longer tied to a layer)."""
        self.P[3] = max(self.P[3], var_r_min)

    @property
    def radius_variance(self) -> float:
        return self.P[3]

    @property
    def strain_variance(self) -> float:
        return self.P[5]

    def reject_run(self, sensor: int, outlier: bool = False) -> None:
        """A rejected event; ``outlier``: far from every event of its colour (a misread
        or spurious detection, not a misfit of the model)."""
        self.rejects += 1
        self.misfits += not outlier
        self.reject_sensors.add(sensor)

    def accept_run(self) -> None:
        self.fits += 1
        self.rejects = 0
        self.reject_sensors.clear()
