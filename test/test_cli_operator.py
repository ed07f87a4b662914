"""``cable-vernier auto-init`` and ``cable-vernier reset`` against real winches: estimator and
simulator nodes spun in a thread of their own (their own rclpy context and DDS participant,
as another process would be), the command run in-process through cli.main, or as a program.
"""
import os
import subprocess
import sys
import threading
import time

from cable_vernier import cli
from cable_vernier.ros.estimator_node import EstimatorNode
from cable_vernier.ros.sim_node import SimNode
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger
from test_ros_estimator import FAST, params


class Winches:
    """Winch nodes (namespace -> estimator and sim parameters, sim None = no simulator) spun
    in a background thread until the block ends."""

    def __init__(self, winches, domain_id=None):
        self.spec = winches
        self.domain_id = domain_id
        self.est, self.sim = {}, {}

    def __enter__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        for ns, (est, sim) in self.spec.items():
            if sim is not None:
                self.sim[ns] = SimNode(context=self.context, namespace=f'/{ns}',
                                       parameter_overrides=params({'rate': 200.0, **sim}))
                self.executor.add_node(self.sim[ns])
            self.est[ns] = EstimatorNode(context=self.context, namespace=f'/{ns}',
                                         parameter_overrides=params({**FAST, **est}))
            self.executor.add_node(self.est[ns])
        self.running = True
        self.thread = threading.Thread(target=self.spin, daemon=True)
        self.thread.start()
        return self

    def spin(self):
        while self.running:
            self.executor.spin_once(timeout_sec=0.02)

    def wait(self, condition, timeout=10.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(0.02)
        return condition()

    def __exit__(self, *exc):
        self.running = False
        self.thread.join(10.0)
        for node in list(self.executor.get_nodes()):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)
        return False


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def answers(out):
    """namespace -> the printed answer line."""
    return {line.split(': ', 1)[0]: line for line in out.splitlines() if line.startswith('/')}


def test_auto_init_all_initializes_every_winch_then_reset_forgets_one(capsys):
    with Winches({'w1': ({}, {'sim.initial_length': 25.0}),
                  'w2': ({}, {'sim.initial_length': 18.0, 'sim.seed': 2})}) as w:
        code, out, err = run(capsys, 'auto-init', '--all', '--timeout', '60',
                             '--discovery-time', '5', '--progress', '0.2')
        assert code == 0, out + err
        lines = answers(out)
        assert set(lines) == {'/w1', '/w2'}, out
        for ns in ('w1', 'w2'):
            assert lines[f'/{ns}'].startswith(f'/{ns}: ok: identified: length'), out
            assert w.est[ns].known_length() is not None
            # The command answered after the drum was told to stop.
            assert w.wait(lambda: w.sim[ns].current_command() == 0.0)
        assert 'hypotheses alive' in err and 'm moved' in err, err
        # Found again: already initialized, nothing moves.
        code, out, err = run(capsys, 'auto-init', 'w1')
        assert code == 0 and 'already initialized' in answers(out)['/w1'], out + err
        code, out, err = run(capsys, 'reset', 'w1', '/w2/winch_estimator')
        assert code == 0, out + err
        assert answers(out) == {'/w1': answers(out)['/w1'], '/w2': answers(out)['/w2']}
        assert all('ok: length forgotten' in line for line in answers(out).values()), out
        assert w.est['w1'].known_length() is None and w.est['w2'].known_length() is None
        code, out, err = run(capsys, 'auto-init', 'w2', '--json', '--progress', '0')
        assert code == 0, out + err
        assert '"identified: length' in out and '"ok": true' in out


def test_a_winch_without_driver_fails_and_the_exit_code_says_so(capsys):
    # w2 has no simulator: nothing subscribes its drum_velocity_command, the estimator answers
    # failure after auto_init.match_timeout.
    with Winches({'w1': ({}, {'sim.initial_length': 25.0}),
                  'w2': ({'auto_init.match_timeout': 0.5}, None)}) as w:
        code, out, err = run(capsys, 'auto-init', 'w1', 'w2', '--timeout', '60')
        assert code == 1, out + err
        lines = answers(out)
        assert lines['/w1'].startswith('/w1: ok: identified'), out
        assert lines['/w2'].startswith('/w2: FAILED: no winch driver'), out
        assert '1 of 2 winch(es) failed (/w2)' in err
        assert w.est['w2'].auto is None


