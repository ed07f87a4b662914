"""Simulated CANopen devices of a winch: a CiA 406 encoder and a CiA 402 drive.

Both are ``canopen.LocalNode`` objects with the EDS files shipped in config/
(``cia406_encoder.eds``, ``cia402_drive.eds``), on a ``canopen.Network`` over any python-can
bus, so a master talks the real protocol to them: NMT boot-up and start, SDO reads and
writes of their object dictionaries, PDO mapping configured by SDO, heartbeats (0x1017,
written by the master), EMCY frames.

- ``SimulatedEncoder406``: ``update(angle)`` sets the position value 0x6004 (measuring units:
  angle x 0x6001 / 2pi + offset, modulo 0x6002) and, when operational, sends every enabled
  TPDO that maps it.
- ``SimulatedDrive402``: RPDO or SDO writes of the controlword 0x6040 walk the CiA 402 state
  machine (``cia402.DriveStateMachine``); in Operation enabled with 0x6060 = 3 (profile
  velocity) the target velocity 0x60FF, converted with 0x608F and 0x6091, is the drum's
  command. The statusword goes out in TPDO1 on every change (and every ``status_period``).

Faults for tests: ``reboot()`` (boot-up mid-run; the encoder restarts its count unless
``keep_position``), ``stop_heartbeat()``, ``drop_pdos`` (PDOs not sent), the drive's
``fault(code)`` (EMCY + Fault state). ``SimulatedCanopenWinch`` ties both to a
``devices.SimulatedWinch`` (whose colour board stays on the DBC).
"""
from __future__ import annotations

import logging
import math
import os
import struct
import threading
from typing import Any

import canopen

from cable_vernier.can.cia402 import DriveStateMachine, ENABLED, SW_FAULT
from cable_vernier.can.codec import default_dbc_path

log = logging.getLogger(__name__)

POSITION_VALUE = 0x6004
UNITS_PER_REV = 0x6001
TOTAL_RANGE = 0x6002
CONTROLWORD, STATUSWORD, TARGET_VELOCITY = 0x6040, 0x6041, 0x60FF
MODE, MODE_DISPLAY, VELOCITY_ACTUAL, ERROR_CODE = 0x6060, 0x6061, 0x606C, 0x603F
ENCODER_RESOLUTION, GEAR_RATIO = 0x608F, 0x6091
PROFILE_VELOCITY = 3


def default_eds_path(name: str) -> str:
    """A shipped EDS file (next to the shipped DBC)."""
    return os.path.join(os.path.dirname(default_dbc_path()), name)


def eds_path(value: str, default: str) -> str:
    """An EDS parameter: '' = the shipped file ``default``, a bare name = a file in config/."""
    if not value:
        return default_eds_path(default)
    if os.sep not in value and not os.path.exists(value):
        return default_eds_path(value)
    return value


