"""The can_bridge node on python-can's virtual interface and a real rclpy graph: frames in,
joint_states / color_readings out, drive commands out, and every fault reported in
/diagnostics without a crash (silent device, bus error, bus-off, an interface that does not
open, bad parameters)."""
import math
import time
import uuid

import can
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.parameter import Parameter
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64

from cable_vernier.can.bridge_node import CanBridgeNode
from cable_vernier.can.codec import CanCodec
from cable_vernier.core.errors import ConfigError

CODEC = CanCodec()
CPR = 4096            # paper29.yaml
SENSORS = 6


def make_bridge(ros, channel, **params):
    values = {'interface': 'virtual', 'channel': channel, 'winches': ['w0', 'w1'],
              'winch_ids': [0, 3], 'diagnostics_period': 0.1}
    values.update(params)
    node = CanBridgeNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in values.items()])
    ros.executor.add_node(node)
    return node


def send(bus, frame):
    arbitration_id, data = frame
    bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False))


class Collector:
    def __init__(self, node, kind, topic):
        self.items = []
        node.create_subscription(kind, topic, self.items.append, 100)


def statuses(msg):
    return {s.name.split(': ', 1)[1]: s for s in msg.status}


def wait_for_status(ros, diags, name, predicate, timeout=10.0, meanwhile=None):
    """Spin until a /diagnostics message has status ``name`` matching ``predicate``;
    ``meanwhile()`` runs at every spin (a device sending its heartbeats)."""
    def found():
        if meanwhile is not None:
            meanwhile()
        return any(name in statuses(m) and predicate(statuses(m)[name]) for m in diags.items)
    return spin_until(ros.executor, found, timeout)


def value(status, key):
    return {kv.key: kv.value for kv in status.values}[key]


@pytest.fixture
def channel():
    return f'test-{uuid.uuid4()}'


def test_encoder_frames_become_joint_states_across_the_counter_wrap(channel):
    with RosContext() as ros:
        bridge = make_bridge(ros, channel)
        listener = ros.node('listener')
        joints = Collector(listener, JointState, 'w1/joint_states')
        other = Collector(listener, JointState, 'w0/joint_states')
        device = can.Bus(interface='virtual', channel=channel)
        try:
            assert spin_until(ros.executor,
                              lambda: bridge.count_subscribers('w1/joint_states') > 0)
            counts = [2 ** 32 - 3000 + 1000 * i for i in range(8)]    # wraps after 3 frames
            sequence = [0, 1, 2, 5, 6, 7, 8, 9]        # frames 3 and 4 were lost
            for i, c in enumerate(counts):
                send(device, CODEC.encode_encoder(3, c, sequence[i], velocity=1.5))
            assert spin_until(ros.executor, lambda: len(joints.items) == len(counts))
            before = bridge.get_clock().now().nanoseconds
            angles = [m.position[0] for m in joints.items]
            expected = [(-3000 + 1000 * i) * 2 * math.pi / CPR for i in range(8)]
            assert angles == pytest.approx(expected, abs=1e-12)
            for m in joints.items:
                assert list(m.name) == ['drum'] and list(m.velocity) == [pytest.approx(1.5)]
                assert 0 < m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec <= before
            assert not other.items   # winch 0 sent nothing
            encoder = {s.name.split(': ')[1]: s for s in bridge.device_statuses()}['w1/encoder']
            assert value(encoder, 'frames_lost') == '2' and value(encoder, 'counter_wraps') == '1'
            assert value(encoder, 'frames') == '8'
        finally:
            device.shutdown()


