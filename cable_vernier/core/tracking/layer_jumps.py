"""Layer changes learned from the events, without the drum content (``coiled_at_zero``).

Nothing is predicted until a change is seen: it is found from one event's residual (a
one-pitch radius step dr at the angle x between the anchor and the event with residual =
dr (theta - x), ``layer_step``), on a rejected event or on one inside the gate that a change
explains better than the noise (``jump_likely``), then waits (``register_jump``) until the
events on both sides show two radii half a pitch apart (``confirm_jump``): kept, the drum
model knows the content from it. ``intersect``: where the two sides' lines meet, shared with
the refit of a crossed change (``layers.LayerModel.refit``).
"""
from __future__ import annotations

from collections import deque
import logging
import math
from typing import Iterable, TYPE_CHECKING

import numpy as np

from cable_vernier.core.config import DrumConfig
from cable_vernier.core.tracking.drum_model import DrumFit
from cable_vernier.core.tracking.kalman import LengthTrack, Noise

LOG = logging.getLogger(__name__)
TWO_PI = 2.0 * math.pi


def intersect(side_old: list[tuple[float, float]], side_new: list[tuple[float, float]],
              var_old: float, var_new: float, r_old: float, r_new: float,
              event_sigma: float, ramp: float = 0.0) -> tuple[float, float, float, float]:
    """Where the lines rho = c + r u of the two sides meet, its variance, and the two
    fitted radii (``meet``). The sides are given by where the track took the change, which
    may be off: an event past the true change counted on the old side bends that side's
    line (two events 0.13 m past it put a learned change 0.17 m off, 5.7 mm at its next
    crossing). So the events of both sides are assigned again by the change point that
    fits them best (``change_point``), those within ``ramp`` rad of it (half the
    crossover, where the cable climbs and is on neither line) left out."""
    way = 1.0 if (sum(th for th, _ in side_new) / len(side_new)
                  >= sum(th for th, _ in side_old) / len(side_old)) else -1.0
    events = side_old + side_new
    theta_b = change_point(events, way, var_old, var_new, r_old, r_new, event_sigma)
    if theta_b is not None:
        old = [ev for ev in events if (ev[0] - theta_b) * way < -ramp]
        new = [ev for ev in events if (ev[0] - theta_b) * way > ramp]
        if len(old) >= 3 and len(new) >= 3:
            side_old, side_new = old, new
    return meet(side_old, side_new, var_old, var_new, r_old, r_new, event_sigma)[:4]


def change_point(events: list[tuple[float, float]], way: float, var_old: float,
                 var_new: float, r_old: float, r_new: float, event_sigma: float,
                 grid: int = 200) -> float | None:
    """The angle x of the layer change that fits the events best: the kinked line
    rho = c + r_old (theta - x) before it (``way``: the direction the change was crossed
    in), c + r_new (theta - x) after it, each radius with its prior, least squares in
    (c, r_old, r_new) for each x on a grid between the events, refined once around the
    best; None with fewer than 3 events on a side."""
    ordered = sorted(events, key=lambda ev: ev[0] * way)
    if len(ordered) < 6:
        return None
    floor = (1e-4) ** 2
    q_o, q_n = 1.0 / max(var_old, floor), 1.0 / max(var_new, floor)
    w = 1.0 / event_sigma ** 2

    base = w * sum(rho * rho for _, rho in ordered) + q_o * r_old ** 2 + q_n * r_new ** 2
    n_all = len(ordered)
    sum_rho = sum(rho for _, rho in ordered)

    def cost(x: float) -> float:
        # Least squares in (c, r_o, r_n) with the radius priors: the minimum is
        # w y'y + q r0'r0 - g' sol (normal equations A sol = g).
        s_o = s2_o = ru_o = s_n = s2_n = ru_n = 0.0
        for th, rho in ordered:
            u = th - x
            if u * way <= 0.0:
                s_o += u
                s2_o += u * u
                ru_o += u * rho
            else:
                s_n += u
                s2_n += u * u
                ru_n += u * rho
        a = np.array([[w * n_all, w * s_o, w * s_n], [w * s_o, w * s2_o + q_o, 0.0],
                      [w * s_n, 0.0, w * s2_n + q_n]])
        g = np.array([w * sum_rho, w * ru_o + q_o * r_old, w * ru_n + q_n * r_new])
        return base - float(g @ np.linalg.solve(a, g))

    lo, hi = ordered[2][0], ordered[-3][0]
    if (hi - lo) * way <= 0.0:
        return None
    best = lo
    for _ in range(2):
        xs = [lo + (hi - lo) * k / grid for k in range(grid + 1)]
        costs = [cost(x) for x in xs]
        k = int(np.argmin(costs))
        best = xs[k]
        lo, hi = xs[max(k - 1, 0)], xs[min(k + 1, grid)]
    return best


