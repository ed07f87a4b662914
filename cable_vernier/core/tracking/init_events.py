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
seen.
"""
from __future__ import annotations

from typing import Any, Iterable, Sequence

from cable_vernier.core.tracking.kalman import LengthTrack


def refit(tracks: Iterable[LengthTrack], events: Sequence[tuple[float, int, int, float]],
          gate: Any, identifying: float, theta_now: float, stamp_now: float, kf: Any) -> int:
    """``events``: (stamp, sensor, colour, drum angle) seen while identifying, oldest first;
    ``identifying``: the angle of the event that gave the length (left out: it is the
    length). Each track ends anchored at ``theta_now``; returns the events the last track
    used."""
    index = gate.index
    used = 0
    for track in tracks:
        used = 0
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
    return used
