"""rosbag2 bags (MCAP or sqlite3 storage, ROS 2 Jazzy message types) through rosbags' public
API (``rosbags.rosbag2.Reader``/``Writer``, ``rosbags.typesys``), nothing of its internals.

No rclpy here: messages are deserialized with rosbags' typestore, whose message objects have
the same field names as rclpy's. Every rosbags, storage or decoding error is translated into
a :mod:`cable_vernier.bag.errors` class naming the bag, the topic and the type.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass
import functools
import itertools
import logging
import operator
from pathlib import Path, PurePath
from typing import Any, Callable, Iterable, Iterator

import numpy as np
from rosbags.interfaces import (MessageDefinitionFormat, Qos, QosDurability, QosHistory,
                                QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores
from rosbags.typesys.store import Typestore
import yaml

from cable_vernier.bag.errors import (BagCorruptError, BagError, BagNotFoundError,
                                      BagWriteError, MessageCountError, MessageDecodeError,
                                      MissingTopicError, UnknownMessageTypeError,
                                      WrongMessageTypeError)
from cable_vernier.bag.fast_cdr import fast_decoder

log = logging.getLogger(__name__)

FIRST, SECOND, THIRD = (operator.itemgetter(k) for k in range(3))
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
BAG_VERSION = 9  # what ros2 bag on Jazzy writes


@functools.lru_cache(maxsize=1)
def jazzy_typestore() -> Typestore:
    """The ROS 2 Jazzy message types (shared; never register into it)."""
    return get_typestore(Stores.ROS2_JAZZY)


def message_class(msgtype: str) -> Any:
    """rosbags class of a Jazzy message type, e.g. ``message_class('sensor_msgs/msg/Image')``."""
    return jazzy_typestore().types[msgtype]


def normalize_type(msgtype: str) -> str:
    """'sensor_msgs/JointState' -> 'sensor_msgs/msg/JointState' (rosbag2 always has /msg/)."""
    parts = msgtype.split('/')
    return f'{parts[0]}/msg/{parts[1]}' if len(parts) == 2 else msgtype


def stamp_ns(stamp: Any) -> int:
    """builtin_interfaces/Time (rclpy or rosbags) in integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    count: int
    qos: tuple[Qos, ...] = ()


def definitions_in(connection: Any) -> dict:
    """Message types defined by a connection's stored definition (MCAP schemas, sqlite3 v9)."""
    msgdef = connection.msgdef
    if msgdef.format == MessageDefinitionFormat.MSG and msgdef.data:
        return dict(get_types_from_msg(msgdef.data, connection.msgtype))
    if msgdef.format == MessageDefinitionFormat.IDL and msgdef.data:
        sep = '=' * 80 + '\n'
        types: dict = {}
        if msgdef.data.startswith(f'{sep}IDL: '):
            for part in msgdef.data.split(sep)[1:]:
                types.update(get_types_from_idl(part.split('\n', 1)[1]))
        else:
            types.update(get_types_from_idl(msgdef.data))
        return types
    return {}


def one_line(error: object) -> str:
    """An error's text on one line (YAML errors span several)."""
    return ' '.join(str(error).split())


def with_fallback(fast: Callable[[bytes], Any], generic: Callable[[bytes], Any]
                  ) -> Callable[[bytes], Any]:
    """``fast``'s message, or rosbags' value or error where ``fast`` does not recognise the
    bytes exactly (it returns None)."""
    def decode(data: bytes) -> Any:
        msg = fast(data)
        return generic(data) if msg is None else msg
    return decode


@dataclass(frozen=True)
class StorageSource:
    """One storage file read through rosbags' Reader, and the BagReader connection that each
    of its channels (storage connection id) belongs to."""
    name: str
    reader: Reader
    owner: dict[int, Any]


