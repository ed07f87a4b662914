"""DBC mapping files: a vendor's DBC (test/data/vendor_winch.dbc: its own message and signal
names, extended IDs, a big-endian 24-bit counter, no velocity, no drive command) works
unchanged through a mapping YAML, on the codec, the simulated devices, the bridge logic and
the bridge node; the shipped DBC is one mapping; errors name the role and the file."""
from pathlib import Path
import uuid

import can
from ros_helpers import RosContext, spin_until
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image, JointState

from cable_vernier.can.bridge import AngleOut, BridgeCore, ColoursOut, WinchSpec
from cable_vernier.can.codec import CanCodec, ColourFrame, EncoderFrame, HeartbeatFrame
from cable_vernier.can.devices import SimulatedCanDevices, SimulatedWinch
from cable_vernier.core.errors import ConfigError

DATA = Path(__file__).parent / 'data'
MAPPING = str(DATA / 'vendor_winch_mapping.yaml')


def test_shipped_dbc_is_one_mapping():
    default, explicit = CanCodec(), CanCodec(mapping=str(
        Path(__file__).parent.parent / 'config' / 'cable_vernier_mapping.yaml'))
    assert default.path == explicit.path and default.path.endswith('cable_vernier.dbc')
    assert default.by_id == explicit.by_id
    frame = default.encode_encoder(3, 123456, 7, 1.5)
    assert explicit.decode(*frame) == default.decode(*frame) == EncoderFrame(3, 123456, 7, 1.5)


def test_vendor_dbc_decodes_through_its_mapping():
    codec = CanCodec(mapping=MAPPING)
    assert codec.path.endswith('vendor_winch.dbc')
    assert codec.counter_modulus == 1 << 24 and codec.sequence_modulus == 16
    assert codec.is_extended('EncoderPosition')
    arbitration_id, data = codec.encode_encoder(2, (1 << 24) + 99, 21)
    assert arbitration_id == 0x101000 + 2 and len(data) == 8
    assert codec.decode(arbitration_id, data, is_extended=True) == EncoderFrame(2, 99, 5, None)
    arbitration_id, data = codec.encode_colour(1, 4, 17, (10, 200, 30), fault=True)
    assert codec.decode(arbitration_id, data, True) == ColourFrame(1, 4, 1, 'rgb', True,
                                                                   (10, 200, 30), 0)
    arbitration_id, data = codec.encode_heartbeat(0, 'colour', 0.5, 5, 2)
    assert codec.decode(arbitration_id, data, True) == HeartbeatFrame(0, 'colour', 5, 2, 0.0)
    assert codec.command_limit() == 0.0
    with pytest.raises(ValueError, match='RGB only'):
        codec.encode_colour(0, 1, 0, class_id=3)
    with pytest.raises(ConfigError, match='encoder_heartbeat_state'):
        codec.arbitration_id('EncoderHeartbeat', 0)     # this vendor's encoder has none


def test_vendor_devices_through_the_bridge_logic():
    from cable_vernier.config_file import load_config
    config = load_config('paper29')
    codec = CanCodec(mapping=MAPPING)
    channel = f'vendor-{uuid.uuid4().hex[:8]}'
    with can.Bus(interface='virtual', channel=channel) as device_bus, \
            can.Bus(interface='virtual', channel=channel) as bridge_bus:
        devices = SimulatedCanDevices(device_bus, codec)

        class Turning:
            angle = 0.0
            rgb = [[0, 0, 0]] * config.mast.sensors

            def step(self, dt, command):
                self.angle += 0.5 * dt
                return self

        devices.add(SimulatedWinch(1, Turning(), 4096, config.mast.sensors,
                                   devices=('encoder', 'colour')))
        with pytest.raises(ConfigError, match='encoder_heartbeat_state'):
            BridgeCore(codec, [WinchSpec('w', 1, config.mast.sensors, 4096)])
        core = BridgeCore(codec, [WinchSpec('w', 1, config.mast.sensors, 4096, ('colour',))])
        outputs = []
        for _ in range(50):
            devices.step(0.01)
            while (message := bridge_bus.recv(0.0)) is not None:
                outputs.append(core.handle(message.arbitration_id, bytes(message.data), 0.0,
                                           message.is_extended_id))
        angles = [o for o in outputs if isinstance(o, AngleOut)]
        colours = [o for o in outputs if isinstance(o, ColoursOut)]
        assert len(angles) == 50 and len(colours) == 50
        assert angles[-1].angle == pytest.approx(0.25, abs=2e-3)
        assert core.devices[(1, 'colour')].heartbeats >= 1
        assert core.counters['unknown_id'] == 0


