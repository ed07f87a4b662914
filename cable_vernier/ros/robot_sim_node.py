"""``robot_sim``: the platform the simulated winches hold (the demo's physical robot).

Every 1/``rate`` s, publishes ``/<winch>/true_strain`` (std_msgs/Float64): the strain of
that cable under the platform's statics, the platform where ``platform()`` (the demo's
controller) holds it, with the TRUE stiffness (``core.robot.simulation``). Not a console
script: the demo builds it.
"""
from __future__ import annotations

from typing import Any, Callable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.core.robot.description import RobotDescription
from cable_vernier.core.robot.kinematics import Pose
from cable_vernier.core.robot.simulation import PlatformSimulation
import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64


class RobotSimNode(Node):
    def __init__(self, robot: RobotDescription, stiffness_error: np.ndarray,
                 platform: Callable[[], Pose], rate: float = 10.0,
                 node_name: str = 'robot_sim', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.robot = robot
        self.sim = PlatformSimulation(robot, stiffness_error)
        self.platform = platform
        self.pubs = [self.create_publisher(Float64, f'/{name}/true_strain', 10)
                     for name in robot.names]
        self.create_timer(1.0 / rate, self.tick)

    def tick(self) -> None:
        strains = self.sim.update(self.platform())
        if strains is None:
            return
        for pub, e in zip(self.pubs, strains):
            pub.publish(Float64(data=float(e)))
