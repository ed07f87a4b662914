"""An independent winch model: drum, cable, mast and sensors, written from physics.

Clean-room: nothing here comes from cable_vernier's simulator or tracking code; it uses
numpy only. The conventions it shares with the package are those of the paper (Merlet,
CableCon 2019) and of the message interface (doc/nodes.md):

- the cable length L is the distance from the mast exit A to the platform attachment B;
- mark k1 (1..K, mark K nearest B) is printed at the rest distance b + (K - k1) dc from B,
  plus its print error; sensor k (1..kmax, sensor 1 lowest) sits h - k dm below A along the
  cable, plus its mounting offset; a mark's centre faces a sensor when
  (1 + strain) * (its rest distance from B) = L + (the sensor's distance below A);
- the drum angle of joint_states increases when the cable pays out.

The drum: a bare drum of radius Rb; layer i of cable has its axis at Rb + d/2 + i p (p the
radial step: d on a plain drum, about 0.87 d when the layers nest); a layer holds `turns`
turns (any real number); the first `crossover` turns of each layer climb from the radius of
the layer below (a cosine ramp). The cable coiled is the arc length of that path, helix
included: ds/dphi = sqrt(R^2 + (dR/dphi)^2 + (d / 2 pi)^2), integrated numerically over the
wrapped angle phi. The cable coiled at L = 0 is `coiled_at_zero`; L = coiled_at_zero - s.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TWO_PI = 2.0 * np.pi


@dataclass
class Drum:
    bare_radius: float = 0.098          # m, drum axis to drum surface
    diameter: float = 0.004             # m, cable diameter
    pitch: float | None = None          # m, radius added per layer (None: diameter)
    turns: float = 50.0                 # turns per layer, real
    crossover: float = 0.25             # turns over which a layer climbs
    coiled_at_zero: float = 70.0        # m of cable on the drum at L = 0
    layers: int = 8                     # layers tabulated
    steps_per_turn: int = 720

    def __post_init__(self) -> None:
        if self.pitch is None:
            self.pitch = self.diameter
        phi_max = self.layers * self.turns * TWO_PI
        n = int(np.ceil(self.layers * self.turns * self.steps_per_turn)) + 1
        self.phi = np.linspace(0.0, phi_max, n)
        radius, slope = self.radius_at(self.phi)
        axial = self.diameter / TWO_PI
        speed = np.sqrt(radius ** 2 + slope ** 2 + axial ** 2)
        steps = 0.5 * (speed[1:] + speed[:-1]) * np.diff(self.phi)
        self.coiled = np.concatenate([[0.0], np.cumsum(steps)])
        if self.coiled[-1] < self.coiled_at_zero:
            raise ValueError('drum tabulated with too few layers for coiled_at_zero')

    def axis(self, layer: np.ndarray | int) -> np.ndarray:
        return self.bare_radius + self.diameter / 2.0 + np.asarray(layer) * self.pitch

    def radius_at(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Radius of the cable axis and dR/dphi at wrapped angle phi (rad from the anchor)."""
        per_layer = self.turns * TWO_PI
        layer = np.floor(phi / per_layer)
        into = phi - layer * per_layer
        radius = self.axis(layer)
        slope = np.zeros_like(phi)
        zone = self.crossover * TWO_PI
        if zone > 0.0:
            climbing = (layer > 0) & (into < zone)
            u = into[climbing] / zone
            radius[climbing] = (self.axis(layer[climbing] - 1)
                                + self.pitch * 0.5 * (1.0 - np.cos(np.pi * u)))
            slope[climbing] = self.pitch * 0.5 * np.pi * np.sin(np.pi * u) / zone
        return radius, slope

    def wrapped_angle(self, coiled: np.ndarray) -> np.ndarray:
        """Wrapped angle phi at which `coiled` m of cable are on the drum."""
        return np.interp(coiled, self.coiled, self.phi)

    def length_of_angle(self, phi: np.ndarray) -> np.ndarray:
        return self.coiled_at_zero - np.interp(phi, self.phi, self.coiled)

    def layer_changes(self) -> list[dict]:
        """Every layer change in the length range [0, coiled_at_zero]: the length at the middle
        of the climb, the layers either side and their radii."""
        changes = []
        i = 1
        while True:
            phi = (i * self.turns + self.crossover / 2.0) * TWO_PI
            length = float(self.length_of_angle(np.array([phi]))[0])
            if length < 0.0:
                break
            changes.append({'length': length, 'inner': i - 1, 'outer': i,
                            'r_inner': float(self.axis(i - 1)), 'r_outer': float(self.axis(i))})
            i += 1
        return changes


