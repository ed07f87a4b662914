"""Errors of the bag adapters; every rosbags (or storage) error is translated into one of these
at the boundary, with a message that names the bag, and the topic or type when there is one."""
from __future__ import annotations

from cable_vernier.core.errors import VernierError


class BagError(VernierError):
    """Base class: a bag that cannot be read or written as asked. ``path`` names it."""

    def __init__(self, path: str, message: str) -> None:
        super().__init__(f'{path}: {message}')
        self.path = str(path)
        self.message = message


class BagNotFoundError(BagError):
    """No bag at that path."""


class BagCorruptError(BagError):
    """Unreadable bag: truncated or malformed storage file, bad metadata.yaml."""


class BagWriteError(BagError):
    """The bag cannot be created or written (exists already, disk, bad connection)."""


class MissingTopicError(BagError):
    """A topic the command needs is not in the bag."""

    def __init__(self, path: str, topic: str, message: str | None = None) -> None:
        super().__init__(path, message or f'no topic {topic!r} in the bag')
        self.topic = topic


class UnknownMessageTypeError(BagError):
    """A message type that is neither a ROS 2 Jazzy type nor defined in the bag."""

    def __init__(self, path: str, topic: str, msgtype: str, message: str | None = None) -> None:
        super().__init__(path, message or f'topic {topic!r}: unknown message type {msgtype!r} '
                         '(not a ROS 2 Jazzy type and the bag holds no definition of it)')
        self.topic = topic
        self.msgtype = msgtype


class WrongMessageTypeError(BagError):
    """A topic that holds another message type than the one the command needs."""

    def __init__(self, path: str, topic: str, msgtype: str, expected: str) -> None:
        super().__init__(path, f'topic {topic!r} has type {msgtype!r}, expected {expected!r}')
        self.topic = topic
        self.msgtype = msgtype
        self.expected = expected


class MessageDecodeError(BagError):
    """One message whose bytes do not deserialize as its type."""

    def __init__(self, path: str, topic: str, msgtype: str, timestamp: int, detail: str) -> None:
        super().__init__(path, f'topic {topic!r}: message at {timestamp} ns does not decode as '
                         f'{msgtype!r}: {detail}')
        self.topic = topic
        self.msgtype = msgtype
        self.timestamp = timestamp


class MessageCountError(BagError):
    """Messages the bag counts (metadata.yaml, or a storage file's index) that cannot be read
    from its storage files under their topic's name and type (metadata.yaml from another
    bag, an edited one, damaged indexes): refused rather than replayed short. ``topic`` is
    the topic, or the topics of a read that ended short."""

    def __init__(self, path: str, topics: list[str], msgtypes: list[str], counted: int,
                 readable: int, counted_by: str = 'metadata.yaml') -> None:
        names = ', '.join(repr(t) for t in topics)
        one = len(topics) == 1
        super().__init__(path, f'{"topic" if one else "topics"} {names} '
                         f'({", ".join(msgtypes)}): {counted_by} counts {counted} messages '
                         f'but only {readable} can be read from the storage files under '
                         f'{"that name and type" if one else "those names and types"}')
        self.topic = topics[0] if len(topics) == 1 else names
        self.msgtype = msgtypes[0] if len(msgtypes) == 1 else ', '.join(msgtypes)
        self.counted = counted
        self.readable = readable
