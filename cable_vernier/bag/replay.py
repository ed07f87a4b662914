"""Offline replay: the core LengthEstimator over a bag's joint_states and color_readings, at
full speed, without rclpy (rosbags deserialization only).

Same inputs, same order as the live node (``cable_vernier.ros.estimator_node``): both drive
one ``cable_vernier.pipeline.winch.WinchPipeline`` per winch, i.e.

- the same message -> core conversions (``cable_vernier.pipeline.conversions``; stamps from
  ``header.stamp``, never receive times);
- the same ``cable_vernier.core.input_order.StampOrder``, which fixes the interleaving of the
  two streams by stamp (encoder first at equal stamps) whatever the order of the bag's
  storage or of the node's arrivals;
- the same estimator, config and default parameters, initialized the same way (passively
  from the data, or ``initial_length`` set before the first input). Like the node's flush
  timer, a pause of more than 2 max_skew in the bag releases what the order held back.

Outputs per winch: ``cable_length`` (JointState, stamped with its joint_states sample),
``vernier_events`` (Float64MultiArray, rows of EVENT_FIELDS), ``/diagnostics`` every
``diagnostics_period`` seconds of stamp time; and, when the bag holds
``true_cable_length``, the RMS, p99 and max error against it.

The figures are computed as the replay goes, block by block (``bag.replay_stats``), in
bounded memory; every length, stamp and truth sample is kept only with ``keep_samples``
(``WinchRun.lengths`` and the like), which the command line turns on for ``--plot`` only.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import logging
import math
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from cable_vernier.bag.errors import MissingTopicError
from cable_vernier.bag import strain_priors
from cable_vernier.bag.fast_cdr import CableLengthEncoder
from cable_vernier.bag.io import BagReader, BagWriter, message_class
from cable_vernier.bag.replay_blocks import Converted, OK, TopicBlock, UNDECODABLE
from cable_vernier.bag.replay_setup import (  # noqa: F401 - also the API of replay
    find_winches, node_parameters, REPLAY_KEYS, setup_from_parameters, topic_in, WinchSetup)
from cable_vernier.bag.replay_stats import RecordedMatch, TruthMatch
from cable_vernier.calibration_file import apply_calibration
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.input_order import COLOURS, ENCODER
from cable_vernier.pipeline.diagnostics import diagnostic_status
from cable_vernier.pipeline.winch import EVENT_FIELDS, event_rows, Output, WinchPipeline

log = logging.getLogger(__name__)

JOINT_STATE = 'sensor_msgs/msg/JointState'
IMAGE = 'sensor_msgs/msg/Image'
FLOAT64_ARRAY = 'std_msgs/msg/Float64MultiArray'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
BLOCK = 8192             # messages read, decoded and converted at once


class SamplesNotKept(RuntimeError):
    """A run's samples were asked for, but the replay ran without ``keep_samples``."""


