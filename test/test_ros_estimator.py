"""winch_estimator on real rclpy graphs: a simulated winch (winch_sim) and the estimator spun
in-process, probes subscribing and calling services over DDS, and the estimator as a separate
process. Fast rates (200 Hz, auto-init at 8 rad/s) keep each test to a few seconds."""
import json
import math
import os
import signal
import subprocess
import sys

from builtin_interfaces.msg import Time
from cable_vernier.core.errors import ConfigError
from cable_vernier.ros.estimator_node import EstimatorNode
from cable_vernier.ros.sim_node import SimNode
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import Trigger

FAST = {'auto_init.velocity': 8.0, 'diagnostics_period': 0.2, 'auto_init.timeout': 20.0}


def params(values):
    return [Parameter(k, value=v) for k, v in values.items()]


def stamp_ns(msg):
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


class Probe:
    """A test node recording what the winch publishes and calling its services."""

    def __init__(self, ros, name='probe', namespace='/'):
        self.ros = ros
        self.node = ros.node(name, namespace=namespace)
        self.lengths, self.commands, self.diagnostics, self.events = [], [], [], []
        self.truth = {}
        n = self.node
        n.create_subscription(JointState, 'cable_length', self.lengths.append, 1000)
        self.sigmas = {}
        n.create_subscription(JointState, 'cable_length_sigma',
                              lambda m: self.sigmas.__setitem__(stamp_ns(m), m.position[0]),
                              1000)
        n.create_subscription(JointState, 'true_cable_length',
                              lambda m: self.truth.__setitem__(stamp_ns(m), m.position[0]), 1000)
        n.create_subscription(Float64, 'drum_velocity_command',
                              lambda m: self.commands.append(m.data), 1000)
        n.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 100)
        n.create_subscription(Float64MultiArray, 'vernier_events', self.events.append, 100)

    def spin(self, condition, timeout=10.0):
        return spin_until(self.ros.executor, condition, timeout)

    def call(self, service, timeout=20.0):
        client = self.node.create_client(Trigger, service)
        assert client.wait_for_service(timeout_sec=10.0), service
        future = client.call_async(Trigger.Request())
        assert self.spin(future.done, timeout), f'{service} did not answer'
        return future.result()

    def call_async(self, service):
        client = self.node.create_client(Trigger, service)
        assert client.wait_for_service(timeout_sec=10.0), service
        return client.call_async(Trigger.Request())

    def status(self, after=0):
        """The latest diagnostics status (waiting for one newer than ``after`` messages)."""
        assert self.spin(lambda: len(self.diagnostics) > after, 5.0)
        status = self.diagnostics[-1].status[0]
        return status, {kv.key: kv.value for kv in status.values}

    def status_when(self, predicate, timeout=8.0):
        found = []

        def check():
            if self.diagnostics:
                status = self.diagnostics[-1].status[0]
                values = {kv.key: kv.value for kv in status.values}
                if predicate(status, values):
                    found[:] = [status, values]
                    return True
            return False
        last = self.diagnostics[-1].status[0].message if self.diagnostics else 'none'
        assert self.spin(check, timeout), last
        return found

    def errors(self):
        """|published length - true length| for every sample the sim also published."""
        return [abs(m.position[0] - self.truth[stamp_ns(m)]) for m in self.lengths
                if stamp_ns(m) in self.truth]


def start(ros, est=None, sim=None, with_sim=True):
    nodes = []
    if with_sim:
        # (a drive watchdog of 2 s: a busy test machine may run the command timer late)
        nodes.append(SimNode(context=ros.context, parameter_overrides=params(
            {'rate': 200.0, 'command_timeout': 2.0, **(sim or {})})))
    overrides = params({**FAST, **(est or {})})
    nodes.append(EstimatorNode(context=ros.context, parameter_overrides=overrides))
    for node in nodes:
        ros.executor.add_node(node)
    return nodes[-1], (nodes[0] if with_sim else None)