def test_colour_cycles_become_images_and_incomplete_cycles_are_dropped(channel):
    with RosContext() as ros:
        bridge = make_bridge(ros, channel)
        listener = ros.node('listener')
        images = Collector(listener, Image, 'w0/color_readings')
        device = can.Bus(interface='virtual', channel=channel)
        try:
            assert spin_until(ros.executor,
                              lambda: bridge.count_subscribers('w0/color_readings') > 0)
            # cycle 1: sensors 1..5 only (incomplete: dropped when cycle 2 starts)
            for sensor in range(1, SENSORS):
                send(device, CODEC.encode_colour(0, sensor, 1, (9, 9, 9)))
            # cycle 2: complete, raw RGB, sent in reverse order, sensor 4 faulty
            for sensor in reversed(range(1, SENSORS + 1)):
                send(device, CODEC.encode_colour(0, sensor, 2, (sensor, 10 * sensor, 200),
                                                 fault=sensor == 4))
            # cycle 3: class ids; sensor 9 does not exist on this mast
            send(device, CODEC.encode_colour(0, 9, 3, class_id=1))
            for sensor in range(1, SENSORS + 1):
                send(device, CODEC.encode_colour(0, sensor, 3, class_id=sensor % 4))
            assert spin_until(ros.executor, lambda: len(images.items) == 2)
            rgb, classes = images.items
            assert (rgb.height, rgb.width, rgb.encoding, rgb.step) == (SENSORS, 1, 'rgb8', 3)
            assert rgb.header.frame_id == 'mast'
            rows = [tuple(rgb.data[3 * i:3 * i + 3]) for i in range(SENSORS)]
            assert rows == [(s, 10 * s, 200) if s != 4 else (0, 0, 0)
                            for s in range(1, SENSORS + 1)]
            assert (classes.height, classes.encoding, classes.step) == (SENSORS, 'mono8', 1)
            assert list(classes.data) == [s % 4 for s in range(1, SENSORS + 1)]
            winch = bridge.core.by_name['w0']
            assert winch.counters['incomplete_cycle'] == 1
            assert winch.counters['sensor_out_of_range'] == 1
            assert winch.counters['sensor_fault'] == 1
        finally:
            device.shutdown()


def test_drum_velocity_commands_become_drive_frames(channel):
    with RosContext() as ros:
        bridge = make_bridge(ros, channel)
        node = ros.node('commander')
        pub = node.create_publisher(Float64, 'w1/drum_velocity_command', 10)
        drive = can.Bus(interface='virtual', channel=channel)
        received = []

        def collect():
            message = drive.recv(0.0)
            while message is not None:
                received.append(CODEC.decode(message.arbitration_id, bytes(message.data)))
                message = drive.recv(0.0)
            return len(received) >= 3
        try:
            assert spin_until(ros.executor, lambda: pub.get_subscription_count() > 0)
            for velocity in (-2.5, float('nan'), 1000.0):
                pub.publish(Float64(data=velocity))
            assert spin_until(ros.executor, collect)
            assert [(f.winch, f.velocity) for f in received] == [
                (3, pytest.approx(-2.5)), (3, 0.0), (3, 0.0)]
            assert bridge.core.by_name['w1'].counters['bad_command'] == 2
            bridge.stop()   # a bridge that commanded a drive stops it when it stops
            assert spin_until(ros.executor, lambda: drive.recv(0.1) is not None, 2.0)
        finally:
            drive.shutdown()


def test_silent_and_faulty_devices_are_reported_per_device(channel):
    with RosContext() as ros:
        # A tolerance of 8 periods (0.4 s): a busy machine may spin the beating loop late.
        make_bridge(ros, channel, heartbeat_period=0.05, heartbeat_tolerance=8.0,
                    winches=['w0'], winch_ids=[0])
        diags = Collector(ros.node('monitor'), DiagnosticArray, '/diagnostics')
        device = can.Bus(interface='virtual', channel=channel)

        def beating(devices, error=0):
            def beat():
                for name in devices:
                    send(device, CODEC.encode_heartbeat(0, name, 0.05,
                                                        error=error if name == 'drive' else 0))
            return beat
        try:
            # every device alive: each one OK
            assert wait_for_status(ros, diags, 'w0/colour',
                                   lambda s: s.level == DiagnosticStatus.OK,
                                   meanwhile=beating(['encoder', 'colour', 'drive']))
            # the colour board falls silent and the drive reports an error
            diags.items.clear()
            assert wait_for_status(ros, diags, 'w0/colour',
                                   lambda s: s.level == DiagnosticStatus.ERROR
                                   and 'silent' in s.message,
                                   meanwhile=beating(['encoder', 'drive'], error=3))
            last = statuses(diags.items[-1])
            assert last['w0/encoder'].level == DiagnosticStatus.OK
            assert last['w0/drive'].level == DiagnosticStatus.ERROR
            assert 'overcurrent' in last['w0/drive'].message
            assert value(last['w0/colour'], 'timeouts') == '1'
            assert last['w0/colour'].hardware_id.endswith('0x710')
            # it comes back
            assert wait_for_status(ros, diags, 'w0/colour',
                                   lambda s: s.level == DiagnosticStatus.OK,
                                   meanwhile=beating(['encoder', 'colour']))
        finally:
            device.shutdown()


