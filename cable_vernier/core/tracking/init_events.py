"""The identification's own events, fitted again once it has declared the length.

While identifying, the estimator knows the travel only through the odometry radius (a
layer's prior, ``radius_sigma_rel`` off); once the length is known, every event seen while
identifying is a mark at a known table length and a known drum angle: the radius over the
identification's travel (metres) is in them. Tracking that starts from the layer prior
instead learns it from the next events, the length drifting by the radius error times
the travel between them (0.6 % over 0.4 m on the demo's drums, 7 mm at 1.5 m/s).

``refit`` runs the events (newest first, so that each is predicted from the nearer ones)
through each track's match, gate and update (``gating.Gate.match``, ``LengthTrack.update``),
stopping at a layer change between the event and now (one radius). They are not counted
as events of the confirmation: an identification is still confirmed by events it has not
seen. Only the strain track, and only when its strain is known (seeded by a predicted or
nominal strain): a static strain shifts each event by e L with L from mark to mark, which
the strain-free model takes for radius (a refit of it put the radius 0.7 % off with a
sigma of 0.08 % under a strain of 1e-4), and the strain track with the prior strain_sigma
(1 %) fits any event by its e L (a refit published a length 0.2 m off, sigma 5 mm).
"""
from __future__ import annotations

import math
from typing import Any, Iterable, Sequence

from cable_vernier.core.tracking.kalman import LengthTrack


def refit(tracks: Iterable[LengthTrack], events: Sequence[tuple[float, int, int, float]],
          gate: Any, identifying: float, theta_now: float, stamp_now: float, kf: Any,
          strain_known: bool) -> int:
    """``events``: (stamp, sensor, colour, drum angle) seen while identifying, oldest first;
    ``identifying``: the angle of the event that gave the length (left out: it is the
    length). The strain track ends anchored at ``theta_now``; returns the events it used."""
    index = gate.index
    used = 0
    if not strain_known:
        return 0
    for track in tracks:
        if not track.strain:
            continue
        used = 0
        saved = (track.rho_a, track.theta_a, track.t_a, track.r, track.e, list(track.P),
                 track.travel_a)
        now = track.predict(theta_now)
        for t, sensor, colour, theta in reversed(events):
            if theta == identifying:
                continue
            candidates = index.by_key.get((sensor, colour))
            if not candidates:
                continue
            rho = track.predict(theta)
            lo, hi = min(rho, now), max(rho, now)
            if any(lo < b < hi for b in track.bounds):
                break                 # another layer: another radius
            rhos, marks = candidates
            m = gate.match(track, theta, rhos, marks, 0.0, kf)
            if abs(m.residual) > m.gate:
                continue              # a misread, or a spurious detection
            track.update(theta, t, rhos[m.best], m.lever, 0.0, kf)
            used += 1
        track.move_anchor(theta_now, stamp_now, 0.0, kf)
        if abs(track.r - saved[3]) > 3.0 * math.sqrt(saved[5][3]):
            # beyond the layer prior's 3 sigma: events matched to the wrong marks, not a
            # radius; the track as it was
            (track.rho_a, track.theta_a, track.t_a, track.r, track.e, track.P,
             track.travel_a) = saved
            used = 0
    return used
