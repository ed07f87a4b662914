"""Reading an indexed MCAP storage a chunk at a time, for replay: the messages rosbags'
``Reader.messages`` yields, in the same order, without its per-message stream objects.

rosbags (``rosbag2/storage_mcap.py``) decompresses each chunk, keeps its message records
whose log time lies in the chunk's indexed range, sorts them by log time (stably) and merges
the chunks with ``heapq.merge`` on (log time, chunk offset): that order is (log time, chunk
offset, rank in the chunk). This module does the same with one pass over each chunk's bytes
and a merge of the chunks whose time ranges overlap. It relies on rosbags' reader internals
(``Reader.storages``, ``McapReader.chunks``, ``ChunkInfo``, ``decompress``), so it is used
only when they are there exactly as expected; anything else (sqlite3 storage, unindexed
MCAP, per-message compression, another rosbags layout) reads through rosbags itself.
``test/test_bag_mcap_bulk.py`` compares the two on bags with overlapping chunks, several
channels, compression and damaged bytes.
"""
from __future__ import annotations

import itertools
import struct
from typing import Any, Iterator

import numpy as np

try:  # rosbags internals, used only if present as expected (see the module doc)
    from rosbags.rosbag2.storage_mcap import (ChunkInfo, decompress, McapReader,
                                              read_exact)
    from rosbags.rosbag2.errors import ReaderError
except ImportError:  # pragma: no cover - another rosbags layout: rosbags reads
    McapReader = None

_CHUNK_FIELDS = ('message_start_time', 'message_end_time', 'chunk_start_offset',
                 'chunk_length', 'message_index_offsets', 'message_index_length',
                 'compression', 'compressed_size', 'uncompressed_size', 'channel_count')
_RECORD = struct.Struct('<Q')
_MESSAGE = struct.Struct('<HIQQ')


def columns(reader: Any, connections: list[Any], size: int = 8192
            ) -> Iterator[tuple[list[Any], list[int], list[bytes]]] | None:
    """What ``reader.messages(connections)`` yields, as pieces (connections, log times,
    data) of up to ``size`` messages, or None when this module cannot read that bag (the
    caller asks rosbags)."""
    if McapReader is None or getattr(ChunkInfo, '_fields', None) != _CHUNK_FIELDS:
        return None
    storage = getattr(reader, 'storage', None)
    if type(storage) is McapReader:          # a single .mcap file
        if not getattr(storage, 'chunks', None):
            return None
        return _pieces(_chunked(storage, {c.id: c for c in connections}), size)
    storages = getattr(storage, 'storages', None)
    metadata = getattr(storage, 'metadata', None)
    if (not isinstance(storages, list) or metadata is None
            or getattr(metadata, 'compression_mode', 'message') == 'message'
            or not all(type(s) is McapReader for s in storages)):
        return None
    return _pieces(_directory(storages, connections, size), size)


def messages(reader: Any, connections: list[Any]
             ) -> Iterator[tuple[Any, int, bytes]] | None:
    """(connection, log time, data) as ``reader.messages(connections)`` yields them, or
    None (see ``columns``)."""
    found = columns(reader, connections)
    if found is None:
        return None
    return (message for piece in found for message in zip(*piece))


def _pieces(found: Iterator[tuple[list[Any], list[int], list[bytes]]], size: int
            ) -> Iterator[tuple[list[Any], list[int], list[bytes]]]:
    for conns, times, data in found:
        for a in range(0, len(times), size):
            yield conns[a:a + size], times[a:a + size], data[a:a + size]


def storage_connections(storage: Any, connections: list[Any]
                        ) -> tuple[dict[int, Any], list[Any]]:
    """rosbags' DirectoryReader.messages matching of the wanted connections to a
    storage's."""
    connmap: dict[int, Any] = {}
    for x in storage.connections:
        conn = next((y for y in connections
                     if y.topic == x.topic and y.msgtype == x.msgtype and y.ext == x.ext
                     and (not x.digest or not y.digest or y.digest == x.digest)), None)
        if conn is not None:
            connmap[x.id] = conn
    return connmap, [x for x in storage.connections if x.id in connmap]


def _directory(storages: list[Any], connections: list[Any], size: int
               ) -> Iterator[tuple[list[Any], list[int], list[bytes]]]:
    for storage in storages:
        connmap, storage_conns = storage_connections(storage, connections)
        if not storage_conns:
            continue
        if not storage.chunks:
            found = storage.messages(storage_conns)
            while True:
                block = list(itertools.islice(found, size))
                if not block:
                    break
                yield ([connmap[c.id] for c, _, _ in block], [t for _, t, _ in block],
                       [d for _, _, d in block])
            continue
        yield from _chunked(storage, connmap)


