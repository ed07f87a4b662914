"""``robot_sim``: the platform the simulated winches hold (the demo's physical robot).

Subscribes every winch's ``/<winch>/true_cable_length`` (winch_sim's ground truth) and, every
1/``rate`` s, publishes ``/<winch>/true_strain`` (std_msgs/Float64): the strain of that
cable under the platform's statics where the true lengths put it, with the TRUE stiffness
(``core.robot.simulation``). Not a console script: the demo builds it.
"""
from __future__ import annotations

from typing import Any

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.core.robot.description import RobotDescription
from cable_vernier.core.robot.simulation import PlatformSimulation
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


class RobotSimNode(Node):
    def __init__(self, robot: RobotDescription, stiffness_error: np.ndarray,
                 rate: float = 50.0, node_name: str = 'robot_sim', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.robot = robot
        self.sim = PlatformSimulation(robot, stiffness_error)
        self.lengths = np.full(len(robot.cables), np.nan)
        self.pubs = []
        for i, name in enumerate(robot.names):
            self.create_subscription(JointState, f'/{name}/true_cable_length',
                                     self.recorder(i), 100)
            self.pubs.append(self.create_publisher(Float64, f'/{name}/true_strain', 10))
        self.create_timer(1.0 / rate, self.tick)

    def recorder(self, i: int):
        def record(msg: JointState) -> None:
            if msg.position:
                self.lengths[i] = msg.position[0]
        return record

    def tick(self) -> None:
        if np.isnan(self.lengths).any():
            return
        strains = self.sim.update(self.lengths)
        if strains is None:
            return
        for pub, e in zip(self.pubs, strains):
            pub.publish(Float64(data=float(e)))
