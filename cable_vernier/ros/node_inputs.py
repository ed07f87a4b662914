"""The estimator node's inputs taken as serialized (CDR) bytes and decoded by replay's
decoders, and its clock read cheaply.

rclpy's deserialization builds its message classes field by field through checked setters
(about 30 us per JointState or Image on this machine, more than the estimator's own work on
them). The node subscribes joint_states and color_readings raw (``raw=True``, rclpy's public
API) and decodes them with ``bag.fast_cdr``'s decoders, the ones replay uses: rosbags'
message classes, with the field names of rclpy's, so the same conversions
(``pipeline.conversions``) give the same numbers. What those decoders do not recognise
exactly goes to rclpy's ``deserialize_message``, as before.
"""
from __future__ import annotations

import functools
import time
from typing import Any, Callable

from cable_vernier.bag.fast_cdr import fast_decoder
from cable_vernier.bag.io import jazzy_typestore, with_fallback
from rclpy.clock import ClockChange
from rclpy.serialization import deserialize_message


def input_decoder(msg_class: Any, msgtype: str) -> Callable[[bytes], Any]:
    """CDR bytes -> a message of ``msgtype`` (e.g. 'sensor_msgs/msg/JointState'): fast_cdr's
    (rosbags' classes), else rclpy's ``msg_class`` deserialized by rclpy."""
    generic = functools.partial(deserialize_message, message_type=msg_class)
    fast = fast_decoder(msgtype, jazzy_typestore())
    return generic if fast is None else with_fallback(fast, generic)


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
