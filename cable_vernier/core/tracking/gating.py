"""Event gating while tracking, and the choice between the two length models.

Each event (sensor, colour, drum angle theta) is matched, per track, to the table event of
its colour nearest the track's predicted length (``MarkIndex.nearest``), with its lever L
(``MarkIndex.lever``), and gives the innovation y and its variance S
(``LengthTrack.innovation``). It is accepted when

    |y| <= gate = min(gate_max_fraction dc, max(gate_min, gate_sigmas sqrt(S))).

Each track scores every event of a healthy sensor, forgetting by m = score_memory per event:

    score <- m score + ll,   ll = -(y^2 / S + ln S) / 2           inside the gate,
                             ll = -(gate^2 / S + ln S) / 2 - 2    outside.

Model choice (``model_switches``): the strain model gives the length once its score exceeds
the plain one's by strain_switch nats (after strain_min_events events), the plain one again
once within 1 nat; a run of 2+ rejections the other model does not share, the other
scoring higher, switches too; the first events after an identification confirm it with the
plain model alone. After a rejection (``after_rejection``): while confirming, 2 in a row
end the confirmation (or hand it to the strain model when that one fitted every event);
otherwise lost_after in a row from 2 sensors lose the length.
"""
from __future__ import annotations

import logging
import math
from typing import NamedTuple

from cable_vernier.core.tracking.kalman import LengthTrack
from cable_vernier.core.tracking.layers import LayerModel
from cable_vernier.core.tracking.mark_index import MarkIndex
from cable_vernier.core.tracking.params import EstimatorParams

LOG = logging.getLogger(__name__)


class Match(NamedTuple):
    """One track's match of an event: candidate ``best``, lever, y, S, gate, accepted."""

    best: int
    lever: float
    residual: float
    variance: float
    gate: float


class Gated(NamedTuple):
    """An event gated by every track: per track name (best, L, y, gate, accepted); a layer
    change far from the predicted ones that explains the active track's rejection (its
    length, else None) and that residual; whether the active track accepted; layer changes
    found on the active track (without drum geometry)."""

    results: dict[str, tuple[int, float, float, float, bool]]
    far_change: float | None
    far_residual: float
    active_fitted: bool
    layer_changes: int


def scored(score: float, memory: float, ok: bool, residual: float, variance: float,
           gate: float) -> float:
    """A track's score after one event (the log-likelihood of the module docstring)."""
    if ok:
        ll = -0.5 * (residual * residual / variance + math.log(variance))
    else:
        ll = -0.5 * (gate * gate / variance + math.log(variance)) - 2.0
    return memory * score + ll


class Gate:
    """The event gate of one estimator."""

    def __init__(self, params: EstimatorParams, index: MarkIndex, layers: LayerModel
                 ) -> None:
        self.params = params
        self.index = index
        self.layers = layers
        self.gate_max = params.gate_max_fraction * index.dc

    def match(self, track: LengthTrack, theta: float, rhos: list[float], marks: list[int],
              travel: float, kf: EstimatorParams) -> Match:
        """Nearest candidate for a track, its residual, variance and gate."""
        p = self.params
        best, _ = self.index.nearest(rhos, marks, track.e, track.predict(theta))
        L = self.index.lever(marks[best])
        res, s = track.innovation(theta, rhos[best], L, travel, kf)
        gate = min(self.gate_max, max(p.gate_min, p.gate_sigmas * math.sqrt(max(s, 1e-12))))
        return Match(best, L, res, s, gate)

    def gate_tracks(self, tracks: list[LengthTrack], active: LengthTrack, sensor: int,
                    theta: float, t: float, rhos: list[float], marks: list[int],
                    travel: float, kf: EstimatorParams, healthy: bool,
                    theta_now: float | None) -> Gated:
        """The event of ``sensor`` through every track: matched, gated, scored (healthy
        sensors only), and the track updated with it when accepted. Without drum geometry,
        a layer change since the last event may explain a residual too large for the
        current radius (``LayerModel.jump``), or one inside the gate that a change explains
        better than the noise does (``LayerModel.jump_likely``): then the event is accepted
        with the new radius."""
        layers = self.layers
        memory = self.params.score_memory
        results: dict[str, tuple[int, float, float, float, bool]] = {}
        far_change: float | None = None
        far_residual = 0.0
        active_fitted = False
        layer_changes = 0
        for track in tracks:
            best, L, res, s, gate = self.match(track, theta, rhos, marks, travel, kf)
            ok = abs(res) <= gate
            if not ok and healthy and layers.bounds and track is active:
                # A change far from the predicted ones, or one never seen elsewhere than
                # predicted (the events show where), explains the rejection.
                change = layers.locate(track, theta, res)
                if change is not None and (layers.unresolved(track)
                                           or layers.far_from_bounds(track, change[0])):
                    far_change = change[2]
                    far_residual = abs(res)
                    layers.far_events.append((theta, track.predict(theta) + res))
            if ok and track is active:
                layers.far_events.clear()
            if (healthy and not layers.bounds
                    and (not ok or layers.jump_likely(track, theta, res, s))):
                jump = layers.jump(track, theta, t, res, travel, kf)
                ok = ok or jump is not None
                if jump is not None:
                    if track is active:
                        layer_changes += 1
                        LOG.info("layer change detected at angle %.3f: radius %+.4f m",
                                 *jump)
                    res, s = track.innovation(theta, rhos[best], L, travel, kf)
            if healthy:
                # Forgotten over ~50 events: chooses the strain model.
                track.score = scored(track.score, memory, ok, res, s, gate)
            if ok:
                track.update(theta, t, rhos[best], L, travel, kf)
                track.accept_run()
                if track is active:
                    active_fitted = True
                if track.strain:
                    layers.track_bounds(track, theta_now)
            elif healthy:
                track.reject_run(sensor, abs(res) > self.gate_max)
            results[track.name] = (best, L, res, gate, ok)
        return Gated(results, far_change, far_residual, active_fitted, layer_changes)


