"""``cable-vernier bag record|play|info``: rosbag2 bags without a ros2 bag install."""
from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import time

from cable_vernier.bag.io import STORAGES, BagReader, BagWriter
from cable_vernier.commands.common import fmt, positive_float_arg, print_json
from cable_vernier.core.errors import ConfigError

NAME = 'bag'
HELP = 'record live topics into a rosbag2 bag, play one back, or list what it holds'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest='bag_command', metavar='ACTION',
                                parser_class=type(parser))
    sub.required = True

    rec = sub.add_parser('record', help='record live topics (serialized, not re-encoded)',
                         description='Record live topics into a new rosbag2 bag: raw '
                         'subscriptions, messages stored as received with their receive time.')
    rec.add_argument('out', metavar='OUT', help='bag directory to create (must not exist)')
    which = rec.add_mutually_exclusive_group(required=True)
    which.add_argument('--topics', nargs='+', metavar='TOPIC',
                       help='topics to record (absolute names, e.g. /winch1/joint_states)')
    which.add_argument('--all', action='store_true', help='every topic in the graph')
    rec.add_argument('--storage', choices=sorted(STORAGES), default='mcap',
                     help='storage plugin (default mcap)')
    rec.add_argument('--duration', type=positive_float_arg, metavar='S',
                     help='stop after S seconds (default: until Ctrl-C)')
    rec.add_argument('--json', action='store_true', help='machine-readable summary')
    rec.set_defaults(bag_run=run_record)

    play = sub.add_parser('play', help='publish a bag with its original timing',
                          description='Publish the messages of a bag as recorded, at their '
                          'original pace times --rate; --clock publishes /clock with the bag '
                          'time for nodes running with use_sim_time.')
    play.add_argument('bag', metavar='BAG', help='bag directory (or .mcap / .db3 file)')
    play.add_argument('--rate', type=positive_float_arg, default=1.0, metavar='R',
                      help='playback speed factor (default 1)')
    play.add_argument('--clock', type=positive_float_arg, nargs='?', const=40.0, default=None,
                      metavar='HZ', help='publish /clock at HZ wall rate (default 40 when '
                      'given without a value)')
    play.add_argument('--loop', action='store_true', help='start again at the end, forever')
    play.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    play.add_argument('--wait-for-subscribers', type=positive_float_arg, metavar='S',
                      help='wait up to S seconds for a subscriber on every topic first')
    play.add_argument('--json', action='store_true', help='machine-readable summary')
    play.set_defaults(bag_run=run_play)

    info = sub.add_parser('info', help='topics, types, counts and duration of a bag')
    info.add_argument('bag', metavar='BAG', help='bag directory (or .mcap / .db3 file)')
    info.add_argument('--json', action='store_true', help='machine-readable output')
    info.set_defaults(bag_run=run_info)


def run(args: argparse.Namespace) -> int:
    return args.bag_run(args)


def raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt():
    """SIGTERM (like Ctrl-C) ends recording/playing cleanly: the bag gets its metadata."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def signals_as_stop(stop: threading.Event):
    """SIGTERM and Ctrl-C set ``stop`` instead of raising inside a spin: the recorder leaves
    its loop between two spins, and the executor it drains with is intact (an interrupt
    raised mid-wait lost acknowledged messages on a loaded machine)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        stop.set()
    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def topic_list(counts: dict[str, int], types: dict[str, str]) -> list[dict]:
    return [{'name': t, 'type': types.get(t, ''), 'count': counts[t]} for t in sorted(counts)]


def run_record(args: argparse.Namespace) -> int:
    from cable_vernier.ros.bag_recorder import Recorder, RosSession
    topics = None if args.all else args.topics
    for topic in topics or []:
        if not topic.startswith('/'):
            raise ConfigError('--topics', f'give absolute topic names: {topic!r}')
    writer = BagWriter(args.out, args.storage).open()
    started = time.monotonic()
    try:
        with RosSession(f'cable_vernier_bag_record_{id(writer):x}') as ros:
            recorder = Recorder(ros.node, writer, topics)
            if not args.json:
                print(f'recording into {args.out} ({args.storage}); Ctrl-C to stop',
                      file=sys.stderr)
            stop = threading.Event()
            try:
                with signals_as_stop(stop):
                    recorder.run(ros.executor, args.duration, stop)
            except KeyboardInterrupt:      # before the handlers were in place
                pass
            recorder.drain(ros.executor)   # what DDS delivered before the stop is kept
    finally:
        writer.close()
    if recorder.error is not None:
        raise recorder.error
    types = {t: c.msgtype for t, c in writer.connections.items()}
    result = {'bag': args.out, 'storage': args.storage,
              'duration': round(time.monotonic() - started, 3),
              'topics': topic_list(recorder.counts, types), 'missing': recorder.missing()}
    if args.json:
        print_json(result)
    else:
        for item in result['topics']:
            print(f'{item["count"]:>9}  {item["name"]}  ({item["type"]})')
        for topic in result['missing']:
            print(f'        0  {topic}  (never appeared)')
    return 0


def run_play(args: argparse.Namespace) -> int:
    from cable_vernier.ros.bag_player import Player
    from cable_vernier.ros.bag_recorder import RosSession
    with BagReader(args.bag) as bag, RosSession(f'cable_vernier_bag_play_{id(bag):x}') as ros:
        player = Player(ros.node, bag, rate=args.rate, clock_hz=args.clock, loop=args.loop,
                        topics=args.topics)
        if args.wait_for_subscribers and not player.wait_for_subscribers(
                args.wait_for_subscribers):
            print('cable-vernier: warning: not every topic has a subscriber; playing anyway',
                  file=sys.stderr)
        started = time.monotonic()
        try:
            with sigterm_as_interrupt():
                player.run()
        except KeyboardInterrupt:
            pass
        result = {'bag': args.bag, 'published': player.published, 'passes': player.passes,
                  'wall_time': round(time.monotonic() - started, 3)}
    if args.json:
        print_json(result)
    else:
        print(f'published {result["published"]} messages in {fmt(result["wall_time"])} s')
    return 0


def bag_summary(bag: BagReader, path: str) -> dict:
    return {'bag': path, 'storage': bag.storage, 'duration': bag.duration,
            'start': bag.start_ns / 1e9, 'messages': bag.message_count,
            'topics': [{'name': t.name, 'type': t.msgtype, 'count': t.count,
                        'known_type': bag.known_type(t.msgtype)}
                       for t in sorted(bag.topics.values(), key=lambda t: t.name)]}


def run_info(args: argparse.Namespace) -> int:
    with BagReader(args.bag) as bag:
        result = bag_summary(bag, args.bag)
    if args.json:
        print_json(result)
        return 0
    print(f'{args.bag}: {result["storage"]}, {result["messages"]} messages over '
          f'{fmt(result["duration"])} s')
    for item in result['topics']:
        unknown = '' if item['known_type'] else '  [unknown type]'
        print(f'{item["count"]:>9}  {item["name"]}  ({item["type"]}){unknown}')
    return 0
