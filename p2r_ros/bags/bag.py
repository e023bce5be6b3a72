"""rosbag2 reading and writing: the one place that knows about storages and their failure modes.

Messages are rclpy message objects serialised by rclpy itself, so a bag written here replays with
`ros2 bag play` unchanged and a bag recorded by `ros2 bag record` reads here unchanged; rosbags only
moves the serialised bytes and supplies the message definitions and type hashes that Jazzy expects.
A bag that cannot be read completely raises BagError rather than yielding a silent partial stream.
"""

import importlib
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import TracebackType

import yaml
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from p2r_ros.bags.errors import BagError

STORAGES = ('mcap', 'sqlite3')
_PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
_SUFFIXES = {'.mcap': 'mcap', '.db3': 'sqlite3'}
METADATA = 'metadata.yaml'
# rosbag2 stores log times as uint64 nanoseconds.
_MAX_STAMP_NS = 2**64 - 1


def message_class(msgtype: str) -> type:
    """The rclpy class of a rosbag2 type name such as 'geometry_msgs/msg/PoseArray'."""
    if not isinstance(msgtype, str):
        raise BagError(f'message type must be a string such as geometry_msgs/msg/PoseArray, got {msgtype!r}')
    return _message_class(msgtype)


@cache
def _message_class(msgtype: str) -> type:
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg' or not parts[0] or not parts[2]:
        raise BagError(f'{msgtype!r} is not a ROS 2 message type name (package/msg/Name)')
    try:
        cls = getattr(importlib.import_module(f'{parts[0]}.msg'), parts[2])
    except (ImportError, AttributeError):
        raise BagError(f'message type {msgtype} is unknown here: is its package installed?') from None
    if not hasattr(cls, '_TYPE_SUPPORT'):
        raise BagError(f'{msgtype} does not name a ROS 2 message class')
    return cls


def _msgtype_of(message: object) -> str:
    cls = type(message)
    parts = cls.__module__.split('.')
    if len(parts) < 2 or parts[1] != 'msg' or not hasattr(cls, '_TYPE_SUPPORT'):
        raise BagError(f'{cls.__name__} is not a ROS 2 message object')
    return f'{parts[0]}/msg/{cls.__name__}'


@dataclass(frozen=True)
class BagMessage:
    """One serialised message as stored: decoding is left to the caller, who may not need it."""

    topic: str
    msgtype: str
    log_time_ns: int
    raw: bytes

    def decode(self) -> object:
        """The rclpy message object; BagError if the bytes are not a valid message of its type."""
        cls = message_class(self.msgtype)
        try:
            return deserialize_message(self.raw, cls)
        except Exception as error:  # rclpy raises its own RMWError, which it does not export
            raise BagError(f'corrupt {self.msgtype} message on {self.topic} at {self.log_time_ns} ns: '
                           f'{error}') from None


def _check_storage_id(path: Path) -> None:
    """Refuse a storage rosbags cannot read, before rosbags reports it as a bug to report."""
    try:
        info = yaml.safe_load((path / METADATA).read_text())['rosbag2_bagfile_information']
        storage = info['storage_identifier']
    except (OSError, yaml.YAMLError, KeyError, TypeError) as error:
        raise BagError(f'{path}: {METADATA} is not rosbag2 metadata ({error})') from None
    if storage not in STORAGES:
        raise BagError(f'{path} uses storage {storage!r}; readable storages: {", ".join(STORAGES)}')


