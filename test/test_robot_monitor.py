"""The robot monitor: matching by stamp, the pose along a path, a fault flagged in time;
and the cdpr_monitor node on a real rclpy graph."""
import math

from cable_vernier.config_file import load_robot
from cable_vernier.core.kinematics import Frame, Trajectory
from cable_vernier.core.robot import kinematics as K
from cable_vernier.core.robot.monitor import MonitorParams, RobotMonitor
import numpy as np
import pytest

CDPR4 = load_robot('cdpr4')
PATH = Trajectory.around(Frame().centre())


def feed(monitor, t_end, rate=100.0, phases=(0.0, 0.003, 0.006, 0.0085), fault=None,
         sigma=1e-3, seed=0):
    """Every winch at ``rate`` Hz, each with its own phase; ``fault(t, i)`` adds to a length."""
    rng = np.random.default_rng(seed)
    samples = []
    for i, phase in enumerate(phases):
        for t in np.arange(phase, t_end, 1.0 / rate):
            samples.append((t, i))
    samples.sort()
    out = []
    for t, i in samples:
        length = K.lengths(CDPR4, K.Pose(PATH.position(t)))[i] + rng.normal(0, sigma)
        if fault is not None:
            length += fault(t, i)
        s = monitor.add(i, t, length, sigma)
        if s is not None:
            out.append(s)
    return out


def test_matching_interpolates_at_the_common_stamp_and_the_pose_follows_the_path():
    monitor = RobotMonitor(CDPR4)
    solutions = feed(monitor, 5.0, sigma=1e-6)
    assert len(solutions) > 400           # about one per sample of the slowest winch
    assert all(s.fk.determined for s in solutions if s.stamp > 0.01)   # all 4 have a length
    solutions = [s for s in solutions if s.fk.determined]
    errors = [np.linalg.norm(s.fk.pose.position - PATH.position(s.stamp)) for s in solutions]
    # linear interpolation over 10 ms of a path at < 1 m/s: below a tenth of a millimetre
    assert max(errors) < 1e-4
    assert all(s.test.consistent for s in solutions)
    assert monitor.counters['flags'] == 0
    strains = [s.strains for s in solutions if s.strains is not None]
    assert 40 <= len(strains) <= 60 and all(np.all(e > 0) for e in strains)


def test_no_strain_from_lengths_that_disagree():
    """A 15 mm offset on one cable: residuals within strain_residual but of many sigmas
    (the test fails) are no rigid platform's, and its statics not the cables' tensions."""
    solutions = feed(RobotMonitor(CDPR4), 4.0, fault=lambda t, i: 0.015 if i == 2 else 0.0)
    near = [s for s in solutions if s.fk.determined and not s.test.consistent
            and np.max(np.abs(s.fk.residuals)) <= MonitorParams().strain_residual]
    assert len(near) > 100
    assert all(s.strains is None for s in near)
    assert all(s.test.consistent for s in solutions if s.strains is not None)
    assert any(s.strains is not None for s in feed(RobotMonitor(CDPR4), 2.0))


def test_a_winch_without_recent_lengths_is_left_out():
    monitor = RobotMonitor(CDPR4, MonitorParams(max_age=0.2))
    feed(monitor, 1.0)
    t = 1.0
    last = None
    for k in range(60):                    # winch 4 went silent
        t += 0.01
        for i in range(3):
            last = monitor.add(i, t + 0.001 * i,
                               K.lengths(CDPR4, K.Pose(PATH.position(t)))[i], 1e-3) or last
    assert last.fk.determined and last.fk.used == (0, 1, 2)
    assert not last.test.tested


def test_a_20mm_offset_is_flagged_within_a_second_and_not_named_with_four_winches():
    monitor = RobotMonitor(CDPR4)
    solutions = feed(monitor, 6.0, fault=lambda t, i: 0.02 if i == 2 and t >= 3.0 else 0.0)
    flagged = [s.stamp for s in solutions if s.raised]
    assert len(flagged) == 1 and 3.0 <= flagged[0] < 4.0
    assert all(s.stamp >= 3.0 for s in solutions if not s.test.consistent)
    assert monitor.watch.named is None
    assert 'cannot be located' in solutions[-1].test.message


