"""The drum / layer model: where the cable changes layer, and each layer's radius.

The layer changes are predicted by a fitted drum model (``drum_model.DrumFit``: cable on
the drum at length 0, first-layer radius, radial step and turns per layer, starting from
the configuration with its uncertainty). ``bounds[i]`` is the change between layers i and
i + 1 (a zero-strain length; below it the cable is on layer i + 1): where the events saw it
once seen, else the model's prediction; a radius learned on a layer whose index is certain
(the length far from every change) refits the model, so one layer's radius tells where
the others' changes are.

Under strain e the drum holds material length, so a change at zero-strain length b is
crossed at the length  rho = (1 + e)(b + p) - p  (p: path from the drum to the mast exit).
A change never seen whose position is uncertain (sigma > blend_min) is crossed in three
radius steps at b + 0.97 sigma, b, b - 0.97 sigma, blending r_i and r_{i+1} by 1/3, 2/3, 1; a
change once seen is crossed at once, in both directions (its sigma goes into the length's).

After a crossing each change is refitted from the accepted events on both sides
(theta, rho): with c = mean(rho - r theta) per side,

    theta_fit = (c_old - c_new) / (r_new - r_old),   rho_fit = c_old + r_old theta_fit,
    var_fit = sigma_event^2 (1/n_old + 1/n_new) / (r_new - r_old)^2 r_old^2

and given to the drum model as an observation. Without the drum content (``coiled_at_zero``)
nothing is predicted until a change is seen, found from the events and kept
(``layer_jumps``): from there the model knows the content too. Layers are then numbered
from ``BASE`` (the one tracking started on), since which layer that is cannot be known.
"""
from __future__ import annotations

from collections import deque
import logging
import math

import numpy as np
from typing import Iterable

from cable_vernier.core.config import DrumConfig, PITCH_MAX, PITCH_MIN
from cable_vernier.core.tracking.drum_model import DrumFit, RADIUS_FLOOR
from cable_vernier.core.tracking.kalman import LengthTrack, Noise
from cable_vernier.core.tracking.layer_jumps import intersect, LayerJumps

LOG = logging.getLogger(__name__)
TWO_PI = 2.0 * math.pi
BASE = 16                     # label of the first layer tracked without the drum content
LAYERS = 64                   # layers the model predicts at most
PRIOR_MOVE = 7.0              # sigmas the configured drum may move in a refit (``plausible``)