def write_mapping(tmp_path, drop=(), change=None):
    text = Path(MAPPING).read_text().replace('dbc: vendor_winch.dbc',
                                             f'dbc: {DATA / "vendor_winch.dbc"}')
    lines = [line for line in text.splitlines()
             if not any(line.strip().startswith(d + ':') for d in drop)]
    text = '\n'.join(lines)
    if change:
        text = text.replace(*change)
    path = tmp_path / 'mapping.yaml'
    path.write_text(text)
    return str(path)


def test_mapping_errors_name_the_role_and_the_file(tmp_path):
    path = write_mapping(tmp_path, drop=('encoder_counts',))
    with pytest.raises(ConfigError) as info:
        CanCodec(mapping=path)
    assert 'encoder_counts' in str(info.value) and path in str(info.value)
    path = write_mapping(tmp_path, change=('MCB_G}', 'MCB_Green}'))
    with pytest.raises(ConfigError) as info:
        CanCodec(mapping=path)
    assert 'colour_green' in str(info.value) and 'MCB_Green' in str(info.value)
    assert path in str(info.value) and 'vendor_winch.dbc' in str(info.value)
    path = write_mapping(tmp_path, drop=('colour_blue',))
    with pytest.raises(ConfigError, match='go together'):
        CanCodec(mapping=path)
    path = write_mapping(tmp_path, change=('colour_cycle:', 'colour_cycles:'))
    with pytest.raises(ConfigError, match="unknown role 'colour_cycles'"):
        CanCodec(mapping=path)
    path = write_mapping(tmp_path, change=('colour_fault: {message: MCB_ColorSample',
                                           'colour_fault: {message: MCB_Alive'))
    with pytest.raises(ConfigError, match='colour_fault is in MCB_Alive'):
        CanCodec(mapping=path)
    with pytest.raises(ConfigError, match='no such file'):
        CanCodec(mapping=str(tmp_path / 'absent.yaml'))


def test_bridge_node_with_a_vendor_mapping():
    from cable_vernier.can.bridge_node import CanBridgeNode
    from cable_vernier.config_file import load_config
    config = load_config('paper29')
    channel = f'vendor-{uuid.uuid4().hex[:8]}'
    codec = CanCodec(mapping=MAPPING)

    class Still:
        angle = 1.0
        rgb = [[9, 9, 9]] * config.mast.sensors

        def step(self, dt, command):
            return self

    with RosContext() as ros, can.Bus(interface='virtual', channel=channel) as device_bus:
        devices = SimulatedCanDevices(device_bus, codec)
        devices.add(SimulatedWinch(0, Still(), 4096, config.mast.sensors,
                                   devices=('encoder', 'colour')))
        bridge = CanBridgeNode(context=ros.context, parameter_overrides=[
            Parameter(k, value=v) for k, v in {
                'interface': 'virtual', 'channel': channel, 'bitrate': 0,
                'winches': ['w'], 'winch_ids': [0], 'dbc_mapping': MAPPING,
                'devices': ['colour']}.items()])
        ros.executor.add_node(bridge)
        probe = ros.node('probe')
        joints, images = [], []
        probe.create_subscription(JointState, '/w/joint_states', joints.append, 100)
        probe.create_subscription(Image, '/w/color_readings', images.append, 100)

        def flowing():
            devices.step(0.01)
            return len(joints) > 5 and len(images) > 5
        assert spin_until(ros.executor, flowing, 10.0)
        assert joints[-1].position[0] == pytest.approx(1.0, abs=2e-3)
        assert bytes(images[-1].data) == bytes([9] * 3 * config.mast.sensors)
