"""What an operator relies on (issue 15): every service call is answered, no exception kills
the node, and one badly stamped input cannot poison it. Real rclpy graphs, in-process."""
import math
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from rosgraph_msgs.msg import Clock
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import JointState
from cable_vernier.core.errors import ConfigError
from cable_vernier.ros.estimator_node import EstimatorNode
from cable_vernier.ros.sim_node import SimNode
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import Trigger
from test_ros_estimator import FAST, params, Probe, start


def stamp(t):
    return Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)) % 10**9)


def joint(t, angle):
    msg = JointState(name=['drum'], position=[angle], velocity=[0.0], effort=[0.0])
    msg.header.stamp = stamp(t)
    return msg


def test_reset_during_a_second_auto_init_answers_both_and_keeps_the_node():
    # rclpy refuses a second log severity at one call site: a success then a failure used to
    # raise from finish_auto_init and take the node down with both callers unanswered.
    with RosContext() as ros:
        est, sim = start(ros)
        probe = Probe(ros)
        first = probe.call('winch_estimator/auto_init', timeout=30.0)
        assert first.success, first.message
        assert probe.call('winch_estimator/reset').success
        est.set_parameters(params({'auto_init.velocity': 0.5}))
        second = probe.call_async('winch_estimator/auto_init')
        assert probe.spin(lambda: est.auto is not None and not est.auto.waiting)
        reset = probe.call('winch_estimator/reset')
        assert reset.success, reset.message
        assert probe.spin(second.done)
        assert not second.result().success and 'reset' in second.result().message
        assert probe.commands[-1] == 0.0 and est.counters['internal_errors'] == 0
        # The node still answers and publishes.
        count = len(probe.diagnostics)
        assert probe.spin(lambda: len(probe.diagnostics) > count + 2)


def test_a_failing_auto_init_after_a_successful_one_is_answered():
    with RosContext() as ros:
        # (a 3 s stall window: a busy machine may hold this process's executor for a second)
        est, sim = start(ros, est={'auto_init.stall_timeout': 3.0})
        probe = Probe(ros)
        first = probe.call('winch_estimator/auto_init', timeout=30.0)
        assert first.success, first.message
        assert probe.call('winch_estimator/reset').success
        ros.executor.remove_node(sim)             # the winch stops publishing
        sim.destroy_node()
        answer = probe.call('winch_estimator/auto_init')
        assert not answer.success and 'stall' in answer.message, answer.message
        assert probe.commands[-1] == 0.0 and est.counters['internal_errors'] == 0


def test_auto_init_waits_for_a_winch_driver_and_says_so():
    with RosContext() as ros:
        est, _ = start(ros, est={'auto_init.match_timeout': 0.5}, with_sim=False)
        # No probe: nothing subscribes drum_velocity_command.
        probe_node = ros.node('caller')
        client = probe_node.create_client(Trigger, 'winch_estimator/auto_init')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert spin_until(ros.executor, future.done, 10.0)
        answer = future.result()
        assert not answer.success and answer.message.startswith('no winch driver'), \
            answer.message
        assert 'drum_velocity_command' in answer.message


def test_a_sample_stamped_a_day_ahead_is_refused_and_good_ones_go_on():
    with RosContext() as ros:
        est, _ = start(ros, est={'initial_length': 20.0, 'input_timeout': 5.0},
                       with_sim=False)
        probe = Probe(ros)
        joints = probe.node.create_publisher(JointState, 'joint_states', 1000)
        assert probe.spin(lambda: joints.get_subscription_count() > 0)
        now = est.now()
        for i in range(20):
            joints.publish(joint(now + 0.01 * i, 0.001 * i))
        joints.publish(joint(now + 86400.0, 0.03))          # one day ahead
        for i in range(20, 60):
            joints.publish(joint(now + 0.01 * i, 0.001 * i))
        assert probe.spin(lambda: est.counters['joint_states'] == 61)
        assert probe.spin(lambda: len(probe.lengths) >= 59)
        assert est.counters['stamp_far'] == 1
        assert est.counters['stamp_backwards'] == 0 and est.counters['stamp_late'] == 0
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in probe.lengths]
        assert max(stamps) < now + 1.0                      # the future sample: never published
        for m in probe.lengths:
            assert 20.0 - 1e-6 <= m.position[0] < 20.02
        status, values = probe.status_when(lambda s, v: v['stamp_far'] == '1')
        assert 'from the clock' in values['last_bad_input']


def test_diagnostics_warn_when_joint_states_arrive_but_none_is_used():
    with RosContext() as ros:
        est, _ = start(ros, est={'initial_length': 20.0, 'input_timeout': 0.3},
                       with_sim=False)
        probe = Probe(ros)
        joints = probe.node.create_publisher(JointState, 'joint_states', 1000)
        assert probe.spin(lambda: joints.get_subscription_count() > 0)
        far = est.now() + 3600.0

        def publish_bad():
            joints.publish(joint(far, 0.0))
            return False
        found = probe.status_when(lambda s, v: publish_bad() or
                                  (s.level == DiagnosticStatus.WARN and
                                   'none was used' in s.message))
        status, values = found
        assert values['state'] == 'tracking' and int(values['stamp_far']) > 0
        assert 'no joint_states' not in status.message


