"""The drum model: four parameters fitted from the events, predicting every layer change.

    x = [C, r0, p, n]     cable on the drum at length 0 (zero strain), axis radius of the
                          first layer, radial step per layer, turns per layer (real)

Layer i lies at r_i = r0 + i p and holds 2 pi n r_i of cable, so the change between layers
i and i + 1 (the length below which the cable is on layer i + 1) is at

    b_i(x) = C - 2 pi n sum_{j <= i} r_j - pi c r_{i+1}
           = C - 2 pi n ((i + 1) r0 + p i (i + 1) / 2) - pi c (r0 + (i + 1) p)

where the cable climbs to layer i + 1 over a crossover of c turns (configured, not fitted:
it moves every change alike, as C does), its radius ramping from r_i to r_{i+1}: a sharp
change at mid-ramp holds the same cable, half a crossover (pi c r) after it begins. The
configuration gives x0 with its uncertainty P0 (C unknown: a prior so wide it says
nothing); observations are the radius r_i learned on a layer whose index is certain and the
position b_i of a change seen by the events. The fit minimises

    (x - x0)' P0^-1 (x - x0) + sum_i (r_i - r(x)_i)^2 / var_r_i + sum_i (b_i - b(x)_i)^2 / var_b_i

by Gauss-Newton in units of the prior sigmas (``s = (x - x0) / sigma0``, so P0 = I and the
normal matrix stays well conditioned with C free); the prediction of a change and its
variance are b_i(x) and J_i Sigma J_i' (Sigma: the inverse normal matrix). A change once
seen is used where it was seen (``LayerModel``); the model predicts the others.
"""
from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi
FREE = 1e4                     # m: the prior sigma of a quantity the configuration does not give
RADIUS_FLOOR = 2e-5            # m: a learned radius is not better than this (crossover, strain)


class DrumFit:
    """Fitted drum parameters (module doc). ``coiled`` None: C is unknown."""

    def __init__(self, coiled: float | None, coiled_sigma: float, r0: float, r0_sigma: float,
                 pitch: float, pitch_sigma: float, turns: float, turns_sigma: float,
                 crossover: float = 0.0) -> None:
        self.crossover = crossover
        self.x0 = np.array([coiled if coiled is not None else 0.0, r0, pitch, turns])
        self.sigma0 = np.array([coiled_sigma if coiled is not None else FREE, r0_sigma,
                                pitch_sigma, turns_sigma])
        self.reset()

    def reset(self) -> None:
        self.radii: dict[int, tuple[float, float]] = {}      # layer -> (r, var)
        self.changes: dict[int, tuple[float, float]] = {}    # change -> (b, var)
        self.x = self.x0.copy()
        self.cov = np.diag(self.sigma0 ** 2)

    @property
    def coiled_known(self) -> bool:
        return self.sigma0[0] < FREE or bool(self.changes)

    # The model ------------------------------------------------------------------------------
    def bound_of(self, x: np.ndarray, i: int) -> float:
        c, r0, p, n = x
        climb = math.pi * self.crossover
        return float(c - TWO_PI * n * ((i + 1) * r0 + p * i * (i + 1) / 2.0)
                     - climb * (r0 + (i + 1) * p))

    def bound_jacobian(self, x: np.ndarray, i: int) -> np.ndarray:
        _, r0, p, n = x
        climb = math.pi * self.crossover
        return np.array([1.0, -TWO_PI * n * (i + 1) - climb,
                         -TWO_PI * n * i * (i + 1) / 2.0 - climb * (i + 1),
                         -TWO_PI * ((i + 1) * r0 + p * i * (i + 1) / 2.0)])

    def bound(self, i: int) -> tuple[float, float]:
        """Predicted change i (zero-strain length) and its variance."""
        j = self.bound_jacobian(self.x, i)
        return self.bound_of(self.x, i), float(j @ self.cov @ j)

    def radius(self, i: int) -> tuple[float, float]:
        """Predicted radius of layer i and its variance."""
        j = np.array([0.0, 1.0, float(i), 0.0])
        return float(self.x[1] + i * self.x[2]), float(j @ self.cov @ j)

    # The fit --------------------------------------------------------------------------------
    def observe_radius(self, layer: int, r: float, var: float) -> None:
        self.radii[layer] = (r, max(var, RADIUS_FLOOR ** 2))

    def observe_change(self, index: int, b: float, var: float) -> None:
        self.changes[index] = (b, var)

    def fit(self, iterations: int = 4) -> float:
        """Gauss-Newton from the prior; returns the chi-square of the observations at the fit
        (their misfit, against the number of observations: a drum of this kind fits)."""
        sigma0 = self.sigma0
        x = self.x0.copy()
        chi2 = 0.0
        for _ in range(iterations):
            s = (x - self.x0) / sigma0
            h = np.eye(4)
            g = -s                                  # minus the prior's gradient
            chi2 = 0.0
            for layer, (r, var) in self.radii.items():
                j = np.array([0.0, 1.0, float(layer), 0.0]) * sigma0
                y = r - (x[1] + layer * x[2])
                h += np.outer(j, j) / var
                g += j * y / var
                chi2 += y * y / var
            for index, (b, var) in self.changes.items():
                j = self.bound_jacobian(x, index) * sigma0
                y = b - self.bound_of(x, index)
                h += np.outer(j, j) / var
                g += j * y / var
                chi2 += y * y / var
            step = np.linalg.solve(h, g)
            x = x + step * sigma0
            if float(np.max(np.abs(step))) < 1e-9:
                break
        self.x = x
        self.cov = np.linalg.inv(h) * np.outer(sigma0, sigma0)
        return chi2

    # State ----------------------------------------------------------------------------------
    def export(self) -> dict[str, dict[str, list[float]]]:
        return {'radii': {str(k): list(v) for k, v in sorted(self.radii.items())},
                'changes': {str(k): list(v) for k, v in sorted(self.changes.items())}}

    def restore(self, state: dict[str, dict[str, list[float]]]) -> None:
        self.reset()
        for key, value in state.get('radii', {}).items():
            self.observe_radius(int(key), float(value[0]), float(value[1]))
        for key, value in state.get('changes', {}).items():
            self.observe_change(int(key), float(value[0]), float(value[1]))
        self.fit()
