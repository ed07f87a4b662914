"""Fuzzed bus traffic: random IDs, lengths and payloads, mixed with valid frames.

A minute of a saturated 500 kbit/s bus (about 4,400 frames/s) goes through the bridge's
frame logic; a shorter burst goes through the real node on the virtual bus. Nothing may
crash, every wrong-length frame must be counted as such (checked against the DBC read
independently here), and nothing published may have a wrong size.
"""
import math
import random
import uuid

import can
import cantools
import numpy as np
from rclpy.parameter import Parameter
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import Image, JointState

from cable_vernier.can.bridge import AngleOut, BridgeCore, BusEvent, ColoursOut, WinchSpec
from cable_vernier.can.bridge_node import CanBridgeNode
from cable_vernier.can.codec import CanCodec, default_dbc_path

DBC = cantools.database.load_file(default_dbc_path())
LENGTHS = {}    # (extended, id) -> expected DLC, for the 16 winch ids of every message
for message in DBC.messages:
    for winch in range(16):
        LENGTHS[(message.is_extended_frame, message.frame_id + winch)] = message.length
KNOWN_IDS = sorted(i for extended, i in LENGTHS if not extended)
SENSORS = 6
SATURATED_FRAMES_PER_S = 4400      # 500 kbit/s, 8-byte standard frames with stuffing


def traffic(rng, count, codec, error_frames=True):
    """(arbitration_id, data, extended, remote, error) tuples: fuzz and valid frames mixed."""
    cycle = 0
    for index in range(count):
        kind = rng.random()
        if kind < 0.3:           # anything at all
            extended = rng.random() < 0.3
            yield (rng.randrange(1 << (29 if extended else 11)),
                   bytes(rng.randrange(256) for _ in range(rng.randrange(9))), extended,
                   rng.random() < 0.02, False)
        elif kind < 0.6:         # one of our IDs with a random length and payload
            yield (rng.choice(KNOWN_IDS),
                   bytes(rng.randrange(256) for _ in range(rng.randrange(9))), False,
                   rng.random() < 0.01, False)
        elif kind < 0.63 and error_frames:
            yield (rng.choice([0x004, 0x080, 0x001, 0x100, 0x040]), bytes(8), True, False, True)
        elif kind < 0.8:         # valid encoder frames, wrapping
            yield (*codec.encode_encoder(rng.randrange(4), rng.randrange(2 ** 32), index),
                   False, False, False)
        else:                    # valid colour cycles of winch 1, sometimes interrupted
            sensor = 1 + index % SENSORS
            if sensor == 1:
                cycle += 1
            yield (*codec.encode_colour(1, sensor, cycle, (rng.randrange(256),) * 3),
                   False, False, False)


def check_output(out, specs):
    if isinstance(out, AngleOut):
        assert math.isfinite(out.angle) and math.isfinite(out.velocity)
    elif isinstance(out, ColoursOut):
        sensors = specs[out.winch].sensors
        expected = (sensors, 3) if out.encoding == 'rgb8' else (sensors,)
        assert out.readings.shape == expected and out.readings.dtype == np.uint8
    else:
        assert out is None or isinstance(out, BusEvent)


def test_a_minute_of_saturated_fuzzed_traffic_through_the_bridge_logic():
    rng = random.Random(20190708)
    codec = CanCodec()
    specs = [WinchSpec(f'w{i}', i, SENSORS, 4096) for i in range(3)]   # winch 3 unconfigured
    core = BridgeCore(codec, specs)
    by_name = {s.name: s for s in specs}
    frames = 60 * SATURATED_FRAMES_PER_S
    wrong_length = 0
    published = 0
    for arbitration_id, data, extended, remote, error in traffic(rng, frames, codec):
        expected = LENGTHS.get((extended, arbitration_id))
        if not error and not remote and expected is not None and len(data) != expected:
            wrong_length += 1
        out = core.handle(arbitration_id, data, 1.0, extended, remote, error)
        check_output(out, by_name)
        published += isinstance(out, (AngleOut, ColoursOut))
    c = core.counters
    assert c['frames'] == frames
    assert c['wrong_length'] == wrong_length > 1000
    assert c['frames'] == (codec.decoded + c['unknown_id'] + c['wrong_length'] +
                           c['out_of_range'] + c['remote_frame'] + c['undecodable'] +
                           c['error_frames'])
    assert c['unknown_id'] > 1000 and c['out_of_range'] > 100 and c['bus_off'] > 100
    assert c['unconfigured_winch'] > 100
    assert published > 0.1 * frames   # valid frames of configured winches got through


def test_fuzzed_frames_through_the_node_on_the_virtual_bus():
    channel = f'fuzz-{uuid.uuid4()}'
    rng = random.Random(7)
    codec = CanCodec()
    with RosContext() as ros:
        bridge = CanBridgeNode(context=ros.context, parameter_overrides=[
            Parameter('interface', value='virtual'), Parameter('channel', value=channel),
            Parameter('winches', value=['w0', 'w1']), Parameter('winch_ids', value=[0, 1])])
        ros.executor.add_node(bridge)
        listener = ros.node('listener')
        bad = []
        counts = {'joint': 0, 'image': 0}

        def on_joint(msg):
            counts['joint'] += 1
            if not (len(msg.name) == len(msg.position) == 1
                    and all(math.isfinite(v) for v in msg.position)):
                bad.append(msg)

        def on_image(msg):
            counts['image'] += 1
            per_row = {'rgb8': 3, 'mono8': 1}.get(msg.encoding, 0)
            if not (msg.height == SENSORS and msg.width == 1 and msg.step == per_row
                    and len(msg.data) == SENSORS * per_row):
                bad.append(msg)
        for winch in ('w0', 'w1'):
            listener.create_subscription(JointState, f'{winch}/joint_states', on_joint, 1000)
            listener.create_subscription(Image, f'{winch}/color_readings', on_image, 1000)
        assert spin_until(ros.executor,
                          lambda: bridge.count_subscribers('w1/color_readings') > 0)
        device = can.Bus(interface='virtual', channel=channel)
        frames = 20000
        try:
            sent = 0
            for arbitration_id, data, extended, remote, error in traffic(
                    rng, frames, codec, error_frames=False):
                device.send(can.Message(arbitration_id=arbitration_id, data=data,
                                        is_extended_id=extended, is_remote_frame=remote,
                                        dlc=len(data)))
                sent += 1
                if sent % 500 == 0:
                    ros.executor.spin_once(timeout_sec=0)
            assert spin_until(ros.executor,
                              lambda: bridge.core.counters['frames'] == frames, 30)
            # (a reliable keep-last publisher may overwrite some before they are taken)
            assert spin_until(ros.executor, lambda: counts['joint'] > 0.1 * frames
                              and counts['image'] > 100, 10)
            assert not bad
            assert counts['joint'] <= bridge.published['joint_states']
            # still alive and exact after the storm
            send_id, data = codec.encode_encoder(0, 12345, 0)
            before = counts['joint']
            device.send(can.Message(arbitration_id=send_id, data=data, is_extended_id=False))
            assert spin_until(ros.executor, lambda: counts['joint'] == before + 1)
        finally:
            device.shutdown()
