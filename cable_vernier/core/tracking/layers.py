"""The drum / layer model: where the cable changes layer, and each layer's radius.

Nominal geometry (``coiled_at_zero`` C: cable on the drum at rho = 0, zero strain), layer i
of radius r_i = r_drum + i d (d: cable diameter) holding 2 pi n r_i (n turns per layer):

    bound_i = C - sum_{j <= i} 2 pi n r_j        (decreasing lengths; below bound_i: layer i+1)

Under strain e the drum holds material length, so a change at zero-strain length b is
crossed at the length  rho = (1 + e)(b + p) - p  (p: path from the drum to the mast exit).
A change whose position is uncertain (sigma > blend_min) is crossed in three radius steps
at b + 0.97 sigma, b, b - 0.97 sigma, blending r_i and r_{i+1} by 1/3, 2/3, 1.

Each layer learns its radius from the track; after a crossing each change is refitted from
the accepted events on both sides (theta, rho): with c = mean(rho - r theta) per side,

    theta_fit = (c_old - c_new) / (r_new - r_old),   rho_fit = c_old + r_old theta_fit,
    var_fit = sigma_event^2 (1/n_old + 1/n_new) / (r_new - r_old)^2 r_old^2

and merged with its prior by inverse variance. Without geometry a layer change is found
from one event's residual: a one-diameter radius step dr at the angle x between the anchor
and the event with residual = dr (theta - x) (``layer_step``).
"""
from __future__ import annotations

from collections import deque
import logging
import math
from typing import Iterable

from cable_vernier.core.config import DrumConfig
from cable_vernier.core.tracking.kalman import LengthTrack, Noise

LOG = logging.getLogger(__name__)
TWO_PI = 2.0 * math.pi


def nominal_layers(drum: DrumConfig, coiled0: float | None
                   ) -> tuple[list[float], list[float]]:
    """Lengths at which the layer changes (decreasing) and each layer's nominal radius."""
    radii = [drum.radius + i * drum.cable_diameter for i in range(64)]
    if coiled0 is None:
        return [], radii
    bounds = []
    content = 0.0
    for i in range(63):
        content += TWO_PI * drum.turns_per_layer * radii[i]
        bound = coiled0 - content
        bounds.append(bound)
        if bound < -5.0:
            break
    return bounds, radii