def test_auto_init_identifies_the_length_then_stops_the_drum():
    with RosContext() as ros:
        est, sim = start(ros)
        probe = Probe(ros)
        assert probe.status()[0].level == DiagnosticStatus.WARN   # not initialized yet
        answer = probe.call('winch_estimator/auto_init')
        assert answer.success, answer.message
        found = float(answer.message.split('length ')[1].split(' m')[0])
        # The truth around the answer (the drum keeps moving until the stop arrives).
        recent = [v for k, v in sorted(probe.truth.items())[-100:]]
        assert min(recent) - 0.05 < found < max(recent) + 0.05
        assert sim.sample.true_length < 30.0 - 0.5        # coiled ('coil' is the default)
        assert probe.commands[0] == -8.0 and probe.commands[-1] == 0.0
        assert probe.spin(lambda: abs(sim.sim.omega) < 1e-9, 3.0), 'drum did not stop'
        count = len(probe.lengths)
        assert probe.spin(lambda: len(probe.lengths) > count + 50)
        errors = probe.errors()
        assert errors and max(errors) < 0.03
        # the sigma goes with a length (of its stamp) when it changed by 5 % or every 0.1 s
        assert probe.sigmas and set(probe.sigmas) <= {stamp_ns(m) for m in probe.lengths}
        stamps = sorted(probe.sigmas)
        assert all(0.0 < probe.sigmas[k] < 0.02 for k in stamps)
        assert max(b - a for a, b in zip(stamps, stamps[1:])) <= 0.1e9 + 0.02e9
        assert probe.events, 'no vernier_events'
        layout = probe.events[-1].layout.dim
        assert layout[1].label == ('stamp,sensor,mark,colour,rho,residual,accepted,theta,'
                                   'nominal,span,layer')
        assert len(probe.events[-1].data) == layout[0].size * 11
        status, values = probe.status_when(lambda s, v: s.level == DiagnosticStatus.OK)
        assert values['state'] == 'tracking' and float(values['sigma']) < 0.02
        # Already initialized: answered at once, nothing moves.
        again = probe.call('winch_estimator/auto_init')
        assert again.success and 'already initialized' in again.message


@pytest.mark.parametrize('limits, words', [
    ({'auto_init.max_travel': 0.3}, 'travel limit'),
    ({'auto_init.timeout': 0.4}, 'time limit'),
])
def test_auto_init_fails_on_its_limits_and_stops(limits, words):
    with RosContext() as ros:
        est, sim = start(ros, est=limits)
        probe = Probe(ros)
        answer = probe.call('winch_estimator/auto_init')
        assert not answer.success and answer.message.startswith(words), answer.message
        assert probe.commands[-1] == 0.0 and est.auto is None
        assert probe.spin(lambda: abs(sim.sim.omega) < 1e-9, 3.0)


def test_auto_init_detects_a_stalled_drum():
    with RosContext() as ros:
        est, sim = start(ros, est={'auto_init.stall_timeout': 0.3},
                         sim={'sim.max_velocity': 0.05})      # the winch barely moves
        probe = Probe(ros)
        answer = probe.call('winch_estimator/auto_init')
        assert not answer.success and answer.message.startswith('stall: drum moved')
        assert probe.commands[-1] == 0.0


def test_auto_init_without_encoder_is_a_stall():
    with RosContext() as ros:
        est, _ = start(ros, est={'auto_init.stall_timeout': 0.3}, with_sim=False)
        probe = Probe(ros)
        answer = probe.call('winch_estimator/auto_init')
        assert not answer.success and 'no joint_states' in answer.message
        assert probe.commands[-1] == 0.0


