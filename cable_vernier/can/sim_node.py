"""``CanSimNode``: winch_sim whose encoder, colour sensors and drive sit on a CAN bus.

The same parameters and simulator as ``cable_vernier.ros.sim_node.SimNode`` (geometry,
scenario, ``sim.*``, rate, command_timeout), but the simulated hardware talks CAN like a real
winch: every step it sends the encoder, colour and heartbeat frames of
``cable_vernier.can.devices`` onto the bus, and the drum obeys DriveVelocityCommand frames
(not the drum_velocity_command topic). Only the ground truth ``true_cable_length`` is still
published as a topic (no real winch knows it). A ``can_bridge`` on the same bus turns the
frames back into joint_states / color_readings.
"""
from __future__ import annotations

from typing import Any

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
import can
from rcl_interfaces.msg import ParameterDescriptor

from cable_vernier.can.canopen_devices import (SimulatedCanopenDevices, SimulatedDrive402,
                                               SimulatedEncoder406)
from cable_vernier.can.codec import CanCodec, DEVICES, WINCH_ID_SPAN
from cable_vernier.can.devices import SimulatedCanDevices, SimulatedWinch
from cable_vernier.core.errors import ConfigError
from cable_vernier.ros.sim_node import SimNode, truth_message

CAN_PARAMETERS: dict[str, tuple[Any, str]] = {
    'can.interface': ('virtual', 'python-can interface of the simulated devices'),
    'can.channel': ('cable_vernier', 'python-can channel of the simulated devices'),
    'can.winch_id': (0, 'winch id of this winch on the bus (0..15)'),
    'can.dbc': ('', 'DBC file (empty: the one the mapping names)'),
    'can.dbc_mapping': ('', 'DBC mapping YAML (empty: config/cable_vernier_mapping.yaml)'),
    'can.heartbeat_period': (0.2, 'heartbeat period of every device (s)'),
    'can.colour_every': (1, 'a colour cycle every N simulation steps'),
    'can.counter_offset': (0, 'encoder counter value at drum angle 0 (counts)'),
    'can.protocol': ('dbc', "'dbc': every device sends the DBC's frames; 'canopen': the "
                     'encoder is a CiA 406 and the drive a CiA 402 CANopen device (the colour '
                     'board stays on the DBC)'),
    'can.encoder_node_id': (0, 'CANopen node-ID of the encoder (0: 0x40 + winch id)'),
    'can.drive_node_id': (0, 'CANopen node-ID of the drive (0: 0x50 + winch id)'),
    'can.encoder_eds': ('', 'EDS of the simulated encoder ("": config/cia406_encoder.eds)'),
    'can.drive_eds': ('', 'EDS of the simulated drive ("": config/cia402_drive.eds)'),
}
CANOPEN_ENCODER_BASE, CANOPEN_DRIVE_BASE = 0x40, 0x50


