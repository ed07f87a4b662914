"""An operator's rclpy client on one "host" of test/multihost.py, driven line by line.

Subscribes to the cable_length topics given on the command line (reliable, as published;
optionally a second, best-effort subscription to the same topic) and records, per message,
its arrival (CLOCK_MONOTONIC, shared by every namespace of the machine) and its latency
(wall clock minus the header stamp: all hosts share the clock).
Reads one JSON command per line on stdin and answers one JSON line on stdout:

  {"op": "wait_services", "timeout": s}     -> {"ok": bool, "elapsed": s}
  {"op": "call", "services": [...], "timeout": s}
      -> {"answers": {name: {"done", "success", "message", "elapsed"}}}; a call not answered
         within timeout is withdrawn (the client's own timeout; a late answer is dropped)
  {"op": "wait_lengths", "topic": t, "after": mono, "count": n, "timeout": s,
   "max_latency": s (optional)}
      -> {"ok": bool, "first": mono or null}: n lengths arrived after `after` (with at most
         that latency)
  {"op": "lengths", "topic": t}             -> {"arrivals": [...], "latencies": [...]}
  {"op": "now"}                              -> {"now": mono}
  {"op": "quit"}
"""
from __future__ import annotations

import argparse
import json
import sys
import threading
import time

import cable_vernier.ros  # noqa: F401 - confines discovery unless the caller set a range
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger


class Agent:
    def __init__(self, topics, services, best_effort=()):
        self.node = rclpy.create_node('operator_probe')
        self.lock = threading.Lock()
        self.records = {}
        for topic in topics:
            self.subscribe(topic, topic, 100)
        for topic in best_effort:
            self.subscribe(f'{topic} best effort', topic, qos_profile_sensor_data)
        self.clients = {name: self.node.create_client(Trigger, name) for name in services}

    def subscribe(self, key, topic, qos):
        self.records[key] = ([], [])
        self.node.create_subscription(JointState, topic,
                                      lambda msg: self.on_length(key, msg), qos)

    def on_length(self, topic, msg):
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        with self.lock:
            arrivals, latencies = self.records[topic]
            arrivals.append(time.monotonic())
            latencies.append(time.time() - stamp)

    def wait_until(self, condition, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(0.01)
        return condition()

    def handle(self, cmd):
        op = cmd['op']
        start = time.monotonic()
        if op == 'wait_services':
            ok = self.wait_until(
                lambda: all(c.service_is_ready() for c in self.clients.values()),
                cmd['timeout'])
            return {'ok': ok, 'elapsed': time.monotonic() - start}
        if op == 'call':
            futures = {name: (self.clients[name].call_async(Trigger.Request()), [None])
                       for name in cmd['services']}
            for name, (future, done_at) in futures.items():
                future.add_done_callback(lambda _, d=done_at: d.__setitem__(0, time.monotonic()))
            self.wait_until(lambda: all(f.done() for f, _ in futures.values()), cmd['timeout'])
            answers = {}
            for name, (future, done_at) in futures.items():
                if future.done():
                    answers[name] = {'done': True, 'success': future.result().success,
                                     'message': future.result().message,
                                     'elapsed': done_at[0] - start}
                else:
                    self.clients[name].remove_pending_request(future)
                    answers[name] = {'done': False, 'elapsed': time.monotonic() - start}
            return {'answers': answers}
        if op == 'wait_lengths':
            limit = cmd.get('max_latency', float('inf'))

            def arrived():
                with self.lock:
                    arrivals, latencies = self.records[cmd['topic']]
                    return [t for t, lat in zip(arrivals, latencies)
                            if t > cmd['after'] and lat <= limit]
            ok = self.wait_until(lambda: len(arrived()) >= cmd['count'], cmd['timeout'])
            after = arrived()
            return {'ok': ok, 'first': after[0] if after else None}
        if op == 'lengths':
            with self.lock:
                arrivals, latencies = self.records[cmd['topic']]
                return {'arrivals': list(arrivals), 'latencies': list(latencies)}
        if op == 'now':
            return {'now': time.monotonic()}
        raise ValueError(f'unknown op {op}')


def main(argv=None):
    parser = argparse.ArgumentParser(description='operator probe for multi-host tests')
    parser.add_argument('--topic', action='append', default=[])
    parser.add_argument('--service', action='append', default=[])
    parser.add_argument('--best-effort-topic', action='append', default=[],
                        help='also subscribed best effort (recorded as "TOPIC best effort")')
    args = parser.parse_args(argv)
    rclpy.init()
    agent = Agent(args.topic, args.service, args.best_effort_topic)
    executor = SingleThreadedExecutor()
    executor.add_node(agent.node)

    def spin():
        try:
            executor.spin()
        except ExternalShutdownException:
            pass
    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    print(json.dumps({'ready': time.monotonic()}), flush=True)
    try:
        for line in sys.stdin:
            cmd = json.loads(line)
            if cmd['op'] == 'quit':
                break
            try:
                reply = agent.handle(cmd)
            except Exception as exc:  # noqa: B902 - reported to the driver, not fatal
                reply = {'error': f'{type(exc).__name__}: {exc}'}
            print(json.dumps(reply), flush=True)
    finally:
        executor.shutdown()
        agent.node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