def meet(side_old: list[tuple[float, float]], side_new: list[tuple[float, float]],
         var_old: float, var_new: float, r_old: float, r_new: float,
         event_sigma: float) -> tuple[float, float, float, float, float]:
    """Where the lines rho = c + r u of the two sides meet (u = theta - mean theta), and
    its variance, the two fitted radii and the angle there (NaN: parallel lines). Each
    side's c and r are fitted from its events, r with the learned value as a prior: a
    radius 0.2 mm off moves the meeting point by 0.2 mm x the angle to the events / the
    radius step (10 cm was seen with r taken as known)."""
    ref = sum(th for th, _ in side_old + side_new) / len(side_old + side_new)
    floor = (1e-4) ** 2                   # a learned radius: a prior, not the truth
    lines = []
    for side, r_prior, var_r in ((side_old, r_old, var_old), (side_new, r_new, var_new)):
        w = 1.0 / event_sigma ** 2
        q = 1.0 / max(var_r, floor)
        su = sum(th - ref for th, _ in side)
        a00, a01, a11 = w * len(side), w * su, w * sum((th - ref) ** 2 for th, _ in side) + q
        b0 = w * sum(rho for _, rho in side)
        b1 = w * sum((th - ref) * rho for th, rho in side) + q * r_prior
        det = a00 * a11 - a01 * a01
        c = (a11 * b0 - a01 * b1) / det
        r = (a00 * b1 - a01 * b0) / det
        lines.append((c, r, a11 / det, -a01 / det, a00 / det))   # c, r, cov
    (c_o, r_o, vcc_o, vcr_o, vrr_o), (c_n, r_n, vcc_n, vcr_n, vrr_n) = lines
    step = r_n - r_o
    if abs(step) < 1e-12:
        return c_o, math.inf, r_o, r_n, math.nan
    u = (c_o - c_n) / step
    # rho* = c_o + r_o u*: gradients in (c, r) of each side.
    g_co, g_ro = 1.0 + r_o / step, u + r_o * u / step
    g_cn, g_rn = -r_o / step, -r_o * u / step
    var = (g_co * g_co * vcc_o + 2.0 * g_co * g_ro * vcr_o + g_ro * g_ro * vrr_o
           + g_cn * g_cn * vcc_n + 2.0 * g_cn * g_rn * vcr_n + g_rn * g_rn * vrr_n)
    return c_o + r_o * u, var, r_o, r_n, ref + u


