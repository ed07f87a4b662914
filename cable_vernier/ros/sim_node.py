"""``winch_sim``: the core WinchSimulator as a node, standing in for a real winch.

Subscribes ``drum_velocity_command`` (std_msgs/Float64, rad/s; the drum stops when no command
came for ``command_timeout``) and publishes, every 1/``rate`` s of the node clock, what the
hardware drivers would. The simulation advances with the clock, not with timer callbacks: a
late tick (a busy machine) steps the drum through every 1/``rate`` s it missed and publishes
each sample with its own stamp, as a real drum keeps turning while a computer is busy.
Published: ``joint_states`` (the drum joint: position rad, velocity rad/s, effort 0),
``color_readings`` (Image, rgb8, height = sensors, width 1, row 0 = sensor 1) and the ground
truth ``true_cable_length`` (JointState: name [cable_name], position m, velocity m/s).
Subscribes ``true_strain`` (std_msgs/Float64): a strain imposed by a robot simulation (the
statics of its platform); from the first one on it replaces the scenario's strain profile.

The winch geometry comes from the same parameters as the estimator (``config_file``,
``mast.*``, ``cable.*``, ``drum.*``); the simulated world from ``scenario`` (a file of
config/scenarios/, or empty for the defaults) and the ``sim.*`` parameters, which default to
the scenario's values.
"""
from __future__ import annotations

import sys
from typing import Any

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.config_file import package_config_dir, read_yaml
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from cable_vernier.pipeline.conversions import float_to_stamp
from cable_vernier.pipeline.parameters import ParamSpec
from cable_vernier.ros.params import declare, declare_all, load_winch_config
from cable_vernier.ros.runner import run_nodes
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64

NODE_SPECS = [
    ParamSpec('drum_joint', 'drum', '', 'name of the drum joint published in joint_states'),
    ParamSpec('cable_name', 'cable', '', 'joint name published in true_cable_length'),
    ParamSpec('rate', 200.0, 'Hz', 'simulation step and publishing rate', 1.0, 10000.0, True),
    ParamSpec('command_timeout', 0.5, 's', 'the drum stops when no drum_velocity_command '
              'came for this long', 0.001, 60.0),
    ParamSpec('frame_id', 'mast', '', 'frame_id of color_readings'),
]

SCENARIO = ParamSpec('scenario', '', '', 'scenario YAML (a path, or a name in '
                     'config/scenarios/); empty = the simulator defaults', read_only=True)


def scenario_specs(sc: SimScenario, radius_error: float) -> list[ParamSpec]:
    """The scenario values a user most often changes, as read-only ``sim.*`` parameters."""
    s, st = sc.sensors, sc.strain
    return [
        ParamSpec('sim.seed', sc.seed, '', 'random seed of the simulated noise', 0, 2**31 - 1,
                  True),
        ParamSpec('sim.initial_length', sc.initial_length, 'm', 'true cable length at start',
                  0.001, 10000.0, True),
        ParamSpec('sim.max_velocity', sc.max_velocity, 'rad/s', 'drum velocity limit',
                  0.001, 1000.0, True),
        ParamSpec('sim.max_acceleration', sc.max_acceleration, 'rad/s^2', 'drum acceleration '
                  'limit', 0.001, 100000.0, True),
        ParamSpec('sim.drum.radius_error', radius_error, '', 'relative error of the true drum '
                  'radius against the configured one', -0.5, 0.5, True),
        ParamSpec('sim.sensors.rgb_noise', s.rgb_noise, '', 'standard deviation of each RGB '
                  'channel (counts)', 0.0, 255.0, True),
        ParamSpec('sim.sensors.jitter', s.jitter, 'm', 'standard deviation of the detected '
                  'mark position', 0.0, 1.0, True),
        ParamSpec('sim.sensors.miss', s.miss, '', 'probability that a mark passage is not '
                  'seen', 0.0, 1.0, True),
        ParamSpec('sim.sensors.misread', s.misread, '', 'probability that a passage shows '
                  'another colour', 0.0, 1.0, True),
        ParamSpec('sim.sensors.spurious', s.spurious, '', 'probability of an extra pulse '
                  'between two marks', 0.0, 1.0, True),
        ParamSpec('sim.sensors.keyed_passages', s.keyed_passages, '', 'each mark passage '
                  'draws its own noise (keyed by sensor, mark and visit), so a run that moves '
                  'at other instants sees the same marks', read_only=True),
        ParamSpec('sim.strain.static', st.static, '', 'static cable strain', -0.1, 0.1, True),
        ParamSpec('sim.strain.amplitude', st.amplitude, '', 'amplitude of the sinusoidal '
                  'strain', 0.0, 0.1, True),
        ParamSpec('sim.strain.period', st.period, 's', 'period of the sinusoidal strain',
                  0.001, 1e6, True),
    ]


def load_scenario_mapping(name: str) -> dict[str, Any]:
    if not name:
        return {}
    path = name
    candidate = package_config_dir() / 'scenarios' / name
    for option in (candidate, candidate.with_name(candidate.name + '.yaml')):
        if option.exists():
            path = str(option)
    try:
        data = read_yaml(path)
    except ConfigError as exc:
        raise ConfigError('scenario', f'{name}: {exc}') from None
    if not isinstance(data, dict):
        raise ConfigError('scenario', f'{name}: must be a mapping')
    return data


