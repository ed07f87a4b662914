"""The platform's statics: cable tensions holding it still, and each cable's strain T / EA.

Equilibrium under gravity:  A T + w = 0,  A = -J' (``kinematics``): column i is u_i (and
(R b_i) x u_i for the 6-DOF model), w = [m g; (R c) x m g] with g = (0, 0, -gravity) and c
the centre of mass in the platform frame (translational model: the force only; its moments
are taken by whatever keeps the platform from turning).

Tension distribution (more cables than degrees of freedom): the closed-form method of Pott
et al. (2009), improved: with the mean tension T_m = (T_min + T_max) / 2,

    T = T_m - A^+ (w + A T_m)

the tensions nearest T_m (least squares) that balance w. A cable outside [T_min, T_max] is
held at the bound it passed, the rest solved again, until every cable is within its bounds
(feasible) or fewer free cables than degrees of freedom remain (the pose is outside the
wrench-feasible workspace: no distribution). With as many cables as degrees of freedom the
tensions are unique and must lie within the bounds.

Strain e_i = T_i / EA_i; the cable between the drum and A_i stretches too, so the length
follows the load by de_i (l_i + path_length_i).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_vernier.core.robot.description import RobotDescription, TRANSLATIONAL
from cable_vernier.core.robot.kinematics import jacobian, Pose


def wrench_matrix(robot: RobotDescription, pose: Pose) -> np.ndarray:
    """A (dof, m) of ``A T + w = 0``."""
    return -jacobian(robot, pose).T


def gravity_wrench(robot: RobotDescription, pose: Pose) -> np.ndarray:
    force = np.array([0.0, 0.0, -robot.mass * robot.gravity])
    if robot.model == TRANSLATIONAL:
        return force
    return np.concatenate([force, np.cross(pose.orientation @ robot.centre_of_mass, force)])


@dataclass(frozen=True)
class Tensions:
    feasible: bool
    reason: str
    tensions: np.ndarray | None = None     # N, (m,)


def tensions(robot: RobotDescription, pose: Pose, tension_min: float | None = None,
             tension_max: float | None = None) -> Tensions:
    """The tension distribution of the module doc at ``pose``."""
    lo = robot.tension_min if tension_min is None else tension_min
    hi = robot.tension_max if tension_max is None else tension_max
    a = wrench_matrix(robot, pose)
    w = gravity_wrench(robot, pose)
    m = a.shape[1]
    t = np.full(m, 0.5 * (lo + hi))
    free = np.ones(m, dtype=bool)
    while True:
        if free.sum() < a.shape[0]:
            return Tensions(False, 'no tension distribution within '
                            f'[{lo:g}, {hi:g}] N holds the platform here')
        af = a[:, free]
        rhs = w + a[:, ~free] @ t[~free] + af @ t[free]
        solution, _, rank, _ = np.linalg.lstsq(af, rhs, rcond=None)
        if rank < a.shape[0]:
            return Tensions(False, 'singular pose: the cables cannot balance the load')
        t_free = t[free] - solution
        t[free] = t_free
        low, high = t < lo - 1e-9, t > hi + 1e-9
        if not (low | high).any():
            return Tensions(True, 'feasible', t)
        # hold the worst violation at its bound, free the others at the mean again
        violation = np.where(low, lo - t, np.where(high, t - hi, 0.0))
        k = int(np.argmax(violation))
        t[free] = 0.5 * (lo + hi)
        t[k] = lo if low[k] else hi
        free[k] = False


def strains(robot: RobotDescription, pose: Pose, stiffness: np.ndarray | None = None
            ) -> np.ndarray | None:
    """e_i = T_i / EA_i at ``pose`` (``stiffness``: EA per cable, default the configured
    ones); None outside the wrench-feasible workspace."""
    result = tensions(robot, pose)
    if not result.feasible:
        return None
    ea = robot.stiffness if stiffness is None else np.asarray(stiffness, dtype=float)
    return result.tensions / ea


def strain_covariance(robot: RobotDescription, pose: Pose, covariance: np.ndarray,
                      step: float = 1e-5, stiffness: np.ndarray | None = None,
                      stiffness_sigma: np.ndarray | None = None) -> np.ndarray | None:
    """The strains' variances (m,): the pose's covariance carried through by central
    differences, plus each EA's relative uncertainty (``stiffness_sigma``, default the
    description's; ``stiffness`` as in ``strains``)."""
    e0 = strains(robot, pose, stiffness)
    if e0 is None:
        return None
    dof = covariance.shape[0]
    d = np.zeros((len(e0), dof))
    for k in range(dof):
        delta = np.zeros(dof)
        delta[k] = step
        plus = strains(robot, pose.moved(delta), stiffness)
        minus = strains(robot, pose.moved(-delta), stiffness)
        if plus is None or minus is None:
            return None
        d[:, k] = (plus - minus) / (2 * step)
    sigma_ea = np.array([c.stiffness_sigma for c in robot.cables]) \
        if stiffness_sigma is None else np.asarray(stiffness_sigma, dtype=float)
    return np.einsum('ij,jk,ik->i', d, covariance, d) + (e0 * sigma_ea) ** 2


def setpoint_strains(robot: RobotDescription, pose: Pose
                     ) -> tuple[np.ndarray, np.ndarray] | None:
    """The strains at the pose the controller commands, with their sigmas (each EA's
    relative uncertainty; the platform misses its setpoint by millimetres, which moves the
    statics by far less): what predicts the load while no measured pose passes the
    consistency test (the cables not yet those of one platform). None outside the
    wrench-feasible workspace."""
    e = strains(robot, pose)
    if e is None:
        return None
    sigma = np.array([c.stiffness_sigma for c in robot.cables]) * np.abs(e)
    return e, sigma
