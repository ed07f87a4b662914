"""Inverse and forward kinematics of a cable robot, with the pose's uncertainty.

Cable i leaves the frame at A_i and holds the platform at B_i = p + R b_i; its length is
l_i = |A_i - B_i| and its unit vector from the platform to the frame u_i = (A_i - B_i) / l_i.
A small change of pose (dp, and a small rotation dw about world axes: R -> exp([dw]x) R)
changes the length by

    dl_i = -u_i . dp - ((R b_i) x u_i) . dw      J_i = -[u_i', ((R b_i) x u_i)']

(for the translational model only the first three columns). -J' is the wrench matrix of the
statics (``statics``).

Forward kinematics: the pose minimizing sum_i ((L_i - l_i(pose)) / sigma_i)^2 over the
cables that have a length, by Gauss-Newton with a Levenberg damping that is dropped as it
converges. Its covariance is (J' W J)^-1, W = diag(1 / sigma_i^2), at the solution (first
order: the lengths' errors independent and Gaussian).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

import numpy as np

from cable_vernier.core.robot.description import RobotDescription, TRANSLATIONAL

# J'WJ whose condition number exceeds this is singular: the cables do not fix the pose.
MAX_CONDITION = 1e10


def rotation(w: np.ndarray) -> np.ndarray:
    """exp([w]x): the rotation by |w| rad about w (Rodrigues)."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = np.asarray(w, dtype=float) / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def rotation_vector(r: np.ndarray) -> np.ndarray:
    """log of a rotation matrix, the inverse of ``rotation`` (angles below pi)."""
    c = max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0))
    angle = math.acos(c)
    if angle < 1e-12:
        return np.zeros(3)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return v * angle / (2.0 * math.sin(angle))


def quaternion(r: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a rotation matrix (geometry_msgs order)."""
    w = rotation_vector(r)
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.array([0.0, 0.0, 0.0, 1.0])
    axis = w / angle
    return np.concatenate([axis * math.sin(angle / 2), [math.cos(angle / 2)]])


@dataclass(frozen=True)
class Pose:
    position: np.ndarray                        # (3,), world frame, m
    orientation: np.ndarray = field(default_factory=lambda: np.eye(3))   # R: platform -> world

    def moved(self, delta: np.ndarray) -> 'Pose':
        """The pose after a step [dp, dw] (dw only for the 6-DOF model)."""
        r = self.orientation if len(delta) == 3 else rotation(delta[3:]) @ self.orientation
        return Pose(self.position + delta[:3], r)


def attachment_points(robot: RobotDescription, pose: Pose) -> np.ndarray:
    """B_i in the world frame, (m, 3)."""
    return pose.position + robot.attachments @ pose.orientation.T


def lengths(robot: RobotDescription, pose: Pose) -> np.ndarray:
    """Inverse kinematics: l_i = |A_i - B_i|, shape (m,)."""
    return np.linalg.norm(robot.exits - attachment_points(robot, pose), axis=1)


def unit_vectors(robot: RobotDescription, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """(u, R b): u_i from B_i towards A_i, (m, 3) each."""
    rb = robot.attachments @ pose.orientation.T
    d = robot.exits - (pose.position + rb)
    return d / np.linalg.norm(d, axis=1)[:, None], rb


def jacobian(robot: RobotDescription, pose: Pose) -> np.ndarray:
    """dl/d(pose), (m, dof): J_i = -[u_i', ((R b_i) x u_i)'] (module doc)."""
    u, rb = unit_vectors(robot, pose)
    if robot.model == TRANSLATIONAL:
        return -u
    return -np.hstack([u, np.cross(rb, u)])


@dataclass(frozen=True)
class ForwardResult:
    """The pose from the lengths, or why there is none (``determined`` False)."""

    determined: bool
    reason: str
    pose: Pose | None = None
    covariance: np.ndarray | None = None   # (dof, dof): position, then rotation (world)
    used: tuple[int, ...] = ()             # indices of the cables fitted
    residuals: np.ndarray | None = None    # L_i - l_i(pose), cables in ``used`` order
    sigmas: np.ndarray | None = None
    jacobian: np.ndarray | None = None     # at the pose, rows in ``used`` order
    iterations: int = 0

    @property
    def redundancy(self) -> int:
        return len(self.used) - (self.covariance.shape[0] if self.covariance is not None else 0)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of two (m, 3) arrays (np.cross costs more at these sizes)."""
    return np.column_stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]])