class _Device:
    """Common to both devices: one LocalNode, boot, reboot, heartbeat, PDO gating."""

    def __init__(self, network: canopen.Network, node_id: int, eds: str) -> None:
        self.network = network
        self.node_id = node_id
        self.node: Any = network.create_node(node_id, eds)
        self.lock = threading.RLock()
        self.drop_pdos = False
        self.pdos_sent = 0
        self.boots = 0
        self.operational = False
        self.preset()
        network.subscribe(0, self.on_nmt)

    def preset(self) -> None:
        """Values a real device keeps in its non-volatile memory (set again on reboot)."""

    def boot(self, bootup_lost: bool = False) -> None:
        """Power-on: boot-up message, then Pre-operational (heartbeat from 0x1017);
        ``bootup_lost``: straight to Pre-operational, no boot-up frame on the bus."""
        with self.lock:
            self.boots += 1
            self.operational = False
            if not bootup_lost:
                self.node.nmt.state = 'INITIALISING'      # sends the boot-up frame
            self.node.nmt.state = 'PRE-OPERATIONAL'

    def reboot(self, bootup_lost: bool = False) -> None:
        """A power cycle: volatile configuration lost (PDO mapping, heartbeat), boot-up sent
        (``bootup_lost``: not seen on the bus)."""
        with self.lock:
            self.node.nmt.stop_heartbeat()
            self.node.data_store.clear()
            self.preset()
            self.reset_application()
            self.boot(bootup_lost)

    def reset_application(self) -> None:
        pass

    def stop_heartbeat(self) -> None:
        self.node.nmt.stop_heartbeat()

    def close(self) -> None:
        self.node.nmt.stop_heartbeat()
        try:
            self.network.unsubscribe(0, self.on_nmt)
        except (KeyError, ValueError):
            pass

    def on_nmt(self, can_id: int, data: bytes, timestamp: float) -> None:
        # LocalNode's own NMT handler ran first (it subscribed first): read the new state
        operational = self.node.nmt.state == 'OPERATIONAL'
        if operational and not self.operational:
            with self.lock:
                self.node.tpdo.read()     # the mapping the master wrote (or the EDS default)
                self.node.rpdo.read()
                self.started()
        self.operational = operational

    def started(self) -> None:
        pass

    def transmit(self, index: int, values: dict[int, int]) -> None:
        """Send every enabled TPDO that maps ``index``, with ``values`` for its entries."""
        if not self.operational or self.drop_pdos:
            return
        for pdo in self.node.tpdo.map.values():
            if not pdo.enabled or not any(var.index == index for var in pdo.map):
                continue
            for var in pdo.map:
                if var.index in values:
                    var.raw = values[var.index]
            try:
                pdo.transmit()
                self.pdos_sent += 1
            except can_error() as exc:
                log.debug('PDO not sent: %s', exc)


def can_error() -> type[Exception]:
    import can
    return can.CanError


class SimulatedEncoder406(_Device):
    """A CiA 406 multi-turn encoder on a drum."""

    def __init__(self, network: canopen.Network, node_id: int, counts_per_rev: int,
                 eds: str = '', total_range: int | None = None, counter_offset: int = 0,
                 keep_position: bool = False) -> None:
        self.counts_per_rev = counts_per_rev
        self.total_range = total_range
        self.counter_offset = counter_offset
        self.keep_position = keep_position
        self.counts = 0
        super().__init__(network, node_id, eds_path(eds, 'cia406_encoder.eds'))
        self.range = int(self.node.sdo[TOTAL_RANGE].raw)

    def preset(self) -> None:
        self.node.sdo[UNITS_PER_REV].raw = self.counts_per_rev
        if self.total_range is not None:
            self.node.sdo[TOTAL_RANGE].raw = self.total_range

    def reset_application(self) -> None:
        if not self.keep_position:
            # an encoder that counts from power-on: the position restarts at 0 here
            self.counter_offset -= self.counts

    def update(self, angle: float) -> None:
        with self.lock:
            counts = int(round(angle * self.counts_per_rev / (2.0 * math.pi)))
            self.counts = counts + self.counter_offset
            value = self.counts % self.range
            self.node.sdo[POSITION_VALUE].raw = value
            self.transmit(POSITION_VALUE, {POSITION_VALUE: value})


