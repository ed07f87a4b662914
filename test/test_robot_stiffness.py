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