@dataclass
class WinchRun:
    """State and results of one winch during a replay.

    The samples wait in the ``block_*`` lists (the lengths as the pipeline gave them, with
    their headers) until they number a block, then go to the figures (``flush_block``); with
    ``keep_samples`` they are also kept whole (``stamps``, ``lengths``, ``length_ns``,
    ``truth_stamps``, ``truth``)."""

    setup: WinchSetup
    joint_topic: str
    colour_topic: str
    truth_topic: str | None
    recorded_topic: str | None = None   # NS/cable_length recorded from a live node
    keep_samples: bool = True
    pipeline: WinchPipeline = field(init=False)
    # (LengthSample, (sec, nanosec, frame_id) of its joint_states header)
    block_samples: list[tuple[Any, tuple[int, int, str]]] = field(default_factory=list)
    block_truth_stamps: list[float] = field(default_factory=list)
    block_truth: list[float] = field(default_factory=list)
    block_recorded: list[tuple[int, float]] = field(default_factory=list)
    published: int = 0                  # lengths already given to the figures
    first_length_stamp: float | None = None
    peak_retained: int = 0              # most samples held at a flush (the memory bound)
    events: int = 0
    undecodable: int = 0
    unread: int = 0        # messages the bag's metadata counts but the storage did not give
    first_stamp: float | None = None
    next_diagnostics: float | None = None
    # the pipeline stamp from which ``Replay.output`` has work without lengths or events
    # (the first stamp, then the next diagnostics)
    due_at: float = -math.inf
    # The node checks stamps against its clock; replay against the receive times, when they
    # are on the stamps' clock (decided on the first block: ``clock_check``).
    clock_check: bool | None = None
    clock_offset: float | None = None      # median stamp - receive time of that block, s

    def __post_init__(self) -> None:
        s = self.setup
        self.length_topic = topic_in(s.namespace, 'cable_length')
        self.events_topic = topic_in(s.namespace, 'vernier_events')
        self.encoder = CableLengthEncoder(s.cable_name)   # the node's cable_length bytes
        self.pipeline = WinchPipeline(s.config, s.drum_joint, s.params, s.max_skew,
                                      s.stamp_tolerance)
        if s.calibration_file:
            apply_calibration(self.pipeline.estimator, s.calibration_file)
        if s.initial_length > 0.0:
            self.pipeline.estimator.set_length(s.initial_length, s.initial_length_sigma)
        self.truth_match = TruthMatch() if self.truth_topic else None
        self.recorded_match = RecordedMatch(self.recorded_topic) if self.recorded_topic \
            else None
        self.kept: dict[str, list] | None = None
        if self.keep_samples:
            self.kept = {'stamps': [], 'lengths': [], 'length_ns': [], 'truth_stamps': [],
                         'truth': []}

    def flush_block(self) -> None:
        """The block's samples into the figures (and into the kept lists)."""
        samples = self.block_samples
        stamps = [sample[0] for sample, _ in samples]
        lengths = [sample[1] for sample, _ in samples]
        length_ns = [sec * 1_000_000_000 + nanosec for _, (sec, nanosec, _) in samples]
        if stamps and self.first_length_stamp is None:
            self.first_length_stamp = stamps[0]
        if self.truth_match is not None:
            self.truth_match.update(self.block_truth_stamps, self.block_truth, stamps, lengths,
                                    self.pipeline.last_stamp)
        if self.recorded_match is not None:
            self.recorded_match.update(length_ns, lengths, self.block_recorded)
        if self.kept is not None:
            kept = self.kept
            kept['stamps'] += stamps
            kept['lengths'] += lengths
            kept['length_ns'] += length_ns
            kept['truth_stamps'] += self.block_truth_stamps
            kept['truth'] += self.block_truth
        self.peak_retained = max(self.peak_retained, self.retained + len(stamps) + len(
            self.block_truth) + len(self.block_recorded))
        self.published += len(lengths)
        for buffer in (samples, self.block_truth_stamps, self.block_truth,
                       self.block_recorded):
            buffer.clear()

    @property
    def retained(self) -> int:
        """Samples the figures hold between blocks (without the kept lists)."""
        return sum(m.retained for m in (self.truth_match, self.recorded_match)
                   if m is not None)

    def _kept(self, name: str) -> list:
        if self.kept is None:
            raise SamplesNotKept(f'{self.namespace}: replay ran without keep_samples: no '
                                 f'{name} kept (the figures are in the report)')
        return self.kept[name]

    @property
    def stamps(self) -> list[float]:
        """Stamps of the lengths, s (``keep_samples`` only)."""
        return self._kept('stamps')

    @property
    def lengths(self) -> list[float]:
        return self._kept('lengths')

    @property
    def length_ns(self) -> list[int]:
        """Header stamps of the lengths, ns."""
        return self._kept('length_ns')

    @property
    def truth_stamps(self) -> list[float]:
        return self._kept('truth_stamps')

    @property
    def truth(self) -> list[float]:
        return self._kept('truth')

    @property
    def namespace(self) -> str:
        return self.setup.namespace

    @property
    def estimator(self) -> Any:
        return self.pipeline.estimator

    @property
    def counters(self) -> dict[str, int]:
        return {**self.pipeline.counters, 'undecodable': self.undecodable,
                'unread': self.unread,
                'lengths_published': self.published + len(self.block_samples),
                'events': self.events}


