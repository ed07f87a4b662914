"""The demo's figures: each winch's errors against the simulated truth, the platform's pose
error (the live demo, ``app.demo``, and the lockstep demo, ``app.demo_lockstep``)."""
from __future__ import annotations

from typing import Any

from cable_vernier.core.robot import kinematics
from cable_vernier.core.robot.description import RobotDescription
import numpy as np


def statistics(r: Any, radius: float) -> dict[str, Any]:
    """Errors over the tracking phase against the truth, and the encoder-only baseline."""
    # Over CAN (--via can) the bridge stamps at reception, not with the simulator's stamps:
    # there the truth is interpolated at the estimate's stamp (an exact stamp is used as is).
    truth_ns = np.array(sorted(r.truth), dtype=np.int64)
    if truth_ns.size < 2:
        return {'samples': 0}
    truth_len = np.array([r.truth[ns] for ns in truth_ns])
    truth_t = (truth_ns - truth_ns[0]).astype(float)

    def true(ns: int) -> float:
        return r.truth[ns] if ns in r.truth else float(np.interp(
            ns - truth_ns[0], truth_t, truth_len))
    pairs = [(ns, est) for ns, est in r.estimate
             if ns in r.angle and truth_ns[0] <= ns <= truth_ns[-1]]
    if not pairs:
        return {'samples': 0}
    first = pairs[0][0]
    base_length, base_angle = true(first), r.angle[first]
    times = np.array([(ns - first) * 1e-9 for ns, _ in pairs])
    error = np.array([est - true(ns) for ns, est in pairs])
    encoder = np.array([base_length + radius * (r.angle[ns] - base_angle) - true(ns)
                        for ns, _ in pairs])
    return {'samples': len(pairs), 'times': times, 'error': error, 'encoder_error': encoder,
            'rms': float(np.sqrt(np.mean(error ** 2))), 'max': float(np.max(np.abs(error))),
            'encoder_only_rms': float(np.sqrt(np.mean(encoder ** 2))),
            'encoder_only_max': float(np.max(np.abs(encoder)))}


def platform_statistics(robot: RobotDescription, records: list[Any],
                        poses: list[tuple[int, np.ndarray, np.ndarray]], since_ns: int,
                        until_ns: int | None = None) -> dict[str, Any]:
    """The monitor's pose against where the true cables hold the platform (forward
    kinematics of the true lengths, interpolated at the pose's stamp, every cable alike)."""
    series = []
    for r in records:
        ns = np.array(sorted(r.truth), dtype=np.int64)
        series.append((ns, np.array([r.truth[k] for k in ns])))
    if any(len(ns) < 2 for ns, _ in series):
        return {'position_rms': None, 'position_max': None, 'orientation_rms': None,
                'samples': 0}
    base = min(ns[0] for ns, _ in series)
    position, rotation, stamps = [], [], []
    truth_pose = None
    # How far the true cables are from holding one rigid platform: millimetres when the
    # drives follow the path; more when the process fell behind its inputs (the drives
    # stop on a late command), and then the platform figures say little.
    true_residual = 0.0
    truth_misfit: list[tuple[int, float]] = []    # (stamp ns, the true cables' worst misfit)
    for stamp, p, r in poses:
        if stamp < since_ns or (until_ns is not None and stamp >= until_ns):
            continue
        if any(not ns[0] <= stamp <= ns[-1] for ns, _ in series):
            continue
        lengths = np.array([np.interp(stamp - base, ns - base, v) for ns, v in series])
        fk = kinematics.forward(robot, lengths, np.full(len(lengths), 1e-3), start=truth_pose)
        if not fk.determined:
            continue
        truth_pose = fk.pose
        true_residual = max(true_residual, float(np.max(np.abs(fk.residuals))))
        truth_misfit.append((stamp, float(np.max(np.abs(fk.residuals)))))
        position.append(np.linalg.norm(p - fk.pose.position))
        rotation.append(np.linalg.norm(kinematics.rotation_vector(r @ fk.pose.orientation.T)))
        stamps.append(stamp)
    if not position:
        return {'position_rms': None, 'position_max': None, 'orientation_rms': None,
                'samples': 0}
    position, rotation = np.array(position), np.array(rotation)
    return {'position_rms': float(np.sqrt(np.mean(position ** 2))),
            'position_max': float(np.max(position)),
            'orientation_rms': float(np.sqrt(np.mean(rotation ** 2))),
            'samples': len(position), 'true_residual_max': true_residual,
            'truth_misfit': truth_misfit,
            'times': (np.array(stamps) - since_ns) * 1e-9, 'position_error': position}