def test_second_request_is_refused_and_reset_aborts_the_first():
    with RosContext() as ros:
        est, sim = start(ros, est={'auto_init.velocity': 0.5})
        probe = Probe(ros)
        first = probe.call_async('winch_estimator/auto_init')
        assert probe.spin(lambda: est.auto is not None)
        second = probe.call('winch_estimator/auto_init')
        assert not second.success and second.message == 'already running'
        reset = probe.call('winch_estimator/reset')
        assert reset.success
        assert probe.spin(first.done)
        assert not first.result().success and 'reset' in first.result().message
        assert probe.commands[-1] == 0.0


def test_node_shutdown_during_auto_init_commands_a_stop():
    with RosContext() as ros:
        est, sim = start(ros, est={'auto_init.velocity': 0.5})
        probe = Probe(ros)
        probe.call_async('winch_estimator/auto_init')
        assert probe.spin(lambda: len(probe.commands) > 2)
        assert probe.commands[-1] == -0.5
        ros.executor.remove_node(est)
        est.destroy_node()
        assert probe.spin(lambda: probe.commands[-1] == 0.0, 3.0)
        assert probe.spin(lambda: sim.current_command() == 0.0, 3.0)


def test_manual_length_reset_and_bad_runtime_parameters():
    with RosContext() as ros:
        est, sim = start(ros)
        probe = Probe(ros)
        assert probe.spin(lambda: est.pipeline.last_angle is not None)
        results = est.set_parameters([Parameter('initial_length', value=30.0)])
        assert results[0].successful
        assert probe.spin(lambda: len(probe.lengths) > 20)
        assert max(probe.errors()) < 1e-3          # the sim starts at 30 m and is still
        assert probe.status_when(lambda s, v: v['state'] == 'tracking')
        bad = est.set_parameters([Parameter('auto_init.velocity', value=-1.0)])
        assert not bad[0].successful and 'auto_init.velocity' in bad[0].reason
        assert est.get_parameter('auto_init.velocity').value == 8.0
        ro = est.set_parameters([Parameter('mast.sensors', value=3)])
        assert not ro[0].successful
        assert probe.call('winch_estimator/reset').success
        count = len(probe.lengths)
        probe.spin(lambda: False, 0.3)
        assert len(probe.lengths) <= count + 1 and est.estimator.length is None
        status, values = probe.status_when(lambda s, v: v['state'] != 'tracking')
        assert status.level == DiagnosticStatus.WARN


def test_warm_start_after_a_restart(tmp_path):
    state = tmp_path / 'winch.json'
    with RosContext() as ros:
        sim = SimNode(context=ros.context, parameter_overrides=params({'rate': 200.0}))
        ros.executor.add_node(sim)
        probe = Probe(ros)
        est = EstimatorNode(context=ros.context, parameter_overrides=params({
            **FAST, 'state_file': str(state), 'state_save_period': 0.1}))
        ros.executor.add_node(est)
        assert probe.spin(lambda: est.pipeline.last_angle is not None)
        est.set_parameters([Parameter('initial_length', value=30.0)])
        # Move the cable so the saved angle is not zero.
        mover = probe.node.create_publisher(Float64, 'drum_velocity_command', 10)
        assert probe.spin(lambda: mover.publish(Float64(data=3.0)) or
                          sim.sample.true_length > 30.3)
        assert probe.spin(lambda: abs(sim.sim.omega) < 1e-9, 10.0)
        # The node has every sample of the stopped drum, and every length it published has
        # arrived (a busy machine delivers late).
        assert probe.spin(lambda: est.pipeline.last_angle == sim.sample.angle, 10.0)
        # (by stamp: at rest every length has the same value, and one still on its way would
        # arrive below as if the new node had published it)
        assert probe.spin(lambda: probe.lengths and abs(
            stamp_ns(probe.lengths[-1]) - est.pipeline.last_stamp * 1e9) < 1e3 and
            probe.lengths[-1].position[0] == est.estimator.length, 10.0)
        last = stamp_ns(probe.lengths[-1])
        ros.executor.remove_node(est)
        est.destroy_node()                      # saves the state on the way out
        saved = json.loads(state.read_text())
        # What the node last knew (the hand-set length followed with the nominal radius).
        assert abs(saved['length'] - probe.lengths[-1].position[0]) < 1e-3
        assert saved['angle'] > 2.0 and abs(saved['length'] - sim.sample.true_length) < 0.05
        # What the layer model learned is kept too (issue 13), and read back below.
        assert saved['drum']['drum'][0] == est.config.drum.radius, saved['drum']
        # A new node (no initial_length) starts from the file.
        probe.lengths.clear()
        est2 = EstimatorNode(context=ros.context, node_name='winch_estimator',
                             parameter_overrides=params({**FAST, 'state_file': str(state)}))
        # The prior is not published as such (a stale state file would be a wrong length):
        # it goes to the identification filter, and the events confirm it while moving.
        assert est2.known_length() is None
        assert est2.estimator.layers.export() == saved['drum']
        ros.executor.add_node(est2)
        # Nothing from the new node (a length of the old one may still be on its way).
        assert not probe.spin(lambda: [m for m in probe.lengths if stamp_ns(m) > last], 0.5)
        assert probe.spin(lambda: mover.publish(Float64(data=-8.0)) or
                          len(probe.lengths) > 20, 30.0)
        assert max(probe.errors()) < 0.05


