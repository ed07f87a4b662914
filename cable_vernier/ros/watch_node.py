"""The state ``cable-vernier watch`` shows: every winch's length, sigma, last event and
/diagnostics, and the monitor's platform pose and residuals, as they arrive (rclpy; the text
it is drawn as: ``render``, no ROS)."""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}


@dataclass
class WinchView:
    name: str
    length: float | None = None
    velocity: float | None = None
    sigma: float | None = None
    strain: float | None = None
    event: str = ''
    level: str = ''
    state: str = ''
    message: str = ''
    residual: float | None = None
    normalized: float | None = None


@dataclass
class RobotView:
    winches: list[WinchView]
    position: tuple[float, float, float] | None = None
    position_sigma: float | None = None
    quaternion: tuple[float, float, float, float] | None = None
    level: str = ''
    message: str = ''
    values: dict[str, str] = field(default_factory=dict)


def _level(status: Any) -> str:
    level = status.level if isinstance(status.level, int) else int.from_bytes(
        status.level, 'little')
    return LEVELS.get(level, str(level))


class WatchNode(Node):
    def __init__(self, names: list[str], **kwargs: Any) -> None:
        super().__init__('cable_vernier_watch', **kwargs)
        self.view = RobotView([WinchView(n) for n in names])
        for w in self.view.winches:
            ns = f'/{w.name}'
            self.create_subscription(JointState, f'{ns}/cable_length', self.length(w), 10)
            self.create_subscription(JointState, f'{ns}/cable_length_sigma', self.sigma(w), 10)
            self.create_subscription(JointState, f'{ns}/strain_prior', self.strain(w), 10)
            self.create_subscription(Float64MultiArray, f'{ns}/vernier_events',
                                     self.events(w), 10)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, 50)
        self.create_subscription(PoseWithCovarianceStamped, 'platform_pose', self.on_pose, 10)
        self.create_subscription(JointState, 'platform_residuals', self.on_residuals, 10)

    def length(self, w: WinchView):
        def callback(msg: JointState) -> None:
            if msg.position:
                w.length = msg.position[0]
                w.velocity = msg.velocity[0] if msg.velocity else None
        return callback

    def sigma(self, w: WinchView):
        def callback(msg: JointState) -> None:
            if msg.position:
                w.sigma = msg.position[0]
        return callback

    def strain(self, w: WinchView):
        def callback(msg: JointState) -> None:
            if msg.position:
                w.strain = msg.position[0]
        return callback

    def events(self, w: WinchView):
        def callback(msg: Float64MultiArray) -> None:
            width = 7
            if len(msg.data) >= width:
                stamp, sensor, mark, colour, rho, residual, accepted = msg.data[-width:]
                w.event = (f'sensor {int(sensor)} colour {int(colour)} '
                           + (f'mark {int(mark)} {residual * 1000:+.1f} mm'
                              if accepted else 'rejected' if mark else 'identifying'))
        return callback

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.endswith(': consistency'):
                self.view.level, self.view.message = _level(status), status.message
                self.view.values = values
                continue
            for w in self.view.winches:
                if status.name.startswith(f'/{w.name}/'):
                    w.level, w.message = _level(status), status.message
                    w.state = values.get('state', '')

    def on_pose(self, msg: PoseWithCovarianceStamped) -> None:
        p, q, c = msg.pose.pose.position, msg.pose.pose.orientation, msg.pose.covariance
        self.view.position = (p.x, p.y, p.z)
        self.view.quaternion = (q.x, q.y, q.z, q.w)
        self.view.position_sigma = math.sqrt(max(0.0, c[0] + c[7] + c[14]))

    def on_residuals(self, msg: JointState) -> None:
        by_name = {w.name: w for w in self.view.winches}
        for i, name in enumerate(msg.name):
            w = by_name.get(name)
            if w is not None:
                w.residual = msg.position[i] if i < len(msg.position) else None
                w.normalized = msg.velocity[i] if i < len(msg.velocity) else None


def _mm(value: float | None, digits: int = 1) -> str:
    return '-' if value is None else f'{value * 1000:.{digits}f}'


def render(view: RobotView, width: int = 120) -> str:
    """The view as text: one line per winch, then the platform."""
    lines = [f'{"winch":<8} {"health":<6} {"state":<13} {"length (m)":>11} {"sigma (mm)":>10} '
             f'{"strain":>9} {"resid (mm)":>10} {"|w|":>5}  last event']
    for w in view.winches:
        length = '-' if w.length is None else f'{w.length:.4f}'
        strain = '-' if w.strain is None else f'{w.strain:.2e}'
        norm = '-' if w.normalized is None else f'{abs(w.normalized):.1f}'
        lines.append(f'{w.name:<8} {w.level or "-":<6} {w.state or "-":<13} {length:>11} '
                     f'{_mm(w.sigma, 2):>10} {strain:>9} {_mm(w.residual, 2):>10} {norm:>5}  '
                     f'{w.event or "-"}')
    if view.position is None:
        lines.append('platform: no pose yet')
    else:
        x, y, z = view.position
        lines.append(f'platform: x {x:.4f} y {y:.4f} z {z:.4f} m (sigma '
                     f'{_mm(view.position_sigma, 2)} mm)'
                     + (f', orientation (x y z w) {" ".join(f"{v:.4f}" for v in view.quaternion)}'
                        if view.quaternion is not None and view.quaternion[3] < 1.0 else ''))
    lines.append(f'consistency: {view.level or "-"} {view.message}')
    for w in view.winches:
        if w.level in ('WARN', 'ERROR') and w.message:
            lines.append(f'{w.name}: {w.message}')
    return '\n'.join(line[:width] for line in lines)
