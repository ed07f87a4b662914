"""``cable-vernier watch``: the robot live in the terminal, without ROS tools.

Every winch of the robot description (``--robot``): its health (level of its /diagnostics),
state, length, sigma, predicted strain, residual against the platform pose and last sensor
event; then the platform pose (``platform_pose`` of cdpr_monitor) and the consistency
status. Redrawn ``--rate`` times a second in place on a terminal (plain frames otherwise);
``--duration`` stops after that long (default: until Ctrl-C), ``--once`` prints one frame
after ``--duration`` (default 2 s) and exits.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import time

from cable_vernier.commands.common import positive_float_arg

NAME = 'watch'
HELP = "live terminal view of every winch and the platform (no ROS tools needed)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--robot', default='cdpr4', metavar='FILE',
                        help='robot description naming the winches (a path, or a name in '
                        'config/robots/; default cdpr4)')
    parser.add_argument('--rate', type=positive_float_arg, default=4.0, metavar='HZ',
                        help='redraws per second (default 4)')
    parser.add_argument('--duration', type=positive_float_arg, default=None, metavar='S',
                        help='stop after S seconds (default: until Ctrl-C)')
    parser.add_argument('--once', action='store_true',
                        help='print one frame after --duration (default 2 s) and exit')


def run(args: argparse.Namespace) -> int:
    from cable_vernier.config_file import load_robot
    robot = load_robot(args.robot)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from cable_vernier.ros.watch_node import render, WatchNode
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=context)
    node = WatchNode(robot.names, context=context)
    executor.add_node(node)
    tty = sys.stdout.isatty() and not args.once
    duration = args.duration if args.duration is not None else (2.0 if args.once else None)
    start = time.monotonic()
    next_frame = start
    try:
        while duration is None or time.monotonic() - start < duration:
            executor.spin_once(timeout_sec=0.02)
            if not args.once and time.monotonic() >= next_frame:
                next_frame += 1.0 / args.rate
                width = shutil.get_terminal_size((120, 24)).columns
                text = render(node.view, width)
                sys.stdout.write(('\033[H\033[J' + text) if tty else text + '\n\n')
                sys.stdout.flush()
        if args.once:
            print(render(node.view))
    except KeyboardInterrupt:
        pass
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return 0
