"""Deterministic, seeded winch simulator: drum in layers, encoder, marks and colour sensors.

It outputs what real sensors give (encoder count and unwrapped angle, raw RGB of every colour
sensor, one timestamp) plus the ground truth (cable length, strain, layer). Nodes, tests and
the accuracy benchmark all drive this one model; what it is given (drum, sensors, strain,
failures, trajectory, build tolerances) is a ``core.sim_scenario.SimScenario``.

Physical model (the conventions of doc/design.md):

- The drum angle ``theta`` increases when paying out. The cable wound on the drum is a
  function of the wound angle ``phi = phi0 - theta`` through layers: layer i (0-based) has
  radius ``base_radius + i * layer_pitch`` (``base_radius``: the axis of the first layer;
  a scenario may give the drum surface ``bare_radius`` instead, the first axis then lies
  half a cable diameter above it; ``layer_pitch`` below the diameter when the layers nest,
  0.87 d on a grooved drum) and holds ``turns_per_layer`` turns (any real number); at the start
  of a layer the radius climbs from the previous one over ``crossover`` turns. With
  ``helical: true`` there is a single layer of unbounded width whose effective radius is
  ``sqrt(r^2 + (pitch / 2 pi)^2)``.
- Material (unstretched) cable off the drum ``S = total - coiled(phi)`` lies along a fixed
  path of ``path_length`` metres from the drum to the exit point A, then to B. With a uniform
  strain ``e`` on the free cable, ``rho = (1 + e) * S - path_length``. Mark k1 sits at
  material distance ``(K - k1) * dc + b`` from B; sensor k sits ``h - k * dm`` below A, so
  the mark faces the sensor when ``(1 + e) * ((K - k1) dc + b) = rho + h - k dm`` (eq. 3).
- ``coiled_at_zero`` is the cable on the drum when rho = 0 at zero strain, so
  ``total = coiled_at_zero + path_length``.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
from typing import Iterator

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
# The scenario (``core.sim_scenario``) is imported from here by most drivers.
from cable_vernier.core.sim_scenario import (DrumTruth, FailureSpec, Segment, SensorSpec,
                                             SimScenario, StrainSpec, TWO_PI)

__all__ = ['DrumTruth', 'FailureSpec', 'Segment', 'SensorSpec', 'SimScenario', 'SimSample',
           'StrainSpec', 'TWO_PI', 'WinchSimulator', 'unwrap_count']


@dataclass
class SimSample:
    """What the sensors give at one instant, plus the ground truth."""

    stamp: float
    encoder_count: int                # wrapped like a real counter (0 .. 2**bits - 1)
    angle: float                      # rad, unwrapped counts * 2 pi / cpr
    rgb: np.ndarray                   # (sensors, 3) uint8
    true_length: float                # m
    true_angle: float = 0.0           # rad, the drum angle before quantization
    strain: float = 0.0
    layer: int = 0
    velocity_command: float = 0.0


PASSAGE_STREAM = 0x9A55      # the mark passages' draws: their own streams (_new_passage)


# Simulator -----------------------------------------------------------------------------------
class WinchSimulator:
    """One winch: step(dt, drum velocity command) -> SimSample, deterministic for a seed."""

    def __init__(self, config: WinchConfig, scenario: SimScenario | None = None,
                 seed: int = 0) -> None:
        self.config = config
        self.scenario = scenario if scenario is not None else SimScenario()
        sc = self.scenario
        self.rng = np.random.default_rng(seed)
        self.drum = sc.drum
        self.sensor_spec = sc.sensors
        self.cpr = config.drum.counts_per_rev
        self.wrap = 1 << sc.encoder_bits
        self.dc = float(config.cable.mark_spacing)
        self.dm = float(config.mast.sensor_spacing)
        self.h = float(config.mast.height)
        self.b = float(config.cable.dead_length)
        self.marks = config.cable.marks
        self.sensors = config.mast.sensors
        self.sequence = config.cable.sequence
        self.half_width = 0.5 * config.cable.mark_width
        self.palette = {c.id: c.rgb for c in config.palette}
        self.palette_ids = [c.id for c in config.palette]
        self.background = np.array(sc.sensors.background, dtype=float)
        self.total = self.drum.coiled_at_zero + self.drum.path_length
        # Layer boundaries along the wound angle and the cable held below each.
        self._layer_phi: list[float] = []
        self._layer_len: list[float] = []
        self._build_layers()

        self.t = 0.0
        self.theta = 0.0                  # true drum angle, rad (0 at power-up)
        self.omega = 0.0
        strain = sc.strain.at(0.0)
        material_off = (sc.initial_length + self.drum.path_length) / (1.0 + strain)
        coiled = self.total - material_off
        if coiled < 0.0:
            raise ConfigError('initial_length', 'longer than the cable on the drum allows')
        self.phi0 = self.wound_angle(coiled)
        self.rho = sc.initial_length
        self.strain = strain
        # A strain imposed from outside (a robot simulation's statics) replaces the scenario's
        # profile from the next step on; the drum keeps its cable, so the length follows.
        self.strain_input: float | None = None
        # The colour sensors see the cable as it was latency seconds ago.
        self._history: deque[tuple[float, float, float]] = deque(maxlen=4096)
        self._history.append((0.0, self.rho, strain))
        # Per sensor: the mark region it is in and that passage's random draws.
        self._region = [-10 ** 9] * self.sensors
        self._seed = seed
        self._visits: dict[tuple[int, int], int] = {}
        self._shift = [0.0] * self.sensors
        self._shown = [0] * self.sensors           # colour shown for the passage (0 = missed)
        self._ghost: list[tuple[float, int] | None] = [None] * self.sensors
        self._failures = sc.failures
        self.tolerances = sc.tolerances
        # Its own generator: a scenario without flicker draws the same samples as before.
        self._flicker_rng = np.random.default_rng([seed, 104729])
        self.script_index = 0
        self._script_clock = 0.0

    # Drum geometry -----------------------------------------------------------------------
    def _build_layers(self) -> None:
        d = self.drum
        if d.helical:
            return
        phi = 0.0
        length = 0.0
        for layer in range(200):
            self._layer_phi.append(phi)
            self._layer_len.append(length)
            length += self._layer_content(layer, TWO_PI * d.turns_per_layer)
            phi += TWO_PI * d.turns_per_layer

    def _layer_content(self, layer: int, angle: float) -> float:
        """Cable wound within ``angle`` rad from the start of ``layer``."""
        d = self.drum
        r = d.radius(layer)
        if layer == 0 or d.crossover == 0.0:
            return r * angle
        r_prev = d.radius(layer - 1)
        ramp = TWO_PI * d.crossover
        if angle <= ramp:
            return r_prev * angle + (r - r_prev) * angle * angle / (2.0 * ramp)
        return r_prev * ramp + 0.5 * (r - r_prev) * ramp + r * (angle - ramp)

    def layer_at(self, phi: float) -> int:
        if self.drum.helical:
            return 0
        return max(0, min(len(self._layer_phi) - 1,
                          int(phi // (TWO_PI * self.drum.turns_per_layer))))

    def coiled(self, phi: float) -> float:
        """Cable on the drum at wound angle ``phi`` (m)."""
        if phi <= 0.0:
            return self.drum.radius(0) * phi
        if self.drum.helical:
            return self.drum.radius(0) * phi
        layer = self.layer_at(phi)
        return self._layer_len[layer] + self._layer_content(layer, phi - self._layer_phi[layer])

    def wound_angle(self, coiled: float) -> float:
        lo, hi = -10.0, 1.0
        while self.coiled(hi) < coiled:
            hi *= 2.0
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if self.coiled(mid) < coiled:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    def length_at(self, theta: float, strain: float) -> float:
        return (1.0 + strain) * (self.total - self.coiled(self.phi0 - theta)) \
            - self.drum.path_length

    # Sensors -----------------------------------------------------------------------------
    def _failure(self, sensor: int, t: float) -> FailureSpec | None:
        for f in self._failures:
            if f.sensor == sensor and f.start <= t < f.end:
                return f
        return None

    def _state_at(self, t: float) -> tuple[float, float]:
        """(rho, strain) at time t from the recent history (for the sensors' latency)."""
        hist = self._history
        if t >= hist[-1][0]:
            return hist[-1][1], hist[-1][2]
        for i in range(len(hist) - 1, 0, -1):
            t0, r0, e0 = hist[i - 1]
            if t0 <= t:
                t1, r1, e1 = hist[i]
                w = (t - t0) / (t1 - t0) if t1 > t0 else 1.0
                return r0 + w * (r1 - r0), e0 + w * (e1 - e0)
        return hist[0][1], hist[0][2]

    def _coverage(self, distance: float) -> float:
        """Fraction of the sensor's spot covered by a mark whose centre is ``distance`` away."""
        spot = self.sensor_spec.spot
        hw = self.half_width
        if spot <= 0.0:
            return 1.0 if abs(distance) <= hw else 0.0
        lo = max(-hw, distance - 0.5 * spot)
        hi = min(hw, distance + 0.5 * spot)
        return max(0.0, hi - lo) / spot

    def _new_passage(self, k: int, region: int) -> None:
        spec = self.sensor_spec
        rng = self.rng
        if spec.keyed_passages:
            # The passage's draws depend on which passage it is (sensor, mark region, how
            # often this sensor entered it), not on how many steps came before: the RGB noise
            # of every step would otherwise shift them, and a run that starts moving a step
            # later (a live demo) would see every mark elsewhere.
            visit = self._visits.get((k, region), 0)
            self._visits[(k, region)] = visit + 1
            rng = np.random.default_rng([self._seed, PASSAGE_STREAM, k, region & 0xFFFFFFFF,
                                         visit])
        self._region[k] = region
        self._shift[k] = float(rng.normal(0.0, spec.jitter)) if spec.jitter > 0 else 0.0
        colour = self.sequence[region - 1] if 1 <= region <= self.marks else 0
        if colour and rng.random() < spec.misread:
            others = [c for c in self.palette_ids if c != colour]
            if others:
                colour = others[int(rng.integers(len(others)))]
        if colour and rng.random() < spec.miss:
            colour = 0
        self._shown[k] = colour
        ghost = None
        if rng.random() < spec.spurious:
            side = 1.0 if rng.random() < 0.5 else -1.0
            offset = side * float(rng.uniform(0.2, 0.45)) * self.dc
            ghost = (offset, self.palette_ids[int(rng.integers(len(self.palette_ids)))])
        self._ghost[k] = ghost

    def _readings(self, t: float) -> np.ndarray:
        spec = self.sensor_spec
        rho, strain = self._state_at(t - spec.latency) if spec.latency > 0 else (
            self.rho, self.strain)
        out = np.empty((self.sensors, 3), dtype=float)
        scale = 1.0 + strain
        for k in range(1, self.sensors + 1):
            i = k - 1
            failure = self._failure(k, t) if self._failures else None
            if failure is not None and failure.mode == 'dead':
                out[i] = self.background
                continue
            if failure is not None and failure.mode == 'stuck':
                out[i] = self.palette.get(failure.colour, (255, 255, 255))
                continue
            # Material distance from B of the cable facing sensor k (mounted o_k high).
            tol = self.tolerances
            s = (rho + self.h - k * self.dm - tol.sensor_offset(k)) / scale
            # Mark k1 sits at (K - k1) dc + b + m_k1: the nearest mark and the distance to it.
            rel = (s - self.b) / self.dc
            nearest = round(rel)
            region = self.marks - nearest
            if region != self._region[i]:
                self._new_passage(i, region)
            distance = (s - (self.b + nearest * self.dc) - tol.mark_error(region)
                        - self._shift[i]) * scale
            colour = self._shown[i]
            cover = self._coverage(distance) if colour else 0.0
            if cover > 0.0 and tol.flicker > 0.0 and self._flicker_rng.random() < tol.flicker:
                others = [c for c in self.palette_ids if c != colour]
                if others:
                    colour = others[int(self._flicker_rng.integers(len(others)))]
            pixel = self.background
            if cover > 0.0:
                pixel = self.background + cover * (np.array(self.palette[colour], dtype=float)
                                                   - self.background)
            ghost = self._ghost[i]
            if ghost is not None and cover == 0.0:
                g_cover = self._coverage(distance - ghost[0] * scale)
                if g_cover > 0.0:
                    pixel = self.background + g_cover * (
                        np.array(self.palette[ghost[1]], dtype=float) - self.background)
            out[i] = pixel
        if spec.rgb_noise > 0:
            out += self.rng.normal(0.0, spec.rgb_noise, size=out.shape)
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    # Stepping ----------------------------------------------------------------------------
    def step(self, dt: float, velocity_command: float) -> SimSample:
        """Advance ``dt`` seconds with a drum velocity command (rad/s, acceleration-limited)."""
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f'dt must be positive and finite (got {dt!r})')
        sc = self.scenario
        command = velocity_command if math.isfinite(velocity_command) else 0.0
        command = max(-sc.max_velocity, min(sc.max_velocity, command))
        dv = max(-sc.max_acceleration * dt, min(sc.max_acceleration * dt, command - self.omega))
        omega_new = self.omega + dv
        self.theta += 0.5 * (self.omega + omega_new) * dt
        self.omega = omega_new
        self.t += dt
        self.strain = sc.strain.at(self.t) if self.strain_input is None else self.strain_input
        self.rho = self.length_at(self.theta, self.strain)
        self._history.append((self.t, self.rho, self.strain))
        count = math.floor(self.theta * self.cpr / TWO_PI + 0.5)
        return SimSample(stamp=self.t, encoder_count=count % self.wrap,
                         angle=count * TWO_PI / self.cpr, rgb=self._readings(self.t),
                         true_length=self.rho, true_angle=self.theta, strain=self.strain,
                         layer=self.layer_at(self.phi0 - self.theta),
                         velocity_command=command)

    # Scripted trajectory -----------------------------------------------------------------
    def nominal_velocity(self, cable_speed: float) -> float:
        """Drum velocity (rad/s) that moves the cable at ``cable_speed`` m/s right now."""
        phi = self.phi0 - self.theta
        layer = self.layer_at(phi)
        return cable_speed / ((1.0 + self.strain) * self.drum.radius(layer))

    def script_command(self, dt: float) -> float | None:
        """The drum velocity the scripted trajectory asks for now; None when it is done."""
        segments = self.scenario.trajectory
        while self.script_index < len(segments):
            seg = segments[self.script_index]
            if seg.kind == 'move':
                error = seg.target - self.rho
                # Brake in time: v^2 = 2 a d with the acceleration limit in cable terms.
                layer = self.layer_at(self.phi0 - self.theta)
                r = (1.0 + self.strain) * self.drum.radius(layer)
                a = 0.8 * self.scenario.max_acceleration * r
                speed = min(seg.speed, math.sqrt(2.0 * a * abs(error)))
                if abs(error) < 0.0005 and abs(self.omega) * r < 0.01:
                    self.script_index += 1
                    self._script_clock = 0.0
                    continue
                return math.copysign(speed, error) / r
            self._script_clock += dt
            if self._script_clock > seg.duration:
                self.script_index += 1
                self._script_clock = 0.0
                continue
            return 0.0 if seg.kind == 'wait' else seg.speed
        return None

    def run(self, dt: float | None = None, max_time: float = 1e5) -> Iterator[SimSample]:
        """Samples of the scripted trajectory at the scenario's rate, until it ends."""
        step = dt if dt is not None else 1.0 / self.scenario.rate
        while self.t < max_time:
            command = self.script_command(step)
            if command is None:
                return
            yield self.step(step, command)


def unwrap_count(previous_raw: int, raw: int, previous_unwrapped: int, bits: int) -> int:
    """Unwrap a wrapping encoder counter: the shortest way round from the last reading."""
    wrap = 1 << bits
    delta = (raw - previous_raw) % wrap
    if delta >= wrap // 2:
        delta -= wrap
    return previous_unwrapped + delta
