"""The robot core: description, forward kinematics with covariance, consistency, statics."""
import math

from cable_vernier.config_file import load_robot
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.kinematics import cable_lengths, Frame, Trajectory
from cable_vernier.core.robot import consistency, kinematics as K, statics
from cable_vernier.core.robot.description import RobotDescription
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

CDPR4 = load_robot('cdpr4')
CDPR8 = load_robot('cdpr8_6dof')


def pose8(x, y, z, wx=0.0, wy=0.0, wz=0.0):
    return K.Pose(np.array([x, y, z]), K.rotation(np.array([wx, wy, wz])))


def test_shipped_robots_load_and_cdpr4_is_the_demo_frame():
    frame = Frame()
    assert CDPR4.names == ['winch1', 'winch2', 'winch3', 'winch4']
    assert CDPR4.dof == 3 and CDPR8.dof == 6 and len(CDPR8.cables) == 8
    assert np.allclose(CDPR4.exits, frame.anchors()) and np.allclose(
        CDPR4.attachments, frame.attachments())
    p = np.array([8.0, 11.0, 4.0])
    assert np.allclose(K.lengths(CDPR4, K.Pose(p)),
                       cable_lengths(frame.anchors(), frame.attachments(), p))


@pytest.mark.parametrize('change, key', [
    ({'colour': 1}, 'colour'),
    ({'model': 'planar'}, 'model'),
    ({'winches': []}, 'winches'),
    ({'platform': {'mass': -1.0}}, 'platform.mass'),
])
def test_description_errors_name_the_key(change, key):
    data = {'model': 'translational', 'platform': {'mass': 10.0},
            'winches': [{'name': f'w{i}', 'exit': [i, 0, 5], 'stiffness': 1e5}
                        for i in range(4)]}
    data.update(change)
    with pytest.raises(ConfigError) as info:
        RobotDescription.from_mapping(data)
    assert info.value.key == key


def test_a_pose_model_needs_six_cables():
    data = {'model': 'pose', 'platform': {'mass': 10.0},
            'winches': [{'name': f'w{i}', 'exit': [i, 0, 5], 'stiffness': 1e5}
                        for i in range(5)]}
    with pytest.raises(ConfigError, match='at least 6 cables'):
        RobotDescription.from_mapping(data)


@settings(max_examples=60, deadline=None)
@given(st.floats(4, 11), st.floats(3, 7), st.floats(1.5, 4.5),
       st.floats(-0.1, 0.1), st.floats(-0.1, 0.1), st.floats(-0.1, 0.1))
def test_inverse_then_forward_gives_the_pose_back_6dof(x, y, z, wx, wy, wz):
    truth = pose8(x, y, z, wx, wy, wz)
    fk = K.forward(CDPR8, K.lengths(CDPR8, truth), np.full(8, 1e-3))
    assert fk.determined, fk.reason
    assert np.allclose(fk.pose.position, truth.position, atol=1e-7)
    assert np.allclose(fk.pose.orientation, truth.orientation, atol=1e-7)
    assert np.allclose(fk.residuals, 0.0, atol=1e-7)


@settings(max_examples=60, deadline=None)
@given(st.floats(3, 17), st.floats(3, 17), st.floats(1, 12))
def test_inverse_then_forward_gives_the_position_back_3dof(x, y, z):
    p = np.array([x, y, z])
    fk = K.forward(CDPR4, K.lengths(CDPR4, K.Pose(p)), np.full(4, 1e-3))
    assert fk.determined and np.allclose(fk.pose.position, p, atol=1e-7)


def test_covariance_matches_monte_carlo():
    rng = np.random.default_rng(3)
    truth = pose8(6.0, 4.0, 3.5, 0.02, -0.03, 0.05)
    sigmas = np.array([1e-3, 2e-3, 1e-3, 1.5e-3, 1e-3, 1e-3, 3e-3, 1e-3])
    exact = K.lengths(CDPR8, truth)
    errors = []
    fk = None
    for _ in range(1500):
        fk = K.forward(CDPR8, exact + rng.normal(0.0, sigmas), sigmas, start=truth)
        assert fk.determined
        rot = K.rotation_vector(fk.pose.orientation @ truth.orientation.T)
        errors.append(np.concatenate([fk.pose.position - truth.position, rot]))
    sample = np.cov(np.array(errors).T)
    predicted = fk.covariance
    # standard deviations within 10 % (1500 samples: about 2 % of sampling error)
    assert np.allclose(np.sqrt(np.diag(sample)), np.sqrt(np.diag(predicted)), rtol=0.1)
    corr = lambda c: c / np.sqrt(np.outer(np.diag(c), np.diag(c)))  # noqa: E731
    assert np.allclose(corr(sample), corr(predicted), atol=0.08)