def test_corrupt_state_file_is_ignored(tmp_path):
    state = tmp_path / 'winch.json'
    state.write_text('{"length": "oops"')
    with RosContext() as ros:
        est, sim = start(ros, est={'state_file': str(state)})
        assert est.estimator.length is None and est.counters['state_file_errors'] == 1


def test_bad_inputs_are_counted_never_crash_never_a_wrong_length():
    with RosContext() as ros:
        est, _ = start(ros, est={'initial_length': 20.0, 'input_timeout': 5.0},
                       with_sim=False)
        probe = Probe(ros)
        joints = probe.node.create_publisher(JointState, 'joint_states', 100)
        images = probe.node.create_publisher(Image, 'color_readings', 100)

        def joint(t, angle, name='drum'):
            msg = JointState(name=[name], position=[angle], velocity=[0.0], effort=[0.0])
            msg.header.stamp = Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
            return msg

        def image(t, height=6, encoding='rgb8', step=3):
            msg = Image(height=height, width=1, encoding=encoding, step=step,
                        data=bytes([25] * step * height))
            msg.header.stamp = Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
            return msg
        assert probe.spin(lambda: joints.get_subscription_count() > 0
                          and images.get_subscription_count() > 0)
        t0 = est.now()           # stamps near the node clock (stamp_tolerance)
        good = [(joint(t0 + i * 0.01, 0.01 * i), image(t0 + i * 0.01)) for i in range(10)]
        bad_joints = [joint(t0 + 0.2, 1.0, name='other'), joint(t0 + 0.2, math.nan),
                      joint(t0 + 0.2, math.inf), joint(t0 - 1.0, 0.0)]  # the last: backwards
        bad_images = [image(t0 + 0.2, height=5), image(t0 + 0.2, encoding='mono16'),
                      image(t0 + 0.2, step=2), image(t0 - 1.0)]
        for j, i in good:
            joints.publish(j)
            images.publish(i)
        for msg in bad_joints:
            joints.publish(msg)
        for msg in bad_images:
            images.publish(msg)
        assert probe.spin(lambda: est.counters['bad_joint_states'] == 3
                          and est.counters['bad_color_readings'] == 3
                          and est.counters['stamp_backwards'] == 2)
        status, values = probe.status_when(lambda s, v: v['stamp_backwards'] == '2')
        assert values['bad_joint_states'] == '3' and values['bad_color_readings'] == '3'
        assert values['last_bad_input']
        # Every published length is the hand-set 20 m plus radius x angle, never a bad sample.
        assert probe.lengths
        for msg in probe.lengths:
            assert math.isfinite(msg.position[0]) and 20.0 - 1e-6 <= msg.position[0] < 20.01