class LayerModel(LayerJumps):
    """Layer changes (``bounds``, zero-strain lengths, with their variance ``bound_var``)
    and learned radii (``learned``: layer -> (r, var)); ``nominal`` is the predicted
    geometry (empty without ``coiled_at_zero`` or once dropped)."""

    def __init__(self, drum: DrumConfig, coiled_at_zero: float | None, path_length: float,
                 boundary_sigma: float, radius_sigma_rel: float, blend_min: float,
                 event_sigma: float, pitch_sigma_rel: float = 0.1,
                 turns_sigma: float = 1.0, turns_sigma_nested: float = 1.5) -> None:
        self.drum = drum
        self.coiled_at_zero = coiled_at_zero
        self.cable_diameter = drum.cable_diameter
        self.pitch = drum.layer_pitch
        self.path_length = path_length
        self.boundary_sigma = boundary_sigma
        self.radius_sigma_rel = radius_sigma_rel
        self.pitch_sigma_rel = pitch_sigma_rel
        self.turns_sigma = turns_sigma
        self.turns_sigma_nested = turns_sigma_nested
        self.blend_min = blend_min
        self.event_sigma = event_sigma
        self.jumps: dict[str, tuple[float, float, float, float]] = {}
        # per track: (theta, rho, r, layer, change) as it left a layer for an unseen change
        self.before: dict[str, tuple[float, float, float, int, int]] = {}
        # (theta, event length) of the active track's rejected events a change explains
        self.far_events: list[tuple[float, float]] = []
        # a change found by a jump, until the events on both sides confirm it
        self.pending: tuple[float, float, float, float, float, int, int] | None = None
        self.reset()
        self.radii = [self.fit.radius(i)[0] for i in range(LAYERS)]
        self.nominal = list(self.bounds)

    def _new_fit(self, coiled: float | None) -> None:
        """The drum model from the configuration; layers numbered from ``base``."""
        drum = self.drum
        self.base = 0 if coiled is not None else BASE
        pitch_sigma = self.pitch_sigma_rel * drum.layer_pitch
        r0_sigma = math.hypot(self.radius_sigma_rel * drum.radius, self.base * pitch_sigma)
        self.fit = DrumFit(coiled, self.boundary_sigma, drum.radius - self.base * drum.layer_pitch,
                           r0_sigma, drum.layer_pitch, pitch_sigma, drum.turns_per_layer,
                           self.turns_sigma, drum.crossover)

    def reset(self) -> None:
        self._new_fit(self.coiled_at_zero)
        self.learned: dict[int, tuple[float, float]] = {}
        self.jumps.clear()
        self.before.clear()
        self.far_events.clear()
        self.pending = None
        self._predict()

    def _predict(self) -> None:
        """``bounds``/``bound_var`` from the fitted model, seen changes where seen."""
        fit = self.fit
        self.bounds = []
        self.bound_var = []
        if not fit.coiled_known:
            return
        fit.fit()
        if self._nested(fit):
            fit.fit()
        for i in range(LAYERS - 1):
            b, var = fit.changes[i] if i in fit.changes else fit.bound(i)
            self.bounds.append(b)
            self.bound_var.append(var)
            if b < -5.0:
                break

    def _nested(self, fit: DrumFit) -> bool:
        """Do two layers' radii show a pitch more than 2 prior sigmas from the configured
        one (nested layers, 0.87 d)? Then the drum is not the plain one configured and its
        turns per layer are known to ``turns_sigma_nested`` only: with the plain drum's
        0.25 turn the fit put the content where the turns were off (1.4 turns) and
        predicted the next change 1 m off at 0.15 m sigma (26 mm at its first crossing).
        True if the prior was widened (refit needed)."""
        widened = self.turns_sigma_nested
        if fit.sigma0[3] >= widened or len(fit.radii) < 2:
            return False
        if abs(float(fit.x[2] - fit.x0[2])) <= 2.0 * float(fit.sigma0[2]):
            return False
        fit.sigma0[3] = widened
        LOG.info('layer pitch %.5f m measured, configured %.5f m: turns per layer known to '
                 '%.1f turns only', float(fit.x[2]), float(fit.x0[2]), widened)
        return True

    def _update(self, tracks: Iterable[LengthTrack], theta_now: float | None) -> None:
        self._predict()
        for track in tracks:
            self.track_bounds(track, theta_now)

    def layer_of(self, rho: float) -> int:
        if not self.bounds:
            return self.base
        layer = 0
        for bound in self.bounds:
            if rho < bound:
                layer += 1
            else:
                break
        return layer

    def prior(self, layer: int, strain: float = 0.0) -> tuple[float, float]:
        """Radius (effective: d rho / d theta under ``strain``) and its variance for a layer:
        learned, else the model's."""
        learned = self.learned
        if not self.bounds:
            if layer in learned:
                # Without geometry the cable may have changed layer since it was learned.
                r, var = learned[layer]
                return r, max(var, self.cable_diameter ** 2)
            # No drum geometry to say which layer: a few cable diameters either way.
            nominal = self.drum.radius
            spread = 2.0 * self.cable_diameter
            return (nominal + 0.5 * spread,
                    (self.radius_sigma_rel * nominal) ** 2 + spread ** 2)
        if layer in learned:
            return learned[layer]
        if learned:
            # The nearest learned layer and the fitted pitch: the learned radius holds what
            # the fit cannot (the strain, a layer learned too near a change to be fitted).
            near = min(learned, key=lambda i: abs(i - layer))
            r_near, var_near = learned[near]
            j = layer - near
            pitch = float(self.fit.x[2])
            value = r_near + j * pitch * (1.0 + strain)
            if near in self.fit.radii:
                # Learned where its layer was certain: this layer is j fitted pitches away,
                # known as well as the pitch is (a 1 % prior let one 2-sigma event after a
                # crossing pull the radius 0.7 mm off: 7.8 mm).
                var_pitch = float(self.fit.cov[2, 2]) * (1.0 + strain) ** 2
                return value, max(var_near + j * j * var_pitch, RADIUS_FLOOR ** 2)
            # As loose as an unseen layer's: the learned one may not be the layer it is
            # labelled (too near a change to tell), and then the events must move it.
            return value, (self.radius_sigma_rel * value) ** 2
        r, var = self.fit.radius(layer)
        return r * (1.0 + strain), max(var, RADIUS_FLOOR ** 2)

    def certain(self, rho: float) -> bool:
        """Is the layer at zero-strain length ``rho`` known: every change (seen or not)
        further than 3 sigma and a turn (the crossover) away?"""
        turn = TWO_PI * self.drum.radius
        return all(abs(rho - b) > 3.0 * math.sqrt(v) + turn
                   for b, v in zip(self.bounds, self.bound_var))

    def learn_radius(self, layer: int, track: LengthTrack, tracks: Iterable[LengthTrack],
                     theta_now: float | None) -> None:
        """The track's radius is the layer's; where the layer is certain, it refits the drum
        model (the other layers' radii and changes follow)."""
        self.learned[layer] = (track.r, track.radius_variance)
        if not self.bounds:
            return
        rho = (track.rho_a + self.path_length) / (1.0 + track.e) - self.path_length
        if not self.certain(rho):
            return
        r = track.r / (1.0 + track.e)
        old = self.fit.radii.get(layer)
        self.fit.observe_radius(layer, r, track.radius_variance)
        if old is None or abs(old[0] - r) > 0.25 * RADIUS_FLOOR:
            self._update(tracks, theta_now)

    def step_radius(self, pos: int, track: LengthTrack) -> tuple[float, float]:
        """Radius and variance below threshold ``pos - 1``: a layer's, or a blend inside an
        uncertain change (the expected radius, given where the change may be)."""
        layer, index, fraction = track.steps[pos]
        if layer >= 0:
            return self.prior(layer, track.e)
        r_a, var_a = self.prior(index, track.e)
        r_b, var_b = self.prior(index + 1, track.e)
        # The radius is r_a or r_b (the change passed with probability ``fraction``): the
        # mixture's variance, so that the events inside the blend move it (with two layers
        # known to 0.03 mm it stayed at the 1/3 blend while they showed the full step: 19 mm).
        var = ((1.0 - fraction) * var_a + fraction * var_b
               + fraction * (1.0 - fraction) * (r_b - r_a) ** 2)
        return (1.0 - fraction) * r_a + fraction * r_b, var

    def track_bounds(self, track: LengthTrack, theta_now: float | None) -> None:
        """Thresholds of the layer changes as lengths under the track's strain.

        The drum holds material length, hence the strain. A change whose position is still
        uncertain (never seen) is crossed in three radius steps at its terciles, so the
        radius follows the expected one instead of betting on the predicted position.
        """
        scale = 1.0 + track.e
        path = self.path_length
        bounds: list[float] = []
        steps: list[tuple[int, int, float]] = [(self.layer_of(math.inf), -1, 0.0)]
        spread = self.blend_min
        seen = self.fit.changes
        for i, b in enumerate(self.bounds):
            rho = scale * (b + path) - path
            sigma = math.sqrt(self.bound_var[i])
            if sigma > spread and i not in seen:
                for offset, fraction in ((0.97, 1.0 / 3.0), (0.0, 2.0 / 3.0), (-0.97, 1.0)):
                    bounds.append(rho + offset * sigma)
                    steps.append((i + 1 if fraction == 1.0 else -1, i, fraction))
            else:
                bounds.append(rho)
                steps.append((i + 1, i, 1.0))
        here, _, _ = track.steps[track.pos] if track.pos < len(track.steps) else (-1, 0, 0)
        track.bounds = bounds
        track.steps = steps
        if here >= 0:
            track.pos = next((p for p, st in enumerate(steps) if st[0] == here), 0)
        elif theta_now is not None:
            rho = track.predict(theta_now)
            track.pos = sum(1 for b in bounds if rho < b)

    def check_crossing(self, track: LengthTrack, angle: float, stamp: float, travel: float,
                       noise: Noise, learn: bool) -> int:
        """Step the radius when the length crosses thresholds of layer changes; returns
        how many layers changed. ``learn``: the radius left behind is the layer's."""
        changes = 0
        while True:
            rho = track.predict(angle)
            pos = track.pos
            bounds = track.bounds
            if pos < len(bounds) and rho < bounds[pos]:
                new_pos, bound = pos + 1, bounds[pos]
            elif pos > 0 and rho > bounds[pos - 1]:
                new_pos, bound = pos - 1, bounds[pos - 1]
            else:
                return changes
            # A fast move may cross several thresholds in one sample: loop.
            changes += self._cross(track, new_pos, bound, stamp, travel, noise, learn)

    def _cross(self, track: LengthTrack, new_pos: int, bound: float, stamp: float,
               travel: float, noise: Noise, learn: bool) -> int:
        """Move the anchor to the threshold and take the radius beyond it."""
        old_layer = track.layer
        r_old = track.r
        theta_b = track.theta_a + (bound - track.rho_a) / r_old
        track.move_anchor(theta_b, stamp, travel, noise)
        here, _, _ = track.steps[track.pos]
        if here >= 0 and learn:
            self.learned[here] = (track.r, track.radius_variance)
        threshold = min(track.pos, new_pos)
        _, index, _ = track.steps[threshold + 1]
        if here >= 0 and index not in self.fit.changes:
            # Leaving a layer for a change never seen: where the events may show it
            # (``locate``) is measured from here, on this layer's radius.
            self.before[track.name] = (theta_b, track.rho_a, r_old, here, index)
        track.pos = new_pos
        r_new, var_new = self.step_radius(new_pos, track)
        # Until learned, where the change is stays uncertain: an angle error there turns
        # into a length error of (r_new - r_old) * angle (shared by its thresholds).
        parts = sum(1 for _, i, _ in track.steps[1:] if i == index)
        angle_var = self.bound_var[index] / (r_old * r_old) / max(parts, 1)
        track.step_radius(r_new, var_new, angle_var)
        layer, _, _ = track.steps[new_pos]
        if layer >= 0 and self.before.get(track.name, (0, 0, 0, -1))[3] == layer:
            del self.before[track.name]       # back on the layer it left
        if layer >= 0 and layer != old_layer:
            track.layer = layer
            track.crossing = (index, old_layer)
            LOG.debug('%s track: layer %d -> %d at rho %.3f', track.name, old_layer, layer,
                      bound)
            return 1
        return 0

    def locate(self, track: LengthTrack, theta: float,
               residual: float) -> tuple[float, float, float, int, int] | None:
        """Where a layer change explains an event's ``residual``: (angle x, radius step dr,
        length at x, layer before, layer after), or None. After leaving a layer for a change
        never seen, from the track as it left (theta_b, rho_b, r_old), with the radius r of
        the next layer: the event's length rho_e = rho_b + r_old (x - theta_b) + r (theta - x),
        wherever the change really was (before or after the threshold); else from the
        anchor, a one-pitch step (``layer_step``)."""
        before = self.before.get(track.name)
        if before is not None:
            theta_b, rho_b, r_old, old, index = before
            new = index + 1 if index == old else index
            r_new = self.prior(new, track.e)[0]
            step = r_new - r_old
            rho_e = track.predict(theta) + residual
            if abs(step) < 0.2 * self.pitch:
                return None
            x = (rho_b - rho_e + r_new * theta - r_old * theta_b) / step
            # Not beyond the event, nor more than 20 turns before the threshold.
            way = 1.0 if theta >= theta_b else -1.0
            if (theta - x) * way < 0.0 or (theta_b - x) * way > 20.0 * TWO_PI:
                return None
            return x, step, rho_b + r_old * (x - theta_b), old, new
        change = self.layer_step(track, theta, residual)
        if change is None:
            return None
        x, dr = change
        old = track.layer
        return x, dr, track.predict(x), old, old + 1 if dr > 0 else old - 1

    def far_from_bounds(self, track: LengthTrack, angle: float) -> bool:
        """Is the length at ``angle`` further from every predicted layer change than their
        uncertainty allows?"""
        scale = 1.0 + track.e
        path = self.path_length
        rho = track.predict(angle)
        return all(abs(rho - (scale * (b + path) - path)) > 4.0 * math.sqrt(v) + 0.05
                   for b, v in zip(self.bounds, self.bound_var))

    def drop(self, tracks: Iterable[LengthTrack], theta_now: float | None) -> None:
        """No drum of the configured kind fits the events: forget the content and what was
        learned under it, and learn the changes from the events."""
        self.nominal = []
        self.coiled_at_zero = None            # kept across resets
        self._new_fit(None)
        self.learned.clear()
        self.jumps.clear()
        self._predict()
        pitch = self.cable_diameter
        for track in tracks:
            track.crossing = None
            track.steps = [(self.base, -1, 0.0)]
            track.pos = 0
            self.track_bounds(track, theta_now)
            track.layer = self.base
            # The radius is no longer tied to a layer: it may be a diameter off.
            track.widen_radius((0.1 * pitch) ** 2)

    def unresolved(self, track: LengthTrack) -> bool:
        """Is the track crossing, or has it just crossed, a change never seen (its position
        still a guess)?"""
        return track.name in self.before or (track.crossing is not None
                                             and track.crossing[0] not in self.fit.changes)

    def plausible(self) -> bool:
        """Is the fitted drum of the configured kind: pitch and turns within what the
        configuration allows (``config.drum_from_mapping``), a drum inside the first layer,
        the parameters within PRIOR_MOVE sigmas of the configured ones (together: nested
        layers with turns not stated move them ~6, a content 10 m off ~22), and every
        observation within 3 sigma on average?"""
        c, r0, pitch, turns = (float(v) for v in self.fit.x)
        d = self.drum
        # How far the configuration had to move, in its own sigmas (all four together).
        moved = float(np.sum(((self.fit.x - self.fit.x0) / self.fit.sigma0) ** 2))
        n_obs = len(self.fit.radii) + len(self.fit.changes)
        chi2 = self.fit.fit()
        return (PITCH_MIN * d.cable_diameter <= pitch <= PITCH_MAX * d.cable_diameter
                and 1.0 <= turns <= d.width / d.cable_diameter + 1.0
                and r0 + self.base * pitch > 0.5 * d.cable_diameter
                and moved <= PRIOR_MOVE ** 2 and chi2 <= 9.0 * max(n_obs, 1))

    def refit_far(self, active: LengthTrack, tracks: Iterable[LengthTrack], theta: float,
                  residual: float, stamp: float, travel: float, noise: Noise,
                  theta_now: float | None) -> bool:
        """Events show a layer change far from the predicted one (``GeometryDoubt``):
        refit the drum model with it where they show it; True if a drum of the configured
        kind fits, the tracks then cross it there (anchor at the change, the radius
        beyond it)."""
        found = self.locate(active, theta, residual)
        if found is None:
            return False
        x, dr, rho_x, old, new = found
        index = min(old, new)
        if index < 0 or index in self.fit.changes or index >= len(self.bounds):
            return False
        # The last two such events, both past the change, must climb at the new radius, not
        # the old one: a radius wrong since a predicted change that is not there would put
        # a change at that threshold too (10 m off in the content: lost).
        events = self.far_events[-2:]
        way = 1.0 if theta >= x else -1.0
        if len(events) < 2 or any((th - x) * way < 0.0 for th, _ in events):
            return False
        (th1, rho1), (th2, rho2) = events
        if abs(th2 - th1) < 1e-6:
            return False
        slope = (rho2 - rho1) / (th2 - th1)
        r_old, r_new = self.prior(old, active.e)[0], self.prior(new, active.e)[0]
        if abs(slope - r_new) >= abs(slope - r_old):
            return False
        b = (rho_x + self.path_length) / (1.0 + active.e) - self.path_length
        var_b = (2.0 * self.event_sigma ** 2 * (active.r / dr) ** 2
                 + ((theta - x) * active.r * self.pitch_sigma_rel) ** 2)
        self.fit.observe_change(index, b, var_b)
        if not self.plausible():
            del self.fit.changes[index]
            self.fit.fit()
            return False
        self._predict()
        for track in tracks:
            r_new, var_new = self.prior(new, track.e)
            # The track from the change on: there, at the length the events show, with the
            # next layer's radius (the change's sigma in its length).
            mine = self.locate(track, theta, residual) if track is not active else found
            track.move_anchor(x, stamp, travel, noise)
            track.rho_a = mine[2] if mine is not None else rho_x
            track.r = r_new
            p00, _, p02, _, _, p22 = track.P
            track.P = [p00 + dr * dr * var_b / (active.r * active.r), 0.0, p02, var_new, 0.0,
                       p22]
            # The rejections that showed it are explained.
            track.rejects = 0
            track.reject_sensors.clear()
            track.steps = [(new, -1, 0.0)]
            track.pos = 0
            self.track_bounds(track, theta_now)
            track.layer = new
            track.crossing = (index, old)
        self.before.clear()
        LOG.info('layer change %d (layers %d/%d) seen at %.3f m, far from the predicted one: '
                 'drum model refitted', index, old, new, b)
        return True

    def export(self) -> dict[str, object]:
        """What was learned of the drum, for a state file (``restore``)."""
        d = self.drum
        return {'drum': [d.radius, d.layer_pitch, d.turns_per_layer, d.cable_diameter,
                         d.crossover],
                'coiled_at_zero': self.coiled_at_zero, 'base': self.base,
                'fit': self.fit.export(),
                'learned': {str(k): list(v) for k, v in sorted(self.learned.items())}}

    def restore(self, state: dict[str, object]) -> bool:
        """What ``export`` gave, if it was learned on this drum (same configuration)."""
        d = self.drum
        try:
            same = (list(state['drum']) == [d.radius, d.layer_pitch, d.turns_per_layer,
                                            d.cable_diameter, d.crossover]  # type: ignore
                    and state['coiled_at_zero'] == self.coiled_at_zero)
            if not same:
                return False
            base = int(state['base'])  # type: ignore[call-overload]
            fit = state['fit']
            learned = {int(k): (float(v[0]), float(v[1]))
                       for k, v in state['learned'].items()}  # type: ignore[attr-defined]
        except (KeyError, TypeError, ValueError, IndexError, AttributeError):
            return False
        self._new_fit(self.coiled_at_zero if base == 0 else None)
        self.fit.restore(fit)  # type: ignore[arg-type]
        self.learned = learned
        self._predict()
        return True

    def refit(self, active: LengthTrack, accepted: deque[tuple[float, float, int]],
              tracks: Iterable[LengthTrack], theta_now: float | None) -> str | None:
        """After a layer change, refit where it was from the events on both sides; returns
        why the geometry must be dropped, if it must."""
        self.confirm_jump(active, accepted, tracks, theta_now)
        crossing = active.crossing
        if crossing is None:
            return None
        index, old = crossing
        new = active.layer
        side_new = [(th, rho) for th, rho, layer in accepted if layer == new]
        side_old = [(th, rho) for th, rho, layer in accepted if layer == old]
        if len(side_new) < 6:
            return None
        active.crossing = None
        # The events past it have spoken: misfits from now on are not the change's.
        self.before.clear()
        if len(side_old) < 3 or old not in self.learned:
            # (the old layer's radius never learned: crossed while confirming)
            return None
        r_old = self.learned.get(old, (active.r, 0.0))[0]
        r_new = active.r
        if abs(r_new - r_old) < 0.2 * self.cable_diameter:
            # The radius did not change where the geometry said the layer would.
            return (f'no layer change at the predicted {self.bounds[index]:.3f} m (radius '
                    f'{r_old:.5f} -> {r_new:.5f} m)')
        rho_fit, var_fit, _, _ = intersect(side_old, side_new,
                                           self.learned.get(old, (r_old, 0.0))[1],
                                           active.radius_variance, r_old, r_new,
                                           self.event_sigma, math.pi * self.drum.crossover)
        # Back to zero strain, where the layer changes are kept.
        rho_fit = (rho_fit + self.path_length) / (1.0 + active.e) - self.path_length
        prior = self.bounds[index]
        var_prior = self.bound_var[index]
        if abs(rho_fit - prior) > 4.0 * math.sqrt(var_prior + var_fit) + 0.05:
            # Not proof against the geometry: a strained cable shifts the fit too.
            LOG.warning('layer change %d refit at %.3f m, far from %.3f m: ignored', index,
                        rho_fit, prior)
            return None
        seen = self.fit.changes.get(index)
        if seen is not None:
            # Seen before: both sightings, by inverse variance.
            var = 1.0 / (1.0 / seen[1] + 1.0 / var_fit)
            rho_fit = var * (seen[0] / seen[1] + rho_fit / var_fit)
            var_fit = var
        self.fit.observe_change(index, rho_fit, var_fit)
        self.before.clear()
        self._update(tracks, theta_now)
        LOG.debug('layer change %d learned at %.4f m (+- %.4f)', index, self.bounds[index],
                  math.sqrt(var_fit))
        return None
