"""Benchmark: CPU time per joint_states + color_readings pair in the receiving node's thread,
the estimator node against a bare counting node (the load-independent side of
bench_ros_rate).

A publisher process (bench_ros_rate's) sends PAIRS pairs while the receiver does not spin, so
they wait in the subscriptions' queues (reliable, keep last 1000); then the receiver's
executor (rclpy's SingleThreadedExecutor, as the node runs) drains them, and the executor
thread's CPU time (``time.thread_time``: not the DDS threads, not other processes) is divided
by the pairs taken. That is what limits the sustained rate once the receiver falls behind: every
wake-up finds both subscriptions ready, as here. The estimator's length is set by hand, so
each pair also publishes a cable_length. Best of ROUNDS, the two nodes alternating.

Prints one JSON object.
"""
import json
import os
import platform
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bench_ros_rate  # noqa: E402 - its publisher and counting node
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

PAIRS = 800            # below the queue depth (1000): none dropped while waiting
RATE = 2000.0          # Hz the publisher sends them at (DDS keeps up; the receiver sleeps)
ROUNDS = int(os.environ.get('BENCH_ROS_CPU_ROUNDS', '5'))


def drain(kind: str) -> dict:
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    try:
        if kind == 'estimator':
            from cable_vernier.ros.estimator_node import EstimatorNode
            node = EstimatorNode(context=context, namespace=bench_ros_rate.NAMESPACE,
                                 parameter_overrides=[Parameter('initial_length', value=30.0)])
            counts = node.counters
        else:
            node = rclpy.create_node('bench_bare_counter', namespace=bench_ros_rate.NAMESPACE,
                                     context=context)
            counts = bench_ros_rate.Counter(node).counts
        executor.add_node(node)
        for _ in range(20):       # timers' first ticks, services: out of the measurement
            executor.spin_once(timeout_sec=0.0)
        child = subprocess.Popen([sys.executable, bench_ros_rate.__file__, '--publish',
                                  str(RATE), str(PAIRS / RATE)], stdout=subprocess.PIPE,
                                 text=True)
        sent = json.loads(child.stdout.read())['sent']   # the child ends 0.5 s after its last
        child.wait()
        start = time.thread_time()
        wall_end = time.monotonic() + 10.0
        while (counts['joint_states'] < sent or counts['color_readings'] < sent) \
                and time.monotonic() < wall_end:
            executor.spin_once(timeout_sec=0.0)
        cpu = time.thread_time() - start
        pairs = min(counts['joint_states'], counts['color_readings'])
        result = {'pairs': pairs, 'sent': sent,    # None: nothing arrived (say so, no crash)
                  'cpu_us_per_pair': round(cpu / pairs * 1e6, 1) if pairs else None}
        if kind == 'estimator':
            result['lengths_published'] = counts['lengths_published']
        executor.remove_node(node)
        node.destroy_node()
        return result
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def main() -> None:
    runs: dict = {'estimator': [], 'bare': []}
    for _ in range(ROUNDS):
        for kind in ('estimator', 'bare'):
            runs[kind].append(drain(kind))
            print(f'{kind}: {runs[kind][-1]}', file=sys.stderr)

    def best(kind):
        full = [r['cpu_us_per_pair'] for r in runs[kind] if r['pairs'] and r['pairs'] == r['sent']]
        return min(full) if full else None
    est, bare = best('estimator'), best('bare')
    print(json.dumps({
        'benchmark': 'ros_cpu',
        'description': 'executor-thread CPU per joint_states + color_readings pair while '
                       'draining queued pairs, estimator node (publishing cable_length) vs '
                       'bare counting node; best of rounds',
        'pairs': PAIRS, 'rounds': ROUNDS,
        'cpu_us_per_pair_estimator': est, 'cpu_us_per_pair_bare': bare,
        # the rate ratio this CPU alone would allow (bench_ros_rate's target: >= 0.8)
        'cpu_ratio_bare_over_estimator': round(bare / est, 3) if est and bare else None,
        'runs': runs, 'python': platform.python_version(), 'cpus': os.cpu_count()}, indent=2))


if __name__ == '__main__':
    main()
