"""The reader thread of the CAN bridge: python-can only, no rclpy."""
from __future__ import annotations

import queue
import threading
from typing import Any

import can


class BusReader(threading.Thread):
    """Blocks in bus.recv; hands frames (or the exception that ended it) to the executor.

    Not can.Notifier: on a failing bus its thread either dies with the exception or, when a
    listener handles errors, retries recv in a tight loop; this reader stops at the first
    error and lets the node reopen the bus with back-off."""

    def __init__(self, bus: can.BusABC, frames: queue.SimpleQueue, wake, limit: int,
                 canopen: Any = None) -> None:
        super().__init__(name='can_bridge_reader', daemon=True)
        self.bus = bus
        self.canopen = canopen     # CanopenMaster: takes the COB-IDs it subscribes
        self.frames = frames
        self.wake = wake
        self.limit = limit
        self.stopping = threading.Event()
        self.overflow = 0
        self.canopen_errors = 0

    def run(self) -> None:
        while not self.stopping.is_set():
            try:
                message = self.bus.recv(0.1)
            except Exception as exc:  # noqa: BLE001 - any bus failure ends this reader
                if not self.stopping.is_set():
                    self.frames.put(exc)
                    self.wake()
                return
            if message is None:
                continue
            co = self.canopen
            if co is not None and not message.is_error_frame and \
                    co.handles(message.arbitration_id):
                try:   # canopen's callbacks (SDO answers, PDO, heartbeat) put their events
                    co.notify(message.arbitration_id, message.data, message.timestamp)
                except Exception:  # noqa: BLE001 - like canopen's own listener: never stop
                    self.canopen_errors += 1
                continue
            if self.frames.qsize() >= self.limit:
                self.overflow += 1
                continue
            self.frames.put(message)
            self.wake()
