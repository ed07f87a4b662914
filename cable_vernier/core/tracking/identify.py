"""Identification: the estimator's glue to an identification filter (``core.initialization``)
while the length is unknown.

The filter is fed the odometry, the cable travelled since it started,

    travel = (theta - theta_0) r_odo,

each time it moved more than 2 mm from the travel last fed (the estimator feeds it only up
to the colour stream's time and never inside a pulse), and every event at its centre's
travel. ``r_odo`` is chosen once per filter: the layer of the last known length (after a
loss the cable is still about there), else the mid-range layer. A prior (L_p, sigma_p at
angle theta_p) is brought to the latest angle the same way: L_p + r_odo (theta - theta_p).

Once the filter declares a length L_f (at the event's travel), with sigma >= event_sigma,
it is snapped to the nearest table length rho of that event's sensor and colour when

    |rho - L_f| <= 3 sigma + 0.01 m      (then sigma = event_sigma)

and brought to now: L = rho + (theta_now - theta_event) r(layer of rho).
"""
from __future__ import annotations

import logging
import math
from typing import Any

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization import make_filter
from cable_vernier.core.tracking.layers import LayerModel
from cable_vernier.core.tracking.mark_index import MarkIndex
from cable_vernier.core.tracking.params import EstimatorParams

LOG = logging.getLogger(__name__)

# m: the odometry is fed when the travel moved more than this since it was last fed
ODOMETRY_STEP = 0.002


class Identification:
    """The identification filter of one estimator (``filter`` is None while tracking)."""

    def __init__(self, config: WinchConfig, params: EstimatorParams, index: MarkIndex,
                 layers: LayerModel) -> None:
        self.config = config
        self.params = params
        self.index = index
        self.layers = layers
        self.nominal_radius = config.drum.radius
        self.cable_diameter = config.drum.cable_diameter
        self.reset()

    def reset(self) -> None:
        self.filter: Any = None
        self.origin = 0.0                 # drum angle the odometry is counted from
        self.fed = 0.0                    # travel last fed
        self.prior: tuple[float, float, float] | None = None   # (length, sigma, angle)
        self.last_length: float | None = None                  # before the length was lost
        self.radius = self.choose_radius()

    def choose_radius(self) -> float:
        """r_odo: the layer of the last known length if any, else the mid-range layer;
        without drum geometry, the last learned radius, else the nominal one a layer up."""
        layers = self.layers
        if not layers.bounds:
            if layers.base in layers.learned:
                return layers.learned[layers.base][0]
            return self.nominal_radius + self.cable_diameter
        where = (self.last_length if self.last_length is not None
                 else 0.5 * (self.index.rho_min + self.index.rho_max))
        return layers.prior(layers.layer_of(where))[0]

    def make_filter(self, latest: float | None) -> Any:
        """A new filter (``latest``: the latest encoder angle, None before any); the place
        to wrap it (tests and benchmarks record or falsify what it is told)."""
        p = self.params
        self.radius = self.choose_radius()
        kwargs: dict[str, Any] = {'misread': p.misread, 'miss': p.miss,
                                  'spurious': p.spurious,
                                  'odometry_sigma_rel': p.odometry_sigma_rel}
        if self.prior is not None:
            length, sigma, angle = self.prior
            theta = latest if latest is not None else angle
            kwargs['prior_length'] = length + self.radius * (theta - angle)
            kwargs['prior_sigma'] = sigma
        return make_filter(p.init_method, self.config, **kwargs)

    def start(self, latest: float | None, origin: float | None = None) -> None:
        """A fresh filter, its odometry counted from drum angle ``origin`` (default: the
        latest encoder angle, 0 before any)."""
        self.filter = self.make_filter(latest)
        if origin is None:
            origin = latest if latest is not None else 0.0
        self.origin = origin
        self.fed = 0.0

    def stop(self) -> None:
        """A length is known (identified or given): no filter, and the prior is used."""
        self.filter = None
        self.prior = None

    def odometry(self, angle: float, latest: float) -> None:
        """The drum at ``angle`` (``latest``: the latest encoder angle)."""
        travel = (angle - self.origin) * self.radius
        if abs(travel - self.fed) > ODOMETRY_STEP:
            self.fed = travel
            try:
                self.filter.on_odometry(travel)
            except Exception as exc:  # noqa: BLE001 - foreign filter: never crash
                LOG.warning('initialization filter failed on odometry: %s', exc)
                self.start(latest, angle)
                # As it always was: the odometry fed so far is kept (not 0.0).
                self.fed = travel

    def event(self, sensor: int, colour: int, theta: float) -> tuple[bool, bool]:
        """An event at drum angle ``theta``: (identified, failed)."""
        travel = (theta - self.origin) * self.radius
        filt = self.filter
        try:
            filt.on_event(travel, sensor, colour)
            return filt.identified, filt.failed
        except Exception as exc:  # noqa: BLE001 - foreign filter: never crash
            LOG.warning('initialization filter failed on an event: %s', exc)
            return False, True

    def identified(self, sensor: int, colour: int, theta: float, theta_now: float
                   ) -> tuple[float, float, float] | None:
        """The declared length snapped to the event's and brought to ``theta_now``, its
        sigma, and the lever of the mark that gave it (eq. 3, for the strain); None when
        the filter's length is not a number."""
        length = self.filter.length()
        sigma = self.filter.sigma()
        if length is None or not math.isfinite(length):
            return None
        event_sigma = self.params.event_sigma
        sigma = max(sigma or 0.0, event_sigma)
        rhos = self.index.by_key.get((sensor, colour), ([], []))[0]
        nearest = min(rhos, key=lambda r: abs(r - length), default=None)
        if nearest is not None and abs(nearest - length) <= 3.0 * sigma + 0.01:
            length, sigma = nearest, event_sigma
        length += (theta_now - theta) * self.layers.prior(self.layers.layer_of(length))[0]
        return length, sigma, self.index.lever_at(length, sensor)

    def hypotheses(self) -> int:
        """Hypotheses the filter keeps alive (0 without one)."""
        if self.filter is None:
            return 0
        try:
            return len(self.filter.hypotheses())
        except Exception:  # noqa: BLE001 - diagnostics only
            return 0
