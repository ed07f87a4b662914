"""Replay of strain_prior: a live run of the simulated winch and the estimator node, with a
stand-in for cdpr_monitor publishing the winch's predicted strain, recorded with the bag
recorder (real DDS); replay offline gives the lengths the node published, and other ones
once the bag's strain_prior topic is dropped (cable_vernier/bag/strain_priors.py)."""
import math

from cable_vernier.bag.io import BagReader, BagWriter
from cable_vernier.bag.replay import replay_bag
from cable_vernier.config_file import load_config
from cable_vernier.pipeline.strain_prior import strain_prior_of, strain_prior_values
from cable_vernier.pipeline.winch import WinchPipeline
from cable_vernier.ros.bag_recorder import Recorder
from cable_vernier.ros.estimator_node import EstimatorNode
from cable_vernier.ros.sim_node import SimNode
import pytest
from rclpy.parameter import Parameter
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

NS = '/strain1'
INPUTS = [f'{NS}/{name}' for name in ('joint_states', 'color_readings', 'strain_prior')]
TOPICS = INPUTS + [f'{NS}/{name}' for name in ('true_cable_length', 'cable_length')]
PERIOD = 0.1        # s, as the monitor's strain_period


def strain(t):
    """A load cycle of 4 s: 1e-3 +- 5e-4 (a few millimetres on 20 m of cable and path)."""
    return 1e-3 + 5e-4 * math.sin(2 * math.pi * t / 4.0)


class StrainSource:
    """What cdpr_monitor does for one winch: every PERIOD s, the strain predicted at the
    stamp of the newest length received, stamped with it (so after the lengths it is from)."""

    def __init__(self, node):
        self.pub = node.create_publisher(JointState, f'{NS}/strain_prior', 10)
        self.stamp = None
        self.last = None
        self.sent = 0
        node.create_subscription(JointState, f'{NS}/cable_length', self.on_length, 100)
        node.create_timer(PERIOD, self.tick)

    def on_length(self, msg):
        self.stamp = msg.header.stamp

    def tick(self):
        if self.stamp is None or self.stamp == self.last:    # no new length: nothing new
            return
        self.last = self.stamp
        t = self.stamp.sec + self.stamp.nanosec * 1e-9
        msg = JointState(name=['cable'], position=[strain(t)], velocity=[0.0], effort=[1e-5])
        msg.header.stamp = self.stamp
        self.pub.publish(msg)
        self.sent += 1


@pytest.fixture(scope='module')
def strain_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp('strain') / 'live'
    with RosContext() as ros:
        writer = BagWriter(bag, 'mcap').open()
        recorder = Recorder(ros.node('strain_recorder'), writer, TOPICS)
        estimator = EstimatorNode(context=ros.context, namespace=NS, parameter_overrides=[
            Parameter('auto_init.velocity', value=10.0)])
        ros.executor.add_node(estimator)
        source = StrainSource(ros.node('strain_source'))

        def subscribed(n):
            recorder.poll()
            return len(recorder.subscriptions) == n
        # the estimator's cable_length and the source's strain_prior
        assert spin_until(ros.executor, lambda: subscribed(2), 30.0), recorder.missing()
        sim = SimNode(context=ros.context, namespace=NS, parameter_overrides=[
            Parameter('rate', value=250.0), Parameter('sim.max_acceleration', value=100.0)])
        ros.executor.add_node(sim)
        assert spin_until(ros.executor, lambda: subscribed(5), 30.0), recorder.missing()
        client = ros.node('strain_client').create_client(
            Trigger, f'{NS}/winch_estimator/auto_init')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert spin_until(ros.executor, future.done, 60.0)
        assert future.result().success, future.result().message
        # 4 s of tracking (40 predictions), a whole load cycle
        used = estimator.counters['strain_priors']
        assert spin_until(ros.executor,
                          lambda: estimator.counters['strain_priors'] > used + 40, 60.0), \
            estimator.counters
        ros.executor.remove_node(sim)
        sim.destroy_node()
        counts = recorder.counts
        # Everything the node got and published is in the bag before it is closed.
        assert spin_until(ros.executor, lambda: not estimator.pipeline.order.pending and
                          counts[f'{NS}/cable_length'] == estimator.counters['lengths_published']
                          and counts[f'{NS}/joint_states'] ==
                          estimator.pipeline.counters['joint_states'] and
                          counts[f'{NS}/strain_prior'] == source.sent, 30.0), \
            (dict(counts), estimator.counters)
        # (the source stops with the lengths: the last predictions are in too)
        assert estimator.counters['bad_strain_priors'] == 0
        # (a prediction the node got more than 0.1 s of stamps late would make the test
        # below unable to expect identity: the process lagging its own DDS by that much)
        assert estimator.counters['late_strain_priors'] == 0, estimator.counters
        # (the last ones wait for inputs stamped 0.1 s after them, which never came)
        held = len(estimator.pipeline.strain_gate.held)
        assert estimator.counters['strain_priors'] + held == source.sent
        writer.close()
    assert recorder.error is None
    return bag


