"""Benchmark: frames per second the can_bridge node decodes and publishes, side by side with
python-can's bare receive loop on the same virtual bus.

The traffic is what four simulated winches send (``SimulatedCanDevices`` around the core
simulator: per step one EncoderPosition frame per winch, every second step a burst of six
ColourReading frames per winch, heartbeats every 0.2 s). It is queued on the virtual bus
first, because sending is the slow side of python-can's virtual interface (a deep copy per
receiver); then each receiver is timed while it empties its queue of the same frames (best
of REPEATS):

- bare_recv: ``bus.recv()`` in a loop, nothing else (what any python-can program pays);
- recv_decode: the same loop plus the bridge's cantools codec (decode only);
- bridge: the real node: its reader thread's ``recv``, the queue, the guard condition, the
  decoding, unwrapping, colour-cycle assembly and the rclpy publishing of joint_states and
  color_readings (no subscriber matched, so no transport cost downstream).

Prints one JSON object: frames/s for each, and the bridge's ratio to the bare loop.
"""
import json
import os
import platform
import sys
import time
import uuid

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import cable_vernier.ros  # noqa: E402,F401 - confines discovery before rclpy loads
import can  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from cable_vernier.can.bridge_node import CanBridgeNode  # noqa: E402
from cable_vernier.can.bus_reader import BusReader  # noqa: E402
from cable_vernier.can.codec import CanCodec  # noqa: E402
from cable_vernier.can.devices import SimulatedCanDevices, simulated_winch  # noqa: E402
from cable_vernier.config_file import load_config  # noqa: E402
from cable_vernier.core.simulator import SimScenario  # noqa: E402

WINCHES = 4
STEPS = 2500          # 10 ms steps: 25 s of the four winches' traffic
REPEATS = 3


def record_traffic():
    """The frames four simulated winches send during STEPS steps (as python-can Messages)."""
    channel = f'bench-record-{uuid.uuid4()}'
    sender = can.Bus(interface='virtual', channel=channel)
    tap = can.Bus(interface='virtual', channel=channel)
    config = load_config('paper29')
    devices = SimulatedCanDevices(sender, CanCodec())
    for winch in range(WINCHES):
        devices.add(simulated_winch(winch, config, SimScenario.from_mapping(
            {'seed': winch, 'initial_length': 20.0}), seed=winch, colour_every=2))
    frames = []
    command_id, command = devices.codec.encode_command(0, -5.0)
    for step in range(STEPS):
        if step % 10 == 0:
            for winch in range(WINCHES):
                tap.send(can.Message(arbitration_id=command_id + winch, data=command,
                                     is_extended_id=False))
        devices.step(0.01)
        message = tap.recv(0.0)
        while message is not None:
            frames.append(message)
            message = tap.recv(0.0)
    sender.shutdown()
    tap.shutdown()
    return frames


def fill(channel, frames):
    sender = can.Bus(interface='virtual', channel=channel)
    for message in frames:
        sender.send(message)
    sender.shutdown()


def bare_recv(frames, decode=False):
    channel = f'bench-bare-{uuid.uuid4()}'
    bus = can.Bus(interface='virtual', channel=channel)
    codec = CanCodec()
    fill(channel, frames)
    count = 0
    start = time.perf_counter()
    while count < len(frames):
        message = bus.recv(1.0)
        if message is None:
            break
        if decode:
            codec.decode(message.arbitration_id, bytes(message.data), message.is_extended_id)
        count += 1
    elapsed = time.perf_counter() - start
    bus.shutdown()
    return count / elapsed


def bridge(frames):
    channel = f'bench-bridge-{uuid.uuid4()}'
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    node = CanBridgeNode(context=context, parameter_overrides=[
        Parameter('interface', value='virtual'), Parameter('channel', value=channel),
        Parameter('winches', value=[f'winch{i + 1}' for i in range(WINCHES)]),
        Parameter('winch_ids', value=list(range(WINCHES))),
        Parameter('queue_limit', value=10 * len(frames))])
    executor.add_node(node)
    try:
        # Park the reader so the frames wait on the bus like they did for the bare loop.
        node.reader.stopping.set()
        node.reader.join()
        fill(channel, frames)
        start = time.perf_counter()
        node.reader = BusReader(node.bus, node.frames, node.wake, 10 * len(frames))
        node.reader.start()
        deadline = start + 600.0
        while node.core.counters['frames'] < len(frames) and time.perf_counter() < deadline:
            executor.spin_once(timeout_sec=0.1)
        elapsed = time.perf_counter() - start
        handled = node.core.counters['frames']
        published = sum(node.published.values())
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return handled / elapsed, published / elapsed, handled


def main():
    frames = record_traffic()
    bare = max(bare_recv(frames) for _ in range(REPEATS))
    decode = max(bare_recv(frames, decode=True) for _ in range(REPEATS))
    runs = [bridge(frames) for _ in range(REPEATS)]
    best = max(runs)
    result = {
        'benchmark': 'can_bridge',
        'frames': len(frames),
        'winches': WINCHES,
        'bare_recv_fps': round(bare),
        'recv_decode_fps': round(decode),
        'bridge_fps': round(best[0]),
        'bridge_messages_per_s': round(best[1]),
        'bridge_frames_handled': best[2],
        'bridge_to_bare_ratio': round(best[0] / bare, 3),
        'traffic_real_time_fps': round(len(frames) / (STEPS * 0.01)),
        'bridge_headroom_x_real_time': round(best[0] / (len(frames) / (STEPS * 0.01)), 1),
        'repeats': REPEATS,
        'python': platform.python_version(),
        'python_can': can.__version__,
        'cpu_count': os.cpu_count(),
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
