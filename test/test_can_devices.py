"""Simulated CAN devices driven by the core winch simulator, on python-can's virtual bus,
decoded by the bridge logic on another bus instance: the angles and colour readings that come
out are exactly the simulator's (through the encoder counter's wrap-around), and the drive
obeys command frames and stops on its own when they cease."""
import math
import uuid

import can
import numpy as np
import pytest

from cable_vernier.can.bridge import AngleOut, BridgeCore, ColoursOut, WinchSpec
from cable_vernier.can.codec import CanCodec
from cable_vernier.can.devices import SimulatedCanDevices, SimulatedWinch, simulated_winch
from cable_vernier.config_file import load_config
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.simulator import SimScenario, WinchSimulator

CONFIG = load_config('paper29')
DT = 0.01


def buses():
    channel = f'devices-{uuid.uuid4()}'
    return (can.Bus(interface='virtual', channel=channel),
            can.Bus(interface='virtual', channel=channel))


def drain(bus, core):
    out = []
    message = bus.recv(0.0)
    while message is not None:
        result = core.handle(message.arbitration_id, bytes(message.data), message.timestamp,
                             message.is_extended_id, message.is_remote_frame,
                             message.is_error_frame)
        if result is not None:
            out.append(result)
        message = bus.recv(0.0)
    return out


def test_bridge_logic_gets_exactly_what_the_simulator_produced():
    device_bus, bridge_bus = buses()
    try:
        codec = CanCodec()
        devices = SimulatedCanDevices(device_bus, codec)
        scenario = SimScenario.from_mapping({'seed': 5, 'initial_length': 20.0})
        reference = WinchSimulator(CONFIG, scenario, seed=5)
        # a counter that starts 2 revolutions below its wrap: the wrap happens on the way
        winch = devices.add(simulated_winch(2, CONFIG, scenario, seed=5,
                                            counter_offset=2 ** 32 - 2 * 4096))
        core = BridgeCore(codec, [WinchSpec('w2', 2, CONFIG.mast.sensors, 4096)])
        command_id, command = codec.encode_command(2, 6.0)   # paying out at 6 rad/s
        angles, images, expected_angles, expected_rgb = [], [], [], []
        for step in range(300):
            if step % 20 == 0:
                bridge_bus.send(can.Message(arbitration_id=command_id, data=command,
                                            is_extended_id=False))
            devices.step(DT)
            sample = reference.step(DT, 6.0)
            expected_angles.append(sample.angle)
            expected_rgb.append(sample.rgb.copy())
            for out in drain(bridge_bus, core):
                (angles if isinstance(out, AngleOut) else images).append(out)
        assert winch.commands_received == 15
        # the bridge reads the first count as signed: 2 revolutions below zero
        assert [a.angle for a in angles] == pytest.approx(
            [s - 2 * 2 * math.pi for s in expected_angles], abs=1e-9)
        assert expected_angles[-1] > 2 * 2 * math.pi          # went through the wrap
        assert core.winches[2].unwrapper.wraps == 1
        assert all(isinstance(i, ColoursOut) and i.encoding == 'rgb8' for i in images)
        assert len(images) == 300
        for got, want in zip(images, expected_rgb):
            np.testing.assert_array_equal(got.readings, want)
        assert angles[-1].velocity == pytest.approx(6.0, abs=1e-3)
    finally:
        device_bus.shutdown()
        bridge_bus.shutdown()


def test_drive_stops_when_commands_cease_and_class_mode_sends_ids():
    device_bus, bridge_bus = buses()
    try:
        codec = CanCodec()
        devices = SimulatedCanDevices(device_bus, codec)
        scenario = SimScenario.from_mapping({'seed': 1, 'initial_length': 20.0,
                                             'sensors': {'rgb_noise': 0.0}})
        winch = devices.add(simulated_winch(0, CONFIG, scenario, seed=1, colour_mode='class',
                                            command_timeout=0.5))
        core = BridgeCore(codec, [WinchSpec('', 0, CONFIG.mast.sensors, 4096)])
        command_id, command = codec.encode_command(0, -8.0)
        bridge_bus.send(can.Message(arbitration_id=command_id, data=command,
                                    is_extended_id=False))
        outputs = []
        for _ in range(200):                 # 2 s: 0.5 s commanded, then the timeout
            devices.step(DT)
            outputs += drain(bridge_bus, core)
        assert winch.simulator.omega == 0.0
        angles = [o.angle for o in outputs if isinstance(o, AngleOut)]
        assert angles[-1] < -1.0 and angles[-1] == angles[-50]   # moved, then stopped
        classes = [o for o in outputs if isinstance(o, ColoursOut)]
        assert classes and all(o.encoding == 'mono8' for o in classes)
        seen = set(np.concatenate([o.readings for o in classes]).tolist())
        assert seen - {0} and seen <= {0} | {c.id for c in CONFIG.palette}
    finally:
        device_bus.shutdown()
        bridge_bus.shutdown()


def test_silent_faulty_and_erroring_devices():
    device_bus, bridge_bus = buses()
    try:
        codec = CanCodec()
        devices = SimulatedCanDevices(device_bus, codec)
        winch = devices.add(simulated_winch(1, CONFIG, SimScenario(), heartbeat_period=0.05))
        core = BridgeCore(codec, [WinchSpec('w', 1, CONFIG.mast.sensors, 4096)])
        winch.silent.add('encoder')
        winch.faulty_sensors.add(3)
        winch.errors['drive'] = 2
        for _ in range(20):
            devices.step(DT)
            drain(bridge_bus, core)
        assert core.winches[1].encoder_frames == 0
        assert core.devices[(1, 'encoder')].heartbeats == 0
        assert core.devices[(1, 'colour')].heartbeats == 4
        assert core.devices[(1, 'drive')].error_name == 'overtemperature'
        assert core.winches[1].colours.faults.tolist() == [0, 0, 20, 0, 0, 0]
    finally:
        device_bus.shutdown()
        bridge_bus.shutdown()


def test_device_set_up_errors_name_the_problem():
    device_bus, _ = buses()
    try:
        devices = SimulatedCanDevices(device_bus)
        devices.add(simulated_winch(4, CONFIG, SimScenario()))
        with pytest.raises(ConfigError, match='already'):
            devices.add(simulated_winch(4, CONFIG, SimScenario()))
        with pytest.raises(ConfigError):
            devices.add(simulated_winch(16, CONFIG, SimScenario()))
        with pytest.raises(ConfigError):
            SimulatedWinch(0, WinchSimulator(CONFIG), 4096, 6, colour_mode='hsv')
    finally:
        device_bus.shutdown()
