"""A cable's strain scale measured from its accepted events, independent of any prediction.

What an event measures (``core/simulator.py``, eq. 3 with the strain): mark k1 faces sensor
k when ``(1 + e) M = rho + c``, M = (K - k1) dc + b its material distance from B, c = h - k dm
the sensor's distance below the exit A; the drum gives ``rho = (1 + e) S(theta) - p``, S the
material off the drum, p the path from the drum to A. Both together:

    S(theta_i) = rho_nom_i + p - e_i span_i / (1 + e_i),    span_i = p - c_i = p - h + k dm

rho_nom = M - c is the event's table length (eq. 4). The events and the drum both see the
MATERIAL (where the marks are painted): the stretch of the free cable, e rho, cancels out
of them; what is left is the stretch of the cable between the drum and the sensor that saw
the mark, e_i span_i (3.4 to 15.4 m on the paper29 mast with p = 16 m). That is the only
strain the events can measure. Within one drum layer S is linear in the drum angle, so with
e_i = k e_c,i (e_c = T / EA_conf from the monitor's statics at the event's stamp; k =
EA_conf / EA) each accepted event gives one row of a linear least squares, per cable:

    rho_nom_i = a_l + R_l (theta_i - theta_0) + k e_c,i span_i + v_i,   v_i ~ N(0, s^2)

a_l, R_l per drum layer l (the material length at theta_0 and the material radius: the
radius errors are fitted, not assumed), k common. The strain's regressor changes with the
sensor (span) and with the tension at the same drum angle (e_c), a radius error only with
the drum angle: they are told apart, a little, by the events of different sensors. s: the
residuals' RMS, at least ``min_sigma``. Residuals beyond ``gate`` s are dropped and the fit
made again (a misread mark, a length one mark off). var(k) = s^2 [(X'X)^-1]_kk.

``sensor_offsets`` adds one unknown offset per sensor but the first (mounting errors of the
mast, o_k): static strain and a linear trend of the offsets along the mast are then one and
the same, and only the changes of e_c over time inform k (much weaker: see doc/robot.md).
Without it, sensor offsets are assumed known (table or calibrated) to well below e span:
an offset trend of 1.5 mm over the mast biases k by about 1.5 mm / (e 12 m).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

import numpy as np


@dataclass
class EventFitParams:
    memory: int = 5000            # events kept per cable (the fit is over these)
    min_events: int = 30          # fewer: no fit
    min_sigma: float = 0.001      # m, least residual sigma (model errors)
    gate: float = 4.0             # residual sigmas beyond which an event is dropped
    sensor_offsets: bool = False  # fit an offset per sensor (module doc)


@dataclass(frozen=True)
class EventFit:
    k: float                      # EA_conf / EA
    sigma: float                  # its standard deviation
    events: int                   # used
    dropped: int                  # beyond the gate
    residual_sigma: float         # m


class StrainEvents:
    """The accepted events of one cable: ``add`` one, ``fit`` the least squares."""

    def __init__(self, params: EventFitParams | None = None) -> None:
        self.params = params or EventFitParams()
        self.rows: deque = deque(maxlen=self.params.memory)

    def add(self, theta: float, nominal: float, span: float, layer: int, sensor: int,
            configured_strain: float) -> bool:
        values = (theta, nominal, span, configured_strain)
        if not all(math.isfinite(v) for v in values) or layer < 0:
            return False
        self.rows.append((theta, nominal, span, float(layer), float(sensor), configured_strain))
        return True

    def fit(self) -> EventFit | None:
        """The least squares of the module doc; None when there are too few events or the
        strain is not separable from the layers' lines (a singular design)."""
        p = self.params
        if len(self.rows) < p.min_events:
            return None
        data = np.array(self.rows)
        theta, z, span, layer, sensor, e_c = data.T
        theta = theta - theta[0]
        columns = []
        for value in np.unique(layer):
            m = (layer == value).astype(float)
            columns += [m, m * theta]
        if p.sensor_offsets:
            for value in np.unique(sensor)[1:]:
                columns.append((sensor == value).astype(float))
        columns.append(e_c * span)
        x = np.column_stack(columns)
        # scaled columns: theta (hundreds of rad) beside e span (millimetres)
        scale = np.maximum(np.max(np.abs(x), axis=0), 1e-300)
        xs = x / scale
        use = np.ones(len(z), dtype=bool)
        for _ in range(3):
            if use.sum() < p.min_events:
                return None
            a = xs[use]
            coef, _, rank, _ = np.linalg.lstsq(a, z[use], rcond=None)
            if rank < a.shape[1]:
                return None
            residual = z - xs @ coef
            dof = max(1, int(use.sum()) - a.shape[1])
            s = max(p.min_sigma, math.sqrt(float(residual[use] @ residual[use]) / dof))
            keep = np.abs(residual) <= p.gate * s
            if np.array_equal(keep, use):
                break
            use = keep
        info = a.T @ a
        try:
            cov = np.linalg.inv(info)
        except np.linalg.LinAlgError:
            return None
        var = float(cov[-1, -1]) * s * s / scale[-1] ** 2
        if not var > 0.0 or not math.isfinite(var):
            return None
        return EventFit(float(coef[-1] / scale[-1]), math.sqrt(var), int(use.sum()),
                        int(len(z) - use.sum()), s)
