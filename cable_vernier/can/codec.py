"""CAN frames of the winch devices, described by a DBC file and decoded with cantools.

The DBC (``config/cable_vernier.dbc`` by default, or the integrator's own) must define the
messages below by name, with these signal names; IDs, DLCs, bit positions, byte order,
scale and offset are free. Every message ID in the DBC is the base ID of winch 0: winch ``w``
(0..15) uses ``base + w``, so one bus carries up to 16 winches and every device keeps a
unique ID (two devices must never send the same ID on a CAN bus).

    EncoderPosition        Counts (wrapping device counter), Sequence, [Velocity] (rad/s,
                           optional)
    ColourReading          Sensor, Cycle, Mode (0 rgb, 1 class), SensorFault, Red, Green,
                           Blue, ClassId
    DriveVelocityCommand   Velocity (rad/s, sent by the bridge)
    EncoderHeartbeat, ColourHeartbeat, DriveHeartbeat   State, Error, PeriodMs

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

from cable_vernier.core.errors import ConfigError

WINCH_ID_SPAN = 16            # winch ids 0..15 are added to each base ID
DEVICES = ('encoder', 'colour', 'drive')
HEARTBEAT_MESSAGES = {'encoder': 'EncoderHeartbeat', 'colour': 'ColourHeartbeat',
                      'drive': 'DriveHeartbeat'}
REQUIRED_SIGNALS = {
    'EncoderPosition': ('Counts', 'Sequence'),
    'ColourReading': ('Sensor', 'Cycle', 'Mode', 'SensorFault', 'Red', 'Green', 'Blue',
                      'ClassId'),
    'DriveVelocityCommand': ('Velocity',),
    'EncoderHeartbeat': ('State', 'Error', 'PeriodMs'),
    'ColourHeartbeat': ('State', 'Error', 'PeriodMs'),
    'DriveHeartbeat': ('State', 'Error', 'PeriodMs'),
}
NMT_STATES = {0: 'boot', 4: 'stopped', 5: 'operational', 127: 'pre_operational'}
DEVICE_ERRORS = {0: 'none', 1: 'sensor_fault', 2: 'overtemperature', 3: 'overcurrent',
                 4: 'communication', 255: 'other'}
OPERATIONAL = 5


def default_dbc_path() -> str:
    """The shipped DBC: config/ of a checkout, or share/cable_vernier/config when installed."""
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.path.join(here, '..', '..', 'config', 'cable_vernier.dbc'),
                  # a plain pip install puts setup.py's data_files under the prefix
                  os.path.join(sys.prefix, 'share', 'cable_vernier', 'config',
                               'cable_vernier.dbc')]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(os.path.join(get_package_share_directory('cable_vernier'),
                                       'config', 'cable_vernier.dbc'))
    except Exception:  # not on a ROS install, or the package is not installed there
        pass
    for path in candidates:
        if os.path.isfile(path):
            return os.path.normpath(path)
    raise ConfigError('dbc', 'cable_vernier.dbc not found in config/ (give a DBC path)')


@dataclass(frozen=True)
class EncoderFrame:
    winch: int
    counts: int               # raw counter value, wrapped by the device
    sequence: int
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

    def __init__(self, dbc: str | None = None) -> None:
        self.path = dbc or default_dbc_path()
        try:
            self.database = cantools.database.load_file(self.path, strict=True)
        except FileNotFoundError:
            raise ConfigError('dbc', f'no such file: {self.path}') from None
        except Exception as exc:  # cantools raises several parse error types
            raise ConfigError('dbc', f'{self.path}: cannot parse: {exc}') from None
        self.messages: dict[str, DbcMessage] = {}
        for name, signals in REQUIRED_SIGNALS.items():
            try:
                message = self.database.get_message_by_name(name)
            except KeyError:
                raise ConfigError('dbc', f'{self.path}: message {name} missing') from None
            have = {s.name for s in message.signals}
            for signal in signals:
                if signal not in have:
                    raise ConfigError('dbc', f'{self.path}: {name} has no signal {signal}')
            if message.is_multiplexed():
                raise ConfigError('dbc', f'{self.path}: {name} must not be multiplexed')
            self.messages[name] = message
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
        counts = self.messages['EncoderPosition'].get_signal_by_name('Counts')
        if counts.is_signed or counts.scale != 1 or counts.offset != 0:
            raise ConfigError('dbc', f'{self.path}: EncoderPosition.Counts must be an unsigned '
                              'integer counter (scale 1, offset 0)')
        self.counter_modulus = 1 << counts.length
        self.encoder_velocity: tuple[float, float] | None = None
        if 'Velocity' in {s.name for s in self.messages['EncoderPosition'].signals}:
            self.encoder_velocity = (self.signal_min('EncoderPosition', 'Velocity'),
                                     self.signal_max('EncoderPosition', 'Velocity'))
        self.sequence_modulus = 1 << self.messages['EncoderPosition'].get_signal_by_name(
            'Sequence').length
        self.cycle_modulus = 1 << self.messages['ColourReading'].get_signal_by_name(
            'Cycle').length
        self.max_sensor_index = int(self.signal_max('ColourReading', 'Sensor'))
        # (signal, minimum, maximum) of each message, precomputed for the per-frame check
        self.limits: dict[str, list[tuple[str, float, float]]] = {
            name: [(s.name, -math.inf if s.minimum is None else s.minimum,
                    math.inf if s.maximum is None else s.maximum)
                   for s in message.signals if s.minimum is not None or s.maximum is not None]
            for name, message in self.messages.items()}
        self.counters: Counter[str] = Counter()
        self.decoded = 0

    def signal_max(self, message: str, signal: str) -> float:
        s = self.messages[message].get_signal_by_name(signal)
        if s.maximum is not None:
            return float(s.maximum)
        raw_max = (1 << (s.length - 1)) - 1 if s.is_signed else (1 << s.length) - 1
        return raw_max * s.scale + s.offset

    def signal_min(self, message: str, signal: str) -> float:
        s = self.messages[message].get_signal_by_name(signal)
        if s.minimum is not None:
            return float(s.minimum)
        raw_min = -(1 << (s.length - 1)) if s.is_signed else 0
        return raw_min * s.scale + s.offset

    def arbitration_id(self, name: str, winch: int) -> int:
        if not 0 <= winch < WINCH_ID_SPAN:
            raise ConfigError('winch_id', f'must be in 0..{WINCH_ID_SPAN - 1} (got {winch})')
        return self.messages[name].frame_id + winch

    def is_extended(self, name: str) -> bool:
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
            values = message.decode(bytes(data), decode_choices=False, scaling=True)
        except Exception as exc:  # cantools DecodeError, or anything a broken DBC causes
            return self.drop('undecodable', arbitration_id, f'{name}: {exc}')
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
            return EncoderFrame(winch, int(v['Counts']), int(v['Sequence']),
                                None if velocity is None else float(velocity))
        if name == 'ColourReading':
            return ColourFrame(winch, int(v['Sensor']), int(v['Cycle']),
                               'class' if int(v['Mode']) else 'rgb', bool(v['SensorFault']),
                               (int(v['Red']), int(v['Green']), int(v['Blue'])),
                               int(v['ClassId']))
        if name == 'DriveVelocityCommand':
            return CommandFrame(winch, float(v['Velocity']))
        device = next(d for d, m in HEARTBEAT_MESSAGES.items() if m == name)
        return HeartbeatFrame(winch, device, int(v['State']), int(v['Error']),
                              float(v['PeriodMs']) / 1000.0)

    # encoding ---------------------------------------------------------------------------

    def encode(self, name: str, winch: int, values: dict[str, Any],
               strict: bool = True) -> tuple[int, bytes]:
        """(arbitration id, payload); raises cantools' EncodeError when a value is out of range
        (``strict=False``: the caller has already made sure every value is in range)."""
        message = self.messages[name]
        return self.arbitration_id(name, winch), bytes(message.encode(values, strict=strict))

    def check(self, name: str, values: dict[str, Any]) -> None:
        """ValueError when a value lies outside its signal's DBC range (cheap, no encoding)."""
        for signal, low, high in self.limits[name]:
            if not low <= values[signal] <= high:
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
        """Largest |velocity| the command frame can carry, rad/s."""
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