@dataclass
class Mast:
    height: float = 15.0
    sensor_spacing: float = 2.4
    sensors: int = 6
    mark_spacing: float = 2.0
    dead_length: float = 12.6
    sequence: str = '12312112213222323313111333212'
    mark_width: float = 0.02
    spot: float = 0.004                 # m, sensor field of view along the cable
    sensor_offsets: np.ndarray | None = None   # m, per sensor, + = further below A
    mark_errors: np.ndarray | None = None      # m, per mark, + = further from B

    def __post_init__(self) -> None:
        k = len(self.sequence)
        if self.sensor_offsets is None:
            self.sensor_offsets = np.zeros(self.sensors)
        if self.mark_errors is None:
            self.mark_errors = np.zeros(k)

    @property
    def colours(self) -> np.ndarray:
        return np.array([int(c) for c in self.sequence])

    def mark_rest_distance(self) -> np.ndarray:
        """Rest distance from B of marks 1..K (increasing with K - k1)."""
        k = len(self.sequence)
        k1 = np.arange(1, k + 1)
        return self.dead_length + (k - k1) * self.mark_spacing + self.mark_errors

    def sensor_depth(self) -> np.ndarray:
        """Distance of sensors 1..kmax below A along the cable."""
        k = np.arange(1, self.sensors + 1)
        return self.height - k * self.sensor_spacing + self.sensor_offsets


@dataclass
class SensorNoise:
    rgb_sigma: float = 6.0              # counts, per channel and sample
    background: tuple = (25, 25, 25)
    palette: dict = field(default_factory=lambda: {1: (200, 40, 40), 2: (40, 180, 60),
                                                   3: (40, 60, 200)})
    sample_misread: float = 0.02        # per sample facing a mark: another palette colour
    passage_miss: float = 0.02          # per passage: the mark not seen at all
    passage_misread: float = 0.01       # per passage: the whole mark read as another colour
    spurious_rate: float = 0.02         # per sensor and second: a short glint of a colour
    spurious_duration: float = 0.004    # s
    glints: tuple = ()                  # (time s, sensor 1-based) of extra glints, green


def trapezoid_profile(start: float, script: list[tuple], rate: float, accel: float
                      ) -> tuple[np.ndarray, np.ndarray, list]:
    """Times and lengths of a scripted run: ('move', target m, speed m/s) with a trapezoidal
    speed profile of acceleration `accel`, or ('wait', seconds); and the (start time, length)
    of every wait."""
    t, length = 0.0, start
    spec = []
    for step in script:
        if step[0] == 'wait':
            spec.append((t, float(step[1]), length, 0.0, 0.0, 0.0))
            t += float(step[1])
            continue
        target, v = float(step[1]), float(step[2])
        dist = target - length
        d = abs(dist)
        if d == 0.0:
            continue
        ta = v / accel
        if v * ta > d:              # no cruise: triangle
            v = np.sqrt(d * accel)
            ta = v / accel
        tc = (d - v * ta) / v
        total = 2 * ta + tc
        spec.append((t, total, length, dist, v, ta))
        t += total
        length = target
    times = np.arange(0.0, t, 1.0 / rate)
    lengths = np.full_like(times, length)
    waits = [(t0, l0) for t0, total, l0, dist, v, ta in spec if dist == 0.0]
    for t0, total, l0, dist, v, ta in spec:
        sel = (times >= t0) & (times < t0 + total)
        tau = times[sel] - t0
        if dist == 0.0:
            lengths[sel] = l0
            continue
        d = abs(dist)
        a = v / ta
        pos = np.where(tau < ta, 0.5 * a * tau ** 2,
                       np.where(tau < total - ta, 0.5 * v * ta + v * (tau - ta),
                                d - 0.5 * a * (total - tau) ** 2))
        lengths[sel] = l0 + np.sign(dist) * pos
    return times, lengths, waits


@dataclass
class Run:
    times: np.ndarray        # s from the start
    length: np.ndarray       # m, truth
    velocity: np.ndarray     # m/s, truth
    angle: np.ndarray        # rad, encoder reading (quantized)
    rgb: np.ndarray          # (samples, sensors, 3) uint8
    events: np.ndarray       # true (time, sensor, mark) of every mark centre at a sensor
    changes: list[dict]
    glints: list = field(default_factory=list)   # (time, sensor) of every glint shown


