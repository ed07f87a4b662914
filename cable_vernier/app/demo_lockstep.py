"""The demo in lockstep: the simulated winches stepped in simulated time, no ROS graph, so a
run on one seed gives the same figures every time and the topic path and the CANopen path
can be compared exactly (``cable-vernier demo --lockstep``).

Both paths run the live demo's robot, winches, estimator parameters and control law
(``app.demo``: ``demo_setup``, ``cable_speed``; the robot's statics for the true strains at
10 Hz as robot_sim; a ``RobotMonitor`` for the strain and length priors), at the simulators'
rate of simulated time:

- ``ros``: each step's sample becomes the joint_states and color_readings messages winch_sim
  publishes (``ros.sim_node.sensor_messages``), handed to the winch's ``WinchPipeline`` (the
  estimator node's own: message conversion, stamp order, estimator);
- ``canopen``: each winch's encoder is a simulated CiA 406 and its drive a CiA 402 device
  (``canopen.LocalNode``, ``can.canopen_devices``), its colour board a DBC device, all on one
  python-can virtual bus. The bridge's classes take the other end: ``CanopenMaster`` (EDS,
  configuration over SDO, NMT, PDO decoding), ``BridgeCore`` (unwrapping, drum angle, colour
  cycles), ``DriveControl`` (the CiA 402 state machine) and the bridge node's message
  builders, so the same pipeline gets what can_bridge would publish; the drum turns at the
  velocity the drive applies from its RPDO (0x60FF in drive units).

Every frame is handed over in this thread (the virtual bus delivers on send, the device
network has no notifier): each step exchanges frames until none is pending, so it waits
until its frames were received; nothing waits on wall time (only the SDO configuration at
the start, which runs in the master's worker thread). A frame is stamped with the simulated
time of the step that sent it, as winch_sim stamps its samples. The difference between the
paths is then the encoder's quantization (and the drive's velocity unit), nothing else.

Left out, against the live demo: the node's auto-init stall checks (a drum is driven until
its estimator knows the length, or the travel or time limit), the sigma throttling between
estimator and monitor, the fault relay, device restarts (``can_bridge``'s restart logic).
"""
from __future__ import annotations

from collections import Counter, deque
from dataclasses import replace
import math
import queue
import time
from typing import Any
import uuid

import can
import numpy as np

from cable_vernier.app.demo import cable_speed, demo_setup, DemoOptions, WinchRecord
from cable_vernier.app.demo_statistics import platform_statistics, statistics
from cable_vernier.can.bridge import BridgeCore, ColoursOut, WinchSpec
from cable_vernier.can.bridge_node import angle_message, colours_message
from cable_vernier.can.canopen_bridge import drive_setpoint, use_range
from cable_vernier.can.canopen_devices import (eds_path, SimulatedCanopenDevices,
                                               SimulatedDrive402, SimulatedEncoder406)
from cable_vernier.can.canopen_master import (CanopenMaster, CanopenWinch, Configured,
                                              Position, Status)
from cable_vernier.can.cia402 import DriveControl
from cable_vernier.can.codec import CanCodec
from cable_vernier.can.devices import SimulatedCanDevices, SimulatedWinch
from cable_vernier.can.sim_node import CANOPEN_DRIVE_BASE, CANOPEN_ENCODER_BASE
from cable_vernier.config_file import load_config
from cable_vernier.core.robot import kinematics
from cable_vernier.core.robot.monitor import RobotMonitor
from cable_vernier.core.robot.simulation import PlatformSimulation
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from cable_vernier.pipeline.node_parameters import estimator_params
from cable_vernier.pipeline.winch import WinchPipeline
from cable_vernier.ros.sim_node import sensor_messages

PATHS = ('ros', 'canopen')
DRUM_JOINT, FRAME_ID = 'drum', 'mast'
HEARTBEAT = 0.5          # s, the devices' heartbeats (as build_can_path sets them)
COMMAND_TIMEOUT = 0.5    # s, winch_sim's default: the drive stops without a command
STRAIN_RATE = 10.0       # Hz, robot_sim
MAX_TRAVEL = 30.0        # m, the demo's auto_init.max_travel


