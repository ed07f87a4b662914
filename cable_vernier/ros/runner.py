"""Running a node as a program: one-line errors for bad parameters, clean shutdown.

Follows demo_nodes_py's talker (catch KeyboardInterrupt and ExternalShutdownException, then
``rclpy.try_shutdown()``), with one change: rclpy's own signal handlers are not installed, so
on Ctrl-C or SIGTERM the context is still valid when ``node.stop()`` runs and a node that
moves hardware can still publish its stop command.
"""
from __future__ import annotations

import signal
import sys
import time
from typing import Any, Callable, Sequence

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.core.errors import VernierError
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions


def raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def stop_nodes(nodes) -> None:
    for node in nodes:
        stop = getattr(node, 'stop', None)
        if stop is not None:
            try:
                stop()
            except Exception as exc:  # noqa: BLE001 - keep stopping the others
                print(f'{node.get_name()}: stop failed: {exc}', file=sys.stderr)


def deliver_answers(executor, seconds: float = 0.3) -> None:
    """Spin briefly after stop(): service calls that stop() answered (a pending auto_init)
    are sent before the node goes away, instead of leaving their callers waiting."""
    deadline = time.monotonic() + seconds
    try:
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def run_nodes(program: str, build: Callable[[], list], args: Sequence[str] | None = None,
              duration: float | None = None,
              executor_factory: Callable[[], Any] = SingleThreadedExecutor) -> int:
    """``build()`` the nodes, spin them in one executor until interrupted (or ``duration`` s).

    A VernierError (ConfigError...) raised while building is one line on stderr, exit 2.
    """
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's errors on bad --ros-args have no base class
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f'{program}: error: bad ROS arguments: {first}', file=sys.stderr)
        return 2
    previous = signal.signal(signal.SIGTERM, raise_interrupt)
    nodes: list = []
    executor = None
    try:
        # One handler for Ctrl-C and SIGTERM however far start-up got: a stop while the
        # nodes are built or added to the executor is a clean stop too, not a traceback.
        try:
            built = build()
        except VernierError as exc:
            print(f'{program}: error: {exc}', file=sys.stderr)
            return 2
        nodes.extend(built)
        executor = executor_factory()
        for node in nodes:
            executor.add_node(node)
        clock = nodes[0].get_clock() if nodes else None
        end = None
        if duration is not None and clock is not None:
            end = clock.now().nanoseconds + int(duration * 1e9)
        # Short waits so Ctrl-C is seen even when no message arrives.
        while rclpy.ok() and (end is None or clock.now().nanoseconds < end):
            executor.spin_once(timeout_sec=0.1)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if rclpy.ok():
            stop_nodes(nodes)
            if executor is not None:
                deliver_answers(executor)
        for node in nodes:
            node.destroy_node()
        signal.signal(signal.SIGTERM, previous)
        rclpy.try_shutdown()


def strip_ros_args(argv: Sequence[str]) -> list[str]:
    """Arguments before --ros-args (for programs with their own options)."""
    argv = list(argv)
    return argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
