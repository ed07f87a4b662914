"""Simulated CAN devices: the encoder, mast colour board and drive of simulated winches.

Each winch is driven by the core simulator (``cable_vernier.core.simulator.WinchSimulator``,
or anything with its ``step(dt, velocity_command) -> SimSample``) and sends exactly the frames
a real winch would on any python-can bus (the virtual interface in one process, socketcan
or another interface otherwise): an EncoderPosition frame per step, a burst of ColourReading
frames (one per sensor) per colour cycle, and a heartbeat per device. The drive takes
DriveVelocityCommand frames and stops on its own when no command came for
``command_timeout`` seconds, like the winch_sim node.

Faults for tests: ``silent`` devices send nothing, ``errors``/``states`` go into their
heartbeats, ``faulty_sensors`` set the SensorFault flag.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import logging
import math
import time
from typing import Any, Callable, Protocol

import can
import numpy as np

from cable_vernier.can.codec import (CanCodec, CommandFrame, DEVICES, OPERATIONAL)
from cable_vernier.core.errors import ConfigError

log = logging.getLogger(__name__)


class Simulator(Protocol):
    def step(self, dt: float, velocity_command: float) -> Any: ...


@dataclass
class SimulatedWinch:
    """The CAN side of one simulated winch."""

    winch_id: int
    simulator: Simulator
    counts_per_rev: int
    sensors: int
    colour_mode: str = 'rgb'            # 'rgb' raw readings, or 'class' ids
    classify: Callable[[np.ndarray], np.ndarray] | None = None   # rgb (S, 3) -> ids (S,)
    colour_every: int = 1               # a colour cycle every N steps
    heartbeat_period: float = 0.2       # s
    command_timeout: float = 0.5        # s without a command -> the drive stops
    counter_offset: int = 0             # encoder counter value at angle 0
    devices: tuple[str, ...] = DEVICES
    silent: set[str] = field(default_factory=set)
    errors: dict[str, int] = field(default_factory=dict)
    states: dict[str, int] = field(default_factory=dict)
    faulty_sensors: set[int] = field(default_factory=set)
    # state
    time: float = 0.0
    command: float = 0.0
    command_time: float | None = None
    commands_received: int = 0
    steps: int = 0
    sequence: int = 0
    cycle: int = 0
    next_heartbeat: float = 0.0
    last_sample: Any = None
    last_angle: float = 0.0

    def __post_init__(self) -> None:
        if self.colour_mode not in ('rgb', 'class'):
            raise ConfigError('colour_mode',
                              f"must be 'rgb' or 'class' (got {self.colour_mode!r})")
        if self.colour_mode == 'class' and self.classify is None:
            raise ConfigError('colour_mode', "'class' needs a classify function")

    def velocity_command(self) -> float:
        if 'drive' in self.silent or self.command_time is None:
            return 0.0
        if self.time - self.command_time > self.command_timeout:
            return 0.0
        return self.command


class SimulatedCanDevices:
    """Every simulated device on one bus; ``step(dt)`` advances all winches by dt seconds."""

    def __init__(self, bus: can.BusABC, codec: CanCodec | None = None) -> None:
        self.bus = bus
        self.codec = codec or CanCodec()
        self.winches: dict[int, SimulatedWinch] = {}
        self.command_ids: dict[int, int] = {}
        self.frames_sent = 0
        self.send_errors = 0
        self.canopen: Any = None     # SimulatedCanopenDevices on the same bus, if any

    def add(self, winch: SimulatedWinch) -> SimulatedWinch:
        if winch.winch_id in self.winches:
            raise ConfigError('winch_id', f'{winch.winch_id} already simulated on this bus')
        self.codec.arbitration_id('EncoderPosition', winch.winch_id)   # checks the range
        self.winches[winch.winch_id] = winch
        if self.codec.has('DriveVelocityCommand'):
            self.command_ids[self.codec.arbitration_id('DriveVelocityCommand',
                                                       winch.winch_id)] = winch.winch_id
        return winch

    def remove(self, winch_id: int) -> None:
        self.winches.pop(winch_id, None)
        self.command_ids = {i: w for i, w in self.command_ids.items() if w != winch_id}

    def send(self, arbitration_id: int, data: bytes, extended: bool = False,
             timestamp: float = 0.0) -> None:
        # (the timestamp is kept only by a bus that preserves it: sim_node's virtual bus)
        message = can.Message(arbitration_id=arbitration_id, data=data,
                              is_extended_id=extended, timestamp=timestamp)
        try:
            self.bus.send(message)
            self.frames_sent += 1
        except can.CanError as exc:
            self.send_errors += 1
            log.debug('device frame not sent: %s', exc)

    def receive_commands(self) -> None:
        """Take every pending frame off the bus; keep the drive commands for our winches."""
        while True:
            try:
                message = self.bus.recv(0.0)
            except can.CanError as exc:
                log.debug('device bus receive failed: %s', exc)
                return
            if message is None:
                return
            winch_id = self.command_ids.get(message.arbitration_id)
            if winch_id is None or message.is_error_frame or message.is_remote_frame:
                continue
            decoded = self.codec.decode(message.arbitration_id, bytes(message.data),
                                        message.is_extended_id)
            if isinstance(decoded, CommandFrame):
                winch = self.winches[winch_id]
                winch.command = decoded.velocity
                winch.command_time = winch.time
                winch.commands_received += 1

    def step(self, dt: float) -> dict[int, Any]:
        """Advance every winch by dt s, sending its frames; the simulator samples by winch id."""
        self.receive_commands()
        samples = {}
        for winch in self.winches.values():
            samples[winch.winch_id] = self.step_winch(winch, dt)
        return samples

    def step_winch(self, w: SimulatedWinch, dt: float) -> Any:
        codec = self.codec
        sample = w.simulator.step(dt, w.velocity_command())
        # One instant for all the frames of the step, as a bus that timestamps in hardware
        # gives: sent one by one, a thread switch in between delayed the colour frames by up
        # to 20 ms behind the encoder frame of the same sample.
        sampled = time.time()
        w.time += dt
        w.steps += 1
        w.last_sample = sample
        if 'encoder' in w.devices and 'encoder' not in w.silent:
            counts = int(round(float(sample.angle) * w.counts_per_rev / (2.0 * math.pi)))
            velocity = getattr(w.simulator, 'omega', None)
            if velocity is None:
                velocity = (float(sample.angle) - w.last_angle) / dt
            w.last_angle = float(sample.angle)
            self.send(*codec.encode_encoder(w.winch_id, counts + w.counter_offset, w.sequence,
                                            float(velocity)),
                      codec.is_extended('EncoderPosition'), sampled)
            w.sequence += 1
        if ('colour' in w.devices and 'colour' not in w.silent
                and w.steps % w.colour_every == 0):
            rgb = np.asarray(sample.rgb, dtype=np.uint8).reshape(w.sensors, 3)
            classes = w.classify(rgb) if w.colour_mode == 'class' else None
            extended = codec.is_extended('ColourReading')
            for index in range(w.sensors):
                fault = (index + 1) in w.faulty_sensors
                if classes is None:
                    frame = codec.encode_colour(w.winch_id, index + 1, w.cycle,
                                                tuple(int(v) for v in rgb[index]), fault=fault)
                else:
                    frame = codec.encode_colour(w.winch_id, index + 1, w.cycle,
                                                class_id=int(classes[index]), fault=fault)
                self.send(*frame, extended, sampled)
            w.cycle += 1
        if w.time >= w.next_heartbeat:
            w.next_heartbeat = w.time + w.heartbeat_period
            self.heartbeats(w, sampled)
        return sample

    def heartbeats(self, w: SimulatedWinch, timestamp: float = 0.0) -> None:
        for device in w.devices:
            if device in w.silent:
                continue
            name = {'encoder': 'EncoderHeartbeat', 'colour': 'ColourHeartbeat',
                    'drive': 'DriveHeartbeat'}[device]
            if not self.codec.has(name):
                continue            # this DBC (its mapping) gives the device no heartbeat
            self.send(*self.codec.encode_heartbeat(
                w.winch_id, device, w.heartbeat_period, w.states.get(device, OPERATIONAL),
                w.errors.get(device, 0)), self.codec.is_extended(name), timestamp)


def simulated_winch(winch_id: int, config: Any, scenario: Any, seed: int = 0,
                    colour_mode: str = 'rgb', **options: Any) -> SimulatedWinch:
    """A SimulatedWinch around a new core WinchSimulator of ``config`` (a WinchConfig) and
    ``scenario`` (a SimScenario); ``options`` are SimulatedWinch fields (heartbeat_period,
    command_timeout, counter_offset, colour_every, ...). Class mode classifies the RGB with
    the core ColourClassifier, as a mast board that classifies itself would."""
    from cable_vernier.core.colors import ColourClassifier
    from cable_vernier.core.simulator import WinchSimulator

    simulator = WinchSimulator(config, scenario, seed=seed)
    classify: Callable[[np.ndarray], np.ndarray] | None = None
    if colour_mode == 'class':
        classifier = ColourClassifier(config.palette, config.mast.sensors,
                                      background=tuple(scenario.sensors.background))

        def by_palette(rgb: np.ndarray) -> np.ndarray:
            return np.asarray(classifier.classify_rgb(rgb.tolist()), dtype=np.uint8)
        classify = by_palette
    return SimulatedWinch(winch_id, simulator, config.drum.counts_per_rev, config.mast.sensors,
                          colour_mode=colour_mode, classify=classify, **options)