def forward(robot: RobotDescription, measured: np.ndarray, sigmas: np.ndarray,
            start: Pose | None = None, max_iterations: int = 50,
            tolerance: float = 1e-7) -> ForwardResult:
    """The pose from the lengths ``measured`` (NaN: no length) with their ``sigmas`` (m).

    Gauss-Newton steps; a step that does not lower the cost is retried with a Levenberg
    damping (also used from the first step when there is no ``start``). Converged when a
    step is below ``tolerance`` (m, rad). Not determined when fewer cables than degrees of
    freedom have a length, when they do not fix the pose (J'WJ singular) or when it does
    not converge."""
    measured = np.asarray(measured, dtype=float)
    sigmas = np.asarray(sigmas, dtype=float)
    ok = np.isfinite(measured) & np.isfinite(sigmas) & (sigmas > 0)
    used = tuple(int(i) for i in np.flatnonzero(ok))
    dof = robot.dof
    if len(used) < dof:
        return ForwardResult(False, f'{len(used)} cables have a length, the '
                             f'{robot.model} model needs {dof}', used=used)
    index = list(used)
    exits = robot.exits[index]
    attach = robot.attachments[index]
    L = measured[index]
    s = sigmas[index]
    w = 1.0 / (s * s)
    translational = robot.model == TRANSLATIONAL

    def evaluate(pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        rb = attach if translational else attach @ pose.orientation.T
        d = exits - pose.position - rb
        lengths_now = np.sqrt(np.einsum('ij,ij->i', d, d))
        r = L - lengths_now
        return rb, d / lengths_now[:, None], r, float(np.dot(w, r * r))

    def jac(rb: np.ndarray, u: np.ndarray) -> np.ndarray:
        return -u if translational else -np.hstack([u, _cross(rb, u)])

    if start is None and not translational:
        # A cable robot has other poses with the same lengths (a platform turned over):
        # from the home position, first the position at the home orientation, then all.
        first = forward(robot.fixed_orientation, measured, sigmas, None, max_iterations,
                        tolerance)
        if first.determined:
            start = first.pose
    pose = start if start is not None else Pose(np.array(robot.home, dtype=float))
    rb, u, r, cost = evaluate(pose)
    damping = 0.0 if start is not None else 1e-3
    converged = False
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        j = jac(rb, u)
        jw = j.T * w
        h = jw @ j
        g = jw @ r
        try:
            step = np.linalg.solve(h + damping * np.diag(np.diag(h)) if damping else h, g)
        except np.linalg.LinAlgError:
            if damping == 0.0:
                damping = 1e-3
                continue
            return ForwardResult(False, 'singular pose: the cables do not fix the platform',
                                 used=used, iterations=iterations)
        candidate = pose.moved(step)
        c_rb, c_u, c_r, c_cost = evaluate(candidate)
        small = float(np.max(np.abs(step))) < tolerance
        if c_cost <= cost or not math.isfinite(cost):
            pose, rb, u, r, cost = candidate, c_rb, c_u, c_r, c_cost
            damping = damping / 10.0 if damping > 1e-9 else 0.0
            if small:
                converged = True
                break
        elif small:        # at the minimum to rounding
            converged = True
            break
        else:
            damping = damping * 10.0 if damping else 1e-3
            if damping > 1e8:
                break
    if not converged:
        return ForwardResult(False, f'forward kinematics did not converge in {iterations} '
                             'iterations', used=used, iterations=iterations)
    if not translational and np.linalg.norm(rotation_vector(pose.orientation)) > robot.max_tilt:
        # another pose with the same lengths (the platform turned over, say)
        return ForwardResult(False, 'the pose found is turned more than platform.max_tilt '
                             f'({robot.max_tilt:g} rad) from home', used=used,
                             iterations=iterations)
    j = jac(rb, u)
    h = (j.T * w) @ j
    if not np.all(np.isfinite(h)) or np.linalg.cond(h) > MAX_CONDITION:
        return ForwardResult(False, 'singular pose: the cables do not fix the platform',
                             used=used, iterations=iterations)
    covariance = np.linalg.inv(h)
    return ForwardResult(True, 'determined', pose, 0.5 * (covariance + covariance.T), used,
                         r, s, j, iterations)


def _subset(robot: RobotDescription, used: tuple[int, ...]) -> RobotDescription:
    return replace(robot, cables=tuple(robot.cables[i] for i in used))