def _chunk_messages(storage: Any, chunk: Any, wanted: dict[int, Any]
                    ) -> tuple[list[int], list[Any], list[bytes]]:
    """One chunk's kept messages sorted by log time (stable): msgsrc's list."""
    bio = storage.bio
    bio.seek(chunk.chunk_start_offset + 9 + 24)
    crc = struct.unpack('<I', read_exact(bio, 4))[0]
    bio.seek(chunk.chunk_start_offset + 9 + 40 + len(chunk.compression))
    raw = decompress(read_exact(bio, chunk.compressed_size), chunk.compression,
                     chunk.uncompressed_size, crc)
    size = chunk.uncompressed_size
    start = chunk.message_start_time
    stop = chunk.message_end_time + 1
    times: list[int] = []
    conns: list[Any] = []
    data: list[bytes] = []
    unpack_size = _RECORD.unpack_from
    unpack_message = _MESSAGE.unpack_from
    get = wanted.get
    pos = 0
    n = len(raw)
    while pos < size:
        op = raw[pos]
        pos += 1
        if pos + 8 > n:
            raise ReaderError(f'Truncated record at offset {pos}: expected 8 bytes, got '
                              f'{n - pos}.')
        (length,) = unpack_size(raw, pos)
        pos += 8
        if op == 0x05:
            if pos + length > n:
                raise ReaderError(f'Truncated record at offset {pos}: expected {length} '
                                  f'bytes, got {n - pos}.')
            if length < 22:
                raise struct.error('unpack requires a buffer of 22 bytes')
            channel_id, _, log_time, _ = unpack_message(raw, pos)
            if start <= log_time < stop:
                conn = get(channel_id)
                if conn is not None:
                    times.append(log_time)
                    conns.append(conn)
                    data.append(raw[pos + 22:pos + length])
        pos += length
    if len(times) > 1:
        stamps = np.asarray(times, dtype=np.int64)
        if (np.diff(stamps) < 0).any():
            order = np.argsort(stamps, kind='stable').tolist()
            times = [times[i] for i in order]
            conns = [conns[i] for i in order]
            data = [data[i] for i in order]
    return times, conns, data


def _chunked(storage: Any, wanted: dict[int, Any]
             ) -> Iterator[tuple[list[Any], list[int], list[bytes]]]:
    chunks = [x for x in storage.chunks
              if any(x.channel_count.get(cid, 0) for cid in wanted)]
    chunks.sort(key=lambda c: (c.message_start_time, c.chunk_start_offset))
    pool: list[tuple[list[int], list[int], list[Any], list[bytes]]] = []
    for k, chunk in enumerate(chunks):
        times, conns, data = _chunk_messages(storage, chunk, wanted)
        if times:
            pool.append(([chunk.chunk_start_offset] * len(times), times, conns, data))
        # Later chunks hold only messages at or after their start: what comes before the
        # next chunk's start is final.
        limit = chunks[k + 1].message_start_time if k + 1 < len(chunks) else None
        if not pool:
            continue
        if len(pool) == 1:
            offsets, times, conns, data = pool[0]
            if limit is None or times[-1] < limit:
                yield conns, times, data
                pool = []
                continue
        offsets = np.concatenate([np.asarray(p[0], dtype=np.int64) for p in pool])
        stamps = np.concatenate([np.asarray(p[1], dtype=np.int64) for p in pool])
        ranks = np.concatenate([np.arange(len(p[1])) for p in pool])
        all_conns = [c for p in pool for c in p[2]]
        all_data = [d for p in pool for d in p[3]]
        order = np.lexsort((ranks, offsets, stamps))
        stamps = stamps[order]
        cut = len(order) if limit is None else int(np.searchsorted(stamps, limit, 'left'))
        chosen = order[:cut].tolist()
        if chosen:
            yield ([all_conns[i] for i in chosen], stamps[:cut].tolist(),
                   [all_data[i] for i in chosen])
        rest = order[cut:]
        pool = _regroup((offsets[rest].tolist(), stamps[cut:].tolist(),
                         [all_conns[i] for i in rest.tolist()],
                         [all_data[i] for i in rest.tolist()])) if rest.size else []


def _regroup(entry: tuple[list[int], list[int], list[Any], list[bytes]]
             ) -> list[tuple[list[int], list[int], list[Any], list[bytes]]]:
    """Messages left over, already in merge order, back into per-chunk lists (their rank
    in a chunk is their order in the list)."""
    offsets, times, conns, data = entry
    groups: dict[int, tuple[list[int], list[int], list[Any], list[bytes]]] = {}
    for offset, t, c, d in zip(offsets, times, conns, data):
        g = groups.setdefault(offset, ([], [], [], []))
        g[0].append(offset)
        g[1].append(t)
        g[2].append(c)
        g[3].append(d)
    return list(groups.values())


# --- writing --------------------------------------------------------------------------
try:  # rosbags internals for writing, used only if present as expected
    from rosbags.rosbag2.enums import CompressionMode
    from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk
