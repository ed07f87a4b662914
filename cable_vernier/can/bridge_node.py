"""``can_bridge``: one node per CAN bus, serving one or several winches.

Opens a python-can bus from parameters, decodes the winch devices' frames with the DBC, and
publishes, in each winch's namespace, ``joint_states`` (sensor_msgs/JointState, the drum
angle) and ``color_readings`` (sensor_msgs/Image, one row per sensor, rgb8 or mono8) exactly
as winch_sim does, stamped at reception with the node clock. ``drum_velocity_command``
(std_msgs/Float64, rad/s) is encoded into the drive's command frame.

Threads: a reader thread blocks in ``bus.recv`` and puts frames into a thread-safe queue,
then triggers a guard condition; the executor drains the queue (rclpy objects are only
touched from the executor). Faults (bus errors, bus-off, silent devices) go to /diagnostics,
the bus is reopened with exponential back-off; nothing here lets an exception out of a
callback.
"""
from __future__ import annotations

import queue
import sys
import time
from typing import Any, Sequence

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
import can
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64

from cable_vernier.can.bridge import (AngleOut, BridgeCore, BusEvent, ColoursOut, WinchSpec)
from cable_vernier.can.canopen_bridge import CanopenSide, EVENTS as CANOPEN_EVENTS, reception_ns
from cable_vernier.can.canopen_devices import eds_path
from cable_vernier.can.canopen_master import CanopenWinch, cob_ids
from cable_vernier.can.bridge_parameters import PARAMETERS
from cable_vernier.can.bus_reader import BusReader
from cable_vernier.can.codec import CanCodec
from cable_vernier.config_file import load_config
from cable_vernier.core.errors import ConfigError
from cable_vernier.pipeline.diagnostics import diagnostic_status, ERROR, OK, WARN
from cable_vernier.ros.params import declare_all
from cable_vernier.ros.runner import run_nodes

DRAIN_BATCH = 2000


