"""End to end over CAN: simulated winch devices → python-can virtual bus → can_bridge →
winch_estimator, on a real rclpy graph. Auto-init through the estimator's service drives the
drum with command frames until the length is identified, then the length tracks the truth
while an operator moves the cable; the bridge's topics look exactly like winch_sim's."""
import bisect

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.parameter import Parameter
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from cable_vernier.app.can_path import build_can_path
from cable_vernier.core.errors import ConfigError

SIM = {'rate': 100.0}            # the default scenario: a 30 m cable
ESTIMATOR = {'auto_init.velocity': 8.0, 'auto_init.timeout': 20.0, 'diagnostics_period': 0.2,
             'auto_init.stall_timeout': 3.0}   # the simulator lags on a loaded machine


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class Truth:
    """true_cable_length samples; the truth at any time by linear interpolation."""

    def __init__(self):
        self.times, self.lengths = [], []

    def add(self, msg):
        self.times.append(stamp(msg))
        self.lengths.append(msg.position[0])

    def at(self, t):
        i = bisect.bisect_left(self.times, t)
        if i == 0 or i >= len(self.times):
            return None
        t0, t1 = self.times[i - 1], self.times[i]
        l0, l1 = self.lengths[i - 1], self.lengths[i]
        return l0 + (l1 - l0) * (t - t0) / (t1 - t0)


def test_auto_init_and_tracking_through_the_can_bridge():
    from cable_vernier.ros.estimator_node import EstimatorNode
    with RosContext() as ros:
        nodes = build_can_path([('/winch1', SIM)], context=ros.context)
        sim, bridge = nodes
        estimator = EstimatorNode(namespace='/winch1', context=ros.context,
                                  parameter_overrides=[Parameter(k, value=v)
                                                       for k, v in ESTIMATOR.items()])
        for node in nodes + [estimator]:
            ros.executor.add_node(node)
        probe = ros.node('probe', namespace='/winch1')
        truth, lengths, joints, images, diagnostics = Truth(), [], [], [], []
        probe.create_subscription(JointState, 'true_cable_length', truth.add, 1000)
        probe.create_subscription(JointState, 'cable_length', lengths.append, 1000)
        probe.create_subscription(JointState, 'joint_states', joints.append, 1000)
        probe.create_subscription(Image, 'color_readings', images.append, 1000)
        probe.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 100)
        operator = probe.create_publisher(Float64, 'drum_velocity_command', 10)

        client = probe.create_client(Trigger, 'winch_estimator/auto_init')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert spin_until(ros.executor, future.done, 30.0), 'auto_init did not answer'
        answer = future.result()
        assert answer.success, answer.message
        assert 'identified: length' in answer.message
        assert sim.sample.true_length < 30.0 - 0.5            # coiled, through CAN frames
        # once stopped (the stop also goes out as a command frame), the length is the truth
        assert spin_until(ros.executor, lambda: abs(sim.sim.omega) < 1e-9, 5.0)
        count = len(lengths)
        assert spin_until(ros.executor, lambda: len(lengths) > count + 20)
        assert abs(lengths[-1].position[0] - truth.at(stamp(lengths[-1]))) < 0.02
        assert sim.winch.commands_received > 10
        assert bridge.core.by_name['winch1'].counters['commands'] > 10

        # the operator pays out for a while: the length follows the truth
        count = len(lengths)
        deadline = sim.sim.t + 2.0

        def pay_out():
            operator.publish(Float64(data=4.0))
            return sim.sim.t > deadline
        assert spin_until(ros.executor, pay_out, 10.0)
        errors = [abs(m.position[0] - truth.at(stamp(m))) for m in lengths[count:]
                  if truth.at(stamp(m)) is not None]
        # (200 Hz idle; a busy machine ticks the simulated devices less often, each tick one
        # longer step, so only a floor on the count)
        assert len(errors) > 40 and max(errors) < 0.03, (len(errors), max(errors))

        # the topics are exactly what winch_sim publishes
        joint, image = joints[-1], images[-1]
        assert list(joint.name) == ['drum'] and len(joint.position) == len(joint.velocity) == 1
        assert len(joint.effort) == 1
        assert (image.height, image.width, image.encoding, image.step,
                image.header.frame_id) == (6, 1, 'rgb8', 3, 'mast')
        assert len(image.data) == 18

        # every device reported healthy by the bridge
        def healthy():
            if not diagnostics:
                return False
            levels = {s.name.split(': ')[1]: s.level for s in diagnostics[-1].status
                      if s.name.startswith('/can_bridge')}
            return len(levels) == 4 and set(levels.values()) == {DiagnosticStatus.OK}
        assert spin_until(ros.executor, healthy, 5.0)


def test_build_can_path_errors_name_the_parameter():
    with RosContext() as ros:
        with pytest.raises(ConfigError) as info:
            build_can_path([('a', {'drum_joint': 'drum'}), ('b', {'drum_joint': 'spool'})],
                           context=ros.context)
        assert info.value.key == 'drum_joint'
        with pytest.raises(ConfigError) as info:
            build_can_path([('a', {}), ('b', {'rate': -5.0})], context=ros.context)
        assert info.value.key == 'rate'
        with pytest.raises(ConfigError) as info:
            build_can_path([('a', {'can.heartbeat_period': -1.0})], context=ros.context)
        assert info.value.key == 'can.heartbeat_period'
        from cable_vernier.can.sim_node import CanSimNode, SHARED
        same = [Parameter('can.channel', value='twice'), Parameter('can.winch_id', value=2)]
        first = CanSimNode(context=ros.context, parameter_overrides=same)
        with pytest.raises(ConfigError) as info:
            CanSimNode(node_name='other', context=ros.context, parameter_overrides=same)
        assert info.value.key == 'can.winch_id' and 'already' in info.value.message
        first.destroy_node()
        assert not any(key[1] == 'twice' for key in SHARED)   # the bus was closed


def test_bring_up_spec_via_can():
    from cable_vernier.can.bridge_node import CanBridgeNode
    from cable_vernier.app.can_path import create_nodes_via_can
    from cable_vernier.can.sim_node import CanSimNode
    from cable_vernier.app.bringup import parse_bringup
    spec = parse_bringup({'common': {'config_file': 'paper29'}, 'winches': [
        {'name': 'left', 'sim': {'sim': {'seed': 1}}},
        {'name': 'right', 'sim': False}]})
    with RosContext() as ros:
        nodes = create_nodes_via_can(spec, context=ros.context)
        try:
            kinds = [(type(n).__name__, n.get_namespace()) for n in nodes]
            assert kinds == [('EstimatorNode', '/left'), ('EstimatorNode', '/right'),
                             ('CanSimNode', '/left'), ('CanBridgeNode', '/')]
            bridge = nodes[-1]
            assert isinstance(bridge, CanBridgeNode) and isinstance(nodes[2], CanSimNode)
            assert list(bridge.core.by_name) == ['left']
            for node in nodes:
                ros.executor.add_node(node)
            probe = ros.node('probe')
            joints = []
            probe.create_subscription(JointState, '/left/joint_states', joints.append, 100)
            assert spin_until(ros.executor, lambda: len(joints) > 10)
        finally:
            for node in nodes:
                if node in ros.executor.get_nodes():
                    continue
                node.destroy_node()
