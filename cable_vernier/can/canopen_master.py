"""The bridge's CANopen side, without ROS: CiA 406 encoders and CiA 402 drives of winches.

A ``canopen.Network`` whose frames come from the bridge's own reader thread
(``notify(message)``, for the COB-IDs it subscribes: SDO responses, PDOs, heartbeats, EMCY),
one ``canopen.RemoteNode`` per device with its EDS. Everything the devices say is turned
into small event objects handed to ``put`` (the bridge's queue), in the reader thread; the
bridge handles them in its executor.

Configuration (a worker thread, because SDO transfers wait for their answer, which the
reader thread delivers), per device, at start-up and again after every boot-up message:

- encoder: 0x1000 must be a CiA 406 device; 0x6001 (measuring units per revolution) must
  equal the winch's ``drum.counts_per_rev`` (otherwise a permanent error naming both);
  0x6002 is the counter's range; 0x1017 = the heartbeat period; the TPDOs are read, and if
  none maps 0x6004 TPDO1 is configured to; NMT start.
- drive: 0x1000 must be a CiA 402 device; 0x6060 = 3 (profile velocity), checked in 0x6061;
  velocity units from 0x608F (increments per motor revolution) and 0x6091 (motor per drum
  revolution); an RPDO must map 0x6040 and 0x60FF and a TPDO 0x6041 (configured in
  RPDO1/TPDO1 otherwise); 0x1017; the statusword read once; NMT start.
"""
from __future__ import annotations

from dataclasses import dataclass
import logging
import math
import queue
import threading
import time
from typing import Any, Callable

import canopen

from cable_vernier.can.canopen_devices import (CONTROLWORD, ENCODER_RESOLUTION, GEAR_RATIO,
                                               MODE, MODE_DISPLAY, POSITION_VALUE,
                                               PROFILE_VELOCITY, STATUSWORD, TARGET_VELOCITY,
                                               TOTAL_RANGE, UNITS_PER_REV)
from cable_vernier.core.errors import ConfigError

log = logging.getLogger(__name__)

CIA406, CIA402 = 406, 402


@dataclass(frozen=True)
class CanopenWinch:
    """The CANopen devices of one winch (node-ID 0: that device is not a CANopen one)."""

    winch_id: int
    name: str
    counts_per_rev: int
    encoder_id: int = 0
    encoder_eds: str = ''
    drive_id: int = 0
    drive_eds: str = ''


@dataclass(frozen=True)
class Position:
    winch_id: int
    counts: int
    timestamp: float            # the frame's interface timestamp (s, wall clock)


@dataclass(frozen=True)
class Status:
    winch_id: int
    statusword: int


@dataclass(frozen=True)
class Heartbeat:
    winch_id: int
    device: str                 # 'encoder' or 'drive'
    state: int                  # NMT state, 0 = boot-up
    received: float             # time.monotonic()


@dataclass(frozen=True)
class Emergency:
    winch_id: int
    device: str
    code: int
    register: int
    text: str


@dataclass(frozen=True)
class Configured:
    winch_id: int
    device: str
    ok: bool
    detail: str                 # the problem when not ok
    permanent: bool = False     # a wrong device or resolution: retrying cannot help
    total_range: int = 0        # encoder: the counter's modulus
    units_per_rad: float = 0.0  # drive: velocity units per drum rad/s


COB_FUNCTIONS = (0x80, 0x180, 0x200, 0x280, 0x300, 0x380, 0x400, 0x480, 0x500, 0x580,
                 0x600, 0x700)


def cob_ids(node_id: int) -> set[int]:
    """The predefined-connection-set COB-IDs of one node (EMCY, PDOs, SDO, heartbeat)."""
    return {base + node_id for base in COB_FUNCTIONS}


