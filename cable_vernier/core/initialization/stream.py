"""A small event-stream simulator for evaluating the filters (it only draws detections; the
physical winch simulator is ``core/simulator.py``).

A cable at ``initial_length`` moves along true travel waypoints, stopped at [0, rho_max].
Every pair strictly inside a segment (1 nm margin at the ends) is a detection at
``x = rho + N(0, jitter)``, unless missed (probability ``miss``); its colour is misread
(uniform among the others) with probability ``misread``. Spurious detections: Poisson with
``spurious / (1 - spurious) * pairs per metre`` per metre, any sensor, any colour. Odometry
reports ``true travel * (1 + N(0, odometry_error))``, the scale drawn once per stream.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization.tables import tables_for


@dataclass(frozen=True)
class StreamNoise:
    """Error rates of simulated detections.

    misread: a detection reports another colour (uniform among the others). miss: a mark
    passes unseen. spurious: fraction of detections that are not marks (Poisson along the
    travel, any sensor, any colour). jitter: standard deviation of a detection's position,
    m. odometry_error: standard deviation of the relative scale error of the odometry,
    drawn once per stream (a wrong drum radius).
    """

    misread: float = 0.0
    miss: float = 0.0
    spurious: float = 0.0
    jitter: float = 0.0
    odometry_error: float = 0.0

    @property
    def clean(self) -> bool:
        return not (self.misread or self.miss or self.spurious or self.jitter
                    or self.odometry_error)


@dataclass(frozen=True)
class SimEvent:
    """A simulated detection: odometry travel, sensor, colour; ground truth alongside."""

    travel: float
    sensor: int
    colour: int
    true_length: float
    spurious: bool = False
    along: float = 0.0      # true cable moved since the start (path length) at the event


@dataclass
class Stream:
    events: list[SimEvent]
    final_travel: float                 # odometry at the end of the motion
    turns: list[tuple[float, float]] = field(default_factory=list)  # (along, odometry)
    scale: float = 1.0                  # odometry / true travel


def simulate_events(config: WinchConfig, initial_length: float,
                    path: Sequence[float] | None = None, direction: str = 'coil',
                    max_travel: float = 10.0, noise: StreamNoise = StreamNoise(),
                    seed: int = 0, rng: np.random.Generator | None = None) -> Stream:
    """Detections for a cable starting at ``initial_length`` and moving along ``path``.

    ``path`` lists true travel waypoints from 0 (for example [0, -1, 0.5, -4]: coil 1 m,
    pay out 1.5 m, coil 4.5 m); by default one straight move of ``max_travel`` in
    ``direction`` ('coil' or 'uncoil'). The cable stops at the physical range [0, rho_max].
    Travel is reported as the odometry sees it (true travel times 1 + a scale error).
    """
    t = tables_for(config)
    if rng is None:
        rng = np.random.default_rng(seed)
    if path is None:
        if direction not in ('coil', 'uncoil'):
            raise ValueError(f'direction must be coil or uncoil (got {direction!r})')
        path = [0.0, -max_travel if direction == 'coil' else max_travel]
    points = [float(p) for p in path]
    if not points or points[0] != 0.0:
        points = [0.0] + points
    # Stop at the ends of the physical range.
    low, high = -initial_length, t.rho_max - initial_length
    clipped = [0.0]
    for p in points[1:]:
        clipped.append(min(max(p, low), high))
        if clipped[-1] != p:
            break
    scale = 1.0 + (rng.normal(0.0, noise.odometry_error) if noise.odometry_error else 0.0)
    palette = t.palette
    out: list[tuple[float, SimEvent]] = []     # (true path position, event)
    turns: list[tuple[float, float]] = []
    walked = 0.0
    for a, b in zip(clipped[:-1], clipped[1:]):
        if a == b:
            continue
        lo, hi = sorted((initial_length + a, initial_length + b))
        # A mark exactly at a turning point (or at the start) is not passed: 1 nm margin
        # so that float rounding of the grid does not decide it.
        inside = np.nonzero((t.rho > lo + 1e-9) & (t.rho < hi - 1e-9))[0]
        for i in inside:
            if noise.miss and rng.random() < noise.miss:
                continue
            colour = int(t.colour[i])
            if noise.misread and rng.random() < noise.misread:
                others = palette[palette != colour]
                colour = int(rng.choice(others))
            true_x = float(t.rho[i]) + (rng.normal(0.0, noise.jitter) if noise.jitter
                                        else 0.0)
            true_travel = true_x - initial_length
            along = walked + abs(true_travel - a)
            out.append((along, SimEvent(true_travel * scale, int(t.sensor[i]), colour,
                                        true_x, False, along)))
        if noise.spurious:
            rate = noise.spurious / (1 - noise.spurious) * t.pairs_per_metre
            for _ in range(int(rng.poisson(rate * abs(b - a)))):
                u = float(rng.uniform(0, 1))
                true_travel = a + u * (b - a)
                along = walked + u * abs(b - a)
                out.append((along, SimEvent(
                    true_travel * scale, int(rng.integers(1, t.sensors + 1)),
                    int(rng.choice(palette)), initial_length + true_travel, True, along)))
        walked += abs(b - a)
        turns.append((walked, b * scale))
    out.sort(key=lambda item: item[0])
    return Stream([e for _, e in out], clipped[-1] * scale, turns, scale)
