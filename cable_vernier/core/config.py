"""Typed winch configuration, validated once, with errors that name the offending key.

Lengths are kept as exact rationals (``Fraction``) parsed from their decimal text, so 2.4 and
1.83 stay exact when event lengths are compared (doc/design.md, conventions). The core never reads
files: ``WinchConfig.from_mapping`` takes the plain mapping a YAML loader or ROS parameters
give (see ``cable_vernier.config_file``).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from fractions import Fraction
import math
from typing import Any, Mapping, Sequence

from cable_vernier.core.errors import ConfigError
from cable_vernier.core.sequences import parse_sequence, window_repeats

DEFAULT_PALETTE: tuple[tuple[int, str, tuple[int, int, int]], ...] = (
    (1, 'red', (200, 40, 40)),
    (2, 'green', (40, 180, 60)),
    (3, 'blue', (40, 60, 200)),
    (4, 'yellow', (210, 200, 40)),
)


def exact(value: Any, key: str) -> Fraction:
    """A length as an exact rational: 2.4 -> 12/5, not the nearest binary float."""
    if isinstance(value, bool) or value is None:
        raise ConfigError(key, f'must be a number (got {value!r})')
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ConfigError(key, f'must be finite (got {value!r})')
        return Fraction(repr(value))
    if isinstance(value, str):
        try:
            result = Fraction(value.strip())
        except (ValueError, ZeroDivisionError):
            raise ConfigError(key, f'must be a number (got {value!r})') from None
        return result
    raise ConfigError(key, f'must be a number (got {value!r})')


def positive(value: Any, key: str) -> Fraction:
    result = exact(value, key)
    if result <= 0:
        raise ConfigError(key, f'must be positive (got {value!r})')
    return result


def positive_float(value: Any, key: str) -> float:
    return float(positive(value, key))


def positive_int(value: Any, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ConfigError(key, f'must be a positive integer (got {value!r})')
    return value


@dataclass(frozen=True)
class Colour:
    """One colour of the palette: the id used in the mark sequence and the nominal RGB."""

    id: int
    name: str
    rgb: tuple[int, int, int]


@dataclass(frozen=True)
class DrumConfig:
    """The winch drum: encoder and the cable coiled on it in layers (every length in m).

    ``radius`` is the axis of the first layer of cable (``drum.first_layer_radius``, or
    ``drum.bare_radius + drum.cable_diameter / 2`` from the drum surface); layer i lies at
    ``radius + i * layer_pitch`` and holds ``turns_per_layer`` turns (any real number).
    """

    radius: float = 0.1               # m, axis of the first layer of cable
    counts_per_rev: int = 4096        # encoder counts per drum revolution
    cable_diameter: float = 0.004     # m
    width: float = 0.2                # m, axial width available for the cable
    layer_pitch: float = 0.004        # m, radius added by each layer (d; 0.87 d when nested)
    turns_per_layer: float = 50.0     # turns in one layer (width / d on a plain drum)
    crossover: float = 0.25           # turns over which the cable climbs to the next layer


# A layer cannot sit closer to the one below than in hexagonal packing (sqrt(3)/2 d, less a
# tolerance for a slightly flattened cable), and a tight winding adds no more than about d.
PITCH_MIN = 0.85
PITCH_MAX = 1.2


def drum_from_mapping(drum_d: Mapping[str, Any]) -> DrumConfig:
    """The ``drum:`` section, its radius convention named by the key (module doc of
    DrumConfig); ConfigError on an ambiguous or impossible drum."""
    check_keys(drum_d, 'drum', {'first_layer_radius', 'bare_radius', 'radius',
                                'counts_per_rev', 'cable_diameter', 'width', 'layer_pitch',
                                'turns_per_layer', 'crossover'})
    defaults = DrumConfig()
    if 'radius' in drum_d:
        raise ConfigError('drum.radius', 'ambiguous, name the convention: '
                          'drum.first_layer_radius (to the axis of the first layer of cable) '
                          'or drum.bare_radius with drum.cable_diameter (the drum surface; '
                          'the first axis is bare_radius + cable_diameter / 2)')
    diameter = positive_float(drum_d.get('cable_diameter', defaults.cable_diameter),
                              'drum.cable_diameter')
    width = positive_float(drum_d.get('width', defaults.width), 'drum.width')
    if diameter > width:
        raise ConfigError('drum.cable_diameter', 'must not exceed drum.width')
    given = [k for k in ('first_layer_radius', 'bare_radius') if drum_d.get(k) is not None]
    if len(given) == 2:
        raise ConfigError('drum.bare_radius', 'give drum.first_layer_radius or '
                          'drum.bare_radius, not both')
    if drum_d and not given:
        raise ConfigError('drum.first_layer_radius', 'missing: give drum.first_layer_radius '
                          '(to the axis of the first layer) or drum.bare_radius with '
                          'drum.cable_diameter (the drum surface)')
    if given == ['bare_radius']:
        if drum_d.get('cable_diameter') is None:
            raise ConfigError('drum.cable_diameter', 'required with drum.bare_radius (the '
                              'first axis is bare_radius + cable_diameter / 2)')
        radius = positive_float(drum_d['bare_radius'], 'drum.bare_radius') + 0.5 * diameter
    elif given:
        radius = positive_float(drum_d['first_layer_radius'], 'drum.first_layer_radius')
        if radius < 0.5 * diameter:
            raise ConfigError('drum.first_layer_radius', f'{radius} m is less than half the '
                              f'cable diameter ({diameter} m): no drum inside')
    else:
        radius = defaults.radius
    pitch = positive_float(drum_d.get('layer_pitch', diameter), 'drum.layer_pitch')
    if not PITCH_MIN * diameter <= pitch <= PITCH_MAX * diameter:
        raise ConfigError('drum.layer_pitch', f'{pitch} m per layer is impossible for a '
                          f'{diameter} m cable (nested layers add sqrt(3)/2 d = '
                          f'{0.866 * diameter:.5f} m, plain ones d; allowed '
                          f'{PITCH_MIN} d .. {PITCH_MAX} d)')
    turns = positive_float(drum_d.get('turns_per_layer', width / diameter),
                           'drum.turns_per_layer')
    if not 1.0 <= turns <= width / diameter + 1.0:
        raise ConfigError('drum.turns_per_layer', f'{turns} turns of a {diameter} m cable do '
                          f'not fit in drum.width {width} m (at most {width / diameter:g}, '
                          'at least 1)')
    crossover = exact(drum_d.get('crossover', defaults.crossover), 'drum.crossover')
    if not 0 <= crossover <= 1:
        raise ConfigError('drum.crossover', f'must be 0 .. 1 turn (got {float(crossover)})')
    return DrumConfig(
        radius=radius, crossover=float(crossover),
        counts_per_rev=positive_int(drum_d.get('counts_per_rev', defaults.counts_per_rev),
                                    'drum.counts_per_rev'),
        cable_diameter=diameter, width=width, layer_pitch=pitch, turns_per_layer=turns)


@dataclass(frozen=True)
class MastConfig:
    height: Fraction                  # h, m
    sensor_spacing: Fraction          # dm, m
    sensors: int                      # kmax


@dataclass(frozen=True)
class CableConfig:
    mark_spacing: Fraction            # dc, m
    sequence: tuple[int, ...]         # colour id of marks 1..K (mark K nearest the platform)
    window: int                       # n: colours a sensor must see to identify a mark
    dead_length: Fraction             # b, m, from mark K to the attachment point B
    mark_width: float = 0.02          # m

    @property
    def marks(self) -> int:
        return len(self.sequence)


@dataclass(frozen=True)
class WinchConfig:
    """Everything the core needs about one winch."""

    name: str
    mast: MastConfig
    cable: CableConfig
    drum: DrumConfig
    palette: tuple[Colour, ...] = field(default_factory=tuple)

    @property
    def rho_offset(self) -> Fraction:
        """Eq. (3) minus eq. (4): zero for the paper's choice b = h - dm."""
        return self.cable.dead_length - self.mast.height + self.mast.sensor_spacing

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], name: str = 'winch') -> 'WinchConfig':
        """Validate a mapping shaped like config/paper29.yaml; raise ConfigError naming the key."""
        if not isinstance(data, Mapping):
            raise ConfigError('<root>', 'must be a mapping of sections')
        known = {'name', 'mast', 'cable', 'drum', 'palette'}
        for key in data:
            if key not in known:
                raise ConfigError(str(key), f'unknown key (expected one of {sorted(known)})')
        mast_d = section(data, 'mast')
        cable_d = section(data, 'cable')
        drum_d = section(data, 'drum', required=False)
        check_keys(mast_d, 'mast', {'height', 'sensor_spacing', 'sensors'})
        check_keys(cable_d, 'cable', {'mark_spacing', 'sequence', 'window', 'dead_length',
                                      'mark_width'})

        height = positive(require(mast_d, 'mast', 'height'), 'mast.height')
        dm = positive(require(mast_d, 'mast', 'sensor_spacing'), 'mast.sensor_spacing')
        if dm > height:
            raise ConfigError('mast.sensor_spacing',
                              f'must not exceed mast.height ({float(dm)} > {float(height)})')
        max_sensors = int(height // dm)
        sensors_raw = mast_d.get('sensors')
        sensors = (max_sensors if sensors_raw is None
                   else positive_int(sensors_raw, 'mast.sensors'))
        if sensors > max_sensors:
            raise ConfigError('mast.sensors', f'{sensors} sensors every {float(dm)} m do not '
                              f'fit in a {float(height)} m mast (at most {max_sensors})')

        palette = parse_palette(data.get('palette'))
        dc = positive(require(cable_d, 'cable', 'mark_spacing'), 'cable.mark_spacing')
        try:
            sequence = parse_sequence(require(cable_d, 'cable', 'sequence'))
        except ValueError as exc:
            raise ConfigError('cable.sequence', str(exc)) from None
        window = positive_int(cable_d.get('window', 3), 'cable.window')
        check_sequence(sequence, window, palette)
        dead_raw = cable_d.get('dead_length')
        dead = height - dm if dead_raw is None else exact(dead_raw, 'cable.dead_length')
        if dead < 0:
            raise ConfigError('cable.dead_length', f'must not be negative (got {dead_raw!r})')
        mark_width = positive_float(cable_d.get('mark_width', 0.02), 'cable.mark_width')
        if mark_width >= dc:
            raise ConfigError('cable.mark_width', 'must be smaller than cable.mark_spacing')

        drum = drum_from_mapping(drum_d)
        raw_name = data.get('name', name)
        if not isinstance(raw_name, str) or not raw_name:
            raise ConfigError('name', f'must be a non-empty string (got {raw_name!r})')
        return cls(name=raw_name,
                   mast=MastConfig(height=height, sensor_spacing=dm, sensors=sensors),
                   cable=CableConfig(mark_spacing=dc, sequence=sequence, window=window,
                                     dead_length=dead, mark_width=mark_width),
                   drum=drum, palette=palette)

    @classmethod
    def from_geometry(cls, marks: int | Sequence[int], dc: Any, dm: Any, height: Any = None,
                      sensors: int | None = None, window: int = 3,
                      name: str = 'winch') -> 'WinchConfig':
        """A configuration from the design parameters alone (design tools, tests).

        ``marks`` is a mark count (colours then all 1, no window check) or a sequence. With
        ``sensors`` and no ``height``, the mast is taken as exactly ``sensors * dm`` high.
        """
        dm_x = positive(dm, 'dm')
        if height is None:
            if sensors is None:
                raise ConfigError('height', 'give the mast height or the sensor count')
            height_x = positive_int(sensors, 'sensors') * dm_x
        else:
            height_x = positive(height, 'height')
        if isinstance(marks, int):
            sequence: tuple[int, ...] = (1,) * positive_int(marks, 'marks')
            window = len(sequence)
        else:
            sequence = parse_sequence(marks)
        return cls.from_mapping({
            'name': name,
            'mast': {'height': height_x, 'sensor_spacing': dm_x, 'sensors': sensors},
            'cable': {'mark_spacing': dc, 'sequence': list(sequence), 'window': window,
                      'mark_width': min(0.02, float(exact(dc, 'dc')) / 4)},
        })

    def with_sequence(self, sequence: Sequence[int] | str,
                      window: int | None = None) -> 'WinchConfig':
        """The same winch with another mark sequence (same palette, checked like a file)."""
        try:
            parsed = parse_sequence(sequence)
        except ValueError as exc:
            raise ConfigError('cable.sequence', str(exc)) from None
        window = self.cable.window if window is None else positive_int(window, 'cable.window')
        check_sequence(parsed, window, self.palette)
        return replace(self, cable=replace(self.cable, sequence=parsed, window=window))

    def colour(self, colour_id: int) -> Colour:
        for c in self.palette:
            if c.id == colour_id:
                return c
        raise KeyError(colour_id)


def check_sequence(sequence: tuple[int, ...], window: int, palette: Sequence[Colour]) -> None:
    """Colour ids known to the palette, and every window of ``window`` colours unique."""
    ids = {c.id for c in palette}
    unknown = sorted(set(sequence) - ids)
    if unknown:
        raise ConfigError('cable.sequence', f'colour ids {unknown} are not in the palette '
                          f'(palette ids {sorted(ids)})')
    if window > len(sequence):
        raise ConfigError('cable.window', f'{window} exceeds the {len(sequence)} marks')
    repeats = window_repeats(sequence, window)
    if repeats:
        first = repeats[0]
        raise ConfigError('cable.sequence', f'window {first.window} appears at marks '
                          f'{list(first.positions)}: every window of {window} colours must '
                          'be unique')


def section(data: Mapping[str, Any], key: str, required: bool = True) -> Mapping[str, Any]:
    value = data.get(key)
    if value is None:
        if required:
            raise ConfigError(key, 'missing section')
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(key, 'must be a mapping')
    return value


def check_keys(data: Mapping[str, Any], prefix: str, known: set[str]) -> None:
    for key in data:
        if key not in known:
            raise ConfigError(f'{prefix}.{key}', f'unknown key (expected one of {sorted(known)})')


def require(data: Mapping[str, Any], prefix: str, key: str) -> Any:
    if data.get(key) is None:
        raise ConfigError(f'{prefix}.{key}', 'missing')
    return data[key]


def parse_palette(raw: Any) -> tuple[Colour, ...]:
    if raw is None:
        return tuple(Colour(i, n, rgb) for i, n, rgb in DEFAULT_PALETTE)
    if not isinstance(raw, Sequence) or isinstance(raw, str) or not raw:
        raise ConfigError('palette', 'must be a non-empty list of {id, name, rgb}')
    colours = []
    for index, entry in enumerate(raw):
        key = f'palette[{index}]'
        if not isinstance(entry, Mapping):
            raise ConfigError(key, 'must be a mapping with id, name and rgb')
        check_keys(entry, key, {'id', 'name', 'rgb'})
        colour_id = positive_int(entry.get('id'), f'{key}.id')
        if colour_id > 254:
            raise ConfigError(f'{key}.id', 'must be at most 254 (0 means no mark)')
        name = entry.get('name', f'colour{colour_id}')
        if not isinstance(name, str):
            raise ConfigError(f'{key}.name', 'must be a string')
        rgb = entry.get('rgb')
        if (not isinstance(rgb, Sequence) or isinstance(rgb, str) or len(rgb) != 3
                or not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 255
                           for v in rgb)):
            raise ConfigError(f'{key}.rgb', f'must be three integers 0..255 (got {rgb!r})')
        colours.append(Colour(colour_id, name, (rgb[0], rgb[1], rgb[2])))
    ids = [c.id for c in colours]
    if len(set(ids)) != len(ids):
        raise ConfigError('palette', f'duplicate colour ids in {ids}')
    return tuple(colours)