class BagReader:
    """A rosbag2 bag opened for reading (a bag directory, or a single .mcap/.db3 file).

    Use as a context manager. ``topics`` lists what the bag holds; ``raw_messages`` yields
    serialized messages in storage (receive-time) order; ``messages`` deserializes them.

    A bag directory's topics are those of its metadata.yaml; each storage file is opened on
    its own and its channels are matched to those topics by name and type, as rosbag2 does
    (rosbags' directory reader also wants equal QoS lists, and reads nothing otherwise). A
    topic whose metadata counts more messages than its storage files hold under that name and
    type is refused (MessageCountError), and so is a read that ends with fewer messages than
    counted.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.name = str(path)
        if not self.path.exists():
            raise BagNotFoundError(self.name, 'no such bag')
        if self.path.is_dir() and not (self.path / 'metadata.yaml').exists():
            raise BagCorruptError(self.name, 'not a rosbag2 bag: no metadata.yaml (or its '
                                  'recording was killed before the bag was closed)')
        try:
            self.reader = Reader(self.path)
        except (ReaderError, FileNotFoundError) as exc:
            raise BagCorruptError(self.name, f'not a rosbag2 bag: {exc}') from None
        self.typestore = jazzy_typestore()
        self._decoders: dict[str, Any] = {}
        self.sources: list[StorageSource] = []
        self.counts: dict[int, int] = {}    # connection id -> messages its storage holds
        self.is_open = False

    def open(self) -> 'BagReader':
        self.is_open = True
        try:
            # The storage files first, each on its own, so that a damaged one is named.
            files = self._storage_files()
            self.sources = [self._open_file(file) for file in files]
            with self.open_errors(self.name):
                self.reader.open()
            if not files:   # a single file, or compressed ones only rosbags decompresses
                own = {c.id: c for c in self.reader.connections}
                self.sources = [StorageSource(self.path.name, self.reader, own)]
            self._match_channels()
            self.counts = self._check_counts()
            self._register_bag_types()
        except BaseException:
            self.close()
            raise
        return self

    def close(self) -> None:
        if self.is_open:
            self.is_open = False
            for reader in [s.reader for s in self.sources if s.reader is not self.reader] + [
                    self.reader]:
                if reader.is_open:
                    try:
                        reader.close()
                    except Exception as exc:  # a damaged storage must not hide the first error
                        log.warning('%s: error while closing: %s', self.name, exc)
            self.sources = []

    def __enter__(self) -> 'BagReader':
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextlib.contextmanager
    def open_errors(self, where: str) -> Iterator[None]:
        """Failures while opening ``where`` (the bag or one of its files) as BagCorruptError
        naming the bag, the file and the reason."""
        prefix = '' if where == self.name else f'{where}: '
        try:
            yield
        except FileNotFoundError as exc:
            raise BagCorruptError(self.name, f'{prefix}not a rosbag2 bag: {one_line(exc)}') \
                from None
        except ReaderError as exc:
            raise BagCorruptError(self.name, f'{prefix}unreadable (truncated or corrupt?): '
                                  f'{one_line(exc)}') from None
        except Exception as exc:  # storage libraries (apsw, zstd) raise their own classes
            raise BagCorruptError(self.name, f'{prefix}unreadable (truncated or corrupt?): '
                                  f'{type(exc).__name__}: {one_line(exc)}') from None

    def _storage_files(self) -> list[Path]:
        """The storage files that metadata.yaml lists (relative_file_paths), to be read each
        on its own; none for a single file, for compressed files or messages (which only
        rosbags' directory reader decompresses; the count check after reading still holds)
        and for a metadata.yaml that rosbags will refuse with its reason."""
        if not self.path.is_dir():
            return []
        try:
            with open(self.path / 'metadata.yaml', encoding='utf-8') as f:
                info = yaml.safe_load(f)['rosbag2_bagfile_information']
            mode = str(info.get('compression_mode') or '').lower()
            files = [self.path / PurePath(x).name for x in info['relative_file_paths']]
        except Exception:  # unreadable or malformed: rosbags' open says why
            return []
        if mode in ('file', 'message') or not all(f.is_file() for f in files):
            return []
        return files

    def _open_file(self, file: Path) -> StorageSource:
        with self.open_errors(file.name):
            reader = Reader(file)
            reader.open()
        return StorageSource(file.name, reader, {})

    def _match_channels(self) -> None:
        """Each storage file's channels to the bag's topics by (name, type), as rosbag2."""
        by_key = {(c.topic, c.msgtype): c for c in self.reader.connections}
        for source in self.sources:
            if source.owner:
                continue
            for conn in source.reader.connections:
                owner = by_key.get((conn.topic, conn.msgtype))
                if owner is None:
                    log.warning('%s: %s: channel %s (%s) is not in metadata.yaml: not read',
                                self.name, source.name, conn.topic, conn.msgtype)
                else:
                    source.owner[conn.id] = owner

    def _check_counts(self) -> dict[int, int]:
        """Messages each connection's storage holds; MessageCountError for a topic whose
        metadata counts more."""
        held = {c.id: 0 for c in self.reader.connections}
        for source in self.sources:
            for conn in source.reader.connections:
                owner = source.owner.get(conn.id)
                if owner is not None:
                    held[owner.id] += conn.msgcount
        for conn in self.reader.connections:
            if conn.msgcount > held[conn.id]:
                raise MessageCountError(self.name, [conn.topic], [conn.msgtype],
                                        conn.msgcount, held[conn.id])
        return held

    def _register_bag_types(self) -> None:
        """Types that are not Jazzy's but are defined in the bag go into a private store."""
        extra: dict = {}
        for connection in self.reader.connections:
            if connection.msgtype in self.typestore.fielddefs:
                continue
            try:
                extra.update(definitions_in(connection))
            except Exception as exc:  # a broken definition: the type stays unknown
                log.warning('%s: topic %s: cannot parse the definition of %s: %s', self.name,
                            connection.topic, connection.msgtype, exc)
        extra = {k: v for k, v in extra.items() if k not in self.typestore.fielddefs}
        if extra:
            store = get_typestore(Stores.ROS2_JAZZY)
            store.register(extra)
            self.typestore = store

    # --- what is in the bag

    @property
    def storage(self) -> str:
        """'mcap' or 'sqlite3'."""
        suffix = {'.mcap': 'mcap', '.db3': 'sqlite3'}
        if self.path.is_dir():
            for file in self.path.iterdir():
                if file.suffix in suffix:
                    return suffix[file.suffix]
        return suffix.get(self.path.suffix, 'unknown')

    @property
    def topics(self) -> dict[str, TopicInfo]:
        found: dict[str, TopicInfo] = {}
        for connection in self.reader.connections:
            qos = tuple(getattr(connection.ext, 'offered_qos_profiles', ()) or ())
            old = found.get(connection.topic)
            count = self.counts.get(connection.id, 0) + (old.count if old else 0)
            found[connection.topic] = TopicInfo(connection.topic, connection.msgtype, count,
                                                qos or (old.qos if old else ()))
        return found

    @property
    def start_ns(self) -> int:
        return self.reader.start_time if self.reader.message_count else 0

    @property
    def end_ns(self) -> int:
        return self.reader.end_time if self.reader.message_count else 0

    @property
    def duration(self) -> float:
        """Seconds from the first to the last message."""
        return max(0, self.end_ns - self.start_ns - 1) / 1e9 if self.reader.message_count else 0.0

    @property
    def message_count(self) -> int:
        return self.reader.message_count

    def known_type(self, msgtype: str) -> bool:
        return msgtype in self.typestore.fielddefs

    def require(self, topic: str, msgtype: str | None = None) -> TopicInfo:
        """The topic's info; MissingTopicError / WrongMessageTypeError naming it otherwise."""
        info = self.topics.get(topic)
        if info is None:
            have = ', '.join(sorted(self.topics)) or 'none'
            raise MissingTopicError(self.name, topic,
                                    f'no topic {topic!r} in the bag (topics: {have})')
        if msgtype is not None and info.msgtype != msgtype:
            raise WrongMessageTypeError(self.name, topic, info.msgtype, msgtype)
        return info

    # --- messages

    def raw_messages(self, topics: Iterable[str] | None = None
                     ) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, msgtype, receive time ns, CDR bytes) in storage order."""
        for conns, times, data in self.raw_columns(topics, 256):
            for connection, timestamp, raw in zip(conns, times, data):
                yield connection.topic, connection.msgtype, timestamp, raw

    def connections_of(self, topics: Iterable[str] | None) -> list[Any]:
        """The connections of these topics (each must be in the bag), or all of them."""
        if topics is None:
            return list(self.reader.connections)
        wanted = set(topics)
        for topic in wanted:
            self.require(topic)
        return [c for c in self.reader.connections if c.topic in wanted]

    @contextlib.contextmanager
    def read_errors(self, where: str | None = None) -> Iterator[None]:
        """Any failure while reading the storage (file ``where``) as BagCorruptError naming
        the bag, the file and the reason."""
        prefix = '' if where is None or where == self.path.name else f'{where}: '
        try:
            yield
        except ReaderError as exc:
            raise BagCorruptError(self.name, f'{prefix}unreadable (truncated or corrupt?): '
                                  f'{one_line(exc)}') from None
        except BagError:
            raise
        except Exception as exc:  # storage bytes damaged: struct, seek, apsw, zstd errors...
            raise BagCorruptError(self.name, f'{prefix}unreadable (truncated or corrupt?): '
                                  f'{type(exc).__name__}: {one_line(exc)}') from None

    def raw_blocks(self, topics: Iterable[str], size: int
                   ) -> Iterator[list[tuple[Any, int, bytes]]]:
        """Lists of up to ``size`` (connection, receive time ns, CDR bytes) in storage order
        (``connection.topic``, ``connection.msgtype``): ``raw_messages`` in bulk, with the
        same errors."""
        for conns, times, data in self.raw_columns(topics, size):
            yield list(zip(conns, times, data))

    def raw_columns(self, topics: Iterable[str] | None, size: int
                    ) -> Iterator[tuple[list[Any], list[int], list[bytes]]]:
        """``raw_blocks`` as columns: (connections, receive times ns, CDR bytes) of up to
        ``size`` messages, read with rosbags' ``Reader.messages`` file after file (as
        rosbag2 reads a split bag). MessageCountError when the read ends with fewer
        messages than the storage counts (damaged indexes, or a compressed bag whose
        metadata its files do not match)."""
        connections = self.connections_of(topics)
        if not connections:
            return
        wanted = {c.id for c in connections}
        read = 0
        for source in self.sources:
            owner = source.owner
            conns = [c for c in source.reader.connections
                     if c.id in owner and owner[c.id].id in wanted]
            if not conns:
                continue
            same = all(owner[c.id] is c for c in conns)
            with self.read_errors(source.name):
                found = source.reader.messages(conns)
                while True:
                    block = list(itertools.islice(found, size))
                    if not block:
                        break
                    mine = list(map(FIRST, block))
                    if not same:
                        mine = [owner[c.id] for c in mine]
                    read += len(block)
                    yield mine, list(map(SECOND, block)), list(map(THIRD, block))
        counted = sum(self.counts.get(c.id, 0) for c in connections)
        if read < counted:
            by = ('metadata.yaml' if self.path.is_dir() and self.sources
                  and self.sources[0].reader is self.reader else 'the storage index')
            raise MessageCountError(self.name, [c.topic for c in connections],
                                    sorted({c.msgtype for c in connections}), counted, read,
                                    by)

    def has_fast_decoder(self, msgtype: str) -> bool:
        """Whether ``msgtype`` decodes through fast_cdr here (Jazzy's definition)."""
        return fast_decoder(msgtype, self.typestore) is not None

    def decoder(self, topic: str, msgtype: str) -> Any:
        """A function bytes -> message for that type, or UnknownMessageTypeError naming it."""
        fn = self._decoders.get(msgtype)
        if fn is None:
            if not self.known_type(msgtype):
                raise UnknownMessageTypeError(self.name, topic, msgtype)
            generic = functools.partial(self.typestore.deserialize_cdr, typename=msgtype)
            fast = fast_decoder(msgtype, self.typestore)
            fn = generic if fast is None else with_fallback(fast, generic)
            self._decoders[msgtype] = fn
        return fn

    def deserialize(self, topic: str, msgtype: str, timestamp: int, data: bytes) -> Any:
        decode = self.decoder(topic, msgtype)
        try:
            return decode(data)
        except Exception as exc:  # SerdeError, struct.error, IndexError, ... on bad bytes
            raise MessageDecodeError(self.name, topic, msgtype, timestamp,
                                     f'{type(exc).__name__}: {exc}') from None

    def messages(self, topics: Iterable[str] | None = None
                 ) -> Iterator[tuple[str, int, Any]]:
        """(topic, receive time ns, deserialized message) in storage order."""
        for topic, msgtype, timestamp, data in self.raw_messages(topics):
            yield topic, timestamp, self.deserialize(topic, msgtype, timestamp, data)


def open_bag(path: str | Path) -> BagReader:
    """``with open_bag(path) as bag: ...``"""
    return BagReader(path)


def qos_profile(reliable: bool = True, transient_local: bool = False, depth: int = 10) -> Qos:
    """A rosbags Qos record, for offered_qos_profiles in the bag metadata (0 s = default)."""
    default = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               default, default, QosLiveliness.AUTOMATIC, default, False)


