"""Readout: what can be read of a LengthEstimator (its length, sigma, radius, strain,
diagnostics status and layer model), a base class of it with no state of its own.

The published sigma is that of the active track at the latest angle (``LengthTrack.variance``
with ``length_noise`` per metre travelled), plus the doubt of a wrong drum geometry
(``gating.GeometryDoubt``) while one is suspected:

    sigma = sqrt(P_track + (|y_0| + (d_cable / r) |s - s_0|)^2 + var_common + var_scale)

with var_common the common shift of the mast and cable offsets and var_scale that of the
print errors' trend along the cable at this length (``calibration``).
"""
from __future__ import annotations

from collections import deque
import math
from typing import TYPE_CHECKING

from cable_vernier.core.tracking.outputs import EstimatorState

if TYPE_CHECKING:   # annotations only
    from cable_vernier.core.tracking.calibration import Calibration
    from cable_vernier.core.tracking.evidence import Evidence
    from cable_vernier.core.tracking.gating import GeometryDoubt
    from cable_vernier.core.tracking.health import SensorHealth
    from cable_vernier.core.tracking.identify import Identification
    from cable_vernier.core.tracking.kalman import LengthTrack
    from cable_vernier.core.tracking.layers import LayerModel
    from cable_vernier.core.tracking.params import EstimatorParams


class Readout:
    """Read-only views of the estimator's state (set by ``LengthEstimator``)."""

    state: EstimatorState
    params: 'EstimatorParams'
    counters: dict[str, int]
    cable_diameter: float
    geometry_dropped: bool
    layers: 'LayerModel'
    evidence: 'Evidence'
    identify: 'Identification'
    health: 'SensorHealth'
    doubt: 'GeometryDoubt'
    calibration: 'Calibration'
    _active: 'LengthTrack'
    _tracks: list['LengthTrack']
    _tracking: bool
    _travel: float
    _times: deque[float]
    _angles: deque[float]
    _last_reason: str

    @property
    def _r(self) -> float:
        return self._active.r

    @property
    def _layer(self) -> int:
        return self._active.layer

    @property
    def length(self) -> float | None:
        if self.state != EstimatorState.TRACKING or not self._times:
            return None
        return self._active.predict(self._angles[-1])

    @property
    def sigma(self) -> float | None:
        if self.state != EstimatorState.TRACKING or not self._times:
            return None
        return self._sigma_at(self._angles[-1])

    @property
    def radius(self) -> float | None:
        """Drum radius of the current layer (strain removed), m."""
        if self.state != EstimatorState.TRACKING:
            return None
        return self._active.r / (1.0 + self._active.e)

    @property
    def strain(self) -> float | None:
        """Estimated cable strain (from the strain model, whether or not it is in use)."""
        if self.state != EstimatorState.TRACKING:
            return None
        return self._tracks[1].e

    @property
    def strain_sigma(self) -> float | None:
        if self.state != EstimatorState.TRACKING:
            return None
        return math.sqrt(max(self._tracks[1].strain_variance, 0.0))

    @property
    def strain_compensated(self) -> bool:
        """Whether the strain model is the one giving the length (strain significant)."""
        return self.state == EstimatorState.TRACKING and self._active.strain

    @property
    def shift_margin(self) -> float:
        """Nats by which the colours seen since the length was identified (or set) favour it
        over its most likely whole-mark shift; NaN when not tracking. It drops the length
        at -shift_alarm, and an identification is published from +shift_confirm."""
        return self.evidence.margin if self._tracking else math.nan

    @property
    def confirming(self) -> bool:
        """A length was identified and waits for ``confirm_events`` events to fit it."""
        return self._tracking and self.evidence.confirming

    @property
    def hypotheses_alive(self) -> int:
        if self.state == EstimatorState.TRACKING:
            return 1
        return self.identify.hypotheses()

    def sensor_health(self) -> list[str]:
        return list(self.health.state)

    def layer_model(self) -> dict[str, list[float]]:
        """Layer changes (m of cable length, learned where seen) and learned radii (m)."""
        layers = self.layers
        return {'bounds': list(layers.bounds),
                'bound_sigma': [math.sqrt(v) for v in layers.bound_var],
                'radii': [layers.learned.get(i, (math.nan, 0.0))[0]
                          for i in range(len(layers.bounds) + 1)]}

    def status(self) -> dict[str, str | float | int]:
        out: dict[str, str | float | int] = {
            'state': self.state.value, 'reason': self._last_reason}
        length = self.length
        out['length'] = length if length is not None else math.nan
        sigma = self.sigma
        out['sigma'] = sigma if sigma is not None else math.nan
        radius = self.radius
        out['radius'] = radius if radius is not None else math.nan
        strain = self.strain
        out['strain'] = strain if strain is not None else math.nan
        out['strain_compensated'] = int(self.strain_compensated)
        out['layer'] = self._layer
        out['layer_geometry'] = ('dropped' if self.geometry_dropped
                                 else 'predicted' if self.layers.nominal else 'learned')
        out['confirming'] = int(self.confirming)
        out['shift_margin'] = self.shift_margin
        # the stated mast and cable tolerances contradicted by the events (``calibration``)
        out['calibration_warning'] = self.calibration.warning
        out['sparse_warning'] = self.sparse_warning
        out['hypotheses_alive'] = self.hypotheses_alive
        for i, h in enumerate(self.health.state):
            out[f'sensor_{i + 1}'] = h
        out.update(self.counters)
        return out

    def _sigma_at(self, theta: float) -> float:
        var = self._active.variance(theta, self._travel, self.params.length_noise)
        # the common shift of the mast and cable offsets, never learned (0 when not learned)
        var += self.calibration.common_variance
        var += self.calibration.scale_variance(self._active.predict(theta))
        if self.doubt.since is not None:
            residual, since = self.doubt.since
            doubt = residual + self.cable_diameter / self._active.r * abs(self._travel - since)
            var += doubt * doubt
        return math.sqrt(var) if var > 0.0 else 0.0