def scenario_mapping(sim: dict[str, Any]) -> dict[str, Any]:
    """winch_sim's ``sim.*`` parameters as a SimScenario mapping (what SimNode builds)."""
    mapping: dict[str, Any] = {}
    for name, value in sim.items():
        if not name.startswith('sim.'):
            continue
        keys = name.split('.')[1:]
        target = mapping
        for key in keys[:-1]:
            target = target.setdefault(key, {})
        target[keys[-1]] = value
    return mapping


class TopicPath:
    """The samples as winch_sim publishes them."""

    name = 'ros'

    def __init__(self, sims: list[WinchSimulator], names: list[str], configs: list[Any]) -> None:
        self.sims = sims
        self.counters: Counter = Counter()

    def start(self) -> None:
        pass

    def step(self, dt: float, commands: list[float], stamp: float
             ) -> list[tuple[Any, list[Any]]]:
        out = []
        for sim, command in zip(self.sims, commands):
            sample = sim.step(dt, command)
            out.append((sample, list(sensor_messages(stamp, DRUM_JOINT, FRAME_ID, sample,
                                                     float(sim.omega)))))
        return out

    def close(self) -> None:
        pass


class CanopenPath:
    """CiA 406 encoders, CiA 402 drives and DBC colour boards on a virtual bus, the bridge's
    classes on the other end; every frame handed over in this thread."""

    name = 'canopen'

    def __init__(self, sims: list[WinchSimulator], names: list[str], configs: list[Any]) -> None:
        channel = f'cable_vernier-lockstep-{uuid.uuid4().hex[:8]}'
        self.device_bus = can.Bus(interface='virtual', channel=channel)
        self.bridge_bus = can.Bus(interface='virtual', channel=channel)
        codec = CanCodec()
        self.devices = SimulatedCanDevices(self.device_bus, codec)
        self.canopen = SimulatedCanopenDevices(self.device_bus, connect=False)
        self.winches, self.encoders, self.drives = [], [], []
        specs, winches = [], []
        for i, (sim, name, config) in enumerate(zip(sims, names, configs)):
            counts = config.drum.counts_per_rev
            self.winches.append(self.devices.add(SimulatedWinch(
                i, sim, counts, config.mast.sensors, heartbeat_period=HEARTBEAT,
                command_timeout=COMMAND_TIMEOUT, devices=('colour',))))
            self.encoders.append(self.canopen.add(SimulatedEncoder406(
                self.canopen.network, CANOPEN_ENCODER_BASE + i, counts)))
            self.drives.append(self.canopen.add(SimulatedDrive402(
                self.canopen.network, CANOPEN_DRIVE_BASE + i, command_timeout=COMMAND_TIMEOUT)))
            specs.append(WinchSpec(name, i, config.mast.sensors, counts, ('colour',)))
            winches.append(CanopenWinch(i, name, counts, CANOPEN_ENCODER_BASE + i,
                                        eds_path('', 'cia406_encoder.eds'),
                                        CANOPEN_DRIVE_BASE + i, eds_path('', 'cia402_drive.eds')))
        self.core = BridgeCore(codec, specs, heartbeat_period=HEARTBEAT, heartbeat_tolerance=5.0)
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        self.master = CanopenMaster(winches, self.events.put, HEARTBEAT)
        self.master.attach(self.bridge_bus)
        self.controls = [DriveControl() for _ in sims]
        self.units_per_rad = [0.0] * len(sims)
        self.counters: Counter = Counter()
        self.received: list[list[Any]] = [[] for _ in sims]
        self.configured: list[Configured] = []

    def start(self, timeout: float = 20.0) -> None:
        """Boot the devices; the master configures them over SDO (its worker thread) while
        this thread hands the frames over."""
        for device in self.encoders + self.drives:
            device.boot()
        for i in range(len(self.winches)):
            self.master.configure(i, 'encoder')
            self.master.configure(i, 'drive')
        pending = {(i, d) for i in range(len(self.winches)) for d in ('encoder', 'drive')}
        deadline = time.monotonic() + timeout
        while pending:
            if time.monotonic() > deadline:
                raise RuntimeError(f'CANopen devices not configured in {timeout:g} s: '
                                   f'{sorted(pending)}')
            message = self.bridge_bus.recv(0.002)   # a frame, or the worker's next request
            if message is not None:
                self.from_bus(message, 0.0)
            self.exchange(0.0)
            for event in self.configured:
                if not event.ok:
                    raise RuntimeError(f'{event.device} of winch {event.winch_id}: '
                                       f'{event.detail}')
                pending.discard((event.winch_id, event.device))
            self.configured = []
        for received in self.received:
            received.clear()

    def exchange(self, stamp: float) -> None:
        """Hand every pending frame to its receiver until none is left (the replies, the
        state machine's next controlword ... included)."""
        while True:
            moved = False
            message = self.device_bus.recv(0.0)
            while message is not None:
                moved = True
                self.canopen.deliver(message)
                message = self.device_bus.recv(0.0)
            message = self.bridge_bus.recv(0.0)
            while message is not None:
                moved = True
                self.from_bus(message, stamp)
                message = self.bridge_bus.recv(0.0)
            while True:
                try:
                    event = self.events.get_nowait()
                except queue.Empty:
                    break
                moved = True
                self.event(event, stamp)
            if not moved:
                return

    def from_bus(self, message: can.Message, stamp: float) -> None:
        """What can_bridge's reader and executor do with one frame."""
        if not message.is_error_frame and self.master.handles(message.arbitration_id):
            self.master.notify(message.arbitration_id, message.data, message.timestamp)
            return
        out = self.core.handle(message.arbitration_id, bytes(message.data), stamp,
                               message.is_extended_id, message.is_remote_frame,
                               message.is_error_frame)
        if isinstance(out, ColoursOut):
            winch = self.core.by_name[out.winch].spec.winch_id
            self.received[winch].append(colours_message(out, FRAME_ID))

    def event(self, event: Any, stamp: float) -> None:
        i = event.winch_id
        if isinstance(event, Position):
            out = self.core.encoder(self.core.winches[i], event.counts, None, None, stamp)
            self.received[i].append(angle_message(out, int(round(out.stamp * 1e9)),
                                                  DRUM_JOINT))
        elif isinstance(event, Status):
            before = self.controls[i].state
            self.controls[i].statusword = event.statusword
            if self.controls[i].state != before:
                self.apply(i)
        elif isinstance(event, Configured):
            if event.ok and event.device == 'encoder':
                use_range(self.core.winches[i], event.total_range)
            elif event.ok:
                self.units_per_rad[i] = event.units_per_rad
            self.configured.append(event)
        else:
            self.counters[type(event).__name__] += 1     # heartbeats, EMCY

    def apply(self, i: int) -> None:
        controlword, target = drive_setpoint(self.controls[i], self.units_per_rad[i])
        self.master.send_drive(i, controlword, target)

    def step(self, dt: float, commands: list[float], stamp: float
             ) -> list[tuple[Any, list[Any]]]:
        for i, command in enumerate(commands):
            self.controls[i].wanted = command
            self.apply(i)
        self.exchange(stamp)           # RPDOs in; statuswords out; the state machine walked
        samples = []
        for i, winch in enumerate(self.winches):
            winch.command = self.drives[i].step(dt)
            winch.command_time = winch.time
            sample = self.devices.step_winch(winch, dt)      # the colour board's frames
            self.encoders[i].update(float(sample.angle))     # the position TPDO
            samples.append(sample)
        self.exchange(stamp)
        out = []
        for i, sample in enumerate(samples):
            if not any(hasattr(m, 'position') for m in self.received[i]):
                self.counters['steps_without_position'] += 1
            out.append((sample, self.received[i]))
            self.received[i] = []
        return out

    def close(self) -> None:
        self.master.close()
        self.canopen.close()           # shuts the device bus down
        self.bridge_bus.shutdown()