class BagWriter:
    """A new rosbag2 bag (directory) for writing; ``storage`` is 'mcap' or 'sqlite3'.

    Topics are added with their type (a Jazzy type, or one registered with ``typestore``);
    messages are written as CDR bytes (``write_raw``, e.g. rclpy's serialized messages) or as
    rosbags message objects (``write``).
    """

    def __init__(self, path: str | Path, storage: str = 'mcap',
                 typestore: Typestore | None = None) -> None:
        self.path = Path(path)
        self.name = str(path)
        if storage not in STORAGES:
            raise BagWriteError(self.name, f'unknown storage {storage!r} (mcap or sqlite3)')
        self.storage = storage
        self.typestore = typestore or jazzy_typestore()
        try:
            self.writer = Writer(self.path, version=BAG_VERSION,
                                 storage_plugin=STORAGES[storage])
        except WriterError as exc:
            raise BagWriteError(self.name, str(exc)) from None
        self.connections: dict[str, Any] = {}
        self.is_open = False

    def open(self) -> 'BagWriter':
        try:
            self.writer.open()
        except WriterError as exc:
            raise BagWriteError(self.name, str(exc)) from None
        except OSError as exc:
            raise BagWriteError(self.name, f'cannot create: {exc}') from None
        self.is_open = True
        return self

    def close(self) -> None:
        if self.is_open:
            self.is_open = False
            try:
                self.writer.close()
            except (WriterError, OSError) as exc:
                raise BagWriteError(self.name, f'cannot finish the bag: {exc}') from None

    def __enter__(self) -> 'BagWriter':
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def add_topic(self, topic: str, msgtype: str, qos: Iterable[Qos] = ()) -> None:
        """Declare a topic; UnknownMessageTypeError when the type has no definition here."""
        msgtype = normalize_type(msgtype)
        if topic in self.connections:
            return
        if msgtype not in self.typestore.fielddefs:
            raise UnknownMessageTypeError(self.name, topic, msgtype,
                                          f'topic {topic!r}: unknown message type {msgtype!r} '
                                          '(not a ROS 2 Jazzy type): cannot store its '
                                          'definition')
        try:
            self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=self.typestore, offered_qos_profiles=list(qos))
        except WriterError as exc:
            raise BagWriteError(self.name, f'topic {topic!r}: {exc}') from None

    def write_raw(self, topic: str, timestamp: int, data: bytes | memoryview) -> None:
        self.write_raw_many(topic, (timestamp,), (data,))

    def write_raw_many(self, topic: str, timestamps: Any, data: Any) -> None:
        """``write_raw`` for every (timestamp, bytes) in order, through rosbags'
        ``Writer.write``. ``data``: a list of bytes, or (messages, size) uint8 rows of
        messages of one size."""
        try:
            connection = self.connections[topic]
        except KeyError:
            raise BagWriteError(self.name, f'topic {topic!r} was not added') from None
        times = (timestamps.astype(np.int64).tolist() if isinstance(timestamps, np.ndarray)
                 else [int(t) for t in timestamps])
        if isinstance(data, np.ndarray):
            if data.ndim != 2 or data.dtype != np.uint8 or data.shape[0] != len(times):
                raise BagWriteError(self.name, f'topic {topic!r}: expected {len(times)} rows '
                                    f'of uint8, got {data.dtype} {data.shape}')
            blob = data.tobytes()
            width = data.shape[1]
            data = [blob[i:i + width] for i in range(0, len(blob), width)] if width else \
                [b''] * len(times)
        write = self.writer.write
        try:
            for timestamp, raw in zip(times, data):
                if not 0 <= timestamp < 2 ** 63:
                    raise BagWriteError(self.name, f'topic {topic!r}: time {timestamp} ns is '
                                        'out of range (0 .. 2**63)')
                write(connection, timestamp, raw)
        except (WriterError, OSError) as exc:
            raise BagWriteError(self.name, f'topic {topic!r}: {exc}') from None

    def write(self, topic: str, timestamp: int, message: Any) -> None:
        """Serialize a rosbags message object (``message_class(type)(...)``) and write it."""
        msgtype = self.connections[topic].msgtype if topic in self.connections else None
        if msgtype is None:
            raise BagWriteError(self.name, f'topic {topic!r} was not added')
        self.write_raw(topic, timestamp, self.typestore.serialize_cdr(message, msgtype))