def test_a_wrong_mark_is_flagged_at_once():
    monitor = RobotMonitor(CDPR4)
    solutions = feed(monitor, 3.0, fault=lambda t, i: 2.0 if i == 0 and t >= 2.0 else 0.0)
    [flag] = [s.stamp for s in solutions if s.raised]
    assert 2.0 <= flag < 2.0 + 0.1


def test_refused_samples_are_counted():
    monitor = RobotMonitor(CDPR4)
    first = monitor.add(0, 1.0, 17.0, 1e-3)
    assert not first.fk.determined and '1 cables have a length' in first.fk.reason
    assert monitor.add(0, 0.5, 17.0, 1e-3) is None       # backwards
    assert monitor.add(0, 2.0, math.nan, 1e-3) is None
    assert monitor.add(0, 3.0, 17.0, 0.0) is None
    assert monitor.counters['refused'] == 3


def test_monitor_node_on_a_real_graph():
    from cable_vernier.ros.monitor_node import MonitorNode
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from rclpy.parameter import Parameter
    from ros_helpers import RosContext, spin_until
    from sensor_msgs.msg import JointState

    with RosContext() as ros:
        monitor = MonitorNode(context=ros.context, parameter_overrides=[
            Parameter('robot', value='cdpr4'), Parameter('diagnostics_period', value=0.1)])
        ros.executor.add_node(monitor)
        driver = ros.node('fake_winches')
        poses, residuals, statuses, strains = [], [], [], []
        driver.create_subscription(PoseWithCovarianceStamped, '/platform_pose',
                                   poses.append, 1000)
        driver.create_subscription(JointState, '/platform_residuals', residuals.append, 1000)
        driver.create_subscription(JointState, '/winch2/strain_prior', strains.append, 100)
        driver.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: statuses.extend(s for s in m.status if 'consistency' in s.name), 100)
        lengths = [driver.create_publisher(JointState, f'/winch{i + 1}/cable_length', 1000)
                   for i in range(4)]
        sigmas = [driver.create_publisher(JointState, f'/winch{i + 1}/cable_length_sigma',
                                          1000) for i in range(4)]
        assert spin_until(ros.executor, lambda: all(
            p.get_subscription_count() > 0 for p in lengths + sigmas))
        t0 = 1000.0
        rng = np.random.default_rng(2)
        sent = 0
        for k in range(300):                 # 3 s at 100 Hz, the winches 2.5 ms apart
            for i in range(4):
                t = k * 0.01 + 0.0025 * i
                length = K.lengths(CDPR4, K.Pose(PATH.position(t)))[i] + rng.normal(0, 1e-3)
                if i == 2 and t >= 1.5:
                    length += 0.02
                stamp = t0 + t
                msgs = []
                for value in (length, 1e-3):
                    m = JointState(name=[f'cable{i + 1}'], position=[value])
                    m.header.stamp.sec = int(stamp)
                    m.header.stamp.nanosec = int(round((stamp - int(stamp)) * 1e9))
                    msgs.append(m)
                if i % 2:        # the sigma before the length on two winches
                    sigmas[i].publish(msgs[1])
                    lengths[i].publish(msgs[0])
                else:
                    lengths[i].publish(msgs[0])
                    sigmas[i].publish(msgs[1])
                sent += 1
            ros.executor.spin_once(timeout_sec=0.0)
        # (a length before its winch's first sigma is not used: two winches send it second)
        assert spin_until(ros.executor, lambda: monitor.monitor.counters['samples'] >= sent - 2,
                          timeout=20.0), monitor.monitor.counters
        assert monitor.counters['without_sigma'] <= 2
        assert spin_until(ros.executor, lambda: any(
            s.level == b'\x02' for s in statuses), timeout=5.0)
        before = [p for p in poses if p.header.stamp.sec + p.header.stamp.nanosec * 1e-9
                  < t0 + 1.5]
        assert len(before) > 100
        for p in before[::10]:
            t = p.header.stamp.sec + p.header.stamp.nanosec * 1e-9 - t0
            truth = PATH.position(t)
            got = p.pose.pose.position
            assert np.linalg.norm([got.x - truth[0], got.y - truth[1], got.z - truth[2]]) \
                < 6 * math.sqrt(p.pose.covariance[0] + p.pose.covariance[7]
                                + p.pose.covariance[14])
            assert p.pose.pose.orientation.w == 1.0 and p.pose.covariance[21] == 0.0
        assert residuals and residuals[-1].name == ['winch1', 'winch2', 'winch3', 'winch4']
        assert strains and 0.0 < strains[-1].position[0] < 1e-3
        error = [s for s in statuses if s.level == b'\x02'][-1]
        assert 'cables inconsistent: winch not named' in error.message
        assert 'cannot be located' in error.message
        flagged = monitor.monitor.watch
        assert flagged.flags == 1


