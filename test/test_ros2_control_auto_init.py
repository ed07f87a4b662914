"""Auto-init through a ros2_control velocity controller: the estimator sends its drum velocity
as std_msgs/Float64MultiArray on the controller's commands topic (one entry per joint), as a
forward_command_controller / JointGroupVelocityController takes it. A stand-in controller node
applies entry i to the drum of winch i (a winch_sim), like the controller's hardware
interface would; the other joints get auto_init.command_other_joints."""
from rclpy.parameter import Parameter
from ros_helpers import RosContext, spin_until
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import Trigger
import pytest

from cable_vernier.core.errors import ConfigError

TOPIC = '/forward_velocity_controller/commands'


def test_auto_init_commands_the_drum_through_a_controller_topic():
    from cable_vernier.ros.estimator_node import EstimatorNode
    from cable_vernier.ros.sim_node import SimNode
    with RosContext() as ros:
        sim = SimNode(namespace='/winch2', context=ros.context,
                      parameter_overrides=[Parameter('rate', value=100.0)])
        estimator = EstimatorNode(namespace='/winch2', context=ros.context, parameter_overrides=[
            Parameter(k, value=v) for k, v in {
                'auto_init.velocity': 8.0, 'auto_init.timeout': 20.0,
                'auto_init.stall_timeout': 3.0, 'auto_init.command_topic': TOPIC,
                'auto_init.command_joint_index': 1, 'auto_init.command_joint_count': 3,
                'auto_init.command_other_joints': 0.0}.items()])
        for node in (sim, estimator):
            ros.executor.add_node(node)
        # the stand-in controller: joint 1 is winch2's drum
        controller = ros.node('forward_velocity_controller')
        drum = controller.create_publisher(Float64, '/winch2/drum_velocity_command', 10)
        received = []

        def on_commands(msg):
            received.append(list(msg.data))
            drum.publish(Float64(data=msg.data[1]))
        controller.create_subscription(Float64MultiArray, TOPIC, on_commands, 10)
        client = controller.create_client(Trigger, '/winch2/winch_estimator/auto_init')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert spin_until(ros.executor, future.done, 40.0)
        assert future.result().success, future.result().message
        assert sim.sample.true_length < 30.0 - 0.5              # the drum moved
        assert spin_until(ros.executor, lambda: received and received[-1][1] == 0.0, 2.0)
        assert all(len(r) == 3 and r[0] == 0.0 and r[2] == 0.0 for r in received)
        assert {r[1] for r in received} == {-8.0, 0.0}          # coil, then the stop
        assert received[-1] == [0.0, 0.0, 0.0]


def test_joint_index_must_fit_the_joint_count():
    from cable_vernier.ros.estimator_node import EstimatorNode
    with RosContext() as ros:
        with pytest.raises(ConfigError) as info:
            EstimatorNode(context=ros.context, parameter_overrides=[
                Parameter('auto_init.command_topic', value=TOPIC),
                Parameter('auto_init.command_joint_index', value=2),
                Parameter('auto_init.command_joint_count', value=2)])
        assert info.value.key == 'auto_init.command_joint_index'