def simulate(drum: Drum, mast: Mast, noise: SensorNoise, start: float, script: list[tuple],
             rate: float = 500.0, accel: float = 0.6, counts_per_rev: int = 4096,
             strain: float = 0.0, seed: int = 0) -> Run:
    rng = np.random.default_rng(seed)
    times, length, _ = trapezoid_profile(start, script, rate, accel)
    velocity = np.gradient(length, times)
    # drum angle from the coiled arc length; angle increases when paying out
    phi = drum.wrapped_angle(drum.coiled_at_zero - length)
    theta = phi[0] - phi
    phase = rng.uniform(0.0, 1.0)
    counts = np.floor(theta * counts_per_rev / TWO_PI + phase)
    angle = counts * TWO_PI / counts_per_rev

    marks = mast.mark_rest_distance()
    colours = mast.colours
    depth = mast.sensor_depth()
    n, kmax, k = times.size, mast.sensors, marks.size
    palette_ids = np.array(sorted(noise.palette))
    palette_rgb = np.array([noise.palette[i] for i in palette_ids], dtype=float)
    background = np.array(noise.background, dtype=float)
    rgb = np.empty((n, kmax, 3))
    true_events = []
    glints = []
    order = np.argsort(marks)
    sorted_marks = marks[order]
    half_w, half_s = mast.mark_width / 2.0, mast.spot / 2.0
    for s in range(kmax):
        # rest coordinate of the cable (distance from B) facing sensor s
        facing = (length + depth[s]) / (1.0 + strain)
        j = np.clip(np.searchsorted(sorted_marks, facing), 1, k - 1)
        lower, upper = order[j - 1], order[j]
        near = np.where(np.abs(marks[lower] - facing) < np.abs(marks[upper] - facing),
                        lower, upper)
        x = (marks[near] - facing) * (1.0 + strain)     # mark centre minus sensor, m
        cover = np.clip((np.minimum(x + half_w, half_s) - np.maximum(x - half_w, -half_s))
                        / mast.spot, 0.0, 1.0)
        # true events: sign changes of x for the same mark
        same = near[1:] == near[:-1]
        cross = same & (np.sign(x[1:]) != np.sign(x[:-1])) & (x[1:] != 0.0)
        for i in np.flatnonzero(cross):
            frac = x[i] / (x[i] - x[i + 1])
            true_events.append((times[i] + frac * (times[i + 1] - times[i]), s + 1, near[i] + 1))
        # passages: runs of samples with the mark in view
        seen = cover > 0.0
        starts = seen & ~np.concatenate([[False], seen[:-1]])
        passage = np.cumsum(starts) * seen            # 0 = no mark, else passage id
        count = int(passage.max())
        miss = rng.random(count + 1) < noise.passage_miss
        wrong = rng.random(count + 1) < noise.passage_misread
        shown = colours[near].copy()
        for p in np.flatnonzero(wrong[1:]) + 1:
            sel = passage == p
            if sel.any():
                others = palette_ids[palette_ids != shown[sel][0]]
                shown[sel] = rng.choice(others)
        cover[miss[passage] & seen] = 0.0
        flick = seen & (rng.random(n) < noise.sample_misread)
        shift = rng.integers(1, palette_ids.size, n)
        index = np.searchsorted(palette_ids, shown)
        index[flick] = (index[flick] + shift[flick]) % palette_ids.size
        mark_rgb = palette_rgb[index]
        # glints on plain cable (a reflection): a random colour for a few ms
        glint = np.zeros(n, dtype=bool)
        glint_rgb = np.zeros((n, 3))
        count = rng.poisson(noise.spurious_rate * times[-1])
        width = max(1, int(round(noise.spurious_duration * rate)))
        for g in rng.integers(0, n - width, count):
            glint[g:g + width] = True
            glint_rgb[g:g + width] = palette_rgb[rng.integers(0, palette_ids.size)]
        for tg, sensor in noise.glints:
            if sensor == s + 1:
                g = int(np.searchsorted(times, tg))
                glint[g:g + width] = True
                glint_rgb[g:g + width] = palette_rgb[1 % palette_ids.size]
        glint &= ~seen
        onsets = glint & ~np.concatenate([[False], glint[:-1]])
        glints += [(float(times[i]), s + 1) for i in np.flatnonzero(onsets)]
        value = background + cover[:, None] * (mark_rgb - background)
        value[glint] = glint_rgb[glint]
        rgb[:, s] = value + rng.normal(0.0, noise.rgb_sigma, (n, 3))
    events = np.array(sorted(true_events)) if true_events else np.zeros((0, 3))
    return Run(times, length, velocity, angle,
               np.clip(np.rint(rgb), 0, 255).astype(np.uint8), events, drum.layer_changes(),
               sorted(glints))
