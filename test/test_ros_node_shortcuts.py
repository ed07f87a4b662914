"""The estimator node's per-message shortcuts: the colour classifier's quiet range, the
cable_length bytes from replay's encoder, the node clock read without rclpy's Time
objects."""
import time

from cable_vernier.bag.fast_cdr import CableLengthEncoder
from cable_vernier.config_file import load_config
from cable_vernier.core.colors import ColourClassifier
from cable_vernier.ros.node_clock import NodeClock
import numpy as np
from rclpy.clock import ClockChange
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from ros_helpers import RosContext
from sensor_msgs.msg import JointState


def test_the_quiet_range_classifies_as_the_full_classifier():
    """ColourClassifier.classify_uint8 (no conversion for a quiet reading) against
    classify_rgb, on readings near the background, on marks and across hysteresis."""
    config = load_config('paper29')
    rng = np.random.default_rng(0)
    for background in ((25, 25, 25), (10, 60, 30), (0, 0, 0), (250, 250, 250)):
        fast = ColourClassifier(config.palette, 6, background)
        full = ColourClassifier(config.palette, 6, background)
        quiet = fast.classify_uint8(np.array([background] * 6, dtype=np.uint8))
        assert quiet == [0] * 6
        for _ in range(5000):
            rgb = np.array(background, dtype=float)[None, :] + rng.normal(
                0.0, rng.choice([3.0, 20.0, 40.0, 60.0]), (6, 3))
            if rng.random() < 0.05:
                rgb[rng.integers(6)] = config.palette[rng.integers(3)].rgb
            reading = np.clip(np.round(rgb), 0, 255).astype(np.uint8)
            assert fast.classify_uint8(reading) == full.classify_rgb(reading.tolist())
            assert fast.state == full.state


def test_cable_length_bytes_read_as_rclpy_messages():
    """The node publishes cable_length and its sigma as CDR bytes (replay's encoder): rclpy's
    subscribers read them as the messages the node used to build."""
    encoder = CableLengthEncoder('cable')
    msg = deserialize_message(encoder.length(1_700_000_000, 123_456_789, 'drum_frame',
                                             30.123456789, -0.25), JointState)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (
        1_700_000_000, 123_456_789, 'drum_frame')
    assert list(msg.name) == ['cable'] and list(msg.position) == [30.123456789]
    assert list(msg.velocity) == [-0.25] and list(msg.effort) == []
    sigma = deserialize_message(encoder.sigma(5, 6, '', 0.0015), JointState)
    assert list(sigma.position) == [0.0015] and list(sigma.velocity) == []
    assert (sigma.header.stamp.sec, sigma.header.stamp.nanosec) == (5, 6)


def test_node_clock_is_the_system_clock_until_ros_time_is_active():
    with RosContext() as ros:
        node = ros.node('clock_probe')
        clock = NodeClock(node.get_clock())
        assert clock.system
        assert abs(clock.now() - node.get_clock().now().nanoseconds * 1e-9) < 0.05
        assert abs(clock.now() - time.time()) < 0.05
        sim = ros.node('sim_clock_probe',
                       parameter_overrides=[Parameter('use_sim_time', value=True)])
        on_sim = NodeClock(sim.get_clock())
        assert not on_sim.system and on_sim.now() == sim.get_clock().now().nanoseconds * 1e-9
        clock.changed(ClockChange.ROS_TIME_ACTIVATED)
        assert not clock.system
        clock.changed(ClockChange.ROS_TIME_DEACTIVATED)
        assert clock.system