except ImportError:  # pragma: no cover - another rosbags layout: rosbags writes
    McapWriter = None

_CHUNK_LIMIT = 2 ** 20          # McapWriter.write closes a chunk beyond this many bytes
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')


def can_write_many(writer: Any, connection: Any) -> bool:
    """Whether ``write_many`` can write to ``connection`` of this rosbags Writer exactly as
    its ``write`` would (an MCAP storage, no per-message compression)."""
    if McapWriter is None:
        return False
    storage = getattr(writer, 'storage', None)
    if (type(storage) is not McapWriter
            or not isinstance(getattr(storage, 'chunk', None), PendingChunk)):
        return False
    if getattr(writer, 'compression_mode', None) == CompressionMode.MESSAGE:
        return False
    return (connection in writer.connections and connection.id in writer.counts
            and connection.id in storage.channel_stats
            and isinstance(getattr(writer, 'min_timestamp', None), int)
            and isinstance(getattr(writer, 'max_timestamp', None), int))


def write_many(writer: Any, connection: Any, timestamps: list[int], data: list[bytes]
               ) -> None:
    """``writer.write(connection, t, d)`` for every (t, d), in order, in bulk: the same
    message records, chunk boundaries, chunk indexes and statistics (the caller checked
    ``can_write_many``)."""
    storage = writer.storage
    cid = connection.id
    n = len(timestamps)
    pack = _MESSAGE_HEAD.pack
    i = 0
    while i < n:
        chunk = storage.chunk
        bio = chunk.bio
        start = bio.tell()
        sizes = np.fromiter((31 + len(d) for d in data[i:]), dtype=np.int64, count=n - i)
        ends = start + np.cumsum(sizes)
        # write() closes the chunk after the first message that takes it past the limit
        over = np.flatnonzero(ends > _CHUNK_LIMIT)
        stop = i + (int(over[0]) + 1 if over.size else n - i)
        offsets = np.concatenate(([start], ends[:stop - i - 1])).tolist()
        times = timestamps[i:stop]
        bio.write(b''.join([pack(5, 22 + len(d), cid, 0, t, t) + d
                            for t, d in zip(times, data[i:stop])]))
        chunk.msgs[cid].extend(zip(times, offsets))
        low = min(times)
        high = max(times)
        storage.message_start_time = min(low, storage.message_start_time)
        storage.message_end_time = max(high, storage.message_end_time)
        chunk.message_start_time = min(low, chunk.message_start_time)
        chunk.message_end_time = max(high, chunk.message_end_time)
        storage.channel_stats[cid] += stop - i
        writer.counts[cid] += stop - i
        writer.min_timestamp = min(low, writer.min_timestamp)
        writer.max_timestamp = max(high, writer.max_timestamp)
        if over.size:
            storage.close_chunk()
        i = stop


def write_rows(writer: Any, connection: Any, timestamps: np.ndarray, rows: np.ndarray
               ) -> None:
    """``write_many`` for messages of one size given as (messages, size) uint8 rows: the
    message records built as arrays (the caller checked ``can_write_many`` and that the
    timestamps are in 0 .. 2**64)."""
    storage = writer.storage
    cid = connection.id
    n, width = rows.shape
    record = 31 + width
    head = np.zeros(31, dtype=np.uint8)
    head[:] = np.frombuffer(_MESSAGE_HEAD.pack(5, 22 + width, cid, 0, 0, 0), dtype=np.uint8)
    times = np.asarray(timestamps, dtype=np.uint64)
    i = 0
    while i < n:
        chunk = storage.chunk
        bio = chunk.bio
        start = bio.tell()
        ends = start + record * np.arange(1, n - i + 1, dtype=np.int64)
        over = np.flatnonzero(ends > _CHUNK_LIMIT)
        stop = i + (int(over[0]) + 1 if over.size else n - i)
        k = stop - i
        out = np.empty((k, record), dtype=np.uint8)
        out[:, :31] = head
        stamp = times[i:stop].astype('<u8').view(np.uint8).reshape(k, 8)
        out[:, 15:23] = stamp
        out[:, 23:31] = stamp
        out[:, 31:] = rows[i:stop]
        bio.write(out.tobytes())
        part = times[i:stop].tolist()
        chunk.msgs[cid].extend(zip(part, (start + record * np.arange(k)).tolist()))
        low = min(part)
        high = max(part)
        storage.message_start_time = min(low, storage.message_start_time)
        storage.message_end_time = max(high, storage.message_end_time)
        chunk.message_start_time = min(low, chunk.message_start_time)
        chunk.message_end_time = max(high, chunk.message_end_time)
        storage.channel_stats[cid] += k
        writer.counts[cid] += k
        writer.min_timestamp = min(low, writer.min_timestamp)
        writer.max_timestamp = max(high, writer.max_timestamp)
        if over.size:
            storage.close_chunk()
        i = stop
