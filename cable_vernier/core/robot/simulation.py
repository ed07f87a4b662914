"""The robot as a simulation sees it: where the true cables hold the platform, and the
strain each cable takes there with its TRUE stiffness (not the configured one).

The simulated winches pay their cables out; the platform is where the true lengths put it
(forward kinematics, every cable weighted alike); the tensions holding it there follow the
tension distribution of ``statics``, and each cable's strain T_i / EA_true_i goes back to
its simulated winch. Where no distribution holds the platform (the cables moved one by one
during auto-initialization, say), the strain keeps its last value.
"""
from __future__ import annotations

import numpy as np

from cable_vernier.core.robot import kinematics, statics
from cable_vernier.core.robot.description import RobotDescription


class PlatformSimulation:
    def __init__(self, robot: RobotDescription, stiffness_error: np.ndarray) -> None:
        """``stiffness_error``: the true EA_i = configured EA_i (1 + error_i)."""
        self.robot = robot
        self.true_stiffness = robot.stiffness * (1.0 + np.asarray(stiffness_error, float))
        self.pose: kinematics.Pose | None = None
        self.strains: np.ndarray | None = None

    def update(self, true_lengths: np.ndarray) -> np.ndarray | None:
        """The strains for the true lengths now (None until there is one)."""
        fk = kinematics.forward(self.robot, true_lengths, np.full(len(true_lengths), 1e-3),
                                start=self.pose)
        if not fk.determined:
            return self.strains
        self.pose = fk.pose
        e = statics.strains(self.robot, fk.pose, self.true_stiffness)
        if e is not None:
            self.strains = e
        return self.strains
