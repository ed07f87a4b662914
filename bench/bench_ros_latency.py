"""Benchmark: latency from a joint_states message to its cable_length message.

The winch_estimator runs in its own process (length set by hand, so every encoder sample
gives a length); this process publishes joint_states and, right after it, the color_readings
of the same instant (as a winch driver does), at RATE Hz for DURATION s, and receives
cable_length. Latency = receive time - send time of the joint_states message with the same
stamp, on one monotonic clock. Side by side, the same measurement against a bare relay
process (subscribes joint_states, republishes it at once as a JointState on cable_length):
the DDS + rclpy floor. Target: estimator p99 < 2 ms.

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
from sensor_msgs.msg import Image, JointState  # noqa: E402

RATE = 200.0
DURATION = 5.0
WARMUP = 0.5      # s not counted (discovery settling)
NAMESPACE = '/bench_latency'

RELAY = '''
import cable_vernier.ros
import rclpy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('relay', namespace='{ns}')
pub = node.create_publisher(JointState, 'cable_length', 100)
node.create_subscription(JointState, 'joint_states', pub.publish, 100)
try:
    rclpy.spin(node)
except BaseException:
    pass
'''


def measure(kind: str) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    if kind == 'estimator':
        cmd = [sys.executable, '-m', 'cable_vernier.ros.estimator_node', '--ros-args', '-r',
               f'__ns:={NAMESPACE}', '-p', 'initial_length:=30.0', '--log-level', 'warn']
    else:
        cmd = [sys.executable, '-c', RELAY.format(ns=NAMESPACE)]
    child = subprocess.Popen(cmd, env=env)
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    node = rclpy.create_node('bench_latency_probe', namespace=NAMESPACE, context=context)
    executor.add_node(node)
    sent, latency = {}, []

    def on_length(msg):
        now = time.monotonic()
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if key in sent:
            latency.append(now - sent.pop(key))
    node.create_subscription(JointState, 'cable_length', on_length, 100)
    joints = node.create_publisher(JointState, 'joint_states', 100)
    images = node.create_publisher(Image, 'color_readings', 100)
    try:
        deadline = time.monotonic() + 30.0
        while (joints.get_subscription_count() < 1 or node.count_publishers(
                f'{NAMESPACE}/cable_length') < 1) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        joint = JointState(name=['drum'], position=[0.0], velocity=[0.0], effort=[0.0])
        image = Image(height=6, width=1, encoding='rgb8', step=3, data=bytes([25] * 18))
        count = int(RATE * (DURATION + WARMUP))
        start = time.monotonic()
        base = time.time_ns()     # stamps on the node's clock: its stamp_tolerance check runs
        for i in range(count):
            target = start + i / RATE
            while time.monotonic() < target:
                executor.spin_once(timeout_sec=max(0.0, target - time.monotonic()))
            ns = base + int(i * 1e9 / RATE)
            joint.header.stamp.sec, joint.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            joint.position[0] = -0.001 * i
            image.header.stamp = joint.header.stamp
            key = (joint.header.stamp.sec, joint.header.stamp.nanosec)
            if i >= RATE * WARMUP:
                sent[key] = time.monotonic()
            joints.publish(joint)
            images.publish(image)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        ms = np.array(latency) * 1000.0
        return {'received': int(ms.size), 'expected': int(RATE * DURATION),
                'p50_ms': round(float(np.percentile(ms, 50)), 3) if ms.size else None,
                'p99_ms': round(float(np.percentile(ms, 99)), 3) if ms.size else None,
                'max_ms': round(float(ms.max()), 3) if ms.size else None}
    finally:
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
        child.terminate()
        child.wait(timeout=10)


def main() -> None:
    estimator = measure('estimator')
    bare = measure('bare_relay')
    print(json.dumps({
        'benchmark': 'ros_latency',
        'description': 'joint_states -> cable_length latency, estimator node in another '
                       'process vs a bare relay node, same probe',
        'rate_hz': RATE, 'duration_s': DURATION,
        'estimator': estimator, 'bare_relay': bare,
        'target': 'estimator p99 < 2 ms',
        'meets_target': bool(estimator['p99_ms'] is not None and estimator['p99_ms'] < 2.0),
        'python': platform.python_version(), 'cpus': os.cpu_count()}, indent=2))


if __name__ == '__main__':
    main()
