"""Each cable's EA refined online from the strains measured at events (core/robot/stiffness.py),
on the robot simulation: the platform moves along the demo path, the cables' strains come
from its statics with a TRUE EA 20 % off the configured one."""
import math

from cable_vernier.config_file import load_robot
from cable_vernier.core.kinematics import Trajectory
from cable_vernier.core.robot import kinematics as K, statics
from cable_vernier.core.robot.monitor import RobotMonitor
from cable_vernier.core.robot.simulation import PlatformSimulation
from cable_vernier.core.robot.stiffness import StiffnessEstimator
import numpy as np
import pytest

ROBOT = load_robot('cdpr8_6dof')
# true EA = configured (1 + error): 20 % off, either way
ERRORS = np.array([0.2, -0.2, 0.2, -0.2, -0.2, 0.2, -0.2, 0.2])
# relative sigma of one strain measured by the events alone (without strain_prior the
# estimator's strain track is 15-60 % off the true strain on the 6-DOF demo path)
MEASURED_SIGMA = 0.3


def run(seconds: float, seed: int, feed: bool = True) -> RobotMonitor:
    """The monitor fed exact lengths at 2 Hz and, once a second, each cable's strain
    measured with MEASURED_SIGMA relative noise."""
    rng = np.random.default_rng(seed)
    path = Trajectory.around(ROBOT.home, period=40.0)
    plant = PlatformSimulation(ROBOT, ERRORS)
    monitor = RobotMonitor(ROBOT)
    for step in range(int(seconds * 2)):
        t = step * 0.5
        pose = K.Pose(path.position(t))
        for i, length in enumerate(K.lengths(ROBOT, pose)):
            monitor.add(i, t, float(length), 1e-3)
        true = plant.update(pose)
        if feed and step % 2 == 1:
            for i in range(len(ROBOT.cables)):
                noisy = true[i] * (1.0 + MEASURED_SIGMA * rng.normal())
                monitor.add_strain(i, t, noisy, MEASURED_SIGMA * abs(true[i]))
    return monitor


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_ea_20_percent_off_is_learned_from_the_measured_strains(seed):
    monitor = run(300.0, seed)
    true_ea = ROBOT.stiffness * (1.0 + ERRORS)
    error = monitor.stiffness.stiffness / true_ea - 1.0
    assert np.max(np.abs(error)) < 0.06, error
    # its sigma says how far it is (3 sigma), and is well below the configured 10 %
    assert np.all(np.abs(error) < 3 * monitor.stiffness.relative_sigma + 0.01)
    assert np.all(monitor.stiffness.relative_sigma < 0.03)
    # the predicted strains use it: within 6 % of the true ones, against 17-25 % before
    pose = monitor.pose
    true = statics.strains(ROBOT, pose, true_ea)
    assert np.max(np.abs(monitor.strains / true - 1.0)) < 0.06
    configured = statics.strains(ROBOT, pose)
    assert np.min(np.abs(configured / true - 1.0)) > 0.15


def test_without_measured_strains_the_configured_ea_stays():
    monitor = run(20.0, 1, feed=False)
    assert np.array_equal(monitor.stiffness.stiffness, ROBOT.stiffness)
    assert np.allclose(monitor.stiffness.relative_sigma, 0.1)


def test_a_wild_or_slack_measurement_is_refused():
    est = StiffnessEstimator(ROBOT)
    assert est.add(0, 0.0, 5e-4, 5.5e-4, 1e-4)
    k = est.k[0]
    assert not est.add(0, 0.5, 5e-4, 5e-4, 1e-4)           # within period of the last
    assert not est.add(0, 2.0, 5e-4, 5e-3, 1e-4)           # ten times the prediction
    assert not est.add(0, 3.0, 1e-6, 2e-6, 1e-7)           # slack cable
    assert not est.add(0, 4.0, 5e-4, math.nan, 1e-4)
    assert est.k[0] == k and est.counters['gated'] == 1 and est.counters['used'] == 1


# --- the EA from the events (core/robot/strain_events.py) ------------------------------