class SimulatedDrive402(_Device):
    """A CiA 402 drive in profile velocity mode, turning a drum."""

    def __init__(self, network: canopen.Network, node_id: int, eds: str = '',
                 status_period: float = 0.1, command_timeout: float = 0.5) -> None:
        self.machine = DriveStateMachine()
        self.status_period = status_period
        self.command_timeout = command_timeout   # no RPDO for this long: the drum stops
        self.last_command = -math.inf
        self.target = 0                # 0x60FF, drive units
        self.mode = 0
        self.velocity = 0.0            # rad/s applied to the drum
        self.last_status = -1.0
        self.time = 0.0
        super().__init__(network, node_id, eds_path(eds, 'cia402_drive.eds'))
        self.node.add_write_callback(self.on_write)
        self.publish_status()

    def units_per_rad(self) -> float:
        """Drive velocity units (position increments/s) per drum rad/s, from its objects."""
        sdo = self.node.sdo
        increments = sdo[ENCODER_RESOLUTION][1].raw / sdo[ENCODER_RESOLUTION][2].raw
        gear = sdo[GEAR_RATIO][1].raw / sdo[GEAR_RATIO][2].raw
        return increments * gear / (2.0 * math.pi)

    def reset_application(self) -> None:
        self.machine = DriveStateMachine()
        self.target = 0
        self.mode = 0
        self.publish_status()

    def started(self) -> None:
        for pdo in self.node.rpdo.map.values():
            if pdo.enabled and self.on_rpdo not in pdo.callbacks:
                pdo.add_callback(self.on_rpdo)
        self.send_status()

    def on_rpdo(self, pdo: Any) -> None:
        if not self.operational:
            return
        self.last_command = self.time
        for var in pdo.map:
            if var.index in (CONTROLWORD, TARGET_VELOCITY, MODE):
                self.node.sdo[var.index].raw = var.raw     # through on_write, like an SDO

    def on_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        if index == CONTROLWORD:
            with self.lock:
                before = self.machine.state
                self.machine.command(struct.unpack('<H', bytes(data))[0])
                if self.machine.state != before:
                    self.publish_status()
                    self.send_status()
        elif index == TARGET_VELOCITY:
            self.target = struct.unpack('<i', bytes(data))[0]
        elif index == MODE:
            self.mode = struct.unpack('<b', bytes(data))[0]
            self.node.data_store.setdefault(MODE_DISPLAY, {})[0] = bytes(data)

    def publish_status(self) -> None:
        self.node.data_store.setdefault(STATUSWORD, {})[0] = struct.pack(
            '<H', self.machine.statusword)
        self.node.data_store.setdefault(ERROR_CODE, {})[0] = struct.pack(
            '<H', self.machine.error_code)

    def send_status(self) -> None:
        self.last_status = self.time
        self.transmit(STATUSWORD, {STATUSWORD: self.machine.statusword,
                                   VELOCITY_ACTUAL: int(round(self.velocity
                                                              * self.units_per_rad()))})

    def fault(self, code: int = 0x2310) -> None:
        """A drive fault (default 0x2310, continuous over-current): EMCY, then Fault."""
        with self.lock:
            self.machine.fault(code)
            self.publish_status()
            self.node.data_store.setdefault(0x1001, {})[0] = bytes([0x01])
            try:
                self.node.emcy.send(code, 0x01)
            except can_error() as exc:
                log.debug('EMCY not sent: %s', exc)
            self.send_status()

    def command(self) -> float:
        """The drum velocity this drive applies now (rad/s)."""
        if self.machine.state != ENABLED or self.mode != PROFILE_VELOCITY \
                or not self.operational or self.time - self.last_command > self.command_timeout:
            return 0.0
        return self.target / self.units_per_rad()

    def step(self, dt: float) -> float:
        self.time += dt
        self.velocity = self.command()
        if self.time - self.last_status >= self.status_period:
            self.send_status()
        return self.velocity

    @property
    def faulted(self) -> bool:
        return bool(self.machine.statusword & SW_FAULT)


class SimulatedCanopenDevices:
    """One canopen.Network over a python-can bus, for the simulated devices of a process."""

    def __init__(self, bus: Any, connect: bool = True) -> None:
        self.bus = bus
        self.network = canopen.Network(bus)
        if connect:
            self.network.connect()       # a can.Notifier on the bus: SDO and NMT served
        # (connect=False: the caller hands every frame to ``deliver``, in its own thread:
        # the lockstep demo)
        self.devices: dict[int, _Device] = {}

    def deliver(self, message: Any) -> None:
        """One frame from the bus to the devices (what the notifier does when connected)."""
        self.network.notify(message.arbitration_id, message.data, message.timestamp)

    def add(self, device: _Device) -> _Device:
        self.devices[device.node_id] = device
        return device

    def remove(self, node_id: int) -> None:
        device = self.devices.pop(node_id, None)
        if device is not None:
            device.close()
            try:
                del self.network[node_id]
            except KeyError:
                pass

    def close(self) -> None:
        for node_id in list(self.devices):
            self.remove(node_id)
        try:
            self.network.disconnect()
        except Exception as exc:  # noqa: BLE001 - an already closed bus
            log.debug('network disconnect: %s', exc)