class Replay:
    """One pass over a bag; ``run()`` returns the report; ``writer`` (optional) gets the
    outputs."""

    def __init__(self, bag: BagReader, setups: Iterable[WinchSetup],
                 writer: BagWriter | None = None, diagnostics_period: float = 1.0,
                 keep_samples: bool = True, block: int = BLOCK) -> None:
        self.bag = bag
        self.block = block
        self.writer = writer
        self.pending: list[tuple[str, int, bytes]] = []   # outputs not yet written
        self.diagnostics_period = diagnostics_period
        topics = bag.topics
        self.winches: list[WinchRun] = []
        for setup in setups:
            ns = setup.namespace
            colour = topic_in(ns, 'color_readings')
            joint = topic_in(ns, 'joint_states')
            if joint not in topics and '/joint_states' in topics:
                joint = '/joint_states'  # remapped to the robot's joint_states
            bag.require(colour, IMAGE)
            if joint not in topics:
                raise MissingTopicError(bag.name, topic_in(ns, 'joint_states'),
                                        f'winch {ns}: no topic '
                                        f'{topic_in(ns, "joint_states")!r} (nor '
                                        "'/joint_states') in the bag")
            bag.require(joint, JOINT_STATE)
            truth = topic_in(ns, 'true_cable_length')
            if truth in topics:
                bag.require(truth, JOINT_STATE)
            else:
                truth = None
            recorded = topic_in(ns, 'cable_length')
            if recorded not in topics or topics[recorded].msgtype != JOINT_STATE:
                recorded = None
            self.winches.append(WinchRun(setup, joint, colour, truth, recorded, keep_samples))
        # topic -> [(winch, what)]
        self.routes: dict[str, list[tuple[WinchRun, str]]] = {}
        for w in self.winches:
            self.routes.setdefault(w.joint_topic, []).append((w, 'joint'))
            self.routes.setdefault(w.colour_topic, []).append((w, 'colour'))
            if w.truth_topic:
                self.routes.setdefault(w.truth_topic, []).append((w, 'truth'))
            if w.recorded_topic:
                self.routes.setdefault(w.recorded_topic, []).append((w, 'recorded'))
        strain_priors.attach(self)     # NS/strain_prior, when the bag holds it
        if writer is not None:
            for w in self.winches:
                writer.add_topic(topic_in(w.namespace, 'cable_length'), JOINT_STATE)
                writer.add_topic(topic_in(w.namespace, 'vernier_events'), FLOAT64_ARRAY)
            writer.add_topic('/diagnostics', DIAGNOSTIC_ARRAY)
            self._classes()

    def _classes(self) -> None:
        self.JointState = message_class(JOINT_STATE)
        self.Header = message_class('std_msgs/msg/Header')
        self.Time = message_class('builtin_interfaces/msg/Time')
        self.Float64MultiArray = message_class(FLOAT64_ARRAY)
        self.MultiArrayLayout = message_class('std_msgs/msg/MultiArrayLayout')
        self.MultiArrayDimension = message_class('std_msgs/msg/MultiArrayDimension')
        self.DiagnosticArray = message_class(DIAGNOSTIC_ARRAY)
        self.DiagnosticStatus = message_class('diagnostic_msgs/msg/DiagnosticStatus')
        self.KeyValue = message_class('diagnostic_msgs/msg/KeyValue')

    # --- the pass ---------------------------------------------------------------------

    def run(self) -> dict:
        """The pass: the bag read in blocks, each topic's messages of a block decoded and
        converted at once (``replay_blocks``), then every message given to its winch's
        pipeline in storage order, one by one, as the node receives them."""
        bag = self.bag
        routes = self.routes
        pause = 2 * max(w.setup.max_skew for w in self.winches) * 1e9 if self.winches else 0
        last_time = None
        read = dict.fromkeys(routes, 0)
        others = {'truth': self.on_truth, 'recorded': self.on_recorded,
                  strain_priors.USE: strain_priors.feed}
        streams = {'joint': ENCODER, 'colour': COLOURS}
        output = self.output
        for conns, times, data in bag.raw_columns(list(routes), self.block):
            # Per topic: the positions of its messages in the block, then their conversions.
            where: dict[str, list[int]] = {}
            for k, connection in enumerate(conns):
                where.setdefault(connection.topic, []).append(k)
            uses: list[Any] = [None] * len(times)   # per message: its uses (below)
            local = [0] * len(times)                 # per message: index in its topic
            for topic, positions in where.items():
                read[topic] += len(positions)
                block = TopicBlock(bag, topic, [times[k] for k in positions],
                                   [data[k] for k in positions])
                converted = [(w, what, self.convert(block, w, what))
                             for w, what in routes[topic]]
                for w, what, c in converted:
                    if what == 'joint' and w.clock_check is None:
                        decide_clock_check(w, c, block.timestamps)
                # per use, what a message needs: its winch, its stream (an input of the
                # pipeline) or handler (truth, recorded), and the conversion's columns
                converted = [(w, streams.get(what), others.get(what), c.status, c.result,
                              c.header) for w, what, c in converted]
                for i, k in enumerate(positions):
                    uses[k] = converted
                    local[k] = i
            for k, timestamp in enumerate(times):
                if last_time is not None and timestamp - last_time > pause:
                    for w in self.winches:  # the node's flush timer would have fired
                        output(w, w.pipeline.flush(), last_time)
                last_time = timestamp
                i = local[k]
                for w, stream, handler, status, result, header in uses[k]:
                    if status[i] == UNDECODABLE:
                        self.undecodable(w, result[i])
                    elif stream is None:
                        handler(w, status[i], result[i])
                    else:
                        # as the node: the pipeline's result for one message, then what it
                        # publishes for it (only when there is something: most give nothing)
                        pipeline = w.pipeline
                        out = pipeline.on_converted(
                            stream, result[i], header[i] if stream == ENCODER else None,
                            timestamp * 1e-9 if w.clock_check else None)
                        if out.lengths or out.events or (pipeline.last_stamp is not None
                                                         and pipeline.last_stamp >= w.due_at):
                            output(w, out, timestamp)
            self.write_pending()
            for w in self.winches:   # the figures take a winch's samples a block at a time
                if len(w.block_samples) + len(w.block_truth) + len(w.block_recorded) >= \
                        self.block:
                    w.flush_block()
        for w in self.winches:
            output(w, w.pipeline.flush(), last_time or 0)
            self.check_unread(w, read)
            w.flush_block()
        self.write_pending()
        return self.report()

    def check_unread(self, w: WinchRun, read: dict[str, int]) -> None:
        """Inputs the bag's metadata counts but its storage did not give (a damaged chunk
        skipped): counted and named, never a silently shorter replay."""
        for topic in (w.joint_topic, w.colour_topic):
            expected = self.bag.topics[topic].count
            if read[topic] < expected:
                w.unread += expected - read[topic]
                w.pipeline.last_reason = (f'{topic}: {expected - read[topic]} of the '
                                          f'{expected} messages the bag metadata counts '
                                          'could not be read')

    def convert(self, block: TopicBlock, w: WinchRun, what: str) -> Converted:
        if what == 'joint':
            return block.angles(w.setup.drum_joint)
        if what == 'colour':
            return block.readings(w.setup.config.mast.sensors)
        if what == 'truth':   # a message with one joint is the truth, whatever its name
            return block.angles(w.setup.cable_name, single_name=True)
        if what == strain_priors.USE:
            return strain_priors.convert(block)
        return block.first_positions()

    # A truth or recorded cable_length message of the bag for one winch.

    @staticmethod
    def on_truth(w: WinchRun, status: int, result: Any) -> None:
        if status == OK:
            w.block_truth_stamps.append(result[0])
            w.block_truth.append(result[1])

    @staticmethod
    def on_recorded(w: WinchRun, status: int, result: Any) -> None:
        if status == OK:
            w.block_recorded.append(result)

    @staticmethod
    def undecodable(w: WinchRun, reason: str) -> None:
        """A damaged message: counted, like a bad input."""
        w.undecodable += 1
        w.pipeline.last_reason = reason

    def output(self, w: WinchRun, out: Output, timestamp: int) -> None:
        """What the node publishes for one input, written at that input's receive time."""
        stamp = w.pipeline.last_stamp
        if w.first_stamp is None and stamp is not None:
            w.first_stamp = stamp
            w.next_diagnostics = w.due_at = stamp + self.diagnostics_period
        writer = self.writer
        if out.lengths:
            w.block_samples += out.lengths
            if writer is not None:
                for sample, (sec, nanosec, frame_id) in out.lengths:
                    self.pending.append((w.length_topic, timestamp, w.encoder.length(
                        sec, nanosec, frame_id, sample.length, sample.velocity)))
        if out.events:
            w.events += len(out.events)
            if writer is not None:
                self.pending.append((w.events_topic, timestamp, self.serialize(
                    self.events_message(out.events), FLOAT64_ARRAY)))
        if w.next_diagnostics is not None and stamp is not None and \
                stamp >= w.next_diagnostics:
            w.next_diagnostics += self.diagnostics_period * (math.floor(
                (stamp - w.next_diagnostics) / self.diagnostics_period) + 1)
            w.due_at = w.next_diagnostics
            if writer is not None:
                self.pending.append(('/diagnostics', timestamp, self.serialize(
                    self.diagnostics_message(w, stamp), DIAGNOSTIC_ARRAY)))

    # --- outputs ----------------------------------------------------------------------

    def serialize(self, message: Any, msgtype: str) -> bytes:
        return self.writer.typestore.serialize_cdr(message, msgtype)

    def write_pending(self) -> None:
        """The outputs kept since the last call, in their order (runs of one topic at once)."""
        pending = self.pending
        start = 0
        for k in range(1, len(pending) + 1):
            if k == len(pending) or pending[k][0] != pending[start][0]:
                run = pending[start:k]
                self.writer.write_raw_many(run[0][0], [t for _, t, _ in run],
                                           [d for _, _, d in run])
                start = k
        pending.clear()

    def stamp_msg(self, sec: int, nanosec: int) -> Any:
        return self.Time(sec=int(sec), nanosec=int(nanosec))

    def events_message(self, events: list) -> Any:
        width = len(EVENT_FIELDS)
        data = np.array(event_rows(events), dtype=np.float64)
        layout = self.MultiArrayLayout(dim=[
            self.MultiArrayDimension(label='event', size=len(events),
                                     stride=len(events) * width),
            self.MultiArrayDimension(label=','.join(EVENT_FIELDS), size=width, stride=width)],
            data_offset=0)
        return self.Float64MultiArray(layout=layout, data=data)

    def diagnostics_message(self, w: WinchRun, stamp: float) -> Any:
        level, message, values = w.pipeline.diagnostic(w.counters)
        name = topic_in(w.namespace, 'winch_estimator').lstrip('/')
        status = diagnostic_status(self.DiagnosticStatus, self.KeyValue, level,
                                   f'/{name}: cable length (replay)', message,
                                   w.setup.cable_name, values, level_as_bytes=False)
        ns = int(round(stamp * 1e9))
        header = self.Header(stamp=self.stamp_msg(ns // 1_000_000_000, ns % 1_000_000_000),
                             frame_id='')
        return self.DiagnosticArray(header=header, status=[status])

    # --- report -----------------------------------------------------------------------

    def report(self) -> dict:
        winches = []
        for w in self.winches:
            stats = NO_TRUTH if w.truth_match is None else w.truth_match.figures()
            initialized = None
            if w.first_length_stamp is not None and w.first_stamp is not None:
                initialized = w.first_length_stamp - w.first_stamp
            state = w.estimator.state
            winches.append({
                'namespace': w.namespace, 'samples': w.published, 'compared':
                stats['compared'], 'rms': stats['rms'], 'p99': stats['p99'],
                'max': stats['max'], 'truth_backwards': stats['truth_backwards'],
                'truth_window_missed': stats['truth_window_missed'],
                'initialized_at': initialized,
                'final_state': str(getattr(state, 'value', state)),
                'final_length': w.estimator.length, 'truth': w.truth_topic is not None,
                'counters': w.counters, 'last_bad_input': w.pipeline.last_reason,
                'stamp_check': bool(w.clock_check), 'clock_offset': w.clock_offset,
                'recorded': None if w.recorded_match is None
                else w.recorded_match.figures()})
        return {'bag': self.bag.name, 'winches': winches}


NO_TRUTH = {'compared': 0, 'rms': None, 'p99': None, 'max': None, 'truth_backwards': 0,
            'truth_window_missed': 0}


def decide_clock_check(w: WinchRun, c: Any, times: list[int]) -> None:
    """Whether replay checks stamps against the receive times, as the node against its
    clock: yes when the median (stamp - receive time) of the winch's first joint_states block
    is within stamp_tolerance (a bag recorded on the stamps' clock); no when the recorder ran
    on another clock (system time under use_sim_time, another tool), said in the report."""
    offsets = sorted(c.result[i][0] - times[i] * 1e-9 for i in range(len(times))
                     if c.status[i] == OK)
    if not offsets:
        return
    w.clock_offset = offsets[len(offsets) // 2]
    tolerance = w.setup.stamp_tolerance
    w.clock_check = tolerance > 0.0 and abs(w.clock_offset) <= tolerance
    if tolerance > 0.0 and not w.clock_check:
        log.warning('%s: the bag was recorded on another clock than the stamps (median '
                    'offset %.3f s): stamp_tolerance is not applied in replay',
                    w.namespace, w.clock_offset)


def replay_bag(path: str | Path, setups: Iterable[WinchSetup] | None = None,
               config: WinchConfig | None = None, out: str | Path | None = None,
               out_storage: str = 'mcap', keep_samples: bool = True
               ) -> tuple[dict, list[WinchRun]]:
    """Replay a bag: every winch found (or the given setups); outputs into ``out`` if given.
    Returns the report and the per-winch runs (lengths in ``run.lengths`` when
    ``keep_samples``: memory grows with the bag then, about 200 bytes per length with its
    truth sample)."""
    with BagReader(path) as bag:
        if setups is None:
            if config is None:
                raise ValueError('give setups or a config')
            setups = [WinchSetup(ns, config) for ns in find_winches(bag)]
        return replay_open_bag(bag, setups, out, out_storage, keep_samples)


def replay_open_bag(bag: BagReader, setups: Iterable[WinchSetup],
                    out: str | Path | None = None, out_storage: str = 'mcap',
                    keep_samples: bool = True) -> tuple[dict, list[WinchRun]]:
    """The replay of an open bag, its outputs into ``out`` if given (closed on every exit)."""
    writer = BagWriter(out, out_storage).open() if out is not None else None
    try:
        replay = Replay(bag, setups, writer, keep_samples=keep_samples)
        report = replay.run()
    finally:
        if writer is not None:
            writer.close()
    return report, replay.winches
