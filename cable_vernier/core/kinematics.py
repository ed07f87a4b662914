"""Inverse kinematics of a simple CDPR: cable lengths from the platform position.

Winch i lets its cable out at anchor A_i (a top corner of the frame); the cable is attached to
the platform at B_i = p + b_i (platform translating, no rotation). The cable length is
|A_i - B_i|. Used by the demo to make every simulated winch follow a platform trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class Frame:
    """A box frame with one winch exit at each top corner, the origin at a bottom corner."""

    width: float = 20.0     # m, along x
    depth: float = 20.0     # m, along y
    height: float = 15.0    # m, along z
    platform_half_size: float = 0.5   # m, attachments at the corners of a square

    def anchors(self, count: int = 4) -> np.ndarray:
        """(count, 3) exit points: the top corners, in order around the frame."""
        corners = np.array([[0.0, 0.0, self.height], [self.width, 0.0, self.height],
                            [self.width, self.depth, self.height],
                            [0.0, self.depth, self.height]])
        if not 1 <= count <= 4:
            raise ValueError(f'a box frame has 4 top corners (asked for {count} winches)')
        return corners[:count]

    def attachments(self, count: int = 4) -> np.ndarray:
        """(count, 3) attachment offsets b_i on the platform, facing their anchors."""
        h = self.platform_half_size
        offsets = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
        return offsets[:count]

    def centre(self) -> np.ndarray:
        return np.array([self.width / 2, self.depth / 2, self.height / 3])


def cable_lengths(anchors: np.ndarray, attachments: np.ndarray,
                  position: np.ndarray) -> np.ndarray:
    """Cable lengths |A_i - (p + b_i)| for the platform at ``position``, shape (n,)."""
    return np.linalg.norm(anchors - (np.asarray(position, dtype=float) + attachments), axis=1)


@dataclass(frozen=True)
class Trajectory:
    """A smooth closed platform path starting at rest at ``start``, period ``period``.

    x = ax (1 - cos wt), y = ay sin² wt, z = az (1 - cos 2wt) / 2: the velocity is zero at
    t = 0 (the winches start gently), the peak speed about ax w.
    """

    start: tuple[float, float, float]
    amplitude: tuple[float, float, float] = (3.0, 3.0, 1.5)
    period: float = 40.0    # s

    def position(self, t: float) -> np.ndarray:
        w = 2 * math.pi / self.period
        ax, ay, az = self.amplitude
        offset = np.array([ax * (1 - math.cos(w * t)), ay * math.sin(w * t) ** 2,
                           az * (1 - math.cos(2 * w * t)) / 2])
        return np.asarray(self.start, dtype=float) + offset

    @classmethod
    def around(cls, centre: np.ndarray, amplitude: tuple[float, float, float] = (3.0, 3.0, 1.5),
               period: float = 40.0) -> 'Trajectory':
        """A trajectory whose excursion is centred on ``centre``."""
        ax, ay, az = amplitude
        start = np.asarray(centre, dtype=float) - np.array([ax, ay / 2, az / 2])
        return cls(start=tuple(float(v) for v in start), amplitude=amplitude, period=period)

    def lengths(self, t: float, anchors: np.ndarray, attachments: np.ndarray) -> np.ndarray:
        return cable_lengths(anchors, attachments, self.position(t))

    def length_rates(self, t: float, anchors: np.ndarray, attachments: np.ndarray,
                     dt: float = 1e-3) -> np.ndarray:
        """d(length)/dt by central difference, m/s."""
        return (self.lengths(t + dt, anchors, attachments)
                - self.lengths(t - dt, anchors, attachments)) / (2 * dt)
