"""Benchmark: the sustained input rate one winch_estimator node handles without drops,
side by side with a bare rclpy node that only counts the same messages.

A publisher in a separate process sends joint_states and color_readings at the same rate R
(pairs with equal stamps, simulated drum coiling at 0.5 m/s, real RGB with marks) for
DURATION s; the receiver in this process is either the estimator node (length set by hand, so
it also publishes cable_length for every sample) or a bare node with two counting
subscriptions (same QoS: reliable, keep last 1000, the estimator's default). For each R of a
ladder both receivers run on the same publisher; "sustained" is the highest R at which every
message of both streams arrived, and at every lower R. Targets: estimator >= 80% of the bare
node's sustained rate and >= 1 kHz.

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
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402

# up to rates the bare node cannot take either: a ratio is only meaningful once both dropped
RATES = [500, 1000, 1250, 1500, 1750, 2000, 2500, 3000, 3500, 4000, 5000, 6000]
DURATION = 3.0
QUEUE = 1000      # the estimator's default queue_depth: same QoS for both receivers
NAMESPACE = '/bench_rate'


def publisher(rate: float, duration: float) -> None:
    """Child process: publish the pairs at ``rate``, paced on the wall clock."""
    from cable_vernier.config_file import load_config
    from cable_vernier.core.simulator import SimScenario, WinchSimulator
    config = load_config('paper29')
    sim = WinchSimulator(config, SimScenario.from_mapping({'initial_length': 30.0}, config))
    count = int(rate * duration)
    velocity = -0.5 / config.drum.radius
    samples = [sim.step(1.0 / rate, velocity) for _ in range(count)]
    rclpy.init()
    node = rclpy.create_node('bench_rate_publisher', namespace=NAMESPACE)
    joints = node.create_publisher(JointState, 'joint_states', 100)
    images = node.create_publisher(Image, 'color_readings', 100)
    deadline = time.monotonic() + 20.0
    while (joints.get_subscription_count() < 1 or images.get_subscription_count() < 1) \
            and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.3)    # let the receiver finish matching (reliable) before the first message
    joint = JointState(name=['drum'], position=[0.0], velocity=[0.0], effort=[0.0])
    image = Image(height=config.mast.sensors, width=1, encoding='rgb8', step=3)
    start = time.monotonic()
    base = time.time_ns()       # stamps on the node's clock: its stamp_tolerance check runs
    for i, s in enumerate(samples):
        target = start + i / rate
        while True:
            now = time.monotonic()
            if now >= target:
                break
            if target - now > 0.002:
                time.sleep(target - now - 0.001)
        ns = base + int(i * 1e9 / rate)
        joint.header.stamp.sec, joint.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        joint.position[0] = s.angle
        joints.publish(joint)
        image.header.stamp = joint.header.stamp
        image.data = s.rgb.tobytes()
        images.publish(image)
    achieved = count / (time.monotonic() - start)
    time.sleep(0.5)
    print(json.dumps({'sent': count, 'achieved_rate': achieved}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


class Counter:
    def __init__(self, node):
        self.counts = {'joint_states': 0, 'color_readings': 0}
        node.create_subscription(JointState, 'joint_states', self.on_joint, QUEUE)
        node.create_subscription(Image, 'color_readings', self.on_image, QUEUE)

    def on_joint(self, msg):
        self.counts['joint_states'] += 1

    def on_image(self, msg):
        self.counts['color_readings'] += 1


def run_one(kind: str, rate: float) -> dict:
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    try:
        if kind == 'estimator':
            from cable_vernier.ros.estimator_node import EstimatorNode
            node = EstimatorNode(context=context, namespace=NAMESPACE, parameter_overrides=[
                Parameter('initial_length', value=30.0)])
            counts = node.counters
        else:
            node = rclpy.create_node('bench_bare_counter', namespace=NAMESPACE,
                                     context=context)
            counts = Counter(node).counts
        executor.add_node(node)
        child = subprocess.Popen([sys.executable, __file__, '--publish', str(rate),
                                  str(DURATION)], stdout=subprocess.PIPE, text=True)
        while child.poll() is None:
            executor.spin_once(timeout_sec=0.01)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        sent = json.loads(child.stdout.read())
        received = min(counts['joint_states'], counts['color_readings'])
        result = {'rate': rate, 'sent': sent['sent'],
                  'publisher_rate': round(sent['achieved_rate'], 1),
                  'joint_states': counts['joint_states'],
                  'color_readings': counts['color_readings'],
                  'no_drops': received == sent['sent']}
        if kind == 'estimator':
            result['lengths_published'] = counts['lengths_published']
        executor.remove_node(node)
        node.destroy_node()
        return result
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def main() -> None:
    runs = {'estimator': [], 'bare': []}
    for rate in RATES:
        for kind in ('estimator', 'bare'):
            runs[kind].append(run_one(kind, rate))
            print(f'{kind} {rate} Hz: {runs[kind][-1]}', file=sys.stderr)
        if not runs['estimator'][-1]['no_drops'] and not runs['bare'][-1]['no_drops']:
            break

    def sustained(kind):
        """The highest rate below the first one with drops (a later lucky pass on this
        shared machine does not count)."""
        best = 0
        for r in runs[kind]:
            if not r['no_drops'] or r['publisher_rate'] < 0.95 * r['rate']:
                break
            best = r['rate']
        return best
    est, bare = sustained('estimator'), sustained('bare')
    print(json.dumps({
        'benchmark': 'ros_rate',
        'description': 'highest joint_states + color_readings rate (each) received without '
                       'drops, estimator node vs bare counting node, publisher in another '
                       'process',
        'duration_per_rate_s': DURATION,
        'sustained_rate_estimator_hz': est, 'sustained_rate_bare_hz': bare,
        'ratio': round(est / bare, 3) if bare else None,
        # False: the bare node took the ladder's top rate, so the ratio is an upper bound
        'bare_limit_found': any(not r['no_drops'] or r['publisher_rate'] < 0.95 * r['rate']
                                for r in runs['bare']),
        'target': 'ratio >= 0.8 and estimator >= 1000 Hz',
        'meets_target': bool(bare and est / bare >= 0.8 and est >= 1000),
        'runs': runs, 'python': platform.python_version(), 'cpus': os.cpu_count()}, indent=2))


if __name__ == '__main__':
    if len(sys.argv) == 4 and sys.argv[1] == '--publish':
        publisher(float(sys.argv[2]), float(sys.argv[3]))
    else:
        main()
