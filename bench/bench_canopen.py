"""Benchmark: the can_bridge's CANopen path, side by side with baselines in one run.

1. Throughput: 8 winches of CiA 406 encoders (``SimulatedEncoder406``, canopen.LocalNode)
   at 1 kHz each. Their position PDOs (what the LocalNodes send, recorded once) are queued
   on python-can's virtual bus, then emptied (best of REPEATS) by

   - bare_recv: ``bus.recv()`` in a loop, nothing else;
   - bridge: the real can_bridge node with the 8 encoders configured over SDO at start-up:
     its reader thread, canopen's PDO dispatch (``Network.notify``), the event queue, the
     unwrapping and the rclpy publishing of joint_states.

   ``bridge_headroom_x_real_time`` = bridge frames/s over the 8000 frames/s the encoders send.
2. With ``--demo`` (about 3 minutes): ``cable-vernier demo`` over topics, ``--via can`` and
   ``--via canopen`` with the same seed, one after the other; the max and RMS errors of each
   winch side by side, and the difference of the max errors to the topic path.

Run inside a private network namespace (``rosns``); prints one JSON object.
"""
import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
import uuid

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import cable_vernier.ros  # noqa: E402,F401 - confines discovery before rclpy loads
from bench_can import bare_recv, fill  # noqa: E402 - the same bare loop as the DBC bench
import can  # noqa: E402
import canopen  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from cable_vernier.can.bridge_node import CanBridgeNode  # noqa: E402
from cable_vernier.can.bus_reader import BusReader  # noqa: E402
from cable_vernier.can.canopen_devices import (SimulatedCanopenDevices,  # noqa: E402
                                               SimulatedEncoder406)

WINCHES = 8
RATE = 1000.0          # Hz per encoder
SECONDS = 2.0
REPEATS = 3
NODE_BASE = 0x40


def encoders(channel):
    devices = SimulatedCanopenDevices(can.Bus(interface='virtual', channel=channel))
    units = [devices.add(SimulatedEncoder406(devices.network, NODE_BASE + i, 4096))
             for i in range(WINCHES)]
    for unit in units:
        unit.boot()
    return devices, units


def record_traffic():
    """The PDOs of 8 operational encoders, each turning at its own speed, for SECONDS."""
    channel = f'bench-co-record-{uuid.uuid4()}'
    devices, units = encoders(channel)
    tap = can.Bus(interface='virtual', channel=channel)
    tap.send(can.Message(arbitration_id=0, data=[1, 0], is_extended_id=False))   # NMT start
    deadline = time.monotonic() + 5.0
    while not all(u.operational for u in units) and time.monotonic() < deadline:
        time.sleep(0.01)
    frames = []
    for step in range(int(SECONDS * RATE)):
        for i, unit in enumerate(units):
            unit.update((1.0 + i) * step / RATE)
        message = tap.recv(0.0)
        while message is not None:
            if 0x180 <= message.arbitration_id < 0x200:
                frames.append(message)
            message = tap.recv(0.0)
    devices.close()
    tap.shutdown()
    return frames


def bridge(frames):
    channel = f'bench-co-bridge-{uuid.uuid4()}'
    devices, _ = encoders(channel)          # answer the bridge's SDO start-up
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    node = CanBridgeNode(context=context, parameter_overrides=[
        Parameter('interface', value='virtual'), Parameter('channel', value=channel),
        Parameter('bitrate', value=0),
        Parameter('winches', value=[f'winch{i + 1}' for i in range(WINCHES)]),
        Parameter('winch_ids', value=list(range(WINCHES))),
        Parameter('devices', value=['colour']),
        Parameter('canopen_encoder_ids', value=[NODE_BASE + i for i in range(WINCHES)]),
        Parameter('encoder_restart_service', value=''),
        # the queued backlog delays heartbeats too: no silence verdict while it drains
        Parameter('canopen_heartbeat_period', value=1.0),
        Parameter('heartbeat_tolerance', value=100.0),
        Parameter('queue_limit', value=10 * len(frames))])
    executor.add_node(node)
    try:
        assert all(w.encoder.ready for w in node.canopen.winches.values()), 'not configured'
        node.reader.stopping.set()          # park the reader: the frames wait on the bus
        node.reader.join()
        before = node.published['joint_states']
        fill(channel, frames)
        start = time.perf_counter()
        node.reader = BusReader(node.bus, node.frames, node.wake, 10 * len(frames),
                                node.canopen.master)
        node.reader.start()
        deadline = start + 120.0
        while node.published['joint_states'] - before < len(frames) and \
                time.perf_counter() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert all(w.encoder.ready and not w.hold for w in node.canopen.winches.values())
        elapsed = time.perf_counter() - start
        published = node.published['joint_states'] - before
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
        devices.close()
    return published / elapsed, published


def demo(via, seed):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg')
    start = time.monotonic()
    result = subprocess.run([sys.executable, '-m', 'cable_vernier.cli', 'demo', '--via', via,
                             '--seed', str(seed), '--json', '--plot', ''],
                            capture_output=True, text=True, env=env, timeout=900)
    if result.returncode != 0:
        return {'error': result.stderr.strip().splitlines()[-1:]}
    winches = json.loads(result.stdout)['winches']
    return {'wall_s': round(time.monotonic() - start, 1),
            'winches': {w['name']: {'max_mm': round(w['max'] * 1000, 2),
                                    'rms_mm': round(w['rms'] * 1000, 2),
                                    'init_travel_m': round(w['init_travel'], 3),
                                    'samples': w['samples']} for w in winches}}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--demo', action='store_true', help='also compare the demo paths')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args()
    frames = record_traffic()
    bare = max(bare_recv(frames) for _ in range(REPEATS))
    runs = [bridge(frames) for _ in range(REPEATS)]
    best = max(runs)
    result = {
        'benchmark': 'can_bridge_canopen',
        'encoders': WINCHES, 'rate_hz_each': RATE, 'frames': len(frames),
        'bare_recv_fps': round(bare),
        'bridge_fps': round(best[0]),
        'bridge_joint_states_published': best[1],
        'bridge_to_bare_ratio': round(best[0] / bare, 3),
        'traffic_real_time_fps': round(WINCHES * RATE),
        'bridge_headroom_x_real_time': round(best[0] / (WINCHES * RATE), 2),
        'repeats': REPEATS,
        'python': platform.python_version(), 'python_can': can.__version__,
        'canopen': canopen.__version__, 'cpu_count': os.cpu_count(),
        'load_average_1min': round(os.getloadavg()[0], 2),
    }
    if args.demo:
        paths = {via: demo(via, args.seed) for via in ('ros', 'can', 'canopen')}
        result['demo'] = paths
        topic = paths['ros'].get('winches', {})
        for via in ('can', 'canopen'):
            other = paths[via].get('winches', {})
            result[f'demo_{via}_minus_topic_max_mm'] = {
                name: round(other[name]['max_mm'] - topic[name]['max_mm'], 2)
                for name in topic if name in other}
        diffs = result['demo_canopen_minus_topic_max_mm'].values()
        result['demo_canopen_worst_max_difference_mm'] = max(
            (abs(d) for d in diffs), default=math.nan)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