def test_a_clock_jump_back_restarts_the_ordering_and_forgets_the_length():
    with RosContext() as ros:
        est, _ = start(ros, est={'use_sim_time': True, 'initial_length': 20.0},
                       with_sim=False)
        probe = Probe(ros)
        clock = probe.node.create_publisher(Clock, '/clock', 10)
        joints = probe.node.create_publisher(JointState, 'joint_states', 1000)
        assert probe.spin(lambda: clock.get_subscription_count() > 0
                          and joints.get_subscription_count() > 0)
        sim_time = [1000.0]

        def advance():
            # /clock moves on (timers run on it) and the winch publishes at that time
            sim_time[0] += 0.01
            clock.publish(Clock(clock=stamp(sim_time[0])))
            joints.publish(joint(sim_time[0], 0.0))
            return False
        assert probe.spin(lambda: advance() or len(probe.lengths) >= 10)
        # The bag loops: the clock goes back 900 s.
        sim_time[0] = 100.0
        assert probe.spin(lambda: advance() or est.counters['clock_jumps'] == 1)
        assert est.estimator.length is None
        count = est.counters['joint_states_used']
        assert probe.spin(lambda: advance() or est.counters['joint_states_used'] >= count + 10)
        assert est.counters['stamp_backwards'] == 0     # (a few may race the jump: far)
        status, values = probe.status_when(lambda s, v: advance() or v['clock_jumps'] == '1')
        assert values['state'] != 'tracking'
        assert all(math.isfinite(m.position[0]) for m in probe.lengths)


def test_a_drum_command_subscriber_keeps_working_while_commands_flow():
    # The simulator advances with the clock: over 1 s of the node clock it moves ~8 rad at
    # 8 rad/s however many timer callbacks it got.
    with RosContext() as ros:
        est, sim = start(ros, est={'initial_length': 30.0})
        probe = Probe(ros)
        mover = probe.node.create_publisher(Float64, 'drum_velocity_command', 10)
        assert probe.spin(lambda: mover.get_subscription_count() > 0
                          and sim.sample is not None)
        t0, a0 = sim.sim_time, sim.sample.angle
        assert probe.spin(lambda: mover.publish(Float64(data=8.0)) or sim.sim_time > t0 + 1.5)
        rate = (sim.sample.angle - a0) / (sim.sim_time - t0)
        assert 5.0 < rate <= 8.0 + 1e-9        # acceleration limited at the start


def test_a_late_tick_does_not_slow_the_simulated_drum():
    # A busy machine: nothing spins for 0.6 s. The simulated drum keeps turning at its speed
    # (per-tick stepping advanced it by one 5 ms step), and every missed sample is published
    # with its own stamp.
    with RosContext() as ros:
        est, sim = start(ros, est={'initial_length': 30.0},
                         sim={'command_timeout': 5.0, 'sim.max_acceleration': 100.0})
        probe = Probe(ros)
        joints = []
        probe.node.create_subscription(JointState, 'joint_states', joints.append, 10000)
        mover = probe.node.create_publisher(Float64, 'drum_velocity_command', 10)
        assert probe.spin(lambda: mover.get_subscription_count() > 0 and sim.sample is not None)
        assert probe.spin(lambda: mover.publish(Float64(data=4.0)) or
                          abs(sim.sim.omega - 4.0) < 1e-9)
        t0, a0 = sim.sim_time, sim.sample.angle
        time.sleep(0.6)
        ros.executor.spin_once(timeout_sec=0.0)
        assert probe.spin(lambda: sim.sim_time > t0 + 0.6, 2.0)
        moved = sim.sample.angle - a0
        assert moved == pytest.approx(4.0 * (sim.sim_time - t0), rel=1e-3)
        count = len(joints)
        assert probe.spin(lambda: len(joints) > count + 100)
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in joints]
        steps = [b - a for a, b in zip(stamps, stamps[1:]) if b > t0]
        assert max(steps) < 0.006 and min(steps) > 0.004     # 200 Hz, none skipped


class StandInController:
    """What a ros2_control JointGroupVelocityController receives: a Float64MultiArray on its
    commands topic, one entry per joint. It drives the simulated drum with its joint's entry
    (the simulator listens to a Float64) and keeps every array for the test."""

    def __init__(self, ros, joint_index, topic='/velocity_controller/commands'):
        self.arrays = []
        self.node = ros.node('velocity_controller')
        drum = self.node.create_publisher(Float64, 'drum_velocity_command', 10)

        def on_commands(msg):
            self.arrays.append(list(msg.data))
            drum.publish(Float64(data=msg.data[joint_index]))
        self.node.create_subscription(Float64MultiArray, topic, on_commands, 100)


def test_auto_init_drives_the_drum_through_a_ros2_control_controller():
    with RosContext() as ros:
        controller = StandInController(ros, joint_index=1)
        sim = SimNode(context=ros.context, parameter_overrides=params(
            {'rate': 200.0, 'command_timeout': 2.0}))
        est = EstimatorNode(
            context=ros.context, parameter_overrides=params({
                **FAST, 'auto_init.command_topic': '/velocity_controller/commands',
                'auto_init.command_type': 'float64_array', 'auto_init.command_index': 1,
                'auto_init.command_size': 3}))
        for node in (sim, est):
            ros.executor.add_node(node)
        probe = Probe(ros)
        answer = probe.call('winch_estimator/auto_init', timeout=30.0)
        assert answer.success, answer.message
        assert controller.arrays and all(len(a) == 3 for a in controller.arrays)
        assert controller.arrays[0] == [0.0, -8.0, 0.0]       # FAST: velocity 8, coil
        assert all(a[0] == 0.0 and a[2] == 0.0 for a in controller.arrays)
        assert probe.spin(lambda: controller.arrays[-1] == [0.0, 0.0, 0.0])
        assert sim.sample.true_length < 30.0 - 0.5          # the drum did move


def test_a_command_index_outside_the_controller_is_refused():
    with RosContext() as ros:
        with pytest.raises(ConfigError, match='auto_init.command_index'):
            EstimatorNode(context=ros.context, parameter_overrides=params({
                'auto_init.command_type': 'float64_array', 'auto_init.command_index': 3,
                'auto_init.command_size': 3}))
