"""The CAN bridge's frame logic, without ROS: frames in, drum angles and colour readings out.

``bridge_node`` wraps this in an rclpy node; the benchmark and the tests drive it directly.
Per winch: the encoder counter is unwrapped and turned into a drum angle (rad, counts * 2pi /
counts_per_rev, like ros2_control's joint_state_broadcaster); the colour frames of one
acquisition cycle (one per sensor, same Cycle) are assembled into one reading of all the
sensors, published only when complete (a partial cycle is counted and dropped: a missing
sensor must not read as "no mark"). Heartbeats give each device's health.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
import math
import time
from typing import Callable, Union

import numpy as np

from cable_vernier.can.codec import (CanCodec, ColourFrame, CommandFrame, CounterUnwrapper,
                                     DEVICES, Dropped, EncoderFrame, HeartbeatFrame,
                                     OPERATIONAL, SequenceTracker, WINCH_ID_SPAN)
from cable_vernier.core.errors import ConfigError

# SocketCAN error frame classes (linux/can/error.h), in the error frame's arbitration id
CAN_ERR_TX_TIMEOUT = 0x001
CAN_ERR_CRTL = 0x004
CAN_ERR_BUSOFF = 0x040
CAN_ERR_BUSERROR = 0x080
CAN_ERR_RESTARTED = 0x100
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20


@dataclass(frozen=True)
class WinchSpec:
    """One winch served by the bridge."""

    name: str                          # namespace of its topics ('' = the node's own)
    winch_id: int                      # 0..15, added to every base ID of the DBC
    sensors: int                       # colour sensors on its mast
    counts_per_rev: int                # encoder counts per drum revolution
    devices: tuple[str, ...] = DEVICES  # devices whose heartbeat is expected

    def __post_init__(self) -> None:
        if not 0 <= self.winch_id < WINCH_ID_SPAN:
            raise ConfigError('winch_ids', f'{self.winch_id} not in 0..{WINCH_ID_SPAN - 1}')
        if self.sensors <= 0:
            raise ConfigError('sensors', f'must be positive (got {self.sensors})')
        if self.counts_per_rev <= 0:
            raise ConfigError('counts_per_rev', f'must be positive (got {self.counts_per_rev})')
        for device in self.devices:
            if device not in DEVICES:
                raise ConfigError('devices', f'unknown device {device!r} (known: {DEVICES})')


@dataclass(frozen=True)
class AngleOut:
    winch: str
    stamp: float
    angle: float                       # rad, unwrapped
    velocity: float                    # rad/s, the encoder's, or differentiated


@dataclass(frozen=True)
class ColoursOut:
    winch: str
    stamp: float                       # reception of the cycle's first frame
    readings: np.ndarray               # (sensors, 3) uint8 rgb or (sensors,) uint8 class ids
    encoding: str                      # 'rgb8' or 'mono8'


@dataclass(frozen=True)
class BusEvent:
    kind: str                          # 'bus_off', 'error_passive', 'bus_error', 'restarted', ...
    detail: str = ''


Output = Union[AngleOut, ColoursOut, BusEvent, None]


@dataclass
class DeviceHealth:
    """What the bridge knows of one device, from its heartbeats."""

    winch: str
    device: str
    arbitration_id: int
    default_period: float
    last_heartbeat: float | None = None   # monotonic time
    period: float | None = None           # announced by the device
    state: int | None = None
    state_name: str = ''
    error: int = 0
    error_name: str = 'none'
    heartbeats: int = 0
    timeouts: int = 0
    timed_out: bool = False

    def level_and_message(self, now: float, tolerance: float) -> tuple[int, str]:
        """(0 OK / 1 WARN / 2 ERROR, message) at monotonic time ``now``."""
        if self.last_heartbeat is None:
            return 2, 'no heartbeat received'
        silent = now - self.last_heartbeat
        limit = tolerance * (self.period or self.default_period)
        if silent > limit:
            return 2, f'silent for {silent:.2f} s (heartbeat period {self.period or 0:.3f} s)'
        if self.error:
            return 2, f'device error {self.error_name}'
        if self.state != OPERATIONAL:
            return 1, f'device state {self.state_name}'
        return 0, 'ok'


class ColourCycle:
    """Assembles one acquisition cycle of colour frames (one per sensor) of one winch."""

    def __init__(self, sensors: int, cycle_modulus: int) -> None:
        self.sensors = sensors
        self.cycle_modulus = cycle_modulus
        self.cycle: int | None = None
        self.mode = 'rgb'
        self.stamp = 0.0
        self.received = np.zeros(sensors, dtype=bool)
        self.rgb = np.zeros((sensors, 3), dtype=np.uint8)
        self.classes = np.zeros(sensors, dtype=np.uint8)
        self.last_complete: int | None = None
        self.faults = np.zeros(sensors, dtype=np.int64)

    def start(self, cycle: int, mode: str, stamp: float) -> None:
        self.cycle = cycle
        self.mode = mode
        self.stamp = stamp
        self.received[:] = False
        self.rgb[:] = 0
        self.classes[:] = 0

    def add(self, frame: ColourFrame, stamp: float, counters: Counter) -> ColoursOut | None:
        """Store one sensor's reading; the complete cycle once every sensor has reported."""
        index = frame.sensor - 1
        if not 0 <= index < self.sensors:
            counters['sensor_out_of_range'] += 1
            return None
        if frame.cycle == self.last_complete and self.cycle is None:
            counters['duplicate_sensor'] += 1
            return None
        if self.cycle != frame.cycle:
            if self.cycle is not None and self.received.any():
                counters['incomplete_cycle'] += 1
            self.start(frame.cycle, frame.mode, stamp)
        elif frame.mode != self.mode:
            counters['mode_mismatch'] += 1
            self.cycle = None
            return None
        if self.received[index]:
            counters['duplicate_sensor'] += 1
            return None
        self.received[index] = True
        if frame.fault:
            # a faulty sensor reads as "no mark": it can miss an event, never invent one
            self.faults[index] += 1
            counters['sensor_fault'] += 1
        elif frame.mode == 'rgb':
            self.rgb[index] = frame.rgb
        else:
            self.classes[index] = frame.class_id
        if not self.received.all():
            return None
        self.last_complete = self.cycle
        self.cycle = None
        if self.mode == 'rgb':
            return ColoursOut('', self.stamp, self.rgb.copy(), 'rgb8')
        return ColoursOut('', self.stamp, self.classes.copy(), 'mono8')


