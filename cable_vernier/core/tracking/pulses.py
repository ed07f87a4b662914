"""Colour pulses: per sensor, a mark seen from its rising to its falling edge -> one event.

A reading is classified (``classify``: RGB rows by the colour classifier, or class ids as
given) into one class id per sensor, 0 for no mark, and placed on the drum at the encoder
angle interpolated at its time (``angle_at``). A pulse opens when a sensor sees a colour
and closes when it sees another (or none); its event is at the centre of its edges,

    theta_c = (theta_rise + theta_fall) / 2,   t_c = (t_rise + t_fall) / 2,

with the colour most often seen. A pulse gives no event (void) when

- 'no motion': it opened while the drum had not turned (``moving``) over the 0.2 s before;
- 'stuck': it spans more than ``max_angle`` = (stuck_travel + mark_width) / r of drum;
- 'reversed': the drum went beyond its edges by more than mark_width / (4 r_nominal) (a
  reversal inside the mark: the centre is not between the edges);
- 'sparse': an edge falls between two readings more than ``max_edge_step`` of cable apart
  (r_nominal x drum angle; at the rise, from the reading before it, when there is one). An edge
  is uniform over its step s, so the centre's error has the standard deviation
  sqrt((s_rise^2 + s_fall^2) / 48); the estimator sets max_edge_step = 4 sqrt(6)
  event_sigma, the step at which this is twice the event_sigma it assumes (at 2 sqrt(6),
  where they are equal, the demo's 100 Hz readings of cables at 1-1.5 m/s lost events it
  needed: 6.3 mm max instead of 2.5). Colour readings too sparse for the drum's speed (a
  low sample rate, a stalled process) then give no event rather than one placed
  centimetres off with a millimetre sigma.

A pulse is one mark: while it is open, another colour is flicker (a vote, counted in
``flicker``), and so is no colour while the drum has not turned over the 0.2 s before (the
mark cannot leave the sensor at rest); only no colour on a turning drum closes it. Marks are
dc apart with plain cable between them, so a colour change is never the next mark.

``PulseDetector.reading`` returns what a reading found, in order (the caller acts on each,
so an event of sensor 1 is handled before sensor 2's): ``Stuck`` (flag a sensor) and
``PulseEnd`` (a closed pulse, with its event unless void).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math
from typing import Any, NamedTuple, Union

import numpy as np

from cable_vernier.core.colors import ColourClassifier

TWO_PI = 2.0 * math.pi
UINT8 = np.dtype(np.uint8)
_NDARRAY = np.ndarray


def classify(classifier: ColourClassifier, sensors: int, readings: Any
             ) -> tuple[list[int] | None, int]:
    """Class ids of one reading ((sensors, 3) RGB 0..255, or (sensors,) ids) and how many
    ids were bad; None when the reading is not one of those."""
    if readings.__class__ is _NDARRAY and readings.dtype is UINT8 and \
            readings.shape == (sensors, 3):   # what the conversions give: no other check
        return classifier.classify_uint8(readings), 0
    if not isinstance(readings, np.ndarray):
        try:
            readings = np.asarray(readings)
        except Exception:  # noqa: BLE001 - anything unconvertible is bad input
            return None, 0
    shape = readings.shape
    dtype = readings.dtype
    # 'is UINT8' first: the common dtype, without a dtype comparison per reading
    uint8 = dtype is UINT8 or dtype == UINT8
    if not uint8 and dtype.kind not in 'ui':
        return None, 0
    if len(shape) == 2 and shape[0] == sensors and shape[1] == 3:
        if not uint8 and (readings.min() < 0 or readings.max() > 255):
            return None, 0
        if uint8:
            return classifier.classify_uint8(readings), 0
        return classifier.classify_rgb(readings.tolist()), 0
    if len(shape) == 1 and shape[0] == sensors:
        return classifier.classify_ids(readings.tolist())
    return None, 0


def angle_at(times: deque[float], angles: deque[float], t: float) -> float | None:
    """Drum angle at time ``t``, linear between encoder samples (the last one after them);
    None before the first one kept."""
    n = len(times)
    if n == 0 or t < times[0]:
        return None
    i = n - 1
    while i > 0 and times[i - 1] > t:
        i -= 1
    if i == 0:
        return angles[0]
    t0 = times[i - 1]
    t1 = times[i]
    if t >= t1:
        return angles[i]
    w = (t - t0) / (t1 - t0)
    return angles[i - 1] + w * (angles[i] - angles[i - 1])


def moving(times: deque[float], angles: deque[float], t: float, theta: float,
           threshold: float) -> bool:
    """Whether the drum turned by more than ``threshold`` in the 0.2 s before t.

    Several instants, not only t - 0.2 s: across a reversal the drum can come back to the
    angle it had 0.2 s before while it never stood still."""
    for back in (0.2, 0.15, 0.1, 0.05):
        before = angle_at(times, angles, t - back)
        if before is None:
            return True
        if abs(theta - before) > threshold:
            return True
    return False


@dataclass
class Pulse:
    """The open mark of one sensor."""

    on: bool = False
    colour: int = 0
    votes: dict[int, int] = field(default_factory=dict)
    theta_rise: float = 0.0
    theta_last: float = 0.0
    t_rise: float = 0.0
    t_last: float = 0.0
    theta_min: float = 0.0
    theta_max: float = 0.0
    void: str = ''
    rise_step: float = 0.0    # rad, drum angle between the rise and the reading before it


class Stuck(NamedTuple):
    """Sensor ``k`` (0-based) shows a mark that does not move."""

    k: int
    reason: str


class PulseEnd(NamedTuple):
    """A closed pulse of sensor ``k`` (0-based): its event (``void`` '') or why none."""

    k: int
    void: str                 # '', 'no motion', 'stuck', 'sparse' or 'reversed'
    stamp: float = math.nan   # s, t_c
    theta: float = math.nan   # rad, theta_c
    colour: int = 0


Finding = Union[Stuck, PulseEnd]


class PulseDetector:
    """Open pulses of every sensor; ``on`` counts them."""

    def __init__(self, sensors: int, mark_width: float, nominal_radius: float,
                 counts_per_rev: int, glint_time: float, max_edge_step: float) -> None:
        self.sensors = sensors
        self.max_edge_angle = max_edge_step / nominal_radius
        self.glint_time = glint_time
        self.mark_width = mark_width
        self.nominal_radius = nominal_radius
        # More than encoder quantization: the drum turned.
        self.still = 2.5 * TWO_PI / counts_per_rev
        self.reset()

    def reset(self) -> None:
        self.pulses = [Pulse() for _ in range(self.sensors)]
        self.on = 0
        self.flicker = 0          # samples of an open pulse read as flicker (counted)
        # Stamp of the previous colour reading (the caller sets it for the readings it
        # does not pass on: no mark anywhere, nothing open)
        self.t_prev = -math.inf

    def reading(self, t: float, theta: float, ids: list[int], max_angle: float,
                times: deque[float], angles: deque[float]) -> list[Finding]:
        """One colour reading (class ids per sensor) at ``t``, drum angle ``theta``."""
        found: list[Finding] = []
        t_prev = self.t_prev
        self.t_prev = t
        for k in range(self.sensors):
            colour = ids[k]
            pulse = self.pulses[k]
            if pulse.on:
                held = colour != 0
                if colour != pulse.colour:
                    # Flicker (misreads drawn per sample): the mark under the sensor cannot
                    # change colour, nor leave the sensor while the drum stands still.
                    if not held and pulse.void != 'no motion':   # a glint is not a mark
                        held = not moving(times, angles, t, theta, self.still)
                    if held:
                        self.flicker += 1
                if held:
                    if colour:
                        pulse.votes[colour] = pulse.votes.get(colour, 0) + 1
                    pulse.theta_last = theta
                    pulse.t_last = t
                    if theta < pulse.theta_min:
                        pulse.theta_min = theta
                    elif theta > pulse.theta_max:
                        pulse.theta_max = theta
                    if pulse.void != 'stuck':
                        if pulse.theta_max - pulse.theta_min > max_angle:
                            pulse.void = 'stuck'
                            found.append(Stuck(k, 'mark seen over too long a travel'))
                        elif pulse.void and t - pulse.t_rise > self.glint_time and \
                                pulse.theta_max - pulse.theta_min <= self.still:
                            # (once the drum moves, a mark's edge that rose in the noise at
                            # rest passes as marks do: only stuck_travel calls it stuck)
                            pulse.void = 'stuck'
                            found.append(Stuck(k, 'colour appeared without drum motion and '
                                                  'stayed longer than a glint'))
                    continue
                found.append(self._end(k, pulse, theta))
            if colour:
                self.on += 1
                pulse.on = True
                pulse.colour = colour
                pulse.votes = {colour: 1}
                pulse.theta_rise = pulse.theta_last = pulse.theta_min = pulse.theta_max = theta
                pulse.t_rise = pulse.t_last = t
                before = angle_at(times, angles, t_prev)
                if before is not None:
                    pulse.rise_step = abs(theta - before)
                elif t_prev == -math.inf:
                    # The first reading: its rise is taken here, as before this rule (a mark
                    # already under a sensor at power-up: voiding it made a jittery replay's
                    # identification stall)
                    pulse.rise_step = 0.0
                else:             # readings resumed after more than the encoder buffer
                    pulse.rise_step = math.inf
                # A colour that appears at rest is a glint or a mark's edge in the noise, not a
                # fault: its rise is not a mark's edge, so it gives no event; a sensor really
                # stuck on it is found once the drum has moved stuck_travel.
                pulse.void = '' if moving(times, angles, t, theta, self.still) else 'no motion'
        return found

    def _end(self, k: int, pulse: Pulse, theta: float) -> PulseEnd:
        """Close the pulse of sensor ``k`` at the reading of drum angle ``theta``."""
        pulse.on = False
        self.on -= 1
        if pulse.void:
            return PulseEnd(k, pulse.void)
        limit = self.max_edge_angle
        if pulse.rise_step > limit or abs(theta - pulse.theta_last) > limit:
            return PulseEnd(k, 'sparse')
        lo = min(pulse.theta_rise, pulse.theta_last)
        hi = max(pulse.theta_rise, pulse.theta_last)
        tol = 0.25 * self.mark_width / self.nominal_radius
        if pulse.theta_max > hi + tol or pulse.theta_min < lo - tol:
            return PulseEnd(k, 'reversed')
        colour = max(pulse.votes, key=pulse.votes.__getitem__)
        theta_c = 0.5 * (pulse.theta_rise + pulse.theta_last)
        t_c = 0.5 * (pulse.t_rise + pulse.t_last)
        return PulseEnd(k, '', t_c, theta_c, colour)