class CanSimNode(SimNode):
    """A simulated winch whose sensors and drive are CAN devices."""

    def __init__(self, node_name: str = 'can_winch_sim', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        # The hardware of this winch is on the bus: no sensor topics, no command topic.
        self.destroy_publisher(self.joint_pub)
        self.destroy_publisher(self.colour_pub)
        for subscription in list(self.subscriptions):
            if subscription.topic_name.endswith('drum_velocity_command'):
                self.destroy_subscription(subscription)
        self.can_p = {}
        overrides = getattr(self, '_parameter_overrides', {})
        for name, (default, text) in CAN_PARAMETERS.items():
            value = overrides[name].value if name in overrides else default
            if type(value) is not type(default):
                raise ConfigError(name, f'must be a {type(default).__name__} (got {value!r})')
            self.declare_parameter(name, value, ParameterDescriptor(
                description=text, read_only=True), ignore_override=True)
            self.can_p[name] = value
        winch_id = self.can_p['can.winch_id']
        if not 0 <= winch_id < WINCH_ID_SPAN:
            raise ConfigError('can.winch_id', f'must be in 0..{WINCH_ID_SPAN - 1}')
        if self.can_p['can.heartbeat_period'] <= 0 or self.can_p['can.colour_every'] < 1:
            raise ConfigError('can.heartbeat_period', 'must be positive (and colour_every >= 1)')
        protocol = self.can_p['can.protocol']
        if protocol not in ('dbc', 'canopen'):
            raise ConfigError('can.protocol', f"must be 'dbc' or 'canopen' (got {protocol!r})")
        self.shared_key = (self.can_p['can.interface'], self.can_p['can.channel'],
                           self.can_p['can.dbc'], self.can_p['can.dbc_mapping'], protocol)
        self.devices = shared_devices(self.shared_key)
        self.encoder = self.drive = None
        try:
            self.winch = self.devices.add(SimulatedWinch(
                winch_id, self.sim, self.config.drum.counts_per_rev, self.config.mast.sensors,
                colour_every=self.can_p['can.colour_every'],
                heartbeat_period=self.can_p['can.heartbeat_period'],
                command_timeout=self.p['command_timeout'],
                counter_offset=self.can_p['can.counter_offset'],
                devices=('colour',) if protocol == 'canopen' else DEVICES))
            if protocol == 'canopen':
                self.add_canopen_devices(winch_id)
        except ConfigError as exc:
            release_devices(self.shared_key, -1)   # closes the bus if nobody else uses it
            raise ConfigError('can.winch_id', exc.message) from None

    def add_canopen_devices(self, winch_id: int) -> None:
        co = self.devices.canopen
        encoder_id = self.can_p['can.encoder_node_id'] or CANOPEN_ENCODER_BASE + winch_id
        drive_id = self.can_p['can.drive_node_id'] or CANOPEN_DRIVE_BASE + winch_id
        for node_id in (encoder_id, drive_id):
            if node_id in co.devices or not 1 <= node_id <= 127:
                raise ConfigError('can.encoder_node_id', f'node-ID {node_id} taken or not in '
                                  '1..127')
        self.encoder = co.add(SimulatedEncoder406(
            co.network, encoder_id, self.config.drum.counts_per_rev,
            self.can_p['can.encoder_eds'], counter_offset=self.can_p['can.counter_offset']))
        self.drive = co.add(SimulatedDrive402(co.network, drive_id, self.can_p['can.drive_eds'],
                                              command_timeout=self.p['command_timeout']))
        self.encoder.boot()
        self.drive.boot()

    def advance(self, now: float) -> None:
        """One step over the whole time since the last tick: the devices send one set of
        frames per tick, and the bridge stamps them on arrival, so a burst of catch-up frames
        would look like an encoder jump; a late tick is one longer step instead."""
        dt = now - self.sim_time
        if dt < self.dt * 0.5:
            return
        self.sim_time = now
        previous = self.sample
        if self.drive is None:
            self.devices.receive_commands()
        else:   # the CiA 402 drive decides the drum's velocity
            self.winch.command = self.drive.step(dt)
            self.winch.command_time = self.winch.time
        sample = self.devices.step_winch(self.winch, dt)
        if self.encoder is not None:
            self.encoder.update(float(sample.angle))
        self.sample = sample
        self.truth_pub.publish(truth_message(self.get_clock().now().to_msg(),
                                             self.p['cable_name'], previous, sample, dt))

    def stop(self) -> None:
        self.winch.command = 0.0
        self.winch.command_time = None

    def destroy_node(self) -> None:
        for device in (self.encoder, self.drive):
            if device is not None:
                self.devices.canopen.remove(device.node_id)
        release_devices(self.shared_key, self.winch.winch_id)
        super().destroy_node()


# The CanSimNodes of one process share one bus per (interface, channel, dbc): on the virtual
# interface every receiver costs a deep copy of every frame, so one device-side bus instead
# of one per winch keeps a 4-winch demo within real time.
SHARED: dict[tuple[str, ...], SimulatedCanDevices] = {}


def shared_devices(key: tuple[str, ...]) -> SimulatedCanDevices:
    devices = SHARED.get(key)
    if devices is None:
        interface, channel, dbc, mapping, protocol = key
        codec = CanCodec(dbc or None, mapping or None)
        # python-can's virtual bus then keeps the devices' timestamps (one per step) instead
        # of stamping each frame as it is sent (not under CANopen: its frames carry none)
        keep = {'preserve_timestamps': True} if interface == 'virtual' and \
            protocol == 'dbc' else {}
        try:
            bus = can.Bus(interface=interface, channel=channel, **keep)
        except Exception as exc:  # noqa: BLE001 - python-can raises many types here
            raise ConfigError('can.interface', f'cannot open {interface} {channel}: '
                              f'{exc}') from None
        devices = SHARED[key] = SimulatedCanDevices(bus, codec)
        # CANopen: a canopen.Network (its can.Notifier) takes every received frame; the DBC
        # devices then only send
        devices.canopen = SimulatedCanopenDevices(bus) if protocol == 'canopen' else None
    return devices


def release_devices(key: tuple[str, ...], winch_id: int) -> None:
    devices = SHARED.get(key)
    if devices is None:
        return
    devices.remove(winch_id)
    if not devices.winches:
        del SHARED[key]
        if devices.canopen is not None:
            devices.canopen.close()      # also shuts the bus down
            return
        try:
            devices.bus.shutdown()
        except Exception:  # noqa: BLE001 - already closed
            pass
