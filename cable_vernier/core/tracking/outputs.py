"""What the estimator gives: its state, a length per encoder sample, the sensor events, and
the arrays of a fed batch."""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
import math
from typing import NamedTuple

import numpy as np


class EstimatorState(str, Enum):
    UNINITIALIZED = 'uninitialized'
    INITIALIZING = 'initializing'
    TRACKING = 'tracking'
    LOST = 'lost'


class LengthSample(NamedTuple):
    """The length at one encoder sample (a named tuple: cheap on the 1 kHz path)."""

    stamp: float
    length: float                     # m
    velocity: float                   # m/s (positive when paying out)
    sigma: float                      # m, standard deviation of length


class FeedResult:
    """What :meth:`LengthEstimator.feed` gave for a batch of inputs: the length samples as
    arrays (``index``: the input that gave each) and the events with their input's index."""

    __slots__ = ('index', 'stamp', 'length', 'velocity', 'sigma', 'events')

    def __init__(self, index: np.ndarray, stamp: np.ndarray, length: np.ndarray,
                 velocity: np.ndarray, sigma: np.ndarray,
                 events: list[tuple[int, list['VernierEvent']]]) -> None:
        self.index = index
        self.stamp = stamp
        self.length = length
        self.velocity = velocity
        self.sigma = sigma
        self.events = events

    def samples(self) -> list[tuple[int, LengthSample]]:
        """(input index, LengthSample) pairs, as the per-input calls return them."""
        return [(int(i), LengthSample(t, x, v, s)) for i, t, x, v, s in zip(
            self.index.tolist(), self.stamp.tolist(), self.length.tolist(),
            self.velocity.tolist(), self.sigma.tolist())]


@dataclass(frozen=True)
class VernierEvent:
    stamp: float                      # s, time of the mark centre
    sensor: int                       # 1-based
    mark: int                         # k1 of the matched mark, 0 when unmatched
    colour: int                       # colour id seen
    rho: float                        # m, length of the matched event (strain compensated)
    residual: float                   # m, rho minus the prediction before the update
    accepted: bool
    reason: str = ''                  # why it was rejected / what it was used for
    # accepted events while tracking (else NaN / -1): what the stiffness refinement needs
    # (core/robot/stiffness.py), independent of the length the track predicted
    theta: float = math.nan           # rad, drum angle at the mark centre
    nominal: float = math.nan         # m, the event's table length (eq. 4, no strain)
    span: float = math.nan            # m, cable from the drum to the sensor (path - h + k dm)
    layer: int = -1                   # drum layer of the track (-1: inside a change)
