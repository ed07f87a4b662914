"""CAN frames of the winch devices, described by a DBC file and decoded with cantools.

Which message and signal of the DBC plays each role (ROLES below) is said by a mapping file
(YAML, ``config/cable_vernier_mapping.yaml`` for the shipped DBC, or the integrator's own for a
vendor DBC, whose names then stay the vendor's). Inside the codec every message and signal
goes by its role's logical name (the shipped DBC's names, listed below); IDs, DLCs, bit
positions, byte order, scale and offset are the DBC's. Every message ID in the DBC is the
base ID of winch 0: winch ``w`` (0..15) uses ``base + w``, so one bus carries up to 16
winches and every device keeps a unique ID (two devices must never send the same ID on a CAN
bus).

    EncoderPosition        Counts (wrapping device counter), [Sequence], [Velocity] (rad/s)
    ColourReading          Sensor, Cycle, [Mode] (0 rgb, 1 class), [SensorFault], Red,
                           Green, Blue and/or ClassId
    [DriveVelocityCommand] Velocity (rad/s, sent by the bridge)
    [EncoderHeartbeat, ColourHeartbeat, DriveHeartbeat]   State, [Error], [PeriodMs]

(In brackets: roles a mapping may leave out; a device whose heartbeat is expected needs its
heartbeat's State.)

A frame is dropped, with its reason counted, when its ID is unknown, its length differs from
the DBC's, or a signal lies outside the DBC's [minimum, maximum]; nothing is ever guessed.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
import math
import os
import sys
from typing import Any, Union

import cantools
from cantools.database.can import Message as DbcMessage
import yaml

from cable_vernier.core.errors import ConfigError

WINCH_ID_SPAN = 16            # winch ids 0..15 are added to each base ID
DEVICES = ('encoder', 'colour', 'drive')
HEARTBEAT_MESSAGES = {'encoder': 'EncoderHeartbeat', 'colour': 'ColourHeartbeat',
                      'drive': 'DriveHeartbeat'}
# role of the mapping file -> (logical message, logical signal)
ROLES = {
    'encoder_counts': ('EncoderPosition', 'Counts'),
    'encoder_sequence': ('EncoderPosition', 'Sequence'),
    'encoder_velocity': ('EncoderPosition', 'Velocity'),
    'colour_sensor': ('ColourReading', 'Sensor'),
    'colour_cycle': ('ColourReading', 'Cycle'),
    'colour_mode': ('ColourReading', 'Mode'),
    'colour_fault': ('ColourReading', 'SensorFault'),
    'colour_red': ('ColourReading', 'Red'),
    'colour_green': ('ColourReading', 'Green'),
    'colour_blue': ('ColourReading', 'Blue'),
    'colour_class_id': ('ColourReading', 'ClassId'),
    'drive_velocity': ('DriveVelocityCommand', 'Velocity'),
    **{f'{device}_heartbeat_{key}': (message, signal)
       for device, message in HEARTBEAT_MESSAGES.items()
       for key, signal in (('state', 'State'), ('error', 'Error'), ('period_ms', 'PeriodMs'))},
}
REQUIRED_ROLES = ('encoder_counts', 'colour_sensor', 'colour_cycle')
NMT_STATES = {0: 'boot', 4: 'stopped', 5: 'operational', 127: 'pre_operational'}
DEVICE_ERRORS = {0: 'none', 1: 'sensor_fault', 2: 'overtemperature', 3: 'overcurrent',
                 4: 'communication', 255: 'other'}
OPERATIONAL = 5


def default_dbc_path(name: str = 'cable_vernier.dbc') -> str:
    """A shipped file of config/ (the DBC by default): config/ of a checkout, or
    share/cable_vernier/config when installed."""
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.path.join(here, '..', '..', 'config', name),
                  # a plain pip install puts setup.py's data_files under the prefix
                  os.path.join(sys.prefix, 'share', 'cable_vernier', 'config', name)]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(os.path.join(get_package_share_directory('cable_vernier'),
                                       'config', name))
    except Exception:  # not on a ROS install, or the package is not installed there
        pass
    for path in candidates:
        if os.path.isfile(path):
            return os.path.normpath(path)
    raise ConfigError('dbc', f'{name} not found in config/ (give a path)')


def load_mapping(path: str | None) -> tuple[str, dict[str, tuple[str, str, bool]], str]:
    """(DBC path named by the file, role -> (DBC message, DBC signal, if_present), the file's
    path). ``if_present: true`` on a role: skipped when the DBC lacks that signal."""
    path = path or default_dbc_path('cable_vernier_mapping.yaml')
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f)
    except FileNotFoundError:
        raise ConfigError('dbc_mapping', f'no such file: {path}') from None
    except yaml.YAMLError as exc:
        raise ConfigError('dbc_mapping', f'{path}: not YAML: {exc}') from None
    if not isinstance(data, dict) or not isinstance(data.get('roles'), dict):
        raise ConfigError('dbc_mapping', f'{path}: needs a "roles" mapping (role: {{message: '
                          '..., signal: ...}})')
    roles = {}
    for role, entry in data['roles'].items():
        if role not in ROLES:
            raise ConfigError('dbc_mapping', f'{path}: unknown role {role!r} (known: '
                              f'{", ".join(ROLES)})')
        if not isinstance(entry, dict) or not {'message', 'signal'} <= set(entry) or \
                set(entry) - {'message', 'signal', 'if_present'}:
            raise ConfigError('dbc_mapping', f'{path}: role {role} needs message and signal '
                              f'(and optionally if_present) (got {entry!r})')
        roles[role] = (str(entry['message']), str(entry['signal']),
                       bool(entry.get('if_present', False)))
    for role in REQUIRED_ROLES:
        if role not in roles:
            raise ConfigError('dbc_mapping', f'{path}: role {role} missing (required: '
                              f'{", ".join(REQUIRED_ROLES)})')
    rgb = [r in roles for r in ('colour_red', 'colour_green', 'colour_blue')]
    if any(rgb) and not all(rgb):
        raise ConfigError('dbc_mapping', f'{path}: roles colour_red, colour_green and '
                          'colour_blue go together')
    if not all(rgb) and 'colour_class_id' not in roles:
        raise ConfigError('dbc_mapping', f'{path}: role colour_class_id missing (or the three '
                          'colour_red/green/blue): the colour reading has no value')
    for device, message in HEARTBEAT_MESSAGES.items():
        if any(r.startswith(f'{device}_heartbeat_') for r in roles) and \
                f'{device}_heartbeat_state' not in roles:
            raise ConfigError('dbc_mapping', f'{path}: role {device}_heartbeat_state missing')
    dbc = str(data.get('dbc', ''))
    if dbc and not os.path.isabs(dbc):
        dbc = os.path.join(os.path.dirname(os.path.abspath(path)), dbc)
    return dbc, roles, path


@dataclass(frozen=True)
class EncoderFrame:
    winch: int
    counts: int               # raw counter value, wrapped by the device
    sequence: int | None      # None: the DBC has no frame counter
    velocity: float | None = None   # rad/s, when the DBC has the signal


@dataclass(frozen=True)
class ColourFrame:
    winch: int
    sensor: int               # 1-based, 1 = lowest
    cycle: int
    mode: str                 # 'rgb' or 'class'
    fault: bool
    rgb: tuple[int, int, int]
    class_id: int


@dataclass(frozen=True)
class HeartbeatFrame:
    winch: int
    device: str               # 'encoder', 'colour' or 'drive'
    state: int                # NMT-like state, 5 = operational
    error: int                # 0 = none
    period: float             # announced heartbeat period, s

    @property
    def state_name(self) -> str:
        return NMT_STATES.get(self.state, f'state_{self.state}')

    @property
    def error_name(self) -> str:
        return DEVICE_ERRORS.get(self.error, f'error_{self.error}')


@dataclass(frozen=True)
class CommandFrame:
    winch: int
    velocity: float           # rad/s


@dataclass(frozen=True)
class Dropped:
    """A frame that was not used, and why (a key of CanCodec.counters)."""

    reason: str
    arbitration_id: int
    detail: str = ''


Decoded = Union[EncoderFrame, ColourFrame, HeartbeatFrame, CommandFrame, Dropped]


class CanCodec:
    """Encode and decode the winch frames of one DBC; counts every dropped frame by reason."""

    def __init__(self, dbc: str | None = None, mapping: str | None = None) -> None:
        mapped_dbc, roles, self.mapping_path = load_mapping(mapping)
        self.path = dbc or mapped_dbc or default_dbc_path()
        try:
            self.database = cantools.database.load_file(self.path, strict=True)
        except FileNotFoundError:
            raise ConfigError('dbc', f'no such file: {self.path}') from None
        except Exception as exc:  # cantools raises several parse error types
            raise ConfigError('dbc', f'{self.path}: cannot parse: {exc}') from None
        # logical message -> the DBC's message; per logical message, signal names both ways
        self.messages: dict[str, DbcMessage] = {}
        self.to_dbc: dict[str, dict[str, str]] = {}
        self.to_logical: dict[str, dict[str, str]] = {}
        where = f'(mapping {self.mapping_path})'
        for role, (dbc_message, dbc_signal, if_present) in roles.items():
            name, signal = ROLES[role]
            try:
                message = self.database.get_message_by_name(dbc_message)
                if if_present and dbc_signal not in {s.name for s in message.signals}:
                    continue
            except KeyError:
                if if_present:
                    continue
                raise ConfigError('dbc', f'{self.path}: message {dbc_message} missing (role '
                                  f'{role} {where})') from None
            if self.messages.setdefault(name, message) is not message:
                raise ConfigError('dbc_mapping', f'{self.mapping_path}: role {role} is in '
                                  f'{dbc_message}, but the other roles of {name} are in '
                                  f'{self.messages[name].name}')
            if dbc_signal not in {s.name for s in message.signals}:
                raise ConfigError('dbc', f'{self.path}: {dbc_message} has no signal '
                                  f'{dbc_signal} (role {role} {where})')
            if message.is_multiplexed():
                raise ConfigError('dbc', f'{self.path}: {dbc_message} must not be multiplexed')
            self.to_dbc.setdefault(name, {})[signal] = dbc_signal
            self.to_logical.setdefault(name, {})[dbc_signal] = signal
        self.dbc_names = {m.name for m in self.messages.values()}
        # messages whose every signal is mapped to itself need no renaming (the hot path)
        self.renamed = {name for name, message in self.messages.items()
                        if any(self.to_logical[name].get(s.name) != s.name
                               for s in message.signals)}
        # (extended, arbitration id) -> (message name, winch id); IDs must not overlap
        self.by_id: dict[tuple[bool, int], tuple[str, int]] = {}
        for name, message in self.messages.items():
            for winch in range(WINCH_ID_SPAN):
                key = (message.is_extended_frame, message.frame_id + winch)
                if key in self.by_id:
                    other = self.by_id[key][0]
                    raise ConfigError('dbc', f'{self.path}: IDs of {name} and {other} overlap '
                                      f'(each message needs {WINCH_ID_SPAN} free IDs from its '
                                      'base, one per winch)')
                self.by_id[key] = (name, winch)
        counts = self.signal('EncoderPosition', 'Counts')
        if counts.is_signed or counts.scale != 1 or counts.offset != 0:
            raise ConfigError('dbc', f'{self.path}: EncoderPosition.Counts must be an unsigned '
                              'integer counter (scale 1, offset 0)')
        self.counter_modulus = 1 << counts.length
        self.encoder_velocity: tuple[float, float] | None = None
        if 'Velocity' in self.to_dbc['EncoderPosition']:
            self.encoder_velocity = (self.signal_min('EncoderPosition', 'Velocity'),
                                     self.signal_max('EncoderPosition', 'Velocity'))
        self.sequence_modulus = 1 << (self.signal('EncoderPosition', 'Sequence').length
                                      if 'Sequence' in self.to_dbc['EncoderPosition'] else 8)
        self.cycle_modulus = 1 << self.signal('ColourReading', 'Cycle').length
        self.max_sensor_index = int(self.signal_max('ColourReading', 'Sensor'))
        # (logical signal, minimum, maximum) of each message's mapped signals, precomputed
        self.limits: dict[str, list[tuple[str, float, float]]] = {
            name: [(self.to_logical[name][s.name], -math.inf if s.minimum is None else s.minimum,
                    math.inf if s.maximum is None else s.maximum)
                   for s in message.signals if s.name in self.to_logical[name]
                   and (s.minimum is not None or s.maximum is not None)]
            for name, message in self.messages.items()}
        # what encoding puts into a DBC signal no role maps (0, or its minimum above 0)
        self.fill: dict[str, dict[str, float]] = {
            name: {s.name: 0 if s.minimum is None or s.minimum <= 0 <= (
                math.inf if s.maximum is None else s.maximum) else s.minimum
                for s in message.signals if s.name not in self.to_logical[name]}
            for name, message in self.messages.items()}
        self.counters: Counter[str] = Counter()
        self.decoded = 0

    def signal(self, message: str, signal: str) -> Any:
        """The DBC signal of a logical (message, signal)."""
        return self.messages[message].get_signal_by_name(self.to_dbc[message][signal])

    def has(self, message: str) -> bool:
        return message in self.messages

    def role_missing(self, message: str) -> ConfigError:
        roles = [r for r, (m, _) in ROLES.items() if m == message]
        return ConfigError('dbc_mapping', f'{self.mapping_path}: no role of {message} mapped '
                           f'({", ".join(roles)})')

    def signal_max(self, message: str, signal: str) -> float:
        s = self.signal(message, signal)
        if s.maximum is not None:
            return float(s.maximum)
        raw_max = (1 << (s.length - 1)) - 1 if s.is_signed else (1 << s.length) - 1
        return raw_max * s.scale + s.offset

    def signal_min(self, message: str, signal: str) -> float:
        s = self.signal(message, signal)
        if s.minimum is not None:
            return float(s.minimum)
        raw_min = -(1 << (s.length - 1)) if s.is_signed else 0
        return raw_min * s.scale + s.offset

    def arbitration_id(self, name: str, winch: int) -> int:
        if not 0 <= winch < WINCH_ID_SPAN:
            raise ConfigError('winch_id', f'must be in 0..{WINCH_ID_SPAN - 1} (got {winch})')
        if name not in self.messages:
            raise self.role_missing(name)
        return self.messages[name].frame_id + winch

    def is_extended(self, name: str) -> bool:
        if name not in self.messages:
            raise self.role_missing(name)
        return self.messages[name].is_extended_frame

    # decoding ---------------------------------------------------------------------------

    def drop(self, reason: str, arbitration_id: int, detail: str = '') -> Dropped:
        self.counters[reason] += 1
        return Dropped(reason, arbitration_id, detail)

    def decode(self, arbitration_id: int, data: bytes, is_extended: bool = False,
               is_remote: bool = False) -> Decoded:
        """One received frame → a typed frame, or Dropped(reason) (counted)."""
        found = self.by_id.get((bool(is_extended), arbitration_id))
        if found is None:
            return self.drop('unknown_id', arbitration_id)
        name, winch = found
        message = self.messages[name]
        if is_remote:
            return self.drop('remote_frame', arbitration_id, name)
        if len(data) != message.length:
            return self.drop('wrong_length', arbitration_id,
                             f'{name}: {len(data)} bytes instead of {message.length}')
        try:
            raw = message.decode(bytes(data), decode_choices=False, scaling=True)
        except Exception as exc:  # cantools DecodeError, or anything a broken DBC causes
            return self.drop('undecodable', arbitration_id, f'{name}: {exc}')
        if name in self.renamed:
            names = self.to_logical[name]
            values = {names[k]: v for k, v in raw.items() if k in names}
        else:
            values = raw
        for signal, low, high in self.limits[name]:
            value = values[signal]
            if value < low or value > high:
                return self.drop('out_of_range', arbitration_id,
                                 f'{name}.{signal} = {value} outside [{low}, {high}]')
        self.decoded += 1
        return self.typed(name, winch, values)

    def typed(self, name: str, winch: int, v: dict[str, Any]) -> Decoded:
        if name == 'EncoderPosition':
            velocity = v.get('Velocity')
            sequence = v.get('Sequence')
            return EncoderFrame(winch, int(v['Counts']),
                                None if sequence is None else int(sequence),
                                None if velocity is None else float(velocity))
        if name == 'ColourReading':
            # without a Mode role the board has one mode: rgb when it sends RGB
            mode = v.get('Mode', 0 if 'Red' in v else 1)
            return ColourFrame(winch, int(v['Sensor']), int(v['Cycle']),
                               'class' if int(mode) else 'rgb', bool(v.get('SensorFault', 0)),
                               (int(v.get('Red', 0)), int(v.get('Green', 0)),
                                int(v.get('Blue', 0))), int(v.get('ClassId', 0)))
        if name == 'DriveVelocityCommand':
            return CommandFrame(winch, float(v['Velocity']))
        device = next(d for d, m in HEARTBEAT_MESSAGES.items() if m == name)
        return HeartbeatFrame(winch, device, int(v['State']), int(v.get('Error', 0)),
                              float(v.get('PeriodMs', 0.0)) / 1000.0)

    # encoding ---------------------------------------------------------------------------

    def encode(self, name: str, winch: int, values: dict[str, Any],
               strict: bool = True) -> tuple[int, bytes]:
        """(arbitration id, payload); raises cantools' EncodeError when a value is out of range
        (``strict=False``: the caller has already made sure every value is in range)."""
        arbitration_id = self.arbitration_id(name, winch)
        names = self.to_dbc[name]
        dbc_values = dict(self.fill[name])
        dbc_values.update((names[k], v) for k, v in values.items() if k in names)
        return arbitration_id, bytes(self.messages[name].encode(dbc_values, strict=strict))

    def check(self, name: str, values: dict[str, Any]) -> None:
        """ValueError when a value lies outside its signal's DBC range (cheap, no encoding)."""
        for signal, low, high in self.limits[name]:
            if signal in values and not low <= values[signal] <= high:
                raise ValueError(f'{name}.{signal} = {values[signal]} outside [{low}, {high}]')

    def encode_encoder(self, winch: int, counts: int, sequence: int,
                       velocity: float = 0.0) -> tuple[int, bytes]:
        """The counter is wrapped here; the velocity (rad/s) is saturated to the signal's range
        (it is only informative) and left out when the DBC has no Velocity signal."""
        values: dict[str, Any] = {'Counts': counts % self.counter_modulus,
                                  'Sequence': sequence % self.sequence_modulus}
        if self.encoder_velocity is not None:
            low, high = self.encoder_velocity
            values['Velocity'] = min(high, max(low, velocity)) if math.isfinite(velocity) else 0.0
        # every value is wrapped or saturated above: skip cantools' range check (hot path)
        return self.encode('EncoderPosition', winch, values, strict=False)

    def encode_colour(self, winch: int, sensor: int, cycle: int, rgb: tuple[int, int, int] = (
            0, 0, 0), class_id: int | None = None, fault: bool = False) -> tuple[int, bytes]:
        """RGB reading, or class id mode when class_id is given; ValueError when out of range."""
        if class_id is None and 'Red' not in self.to_dbc['ColourReading']:
            raise ValueError(f'{self.mapping_path}: this colour board sends class ids only')
        if class_id is not None and 'ClassId' not in self.to_dbc['ColourReading']:
            raise ValueError(f'{self.mapping_path}: this colour board sends RGB only')
        values = {'Sensor': sensor, 'Cycle': cycle % self.cycle_modulus,
                  'Mode': 0 if class_id is None else 1, 'SensorFault': int(bool(fault)),
                  'Red': int(rgb[0]), 'Green': int(rgb[1]), 'Blue': int(rgb[2]),
                  'ClassId': 0 if class_id is None else int(class_id)}
        self.check('ColourReading', values)
        return self.encode('ColourReading', winch, values, strict=False)

    def encode_heartbeat(self, winch: int, device: str, period: float,
                         state: int = OPERATIONAL, error: int = 0) -> tuple[int, bytes]:
        return self.encode(HEARTBEAT_MESSAGES[device], winch, {
            'State': state, 'Error': error, 'PeriodMs': int(round(period * 1000.0))})

    def encode_command(self, winch: int, velocity: float) -> tuple[int, bytes]:
        return self.encode('DriveVelocityCommand', winch, {'Velocity': velocity})

    def command_limit(self) -> float:
        """Largest |velocity| the command frame can carry, rad/s (0: no command role)."""
        if 'DriveVelocityCommand' not in self.messages:
            return 0.0
        return min(abs(self.signal_min('DriveVelocityCommand', 'Velocity')),
                   self.signal_max('DriveVelocityCommand', 'Velocity'))