def test_diagnostics_error_when_lost_and_warn_on_a_stuck_sensor(tmp_path):
    scenario = tmp_path / 'stuck.yaml'
    # (end given: the scenario parser refuses its own default end = inf)
    scenario.write_text('failures: [{sensor: 2, mode: stuck, start: 0.0, end: 1000.0, '
                        'colour: 1}]\n')
    with RosContext() as ros:
        est, sim = start(ros, sim={'scenario': str(scenario)}, est={'initial_length': 30.0})
        probe = Probe(ros)
        mover = probe.node.create_publisher(Float64, 'drum_velocity_command', 10)
        status, values = probe.status_when(
            lambda s, v: mover.publish(Float64(data=4.0)) or v['sensor_2'] != 'ok')
        assert values['sensor_2'] == 'stuck'
        assert status.level == DiagnosticStatus.WARN and 'failed sensor 2' in status.message
        # An encoder jump (a reset drive, a slipped coupling) makes the length lost.
        ros.executor.remove_node(sim)
        sim.destroy_node()
        joints = probe.node.create_publisher(JointState, 'joint_states', 10)
        # 0.5 s after every input pushed so far: samples the simulator sent before it was
        # removed can still arrive, and this one must not "go backwards" behind them (500 rad
        # in 0.5 s is still a jump: max_velocity 60 rad/s)
        t = max(est.pipeline.order.last) + 0.5
        jump = JointState(name=['drum'], position=[est.pipeline.last_angle + 500.0],
                          velocity=[0.0], effort=[0.0])
        jump.header.stamp = Time(sec=int(t), nanosec=int((t % 1) * 1e9))
        assert probe.spin(lambda: joints.get_subscription_count() > 0)
        joints.publish(jump)
        status, values = probe.status_when(lambda s, v: s.level == DiagnosticStatus.ERROR)
        assert values['state'] == 'lost'


def test_diagnostics_before_the_first_encoder_sample():
    with RosContext() as ros:
        est, _ = start(ros, est={'initial_length': 20.0}, with_sim=False)
        probe = Probe(ros)
        status, values = probe.status()
        assert status.level == DiagnosticStatus.WARN and 'no joint_states' in status.message
        assert values['state'] == 'tracking' and values['length'] == ''


def test_use_sim_time_stamps_diagnostics_with_the_ros_clock():
    with RosContext() as ros:
        est, _ = start(ros, est={'use_sim_time': True}, with_sim=False)
        probe = Probe(ros)
        clock = probe.node.create_publisher(Clock, '/clock', 10)
        assert probe.spin(lambda: clock.get_subscription_count() > 0)
        assert probe.spin(lambda: clock.publish(Clock(clock=Time(sec=1234, nanosec=5)))
                          or (probe.diagnostics and
                              probe.diagnostics[-1].header.stamp.sec == 1234))


def test_invalid_parameters_stop_the_node_with_the_parameter_named():
    with RosContext() as ros:
        with pytest.raises(ConfigError, match=r'^auto_init.direction: must be one of'):
            EstimatorNode(context=ros.context,
                          parameter_overrides=params({'auto_init.direction': 'up'}))
        with pytest.raises(ConfigError, match=r'^auto_init.velocity: must be in'):
            EstimatorNode(context=ros.context,
                          parameter_overrides=params({'auto_init.velocity': 0.0}))


def program(*ros_args):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return [sys.executable, '-m', 'cable_vernier.ros.estimator_node', '--ros-args',
            *ros_args], env


def test_estimator_program_with_a_bad_parameter_exits_with_one_line():
    cmd, env = program('-p', 'queue_depth:=0')
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        'winch_estimator: error: queue_depth: must be in [1, 100000] (got 0)']