def winch_events(seed: int, legs: int = 12):
    """A simulated winch (paper29, drum 0.4 % off, 2 mm jitter) paying out and in between 18
    and 30 m at 0.5 m/s under a strain 6e-4 +- 3e-4 (20 s period), tracked by the estimator:
    its accepted events with the true strain at them."""
    from cable_vernier.config_file import load_config
    from cable_vernier.core.estimator import EstimatorParams, EstimatorState, LengthEstimator
    from cable_vernier.core.simulator import SimScenario, WinchSimulator
    config = load_config('paper29')
    sc = SimScenario.from_mapping({
        'initial_length': 20.0, 'rate': 100.0,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0, 'radius_error': 0.004},
        'sensors': {'jitter': 0.002, 'miss': 0.02},
        'strain': {'static': 0.0006, 'amplitude': 0.0003, 'period': 20.0},
        'trajectory': [{'length': 30.0 if j % 2 == 0 else 18.0, 'speed': 0.5}
                       for j in range(legs)]}, config)
    est = LengthEstimator(config, EstimatorParams(coiled_at_zero=62.0, path_length=16.0))
    events = []
    for s in WinchSimulator(config, sc, seed=seed).run():
        if est.on_encoder(s.stamp, s.angle) is None and not events \
                and est.state != EstimatorState.TRACKING:
            est.set_length(s.true_length, 0.001)
        est.on_colours(s.stamp, s.rgb)
        events += [(ev, s.strain) for ev in est.pop_events()
                   if ev.accepted and math.isfinite(ev.theta)]
    return events


@pytest.mark.parametrize('seed', [1, 2])
def test_ea_20_percent_softer_is_found_from_the_events(seed):
    # configured EA 25 % stiffer than the true one: e_c = 0.8 e, k = EA_conf / EA = 1.25
    events = winch_events(seed)
    assert len(events) > 300
    est = StiffnessEstimator(ROBOT)
    for ev, strain in events:
        assert est.add_event(0, ev.theta, ev.nominal, ev.span, ev.layer, ev.sensor,
                             0.8 * strain)
    fit = est.fits[0]
    assert fit is not None and fit.sigma < 0.06
    assert abs(fit.k - 1.25) < 3 * fit.sigma, fit
    assert est.status[0].startswith('refined'), est.status[0]
    true_ea = ROBOT.stiffness[0] * 0.8
    # configured 25 % off the true EA; refined within 8 %
    assert abs(est.stiffness[0] / true_ea - 1.0) < 0.08, est.stiffness[0] / true_ea
    assert est.stiffness[1] == ROBOT.stiffness[1]        # the other cables untouched


def test_events_that_cannot_tell_or_disagree_keep_the_configured_ea():
    events = winch_events(1, legs=2)          # 24 m of travel: too few events to tell
    est = StiffnessEstimator(ROBOT)
    for ev, strain in events:
        est.add_event(0, ev.theta, ev.nominal, ev.span, ev.layer, ev.sensor, 0.8 * strain)
    assert est.stiffness[0] == ROBOT.stiffness[0]
    assert 'cannot tell' in est.status[0] or 'no fit' in est.status[0], est.status[0]
    # a prediction 5 times the events' strain (a wrong description): refused, not followed
    est = StiffnessEstimator(ROBOT)
    for ev, strain in winch_events(2):
        est.add_event(0, ev.theta, ev.nominal, ev.span, ev.layer, ev.sensor, 5.0 * strain)
    assert est.fits[0] is not None and est.fits[0].k < 0.4
    assert est.stiffness[0] == ROBOT.stiffness[0], est.status[0]
    assert 'disagree' in est.status[0] or 'refused' in est.status[0], est.status[0]


def test_monitor_takes_the_events_at_the_strain_of_their_stamp():
    monitor = run(3.0, 1, feed=False)          # strains predicted every 0.1 s up to 2.5 s
    t0, e0 = monitor.configured_history[-2]
    t1, e1 = monitor.configured_history[-1]
    monitor.add_event(2, 0.5 * (t0 + t1), 100.0, 20.0, 10.0, 1, 3)
    monitor.add_event(2, t1 + 1.0, 100.0, 20.0, 10.0, 1, 3)       # waits for a prediction
    rows = monitor.stiffness.events[2].rows
    assert len(rows) == 1 and rows[0][5] == pytest.approx(0.5 * (e0[2] + e1[2]))
    assert len(monitor.pending_events[2]) == 1