def test_cdpr_monitor_program_takes_serialized_lengths_from_another_process():
    # The console script as deployed: its own process, rclpy's EventsExecutor, lengths
    # taken serialized (parsed in place); a clean exit on SIGTERM.
    import os
    import subprocess
    import sys
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from ros_helpers import RosContext, spin_until
    from sensor_msgs.msg import JointState

    process = subprocess.Popen(
        [sys.executable, '-m', 'cable_vernier.ros.monitor_node', '--ros-args', '-p',
         'robot:=cdpr4', '-p', 'period:=0.0'], env=dict(os.environ),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with RosContext() as ros:
            driver = ros.node('program_winches')
            poses = []
            driver.create_subscription(PoseWithCovarianceStamped, '/platform_pose',
                                       poses.append, 1000)
            lengths = [driver.create_publisher(JointState, f'/winch{i + 1}/cable_length', 1000)
                       for i in range(4)]
            sigmas = [driver.create_publisher(JointState, f'/winch{i + 1}/cable_length_sigma',
                                              1000) for i in range(4)]
            assert spin_until(ros.executor, lambda: all(
                p.get_subscription_count() > 0 for p in lengths + sigmas), 20.0)
            assert spin_until(ros.executor, lambda: driver.count_subscribers(
                '/platform_pose') >= 1 and driver.count_publishers('/platform_pose') >= 1,
                10.0)
            t0 = 2000.0
            # Published until 50 poses came back: the monitor's side may match a publisher
            # after the driver saw its subscription (what is sent before that is lost).
            for k in range(3000):
                if len(poses) >= 50:
                    break
                for i in range(4):
                    t = t0 + k * 0.01 + 0.001 * i
                    m = JointState(name=[f'cable{i + 1}'], position=[
                        K.lengths(CDPR4, K.Pose(PATH.position(t - t0)))[i]])
                    m.header.stamp.sec = int(t)
                    m.header.stamp.nanosec = int(round((t - int(t)) * 1e9))
                    # (a sigma with every length: the topics are not ordered with each
                    # other, and a length before its winch's first sigma is not used)
                    sigmas[i].publish(JointState(header=m.header, position=[1e-4]))
                    lengths[i].publish(m)
                ros.executor.spin_once(timeout_sec=0.01)
            assert spin_until(ros.executor, lambda: len(poses) >= 50, 20.0), \
                (len(poses), process.poll())   # (poses received, exit code if it died)
            last = poses[-1]
            t = last.header.stamp.sec + last.header.stamp.nanosec * 1e-9 - t0
            got = last.pose.pose.position
            assert np.linalg.norm(np.array([got.x, got.y, got.z]) - PATH.position(t)) < 1e-3
        process.terminate()
        assert process.wait(timeout=20) == 0, process.stderr.read()[-2000:]
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_monitor_node_refines_an_ea_from_vernier_events():
    """cdpr_monitor on a real graph: exact lengths of the four winches for 3 s (strains
    predicted every 0.1 s), and winch2's vernier_events rows (EVENT_FIELDS) made from the
    event model of core/robot/strain_events.py with its true EA 20 % below the configured
    one (k = 1.25): the monitor finds it, says so in /diagnostics, and its strain_prior
    uses it."""
    from cable_vernier.core.robot import statics
    from cable_vernier.pipeline.winch import EVENT_FIELDS
    from cable_vernier.ros.monitor_node import MonitorNode
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter
    from ros_helpers import RosContext, spin_until
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    k_true = 1.25
    with RosContext() as ros:
        monitor = MonitorNode(context=ros.context, parameter_overrides=[
            Parameter('robot', value='cdpr4'), Parameter('diagnostics_period', value=0.1)])
        ros.executor.add_node(monitor)
        driver = ros.node('fake_winches')
        statuses, strains = [], []
        driver.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: statuses.extend(s for s in m.status if 'consistency' in s.name), 100)
        driver.create_subscription(JointState, '/winch2/strain_prior', strains.append, 100)
        lengths = [driver.create_publisher(JointState, f'/winch{i + 1}/cable_length', 1000)
                   for i in range(4)]
        sigmas = [driver.create_publisher(JointState, f'/winch{i + 1}/cable_length_sigma',
                                          1000) for i in range(4)]
        events = driver.create_publisher(Float64MultiArray, '/winch2/vernier_events', 100)
        assert spin_until(ros.executor, lambda: all(
            p.get_subscription_count() > 0 for p in lengths + sigmas + [events]))
        t0 = 1000.0

        def stamped(stamp, value):
            m = JointState(name=['cable'], position=[value])
            m.header.stamp.sec = int(stamp)
            m.header.stamp.nanosec = int(round((stamp - int(stamp)) * 1e9))
            return m
        for k in range(300):
            t = k * 0.01
            for i, length in enumerate(K.lengths(CDPR4, K.Pose(PATH.position(t)))):
                sigmas[i].publish(stamped(t0 + t, 1e-3))
                lengths[i].publish(stamped(t0 + t, float(length)))
            ros.executor.spin_once(timeout_sec=0.0)
        assert spin_until(ros.executor, lambda: len(monitor.monitor.configured_history) > 20,
                          timeout=20.0), monitor.monitor.counters
        rng = np.random.default_rng(3)
        spans = [3.4, 5.8, 8.2, 10.6, 13.0, 15.4]
        rows = []
        for j in range(3000):
            t = 0.3 + 2.4 * j / 3000
            e_c = statics.strains(CDPR4, K.Pose(PATH.position(t)))[1]
            theta = 0.01 * j
            span = spans[j % 6]
            nominal = 20.0 + 0.1 * theta + k_true * e_c * span + rng.normal(0, 2e-4)
            row = dict(stamp=t0 + t, sensor=j % 6 + 1, mark=5, colour=1, rho=nominal,
                       residual=0.0, accepted=1.0, theta=theta, nominal=nominal, span=span,
                       layer=1)
            rows += [float(row[f]) for f in EVENT_FIELDS]
        width = len(EVENT_FIELDS)
        for start in range(0, len(rows), 500 * width):
            chunk = rows[start:start + 500 * width]
            msg = Float64MultiArray()
            msg.layout.dim = [
                MultiArrayDimension(label='event', size=len(chunk) // width, stride=len(chunk)),
                MultiArrayDimension(label=','.join(EVENT_FIELDS), size=width, stride=width)]
            msg.data = chunk
            events.publish(msg)
        stiffness = monitor.monitor.stiffness
        assert spin_until(ros.executor, lambda: stiffness.counters['events'] >= 2990,
                          timeout=20.0), (stiffness.counters, monitor.counters)
        fit = stiffness.fits[1]
        assert fit is not None and abs(fit.k - k_true) < 3 * fit.sigma and fit.sigma < 0.05
        assert stiffness.status[1].startswith('refined'), stiffness.status[1]
        assert stiffness.status[0] == 'configured: no events'
        ea = CDPR4.stiffness[1]
        assert abs(stiffness.stiffness[1] / (ea / k_true) - 1.0) < 0.08
        n = len(statuses)
        assert spin_until(ros.executor, lambda: len(statuses) > n + 1)
        values = {kv.key: kv.value for kv in statuses[-1].values}
        assert values['winch2.stiffness_status'].startswith('refined')
        assert float(values['winch2.stiffness']) == pytest.approx(stiffness.stiffness[1], rel=1e-6)
        assert values['winch1.stiffness_status'] == 'configured: no events'
        # the strain prior of the next solve uses the refined EA
        m = len(strains)
        for k in range(300, 330):
            t = k * 0.01
            for i, length in enumerate(K.lengths(CDPR4, K.Pose(PATH.position(t)))):
                sigmas[i].publish(stamped(t0 + t, 1e-3))
                lengths[i].publish(stamped(t0 + t, float(length)))
            ros.executor.spin_once(timeout_sec=0.0)
        assert spin_until(ros.executor, lambda: len(strains) > m, timeout=10.0)
        last = strains[-1]
        t = last.header.stamp.sec + last.header.stamp.nanosec * 1e-9 - t0
        configured = statics.strains(CDPR4, K.Pose(PATH.position(t)))[1]
        assert last.position[0] / configured == pytest.approx(
            ea / stiffness.stiffness[1], rel=0.01)
