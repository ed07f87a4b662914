"""The estimator node's clock, read cheaply.

rclpy's ``Clock.now()`` builds a Time object through checked setters (about 10 us a call on
this machine, read once per input message for the stamp check): while ROS time is not
active the node clock is the system clock, read here with ``time.time_ns``.
"""
from __future__ import annotations

import time
from typing import Any

from rclpy.clock import ClockChange


class NodeClock:
    """The node clock in float seconds. While ROS time is not active the node clock is the
    system clock (rcl reads CLOCK_REALTIME, as ``time.time_ns``), read here without rclpy's
    Time objects (about 10 us a call); under ROS time (use_sim_time), rclpy's clock. ``changed``
    is told the clock's jumps (the node's jump callback: activation and deactivation)."""

    def __init__(self, clock: Any) -> None:
        self.clock = clock
        self.system = not clock.ros_time_is_active

    def changed(self, clock_change: Any) -> None:
        if clock_change == ClockChange.ROS_TIME_ACTIVATED:
            self.system = False
        elif clock_change == ClockChange.ROS_TIME_DEACTIVATED:
            self.system = True

    def now(self) -> float:
        if self.system:
            return time.time_ns() * 1e-9
        return self.clock.now().nanoseconds * 1e-9