class CounterUnwrapper:
    """Unwraps a device counter that wraps modulo ``modulus`` into an unbounded integer.

    Successive samples must differ by less than half the modulus (the usual assumption: at
    4096 counts per revolution a 32-bit counter allows half a million revolutions between
    two frames, a 16-bit one 8).
    """

    def __init__(self, modulus: int) -> None:
        self.modulus = modulus
        self.last: int | None = None
        self.total = 0
        self.wraps = 0

    def reset(self) -> None:
        self.last = None
        self.total = 0

    def update(self, raw: int) -> int:
        if self.last is None:
            # Start at the raw value, taken as signed so a counter just below its wrap
            # (a negative position in two's complement) starts near zero, not at 2^32.
            self.total = raw - self.modulus if raw >= self.modulus // 2 else raw
        else:
            delta = (raw - self.last) % self.modulus
            if delta >= self.modulus // 2:
                delta -= self.modulus
            if (self.last + delta) % self.modulus != self.last + delta:
                self.wraps += 1
            self.total += delta
        self.last = raw
        return self.total


class SequenceTracker:
    """Counts frames lost between successive values of a modulo frame counter."""

    def __init__(self, modulus: int) -> None:
        self.modulus = modulus
        self.last: int | None = None
        self.lost = 0

    def update(self, value: int) -> int:
        """Frames missing before this one (0 when in sequence or on the first frame)."""
        missing = 0
        if self.last is not None:
            missing = (value - self.last - 1) % self.modulus
            self.lost += missing
        self.last = value
        return missing