def without(bag, topic, out):
    """A copy of the bag without ``topic``, every other message as it was."""
    with BagReader(bag) as reader, BagWriter(out, 'mcap') as writer:
        kept = [t for t in reader.topics if t != topic]
        for t in kept:
            writer.add_topic(t, reader.topics[t].msgtype)
        for name, _, timestamp, data in reader.raw_messages(kept):
            writer.write_raw(name, timestamp, data)
    return out


def stamped(bag, name):
    """{stamp ns: (position[0], its place in the bag)} of NS/name."""
    with BagReader(bag) as reader:
        return {m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec: m.position[0]
                for _, _, m in reader.messages([f'{NS}/{name}'])}


def test_replay_follows_the_recorded_strain_priors_as_the_node_did(strain_bag, tmp_path):
    config = load_config('paper29')
    report, runs = replay_bag(strain_bag, config=config)
    [winch] = report['winches']
    recorded = winch['recorded']
    assert recorded['samples'] > 500 and recorded['matched'] == recorded['samples'], \
        (recorded, winch['counters'])
    priors = stamped(strain_bag, 'strain_prior')
    assert len(priors) - 3 <= winch['counters']['strain_priors'] <= len(priors)
    assert winch['counters']['strain_priors'] > 40
    assert winch['counters']['bad_strain_priors'] == 0
    # The documented tolerance (bag/strain_priors.py): to the bit, as no prediction came
    # late (the recorder subscribed strain_prior first and the node last, so the bag's
    # order and the node's differ at every prediction: only the stamps decide).
    assert winch['counters']['late_strain_priors'] == 0
    assert recorded['identical'] and recorded['max_difference'] == 0.0, str(recorded)
    live = stamped(strain_bag, 'cable_length')
    values = [priors[k] for k in sorted(priors)]
    step = max(abs(b - a) for a, b in zip(values, values[1:]))
    path = runs[0].estimator.path_length

    # Without the predictions replay tracks another length: the load's stretch is missing.
    report, _ = replay_bag(without(strain_bag, f'{NS}/strain_prior', tmp_path / 'no_strain'),
                           config=config)
    [plain] = report['winches']
    assert 'strain_priors' not in plain['counters']
    assert not plain['recorded']['identical']
    assert plain['recorded']['max_difference'] > 2 * step * (max(live.values()) + path), \
        plain['recorded']


def test_a_prediction_reaches_the_estimator_by_stamp_not_by_arrival():
    # One path for the node and replay: the message's fields -> (stamp, strain, sigma) ->
    # the pipeline's gate -> the estimator before the first input stamped 0.1 s after it.
    pipeline = WinchPipeline(load_config('paper29'))
    gate, given = pipeline.strain_gate, pipeline.estimator.strain_prior.stamps
    msg = JointState(position=[1e-3], effort=[1e-5])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1000, 123456789
    assert strain_prior_of(msg) == strain_prior_values(1000, 123456789, [1e-3], [1e-5])
    assert strain_prior_of(msg)[0] == 1000 + 123456789 * 1e-9
    gate.add(strain_prior_of(msg), 1000.3)
    assert list(given) == [strain_prior_of(msg)[0]]          # late: at once, counted
    assert pipeline.counters['late_strain_priors'] == 1
    gate.add(strain_prior_values(1001, 0, [1.1e-3], [1e-5]), 1000.95)
    gate.add(strain_prior_values(1001, 50_000_000, [1.2e-3], [1e-5]), 1000.95)
    gate.add(strain_prior_values(1002, 0, [], [1e-5]), 1000.95)         # refused
    assert len(given) == 1 and gate.due == 1001.1

    def process(t):          # one encoder input, processed at once (flush: no colours here)
        pipeline.on_angle((t, 0.0), (0, 0, ''))
        pipeline.flush()
    for t in (1001.0, 1001.05, 1001.1):     # inputs up to 0.1 s after: still held
        process(t)
    assert len(given) == 1
    process(1001.12)                        # past the first, not the second
    assert list(given)[1:] == [1001.0]
    process(1001.2)
    assert list(given)[1:] == [1001.0, 1001.05] and gate.due == math.inf
    assert (pipeline.counters['strain_priors'], pipeline.counters['bad_strain_priors']) == \
        (3, 1)
    gate.add(strain_prior_values(1003, 0, [1e-3], [1e-5]), 1001.2)
    pipeline.clock_jumped_back()            # a bag played again: its predictions are gone
    assert not gate.held and gate.due == math.inf
