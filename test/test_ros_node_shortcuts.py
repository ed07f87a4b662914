"""The estimator node's per-message shortcuts: its raw inputs decoded by replay's decoders
(as rclpy's messages, through the same conversions; what they refuse goes to rclpy), the
event handlers kept to its inputs, the colour classifier's quiet range, the cable_length
bytes from replay's encoder, the node clock read without rclpy's Time objects."""
import time

from builtin_interfaces.msg import Time

from cable_vernier.bag.fast_cdr import CableLengthEncoder
from cable_vernier.config_file import load_config
from cable_vernier.core.colors import ColourClassifier
from cable_vernier.pipeline.conversions import image_to_readings, joint_state_to_angle
from cable_vernier.ros.node_clock import NodeClock
from cable_vernier.ros.node_inputs import input_decoder
import numpy as np
from rclpy.clock import ClockChange
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from ros_helpers import RosContext
from sensor_msgs.msg import Image, JointState

DECODE_JOINT = input_decoder(JointState, 'sensor_msgs/msg/JointState')
DECODE_IMAGE = input_decoder(Image, 'sensor_msgs/msg/Image')


def joint(names, positions, velocity=None, effort=None):
    msg = JointState(name=names, position=positions,
                     velocity=[0.5] * len(positions) if velocity is None else velocity,
                     effort=[0.0] * len(positions) if effort is None else effort)
    msg.header.stamp = Time(sec=1_700_000_123, nanosec=456_789_012)
    msg.header.frame_id = 'drum_frame'
    return msg


def test_joint_states_decode_as_rclpy_gives_them():
    for msg in (joint(['drum'], [1.25]), joint(['a', 'drum', 'b'], [0.1, -3.5, 7.0]),
                joint(['a'], [2.0]), joint(['drum'], [float('nan')])):
        decoded = DECODE_JOINT(serialize_message(msg))
        assert type(decoded) is not JointState       # replay's decoder, not rclpy's
        assert joint_state_to_angle(decoded, 'drum') == joint_state_to_angle(msg, 'drum')
        header = decoded.header
        assert (header.stamp.sec, header.stamp.nanosec, header.frame_id) == (
            1_700_000_123, 456_789_012, 'drum_frame')


def test_what_the_fast_decoder_refuses_is_deserialized_by_rclpy():
    # rclpy leaves trailing bytes after an empty float64 sequence, which rosbags' rule (and
    # so fast_cdr's) refuses: such a message still arrives, as rclpy's own.
    msg = joint(['drum'], [1.5], velocity=[], effort=[])
    decoded = DECODE_JOINT(serialize_message(msg))
    assert type(decoded) is JointState
    assert joint_state_to_angle(decoded, 'drum') == joint_state_to_angle(msg, 'drum')


def test_images_decode_as_rclpy_gives_them():
    rng = np.random.default_rng(3)
    for encoding in ('rgb8', 'bgr8', 'mono8'):
        channels = 1 if encoding == 'mono8' else 3
        data = rng.integers(0, 256, 6 * channels, dtype=np.uint8)
        msg = Image(height=6, width=1, encoding=encoding, step=channels, data=data.tobytes())
        msg.header.stamp = Time(sec=5, nanosec=7)
        decoded = DECODE_IMAGE(serialize_message(msg))
        assert type(decoded) is not Image
        (t1, r1), (t2, r2) = image_to_readings(decoded, 6), image_to_readings(msg, 6)
        assert t1 == t2 and r1.dtype == r2.dtype and np.array_equal(r1, r2)
    bad = Image(height=5, width=1, encoding='rgb8', step=3, data=bytes(15))
    assert image_to_readings(DECODE_IMAGE(serialize_message(bad)), 6) == \
        image_to_readings(bad, 6)


def test_the_node_waits_on_event_handlers_of_its_inputs_only():
    """rclpy's executor rebuilds its wait set with every event handler on each wake-up: the
    node keeps the incompatible-QoS one on joint_states and color_readings (an input it
    cannot hear would only be silence to it), none on its outputs and other inputs."""
    from cable_vernier.ros.estimator_node import EstimatorNode
    from rclpy.event_handler import QoSSubscriptionEventType
    with RosContext() as ros:
        node = EstimatorNode(context=ros.context)
        try:
            handlers = list(node.waitables)
            inputs = [h.event_type for h in handlers
                      if isinstance(h.event_type, QoSSubscriptionEventType)]
            assert inputs == [QoSSubscriptionEventType.RCL_SUBSCRIPTION_REQUESTED_INCOMPATIBLE_QOS
                              ] * 2
            # the others: rclpy's own /parameter_events publisher (its two default handlers)
            assert len(handlers) == 4
            raw = {s.topic_name.rsplit('/', 1)[-1]: s.raw for s in node.subscriptions}
            assert raw == {'joint_states': True, 'color_readings': True,
                           'strain_prior': False, 'length_prior': False,
                           'drive_fault': False}
        finally:
            node.destroy_node()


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
