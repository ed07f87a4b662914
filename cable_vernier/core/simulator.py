"""Deterministic, seeded winch simulator: drum in layers, encoder, marks and colour sensors.

It outputs what real sensors give (encoder count and unwrapped angle, raw RGB of every colour
sensor, one timestamp) plus the ground truth (cable length, strain, layer). Nodes, tests and
the accuracy benchmark all drive this one model.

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
from dataclasses import dataclass, field, fields
import math
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.sim_tolerances import Tolerances

TWO_PI = 2.0 * math.pi


# Scenario ------------------------------------------------------------------------------------
def _number(data: Mapping[str, Any], key: str, prefix: str, default: float | None,
            low: float | None = None, high: float | None = None,
            low_open: bool = False) -> float:
    value = data.get(key, default)
    name = f'{prefix}.{key}' if prefix else key
    if value is None:
        raise ConfigError(name, 'missing')
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(name, f'must be a number (got {value!r})')
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(name, f'must be finite (got {value!r})')
    if low is not None and (value < low or (low_open and value == low)):
        raise ConfigError(name, f'must be {">" if low_open else ">="} {low} (got {value!r})')
    if high is not None and value > high:
        raise ConfigError(name, f'must be <= {high} (got {value!r})')
    return value


def _integer(data: Mapping[str, Any], key: str, prefix: str, default: int | None,
             low: int = 0) -> int:
    value = data.get(key, default)
    name = f'{prefix}.{key}' if prefix else key
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(name, f'must be an integer >= {low} (got {value!r})')
    return value


def _mapping(data: Mapping[str, Any], key: str, known: set[str]) -> Mapping[str, Any]:
    value = data.get(key)
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(key, 'must be a mapping')
    for k in value:
        if k not in known:
            raise ConfigError(f'{key}.{k}', f'unknown key (expected one of {sorted(known)})')
    return value


@dataclass(frozen=True)
class DrumTruth:
    """The real drum, which may differ from the nominal one in the winch configuration."""

    base_radius: float
    layer_pitch: float
    turns_per_layer: float
    crossover: float = 0.25           # turns over which the radius climbs at a layer start
    helical: bool = False
    helix_pitch: float = 0.0          # m per turn (helical drum)
    coiled_at_zero: float = 62.0      # m of cable on the drum when rho = 0 (zero strain)
    path_length: float = 16.0         # m of cable from the drum to the exit point A

    def layer_length(self, layer: int) -> float:
        return TWO_PI * self.turns_per_layer * self.radius(layer)

    def radius(self, layer: int) -> float:
        if self.helical:
            return math.hypot(self.base_radius, self.helix_pitch / TWO_PI)
        return self.base_radius + layer * self.layer_pitch


@dataclass(frozen=True)
class FailureSpec:
    sensor: int                       # 1-based
    mode: str                         # 'dead' or 'stuck'
    start: float                      # s
    end: float = math.inf             # s (recovers at end)
    colour: int = 1                   # colour id a stuck sensor keeps reporting


@dataclass(frozen=True)
class SensorSpec:
    rgb_noise: float = 6.0            # standard deviation of every RGB channel
    background: tuple[int, int, int] = (25, 25, 25)   # reading with no mark (dark cable)
    spot: float = 0.004               # m, width of the sensor's field of view along the cable
    jitter: float = 0.002             # m, std of the detected mark position along the cable
    latency: float = 0.0              # s, the reading shows the cable latency seconds ago
    misread: float = 0.0              # probability that a passage shows another palette colour
    miss: float = 0.0                 # probability that a passage is not seen at all
    spurious: float = 0.0             # probability of an extra pulse between two marks


@dataclass(frozen=True)
class StrainSpec:
    """Cable strain under a tension profile: static + amplitude * sin(2 pi t / period)."""

    static: float = 0.0
    amplitude: float = 0.0
    period: float = 60.0

    def at(self, t: float) -> float:
        if self.amplitude == 0.0:
            return self.static
        return self.static + self.amplitude * math.sin(TWO_PI * t / self.period)


@dataclass(frozen=True)
class Segment:
    """One step of a scripted trajectory.

    kind 'move': go to cable length ``target`` at cable speed ``speed`` (m/s);
    'wait': stay still ``duration`` s; 'velocity': drum velocity ``speed`` (rad/s) for
    ``duration`` s.
    """

    kind: str
    target: float = 0.0
    speed: float = 0.0
    duration: float = 0.0


@dataclass(frozen=True)
class SimScenario:
    """Everything the simulator needs beyond the winch configuration (validated)."""

    name: str = 'scenario'
    config: str = 'paper29'           # winch configuration name or path (adapters resolve it)
    seed: int = 0
    rate: float = 1000.0              # Hz, sample rate of a scripted run
    initial_length: float = 30.0      # m
    max_acceleration: float = 20.0    # rad/s^2 of the drum
    max_velocity: float = 15.0        # rad/s of the drum
    encoder_bits: int = 16            # counter width: the count wraps at 2**bits
    drum: DrumTruth = field(default_factory=lambda: DrumTruth(0.1, 0.004, 50.0))
    sensors: SensorSpec = field(default_factory=SensorSpec)
    strain: StrainSpec = field(default_factory=StrainSpec)
    failures: tuple[FailureSpec, ...] = ()
    trajectory: tuple[Segment, ...] = ()
    init_travel: float = 0.0          # m coiled before this the benchmark starts counting
    # mast and cable build errors, colour flicker (core.sim_tolerances)
    tolerances: Tolerances = field(default_factory=Tolerances)
    description: str = ''
    # What the integrator tells the estimator (EstimatorParams keys), kept as given and
    # validated by EstimatorParams.from_mapping where it is used.
    estimator: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any],
                     config: WinchConfig | None = None) -> 'SimScenario':
        """Validate a scenario mapping (config/scenarios/*.yaml); ConfigError names the key.

        Drum values not given default to the nominal drum of ``config`` when given.
        """
        if not isinstance(data, Mapping):
            raise ConfigError('<root>', 'a scenario must be a mapping')
        known = {'name', 'config', 'seed', 'rate', 'initial_length', 'max_acceleration',
                 'max_velocity', 'encoder_bits', 'drum', 'sensors', 'strain', 'failures',
                 'trajectory', 'description', 'init_travel', 'estimator', 'tolerances'}
        for key in data:
            if key not in known:
                raise ConfigError(str(key), f'unknown key (expected one of {sorted(known)})')
        name = data.get('name', 'scenario')
        if not isinstance(name, str):
            raise ConfigError('name', 'must be a string')
        config_name = data.get('config', 'paper29')
        if not isinstance(config_name, str) or not config_name:
            raise ConfigError('config', 'must be a configuration name or path')
        description = data.get('description', '')
        if not isinstance(description, str):
            raise ConfigError('description', 'must be a string')

        estimator = data.get('estimator') or {}
        if not isinstance(estimator, Mapping):
            raise ConfigError('estimator', 'must be a mapping of estimator parameters')
        nominal = config.drum if config is not None else None
        d = _mapping(data, 'drum', {'base_radius', 'bare_radius', 'layer_pitch',
                                    'turns_per_layer', 'crossover', 'helical', 'helix_pitch',
                                    'coiled_at_zero', 'path_length', 'radius_error'})
        diameter = nominal.cable_diameter if nominal else 0.004
        if 'bare_radius' in d:
            if 'base_radius' in d:
                raise ConfigError('drum.bare_radius', 'give base_radius (first layer axis) '
                                  'or bare_radius (drum surface), not both')
            # The first layer's axis lies half a cable diameter above the drum surface.
            base = _number(d, 'bare_radius', 'drum', None, low=0.0, low_open=True) \
                + 0.5 * diameter
        else:
            base = _number(d, 'base_radius', 'drum', nominal.radius if nominal else 0.1,
                           low=0.0, low_open=True)
        base *= 1.0 + _number(d, 'radius_error', 'drum', 0.0, low=-0.5, high=0.5)
        helical = d.get('helical', False)
        if not isinstance(helical, bool):
            raise ConfigError('drum.helical', 'must be true or false')
        drum = DrumTruth(
            base_radius=base,
            layer_pitch=_number(d, 'layer_pitch', 'drum',
                                nominal.layer_pitch if nominal else diameter, low=0.0),
            turns_per_layer=_number(d, 'turns_per_layer', 'drum',
                                    float(nominal.turns_per_layer) if nominal else 50.0,
                                    low=1.0),
            crossover=_number(d, 'crossover', 'drum', nominal.crossover if nominal else 0.25,
                              low=0.0, high=1.0),
            helical=helical,
            helix_pitch=_number(d, 'helix_pitch', 'drum', diameter, low=0.0),
            coiled_at_zero=_number(d, 'coiled_at_zero', 'drum', 62.0, low=0.0),
            path_length=_number(d, 'path_length', 'drum', 16.0, low=0.0))

        s = _mapping(data, 'sensors', {f.name for f in fields(SensorSpec)})
        background = s.get('background', (25, 25, 25))
        if (not isinstance(background, Sequence) or isinstance(background, str)
                or len(background) != 3
                or not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 255
                           for v in background)):
            raise ConfigError('sensors.background', 'must be three integers 0..255')
        sensors = SensorSpec(
            rgb_noise=_number(s, 'rgb_noise', 'sensors', 6.0, low=0.0),
            background=(background[0], background[1], background[2]),
            spot=_number(s, 'spot', 'sensors', 0.004, low=0.0),
            jitter=_number(s, 'jitter', 'sensors', 0.002, low=0.0),
            latency=_number(s, 'latency', 'sensors', 0.0, low=0.0, high=1.0),
            misread=_number(s, 'misread', 'sensors', 0.0, low=0.0, high=1.0),
            miss=_number(s, 'miss', 'sensors', 0.0, low=0.0, high=1.0),
            spurious=_number(s, 'spurious', 'sensors', 0.0, low=0.0, high=1.0))

        st = _mapping(data, 'strain', {'static', 'amplitude', 'period'})
        strain = StrainSpec(
            static=_number(st, 'static', 'strain', 0.0, low=-0.1, high=0.1),
            amplitude=_number(st, 'amplitude', 'strain', 0.0, low=0.0, high=0.1),
            period=_number(st, 'period', 'strain', 60.0, low=0.0, low_open=True))

        failures = []
        raw_failures = data.get('failures') or []
        if not isinstance(raw_failures, Sequence) or isinstance(raw_failures, str):
            raise ConfigError('failures', 'must be a list')
        for i, f in enumerate(raw_failures):
            key = f'failures[{i}]'
            if not isinstance(f, Mapping):
                raise ConfigError(key, 'must be a mapping with sensor, mode, start')
            for k in f:
                if k not in {'sensor', 'mode', 'start', 'end', 'colour'}:
                    raise ConfigError(f'{key}.{k}', 'unknown key')
            sensor = _integer(f, 'sensor', key, None, low=1)
            if config is not None and sensor > config.mast.sensors:
                raise ConfigError(f'{key}.sensor', f'there are {config.mast.sensors} sensors')
            mode = f.get('mode')
            if mode not in ('dead', 'stuck'):
                raise ConfigError(f'{key}.mode', f"must be 'dead' or 'stuck' (got {mode!r})")
            start = _number(f, 'start', key, None, low=0.0)
            end = _number(f, 'end', key, math.inf, low=start)
            colour = _integer(f, 'colour', key, 1, low=1)
            failures.append(FailureSpec(sensor, mode, start, end, colour))

        trajectory = []
        raw_traj = data.get('trajectory') or []
        if not isinstance(raw_traj, Sequence) or isinstance(raw_traj, str):
            raise ConfigError('trajectory', 'must be a list of segments')
        for i, seg in enumerate(raw_traj):
            key = f'trajectory[{i}]'
            if not isinstance(seg, Mapping):
                raise ConfigError(key, 'must be a mapping: {length, speed} | {wait} | '
                                  '{velocity, duration}')
            if 'length' in seg:
                trajectory.append(Segment('move', _number(seg, 'length', key, None, low=0.0,
                                                          low_open=True),
                                          _number(seg, 'speed', key, 0.5, low=0.0,
                                                  low_open=True)))
            elif 'wait' in seg:
                trajectory.append(Segment('wait', duration=_number(seg, 'wait', key, None,
                                                                   low=0.0)))
            elif 'velocity' in seg:
                trajectory.append(Segment('velocity',
                                          speed=_number(seg, 'velocity', key, None),
                                          duration=_number(seg, 'duration', key, None,
                                                           low=0.0)))
            else:
                raise ConfigError(key, 'needs one of length, wait, velocity')
            extra = set(seg) - {'length', 'speed', 'wait', 'velocity', 'duration'}
            if extra:
                raise ConfigError(f'{key}.{sorted(extra)[0]}', 'unknown key')

        seed = _integer(data, 'seed', '', 0)
        tolerances = Tolerances.from_mapping(
            data.get('tolerances'), config.mast.sensors if config is not None else None,
            config.cable.marks if config is not None else None, seed)
        return cls(name=name, config=config_name, seed=seed, tolerances=tolerances,
                   rate=_number(data, 'rate', '', 1000.0, low=1.0),
                   initial_length=_number(data, 'initial_length', '', 30.0, low=0.0,
                                          low_open=True),
                   max_acceleration=_number(data, 'max_acceleration', '', 20.0, low=0.0,
                                            low_open=True),
                   max_velocity=_number(data, 'max_velocity', '', 15.0, low=0.0,
                                        low_open=True),
                   encoder_bits=_integer(data, 'encoder_bits', '', 16, low=8),
                   drum=drum, sensors=sensors, strain=strain, failures=tuple(failures),
                   trajectory=tuple(trajectory),
                   init_travel=_number(data, 'init_travel', '', 0.0, low=0.0),
                   description=description, estimator=dict(estimator))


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
