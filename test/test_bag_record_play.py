"""bag record and bag play on a real DDS graph (in-process nodes): recorded bytes are exactly
rclpy's serialization, play keeps the bag's timing and order, /clock carries the bag time."""
import json
import threading
import time

from ros_helpers import RosContext, spin_until  # noqa: I100 - confines discovery first
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from cable_vernier.bag.io import BagReader, BagWriter
from cable_vernier.cli import main
from cable_vernier.ros.bag_player import Player
from cable_vernier.ros.bag_recorder import Recorder

import pytest

STORE = get_typestore(Stores.ROS2_JAZZY)


def joint_state(i):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + i // 100, (i % 100) * 10_000_000
    msg.name = ['drum']
    msg.position = [0.5 * i]
    return msg


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_recorder_stores_rclpy_bytes_unchanged(tmp_path, storage):
    count = 60
    with RosContext() as ros:
        talker = ros.node('rec_talker')
        js_pub = talker.create_publisher(JointState, '/rec1/joint_states', 100)
        f_pub = talker.create_publisher(Float64, '/rec1/drum_velocity_command', 100)
        other = talker.create_publisher(Float64, '/rec1/not_wanted', 100)
        wire = []
        talker.create_subscription(JointState, '/rec1/joint_states', wire.append, 100, raw=True)
        writer = BagWriter(tmp_path / 'bag', storage).open()
        recorder = Recorder(ros.node('rec_recorder'), writer,
                            ['/rec1/joint_states', '/rec1/drum_velocity_command'])

        def subscribed():
            recorder.poll()
            return js_pub.get_subscription_count() == 2 and f_pub.get_subscription_count()
        assert spin_until(ros.executor, subscribed)
        assert recorder.missing() == []
        sent = [joint_state(i) for i in range(count)]
        for i, msg in enumerate(sent):
            js_pub.publish(msg)
            f_pub.publish(Float64(data=float(i)))
            other.publish(Float64(data=-1.0))
        assert spin_until(ros.executor, lambda: sum(recorder.counts.values()) == 2 * count
                          and len(wire) == count)
        writer.close()
    assert recorder.error is None
    with BagReader(tmp_path / 'bag') as bag:
        assert bag.storage == storage
        assert {t: i.msgtype for t, i in bag.topics.items()} == {
            '/rec1/joint_states': 'sensor_msgs/msg/JointState',
            '/rec1/drum_velocity_command': 'std_msgs/msg/Float64'}
        raw = [d for t, _, _, d in bag.raw_messages(['/rec1/joint_states'])]
        speeds = [m.data for _, _, m in bag.messages(['/rec1/drum_velocity_command'])]
        stamps = [t for _, _, t, _ in bag.raw_messages()]
    # The bytes as they came off the wire (another raw subscription saw the same), and
    # they decode to what was sent.
    assert [bytes(d) for d in raw] == wire
    assert [deserialize_message(bytes(d), JointState) for d in raw] == sent
    assert speeds == [float(i) for i in range(count)]
    assert stamps == sorted(stamps)  # receive times on the node clock


def test_record_command_in_process(tmp_path, capsys):
    out = tmp_path / 'cli_bag'
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault('code', main(
        ['bag', 'record', str(out), '--topics', '/cli1/joint_states', '--storage', 'sqlite3',
         '--duration', '6', '--json'])))
    with RosContext() as ros:
        pub = ros.node('cli_talker').create_publisher(JointState, '/cli1/joint_states', 100)
        thread.start()
        # the recording lasts 6 s from its start, discovery included (slow under load)
        assert spin_until(ros.executor, lambda: pub.get_subscription_count() > 0, 6.0)
        i = 0
        while thread.is_alive():
            pub.publish(joint_state(i))
            i += 1
            time.sleep(0.005)
        thread.join()
    assert result['code'] == 0
    summary = json.loads(capsys.readouterr().out)
    [topic] = summary['topics']
    assert topic['name'] == '/cli1/joint_states' and topic['count'] > 10
    with BagReader(out) as bag:
        positions = [m.position[0] for _, _, m in bag.messages()]
    assert len(positions) == topic['count']
    first = int(positions[0] / 0.5)  # a contiguous run of what was published, none lost
    assert positions == [0.5 * k for k in range(first, first + len(positions))]


def write_bag(path, count, period_ns, start_ns=5_000_000_000):
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/play1/speed', 'std_msgs/msg/Float64', typestore=STORE)
        cls = STORE.types['std_msgs/msg/Float64']
        for i in range(count):
            writer.write(conn, start_ns + i * period_ns,
                         STORE.serialize_cdr(cls(data=float(i)), 'std_msgs/msg/Float64'))
    return path


