"""Simulated scenarios: what the winch simulator (``core.simulator``) is given beyond the
winch configuration, validated once with errors naming the key (config/scenarios/*.yaml).

- ``drum``: the real drum (``DrumTruth``: first-layer axis or bare drum surface, radial step
  per layer, turns per layer, crossover, helix, cable at length 0, path to the mast top),
  defaulting to the configuration's nominal drum;
- ``sensors``: RGB noise, field of view, jitter, latency, misread / miss / spurious rates;
- ``strain``: static + amplitude sin(2 pi t / period);
- ``failures``: dead or stuck sensors over a time window;
- ``trajectory``: moves to a length, waits, constant drum velocities;
- ``tolerances``: mast and cable build errors and colour flicker (``core.sim_tolerances``);
- ``estimator``: what the integrator tells the estimator, kept as given.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
import math
from typing import Any, Mapping, Sequence

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.sim_tolerances import Tolerances

TWO_PI = 2.0 * math.pi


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


def _flag(data: Mapping[str, Any], key: str, prefix: str, default: bool = False) -> bool:
    value = data.get(key, default)
    if not isinstance(value, bool):
        raise ConfigError(f'{prefix}.{key}', f'must be true or false (got {value!r})')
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
    # True: each mark passage's draws (jitter, misread, miss, spurious) are its own, keyed by
    # (seed, sensor, mark region, visit), so a run that moves a step later or takes other
    # steps (a live demo) sees the same marks; False: one stream with the RGB noise.
    keyed_passages: bool = False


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
            spurious=_number(s, 'spurious', 'sensors', 0.0, low=0.0, high=1.0),
            keyed_passages=_flag(s, 'keyed_passages', 'sensors'))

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