class SimNode(Node):
    """A simulated winch on the ROS graph."""

    def __init__(self, node_name: str = 'winch_sim', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.config = load_winch_config(self)
        self.p = declare_all(self, NODE_SPECS)
        mapping = load_scenario_mapping(declare(self, SCENARIO))
        try:
            base = SimScenario.from_mapping(mapping, self.config)
        except ConfigError as exc:
            raise ConfigError(f'scenario ({exc.key})', exc.message) from None
        drum = mapping.get('drum') if isinstance(mapping.get('drum'), dict) else {}
        values = declare_all(self, scenario_specs(base, float(drum.get('radius_error', 0.0))))
        for name, value in values.items():
            keys = name.split('.')[1:]
            target = mapping
            for key in keys[:-1]:
                target = target.setdefault(key, {})
            target[keys[-1]] = value
        try:
            self.scenario = SimScenario.from_mapping(mapping, self.config)
            self.sim = WinchSimulator(self.config, self.scenario, seed=self.scenario.seed)
        except ConfigError as exc:
            raise ConfigError(f'sim.{exc.key}', exc.message) from None
        self.dt = 1.0 / self.p['rate']
        self.command = 0.0
        self.command_time: float | None = None
        self.commands_received = 0
        self.bad_commands = 0
        self.sample = None
        self.sim_time: float | None = None        # node clock of the last simulated step
        self.joint_pub = self.create_publisher(JointState, 'joint_states', 100)
        self.colour_pub = self.create_publisher(Image, 'color_readings', 100)
        self.truth_pub = self.create_publisher(JointState, 'true_cable_length', 100)
        self.create_subscription(Float64, 'drum_velocity_command', self.on_command, 10)
        self.create_subscription(Float64, 'true_strain', self.on_strain, 10)
        self.create_timer(self.dt, self.tick)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_command(self, msg: Float64) -> None:
        value = float(msg.data)
        if value != value or value in (float('inf'), float('-inf')):
            self.bad_commands += 1
            self.command = 0.0
            return
        self.commands_received += 1
        self.command = value
        self.command_time = self.now()

    def on_strain(self, msg: Float64) -> None:
        value = float(msg.data)
        if -0.1 <= value <= 0.1:      # (NaN fails both): a physical strain only
            self.sim.strain_input = value
        else:
            self.bad_commands += 1

    def current_command(self, at: float | None = None) -> float:
        """The drum command in force at ``at`` (default now): zero once none came for
        command_timeout, as a drive's watchdog stops it."""
        at = self.now() if at is None else at
        if self.command_time is None or at - self.command_time > self.p['command_timeout']:
            return 0.0
        return self.command

    # Past this much missed time (a suspended process, a clock jump) the simulation restarts
    # its time reference instead of catching up.
    MAX_CATCH_UP = 10.0

    def tick(self) -> None:
        now = self.now()
        if self.sim_time is None or not 0.0 <= now - self.sim_time <= self.MAX_CATCH_UP:
            self.sim_time = now - self.dt
        self.advance(now)

    def advance(self, now: float) -> None:
        """Simulate up to ``now`` in steps of 1/rate, each published with its own stamp."""
        while now - self.sim_time >= self.dt:     # whole steps: no stamp ahead of the clock
            self.sim_time += self.dt
            self.step(self.sim_time, self.current_command(self.sim_time))

    def step(self, stamp: float, command: float) -> None:
        previous = self.sample
        sample = self.sim.step(self.dt, command)
        self.sample = sample
        joint, image = sensor_messages(stamp, self.p['drum_joint'], self.p['frame_id'],
                                       sample, float(self.sim.omega))
        self.joint_pub.publish(joint)
        self.colour_pub.publish(image)
        self.truth_pub.publish(truth_message(joint.header.stamp, self.p['cable_name'],
                                             previous, sample, self.dt))

    def stop(self) -> None:
        self.command = 0.0
        self.command_time = None


def sensor_messages(stamp: float, drum_joint: str, frame_id: str, sample: Any,
                    omega: float) -> tuple[JointState, Image]:
    """What winch_sim publishes for one simulated sample stamped ``stamp`` (s):
    ``joint_states`` and ``color_readings`` (also the lockstep demo's topic path)."""
    sec, nanosec = float_to_stamp(stamp)
    joint = JointState()
    joint.header.stamp.sec, joint.header.stamp.nanosec = sec, nanosec
    joint.name = [drum_joint]
    joint.position = [float(sample.angle)]
    joint.velocity = [float(omega)]
    joint.effort = [0.0]
    image = Image()
    image.header.stamp = joint.header.stamp
    image.header.frame_id = frame_id
    image.height = int(sample.rgb.shape[0])
    image.width = 1
    image.encoding = 'rgb8'
    image.step = 3
    image.data = sample.rgb.tobytes()
    return joint, image


def truth_message(stamp, cable_name: str, previous, sample, dt: float) -> JointState:
    """The ground truth ``true_cable_length``: length and its rate over the last step.

    Every array is filled: rclpy serializes an empty float64 array with padding that rosbags
    refuses when reading the bag back."""
    truth = JointState()
    truth.header.stamp = stamp
    truth.name = [cable_name]
    truth.position = [float(sample.true_length)]
    speed = 0.0 if previous is None else (sample.true_length - previous.true_length) / dt
    truth.velocity = [float(speed)]
    truth.effort = [0.0]
    return truth


def main(args: list[str] | None = None) -> int:
    return run_nodes('winch_sim', lambda: [SimNode()], args=args)


if __name__ == '__main__':
    sys.exit(main())