def test_auto_init_across_processes_and_stop_on_sigterm():
    cmd, env = program('-r', '__ns:=/remote', '-p', 'auto_init.velocity:=8.0',
                       '-p', 'diagnostics_period:=0.2')
    process = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        with RosContext() as ros:
            sim = SimNode(context=ros.context, namespace='/remote',
                          parameter_overrides=params({'rate': 200.0}))
            ros.executor.add_node(sim)
            probe = Probe(ros, namespace='/remote')
            answer = Probe.call(probe, '/remote/winch_estimator/auto_init', timeout=30.0)
            assert answer.success, answer.message
            found = float(answer.message.split('length ')[1].split(' m')[0])
            # (the sim goes on moving until the stop arrives: compare with what it went through
            # up to the answer, every truth sample of it: this process, sim and probe in one
            # executor, may be behind the estimator's on a busy machine)
            answered = sim.get_clock().now().nanoseconds
            assert probe.spin(lambda: probe.truth and max(probe.truth) >= answered)
            seen = [v for k, v in probe.truth.items() if k <= answered]
            assert min(seen) - 0.05 < found < max(seen) + 0.05
            assert probe.spin(lambda: len(probe.errors()) > 50)
            assert max(probe.errors()) < 0.03
            # A second run, interrupted by SIGTERM: the drum is told to stop.
            assert Probe.call(probe, '/remote/winch_estimator/reset').success
            commands = []
            probe.node.create_subscription(Float64, '/remote/drum_velocity_command',
                                           lambda m: commands.append(m.data), 100)
            pending = Probe.call_async(probe, '/remote/winch_estimator/auto_init')
            assert probe.spin(lambda: len(commands) > 3 and commands[-1] == -8.0)
            process.send_signal(signal.SIGTERM)
            assert probe.spin(lambda: process.poll() is not None and commands[-1] == 0.0)
            assert process.returncode == 0
            # The caller got an answer before the node went away.
            assert probe.spin(pending.done, 5.0), 'auto_init left unanswered on SIGTERM'
            assert not pending.result().success
            assert 'shutting down' in pending.result().message
    finally:
        if process.poll() is None:
            process.kill()
        process.wait(timeout=10)


def test_calibration_file_loaded_and_kept_in_the_state_file(tmp_path):
    from cable_vernier.calibration_file import write_calibration
    from cable_vernier.core.tracking.calibration import Calibration
    learned = Calibration(6, 29, 0.002, 0.002, 0.002, 5.0, [float(v) for v in range(29)])
    learned.observe(10, 2, 20.0, 0.0, 0.1, 0.0, 0.0, ('layer',), 0.0)
    learned.observe(10, 3, 22.4, 24.04, 0.1, 0.0, 2.4, ('layer',), 0.0)
    path = tmp_path / 'calibration.yaml'
    write_calibration(path, learned.to_dict(), winch='/')
    state = tmp_path / 'winch.json'
    values = {'calibration_file': str(path), 'state_file': str(state),
              'estimator.sensor_offset_sigma': 0.002, 'estimator.mark_error_sigma': 0.002}
    with RosContext() as ros:
        est, _ = start(ros, est={**values, 'initial_length': 20.0}, with_sim=False)
        assert est.estimator.calibration.correction(10, 3) == pytest.approx(
            learned.correction(10, 3))
        est.save_state(force=True)
        saved = json.loads(state.read_text())
        assert saved['calibration']['pairs'] == 1
        ros.executor.remove_node(est)
        est.destroy_node()
        # A node started without the file takes the calibration from its state file.
        est2 = EstimatorNode(context=ros.context, parameter_overrides=params({
            **FAST, 'state_file': str(state), 'estimator.sensor_offset_sigma': 0.002,
            'estimator.mark_error_sigma': 0.002}))
        assert est2.estimator.calibration.correction(10, 3) == pytest.approx(
            learned.correction(10, 3))
        est2.destroy_node()
        # A file for another winch stops the node with the reason.
        path.write_text(path.read_text().replace('sensors: 6', 'sensors: 5'))
        with pytest.raises(ConfigError, match='5 sensors'):
            EstimatorNode(context=ros.context, parameter_overrides=params(values))