class GeometryDoubt:
    """Events rejected by every model and explained by a layer change far from every
    predicted one (``Gated.far_change``) say the drum geometry is wrong, once they come
    from two sensors in a row. One is not enough: with noisy sensors an outlier fits now
    and then, and a strained cable shifts the events of the plain model. Until an event
    fits again the length may be off by that residual y_0 (from travel s_0), growing like
    an unseen layer change: the published variance gets

        (|y_0| + (d_cable / r) |s - s_0|)^2.
    """

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.sensors: set[int] = set()      # sensors of rejected events fitting a far change
        self.since: tuple[float, float] | None = None   # (|y_0|, s_0)

    def observe(self, gated: Gated, sensor: int, travel: float) -> str | None:
        """After an event: the reason the geometry is wrong, or None."""
        if gated.active_fitted:
            self.since = None
        far_change = gated.far_change
        if far_change is None or any(r[4] for r in gated.results.values()):
            self.sensors.clear()
            return None
        self.sensors.add(sensor)
        if self.since is None:
            self.since = (gated.far_residual, travel)
        if len(self.sensors) < 2:
            return None
        return (f'events from sensors {sorted(self.sensors)} show a layer change at '
                f'{far_change:.3f} m, far from every predicted one')


def model_switches(plain: LengthTrack, strained: LengthTrack, active: LengthTrack,
                   params: EstimatorParams, events_tracked: int, plain_only: bool,
                   crossing: bool = False) -> list[tuple[LengthTrack, str]]:
    """The switches after an event, in order: (track, reason). ``plain_only``: an
    identification is being confirmed and the strain model has not been given it;
    ``crossing``: a layer change never seen is being crossed (its misfits are the change's
    position, which the strain model would absorb as a strain)."""
    if plain_only and active is plain:
        # The strain model's wide prior (e L) would fit a wrong length (one Vernier step
        # off reads as 1 % strain at 40 m).
        return []
    out: list[tuple[LengthTrack, str]] = []
    if (active is plain and strained.score > plain.score + params.strain_switch
            and events_tracked >= params.strain_min_events):
        out.append((strained, 'strain significant (%.2e)' % strained.e))
        active = strained
    elif active is strained and plain.score >= strained.score - 1.0:
        out.append((plain, 'strain no longer significant'))
        active = plain
    # A run of rejections the other model does not share: that model is right.
    other = plain if active is strained else strained
    if (active.rejects >= 2 and other.rejects == 0 and other.score > active.score
            and not crossing):
        out.append((other, 'events consistent only with this model'))
    return out


def strain_explains(plain: LengthTrack, strained: LengthTrack, active: LengthTrack,
                    strain_max: float) -> bool:
    """While confirming with the plain model: did the strain model fit every event since
    the identification (outliers aside), with |e| <= strain_max?"""
    return (active is plain and strained.misfits == 0 and strained.fits >= 2
            and abs(strained.e) <= strain_max)


def after_rejection(plain: LengthTrack, strained: LengthTrack, active: LengthTrack,
                    healthy: bool, confirming: bool, params: EstimatorParams) -> str | None:
    """What a rejected event does: 'strain' (the strain model goes on confirming),
    'unconfirmed', 'lost', or None."""
    if not healthy or not active.reject_sensors:
        return None
    if confirming and active.rejects >= 2:
        # A strained cable: its events sit e L from their nominal lengths, e.g. 2 cm apart
        # per mark at 1 %, beyond the strain-free model's gate. The strain model goes on
        # confirming, and publishes only once it knows the length to declare_sigma;
        # strain_max keeps it from reading a length offset as a strain (e L trades
        # against it).
        if strain_explains(plain, strained, active, params.strain_max):
            return 'strain'
        return 'unconfirmed'
    if active.rejects >= params.lost_after and len(active.reject_sensors) >= 2:
        return 'lost'
    return None