def test_jacobian_is_the_derivative_of_the_lengths_along_pose_moved():
    """The Jacobian, the step of the fit (Pose.moved: rotations about world axes, left of R)
    and the covariance's frame agree: central differences of the lengths along moved."""
    for truth in (pose8(6.0, 4.0, 3.5, 0.02, -0.03, 0.05), pose8(9.0, 6.0, 2.5, -0.2, 0.1, 0.3)):
        numeric = np.zeros((8, 6))
        for k in range(6):
            d = np.zeros(6)
            d[k] = 1e-6
            numeric[:, k] = (K.lengths(CDPR8, truth.moved(d))
                             - K.lengths(CDPR8, truth.moved(-d))) / 2e-6
        assert np.allclose(K.jacobian(CDPR8, truth), numeric, atol=1e-7)


def test_consistent_lengths_pass_at_about_the_false_alarm_rate():
    rng = np.random.default_rng(5)
    truth = pose8(7.0, 5.0, 3.0)
    exact = K.lengths(CDPR8, truth)
    fails = sum(not consistency.test(K.forward(CDPR8, exact + rng.normal(0, 1e-3, 8),
                                               np.full(8, 1e-3), start=truth),
                                     alpha=0.05).consistent for _ in range(1000))
    assert 25 < fails < 80          # 5 % of 1000, binomial sd about 7


def test_a_20mm_offset_is_named_only_when_the_geometry_tells_it_apart():
    """Two redundant cables are needed to name the winch, not enough: the 8 residual
    directions live in a plane, and cables whose directions are (nearly) parallel cannot be
    told apart (on the symmetric crossed layout, cables in pairs). Never a wrong name;
    named where no other cable explains the fault; detected nearly everywhere."""
    named = undetermined = missed = 0
    path = Trajectory.around(CDPR8.home, period=40.0)
    for k, position in enumerate([(5.0, 3.0, 2.0), (10.0, 7.0, 4.0), (8.0, 4.5, 3.2),
                                  (4.0, 6.5, 3.5)]
                                 + [tuple(path.position(t)) for t in range(0, 40, 5)]):
        truth = pose8(*position, 0.01, 0.0, -0.02)
        for winch in range(8):
            rng = np.random.default_rng(10 * k + winch)
            measured = K.lengths(CDPR8, truth) + rng.normal(0, 1e-3, 8)
            measured[winch] += 0.020
            result = consistency.test(K.forward(CDPR8, measured, np.full(8, 1e-3)),
                                      names=CDPR8.names)
            if result.consistent:        # a cable the others barely see at this pose
                missed += 1
                continue
            if result.suspect is None:
                assert 'not determined' in result.message
                undetermined += 1
            else:
                assert result.suspect == winch, result.message
                assert abs(result.offset - 0.020) < 0.005
                assert CDPR8.names[winch] in result.message
                named += 1
    assert named >= 3 and undetermined >= 4 and missed <= 2


@pytest.mark.parametrize('winch', range(6))
def test_a_20mm_offset_is_named_with_three_redundant_cables(winch):
    exits = [[0, 0, 15], [20, 0, 15], [20, 20, 15], [0, 20, 15], [10, 0, 15], [10, 20, 15]]
    robot = RobotDescription.from_mapping({
        'model': 'translational', 'platform': {'mass': 40.0},
        'winches': [{'name': f'w{i + 1}', 'exit': e, 'stiffness': 1e6}
                    for i, e in enumerate(exits)]})
    rng = np.random.default_rng(winch)
    measured = K.lengths(robot, K.Pose(np.array([7.0, 8.0, 5.0]))) + rng.normal(0, 1e-3, 6)
    measured[winch] += 0.020
    result = consistency.test(K.forward(robot, measured, np.full(6, 1e-3)),
                              names=robot.names)
    assert result.suspect == winch, result.message
    assert abs(result.offset - 0.020) < 0.005


def test_a_20mm_offset_is_detected_but_not_located_with_one_redundant_cable():
    rng = np.random.default_rng(1)
    measured = K.lengths(CDPR4, K.Pose(np.array([9.0, 8.0, 5.0]))) + rng.normal(0, 1e-3, 4)
    measured[2] += 0.020
    result = consistency.test(K.forward(CDPR4, measured, np.full(4, 1e-3)))
    assert not result.consistent and result.suspect is None
    assert 'cannot be located' in result.message
    # all normalized residuals are equal in size: nothing to tell them apart
    assert np.allclose(np.abs(list(result.normalized.values())), result.worst_normalized)


def test_with_one_winch_missing_the_6dof_robot_detects_but_does_not_name():
    truth = pose8(7.0, 5.0, 3.0)
    measured = K.lengths(CDPR8, truth)
    measured[0] = math.nan
    measured[3] += 0.05
    result = consistency.test(K.forward(CDPR8, measured, np.full(8, 1e-3)))
    assert result.dof == 1 and not result.consistent and result.suspect is None


