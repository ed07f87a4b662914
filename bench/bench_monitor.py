"""Benchmark: cdpr_monitor keeping up with 8 winches at 1 kHz each, side by side with a bare
rclpy node that only counts the same messages; and the core monitor's cost per sample.

A publisher in a separate process sends, for each of the 8 winches of
config/robots/cdpr8_6dof.yaml, ``cable_length`` at R Hz (the lengths of a platform on the
demo path, the winches' stamps 0.1 ms apart) and ``cable_length_sigma`` at 10 Hz (as the
estimator does), for DURATION s paced on the wall clock. Receivers in this process, each
with its own publisher run, interleaved (REPEATS rounds, so a change in the machine's load
hits them all):

- ``bare``: a node with the same 16 subscriptions (same QoS depth) that only counts, in
  rclpy's SingleThreadedExecutor (what ``rclpy.spin`` uses): the baseline;
- ``bare_events``: the same in rclpy's EventsExecutor;
- ``monitor``: the monitor node as ``cdpr_monitor`` runs it (its ``make_executor``, default
  parameters: at most one solve per 10 ms of stamps);
- ``monitor_single``: the monitor node in a SingleThreadedExecutor (as in a bring-up
  process, which spins every node of the file in one).

Reported per run: the fraction of the lengths received, the receiver's CPU time (every
thread of the process, DDS's included) and per message, the monitor's solves and poses; per
rate, the median fractions and the ratio of each monitor to the bare baseline. Side by side,
no pass/fail.

Prints one JSON object.
"""
import json
import os
import platform
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import cable_vernier.ros  # noqa: E402,F401 - confines discovery before rclpy loads
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from cable_vernier.config_file import load_robot  # noqa: E402
from cable_vernier.core.kinematics import Trajectory  # noqa: E402
from cable_vernier.core.robot import kinematics as K  # noqa: E402
from cable_vernier.core.robot.monitor import MonitorParams, RobotMonitor  # noqa: E402

RATES = [1000, 2000]
DURATION = 3.0
REPEATS = 2
KINDS = ('bare', 'bare_events', 'monitor', 'monitor_single')
ROBOT = 'cdpr8_6dof'


def path_lengths(rate: float, count: int) -> np.ndarray:
    robot = load_robot(ROBOT)
    path = Trajectory.around(robot.home)
    return np.array([K.lengths(robot, K.Pose(path.position(k / rate))) for k in range(count)])


def publisher(rate: float, duration: float) -> None:
    """Child process: publish every winch's lengths at ``rate``, paced on the wall clock."""
    robot = load_robot(ROBOT)
    count = int(rate * duration)
    lengths = path_lengths(rate, count)
    rclpy.init()
    node = rclpy.create_node('bench_monitor_publisher')
    pubs = [node.create_publisher(JointState, f'/{n}/cable_length', 1000) for n in robot.names]
    sigmas = [node.create_publisher(JointState, f'/{n}/cable_length_sigma', 100)
              for n in robot.names]
    deadline = time.monotonic() + 20.0
    while any(p.get_subscription_count() < 1 for p in pubs + sigmas) \
            and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    t0 = time.monotonic()
    base = 1000.0
    for k in range(count):
        for i, pub in enumerate(pubs):
            stamp = base + k / rate + 1e-4 * i
            msg = JointState(name=[robot.names[i]], position=[float(lengths[k, i])])
            msg.header.stamp.sec = int(stamp)
            msg.header.stamp.nanosec = int(round((stamp - int(stamp)) * 1e9)) % 1_000_000_000
            if k % max(1, int(rate / 10)) == 0:
                sigmas[i].publish(JointState(header=msg.header, position=[1e-3]))
            pub.publish(msg)
        wait = t0 + (k + 1) / rate - time.monotonic()
        if wait > 0:
            time.sleep(wait)
    print(json.dumps({'sent': count * len(pubs), 'publish_time': time.monotonic() - t0}),
          flush=True)
    time.sleep(1.0)
    node.destroy_node()
    rclpy.shutdown()


class Bare:
    def __init__(self, node, names):
        self.lengths = 0
        for n in names:
            node.create_subscription(JointState, f'/{n}/cable_length', self.on_length, 1000)
            node.create_subscription(JointState, f'/{n}/cable_length_sigma', lambda m: None,
                                     1000)

    def on_length(self, msg):
        self.lengths += 1