def test_bus_error_closes_and_reopens_the_bus(channel):
    with RosContext() as ros:
        bridge = make_bridge(ros, channel, reconnect_min=0.05)
        listener = ros.node('listener')
        joints = Collector(listener, JointState, 'w0/joint_states')
        diags = Collector(listener, DiagnosticArray, '/diagnostics')
        device = can.Bus(interface='virtual', channel=channel)
        try:
            broken = bridge.bus
            broken.shutdown()   # the reader's next recv raises CanOperationError
            assert wait_for_status(ros, diags, 'bus', lambda s: s.level ==
                                   DiagnosticStatus.ERROR and 'bus error' in s.message)
            assert wait_for_status(ros, diags, 'bus', lambda s: s.level == DiagnosticStatus.OK
                                   and value(s, 'reconnects') == '1')
            assert bridge.bus is not broken and bridge.core.counters['bus_errors'] == 1
            assert spin_until(ros.executor,
                              lambda: bridge.count_subscribers('w0/joint_states') > 0)
            send(device, CODEC.encode_encoder(0, 100, 0))
            assert spin_until(ros.executor, lambda: len(joints.items) == 1)
        finally:
            device.shutdown()


def test_bus_off_error_frame_reopens_the_bus(channel):
    with RosContext() as ros:
        bridge = make_bridge(ros, channel, reconnect_min=0.05)
        diags = Collector(ros.node('monitor'), DiagnosticArray, '/diagnostics')
        device = can.Bus(interface='virtual', channel=channel)
        try:
            device.send(can.Message(arbitration_id=0x040, is_error_frame=True,
                                    data=bytes(8), is_extended_id=True))
            assert wait_for_status(ros, diags, 'bus', lambda s: 'bus-off' in s.message)
            assert wait_for_status(ros, diags, 'bus', lambda s: s.level == DiagnosticStatus.OK
                                   and value(s, 'bus_off') == '1')
            # error passive: a warning, the bus stays open
            device.send(can.Message(arbitration_id=0x004, is_error_frame=True,
                                    data=bytes([0, 0x10, 0, 0, 0, 0, 0, 0]),
                                    is_extended_id=True))
            assert wait_for_status(ros, diags, 'bus', lambda s: s.level == DiagnosticStatus.WARN
                                   and 'passive' in s.message)
            assert bridge.reconnects == 1
        finally:
            device.shutdown()


def test_interface_that_does_not_open_is_retried_with_back_off():
    with RosContext() as ros:
        bridge = make_bridge(ros, 'nocan7', interface='socketcan', reconnect_min=0.05,
                             reconnect_max=0.2)
        diags = Collector(ros.node('monitor'), DiagnosticArray, '/diagnostics')
        assert wait_for_status(ros, diags, 'bus', lambda s: s.level == DiagnosticStatus.ERROR
                               and int(value(s, 'open_failures')) >= 4)
        assert 'cannot open socketcan nocan7' in statuses(diags.items[-1])['bus'].message
        assert bridge.backoff == 0.2   # doubled up to reconnect_max
        pub = ros.node('commander').create_publisher(Float64, 'w0/drum_velocity_command', 10)
        assert spin_until(ros.executor, lambda: pub.get_subscription_count() > 0)
        pub.publish(Float64(data=1.0))
        assert spin_until(ros.executor, lambda: bridge.commands_not_sent == 1)


@pytest.mark.parametrize('params, key', [
    ({'winch_ids': [0]}, 'winch_ids'),
    ({'winch_ids': [0, 16]}, 'winch_ids'),
    ({'winch_ids': [2, 2]}, 'winch_ids'),
    ({'config_files': ['paper29', 'paper40', 'paper29']}, 'config_files'),
    ({'config_files': ['no_such_winch']}, 'config_files'),
    ({'dbc': '/nonexistent.dbc'}, 'dbc'),
    ({'heartbeat_tolerance': 0.5}, 'heartbeat_tolerance'),
    ({'devices': ['encoder', 'toaster']}, 'devices'),
    ({'bitrate': -1}, 'bitrate'),
])
def test_bad_parameters_stop_the_node_naming_the_parameter(channel, params, key):
    with RosContext() as ros:
        with pytest.raises(ConfigError) as info:
            make_bridge(ros, channel, **params)
        assert info.value.key == key