class LayerModel:
    """Layer changes (``bounds``, zero-strain lengths, with their variance ``bound_var``)
    and learned radii (``learned``: layer -> (r, var)); ``nominal`` is the predicted
    geometry (empty without ``coiled_at_zero`` or once dropped)."""

    def __init__(self, drum: DrumConfig, coiled_at_zero: float | None, path_length: float,
                 boundary_sigma: float, radius_sigma_rel: float, blend_min: float,
                 event_sigma: float) -> None:
        self.nominal, self.radii = nominal_layers(drum, coiled_at_zero)
        self.cable_diameter = drum.cable_diameter
        self.path_length = path_length
        self.boundary_sigma = boundary_sigma
        self.radius_sigma_rel = radius_sigma_rel
        self.blend_min = blend_min
        self.event_sigma = event_sigma
        self.reset()

    def reset(self) -> None:
        self.bounds = list(self.nominal)
        self.bound_var = [self.boundary_sigma ** 2] * len(self.bounds)
        self.learned: dict[int, tuple[float, float]] = {}

    def layer_of(self, rho: float) -> int:
        layer = 0
        for bound in self.bounds:
            if rho < bound:
                layer += 1
            else:
                break
        return layer

    def prior(self, layer: int) -> tuple[float, float]:
        """Radius (effective) and its variance for a layer: learned, else from neighbours."""
        learned = self.learned
        if not self.bounds and layer in learned:
            # Without geometry the cable may have changed layer since it was learned.
            r, var = learned[layer]
            return r, max(var, self.cable_diameter ** 2)
        if layer in learned:
            return learned[layer]
        nominal = self.radii[min(layer, len(self.radii) - 1)]
        if not self.bounds and not learned:
            # No drum geometry to say which layer: a few cable diameters either way.
            spread = 2.0 * self.cable_diameter
            return (nominal + 0.5 * spread,
                    (self.radius_sigma_rel * nominal) ** 2 + spread ** 2)
        # Shift the nominal radius by what the nearest learned layer taught us.
        if learned:
            near = min(learned, key=lambda i: abs(i - layer))
            r_near, _ = learned[near]
            pitch = self.cable_diameter
            others = [i for i in learned if i != near]
            if others:
                other = min(others, key=lambda i: abs(i - near))
                pitch = (learned[other][0] - r_near) / (other - near)
            value = r_near + (layer - near) * pitch
            return value, (self.radius_sigma_rel * value) ** 2
        return nominal, (self.radius_sigma_rel * nominal) ** 2

    def step_radius(self, pos: int, track: LengthTrack) -> tuple[float, float]:
        """Radius and variance below threshold ``pos - 1``: a layer's, or a blend inside an
        uncertain change (the expected radius, given where the change may be)."""
        layer, index, fraction = track.steps[pos]
        if layer >= 0:
            return self.prior(layer)
        r_a, var_a = self.prior(index)
        r_b, var_b = self.prior(index + 1)
        return (1.0 - fraction) * r_a + fraction * r_b, max(var_a, var_b)

    def track_bounds(self, track: LengthTrack, theta_now: float | None) -> None:
        """Thresholds of the layer changes as lengths under the track's strain.

        The drum holds material length, hence the strain. A change whose position is still
        uncertain (never seen) is crossed in three radius steps at its terciles, so the
        radius follows the expected one instead of betting on the predicted position.
        """
        scale = 1.0 + track.e
        path = self.path_length
        bounds: list[float] = []
        steps: list[tuple[int, int, float]] = [(0, -1, 0.0)]
        spread = self.blend_min
        for i, b in enumerate(self.bounds):
            rho = scale * (b + path) - path
            sigma = math.sqrt(self.bound_var[i])
            if sigma > spread:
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
        track.pos = new_pos
        r_new, var_new = self.step_radius(new_pos, track)
        # Until learned, where the change is stays uncertain: an angle error there turns
        # into a length error of (r_new - r_old) * angle (shared by its thresholds).
        parts = sum(1 for _, i, _ in track.steps[1:] if i == index)
        angle_var = self.bound_var[index] / (r_old * r_old) / max(parts, 1)
        track.step_radius(r_new, var_new, angle_var)
        layer, _, _ = track.steps[new_pos]
        if layer >= 0 and layer != old_layer:
            track.layer = layer
            track.crossing = (index, old_layer)
            LOG.debug('%s track: layer %d -> %d at rho %.3f', track.name, old_layer, layer,
                      bound)
            return 1
        return 0

    def layer_step(self, track: LengthTrack, theta: float,
                   residual: float) -> tuple[float, float] | None:
        """(angle x, radius step dr) of a one-diameter layer change between the anchor and
        ``theta`` that explains ``residual``, or None."""
        moved = theta - track.theta_a
        pitch = self.cable_diameter
        noise = 3.0 * math.sqrt(2.0) * self.event_sigma
        if abs(moved) * pitch + noise < abs(residual) or abs(moved) < 1e-9:
            return None
        dr = math.copysign(pitch, residual * moved)
        x = theta - residual / dr
        x = min(max(x, min(track.theta_a, theta)), max(track.theta_a, theta))
        if abs(residual - dr * (theta - x)) > noise:
            return None
        return x, dr

    def jump(self, track: LengthTrack, theta: float, stamp: float, residual: float,
             travel: float, noise: Noise) -> tuple[float, float] | None:
        """Without drum geometry: take the layer change ``layer_step`` finds (the next
        events confirm it, or they are rejected and the length is lost); its (x, dr)."""
        change = self.layer_step(track, theta, residual)
        if change is None:
            return None
        x, dr = change
        pitch = self.cable_diameter
        event_noise = 3.0 * math.sqrt(2.0) * self.event_sigma
        track.move_anchor(x, stamp, travel, noise)
        track.jump_radius(dr, (event_noise / 3.0) ** 2, (0.1 * pitch) ** 2)
        return change

    def far_from_bounds(self, track: LengthTrack, angle: float) -> bool:
        """Is the length at ``angle`` further from every predicted layer change than their
        uncertainty allows?"""
        rho = track.predict(angle)
        margin = 4.0 * math.sqrt(max(self.bound_var, default=0.0)) + 0.05
        return all(abs(rho - b) > margin for b in track.bounds)

    def drop(self, tracks: Iterable[LengthTrack], theta_now: float | None) -> None:
        """The predicted geometry does not fit the events: learn the changes from them."""
        self.nominal = []
        self.bounds = []
        self.bound_var = []
        self.learned.clear()
        pitch = self.cable_diameter
        for track in tracks:
            track.crossing = None
            self.track_bounds(track, theta_now)
            track.pos = 0
            track.layer = 0
            # The radius is no longer tied to a layer: it may be a diameter off.
            track.widen_radius((0.1 * pitch) ** 2)

    def refit(self, active: LengthTrack, accepted: deque[tuple[float, float, int]],
              tracks: Iterable[LengthTrack], theta_now: float | None) -> str | None:
        """After a layer change, refit where it was from the events on both sides; returns
        why the geometry must be dropped, if it must."""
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
        if len(side_old) < 3 or old not in self.learned:
            # (the old layer's radius never learned: crossed while confirming)
            return None
        r_old = self.learned.get(old, (active.r, 0.0))[0]
        r_new = active.r
        if abs(r_new - r_old) < 0.2 * self.cable_diameter:
            # The radius did not change where the geometry said the layer would.
            return (f'no layer change at the predicted {self.bounds[index]:.3f} m (radius '
                    f'{r_old:.5f} -> {r_new:.5f} m)')
        c_old = sum(rho - r_old * th for th, rho in side_old) / len(side_old)
        c_new = sum(rho - r_new * th for th, rho in side_new) / len(side_new)
        theta_fit = (c_old - c_new) / (r_new - r_old)
        rho_fit = c_old + r_old * theta_fit
        var_fit = (self.event_sigma ** 2 * (1.0 / len(side_old) + 1.0 / len(side_new))
                   / (r_new - r_old) ** 2) * r_old * r_old
        # Back to zero strain, where the layer changes are kept.
        rho_fit = (rho_fit + self.path_length) / (1.0 + active.e) - self.path_length
        prior = self.bounds[index]
        var_prior = self.bound_var[index]
        if abs(rho_fit - prior) > 4.0 * math.sqrt(var_prior + var_fit) + 0.05:
            # Not proof against the geometry: a strained cable shifts the fit too.
            LOG.warning('layer change %d refit at %.3f m, far from %.3f m: ignored', index,
                        rho_fit, prior)
            return None
        var = 1.0 / (1.0 / var_prior + 1.0 / var_fit)
        self.bounds[index] = var * (prior / var_prior + rho_fit / var_fit)
        self.bound_var[index] = var
        for track in tracks:
            self.track_bounds(track, theta_now)
        LOG.debug('layer change %d learned at %.4f m (+- %.4f)', index, self.bounds[index],
                  math.sqrt(var))
        return None