def play_and_listen(bag_path, stop_after=None, **options):
    received, clocks = [], []
    with RosContext() as ros:
        listener = ros.node('play_listener')
        listener.create_subscription(
            Float64, '/play1/speed', lambda m: received.append((time.monotonic(), m.data)),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        listener.create_subscription(Clock, '/clock', lambda m: clocks.append(
            m.clock.sec * 1_000_000_000 + m.clock.nanosec), 1000)
        with BagReader(bag_path) as bag:
            player = Player(ros.node('play_player'), bag, **options)
            assert spin_until(ros.executor, lambda: player.wait_for_subscribers(0.0))
            if player.clock_publisher is not None:
                assert spin_until(ros.executor,
                                  lambda: player.clock_publisher.get_subscription_count())
            stop = threading.Event()
            thread = threading.Thread(target=player.run, args=(stop,))
            thread.start()
            while thread.is_alive():
                ros.executor.spin_once(timeout_sec=0.01)
                if stop_after is not None and len(received) >= stop_after:
                    stop.set()
            thread.join()
            spin_until(ros.executor, lambda: len(received) >= player.published, 5.0)
    return received, clocks, player


def test_play_keeps_order_and_timing_and_publishes_clock(tmp_path):
    count, period = 40, 10_000_000  # 0.39 s of bag
    bag_path = write_bag(tmp_path / 'bag', count, period)
    received, clocks, player = play_and_listen(bag_path, rate=2.0, clock_hz=50.0)
    assert player.published == count
    assert [v for _, v in received] == [float(i) for i in range(count)]
    span = received[-1][0] - received[0][0]
    assert span >= 0.9 * (count - 1) * period / 1e9 / 2.0  # never ahead of the bag's pace
    assert clocks and clocks == sorted(clocks)
    assert clocks[0] == 5_000_000_000
    assert clocks[-1] <= 5_000_000_000 + (count - 1) * period
    assert len(clocks) >= 5  # ~0.2 s at 50 Hz


def test_play_loops_until_stopped(tmp_path):
    bag_path = write_bag(tmp_path / 'bag', 10, 1_000_000)
    received, _, player = play_and_listen(bag_path, loop=True, stop_after=25)
    assert player.passes >= 2
    values = [v for _, v in received]
    assert values[:20] == [float(i % 10) for i in range(20)]


def test_play_command_rejects_unknown_type_and_bad_rate(tmp_path, capsys):
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg('float64 value\n', 'my_msgs/msg/Weird'))
    path = tmp_path / 'weird'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/w1/weird', 'my_msgs/msg/Weird', typestore=store)
        writer.write(conn, 1, store.serialize_cdr(store.types['my_msgs/msg/Weird'](value=1.0),
                                                  'my_msgs/msg/Weird'))
    assert main(['bag', 'play', str(path)]) == 2
    err = capsys.readouterr().err
    assert "'/w1/weird'" in err and "'my_msgs/msg/Weird'" in err
    assert main(['bag', 'play', str(path), '--rate', '0']) == 2
    assert '--rate' in capsys.readouterr().err
    assert main(['bag', 'play', str(path), '--topics', '/w1/other']) == 2
    assert "'/w1/other'" in capsys.readouterr().err


def test_recorder_all_topics_skips_rosout_and_picks_up_late_topics(tmp_path):
    with RosContext() as ros:
        talker = ros.node('all_talker')
        first = talker.create_publisher(Float64, '/all1/first', 10)
        writer = BagWriter(tmp_path / 'bag').open()
        recorder = Recorder(ros.node('all_recorder'), writer, None)
        assert spin_until(ros.executor, lambda: recorder.poll() or
                          '/all1/first' in recorder.subscriptions)
        late = talker.create_publisher(Float64, '/all1/late', 10)
        assert spin_until(ros.executor, lambda: recorder.poll() or
                          '/all1/late' in recorder.subscriptions)
        assert spin_until(ros.executor, lambda: first.get_subscription_count() and
                          late.get_subscription_count())
        first.publish(Float64(data=1.0))
        late.publish(Float64(data=2.0))
        assert spin_until(ros.executor, lambda: recorder.counts.get('/all1/first') == 1 and
                          recorder.counts.get('/all1/late') == 1)
        writer.close()
    assert '/rosout' not in recorder.subscriptions
    with BagReader(tmp_path / 'bag') as bag:
        got = {t: m.data for t, _, m in bag.messages(['/all1/first', '/all1/late'])}
    assert got == {'/all1/first': 1.0, '/all1/late': 2.0}


def test_record_process_closes_the_bag_on_sigterm(tmp_path):
    """bag record as its own process (cross-process DDS); SIGTERM, like Ctrl-C, finishes the
    bag so that it is readable."""
    import signal
    import subprocess
    import sys
    out = tmp_path / 'proc_bag'
    proc = subprocess.Popen([sys.executable, '-m', 'cable_vernier.cli', 'bag', 'record',
                             str(out), '--topics', '/proc1/speed', '--json'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with RosContext() as ros:
            pub = ros.node('proc_talker').create_publisher(Float64, '/proc1/speed', 100)
            assert spin_until(ros.executor, lambda: pub.get_subscription_count() > 0, 20.0)
            for i in range(50):
                pub.publish(Float64(data=float(i)))
            # every message acknowledged by the recorder's reader (reliable QoS), which stores
            # what it holds before closing the bag: no margin on the delivery time
            assert pub.wait_for_all_acked(Duration(seconds=20))
            proc.send_signal(signal.SIGTERM)
            stdout, stderr = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert json.loads(stdout)['topics'][0]['count'] == 50
    with BagReader(out) as bag:
        assert [m.data for _, _, m in bag.messages()] == [float(i) for i in range(50)]