def test_console_script_one_line_error_and_clean_stop():
    import signal
    import subprocess
    import sys
    from pathlib import Path
    script = Path(sys.executable).parent / 'can_bridge'
    bad = subprocess.run([str(script), '--ros-args', '-p', 'winch_ids:=[0, 1]'],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.strip() == 'can_bridge: error: winch_ids: 2 ids for 1 winches'
    good = subprocess.Popen([str(script), '--ros-args', '-p', 'interface:=virtual'],
                            stderr=subprocess.PIPE, text=True)
    try:
        assert 'CAN bus virtual can0 open' in good.stderr.readline()
        good.send_signal(signal.SIGTERM)
        assert good.wait(timeout=20) == 0
    finally:
        good.kill()


def test_winches_with_different_masts_and_a_full_queue(channel):
    with RosContext() as ros:
        bridge = make_bridge(ros, channel, config_files=['paper29', 'paper40'],
                             queue_limit=10)
        images = Collector(ros.node('listener'), Image, 'w1/color_readings')
        device = can.Bus(interface='virtual', channel=channel)
        try:
            assert spin_until(ros.executor,
                              lambda: bridge.count_subscribers('w1/color_readings') > 0)
            for sensor in range(1, 9):              # paper40: 8 sensors, winch id 3
                send(device, CODEC.encode_colour(3, sensor, 0, class_id=2))
            assert spin_until(ros.executor, lambda: len(images.items) == 1)
            assert images.items[0].height == 8 and list(images.items[0].data) == [2] * 8
            # nobody drains for a while: beyond queue_limit frames are dropped and counted
            for i in range(100):
                send(device, CODEC.encode_encoder(0, i, i))
            reader = bridge.reader
            deadline = time.monotonic() + 5.0     # the executor does not spin meanwhile
            while reader.overflow + bridge.frames.qsize() < 100 and time.monotonic() < deadline:
                time.sleep(0.01)
            assert reader.overflow == 90
            assert spin_until(ros.executor, lambda: bridge.published['joint_states'] == 10)
            assert value(bridge.bus_status(), 'queue_overflow') == '90'
        finally:
            device.shutdown()


def test_stamps_follow_the_node_clock_with_use_sim_time(channel):
    from rosgraph_msgs.msg import Clock
    with RosContext() as ros:
        bridge = make_bridge(ros, channel, winches=['w0'], winch_ids=[0])
        bridge.set_parameters([Parameter('use_sim_time', value=True)])
        node = ros.node('clock_source')
        clock = node.create_publisher(Clock, '/clock', 10)
        joints = Collector(node, JointState, 'w0/joint_states')
        device = can.Bus(interface='virtual', channel=channel)
        try:
            def publish_clock():
                clock.publish(Clock(clock=Time(sec=1000, nanosec=0)))
                return bridge.get_clock().now().nanoseconds == 1000 * 10 ** 9
            assert spin_until(ros.executor, publish_clock)
            assert spin_until(ros.executor,
                              lambda: bridge.count_subscribers('w0/joint_states') > 0)
            send(device, CODEC.encode_encoder(0, 1, 0))
            assert spin_until(ros.executor, lambda: joints.items)
            stamp = joints.items[0].header.stamp
            # the sim time, minus at most the (wall) time the frame waited in the queue
            assert 999 * 10 ** 9 < stamp.sec * 10 ** 9 + stamp.nanosec <= 1000 * 10 ** 9
        finally:
            device.shutdown()


def test_a_silent_bus_is_reopened_with_back_off_without_going_down(channel):
    with RosContext() as ros:
        bridge = make_bridge(ros, channel, winches=['w0'], winch_ids=[0],
                             heartbeat_period=0.05, heartbeat_tolerance=2.0,
                             reconnect_min=0.1, reconnect_max=0.4)
        diags = Collector(ros.node('monitor'), DiagnosticArray, '/diagnostics')
        joints = Collector(ros.node('listener'), JointState, 'w0/joint_states')
        states = set()

        def watch():
            states.add(bridge.bus_state)
            return bridge.silence_backoff == 0.4 and bridge.silence_reopens >= 4
        assert spin_until(ros.executor, watch, 10.0)
        assert states == {'up'}            # reopened at once, never down
        assert wait_for_status(ros, diags, 'bus', lambda s: s.level == DiagnosticStatus.WARN
                               and 'no frame for' in s.message)
        device = can.Bus(interface='virtual', channel=channel)   # the devices come back
        try:
            assert spin_until(ros.executor,
                              lambda: bridge.count_subscribers('w0/joint_states') > 0)

            def traffic():
                send(device, CODEC.encode_heartbeat(0, 'encoder', 0.05))
                send(device, CODEC.encode_encoder(0, 7, 0))
            assert spin_until(ros.executor, lambda: traffic() or len(joints.items) > 3)
            assert bridge.silence_backoff == 0.1
            assert wait_for_status(ros, diags, 'bus', lambda s: s.level == DiagnosticStatus.OK,
                                   meanwhile=traffic)
        finally:
            device.shutdown()
