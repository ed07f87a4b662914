"""``cable-vernier watch`` against real winches (estimator and simulator nodes spun in a
thread with their own rclpy context, as another process would be), and its text table."""
import json

from cable_vernier import cli
from cable_vernier.commands.watch import render
from geometry_msgs.msg import PoseWithCovarianceStamped
import pytest
import rclpy
from test_cli_operator import Winches


def watch(capsys, *argv):
    code = cli.main(['watch', '--once', *argv])
    out, err = capsys.readouterr()
    return code, out, err


def publish_pose(winches, position, sigma):
    """A stand-in monitor: platform_pose at 20 Hz from the winches' executor."""
    node = rclpy.create_node('pose_source', context=winches.context)
    pub = node.create_publisher(PoseWithCovarianceStamped, '/platform_pose', 10)
    msg = PoseWithCovarianceStamped()
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = position
    msg.pose.pose.orientation.w = 1.0
    cov = [0.0] * 36
    for i, s in enumerate(sigma):
        cov[i * 7] = s * s
    msg.pose.covariance = cov
    node.create_timer(0.05, lambda: pub.publish(msg))
    winches.executor.add_node(node)


def test_watch_shows_each_winch_and_the_platform(capsys):
    # w1's length is set by hand (its simulator publishes at 200 Hz); w2 has none.
    with Winches({'w1': ({'initial_length': 14.5, 'diagnostics_period': 0.2},
                         {'sim.initial_length': 14.5}),
                  'w2': ({'diagnostics_period': 0.2}, None)}) as winches:
        publish_pose(winches, (10.0, 9.5, 4.25), (0.002, 0.003, 0.001))
        code, out, _ = watch(capsys, '--json', '--discovery-time', '6')
        text_code, text, _ = watch(capsys, 'w1', '--discovery-time', '20')  # (returns when heard)
    assert code == 0
    snap = json.loads(out)
    views = {w['namespace']: w for w in snap['winches']}
    assert set(views) == {'/w1', '/w2'}
    w1, w2 = views['/w1'], views['/w2']
    assert w1['state'] == 'tracking' and w1['level'] == 0, w1
    assert w1['length'] == pytest.approx(14.5, abs=0.01)
    assert w1['sigma'] is not None and 0 < w1['sigma'] < 0.01
    assert w1['length_rate'] > 20 and w1['length_age'] < 1.0
    assert w1['sensors'] and set(w1['sensors'].values()) == {'ok'}
    assert w2['state'] == 'uninitialized' and w2['level'] == 1 and w2['length'] is None
    assert snap['platform']['position'] == pytest.approx([10.0, 9.5, 4.25])
    assert snap['platform']['position_sigma'] == pytest.approx([0.002, 0.003, 0.001])
    # Named winches only; the table names the state and the length.
    assert text_code == 0
    rows = [line for line in text.splitlines() if line.startswith('/')]
    assert len(rows) == 1 and rows[0].split()[:3] == ['/w1', 'OK', 'tracking']
    assert '14.50' in rows[0] and 'platform  x 10.0000 y 9.5000 z 4.2500 m' in text


def test_watch_says_when_no_winch_is_found(capsys):
    code, out, _ = watch(capsys, '--discovery-time', '0.5', '--node', 'no_such_node')
    assert code == 1 and 'no winch_estimator found yet' in out


def test_render_shows_failed_sensors_and_the_last_event():
    snap = {'winches': [{
        'namespace': '/w3', 'level': 1, 'message': 'tracking: 12.0000 m; failed sensor 2 '
        '(stuck)', 'state': 'tracking', 'length': 12.0, 'sigma': 0.0012, 'velocity': -0.5,
        'length_age': 0.01, 'length_rate': 100.0,
        'sensors': {'sensor_1': 'ok', 'sensor_2': 'stuck'},
        'last_event': {'stamp': 1.0, 'sensor': 3.0, 'mark': 17.0, 'colour': 2.0, 'rho': 12.1,
                       'residual': 0.0004, 'accepted': 1.0}}], 'platform': None}
    text = render(snap)
    assert 'sensor 3 mark 17 accepted residual +0.4 mm; sensor_2 stuck' in text
    assert 'failed sensor 2 (stuck)' in text and '1.2' in text