def test_not_determined_cases():
    lengths = K.lengths(CDPR4, K.Pose(np.array([10.0, 10.0, 5.0])))
    few = lengths.copy()
    few[[1, 2]] = math.nan
    fk = K.forward(CDPR4, few, np.full(4, 1e-3))
    assert not fk.determined and '2 cables have a length' in fk.reason
    assert not consistency.test(fk).tested
    # the platform in the plane of the exits: the cables give no vertical stiffness
    flat = K.Pose(np.array([10.0, 10.0, 15.0]))
    fk = K.forward(CDPR4, K.lengths(CDPR4, flat), np.full(4, 1e-3), start=flat)
    assert not fk.determined and 'singular' in fk.reason
    # exactly determined: a pose, but nothing to test
    three = lengths.copy()
    three[3] = math.nan
    fk = K.forward(CDPR4, three, np.full(4, 1e-3))
    assert fk.determined and fk.redundancy == 0
    assert consistency.test(fk).message == 'not tested: no redundant cable'


def test_chi2_survival_function_known_values():
    assert abs(consistency.chi2_sf(3.841459, 1) - 0.05) < 1e-6
    assert abs(consistency.chi2_sf(18.307038, 10) - 0.05) < 1e-6
    assert abs(consistency.chi2_sf(2.0, 2) - math.exp(-1.0)) < 1e-12
    assert abs(consistency.chi2_threshold(3, 0.01) - 11.344867) < 1e-5


@pytest.mark.parametrize('robot, pose', [
    (CDPR4, K.Pose(np.array([7.0, 8.5, 4.25]))),
    (CDPR8, pose8(6.0, 4.0, 3.5, 0.02, -0.03, 0.05)),
])
def test_tensions_balance_gravity_within_bounds(robot, pose):
    result = statics.tensions(robot, pose)
    assert result.feasible
    t = result.tensions
    a = statics.wrench_matrix(robot, pose)
    assert np.allclose(a @ t + statics.gravity_wrench(robot, pose), 0.0, atol=1e-6)
    assert np.all(t >= robot.tension_min - 1e-6) and np.all(t <= robot.tension_max + 1e-6)
    assert np.allclose(statics.strains(robot, pose), t / robot.stiffness)


def test_minimum_tension_is_held_by_the_distribution():
    # near a corner the mean tension would ask a push of the far cable: held at the minimum
    pose = K.Pose(np.array([2.0, 2.0, 10.0]))
    a = statics.wrench_matrix(CDPR4, pose)
    w = statics.gravity_wrench(CDPR4, pose)
    mean = np.full(4, 1000.0)
    unbounded = mean - np.linalg.pinv(a) @ (w + a @ mean)
    assert unbounded.min() < 0.0
    held = statics.tensions(CDPR4, pose, tension_min=10.0, tension_max=1990.0)
    assert held.feasible and np.isclose(held.tensions.min(), 10.0)
    assert np.allclose(a @ held.tensions + w, 0.0, atol=1e-6)
    # a suspended robot cannot pull every cable harder than its weight allows
    assert not statics.tensions(CDPR4, pose, tension_min=200.0, tension_max=2000.0).feasible


def test_outside_the_workspace_there_is_no_distribution():
    above = K.Pose(np.array([10.0, 10.0, 16.0]))     # the cables would have to push
    assert not statics.tensions(CDPR4, above).feasible
    assert statics.strains(CDPR4, above) is None


def test_strain_covariance_is_positive_and_grows_with_the_pose_uncertainty():
    pose = pose8(7.0, 5.0, 3.0)
    small = statics.strain_covariance(CDPR8, pose, np.eye(6) * 1e-8)
    large = statics.strain_covariance(CDPR8, pose, np.eye(6) * 1e-4)
    assert np.all(small > 0) and np.all(large >= small)


def test_setpoint_strains_are_the_statics_with_the_stiffness_uncertainty():
    pose = pose8(7.0, 5.0, 3.0, 0.02)
    e, sigma = statics.setpoint_strains(CDPR8, pose)
    assert np.allclose(e, statics.strains(CDPR8, pose))
    # the same sigma as the monitor's with an exact pose
    assert np.allclose(sigma ** 2, statics.strain_covariance(CDPR8, pose, np.zeros((6, 6))))
    assert np.all(sigma > 0.09 * e) and np.all(sigma < 0.11 * e)
    assert statics.setpoint_strains(CDPR4, K.Pose(np.array([10.0, 10.0, 16.0]))) is None


def test_the_6dof_load_changes_as_the_demo_path_starts():
    # Why the blend needs a prediction (doc/robot.md): over the demo path's first 6 s the
    # tension distribution of the 6-DOF robot moves a cable's strain by 4.8e-4 (12 mm of
    # stretch on 25 m of cable and path), the 4-winch robot's by 0.6e-4 at most.
    for robot, low, high in ((CDPR8, 4e-4, 1.0), (CDPR4, 0.0, 1e-4)):
        path = Trajectory.around(robot.home, period=40.0)
        e = np.array([statics.strains(robot, K.Pose(path.position(t)))
                      for t in np.arange(0.0, 6.01, 0.5)])
        change = float(np.max(e.max(axis=0) - e.min(axis=0)))
        assert low < change < high
