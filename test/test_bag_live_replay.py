"""Record the simulated winch and the live estimator node (in-process nodes, real DDS) with the
bag recorder, replay the bag offline without rclpy, and get exactly the lengths the node
published: same stamps, same floats. And bag play into a fresh node gives them again."""
import threading

from cable_vernier.bag.io import BagReader, BagWriter
from cable_vernier.bag.replay import replay_bag, WinchSetup
from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import EstimatorParams
from cable_vernier.pipeline.node_parameters import ALL_NODE_SPECS, estimator_params
from cable_vernier.pipeline.winch import EVENT_FIELDS
from cable_vernier.ros.bag_player import Player
from cable_vernier.ros.bag_recorder import Recorder
from cable_vernier.ros.estimator_node import EstimatorNode
from cable_vernier.ros.sim_node import SimNode
import numpy as np
import pytest
from rclpy.parameter import Parameter
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

NS = '/live1'
TOPICS = [f'{NS}/{name}' for name in ('joint_states', 'color_readings', 'true_cable_length',
                                      'cable_length', 'vernier_events')]


def params(values):
    return [Parameter(k, value=v) for k, v in values.items()]


def test_node_defaults_are_the_replay_defaults():
    """Replay builds its estimator with EstimatorParams() and max_skew 0.1 unless a --params
    file says otherwise: the node's parameter defaults, read by the one function both use,
    must give the same."""
    defaults = {s.name: s.default for s in ALL_NODE_SPECS}
    assert estimator_params(defaults) == EstimatorParams()
    assert defaults['max_skew'] == WinchSetup('/', None).max_skew
    assert defaults['stamp_tolerance'] == WinchSetup('/', None).stamp_tolerance
    assert (defaults['drum_joint'], defaults['cable_name']) == ('drum', 'cable')
    changed = {**defaults, 'estimator.miss': 0.1, 'estimator.coiled_at_zero': 12.5,
               'estimator.lost_after': 7, 'estimator.init_method': 'window'}
    assert estimator_params(changed) != EstimatorParams()
    assert estimator_params(changed).coiled_at_zero == 12.5


@pytest.fixture(scope='module')
def live_bag(tmp_path_factory):
    """A bag recorded from the simulator and the live estimator node: auto-init, tracking."""
    bag = tmp_path_factory.mktemp('live') / 'live'
    with RosContext() as ros:
        writer = BagWriter(bag, 'mcap').open()
        recorder = Recorder(ros.node('live_recorder'), writer, TOPICS)
        estimator = EstimatorNode(context=ros.context, namespace=NS, parameter_overrides=params(
            {'auto_init.velocity': 10.0, 'diagnostics_period': 0.5}))
        ros.executor.add_node(estimator)
        # Every subscriber is in place before the simulator publishes its first sample.
        assert spin_until(ros.executor, lambda: recorder.poll() or sorted(recorder.subscriptions)
                          == [f'{NS}/cable_length', f'{NS}/vernier_events'])  # the estimator's
        sim = SimNode(context=ros.context, namespace=NS, parameter_overrides=params(
            {'rate': 250.0, 'sim.max_acceleration': 100.0}))
        ros.executor.add_node(sim)

        def all_subscribed():
            recorder.poll()
            return len(recorder.subscriptions) == 5
        assert spin_until(ros.executor, all_subscribed)
        client = ros.node('live_client').create_client(Trigger, f'{NS}/winch_estimator/auto_init')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert spin_until(ros.executor, future.done, 30.0)
        assert future.result().success, future.result().message
        tracked = estimator.counters['lengths_published']
        assert spin_until(ros.executor,
                          lambda: estimator.counters['lengths_published'] > tracked + 100)
        ros.executor.remove_node(sim)
        sim.destroy_node()
        # Inputs still held by the node's StampOrder come out with its flush timer; wait
        # until the recorder has every input the node had and every length it published.
        counts = recorder.counts
        assert spin_until(ros.executor, lambda: not estimator.pipeline.order.pending and
                          counts[f'{NS}/cable_length'] == estimator.counters['lengths_published']
                          and counts[f'{NS}/joint_states'] ==
                          estimator.pipeline.counters['joint_states'] and
                          counts[f'{NS}/color_readings'] ==
                          estimator.pipeline.counters['color_readings'], 10.0), \
            (counts, estimator.pipeline.counters)
        writer.close()
    assert recorder.error is None
    return bag


def lengths_in(bag):
    with BagReader(bag) as reader:
        return [(m.header.stamp.sec, m.header.stamp.nanosec, m.position[0], m.velocity[0])
                for _, _, m in reader.messages([f'{NS}/cable_length'])]


def events_in(bag):
    """Every vernier_events row (stamp, sensor, mark, colour, rho, residual, accepted)."""
    with BagReader(bag) as reader:
        rows = [tuple(row) for _, _, m in reader.messages([f'{NS}/vernier_events'])
                for row in m.data.reshape(-1, len(EVENT_FIELDS)).tolist()]
    return rows


def test_replay_gives_exactly_what_the_live_node_published(live_bag, tmp_path):
    live = lengths_in(live_bag)
    report, runs = replay_bag(live_bag, config=load_config('paper29'), out=tmp_path / 'out')
    replayed = lengths_in(tmp_path / 'out')
    assert len(live) > 100
    assert replayed == live       # identical stamps, lengths and velocities, in order
    live_events, replayed_events = events_in(live_bag), events_in(tmp_path / 'out')
    assert len(live_events) > 0 and len(replayed_events) == len(live_events)
    # same rows bit for bit (rows of events used for identification carry NaN rho/residual)
    assert np.array_equal(np.array(replayed_events), np.array(live_events), equal_nan=True)
    [winch] = report['winches']
    assert winch['namespace'] == NS and winch['samples'] == len(live)
    assert winch['compared'] == len(live) and winch['max'] < 0.05
    assert winch['recorded'] == {'topic': f'{NS}/cable_length', 'samples': len(live),
                                 'matched': len(live), 'identical': True,
                                 'max_difference': 0.0}


def test_play_into_a_fresh_node_with_sim_time_gives_the_same_lengths(live_bag):
    """bag play --clock into a new estimator node running with use_sim_time: the node
    publishes again exactly the lengths of the recorded run, and its clock is the bag's."""
    live = lengths_in(live_bag)
    received = []
    with RosContext() as ros:
        node = EstimatorNode(context=ros.context, namespace=NS, parameter_overrides=params(
            {'use_sim_time': True, 'queue_depth': 20000}))
        ros.executor.add_node(node)
        probe = ros.node('play_probe')
        probe.create_subscription(JointState, f'{NS}/cable_length', lambda m: received.append(
            (m.header.stamp.sec, m.header.stamp.nanosec, m.position[0], m.velocity[0])), 20000)
        with BagReader(live_bag) as bag:
            player = Player(ros.node('play_player'), bag, rate=2.0, clock_hz=100.0,
                            topics=[f'{NS}/joint_states', f'{NS}/color_readings'])
            assert spin_until(ros.executor, lambda: player.wait_for_subscribers(0.0) and
                              player.clock_publisher.get_subscription_count() > 0)
            thread = threading.Thread(target=player.run)
            thread.start()
            while thread.is_alive():
                ros.executor.spin_once(timeout_sec=0.01)
            thread.join()
            assert spin_until(ros.executor, lambda: len(received) >= len(live), 10.0), \
                (len(received), len(live))
            first_ns, duration = bag.start_ns, bag.duration
        clock_ns = node.get_clock().now().nanoseconds
    assert received == live
    assert first_ns <= clock_ns <= first_ns + int(duration * 1e9) + 10**9
