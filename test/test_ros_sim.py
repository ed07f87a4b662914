"""winch_sim on a real graph: topics, the command timeout, bad commands."""
import math
import time

from cable_vernier.ros.sim_node import SimNode
from rclpy.parameter import Parameter
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64


def test_publishes_the_drum_the_mast_and_the_truth_with_one_stamp():
    with RosContext() as ros:
        sim = SimNode(context=ros.context, parameter_overrides=[
            Parameter('rate', value=200.0), Parameter('drum_joint', value='winch_drum'),
            Parameter('sim.initial_length', value=22.5)])
        ros.executor.add_node(sim)
        probe = ros.node('probe')
        got = {'joint': [], 'image': [], 'truth': []}
        probe.create_subscription(JointState, 'joint_states', got['joint'].append, 100)
        probe.create_subscription(Image, 'color_readings', got['image'].append, 100)
        probe.create_subscription(JointState, 'true_cable_length', got['truth'].append, 100)
        assert spin_until(ros.executor, lambda: all(len(v) > 5 for v in got.values()))
        joint, image, truth = got['joint'][-1], got['image'][-1], got['truth'][-1]
        assert joint.name == ['winch_drum'] and len(joint.position) == 1
        assert image.height == sim.config.mast.sensors and image.width == 1
        assert image.encoding == 'rgb8' and len(image.data) == 3 * image.height
        assert truth.position[0] == 22.5
        stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in
                  (got['joint'][3], got['image'][3], got['truth'][3])}
        assert len(stamps) == 1


def test_drum_stops_when_commands_stop_and_ignores_nan():
    with RosContext() as ros:
        sim = SimNode(context=ros.context, parameter_overrides=[
            Parameter('rate', value=200.0), Parameter('command_timeout', value=0.3)])
        ros.executor.add_node(sim)
        probe = ros.node('probe')
        pub = probe.create_publisher(Float64, 'drum_velocity_command', 10)
        assert spin_until(ros.executor, lambda: pub.get_subscription_count() > 0)
        assert spin_until(ros.executor, lambda: pub.publish(Float64(data=5.0)) or
                          abs(sim.sim.omega - 5.0) < 1e-6)
        stopped_at = time.monotonic()
        assert spin_until(ros.executor, lambda: abs(sim.sim.omega) < 1e-9, 3.0)
        # 0.3 s timeout plus braking from 5 rad/s at 20 rad/s^2 (0.25 s)
        assert time.monotonic() - stopped_at > 0.3
        pub.publish(Float64(data=math.nan))
        assert spin_until(ros.executor, lambda: sim.bad_commands == 1)
        spin_until(ros.executor, lambda: False, 0.2)
        assert sim.sim.omega == 0.0
