"""Record live topics into a rosbag2 bag: raw (serialized) subscriptions, no re-encoding.

Topics are subscribed as they appear in the graph (like ``ros2 bag record``), with a QoS that
matches their publishers; each message is stored with its receive time on the node clock.
"""
from __future__ import annotations

import importlib
import logging
import threading
import time
from typing import Any, Iterable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cable_vernier.bag.errors import BagError, UnknownMessageTypeError
from cable_vernier.bag.io import BagWriter, qos_profile

log = logging.getLogger(__name__)

DISCOVERY_PERIOD = 0.1  # s between looks at the graph for new topics
DEPTH = 1000  # queue per subscription: a burst of 1 kHz topics must not drop


def rclpy_message_class(topic: str, msgtype: str, bag: str = '') -> Any:
    """The rclpy class of 'pkg/msg/Name'; UnknownMessageTypeError when not importable."""
    parts = msgtype.split('/')
    try:
        if len(parts) != 3:
            raise ImportError(msgtype)
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError):
        raise UnknownMessageTypeError(bag or '-', topic, msgtype,
                                      f'topic {topic!r}: unknown message type {msgtype!r} (no '
                                      'Python message package for it here)') from None


def absolute(topic: str) -> str:
    return topic if topic.startswith('/') else '/' + topic


class Recorder:
    """Subscribes the wanted topics (all when ``topics`` is None) of a node's graph and writes
    every message into ``writer``. Call ``poll()`` regularly (``run`` does) to pick up topics
    that appear later. ``error`` holds the first failure (an unknown type, a full disk)."""

    def __init__(self, node: Any, writer: BagWriter, topics: Iterable[str] | None) -> None:
        self.node = node
        self.writer = writer
        self.wanted = None if topics is None else {absolute(t) for t in topics}
        self.subscriptions: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self.error: BagError | None = None
        self.clock = node.get_clock()
        self.lock = threading.Lock()

    def poll(self) -> None:
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.subscriptions or (self.wanted is not None
                                               and topic not in self.wanted):
                continue
            if self.wanted is None and topic in ('/rosout', '/parameter_events'):
                continue
            if len(types) != 1:
                log.warning('topic %s has several types %s: not recorded', topic, types)
                continue
            self.subscribe(topic, types[0])

    def subscribe(self, topic: str, msgtype: str) -> None:
        publishers = self.node.get_publishers_info_by_topic(topic)
        if not publishers:
            return  # only subscribers so far: wait for a publisher to match its QoS
        reliable = all(
            p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
        latched = all(
            p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
        try:
            cls = rclpy_message_class(topic, msgtype, self.writer.name)
            self.writer.add_topic(topic, msgtype,
                                  [qos_profile(reliable, latched, DEPTH)])
        except BagError as exc:
            self.error = self.error or exc
            self.subscriptions[topic] = None  # do not retry
            return
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
                         reliability=(ReliabilityPolicy.RELIABLE if reliable
                                      else ReliabilityPolicy.BEST_EFFORT),
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                     else DurabilityPolicy.VOLATILE))
        self.counts[topic] = 0
        self.subscriptions[topic] = self.node.create_subscription(
            cls, topic, lambda data, name=topic: self.store(name, data), qos, raw=True)
        log.info('recording %s (%s)', topic, msgtype)

    def store(self, topic: str, data: bytes) -> None:
        if self.error is not None:
            return
        with self.lock:
            try:
                self.writer.write_raw(topic, self.clock.now().nanoseconds, data)
                self.counts[topic] += 1
            except BagError as exc:
                self.error = exc

    def missing(self) -> list[str]:
        """Wanted topics not (yet) seen in the graph."""
        return sorted((self.wanted or set()) - set(self.subscriptions))

    def run(self, executor: Any, duration: float | None = None,
            stop: threading.Event | None = None) -> None:
        """Spin until ``duration`` wall seconds passed, ``stop`` is set, or an error."""
        end = None if duration is None else time.monotonic() + duration
        next_poll = 0.0
        while self.error is None and not (stop is not None and stop.is_set()):
            now = time.monotonic()
            if end is not None and now >= end:
                break
            if now >= next_poll:
                self.poll()
                next_poll = now + DISCOVERY_PERIOD
            executor.spin_once(timeout_sec=0.02)

    def drain(self, executor: Any, timeout: float = 3.0, idle: int = 10) -> None:
        """Store what has arrived but was not taken yet (after a stop): spin until ``idle``
        spins in a row, each waiting up to 0.05 s, store nothing, or ``timeout`` s. (Spins
        that do not wait can all be taken by other ready entities, or come before the wait
        set sees a message the reader already acknowledged: CI lost the last of 50; with 3
        idle spins, on a loaded CI run, 33 of 50: each spin takes one callback, and other
        ready entities can take several in a row.)"""
        deadline = time.monotonic() + timeout
        quiet = 0
        while quiet < idle and self.error is None and time.monotonic() < deadline:
            before = sum(self.counts.values())
            executor.spin_once(timeout_sec=0.05)
            quiet = quiet + 1 if sum(self.counts.values()) == before else 0


class RosSession:
    """A private rclpy context with one node and an executor (no global state, no signal
    handlers: Ctrl-C arrives as KeyboardInterrupt so that the bag is closed properly)."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self) -> 'RosSession':
        return self

    def __exit__(self, *exc: object) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        self.rclpy.try_shutdown(context=self.context)
