"""What an operator watches, without ROS tools: every winch's state, length, sigma, last event
and sensor health, and the platform pose when a monitor publishes one.

``Watcher`` listens (it calls nothing): ``/diagnostics`` (the estimators' status: state,
sigma, sensor health, counters), each winch's ``cable_length`` (latest length and velocity,
and the rate they arrive at) and ``vernier_events`` (the last matched event), and a
``platform_pose`` (geometry_msgs/PoseWithCovarianceStamped) if one is published. Winches
are found on the graph like ``cable-vernier auto-init --all`` finds them, again every few
seconds, so a winch started later appears. Used by ``cable-vernier watch``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
import time
from typing import Any, Callable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.pipeline.winch import EVENT_FIELDS
from cable_vernier.ros.operator_client import namespace_of, OperatorClient
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

REDISCOVER_PERIOD = 3.0     # s between looks for winches started later
RATE_WINDOW = 2.0           # s over which the length rate is counted


@dataclass
class WinchView:
    """The latest of one winch."""

    node: str
    level: int | None = None             # of its /diagnostics status
    message: str = ''
    values: dict[str, str] = field(default_factory=dict)
    status_at: float | None = None       # monotonic time of the status
    length: float | None = None
    velocity: float | None = None
    length_at: float | None = None       # monotonic time of the latest length
    arrivals: list[float] = field(default_factory=list)   # over RATE_WINDOW
    event: dict[str, float] | None = None
    events: int = 0

    @property
    def namespace(self) -> str:
        return namespace_of(self.node)

    def rate(self, now: float) -> float:
        recent = [t for t in self.arrivals if now - t <= RATE_WINDOW]
        return len(recent) / RATE_WINDOW

    def sensors(self) -> dict[str, str]:
        return {k: v for k, v in self.values.items() if k.startswith('sensor_')}

    def number(self, key: str) -> float | None:
        try:
            value = float(self.values.get(key, ''))
        except ValueError:
            return None
        return value if math.isfinite(value) else None

    def as_dict(self, now: float) -> dict[str, Any]:
        sigma = self.number('sigma')
        return {
            'node': self.node, 'namespace': self.namespace,
            'level': self.level, 'message': self.message,
            'state': self.values.get('state'),
            'length': self.length, 'velocity': self.velocity,
            'sigma': sigma,
            'length_age': None if self.length_at is None else round(now - self.length_at, 3),
            'length_rate': round(self.rate(now), 1),
            'sensors': self.sensors(),
            'last_event': self.event, 'events': self.events}


@dataclass
class PoseView:
    position: tuple[float, float, float] | None = None
    orientation: tuple[float, float, float, float] | None = None
    position_sigma: tuple[float, float, float] | None = None
    at: float | None = None

    def as_dict(self, now: float) -> dict[str, Any] | None:
        if self.position is None:
            return None
        return {'position': list(self.position), 'orientation': list(self.orientation),
                'position_sigma': list(self.position_sigma),
                'age': round(now - self.at, 3)}


class Watcher:
    """Subscriptions of one operator client; ``views`` and ``pose`` hold the latest."""

    def __init__(self, client: OperatorClient, nodes: list[str] | None,
                 pose_topic: str = '/platform_pose') -> None:
        self.client = client
        self.fixed = nodes is not None          # the winches were named: no rediscovery
        self.views: dict[str, WinchView] = {}
        self.pose = PoseView()
        self.last_look = -math.inf
        node = client.node
        node.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, 100)
        node.create_subscription(PoseWithCovarianceStamped, pose_topic, self.on_pose,
                                 qos_profile_sensor_data)
        for path in nodes or []:
            self.add(path)

    def add(self, path: str) -> None:
        if path in self.views:
            return
        view = self.views[path] = WinchView(path)
        ns = view.namespace.rstrip('/')
        node = self.client.node
        # Only the latest is shown: best effort, short queues.
        node.create_subscription(JointState, f'{ns}/cable_length',
                                 lambda m: self.on_length(m, view), qos_profile_sensor_data)
        node.create_subscription(Float64MultiArray, f'{ns}/vernier_events',
                                 lambda m: self.on_events(m, view), 10)

    def look(self, now: float) -> None:
        """Find winches started since the last look (unless they were named)."""
        # (discovery takes about a second: look often until a winch is found)
        period = REDISCOVER_PERIOD if self.views else 0.2
        if self.fixed or now - self.last_look < period:
            return
        self.last_look = now
        for path in self.client.estimators():
            self.add(path)

    def spin_for(self, seconds: float, until: Callable[[], bool] | None = None) -> None:
        deadline = time.monotonic() + seconds
        while True:
            now = time.monotonic()
            if now >= deadline or (until is not None and until()):
                return
            self.look(now)
            self.client.executor.spin_once(timeout_sec=min(0.02, deadline - now))

    def heard_from_all(self) -> bool:
        """Every winch watched has sent its status, and its length when it has one."""
        return bool(self.views) and all(
            v.level is not None and (v.length is not None or v.values.get('state') != 'tracking')
            for v in self.views.values())

    # --- callbacks ----------------------------------------------------------------------

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            # The estimator names its status '<node>: cable length'.
            view = self.views.get(status.name.split(': ', 1)[0])
            if view is not None:
                view.level = int.from_bytes(status.level, 'little') \
                    if isinstance(status.level, bytes) else int(status.level)
                view.message = status.message
                view.values = {kv.key: kv.value for kv in status.values}
                view.status_at = time.monotonic()

    @staticmethod
    def on_length(msg: JointState, view: WinchView) -> None:
        if not msg.position:
            return
        now = time.monotonic()
        view.length = float(msg.position[0])
        view.velocity = float(msg.velocity[0]) if msg.velocity else None
        view.length_at = now
        view.arrivals.append(now)
        if len(view.arrivals) > 64 and now - view.arrivals[0] > RATE_WINDOW:
            view.arrivals[:] = [t for t in view.arrivals if now - t <= RATE_WINDOW]

    @staticmethod
    def on_events(msg: Float64MultiArray, view: WinchView) -> None:
        width = len(EVENT_FIELDS)
        data = list(msg.data)
        rows = len(data) // width
        if rows == 0 or len(data) % width:
            return                  # not the estimator's layout: nothing to show
        view.events += rows
        view.event = dict(zip(EVENT_FIELDS, data[(rows - 1) * width:]))

    def on_pose(self, msg: PoseWithCovarianceStamped) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        cov = list(msg.pose.covariance)
        self.pose.position = (p.x, p.y, p.z)
        self.pose.orientation = (q.x, q.y, q.z, q.w)
        self.pose.position_sigma = tuple(math.sqrt(max(cov[i * 7], 0.0)) for i in range(3))
        self.pose.at = time.monotonic()

    def snapshot(self) -> dict[str, Any]:
        now = time.monotonic()
        return {'winches': [self.views[k].as_dict(now) for k in sorted(self.views)],
                'platform': self.pose.as_dict(now)}