@dataclass
class WinchState:
    spec: WinchSpec
    unwrapper: CounterUnwrapper
    sequence: SequenceTracker
    colours: ColourCycle
    counters: Counter = field(default_factory=Counter)
    angle: float | None = None
    angle_stamp: float = 0.0
    encoder_frames: int = 0
    colour_cycles: int = 0


class BridgeCore:
    """Decodes frames for the configured winches; everything dropped is counted by reason."""

    def __init__(self, codec: CanCodec, winches: list[WinchSpec], heartbeat_period: float = 1.0,
                 heartbeat_tolerance: float = 1.5,
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        if not winches:
            raise ConfigError('winches', 'at least one winch')
        self.codec = codec
        self.heartbeat_tolerance = heartbeat_tolerance
        self.monotonic = monotonic
        self.winches: dict[int, WinchState] = {}
        names = set()
        for spec in winches:
            if spec.winch_id in self.winches:
                raise ConfigError('winch_ids', f'winch id {spec.winch_id} given twice')
            if spec.name in names:
                raise ConfigError('winches', f'winch name {spec.name!r} given twice')
            names.add(spec.name)
            self.winches[spec.winch_id] = WinchState(
                spec, CounterUnwrapper(codec.counter_modulus),
                SequenceTracker(codec.sequence_modulus),
                ColourCycle(spec.sensors, codec.cycle_modulus))
        self.by_name = {w.spec.name: w for w in self.winches.values()}
        self.devices: dict[tuple[int, str], DeviceHealth] = {}
        for w in self.winches.values():
            for device in w.spec.devices:
                name = {'encoder': 'EncoderHeartbeat', 'colour': 'ColourHeartbeat',
                        'drive': 'DriveHeartbeat'}[device]
                self.devices[(w.spec.winch_id, device)] = DeviceHealth(
                    w.spec.name, device, codec.arbitration_id(name, w.spec.winch_id),
                    heartbeat_period)
        self.counters: Counter[str] = Counter()   # bus-level: frames, errors, ...
        self.command_limit = codec.command_limit()

    # reception ----------------------------------------------------------------------------

    def handle(self, arbitration_id: int, data: bytes, stamp: float, is_extended: bool = False,
               is_remote: bool = False, is_error: bool = False) -> Output:
        """One received frame; ``stamp`` = its reception time on the node clock (s)."""
        self.counters['frames'] += 1
        if is_error:
            return self.error_frame(arbitration_id, data)
        decoded = self.codec.decode(arbitration_id, data, is_extended, is_remote)
        if isinstance(decoded, Dropped):
            self.counters[decoded.reason] += 1
            return None
        winch = self.winches.get(decoded.winch)
        if winch is None:
            self.counters['unconfigured_winch'] += 1
            return None
        if isinstance(decoded, EncoderFrame):
            return self.encoder(winch, decoded.counts, decoded.sequence, decoded.velocity,
                                stamp)
        if isinstance(decoded, ColourFrame):
            out = winch.colours.add(decoded, stamp, winch.counters)
            if out is None:
                return None
            winch.colour_cycles += 1
            return ColoursOut(winch.spec.name, out.stamp, out.readings, out.encoding)
        if isinstance(decoded, HeartbeatFrame):
            health = self.devices.get((decoded.winch, decoded.device))
            if health is None:
                self.counters['unexpected_device'] += 1
                return None
            health.last_heartbeat = self.monotonic()
            health.period = decoded.period
            health.state = decoded.state
            health.state_name = decoded.state_name
            health.error = decoded.error
            health.error_name = decoded.error_name
            health.heartbeats += 1
            health.timed_out = False
            return None
        if isinstance(decoded, CommandFrame):
            self.counters['foreign_command'] += 1   # another node commanding a drive
        return None

    def encoder(self, winch: WinchState, counts: int, sequence: int | None,
                velocity: float | None, stamp: float) -> AngleOut:
        """One encoder sample (DBC frame or CANopen PDO): counter unwrapped, drum angle."""
        total = winch.unwrapper.update(counts)
        if sequence is not None and winch.sequence.update(sequence):
            winch.counters['encoder_frames_lost'] = winch.sequence.lost
        winch.encoder_frames += 1
        angle = total * 2.0 * math.pi / winch.spec.counts_per_rev
        if velocity is None:
            dt = stamp - winch.angle_stamp
            velocity = (angle - winch.angle) / dt if winch.angle is not None and dt > 0 \
                else 0.0
        winch.angle, winch.angle_stamp = angle, stamp
        return AngleOut(winch.spec.name, stamp, angle, velocity)

    def error_frame(self, arbitration_id: int, data: bytes) -> BusEvent:
        self.counters['error_frames'] += 1
        if arbitration_id & CAN_ERR_BUSOFF:
            self.counters['bus_off'] += 1
            return BusEvent('bus_off', 'controller went bus-off')
        if arbitration_id & CAN_ERR_RESTARTED:
            return BusEvent('restarted', 'controller restarted')
        if arbitration_id & CAN_ERR_CRTL and len(data) > 1 and data[1] & (
                CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE):
            return BusEvent('error_passive', 'controller error passive')
        if arbitration_id & CAN_ERR_TX_TIMEOUT:
            return BusEvent('tx_timeout', 'transmission timeout')
        return BusEvent('bus_error', f'error frame class 0x{arbitration_id:x}')

    def check_heartbeats(self) -> list[DeviceHealth]:
        """Devices that have just gone silent (each counted once per silence)."""
        now = self.monotonic()
        newly = []
        for health in self.devices.values():
            if health.last_heartbeat is None:
                continue
            limit = self.heartbeat_tolerance * (health.period or health.default_period)
            if now - health.last_heartbeat > limit and not health.timed_out:
                health.timed_out = True
                health.timeouts += 1
                newly.append(health)
        return newly

    # commands -----------------------------------------------------------------------------

    def command(self, winch_name: str, velocity: float) -> tuple[int, bytes, bool, str]:
        """(arbitration id, payload, extended, problem) of a drum velocity command.

        A non-finite or out-of-range velocity is counted and replaced by a stop (0 rad/s):
        the safe command, never a clipped guess."""
        winch = self.by_name[winch_name]
        problem = ''
        if not math.isfinite(velocity):
            problem = f'non-finite velocity {velocity}'
        elif abs(velocity) > self.command_limit:
            problem = f'|{velocity}| rad/s exceeds the frame range {self.command_limit}'
        if problem:
            winch.counters['bad_command'] += 1
            velocity = 0.0
        arbitration_id, data = self.codec.encode_command(winch.spec.winch_id, velocity)
        winch.counters['commands'] += 1
        return (arbitration_id, data, self.codec.is_extended('DriveVelocityCommand'), problem)

    def reset_streams(self) -> None:
        """After a reconnection: forget partial colour cycles (the counter is kept)."""
        for w in self.winches.values():
            w.colours.cycle = None
            w.sequence.last = None
