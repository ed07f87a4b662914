"""Helpers for tests that run real rclpy graphs: wait on the graph, never sleep a fixed time."""
from __future__ import annotations

import time
from typing import Callable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
import rclpy
from rclpy.executors import SingleThreadedExecutor


def spin_until(executor: SingleThreadedExecutor, condition: Callable[[], bool],
               timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.02)
    return condition()


class RosContext:
    """A private rclpy context for one test, shut down on exit."""

    def __enter__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        return self

    def node(self, name: str, **kwargs):
        node = rclpy.create_node(name, context=self.context, **kwargs)
        self.executor.add_node(node)
        return node

    def __exit__(self, *exc):
        for node in list(self.executor.get_nodes()):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)
        return False
