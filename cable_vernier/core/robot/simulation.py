"""The robot as the demo simulates it: the strain each cable takes under the platform's
statics with its TRUE stiffness (not the configured one).

The platform is where the controller holds it (the demo's trajectory; its start during
auto-initialization): the strain depends on the pose only through the cable directions, so
the few millimetres by which the true cables miss it do not matter, while the cables moved
one at a time during auto-initialization, taken as a platform, would load it absurdly.
Where no tension distribution holds the platform the strain keeps its last value.
"""
from __future__ import annotations

import numpy as np

from cable_vernier.core.robot import statics
from cable_vernier.core.robot.description import RobotDescription
from cable_vernier.core.robot.kinematics import Pose


class PlatformSimulation:
    def __init__(self, robot: RobotDescription, stiffness_error: np.ndarray) -> None:
        """``stiffness_error``: the true EA_i = configured EA_i (1 + error_i)."""
        self.robot = robot
        self.true_stiffness = robot.stiffness * (1.0 + np.asarray(stiffness_error, float))
        self.strains: np.ndarray | None = None

    def update(self, pose: Pose) -> np.ndarray | None:
        """The strains with the platform at ``pose`` (None until there is one)."""
        e = statics.strains(self.robot, pose, self.true_stiffness)
        if e is not None:
            self.strains = e
        return self.strains