def make_executor(kind: str, context):
    if kind == 'monitor':
        from cable_vernier.ros import monitor_node
        if hasattr(monitor_node, 'make_executor'):     # (before it had one: the default)
            return monitor_node.make_executor(context)
    if kind == 'bare_events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run_one(kind: str, rate: float) -> dict:
    robot = load_robot(ROBOT)
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = make_executor(kind, context)
    try:
        if kind.startswith('monitor'):
            from cable_vernier.ros.monitor_node import MonitorNode
            node = MonitorNode(context=context, parameter_overrides=[
                Parameter('robot', value=ROBOT)])

            def received():
                return node.counters['lengths']
        else:
            node = rclpy.create_node('bench_monitor_bare', context=context)
            bare = Bare(node, robot.names)

            def received():
                return bare.lengths
        executor.add_node(node)
        child = subprocess.Popen([sys.executable, __file__, '--publish', str(rate),
                                  str(DURATION)], stdout=subprocess.PIPE, text=True)
        cpu0 = time.process_time()
        expected = int(rate * DURATION) * len(robot.names)
        deadline = time.monotonic() + DURATION + 30.0
        while child.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        end = time.monotonic() + 2.0
        while received() < expected and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        cpu = time.process_time() - cpu0
        out = child.communicate(timeout=10)[0]
        sent = json.loads(out.strip().splitlines()[-1])
        result = {'rate_per_winch': rate, 'sent': sent['sent'], 'received': received(),
                  'fraction': round(received() / sent['sent'], 4),
                  'publish_time': round(sent['publish_time'], 2),
                  'receiver_cpu_s': round(cpu, 2),
                  'cpu_us_per_message': round(cpu / max(1, received()) * 1e6, 1),
                  'load_average_1min': round(os.getloadavg()[0], 2)}
        if kind.startswith('monitor'):
            result.update({'solves': node.monitor.counters['solves'],
                           'poses': node.counters['poses'],
                           'undetermined': node.monitor.counters['undetermined'],
                           'flags': node.monitor.counters['flags']})
        executor.remove_node(node)
        node.destroy_node()
        return result
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def core_cost(period: float, rate: float = 1000.0, seconds: float = 1.0) -> float:
    """µs of RobotMonitor.add per sample, 8 winches at ``rate``."""
    robot = load_robot(ROBOT)
    lengths = path_lengths(rate, int(rate * seconds))
    monitor = RobotMonitor(robot, MonitorParams(period=period))
    t0 = time.perf_counter()
    for k in range(len(lengths)):
        for i in range(len(robot.cables)):
            monitor.add(i, 1000.0 + k / rate + 1e-4 * i, lengths[k, i], 1e-3)
    return (time.perf_counter() - t0) / (len(lengths) * len(robot.cables)) * 1e6


def main() -> None:
    load0 = os.getloadavg()
    runs: dict = {kind: [] for kind in KINDS}
    for _ in range(REPEATS):
        for rate in RATES:
            for kind in KINDS:
                runs[kind].append(run_one(kind, rate))
    results: dict = dict(runs)
    summary = {}
    for rate in RATES:
        median = {kind: float(np.median([r['fraction'] for r in runs[kind]
                                         if r['rate_per_winch'] == rate])) for kind in KINDS}
        summary[str(rate)] = {
            'median_fraction': median,
            'monitor_to_bare': round(median['monitor'] / median['bare'], 3),
            'monitor_to_bare_events': round(median['monitor'] / median['bare_events'], 3),
            'monitor_single_to_bare': round(median['monitor_single'] / median['bare'], 3)}
    results['summary'] = summary
    results['core_us_per_sample'] = {'period_0.01': round(core_cost(0.01), 1),
                                     'period_0 (a solve per sample)': round(core_cost(0.0), 1)}
    results['machine'] = {'python': platform.python_version(), 'cpus': os.cpu_count(),
                          'load_average_before': [round(v, 2) for v in load0],
                          'load_average': [round(v, 2) for v in os.getloadavg()]}
    print(json.dumps(results, indent=1))


if __name__ == '__main__':
    if len(sys.argv) > 1 and sys.argv[1] == '--publish':
        publisher(float(sys.argv[2]), float(sys.argv[3]))
    else:
        main()
