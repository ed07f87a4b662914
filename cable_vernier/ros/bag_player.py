"""Play a rosbag2 bag into the graph: serialized messages published as they are, with the bag's
original timing (scaled by ``rate``) and, when asked, /clock (rosgraph_msgs/Clock) carrying the
bag time so that nodes running with use_sim_time follow the bag."""
from __future__ import annotations

import logging
import threading
import time
from typing import Any, Iterable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import QosDurability, QosReliability
from rosgraph_msgs.msg import Clock

from cable_vernier.bag.io import BagReader
from cable_vernier.core.errors import ConfigError
from cable_vernier.ros.bag_recorder import rclpy_message_class

log = logging.getLogger(__name__)

DEPTH = 1000


def publisher_qos(offered: tuple) -> QoSProfile:
    """Reliable and volatile unless every recorded publisher was best effort / latched."""
    best_effort = bool(offered) and all(q.reliability == QosReliability.BEST_EFFORT
                                        for q in offered)
    latched = bool(offered) and all(q.durability == QosDurability.TRANSIENT_LOCAL
                                    for q in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
                      reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                                   else ReliabilityPolicy.RELIABLE),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


class Player:
    """Publishes the messages of ``bag`` (an open BagReader) through ``node``.

    Timing: message i goes out at start + (t_i - t_0) / rate of wall time, t being the receive
    time stored in the bag. With ``clock_hz``, /clock is published at that wall rate (and once
    before the first message), carrying the bag time.
    """

    def __init__(self, node: Any, bag: BagReader, rate: float = 1.0,
                 clock_hz: float | None = None, loop: bool = False,
                 topics: Iterable[str] | None = None) -> None:
        if not rate > 0:
            raise ConfigError('--rate', f'must be positive: {rate}')
        if clock_hz is not None and not clock_hz > 0:
            raise ConfigError('--clock', f'must be positive: {clock_hz}')
        self.node = node
        self.bag = bag
        self.rate = float(rate)
        self.clock_hz = clock_hz
        self.loop = loop
        self.topics = sorted(bag.topics) if topics is None else [
            t if t.startswith('/') else '/' + t for t in topics]
        for topic in self.topics:
            bag.require(topic)
        self.publishers: dict[str, Any] = {}
        infos = bag.topics
        # Resolve every type before publishing anything: an unknown one stops here, named.
        classes = {t: rclpy_message_class(t, infos[t].msgtype, bag.name) for t in self.topics}
        for topic in self.topics:
            self.publishers[topic] = node.create_publisher(
                classes[topic], topic, publisher_qos(infos[topic].qos))
        self.clock_publisher = node.create_publisher(Clock, '/clock', 10) if clock_hz else None
        self.published = 0
        self.passes = 0

    def wait_for_subscribers(self, timeout: float) -> bool:
        """Wait (up to ``timeout`` s) until every topic has a subscriber; True if they do."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in self.publishers.values()):
                return True
            time.sleep(0.01)
        return all(p.get_subscription_count() > 0 for p in self.publishers.values())

    def publish_clock(self, bag_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 1_000_000_000)
        self.clock_publisher.publish(msg)

    def play_once(self, stop: threading.Event | None) -> bool:
        """One pass over the bag; False if stopped."""
        start_wall = time.monotonic()
        first_ns: int | None = None
        clock_period = 1.0 / self.clock_hz if self.clock_hz else None
        next_clock = start_wall
        for topic, _, stamp, data in self.bag.raw_messages(self.topics):
            if first_ns is None:
                first_ns = stamp
                if clock_period is not None:
                    self.publish_clock(stamp)
                    next_clock = start_wall + clock_period
            target = start_wall + (stamp - first_ns) / 1e9 / self.rate
            while True:
                if stop is not None and stop.is_set():
                    return False
                now = time.monotonic()
                if clock_period is not None and next_clock <= min(now, target):
                    # bag time at that wall instant
                    self.publish_clock(first_ns + int((next_clock - start_wall)
                                                      * self.rate * 1e9))
                    next_clock += clock_period
                    continue
                wake = target if clock_period is None else min(target, next_clock)
                if wake <= now:
                    break
                time.sleep(min(wake - now, 0.05))
            self.publishers[topic].publish(bytes(data))
            self.published += 1
        return True

    def run(self, stop: threading.Event | None = None) -> int:
        """Play (forever with ``loop``, until ``stop``); returns the messages published."""
        while True:
            if not self.play_once(stop):
                break
            self.passes += 1
            if not self.loop or not self.topics:
                break
        return self.published