TRANSPORTS = {'ros': TopicPath, 'canopen': CanopenPath}


def run_lockstep(options: DemoOptions, rest: float = 0.0) -> dict[str, Any]:
    """The demo of ``options`` (``via`` 'ros' or 'canopen') in lockstep; the live demo's
    per-winch figures, plus each winch's drum angles by stamp (``angles``). ``rest``: s of
    simulated time the drums stay at rest before auto-init starts (the live demo starts it
    when its services answer, after a rest that varies from run to run)."""
    if options.via not in PATHS:
        raise ValueError(f'lockstep paths: {PATHS} (got {options.via!r})')
    setup = demo_setup(options)
    robot, path, spec = setup.robot, setup.trajectory, setup.spec
    n = len(robot.cables)
    configs = [load_config(spec.common['config_file']) for _ in range(n)]
    sims = []
    for w, config in zip(spec.winches, configs):
        scenario = SimScenario.from_mapping(scenario_mapping(w.sim), config)
        sims.append(WinchSimulator(config, scenario, seed=scenario.seed))
    pipes = [WinchPipeline(config, DRUM_JOINT, estimator_params(w.estimator))
             for w, config in zip(spec.winches, configs)]
    names = [w.name for w in spec.winches]
    transport = TRANSPORTS[options.via](sims, names, configs)
    plat = PlatformSimulation(robot, setup.stiffness_error)
    monitor = RobotMonitor(robot)
    radius = float(configs[0].drum.radius)
    records = [WinchRecord(name, robot.exits[i], robot.attachments[i])
               for i, name in enumerate(names)]
    sign = [-1.0 if w.estimator['auto_init.direction'] == 'coil' else 1.0
            for w in spec.winches]
    step_ns = int(round(1e9 / options.rate))
    dt = step_ns * 1e-9
    strain_every = max(1, int(round(options.rate / STRAIN_RATE)))
    done = [False] * n
    init_start = [s.rho for s in sims]
    prior_taken = [False] * n
    recent = [deque(maxlen=512) for _ in range(n)]
    poses: list[tuple[int, np.ndarray, np.ndarray]] = []
    track_k: int | None = None
    blend_from: list[float] = []
    k = 0
    wall0 = time.monotonic()
    transport.start()
    try:
        while True:
            resting = k * dt < rest
            if resting:
                pass
            elif track_k is None and (all(done) or k * dt - rest > options.init_timeout):
                track_k = k
                blend_from = [s.rho for s in sims]
                for r, b in zip(records, blend_from):
                    r.blend_from = b
            elif track_k is not None and (k - track_k) * dt >= options.duration:
                break
            tt = None if track_k is None else (k - track_k) * dt
            if k % strain_every == 0:      # robot_sim: where the controller holds the platform
                strains = plat.update(kinematics.Pose(path.position(tt or 0.0)))
                if strains is not None:
                    for sim, e in zip(sims, strains):
                        sim.strain_input = float(e)
            if resting:
                commands = [0.0] * n
            elif tt is None:
                commands = [0.0 if done[i] else sign[i] * options.init_velocity
                            for i in range(n)]
            else:
                commands = [cable_speed(path, robot.exits[i], robot.attachments[i], tt,
                                        options.blend, blend_from[i], sims[i].rho,
                                        options.gain) / radius for i in range(n)]
            k += 1
            stamp_ns = k * step_ns
            for i, (sample, messages) in enumerate(transport.step(dt, commands,
                                                                  stamp_ns * 1e-9)):
                r = records[i]
                r.truth[stamp_ns] = float(sample.true_length)
                for msg in messages:
                    if hasattr(msg, 'position'):
                        r.angle[msg.header.stamp.sec * 1_000_000_000
                                + msg.header.stamp.nanosec] = msg.position[0]
                        out = pipes[i].on_joint_state(msg)
                    else:
                        out = pipes[i].on_color_readings(msg)
                    if pipes[i].last_stamp is not None:
                        recent[i].append((pipes[i].last_stamp, pipes[i].last_angle))
                    for length, header in out.lengths:
                        ns = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
                        if tt is not None:
                            r.estimate.append((ns, float(length.length)))
                        elif not done[i]:
                            done[i] = True
                            r.init_time = k * dt - rest
                            r.init_end_length = float(sample.true_length)
                            r.init_answer = float(length.length)
                        solution = monitor.add(i, length.stamp, float(length.length),
                                               float(length.sigma))
                        if solution is not None:
                            priors(solution, pipes, recent, prior_taken, options)
                            if solution.fk.determined:
                                poses.append((int(round(solution.stamp * 1e9)),
                                              solution.fk.pose.position,
                                              solution.fk.pose.orientation))
                if tt is None and not done[i] and abs(sample.true_length - init_start[i]) \
                        > MAX_TRAVEL:
                    done[i] = True          # auto-init gives up (the travel limit)
    finally:
        transport.close()
    since_ns = track_k * step_ns
    results = []
    for i, r in enumerate(records):
        stats = statistics(r, radius)
        identified = r.init_answer is not None
        results.append({
            'name': r.name, 'initialized': identified,
            'length_found': r.init_answer,
            'init_travel': abs(r.init_end_length - init_start[i]) if identified else None,
            'init_time': r.init_time, 'angles': dict(r.angle),
            **{key: value for key, value in stats.items()
               if key not in ('times', 'error', 'encoder_error')}})
    platform = platform_statistics(robot, records, poses, since_ns + int(options.blend * 1e9))
    return {'via': options.via, 'lockstep': True, 'seed': options.seed,
            'duration': options.duration, 'robot': robot.name, 'winches': results,
            'platform': {key: platform.get(key) for key in
                         ('position_rms', 'position_max', 'orientation_rms', 'samples')},
            'transport': dict(transport.counters), 'tracking_from': since_ns * 1e-9,
            'wall_time': time.monotonic() - wall0}


