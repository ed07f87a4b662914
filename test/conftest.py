"""Test-suite set-up: DDS confined to this host, and a private network namespace as root."""
import os

from cable_vernier.netns import confine_discovery, enter_private_netns

confine_discovery()
os.environ.setdefault('MPLBACKEND', 'Agg')


def pytest_configure(config):
    # Before any test imports rclpy (its threads would stay in the old namespace).
    config.private_netns = enter_private_netns()


def pytest_report_header(config):
    netns = 'private network namespace' if getattr(config, 'private_netns', False) else \
        'host network (not root: discovery range LOCALHOST only)'
    return [f'ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]}; '
            f'{netns}']
