"""``cable-vernier bringup FILE.yaml``: the nodes of several winches in one process."""
from __future__ import annotations

import argparse

NAME = 'bringup'
HELP = ('run the estimator (and simulator) nodes of several winches, each in its namespace; '
        'over CAN with a can_bridge (simulated devices or the robot\'s bus)')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('file', metavar='FILE.yaml',
                        help='bring-up file (see config/bringup_cdpr4.yaml, and '
                             'config/bringup_cdpr4_can.yaml for CAN), a path or a name in '
                             'config/')
    parser.add_argument('--duration', type=float, metavar='S',
                        help='stop after S seconds (default: run until Ctrl-C)')
    parser.add_argument('--ros-args', nargs=argparse.REMAINDER, dest='ros_args', default=[],
                        metavar='ARG', help='the rest goes to ROS, e.g. --ros-args --log-level '
                        'warn')


def run(args: argparse.Namespace) -> int:
    from cable_vernier.app.bringup import load_bringup, run_bringup
    load_bringup(args.file)   # a bad file is a one-line error before ROS starts
    ros_args = ['cable-vernier'] + (['--ros-args', *args.ros_args] if args.ros_args else [])
    return run_bringup(args.file, duration=args.duration, args=ros_args)