class LayerJumps:
    """The learned-change part of ``layers.LayerModel`` (its state: pitch, event_sigma, fit,
    jumps, pending, bounds, learned)."""

    if TYPE_CHECKING:
        drum: DrumConfig
        pitch: float
        event_sigma: float
        path_length: float
        fit: DrumFit
        bounds: list[float]
        learned: dict[int, tuple[float, float]]
        jumps: dict[str, tuple[float, float, float, float]]
        pending: tuple[float, float, float, float, float, int, int] | None

        def _predict(self) -> None: ...

        def track_bounds(self, track: LengthTrack, theta_now: float | None) -> None: ...

    def layer_step(self, track: LengthTrack, theta: float,
                   residual: float) -> tuple[float, float] | None:
        """(angle x, radius step dr) of a one-diameter layer change between the anchor and
        ``theta`` that explains ``residual``, or None."""
        moved = theta - track.theta_a
        pitch = self.pitch
        noise = 3.0 * math.sqrt(2.0) * self.event_sigma
        if abs(moved) * pitch + noise < abs(residual) or abs(moved) < 1e-9:
            return None
        dr = math.copysign(pitch, residual * moved)
        x = theta - residual / dr
        x = min(max(x, min(track.theta_a, theta)), max(track.theta_a, theta))
        if abs(residual - dr * (theta - x)) > noise:
            return None
        return x, dr

    def jump_likely(self, track: LengthTrack, theta: float, residual: float,
                    variance: float) -> bool:
        """Without drum geometry, for an event inside the gate: is a one-pitch layer change
        since the anchor more likely than no change? A change lies somewhere on the travel
        s = r |theta - theta_a| with probability q = s / (2 pi r n) (n turns per layer) and
        then gives a residual spread evenly over pitch |theta - theta_a|; no change gives
        N(residual; 0, S). Taken at once, the change costs (dr / r) s at most; left to the
        radius filter, it cost that again over every event gap until the radius followed
        (31 mm against an 8.6 mm bound was seen)."""
        moved = abs(theta - track.theta_a)
        if moved < 1e-9 or self.layer_step(track, theta, residual) is None:
            return False
        q = min(1.0, moved / (TWO_PI * float(self.fit.x[3])))
        change = q / (self.pitch * moved)
        none = ((1.0 - q) * math.exp(-0.5 * residual * residual / variance)
                / math.sqrt(TWO_PI * variance))
        return change > none

    def jump(self, track: LengthTrack, theta: float, stamp: float, residual: float,
             travel: float, noise: Noise) -> tuple[float, float] | None:
        """Without drum geometry: take the layer change ``layer_step`` finds (the next
        events confirm it, or they are rejected and the length is lost); its (x, dr)."""
        change = self.layer_step(track, theta, residual)
        if change is None:
            return None
        x, dr = change
        pitch = self.pitch
        event_noise = 3.0 * math.sqrt(2.0) * self.event_sigma
        track.move_anchor(x, stamp, travel, noise)
        self.jumps[track.name] = (x, dr, track.rho_a, theta)
        track.jump_radius(dr, (event_noise / 3.0) ** 2, (0.1 * pitch) ** 2)
        return change

    def register_jump(self, active: LengthTrack) -> None:
        """Without predicted changes: the change the active track just jumped over (``jump``)
        waits for the events on both sides (``confirm_jump``): a radius that was wrong
        (after the geometry was dropped) also jumps, and kept it would be a false change."""
        jumps, self.jumps = self.jumps, {}
        found = jumps.get(active.name)
        if found is None or self.bounds:
            return
        x, dr, rho_x, theta = found
        old = active.layer
        new = old + 1 if dr > 0 else old - 1
        if min(old, new) >= 0:
            self.pending = (x, 1.0 if theta >= x else -1.0, dr, rho_x, theta, old, new)

    def confirm_jump(self, active: LengthTrack, accepted: deque[tuple[float, float, int]],
                     tracks: Iterable[LengthTrack], theta_now: float | None) -> None:
        """Keep the pending change once 6 events past it and 3 before it (by position) show
        two radii a half pitch apart: crossed at once from now on, in both directions, and
        the drum model (now knowing the content) predicts the others."""
        if self.pending is None or self.bounds:
            return
        x, way, dr, rho_x, theta, old, new = self.pending
        side_new = [(th, rho) for th, rho, _ in accepted if (th - x) * way > 0.0]
        side_old = [(th, rho) for th, rho, _ in accepted if (th - x) * way <= 0.0]
        if len(side_new) < 6:
            return
        self.pending = None
        if len(side_old) < 3:
            return
        r_old = self.learned.get(old, (active.r - dr, 0.0))[0]
        b, var_b, r_o, r_n = intersect(side_old, side_new, (0.5 * self.pitch) ** 2,
                                       (0.5 * self.pitch) ** 2, r_old, active.r,
                                       self.event_sigma, math.pi * self.drum.crossover)
        if abs(r_n - r_o) < 0.5 * self.pitch or (r_n - r_o) * dr < 0.0:
            LOG.info('layer change at %.3f m not kept: radius %.5f -> %.5f m', rho_x, r_o, r_n)
            return
        index = min(old, new)
        b = (b + self.path_length) / (1.0 + active.e) - self.path_length
        # Until now both sides were learned under the old label: each its own radius.
        self.learned[old] = (r_o, (0.05 * self.pitch) ** 2)
        self.learned[new] = (r_n, (0.05 * self.pitch) ** 2)
        self.fit.observe_radius(old, r_o / (1.0 + active.e), (0.1 * self.pitch) ** 2)
        self.fit.observe_change(index, b, var_b)
        self._predict()
        for track in tracks:
            # Each track on the side its length is (its radius learned by now).
            rho = (track.rho_a + self.path_length) / (1.0 + track.e) - self.path_length
            here = new if (rho < b) == (new > old) else old
            track.steps = [(here, -1, 0.0)]
            track.pos = 0
            self.track_bounds(track, theta_now)
            track.layer = here
            track.crossing = None
        LOG.info('layer change %d (layers %d/%d) kept at %.3f m', index, old, new, b)