def test_a_timeout_aborts_the_running_auto_init_and_stops_the_drum(capsys):
    # 0.2 rad/s: identifying needs metres of cable, far more than the 1.5 s given.
    with Winches({'w1': ({'auto_init.velocity': 0.2}, {'sim.initial_length': 25.0})}) as w:
        code, out, err = run(capsys, 'auto-init', 'w1', '--timeout', '1.5')
        assert code == 1, out + err
        line = answers(out)['/w1']
        assert line.startswith('/w1: TIMEOUT: timed out after 1.5 s; aborted with ~/reset: '
                               'length forgotten'), line
        assert w.wait(lambda: w.est['w1'].auto is None)
        assert w.wait(lambda: w.sim['w1'].command == 0.0)
        assert w.sim['w1'].commands_received > 0        # it had been moving


def test_winches_not_found_and_bad_command_lines(capsys):
    code, out, err = run(capsys, 'auto-init', 'nowhere', '--discovery-time', '0.5')
    assert code == 1 and answers(out)['/nowhere'].startswith('/nowhere: NOT FOUND'), out
    code, out, err = run(capsys, 'reset', 'nowhere', '--discovery-time', '0.5')
    assert code == 1 and 'NOT FOUND' in out
    code, out, err = run(capsys, 'auto-init', '--all', '--discovery-time', '0.5')
    assert code == 1 and 'no winch_estimator node' in err and 'ROS_DOMAIN_ID=' in err, err
    for argv in (['auto-init'], ['auto-init', 'w1', '--all'], ['reset'],
                 ['reset', '--all', 'w1']):
        code, out, err = run(capsys, *argv)
        assert code == 2 and err.startswith('cable-vernier: error:'), (argv, err)


def test_the_program_confines_discovery_by_default_and_finds_a_winch_process():
    # As a user runs it: a separate process, ROS_AUTOMATIC_DISCOVERY_RANGE unset.
    env = {k: v for k, v in os.environ.items() if k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    program = [sys.executable, '-m', 'cable_vernier.cli']
    done = subprocess.run([*program, 'auto-init', '--all', '--discovery-time', '0.5'],
                          env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in done.stderr, done.stderr
    with Winches({'w1': ({}, {'sim.initial_length': 25.0})}):
        done = subprocess.run([*program, 'auto-init', '--all', '--timeout', '60',
                               '--discovery-time', '5'],
                              env=env, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stdout + done.stderr
        assert answers(done.stdout)['/w1'].startswith('/w1: ok: identified'), done.stdout


@pytest.mark.parametrize('lag, says', [
    (3.0, 'inputs lag'),                               # older than the stall window
    (10.0, 'arrived, none used: last bad input: joint_states stamp')])   # refused: too old
def test_a_stall_from_lagging_inputs_says_why(lag, says):
    # The soak's finding: an overloaded receiver reads joint_states from before the command
    # (or so old that they are refused), sees no motion and stops (right): the answer says
    # why.
    from builtin_interfaces.msg import Time
    from ros_helpers import RosContext
    from sensor_msgs.msg import JointState
    from test_ros_estimator import Probe, start
    with RosContext() as ros:
        est, _ = start(ros, est={'auto_init.stall_timeout': 0.3}, with_sim=False)
        probe = Probe(ros)            # subscribes drum_velocity_command: a winch driver
        joints = probe.node.create_publisher(JointState, 'joint_states', 1000)
        assert probe.spin(lambda: joints.get_subscription_count() > 0)

        def publish_old():
            t = est.now() - lag
            msg = JointState(name=['drum'], position=[0.0], velocity=[0.0], effort=[0.0])
            msg.header.stamp = Time(sec=int(t), nanosec=int((t % 1) * 1e9))
            joints.publish(msg)
        client = probe.node.create_client(Trigger, 'winch_estimator/auto_init')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert probe.spin(lambda: publish_old() or future.done(), 20.0)
        message = future.result().message
        assert not future.result().success and message.startswith('stall: '), message
        assert says in message, message
        # (the stop is published before the answer, but the two travel apart)
        assert probe.spin(lambda: probe.commands[-1] == 0.0, 5.0)