class CanBridgeNode(Node):
    """The bridge between one CAN bus and the winches' ROS topics."""

    def __init__(self, node_name: str = 'can_bridge', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.p = self.declare_parameters_checked()
        self.codec = CanCodec(self.p['dbc'] or None, self.p['dbc_mapping'] or None)
        specs, canopen_winches = self.winch_specs()
        self.core = BridgeCore(self.codec, specs,
                               heartbeat_period=self.p['heartbeat_period'],
                               heartbeat_tolerance=self.p['heartbeat_tolerance'])
        self.frames: queue.SimpleQueue = queue.SimpleQueue()
        self.send_errors = 0
        self.last_error = ''
        self.canopen: CanopenSide | None = None
        if canopen_winches:
            check_cob_ids(self.codec, specs, canopen_winches)
            self.canopen = CanopenSide(self, self.core, canopen_winches,
                                       self.p['canopen_heartbeat_period'],
                                       self.p['encoder_restart_service'], time.monotonic)
        self.joint_pubs: dict[str, Any] = {}
        self.colour_pubs: dict[str, Any] = {}
        self.commanded: set[str] = set()
        for name in self.core.by_name:
            prefix = f'{name}/' if name else ''
            self.joint_pubs[name] = self.create_publisher(JointState, prefix + 'joint_states',
                                                          100)
            self.colour_pubs[name] = self.create_publisher(Image, prefix + 'color_readings',
                                                           100)
            self.create_subscription(Float64, prefix + 'drum_velocity_command',
                                     lambda msg, n=name: self.on_command(n, msg), 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.pending = False
        self.guard = self.create_guard_condition(self.drain)
        self.bus: can.BusABC | None = None
        self.reader: BusReader | None = None
        self.bus_state = 'closed'
        self.bus_detail = ''
        self.reconnects = 0
        self.open_failures = 0
        self.backoff = self.p['reconnect_min']
        self.next_attempt = 0.0
        self.overflow_before = 0
        self.canopen_errors_before = 0
        self.published = {'joint_states': 0, 'color_readings': 0}
        self.commands_not_sent = 0
        self.last_diagnostics = 0.0
        self.last_frame = time.monotonic()
        self.silence_backoff = self.p['reconnect_min']
        self.next_silence_reopen = 0.0
        self.silence_reopens = 0
        self.open_bus()
        if self.canopen is not None:
            try:
                self.start_canopen()
            except Exception:
                self.close_bus()
                self.canopen.close()
                raise
        self.create_timer(0.1, self.maintain)

    def start_canopen(self) -> None:
        """Configure every CANopen device, waiting up to canopen_startup_timeout: a device
        that is not the one configured (wrong profile, resolution) stops the node here."""
        side = self.canopen
        side.start()
        deadline = time.monotonic() + self.p['canopen_startup_timeout']
        while time.monotonic() < deadline:
            self.drain()
            devices = list(side.devices())
            if all(d.ready or d.permanent for _, _, d in devices):
                break
            time.sleep(0.005)
        for state, device, d in side.devices():
            if d.permanent:
                raise ConfigError(f'canopen_{device}_ids', d.error)
            if not d.ready:
                self.get_logger().warning(f'{state.spec.name or "winch"} {device} (node '
                                          f'{getattr(state.spec, device + "_id")}) not '
                                          f'configured yet: {d.error or "no answer"}; retrying')

    # parameters ---------------------------------------------------------------------------

    def declare_parameters_checked(self) -> dict[str, Any]:
        values = declare_all(self, PARAMETERS)
        if values['reconnect_max'] < values['reconnect_min']:
            raise ConfigError('reconnect_max', 'must not be below reconnect_min')
        return values

    def winch_specs(self) -> tuple[list[WinchSpec], list[CanopenWinch]]:
        names, ids, files = self.p['winches'], self.p['winch_ids'], self.p['config_files']
        per_winch = {}
        for key in ('canopen_encoder_ids', 'canopen_drive_ids', 'canopen_encoder_eds',
                    'canopen_drive_eds'):
            value = self.p[key]
            if key.endswith('_ids') and value == [0]:
                value = [0] * len(names)
            if key.endswith('_eds') and len(value) == 1:
                value = value * len(names)
            if len(value) != len(names):
                raise ConfigError(key, f'{len(value)} entries for {len(names)} winches')
            per_winch[key] = value
        if len(ids) != len(names):
            raise ConfigError('winch_ids', f'{len(ids)} ids for {len(names)} winches')
        if len(files) not in (1, len(names)):
            raise ConfigError('config_files', f'{len(files)} files for {len(names)} winches '
                              '(give one for all, or one per winch)')
        specs, canopen_winches = [], []
        for index, (name, winch_id) in enumerate(zip(names, ids)):
            source = files[index if len(files) > 1 else 0]
            try:
                config = load_config(source)
            except ConfigError as exc:
                raise ConfigError('config_files', f'{source}: {exc}') from None
            encoder_id = per_winch['canopen_encoder_ids'][index]
            drive_id = per_winch['canopen_drive_ids'][index]
            # a device on CANopen has no DBC heartbeat: its NMT heartbeat is consumed instead
            devices = tuple(d for d in self.p['devices']
                            if not (d == 'encoder' and encoder_id or d == 'drive' and drive_id))
            specs.append(WinchSpec(name.strip('/'), winch_id, config.mast.sensors,
                                   config.drum.counts_per_rev, devices))
            if encoder_id or drive_id:
                canopen_winches.append(CanopenWinch(
                    winch_id, name.strip('/'), config.drum.counts_per_rev, encoder_id,
                    eds_path(per_winch['canopen_encoder_eds'][index], 'cia406_encoder.eds'),
                    drive_id, eds_path(per_winch['canopen_drive_eds'][index],
                                       'cia402_drive.eds')))
        return specs, canopen_winches

    # the bus ------------------------------------------------------------------------------

    def open_bus(self) -> None:
        """Open (or reopen) the bus and start its reader; on failure retry after back-off."""
        try:
            kwargs: dict[str, Any] = {'interface': self.p['interface'],
                                      'channel': self.p['channel']}
            if self.p['bitrate']:
                kwargs['bitrate'] = self.p['bitrate']
            bus = can.Bus(**kwargs)
        except Exception as exc:  # noqa: BLE001 - python-can raises many types here
            self.open_failures += 1
            self.bus_down(f'cannot open {self.p["interface"]} {self.p["channel"]}: {exc}')
            return
        self.bus = bus
        master = self.canopen.master if self.canopen is not None else None
        if master is not None:
            master.attach(bus)
        self.reader = BusReader(bus, self.frames, self.wake, self.p['queue_limit'], master)
        self.reader.start()
        self.bus_state = 'up'
        self.bus_detail = ''
        self.backoff = self.p['reconnect_min']
        self.last_frame = time.monotonic()     # the silence check starts now
        self.core.reset_streams()
        self.get_logger().info(f'CAN bus {self.p["interface"]} {self.p["channel"]} open')

    def close_bus(self) -> None:
        reader, bus = self.reader, self.bus
        self.reader, self.bus = None, None
        if self.canopen is not None:
            self.canopen.master.attach(None)
        if reader is not None:
            reader.stopping.set()
            self.overflow_before += reader.overflow
            self.canopen_errors_before += reader.canopen_errors
            reader.join(timeout=1.0)
        if bus is not None:
            try:
                bus.shutdown()
            except Exception as exc:  # noqa: BLE001 - closing a broken bus may fail too
                self.get_logger().debug(f'bus shutdown: {exc}')

    def bus_down(self, reason: str) -> None:
        """Close the bus, report it, and schedule a reconnection after the back-off delay."""
        self.close_bus()
        self.last_error = reason
        self.bus_state = 'down'
        self.next_attempt = time.monotonic() + self.backoff
        self.get_logger().warning(f'{reason}; retrying in {self.backoff:.2f} s')
        self.backoff = min(self.backoff * 2.0, self.p['reconnect_max'])
        self.publish_diagnostics()

    def maintain(self) -> None:
        """10 Hz: backstop drain, reconnection when due, heartbeat checks, diagnostics."""
        self.drain()
        now = time.monotonic()
        if self.bus_state == 'down' and now >= self.next_attempt:
            self.reconnects += 1
            self.open_bus()
        self.check_silence(now)
        silent = self.core.check_heartbeats()
        for health in silent:
            self.get_logger().warning(f'{health.winch or "winch"} {health.device}: no '
                                      'heartbeat')
            if self.canopen is not None:
                self.canopen.silent(health)
        if self.canopen is not None:
            self.canopen.maintain()
        if silent or now - self.last_diagnostics >= self.p['diagnostics_period']:
            self.publish_diagnostics()

    def silence_limit(self) -> float:
        """No frame at all for this long means the bus (not one device) has a problem."""
        periods = [h.period or h.default_period for h in self.core.devices.values()]
        return self.core.heartbeat_tolerance * max(periods, default=self.p['heartbeat_period'])

    def check_silence(self, now: float) -> None:
        """Every device silent: reopen the bus at once (no down window, so commands still go
        out), again after a delay that doubles up to reconnect_max while it stays silent."""
        if self.bus_state != 'up' or not self.core.devices:
            return
        quiet = now - self.last_frame
        if quiet <= self.silence_limit() or now < self.next_silence_reopen:
            return
        self.silence_reopens += 1
        self.reconnects += 1
        self.get_logger().warning(f'no frame on the bus for {quiet:.2f} s: reopening it')
        self.close_bus()
        self.open_bus()
        self.next_silence_reopen = now + self.silence_backoff
        self.silence_backoff = min(self.silence_backoff * 2.0, self.p['reconnect_max'])

    # frames -------------------------------------------------------------------------------

    def post(self, item: Any) -> None:
        """From any thread (the CANopen callbacks): an item for the executor."""
        self.frames.put(item)
        self.wake()

    def wake(self) -> None:
        # Called from the reader thread; trigger() is thread-safe. One trigger per batch.
        if not self.pending:
            self.pending = True
            try:
                self.guard.trigger()
            except Exception:  # noqa: BLE001 - the node is being destroyed
                pass

    def drain(self) -> None:
        self.pending = False
        now_ns = self.get_clock().now().nanoseconds
        wall = time.time()
        for count in range(DRAIN_BATCH):
            try:
                item = self.frames.get_nowait()
            except queue.Empty:
                if count:
                    self.heard()
                return
            if isinstance(item, Exception):
                self.core.counters['bus_errors'] += 1
                self.bus_down(f'bus error: {type(item).__name__}: {item}')
                continue
            try:
                if isinstance(item, CANOPEN_EVENTS):
                    out = self.canopen.handle(item, now_ns, wall)
                    if out is not None:
                        self.publish_angle(out, int(round(out.stamp * 1e9)))
                    continue
                self.handle_frame(item, now_ns, wall)
            except Exception as exc:  # noqa: BLE001 - a bad frame never stops the bridge
                self.core.counters['handler_errors'] += 1
                what = f'frame 0x{item.arbitration_id:x}' if isinstance(item, can.Message) \
                    else type(item).__name__
                self.get_logger().error(f'{what} not handled: {exc}')
        self.heard()
        self.wake()   # more than one batch waiting: come back after other callbacks

    def heard(self) -> None:
        self.last_frame = time.monotonic()
        self.silence_backoff = self.p['reconnect_min']

    def handle_frame(self, message: can.Message, now_ns: int, wall: float) -> None:
        stamp_ns = reception_ns(now_ns, wall, message.timestamp)
        out = self.core.handle(message.arbitration_id, bytes(message.data), stamp_ns * 1e-9,
                               message.is_extended_id, message.is_remote_frame,
                               message.is_error_frame)
        if out is None:
            return
        if isinstance(out, AngleOut):
            self.publish_angle(out, stamp_ns)
        elif isinstance(out, ColoursOut):
            self.colour_pubs[out.winch].publish(colours_message(out, self.p['frame_id']))
            self.published['color_readings'] += 1
        elif isinstance(out, BusEvent):
            self.bus_event(out)

    def publish_angle(self, out: AngleOut, stamp_ns: int) -> None:
        self.joint_pubs[out.winch].publish(angle_message(out, stamp_ns, self.p['drum_joint']))
        self.published['joint_states'] += 1

    def bus_event(self, event: BusEvent) -> None:
        self.core.counters[f'bus_event_{event.kind}'] += 1
        if event.kind == 'bus_off':
            self.bus_down(f'bus-off: {event.detail}')
        elif event.kind == 'restarted':
            self.bus_detail = ''
        else:
            self.bus_detail = event.detail
            self.last_error = event.detail

    # commands -----------------------------------------------------------------------------

    def on_command(self, winch: str, msg: Float64) -> None:
        side = self.canopen
        winch_id = self.core.by_name[winch].spec.winch_id
        if side is not None and winch_id in side.winches and side.winches[winch_id].spec.drive_id:
            problem = side.command(winch_id, float(msg.data))
            if problem:
                self.commands_not_sent += problem.startswith('drive not configured')
                self.get_logger().warning(f'{winch or "winch"}: {problem}',
                                          throttle_duration_sec=1.0)
            return
        if not self.codec.has('DriveVelocityCommand'):
            self.commands_not_sent += 1
            self.get_logger().warning(f'{winch or "winch"}: the DBC mapping has no '
                                      'drive_velocity role: command not sent',
                                      throttle_duration_sec=5.0)
            return
        arbitration_id, data, extended, problem = self.core.command(winch, float(msg.data))
        if problem:
            self.get_logger().warning(f'{winch or "winch"}: {problem}: sending a stop')
        self.commanded.add(winch)
        self.send(can.Message(arbitration_id=arbitration_id, data=data,
                              is_extended_id=extended))

    def send(self, message: can.Message) -> bool:
        bus = self.bus
        if bus is None:
            self.commands_not_sent += 1
            return False
        try:
            bus.send(message, timeout=0.01)
            return True
        except Exception as exc:  # noqa: BLE001 - full buffers, closed bus, ...
            self.send_errors += 1
            self.last_error = f'send failed: {exc}'
            return False

    def stop(self) -> None:
        """Command a stop to every drive this bridge has commanded, then close the bus."""
        if self.canopen is not None:
            self.canopen.stop()
        for winch in sorted(self.commanded) if self.codec.has('DriveVelocityCommand') else ():
            arbitration_id, data, extended, _ = self.core.command(winch, 0.0)
            self.send(can.Message(arbitration_id=arbitration_id, data=data,
                                  is_extended_id=extended))
        self.close_bus()

    def destroy_node(self) -> None:
        self.close_bus()
        if self.canopen is not None:
            self.canopen.close()
        super().destroy_node()

    # diagnostics --------------------------------------------------------------------------

    def overflow(self) -> int:
        return self.overflow_before + (self.reader.overflow if self.reader else 0)

    def bus_status(self) -> DiagnosticStatus:
        c = self.core.counters
        if self.bus_state != 'up':
            level, message = ERROR, f'bus {self.bus_state}: {self.last_error}'
        elif time.monotonic() - self.last_frame > self.silence_limit():
            level, message = WARN, (f'no frame for {time.monotonic() - self.last_frame:.1f} s '
                                    f'(reopened {self.silence_reopens} times)')
        elif self.bus_detail:
            level, message = WARN, self.bus_detail
        else:
            level, message = OK, 'bus up'
        values = {'interface': self.p['interface'], 'channel': self.p['channel'],
                  'state': self.bus_state, 'reconnects': self.reconnects,
                  'open_failures': self.open_failures, 'silence_reopens': self.silence_reopens,
                  'frames': c['frames'],
                  'decoded': self.codec.decoded, 'unknown_id': c['unknown_id'],
                  'wrong_length': c['wrong_length'], 'out_of_range': c['out_of_range'],
                  'remote_frame': c['remote_frame'], 'undecodable': c['undecodable'],
                  'unconfigured_winch': c['unconfigured_winch'],
                  'error_frames': c['error_frames'], 'bus_off': c['bus_off'],
                  'bus_errors': c['bus_errors'], 'queue_overflow': self.overflow(),
                  'canopen_errors': self.canopen_errors_before + (
                      self.reader.canopen_errors if self.reader else 0),
                  'send_errors': self.send_errors, 'commands_not_sent': self.commands_not_sent,
                  'published_joint_states': self.published['joint_states'],
                  'published_color_readings': self.published['color_readings'],
                  'last_error': self.last_error, 'dbc': self.codec.path}
        return status(level, f'{self.get_fully_qualified_name()}: bus', message,
                      f'{self.p["interface"]}:{self.p["channel"]}', values)

    def device_statuses(self) -> list[DiagnosticStatus]:
        now = time.monotonic()
        result = []
        for (winch_id, device), health in sorted(self.core.devices.items()):
            winch = self.core.winches[winch_id]
            level, message = health.level_and_message(now, self.core.heartbeat_tolerance)
            values: dict[str, Any] = {
                'winch_id': winch_id, 'heartbeats': health.heartbeats,
                'heartbeat_period': health.period or 0.0, 'state': health.state_name,
                'error': health.error_name, 'timeouts': health.timeouts}
            counters = winch.counters
            if device == 'encoder':
                values.update(frames=winch.encoder_frames,
                              frames_lost=counters['encoder_frames_lost'],
                              counter_wraps=winch.unwrapper.wraps,
                              angle=winch.angle if winch.angle is not None else float('nan'))
            elif device == 'colour':
                values.update(cycles=winch.colour_cycles,
                              incomplete_cycles=counters['incomplete_cycle'],
                              duplicate_sensor=counters['duplicate_sensor'],
                              sensor_out_of_range=counters['sensor_out_of_range'],
                              mode_mismatch=counters['mode_mismatch'],
                              sensor_faults=' '.join(str(int(n)) for n in winch.colours.faults))
                if winch.colours.faults.any() and level == 0:
                    level, message = 1, 'sensor fault reported'
            else:
                values.update(commands=counters['commands'], bad_commands=counters['bad_command'])
            own = self.canopen.status_of(winch_id, device) if self.canopen else None
            if own is not None:
                override, text, extra = own
                values.update(extra)
                if override >= level:
                    level, message = override, text
            label = winch.spec.name or self.get_namespace().strip('/') or 'winch'
            result.append(status(level, f'{self.get_fully_qualified_name()}: {label}/{device}',
                                 message, f'{self.p["interface"]}:{self.p["channel"]}:'
                                 f'0x{health.arbitration_id:03x}', values))
        return result

    def publish_diagnostics(self) -> None:
        self.last_diagnostics = time.monotonic()
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.bus_status()] + self.device_statuses()
        try:
            self.diag_pub.publish(msg)
        except Exception as exc:  # noqa: BLE001 - during shutdown
            self.get_logger().debug(f'diagnostics not published: {exc}')


def check_cob_ids(codec: CanCodec, specs: list[WinchSpec],
                  canopen_winches: list[CanopenWinch]) -> None:
    """No CANopen device may use an ID the DBC gives a served winch (two senders, one ID)."""
    taken = {}
    for spec in specs:
        for name in codec.messages:
            taken[codec.arbitration_id(name, spec.winch_id)] = f'{name} of winch {spec.winch_id}'
    for w in canopen_winches:
        for device, node_id in (('encoder', w.encoder_id), ('drive', w.drive_id)):
            for cob in sorted(cob_ids(node_id)) if node_id else ():
                if cob in taken and not codec.is_extended(taken[cob].split()[0]):
                    raise ConfigError(f'canopen_{device}_ids', f'node-ID {node_id} uses COB-ID '
                                      f'0x{cob:03x}, the DBC ID of {taken[cob]} '
                                      f'({codec.path}): choose another node-ID')


def angle_message(out: AngleOut, stamp_ns: int, drum_joint: str) -> JointState:
    """The ``joint_states`` of one decoded encoder sample (also the lockstep demo's)."""
    msg = JointState()
    msg.header.stamp = stamp_msg(stamp_ns)
    msg.name = [drum_joint]
    msg.position = [out.angle]
    msg.velocity = [out.velocity]
    msg.effort = [0.0]
    return msg


def colours_message(out: ColoursOut, frame_id: str) -> Image:
    """The ``color_readings`` of one complete colour cycle (also the lockstep demo's)."""
    image = Image()
    image.header.stamp = stamp_msg(int(round(out.stamp * 1e9)))
    image.header.frame_id = frame_id
    image.height = int(out.readings.shape[0])
    image.width = 1
    image.encoding = out.encoding
    image.is_bigendian = 0
    image.step = 3 if out.encoding == 'rgb8' else 1
    image.data = out.readings.tobytes()
    return image


def stamp_msg(nanoseconds: int):
    from builtin_interfaces.msg import Time
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def status(level: int, name: str, message: str, hardware_id: str,
           values: dict[str, Any]) -> DiagnosticStatus:
    return diagnostic_status(DiagnosticStatus, KeyValue, level, name, message,
                             hardware_id, values)


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``can_bridge``: spin the bridge until Ctrl-C or SIGTERM (then stop())."""
    return run_nodes('can_bridge', lambda: [CanBridgeNode()], args=args)


if __name__ == '__main__':
    sys.exit(main())