def _open_reader(path: str | Path) -> Reader:
    """An opened rosbags Reader, or a BagError saying why the path is not a readable bag."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'bag {path} not found')
    if path.is_dir():
        if not (path / METADATA).is_file():
            raise BagError(f'{path} is not a rosbag2 directory (no {METADATA})')
        _check_storage_id(path)
    elif path.suffix not in _SUFFIXES:
        raise BagError(f'{path} is not a bag: expected a rosbag2 directory, a .mcap or a .db3 file')
    try:
        reader = Reader(path)
        reader.open()
    except PermissionError as error:
        raise BagError(f'cannot read {path}: {error.strerror}') from None
    except Exception as error:  # rosbags and its storage libraries raise many kinds on damaged files
        raise BagError(f'{path} is not a readable bag (truncated or corrupt?): {error}') from None
    return reader


def _topic_types(reader: Reader, path: Path) -> dict[str, str]:
    types: dict[str, set[str]] = {}
    for connection in reader.connections:
        types.setdefault(connection.topic, set()).add(connection.msgtype)
    mixed = {topic: sorted(kinds) for topic, kinds in types.items() if len(kinds) > 1}
    if mixed:
        topic, kinds = next(iter(mixed.items()))
        raise BagError(f'{path}: topic {topic} carries several message types ({", ".join(kinds)})')
    return {topic: kinds.pop() for topic, kinds in sorted(types.items())}


def bag_topics(path: str | Path) -> dict[str, str]:
    """Topic name -> message type of every topic the bag records."""
    reader = _open_reader(path)
    try:
        return _topic_types(reader, Path(path))
    finally:
        reader.close()


def require_topic(path: str | Path, topic: str, msgtype: str) -> None:
    """Fail early, before any processing, if the bag lacks the topic a command needs."""
    topics = bag_topics(path)
    if not topics:
        raise BagError(f'{path} holds no messages')
    if topic not in topics:
        raise BagError(f'{path} has no topic {topic} (topics there: {", ".join(topics)})')
    if topics[topic] != msgtype:
        raise BagError(f'{path}: topic {topic} carries {topics[topic]}, expected {msgtype}')


def read_messages(path: str | Path, topics: Sequence[str] | None = None) -> Iterator[BagMessage]:
    """Messages of the given topics (default all) in log-time order, checked against the bag's index.

    The count check is what turns a damaged file that the storage reader skips through quietly
    into an error: every message the index promises must arrive. Being a generator, it reports a
    bad path or topic on the first iteration; require_topic checks before any work starts.
    """
    if isinstance(topics, str):
        raise BagError(f'topics must be a sequence of topic names, not the string {topics!r}')
    path = Path(path)
    reader = _open_reader(path)
    try:
        available = _topic_types(reader, path)
        wanted = set(available) if topics is None else set(topics)
        absent = sorted(wanted - set(available))
        if absent:
            raise BagError(f'{path} has no topic {", ".join(absent)} '
                           f'(topics there: {", ".join(available) or "none"})')
        if reader.message_count == 0:
            raise BagError(f'{path} holds no messages')
        connections = [c for c in reader.connections if c.topic in wanted]
        expected = sum(c.msgcount for c in connections)
        if expected == 0:
            raise BagError(f'{path} has no messages on {", ".join(sorted(wanted))}')
        stream = reader.messages(connections=connections)
        count = 0
        while True:
            try:
                connection, log_time, raw = next(stream)
            except StopIteration:
                break
            except Exception as error:  # as in _open_reader: damage surfaces as many exception kinds
                raise BagError(f'{path} is truncated or corrupt after {count} messages: {error}') from None
            count += 1
            yield BagMessage(connection.topic, connection.msgtype, log_time, bytes(raw))
        if count != expected:
            raise BagError(f'{path} is truncated or corrupt: its index lists {expected} messages, '
                           f'{count} could be read')
    finally:
        reader.close()


@cache
def _typestore() -> object:
    # Jazzy explicitly: rosbags' LATEST is a newer distribution whose type hashes differ.
    return get_typestore(Stores.ROS2_JAZZY)


class BagWriter:
    """Write a rosbag2 directory, or with a .mcap / .db3 path a bare storage file (the single file
    Foxglove and rosbags open directly), that appears at `path` only once it is complete.

    The bag is built inside a hidden temporary sibling directory and renamed into place when the
    `with` block ends without an exception, so a crash or a bad input never leaves a bag behind
    that a reader would take as whole.
    """

    def __init__(self, path: str | Path, storage: str = 'mcap', force: bool = False) -> None:
        """Check everything that can be checked before any work is spent on the content."""
        self.path = Path(path)
        if storage not in STORAGES:
            raise BagError(f'unknown storage {storage!r}; choose one of {", ".join(STORAGES)}')
        if not self.path.name or self.path.name in ('.', '..'):
            raise BagError(f'bag path {str(path)!r} has no name')
        parent = self.path.parent
        if not parent.is_dir():
            raise BagError(f'cannot write {self.path}: directory {parent} does not exist')
        if not os.access(parent, os.W_OK | os.X_OK):
            raise BagError(f'cannot write {self.path}: directory {parent} is not writable')
        if self._exists() and not force:
            raise BagError(f'{self.path} already exists (--force replaces it)')
        self.bare = self.path.suffix in _SUFFIXES
        if self.bare and _SUFFIXES[self.path.suffix] != storage:
            raise BagError(f'{self.path.name} names a {_SUFFIXES[self.path.suffix]} file, but the storage '
                           f'is {storage}')
        self._name = self.path.stem if self.bare else self.path.name
        self.storage = storage
        self.force = force
        self._workdir: Path | None = None
        self._writer: Writer | None = None
        self._connections: dict[str, tuple[str, object]] = {}

    def _exists(self) -> bool:
        return self.path.exists() or self.path.is_symlink()

    def __enter__(self) -> 'BagWriter':
        """Open the temporary bag.

        rosbags names the storage file after its directory, so the bag is built as WORKDIR/NAME
        and that whole directory is renamed into place later.
        """
        self._workdir = Path(tempfile.mkdtemp(prefix=f'.{self.path.name}.partial-', dir=self.path.parent))
        try:
            writer = Writer(self._workdir / self._name, version=9, storage_plugin=_PLUGINS[self.storage])
            if self.storage == 'mcap':
                writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            writer.open()
        except BaseException:
            shutil.rmtree(self._workdir, ignore_errors=True)
            raise
        self._writer = writer
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        """Publish the finished bag, or discard everything written on an exception."""
        writer, workdir = self._writer, self._workdir
        self._writer = self._workdir = None
        try:
            writer.__exit__(exc_type, exc, tb)
            if exc_type is None:
                self._publish(workdir)
        finally:
            shutil.rmtree(workdir, ignore_errors=True)

    def _publish(self, workdir: Path) -> None:
        old = workdir / '.replaced'
        if self._exists():
            if not self.force:
                raise BagError(f'{self.path} appeared while writing; not replacing it without --force')
            os.replace(self.path, old)
        built = workdir / self._name
        try:
            os.replace(built / (self._name + self.path.suffix) if self.bare else built, self.path)
        except OSError:
            if old.exists() or old.is_symlink():
                os.replace(old, self.path)  # the workdir is about to be deleted: keep what was there
            raise

    def write(self, topic: str, message: object, log_time_ns: int) -> None:
        """Serialise an rclpy message with rclpy and record it."""
        self.write_raw(topic, _msgtype_of(message), serialize_message(message), log_time_ns)

    def write_raw(self, topic: str, msgtype: str, raw: bytes, log_time_ns: int) -> None:
        """Record already serialised bytes, e.g. a message copied from an input bag."""
        if self._writer is None:
            raise BagError('BagWriter is not open: use it as `with BagWriter(path) as bag:`')
        if not isinstance(log_time_ns, int) or not 0 <= log_time_ns <= _MAX_STAMP_NS:
            raise BagError(f'log time must be a non-negative integer of nanoseconds, got {log_time_ns!r}')
        if not isinstance(raw, bytes | bytearray | memoryview):
            raise BagError(f'raw message data must be bytes, got {type(raw).__name__}')
        connection = self._connection(topic, msgtype)
        self._writer.write(connection, log_time_ns, raw)

    def _connection(self, topic: str, msgtype: str) -> object:
        if topic in self._connections:
            known, connection = self._connections[topic]
            if known != msgtype:
                raise BagError(f'topic {topic} already carries {known}, cannot also record {msgtype}')
            return connection
        if not isinstance(topic, str) or not topic.startswith('/') or len(topic) < 2:
            raise BagError(f'topic must be an absolute name such as /skeleton/poses, got {topic!r}')
        store = _typestore()
        try:
            msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
            digest = store.hash_rihs01(msgtype)
        except Exception:  # rosbags raises TypesysError or KeyError for a type it does not know
            raise BagError(f'cannot record {msgtype}: not a ROS 2 Jazzy type known to rosbags') from None
        connection = self._writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01=digest)
        self._connections[topic] = (msgtype, connection)
        return connection