class CanopenMaster:
    """The CANopen devices of the bridge's winches."""

    def __init__(self, winches: list[CanopenWinch], put: Callable[[Any], None],
                 heartbeat_period: float) -> None:
        self.put = put
        self.heartbeat_ms = max(1, int(round(heartbeat_period * 1000.0)))
        self.network = canopen.Network()
        self.winches = {w.winch_id: w for w in winches}
        self.encoders: dict[int, Any] = {}
        self.drives: dict[int, Any] = {}
        self.command_pdo: dict[int, Any] = {}
        self.node_ids: set[int] = set()
        self.listened: set[int] = set()     # id() of the PDO maps our callback is on
        for w in winches:
            for device, node_id, eds in (('encoder', w.encoder_id, w.encoder_eds),
                                         ('drive', w.drive_id, w.drive_eds)):
                if not node_id:
                    continue
                if not 1 <= node_id <= 127:
                    raise ConfigError(f'canopen_{device}_ids', f'node-ID {node_id} of '
                                      f'{w.name or "winch"} not in 1..127')
                if node_id in self.node_ids:
                    raise ConfigError(f'canopen_{device}_ids', f'node-ID {node_id} given '
                                      'twice')
                self.node_ids.add(node_id)
                try:
                    node = canopen.RemoteNode(node_id, eds)
                except Exception as exc:  # noqa: BLE001 - EDS parse errors of many types
                    raise ConfigError(f'canopen_{device}_eds', f'{eds}: {exc}') from None
                self.network.add_node(node)
                node.nmt.add_heartbeat_callback(
                    lambda state, i=w.winch_id, d=device: self.put(
                        Heartbeat(i, d, state, time.monotonic())))
                node.emcy.add_callback(
                    lambda entry, i=w.winch_id, d=device: self.put(Emergency(
                        i, d, entry.code, entry.register, entry.get_desc())))
                (self.encoders if device == 'encoder' else self.drives)[w.winch_id] = node
        self.jobs: queue.SimpleQueue = queue.SimpleQueue()
        self.worker = threading.Thread(target=self.work, name='canopen_config', daemon=True)
        self.stopping = False
        self.worker.start()

    # frames -------------------------------------------------------------------------------

    def attach(self, bus: Any) -> None:
        """The bus the bridge (re)opened; None while it is down."""
        self.network.bus = bus

    def handles(self, can_id: int) -> bool:
        return can_id in self.network.subscribers

    def notify(self, can_id: int, data: bytes, timestamp: float) -> None:
        """Called by the reader thread for every frame ``handles`` claims."""
        self.network.notify(can_id, data, timestamp)

    # configuration ------------------------------------------------------------------------

    def configure(self, winch_id: int, device: str) -> None:
        self.jobs.put((winch_id, device))

    def work(self) -> None:
        while True:
            job = self.jobs.get()
            if job is None or self.stopping:
                return
            winch_id, device = job
            try:
                result = (self.configure_encoder(winch_id) if device == 'encoder'
                          else self.configure_drive(winch_id))
            except DeviceMismatch as exc:
                result = Configured(winch_id, device, False, str(exc), permanent=True)
            except Exception as exc:  # noqa: BLE001 - SDO timeouts, aborts, a closed bus
                result = Configured(winch_id, device, False,
                                    f'{type(exc).__name__}: {exc}')
            if not self.stopping:
                self.put(result)

    def check_profile(self, node: Any, profile: int, what: str) -> None:
        device_type = int(node.sdo[0x1000].raw)
        if device_type & 0xFFFF != profile:
            raise DeviceMismatch(f'node {node.id}: device type 0x{device_type:08x} is not a '
                                 f'CiA {profile} {what}')

    def configure_encoder(self, winch_id: int) -> Configured:
        w, node = self.winches[winch_id], self.encoders[winch_id]
        self.check_profile(node, CIA406, 'encoder')
        units = int(node.sdo[UNITS_PER_REV].raw)
        if units != w.counts_per_rev:
            raise DeviceMismatch(
                f'encoder node {node.id}: 0x6001 measuring units per revolution = {units} but '
                f'drum.counts_per_rev = {w.counts_per_rev} in the winch configuration of '
                f'{w.name or "the winch"}')
        total = int(node.sdo[TOTAL_RANGE].raw) or (1 << 32)
        node.sdo[0x1017].raw = self.heartbeat_ms
        pdo = self.mapped_pdo(node.tpdo, (POSITION_VALUE,))
        if pdo is None:
            pdo = self.map_pdo(node.tpdo[1], (POSITION_VALUE,), 254)
        if id(pdo) not in self.listened:
            pdo.add_callback(lambda m, i=winch_id: self.put(
                Position(i, int(m[POSITION_VALUE].raw), m.timestamp or 0.0)))
            self.listened.add(id(pdo))
        node.nmt.state = 'OPERATIONAL'
        return Configured(winch_id, 'encoder', True, '', total_range=total)

    def configure_drive(self, winch_id: int) -> Configured:
        node = self.drives[winch_id]
        self.check_profile(node, CIA402, 'drive')
        try:
            increments = node.sdo[ENCODER_RESOLUTION][1].raw / node.sdo[ENCODER_RESOLUTION][2].raw
            gear = node.sdo[GEAR_RATIO][1].raw / node.sdo[GEAR_RATIO][2].raw
        except KeyError:
            raise DeviceMismatch(f'drive node {node.id}: its EDS has no 0x608F/0x6091 (velocity '
                                 'units cannot be converted)') from None
        except ZeroDivisionError:
            raise DeviceMismatch(f'drive node {node.id}: 0x608F or 0x6091 has a zero '
                                 'divisor') from None
        units_per_rad = increments * gear / (2.0 * math.pi)
        node.sdo[MODE].raw = PROFILE_VELOCITY
        mode = int(node.sdo[MODE_DISPLAY].raw)
        if mode != PROFILE_VELOCITY:
            raise DeviceMismatch(f'drive node {node.id}: 0x6061 reports mode {mode} after '
                                 'asking for profile velocity (3)')
        node.sdo[0x1017].raw = self.heartbeat_ms
        rpdo = self.mapped_pdo(node.rpdo, (CONTROLWORD, TARGET_VELOCITY))
        if rpdo is None:
            rpdo = self.map_pdo(node.rpdo[1], (CONTROLWORD, TARGET_VELOCITY), 255)
        tpdo = self.mapped_pdo(node.tpdo, (STATUSWORD,))
        if tpdo is None:
            tpdo = self.map_pdo(node.tpdo[1], (STATUSWORD,), 254)
        if id(tpdo) not in self.listened:
            tpdo.add_callback(lambda m, i=winch_id: self.put(Status(i, int(m[STATUSWORD].raw))))
            self.listened.add(id(tpdo))
        self.command_pdo[winch_id] = rpdo
        self.put(Status(winch_id, int(node.sdo[STATUSWORD].raw)))
        node.nmt.state = 'OPERATIONAL'
        return Configured(winch_id, 'drive', True, '', units_per_rad=units_per_rad)

    @staticmethod
    def mapped_pdo(pdos: Any, indexes: tuple[int, ...]) -> Any:
        """Read every PDO's mapping (SDO); the first enabled one mapping all ``indexes``."""
        pdos.read()
        for pdo in pdos.map.values():
            if pdo.enabled and all(any(v.index == i for v in pdo.map) for i in indexes):
                return pdo
        return None

    @staticmethod
    def map_pdo(pdo: Any, indexes: tuple[int, ...], transmission: int) -> Any:
        pdo.clear()
        for index in indexes:
            pdo.add_variable(index)
        pdo.trans_type = transmission
        pdo.enabled = True
        pdo.save()
        return pdo

    # commands -----------------------------------------------------------------------------

    def send_drive(self, winch_id: int, controlword: int, target: int) -> None:
        """Controlword and target velocity (drive units) in the drive's command RPDO."""
        pdo = self.command_pdo.get(winch_id)
        if pdo is None:
            raise RuntimeError('drive not configured')
        pdo[CONTROLWORD].raw = controlword
        pdo[TARGET_VELOCITY].raw = target
        pdo.transmit()

    def close(self) -> None:
        self.stopping = True
        self.jobs.put(None)
        self.worker.join(timeout=2.0)


class DeviceMismatch(Exception):
    """The device on the bus is not the one the configuration describes."""


class PdoGaps:
    """Counts position PDOs missing from a cyclic stream, from the gaps between receptions
    (CiA 406 PDOs carry no counter): a gap longer than ``factor`` x the typical period."""

    def __init__(self, factor: float = 2.5) -> None:
        self.factor = factor
        self.period: float | None = None
        self.last: float | None = None
        self.lost = 0
        self.out_of_order = 0

    def reset(self) -> None:
        self.last = None

    def update(self, stamp: float) -> bool:
        """False for a frame older than the previous one (to be dropped)."""
        if self.last is None:
            self.last = stamp
            return True
        gap = stamp - self.last
        if gap < 0.0:
            self.out_of_order += 1
            return False
        self.last = stamp
        if self.period is not None and gap > self.factor * self.period:
            self.lost += max(0, int(round(gap / self.period)) - 1)
        elif gap > 0.0:
            self.period = gap if self.period is None else 0.95 * self.period + 0.05 * gap
        return True
