"""The CANopen part of ``can_bridge``: events of ``canopen_master`` -> topics, diagnostics.

Per CANopen winch (composed into ``CanBridgeNode``, all in its executor):

- encoder position PDOs become ``joint_states`` through the bridge's one encoder path
  (``BridgeCore.encoder``: unwrapped modulo the device's 0x6002 range), only while the
  encoder is configured and not held after a restart; gaps in the PDO stream are counted;
- heartbeats (the devices produce them at ``canopen_heartbeat_period``, written into 0x1017)
  and EMCY frames feed the device's health on /diagnostics;
- a boot-up message from a configured device, or a device that went silent, is a restart:
  the device is configured again and started; for an encoder, ``joint_states`` are withheld
  until the winch's estimator has forgotten its length (``encoder_restart_service``, a
  std_srvs/Trigger, by default ``<winch>/winch_estimator/reset``): the count may have
  restarted, so the estimator re-identifies instead of trusting a length that moved;
- ``drum_velocity_command`` drives the CiA 402 state machine (``cia402.DriveControl``); a
  drive in Fault publishes its reason on ``<winch>/drive_fault`` (std_msgs/String, latched;
  '' when cleared) and is reset only by the ``<winch>/drive_fault_reset`` service.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import String
from std_srvs.srv import Trigger

from cable_vernier.can.bridge import AngleOut, BridgeCore, DeviceHealth
from cable_vernier.can.canopen_master import (CanopenMaster, CanopenWinch, Configured,
                                              Emergency, Heartbeat, PdoGaps, Position, Status)
from cable_vernier.can.cia402 import CW_QUICK_STOP, DriveControl, FAULT
from cable_vernier.can.codec import CounterUnwrapper, NMT_STATES

EVENTS = (Position, Status, Heartbeat, Emergency, Configured)
INT32_MAX = (1 << 31) - 1
RETRY = 1.0     # s between two configuration attempts of a device that did not answer
PRE_OPERATIONAL = 127


@dataclass
class DeviceState:
    ready: bool = False
    busy: bool = False            # a configuration job is queued
    error: str = ''
    permanent: bool = False
    next_try: float = 0.0
    configurations: int = 0
    configured_at: float = 0.0    # monotonic, the last successful configuration
    restarts: int = 0
    last_emcy: str = ''


@dataclass
class CanopenWinchState:
    spec: CanopenWinch
    encoder: DeviceState = field(default_factory=DeviceState)
    drive: DeviceState = field(default_factory=DeviceState)
    hold: str = ''                # why joint_states are withheld ('' = published)
    reset_pending: bool = False   # the estimator must forget its length before we publish
    reset_future: Any = None
    gaps: PdoGaps = field(default_factory=PdoGaps)
    control: DriveControl = field(default_factory=DriveControl)
    units_per_rad: float = 0.0
    fault_text: str = ''
    commands: int = 0
    bad_commands: int = 0
    held_frames: int = 0


class CanopenSide:
    """Owned by the bridge node; ``node`` gives publishers, services, clock and logger."""

    def __init__(self, node: Any, core: BridgeCore, winches: list[CanopenWinch],
                 heartbeat_period: float, restart_service: str, monotonic: Any) -> None:
        self.node = node
        self.core = core
        self.monotonic = monotonic
        self.restart_service = restart_service
        self.master = CanopenMaster(winches, node.post, heartbeat_period)
        self.winches = {w.winch_id: CanopenWinchState(w) for w in winches}
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.fault_pubs: dict[int, Any] = {}
        self.reset_clients: dict[int, Any] = {}
        for w in winches:
            prefix = f'{w.name}/' if w.name else ''
            for device, node_id in (('encoder', w.encoder_id), ('drive', w.drive_id)):
                if node_id:
                    core.devices[(w.winch_id, device)] = DeviceHealth(
                        w.name, device, 0x700 + node_id, heartbeat_period)
            if w.drive_id:
                self.fault_pubs[w.winch_id] = pub = node.create_publisher(
                    String, prefix + 'drive_fault', latched)
                pub.publish(String(data=''))
                node.create_service(Trigger, prefix + 'drive_fault_reset',
                                    lambda req, resp, i=w.winch_id: self.on_fault_reset(
                                        i, req, resp))
            if w.encoder_id and restart_service:
                self.reset_clients[w.winch_id] = node.create_client(
                    Trigger, prefix + restart_service)

    # configuration ------------------------------------------------------------------------

    def devices(self):
        for state in self.winches.values():
            if state.spec.encoder_id:
                yield state, 'encoder', state.encoder
            if state.spec.drive_id:
                yield state, 'drive', state.drive

    def start(self) -> None:
        for state, device, d in self.devices():
            self.request(state, device, d)

    def request(self, state: CanopenWinchState, device: str, d: DeviceState) -> None:
        if d.busy or d.permanent:
            return
        d.busy = True
        d.next_try = self.monotonic() + RETRY
        self.master.configure(state.spec.winch_id, device)

    def maintain(self) -> None:
        """Timer: retry configurations, deliver pending estimator resets."""
        now = self.monotonic()
        for state, device, d in self.devices():
            if not d.ready and not d.busy and not d.permanent and now >= d.next_try:
                self.request(state, device, d)
            if device == 'encoder' and state.reset_pending and state.encoder.ready:
                self.reset_estimator(state)

    def restarted(self, state: CanopenWinchState, device: str, why: str) -> None:
        """The device restarted (or may have): configure it again; an encoder's count may
        have restarted too, so its winch's estimator must forget the length."""
        d = getattr(state, device)
        if device == 'drive' and d.ready:
            # a drive that went silent may still be running: stop it if it still listens
            try:
                self.master.send_drive(state.spec.winch_id, CW_QUICK_STOP, 0)
            except Exception:  # noqa: BLE001 - the bus is gone
                pass
        d.ready = False
        d.restarts += 1
        self.node.get_logger().warning(f'{state.spec.name or "winch"} {device}: {why}; '
                                       'configuring it again')
        if device == 'encoder':
            state.hold = f'{why}: joint_states withheld until the estimator forgets the length'
            state.reset_pending = bool(self.restart_service)
            state.gaps.reset()
        else:
            state.control = DriveControl()
        self.request(state, device, d)

    def reset_estimator(self, state: CanopenWinchState) -> None:
        client = self.reset_clients.get(state.spec.winch_id)
        if client is None or state.reset_future is not None:
            return
        if not client.service_is_ready():
            state.hold = f'encoder restarted: waiting for {client.srv_name} (never a length ' \
                'from a count that may have restarted)'
            return
        state.reset_future = future = client.call_async(Trigger.Request())
        future.add_done_callback(lambda f, s=state: self.reset_done(s, f))

    def reset_done(self, state: CanopenWinchState, future: Any) -> None:
        state.reset_future = None
        try:
            answer = future.result()
        except Exception as exc:  # noqa: BLE001 - the service went away
            state.hold = f'encoder restarted: {exc}'
            return
        if answer is None or not answer.success:
            state.hold = f'encoder restarted: the estimator refused the reset ' \
                f'({getattr(answer, "message", "")})'
            return
        state.reset_pending = False
        state.hold = ''
        # the count may have restarted: unwrap from the next value as a new start
        winch = self.core.winches[state.spec.winch_id]
        winch.unwrapper.reset()
        winch.angle = None
        self.node.get_logger().info(f'{state.spec.name or "winch"} encoder restarted: '
                                    'estimator reset, joint_states resume')

    # events -------------------------------------------------------------------------------

    def handle(self, event: Any, now_ns: int, wall: float) -> AngleOut | None:
        state = self.winches.get(event.winch_id)
        if state is None:
            return None
        if isinstance(event, Position):
            return self.position(state, event, now_ns, wall)
        if isinstance(event, Status):
            self.status(state, event.statusword)
        elif isinstance(event, Heartbeat):
            self.heartbeat(state, event)
        elif isinstance(event, Emergency):
            self.emergency(state, event)
        elif isinstance(event, Configured):
            self.configured(state, event)
        return None

    def position(self, state: CanopenWinchState, event: Position, now_ns: int,
                 wall: float) -> AngleOut | None:
        if not state.encoder.ready or state.hold:
            state.held_frames += 1
            return None
        if not state.gaps.update(event.timestamp):
            return None
        winch = self.core.winches[state.spec.winch_id]
        stamp_ns = reception_ns(now_ns, wall, event.timestamp)
        return self.core.encoder(winch, event.counts, None, None, stamp_ns * 1e-9)

    def heartbeat(self, state: CanopenWinchState, event: Heartbeat) -> None:
        health = self.core.devices[(state.spec.winch_id, event.device)]
        health.last_heartbeat = event.received
        health.period = self.master.heartbeat_ms / 1000.0
        health.state = event.state
        health.state_name = {0: 'boot', 4: 'stopped', 5: 'operational',
                             127: 'pre_operational'}.get(event.state,
                                                         NMT_STATES.get(event.state, ''))
        health.heartbeats += 1
        was_silent, health.timed_out = health.timed_out, False
        d = getattr(state, event.device)
        if event.state == 0:
            if d.ready or d.configurations:
                self.restarted(state, event.device, 'boot-up message (the device restarted)')
            else:
                self.request(state, event.device, d)
        elif was_silent and d.ready:
            self.restarted(state, event.device, 'heartbeat back after a silence')
        elif event.state == PRE_OPERATIONAL and d.ready and \
                event.received - d.configured_at > 2.0 * health.period:
            # we started it: pre-operational again means it restarted (its boot-up lost)
            self.restarted(state, event.device, 'pre-operational heartbeat (the device '
                           'restarted without a boot-up message)')

    def silent(self, health: DeviceHealth) -> None:
        """BridgeCore found this CANopen device silent: it may be rebooting."""
        for state, device, d in self.devices():
            if (state.spec.winch_id, device) in self.core.devices and \
                    self.core.devices[(state.spec.winch_id, device)] is health and d.ready:
                self.restarted(state, device, 'heartbeat lost')

    def emergency(self, state: CanopenWinchState, event: Emergency) -> None:
        health = self.core.devices[(state.spec.winch_id, event.device)]
        d = getattr(state, event.device)
        if event.code & 0xFF00 == 0:
            health.error, health.error_name = 0, 'none'
            return
        text = f'EMCY 0x{event.code:04X} {event.text}'
        health.error, health.error_name = event.code, text
        d.last_emcy = text
        self.node.get_logger().error(f'{state.spec.name or "winch"} {event.device}: {text}')

    def status(self, state: CanopenWinchState, statusword: int) -> None:
        was = state.control.state
        state.control.statusword = statusword
        now = state.control.state
        if now in (FAULT, 'fault_reaction_active'):
            emcy = state.drive.last_emcy
            self.set_fault(state, f'drive in {now} (statusword 0x{statusword:04X}'
                           + (f', {emcy})' if emcy else ')'))
        elif state.fault_text:
            state.drive.last_emcy = ''
            self.set_fault(state, '')
        if now != was:
            self.apply(state)

    def set_fault(self, state: CanopenWinchState, text: str) -> None:
        """``<winch>/drive_fault``: why the drum cannot move ('' = it can)."""
        if text == state.fault_text:
            return
        state.fault_text = text
        if text:
            self.node.get_logger().error(f'{state.spec.name or "winch"}: {text}')
        self.fault_pubs[state.spec.winch_id].publish(String(data=text))

    def configured(self, state: CanopenWinchState, event: Configured) -> None:
        d = getattr(state, event.device)
        d.busy = False
        if not event.ok:
            d.error = event.detail
            d.permanent = event.permanent
            log = self.node.get_logger()
            (log.error if event.permanent else log.warning)(
                f'{state.spec.name or "winch"} {event.device}: not configured: {event.detail}')
            return
        d.ready, d.error = True, ''
        d.configurations += 1
        d.configured_at = self.monotonic()
        if event.device == 'encoder':
            use_range(self.core.winches[state.spec.winch_id], event.total_range)
            if not state.reset_pending:
                state.hold = ''
            else:
                self.reset_estimator(state)
        else:
            state.units_per_rad = event.units_per_rad
            if state.fault_text.startswith('drive not configured'):
                self.set_fault(state, '')
            self.apply(state)

    # commands -----------------------------------------------------------------------------

    def command(self, winch_id: int, velocity: float) -> str:
        """A drum_velocity_command; returns the problem ('' when none)."""
        state = self.winches[winch_id]
        problem = ''
        if not math.isfinite(velocity):
            problem = f'non-finite velocity {velocity}'
        elif state.units_per_rad and abs(velocity * state.units_per_rad) > INT32_MAX:
            problem = f'|{velocity}| rad/s exceeds the drive\'s 0x60FF range'
        if problem:
            state.bad_commands += 1
            velocity = 0.0
        state.commands += 1
        state.control.wanted = velocity
        if not state.drive.ready:
            why = f'drive not configured: {state.drive.error or "no answer yet"}'
            if velocity != 0.0:      # a drum that cannot move: say why (auto-init fails)
                self.set_fault(state, why)
            return problem or f'{why}: command not sent'
        self.apply(state)
        return problem

    def apply(self, state: CanopenWinchState) -> None:
        if not state.drive.ready:
            return
        controlword, target = drive_setpoint(state.control, state.units_per_rad)
        try:
            self.master.send_drive(state.spec.winch_id, controlword, target)
        except Exception as exc:  # noqa: BLE001 - closed bus, full buffer
            self.node.send_errors += 1
            self.node.last_error = f'drive command not sent: {exc}'

    def on_fault_reset(self, winch_id: int, request: Trigger.Request,
                       response: Trigger.Response) -> Trigger.Response:
        state = self.winches[winch_id]
        if not state.drive.ready:
            response.success, response.message = False, 'drive not configured'
        elif not state.control.faulted:
            response.success = True
            response.message = f'drive not in fault ({state.control.state})'
        else:
            state.control.wanted = 0.0
            state.control.fault_reset()
            self.apply(state)
            response.success = True
            response.message = 'fault reset sent; drive_fault clears when the drive leaves Fault'
        return response

    def stop(self) -> None:
        """Every exit path: a quick stop to every configured drive."""
        for state in self.winches.values():
            if state.spec.drive_id and state.drive.ready:
                state.control.wanted = 0.0
                try:
                    self.master.send_drive(state.spec.winch_id, CW_QUICK_STOP, 0)
                except Exception:  # noqa: BLE001 - the bus is gone: the drive's watchdog
                    pass

    def close(self) -> None:
        self.master.close()

    # diagnostics --------------------------------------------------------------------------

    def status_of(self, winch_id: int, device: str) -> tuple[int, str, dict[str, Any]] | None:
        """(level override or -1, message, values) of a CANopen device, None if not one."""
        state = self.winches.get(winch_id)
        if state is None or not getattr(state.spec, f'{device}_id', 0):
            return None
        d = getattr(state, device)
        node_id = getattr(state.spec, f'{device}_id')
        values: dict[str, Any] = {'node_id': node_id, 'configured': d.ready,
                                  'configurations': d.configurations, 'restarts': d.restarts,
                                  'last_emcy': d.last_emcy, 'config_error': d.error}
        level, message = -1, ''
        if device == 'encoder':
            values.update(pdo_lost=state.gaps.lost, pdo_out_of_order=state.gaps.out_of_order,
                          held_frames=state.held_frames, held=state.hold)
            if state.hold and d.ready:
                level, message = 2 if state.reset_pending else 1, state.hold
        else:
            values.update(cia402_state=state.control.state, commands=state.commands,
                          bad_commands=state.bad_commands, fault=state.fault_text,
                          statusword=state.control.statusword or 0)
            if state.fault_text:
                level, message = 2, state.fault_text
        if not d.ready:
            level = 2
            message = f'not configured: {d.error}' if d.error else 'configuring'
            if state.hold:
                message += f'; {state.hold}'
        return level, message, values


def use_range(winch: Any, total_range: int) -> None:
    """A configured encoder's 0x6002: its winch unwraps the position modulo that range."""
    if winch.unwrapper.modulus != total_range:
        winch.unwrapper = CounterUnwrapper(total_range)


def drive_setpoint(control: DriveControl, units_per_rad: float) -> tuple[int, int]:
    """(controlword, 0x60FF target in drive units) for the drive's state and the wish."""
    controlword, run = control.controlword()
    return controlword, int(round(control.wanted * units_per_rad)) if run else 0


def reception_ns(now_ns: int, wall: float, timestamp: float) -> int:
    """The node-clock time a frame was received: now, minus how long it waited since the
    interface timestamped it (when that timestamp is plausible)."""
    waited = wall - timestamp
    return now_ns - int(waited * 1e9) if 0.0 <= waited < 1.0 else now_ns
