"""Keep DDS traffic on this host (doc/deployment.md, networking).

``confine_discovery()`` defaults ROS_AUTOMATIC_DISCOVERY_RANGE to LOCALHOST; every module that
imports rclpy goes through ``cable_vernier.ros`` which calls it first. ``enter_private_netns()``
moves the calling (single-threaded) process into a new network namespace with only loopback
up, when running as root: the test suite does it before any ROS process starts.
"""
from __future__ import annotations

import ctypes
import os
import socket
import subprocess

CLONE_NEWNET = 0x40000000


def confine_discovery() -> None:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def in_private_netns() -> bool:
    """True when only loopback is visible (our own namespace, or a machine without NICs)."""
    return [name for _, name in socket.if_nameindex()] == ['lo']


def enter_private_netns() -> bool:
    """Unshare the network namespace and bring loopback up; False when not possible."""
    if os.environ.get('CABLE_VERNIER_NETNS') == '1' or in_private_netns():
        return True
    if not hasattr(os, 'geteuid') or os.geteuid() != 0:
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(CLONE_NEWNET) != 0:
        return False
    subprocess.run(['ip', 'link', 'set', 'lo', 'up'], check=True)
    os.environ['CABLE_VERNIER_NETNS'] = '1'
    return True