def priors(solution: Any, pipes: list[WinchPipeline], recent: list[deque],
           prior_taken: list[bool], options: DemoOptions) -> None:
    """What cdpr_monitor publishes and the estimator nodes do with it: strain priors by
    stamp (``StrainPriorGate``), one length prior per identification at the drum angle of
    its stamp."""
    if options.strain_prior and solution.strains is not None:
        for j, pipe in enumerate(pipes):
            pipe.strain_gate.add((solution.stamp, float(solution.strains[j]),
                                  float(solution.strain_sigmas[j])), pipe.last_stamp)
    if not options.length_prior:
        return
    for j, (length, sigma) in solution.predicted.items():
        est = pipes[j].estimator
        known = str(getattr(est.state, 'value', est.state)) == 'tracking'
        if prior_taken[j] or known:
            continue
        angle = next((a for t, a in reversed(recent[j]) if t <= solution.stamp), None)
        if angle is None:
            continue
        prior_taken[j] = True
        est.set_prior(float(length), float(sigma), angle)


def compare_paths(options: DemoOptions) -> dict[str, Any]:
    """The lockstep demo over topics and over CANopen on the same seed: each winch's max and
    RMS errors side by side, their differences (CANopen minus topics), and the drum angles
    of both per stamp (the largest difference in encoder counts, samples one path lacks)."""
    runs = {via: run_lockstep(replace(options, via=via)) for via in PATHS}
    topic, co = runs['ros'], runs['canopen']
    counts_per_rad = load_config(options.config).drum.counts_per_rev / (2.0 * math.pi)
    winches = []
    for a, b in zip(topic['winches'], co['winches']):
        common = sorted(set(a['angles']) & set(b['angles']))
        diff = [abs(a['angles'][ns] - b['angles'][ns]) * counts_per_rad for ns in common]
        entry: dict[str, Any] = {'name': a['name']}
        for key in ('max', 'rms', 'encoder_only_max', 'init_travel', 'length_found',
                    'init_time', 'samples'):
            entry[key] = {'ros': a.get(key), 'canopen': b.get(key)}
        for key in ('max', 'rms'):
            entry[f'{key}_difference'] = (b[key] - a[key] if a.get(key) is not None
                                          and b.get(key) is not None else None)
        entry['angle_difference_counts_max'] = max(diff) if diff else None
        entry['angle_samples'] = {'ros': len(a['angles']), 'canopen': len(b['angles']),
                                  'common': len(common)}
        winches.append(entry)
    worst = [abs(w['max_difference']) for w in winches if w['max_difference'] is not None]
    return {'lockstep': True, 'seed': options.seed, 'duration': options.duration,
            'robot': topic['robot'], 'winches': winches,
            'worst_max_difference': max(worst) if len(worst) == len(winches) else None,
            'platform': {'ros': topic['platform'], 'canopen': co['platform']},
            'transport': co['transport'],
            'wall_time': {'ros': topic['wall_time'], 'canopen': co['wall_time']}}
