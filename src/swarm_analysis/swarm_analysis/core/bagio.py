"""rosbag2 folders without ROS: write raw CDR bytes, read them back, summarise, repair.

Everything here goes through ``rosbags`` (pure Python) and never imports rclpy or swarm_msgs, so
bags are written by the recorder node, read by analysis code and repaired from the command line
with one module.

- :class:`BagWriter` writes a rosbag2 folder (metadata.yaml version 9, MCAP storage by default,
  sqlite3 optional) from the raw CDR bytes a raw subscription hands over, one connection per
  topic with the publishers' offered QoS profiles (rosbags :class:`Qos` tuples) and the type
  hash. :meth:`BagWriter.flush` makes everything written so far survive a SIGKILL.
- Types: the ``ROS2_JAZZY`` typestore of rosbags has the standard interfaces; any other type
  (``swarm_msgs/msg/Opinion``, ...) is registered from its installed ``.msg`` file, found as
  ``share/<pkg>/msg/<Name>.msg`` under the prefixes of AMENT_PREFIX_PATH, with its dependencies.
- :func:`read_messages` / :func:`read_raw` / :func:`topic_counts` read a bag back;
  :func:`bag_summary` gives what ``ros2 bag info`` prints (from metadata.yaml, as rosbag2 does).
- :func:`reindex` rebuilds metadata.yaml from the storage file, and repairs an MCAP file that was
  cut short (recording killed): complete records are salvaged and rewritten into a valid MCAP.

What survives a recording that is killed, and why (rosbags 0.11.9; see docs/bags.md):
rosbags' MCAP writer keeps the current chunk in memory until it exceeds 1 MiB, writes the schemas
and channels *into* that chunk, and writes the summary and the footer only in ``close()``.
:class:`BagWriter` keeps what rosbags writes in memory (:class:`_McapCommitter`) and, at every
:meth:`BagWriter.flush`, writes the closed chunks *and* a complete summary, footer and
metadata.yaml after them, in one write at the end of the data section (the next flush
overwrites that tail with new chunks and a new tail). After a SIGKILL the file is therefore a
complete MCAP file holding everything up to the last flush, which any MCAP reader opens, and the
folder a complete bag; :func:`reindex` still repairs a file cut by other means. The sqlite3
writer of rosbags commits only on close; ``flush`` commits and writes metadata.yaml.

A recording's own counts (received per topic, and the messages its subscriptions were told they
lost: gaps in the publishers' sequence numbers) go into metadata.yaml's ``custom_data`` under
``RECORDER_STATS_KEY`` (:meth:`BagWriter.set_stats`, :attr:`BagSummary.recorder_stats`).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from io import BytesIO
import json
import mmap
import os
from pathlib import Path
import re
import shutil
import sqlite3
import struct
from typing import Any, NamedTuple

from rosbags.interfaces import (
    Connection,
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import ReaderError, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.rosbag2.storage_mcap import McapReader, McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores
from rosbags.typesys.store import Typestore
import yaml

METADATA_VERSION = 9
STORAGE_IDS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
STORAGE_SUFFIX = {'mcap': '.mcap', 'sqlite3': '.db3'}
# rmw's "infinite" duration, as rclpy reports it (2**63 - 1 ns)
INFINITE_NS = 2**63 - 1
# older rosbag2 metadata wrote infinite durations as this (sec, nsec) pair
_LEGACY_INFINITE = (2147483647, 4294967295)
_NO_TIME = 2**63 - 1  # rosbags' start time of a bag without messages
# custom_data key of metadata.yaml holding a recording's per-topic counts (JSON text)
RECORDER_STATS_KEY = 'swarm_inspect.recorder_stats'


class BagError(Exception):
    """A bag cannot be read or written as asked."""


class MissingMetadataError(BagError, FileNotFoundError):
    """A bag folder has no metadata.yaml (the recording was not closed): reindex it."""


class TypeNotFoundError(BagError, LookupError):
    """No definition of a message type in the typestore nor under the ament prefixes."""


# --------------------------------------------------------------------------------------------
# QoS: rosbags Qos tuples (the enum values are rmw's, as rclpy reports them)
# --------------------------------------------------------------------------------------------

def qos_time(ns: int) -> QosTime:
    """A duration in ns as a rosbags QosTime (infinite stays rmw's infinite)."""
    ns = min(int(ns), INFINITE_NS)
    if ns < 0:
        raise ValueError(f'duration={ns} ns is out of range: must be >= 0')
    sec, nsec = divmod(ns, 10**9)
    return QosTime(sec, nsec)


def qos_time_ns(t: QosTime) -> int:
    """A rosbags QosTime in ns; rmw's infinite and the legacy infinite map to INFINITE_NS."""
    if (t.sec, t.nsec) == _LEGACY_INFINITE:
        return INFINITE_NS
    return min(t.sec * 10**9 + t.nsec, INFINITE_NS)


def qos_from_values(*, history: int, depth: int, reliability: int, durability: int,
                    deadline_ns: int = 0, lifespan_ns: int = 0, liveliness: int = 0,
                    liveliness_lease_duration_ns: int = 0,
                    avoid_ros_namespace_conventions: bool = False) -> Qos:
    """A rosbags Qos from rmw enum values and durations in ns (what rclpy's QoSProfile holds)."""
    return Qos(QosHistory(int(history)), int(depth), QosReliability(int(reliability)),
               QosDurability(int(durability)), qos_time(deadline_ns), qos_time(lifespan_ns),
               QosLiveliness(int(liveliness)), qos_time(liveliness_lease_duration_ns),
               bool(avoid_ros_namespace_conventions))


class QosRequest(NamedTuple):
    """Reliability and durability chosen for one side of a connection, and why not otherwise."""

    reliability: QosReliability
    durability: QosDurability
    warnings: tuple[str, ...] = ()


def subscription_qos(offers: Sequence[Qos], topic: str = '') -> QosRequest:
    """The request a recorder makes so that it matches every offer (rosbag2's rule).

    Reliable only if every publisher is reliable (a reliable request does not match a
    best-effort offer); transient-local only if every publisher is (so latched samples are
    caught without refusing the volatile ones).
    """
    if not offers:
        return QosRequest(QosReliability.RELIABLE, QosDurability.VOLATILE)
    best_effort = [q.reliability == QosReliability.BEST_EFFORT for q in offers]
    latched = [q.durability == QosDurability.TRANSIENT_LOCAL for q in offers]
    warnings = []
    if any(best_effort) and not all(best_effort):
        warnings.append(f'{topic}: some publishers are reliable, some best-effort: '
                        'subscribing best-effort, samples may be lost')
    if any(latched) and not all(latched):
        warnings.append(f'{topic}: some publishers are transient-local, some volatile: '
                        'subscribing volatile, latched samples sent before this may be missed')
    return QosRequest(QosReliability.BEST_EFFORT if any(best_effort) else QosReliability.RELIABLE,
                      QosDurability.TRANSIENT_LOCAL if all(latched) else QosDurability.VOLATILE,
                      tuple(warnings))


def playback_qos(offers: Sequence[Qos], topic: str = '') -> QosRequest:
    """The offer a player makes for a recorded topic (rosbag2's rule).

    The recorded offers if they all agree on reliability and durability; otherwise (and with no
    record at all) reliable + volatile, with a warning.
    """
    pairs = {(q.reliability, q.durability) for q in offers}
    if len(pairs) == 1:
        rel, dur = pairs.pop()
        if rel in (QosReliability.RELIABLE, QosReliability.BEST_EFFORT) and dur in (
                QosDurability.VOLATILE, QosDurability.TRANSIENT_LOCAL):
            return QosRequest(rel, dur)
    warning = (f'{topic}: recorded with different QoS offers: playing reliable + volatile'
               if pairs else '')
    return QosRequest(QosReliability.RELIABLE, QosDurability.VOLATILE,
                      (warning,) if warning else ())


# --------------------------------------------------------------------------------------------
# Types
# --------------------------------------------------------------------------------------------

_MSGTYPE = re.compile(r'^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$')


def normalize_msgtype(msgtype: str) -> str:
    """``pkg/msg/Name`` (``pkg/Name`` is accepted and expanded)."""
    m = _MSGTYPE.match(msgtype)
    if not m:
        raise ValueError(f'message type {msgtype!r} is not valid: use pkg/msg/Name')
    return f'{m.group(1)}/{m.group(2) or "msg"}/{m.group(3)}'


def ament_prefixes() -> list[Path]:
    """The prefixes of AMENT_PREFIX_PATH, first one wins."""
    return [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]


def find_interface_file(msgtype: str, prefixes: Sequence[Path] | None = None) -> Path | None:
    """The installed ``share/<pkg>/<kind>/<Name>.msg`` (or ``.idl``) of a type, or None."""
    pkg, kind, name = normalize_msgtype(msgtype).split('/')
    for prefix in ament_prefixes() if prefixes is None else prefixes:
        for suffix in ('.msg', '.idl'):
            path = Path(prefix) / 'share' / pkg / kind / f'{name}{suffix}'
            if path.is_file():
                return path
    return None


def _nested_types(desc: Any) -> Iterator[str]:
    kind, rest = desc
    if kind == Nodetype.NAME:
        yield rest
    elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        yield from _nested_types(rest[0])


def register_types(typestore: Typestore, msgtypes: Iterable[str],
                   prefixes: Sequence[Path] | None = None) -> list[str]:
    """Register every type of ``msgtypes`` missing from ``typestore``, with its dependencies.

    Definitions come from the installed ``.msg`` (or ``.idl``) files under ``prefixes``
    (default: AMENT_PREFIX_PATH). Returns the names added. Raises TypeNotFoundError.
    """
    new: dict[str, Any] = {}
    pending = [normalize_msgtype(t) for t in msgtypes]
    while pending:
        name = pending.pop()
        if name in typestore.fielddefs or name in new:
            continue
        path = find_interface_file(name, prefixes)
        if path is None:
            where = [str(p) for p in (ament_prefixes() if prefixes is None else prefixes)]
            pkg, kind, base = name.split('/')
            raise TypeNotFoundError(f'no definition of {name}: share/{pkg}/{kind}/{base}.msg is '
                                    f'not under any prefix of {where} (AMENT_PREFIX_PATH)')
        text = path.read_text()
        typs = get_types_from_msg(text, name) if path.suffix == '.msg' else \
            get_types_from_idl(text)
        new.update(typs)
        for _consts, fields in typs.values():
            for _fname, desc in fields:
                pending.extend(_nested_types(desc))
    if new:
        typestore.register(new)
    return sorted(new)


def make_typestore(msgtypes: Iterable[str] = (),
                   prefixes: Sequence[Path] | None = None) -> Typestore:
    """A fresh ROS2_JAZZY typestore with ``msgtypes`` (and dependencies) registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    register_types(store, msgtypes, prefixes)
    return store


def _store_from_definition(msgtype: str, fmt: str, text: str) -> Typestore:
    """A typestore holding the type(s) of one embedded message definition (bag schema)."""
    store = get_typestore(Stores.EMPTY)
    if fmt == 'ros2idl':
        sep = '=' * 80 + '\n'
        typs: dict[str, Any] = {}
        parts = text.split(sep)[1:] if text.startswith(f'{sep}IDL: ') else [f'x\n{text}']
        for part in parts:
            typs.update(get_types_from_idl(part.split('\n', 1)[1]))
    else:
        typs = get_types_from_msg(text, msgtype)
    store.register(typs)
    return store


def definition_hash(msgtype: str, fmt: str, text: str) -> str:
    """The RIHS01 hash of a type from its embedded definition text ('' if it cannot be)."""
    try:
        return _store_from_definition(msgtype, fmt, text).hash_rihs01(msgtype)
    except Exception:  # noqa: BLE001 - a definition we cannot parse has no hash
        return ''


# --------------------------------------------------------------------------------------------
# Options of a recording (shared by the recorder node and `ros2 bag record`)
# --------------------------------------------------------------------------------------------

def normalize_topic(name: str) -> str:
    """An absolute topic name (relative names are taken in the root namespace)."""
    name = name.strip()
    if not name or name == '/':
        raise ValueError(f'topic name {name!r} is not valid')
    return name if name.startswith('/') else '/' + name


def is_hidden(topic: str) -> bool:
    """Hidden topic: a name component starts with an underscore (ROS 2 convention)."""
    return any(part.startswith('_') for part in topic.split('/'))


def default_bag_name(now: datetime) -> str:
    """rosbag2's default output folder name for a recording started at ``now``."""
    return now.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


@dataclass(frozen=True)
class RecordOptions:
    """What to record and how; the recorder node's parameters have the same names.

    topics: topics to record; empty (with regex empty) means every topic.
    all: record every topic (``ros2 bag record -a``), whatever ``topics`` says.
    regex: also record topics matching this regular expression (re.search).
    exclude_regex, exclude_topics: never record these (applies to ``all`` too).
    include_hidden: also record hidden topics when recording everything.
    storage: 'mcap' (default) or 'sqlite3'.
    discovery_period_s: how often the graph is polled for new topics, s.
    flush_period_s: how often the data is made durable (a SIGKILL loses at most this), s.
    """

    output: str
    topics: tuple[str, ...] = ()
    all: bool = False
    regex: str = ''
    exclude_regex: str = ''
    exclude_topics: tuple[str, ...] = ()
    include_hidden: bool = False
    storage: str = 'mcap'
    discovery_period_s: float = 0.1
    flush_period_s: float = 1.0

    def __post_init__(self):
        if not self.output:
            raise ValueError("output='' is not allowed: name the bag folder")
        object.__setattr__(self, 'topics', tuple(normalize_topic(t) for t in self.topics))
        object.__setattr__(self, 'exclude_topics',
                           tuple(normalize_topic(t) for t in self.exclude_topics))
        if self.storage not in STORAGE_IDS:
            raise ValueError(f'storage={self.storage!r} is not allowed: use one of '
                             f'{sorted(STORAGE_IDS)}')
        if not 0.01 <= self.discovery_period_s <= 60.0:
            raise ValueError(f'discovery_period_s={self.discovery_period_s} is out of range: '
                             'must be in [0.01, 60]')
        if not 0.01 <= self.flush_period_s <= 3600.0:
            raise ValueError(f'flush_period_s={self.flush_period_s} is out of range: '
                             'must be in [0.01, 3600]')
        for name in ('regex', 'exclude_regex'):
            try:
                re.compile(getattr(self, name))
            except re.error as exc:
                raise ValueError(f'{name}={getattr(self, name)!r} is not a valid regular '
                                 f'expression: {exc}') from None

    @property
    def everything(self) -> bool:
        """Record every (non-excluded, non-hidden) topic."""
        return self.all or (not self.topics and not self.regex)

    def wants(self, topic: str) -> bool:
        """Whether ``topic`` is to be recorded."""
        if topic in self.exclude_topics:
            return False
        if self.exclude_regex and re.search(self.exclude_regex, topic):
            return False
        if not self.all and topic in self.topics:
            return True  # asked for by name, hidden or not
        if not self.everything and not (self.regex and re.search(self.regex, topic)):
            return False
        return self.include_hidden or not is_hidden(topic)


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------

class _Pending(BytesIO):
    """An in-memory stand-in for the MCAP file from ``base`` on: tell() is the file offset."""

    def __init__(self, base: int):
        super().__init__()
        self.base = base

    def tell(self) -> int:
        return self.base + super().tell()

    def close(self) -> None:  # rosbags closes its file at the end of the summary
        pass


class _McapCommitter:
    """Keep a rosbags McapWriter's file a complete MCAP file after every commit.

    Everything rosbags writes after the header (chunks, message indexes) goes to a
    :class:`_Pending` buffer. :meth:`commit` closes the pending chunk into it, lets rosbags
    write its summary section and footer into a second buffer (rosbags' own ``close`` code,
    which changes no state once the chunk is closed), and writes both at the end of the data
    section in one write, cutting the file there: the file on disk is always the data of the
    last commit followed by a valid summary and footer. The next commit starts where that data
    ended, overwriting the old summary.
    """

    def __init__(self, storage: McapWriter):
        self.storage = storage
        self.file = storage.bio
        self.data_end = self.file.tell()
        storage.bio = _Pending(self.data_end)
        self._close = storage.close
        storage.close = self._final_close  # what rosbags' Writer.close() calls

    def commit(self, version: int, metadata: str) -> None:
        st = self.storage
        pending = st.bio
        if st.chunk.bio.tell():
            st.close_chunk()
        end = pending.tell()
        tail = _Pending(end)
        st.bio = tail
        try:
            McapWriter.close(st, version, metadata)
        finally:
            st.bio = _Pending(end)
        self.file.seek(self.data_end)
        self.file.write(pending.getvalue() + tail.getvalue())
        self.file.truncate()
        self.file.flush()
        self.data_end = end

    def _final_close(self, version: int, metadata: str) -> None:
        self.commit(version, metadata)
        self.file.close()


class BagWriter:
    """Write a rosbag2 folder from raw CDR bytes, one connection per topic.

    Use as a context manager or call open()/close(). ``close`` (also on an exception in the
    ``with`` body: recorded data is never thrown away) writes the MCAP summary and
    metadata.yaml; ``flush`` does the same for what was written so far (module docstring).
    """

    def __init__(self, path: str | os.PathLike, *, storage: str = 'mcap',
                 typestore: Typestore | None = None, prefixes: Sequence[Path] | None = None,
                 fsync: bool = False):
        if storage not in STORAGE_IDS:
            raise ValueError(f'storage={storage!r} is not allowed: use one of '
                             f'{sorted(STORAGE_IDS)}')
        self.path = Path(path)
        self.storage = storage
        self._prefixes = prefixes
        self._typestore = typestore if typestore is not None else make_typestore()
        self._fsync = fsync
        if self.path.exists():
            raise FileExistsError(f"Output folder '{self.path}' already exists.")
        self._writer = Writer(self.path, version=METADATA_VERSION,
                              storage_plugin=STORAGE_IDS[storage])
        self._conns: dict[str, Connection] = {}
        self._counts: dict[str, int] = {}
        self._committer: _McapCommitter | None = None
        self._t_min = _NO_TIME
        self._t_max = 0
        self._state = 'new'

    def open(self) -> BagWriter:
        """Create the folder and the storage file."""
        if self._state != 'new':
            raise BagError(f'{self.path} is already {self._state}')
        try:
            self._writer.open()
        except WriterError as exc:
            raise FileExistsError(str(exc)) from None
        if isinstance(self._writer.storage, McapWriter):
            self._committer = _McapCommitter(self._writer.storage)
        self._state = 'open'
        return self

    def add_topic(self, topic: str, msgtype: str, *, offered_qos: Sequence[Qos] = (),
                  type_hash: str | None = None) -> str:
        """Add a connection; returns the RIHS01 hash computed from the definition here.

        ``type_hash`` (the publisher's, as rclpy reports it) is what the bag records when given
        (as rosbag2 does); the caller compares it with the returned one.
        """
        self._check_open()
        if topic in self._conns:
            raise BagError(f'topic {topic} is already in {self.path}')
        msgtype = normalize_msgtype(msgtype)
        register_types(self._typestore, [msgtype], self._prefixes)
        msgdef, _ = self._typestore.generate_msgdef(msgtype, ros_version=2)
        computed = self._typestore.hash_rihs01(msgtype)
        self._conns[topic] = self._writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=type_hash or computed,
            offered_qos_profiles=list(offered_qos))
        self._counts[topic] = 0
        return computed

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Write one serialised message of ``topic`` (added before) at ``timestamp_ns``."""
        self._check_open()
        try:
            conn = self._conns[topic]
        except KeyError:
            raise BagError(f'topic {topic} was not added to {self.path}') from None
        ts = int(timestamp_ns)
        self._writer.write(conn, ts, data)
        self._counts[topic] += 1
        self._t_min = min(self._t_min, ts)
        self._t_max = max(self._t_max, ts)

    def set_stats(self, stats: dict) -> None:
        """The recording's own counts, kept in metadata.yaml's custom_data (JSON text)."""
        self._writer.set_custom_data(RECORDER_STATS_KEY, json.dumps(stats, sort_keys=True))

    def flush(self) -> None:
        """Make everything written so far durable, and readable, if the process is killed.

        MCAP: the pending chunk, a summary and a footer are written (the file is a complete
        MCAP file), and metadata.yaml; the file is fsync'ed if asked. sqlite3: the transaction
        is committed and metadata.yaml written.
        """
        if self._state != 'open':
            return
        storage = self._writer.storage
        if self._committer is not None:
            self._committer.commit(METADATA_VERSION, '')
            if self._fsync:
                os.fsync(self._committer.file.fileno())
        elif isinstance(storage, Sqlite3Writer):
            storage.conn.commit()
        self._write_metadata()

    def _write_metadata(self) -> None:
        topics = [TopicSummary(topic, conn.msgtype, self._counts[topic],
                               conn.ext.serialization_format,
                               tuple(conn.ext.offered_qos_profiles), conn.digest)
                  for topic, conn in self._conns.items()]
        count = sum(self._counts.values())
        write_metadata(self.path, storage_id=self.storage,
                       files=[self._writer.storage.path.name], topics=topics,
                       start_ns=self._t_min if count else _NO_TIME,
                       duration_ns=self._t_max - self._t_min if count else 0,
                       custom_data=self._writer.custom_data or None)

    def close(self) -> None:
        """Write the summary and metadata.yaml; idempotent."""
        if self._state == 'open':
            self._state = 'closed'
            self._writer.close()
            if self._fsync:
                for f in self.path.iterdir():
                    with open(f, 'rb') as fh:
                        os.fsync(fh.fileno())
        elif self._state == 'new':
            self._state = 'closed'

    @property
    def counts(self) -> dict[str, int]:
        """Messages written, per topic."""
        return dict(self._counts)

    @property
    def topics(self) -> list[str]:
        """The topics added, in order."""
        return list(self._conns)

    def _check_open(self):
        if self._state != 'open':
            raise BagError(f'{self.path} is not open for writing (state: {self._state})')

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, *exc) -> bool:
        self.close()
        return False


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------

class Record(NamedTuple):
    """One message read back from a bag, deserialised (a rosbags message object)."""

    topic: str
    msgtype: str
    timestamp_ns: int
    message: Any


class RawRecord(NamedTuple):
    """One message read back from a bag, as the CDR bytes that were recorded."""

    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes


def _require_metadata(bag: Path) -> None:
    if not bag.is_dir():
        raise FileNotFoundError(f'{bag} is not a bag folder')
    if not (bag / 'metadata.yaml').is_file():
        raise MissingMetadataError(
            f"{bag} has no metadata.yaml: the recording was not closed (killed?). Run "
            f"'ros2 bag reindex {bag}' (swarm_analysis.core.bagio.reindex) to rebuild it.")


def _damaged(bag: Path, exc: Exception) -> BagError:
    return BagError(f'{bag}: the storage file is cut or damaged ({type(exc).__name__}: {exc}); '
                    f"'ros2 bag reindex {bag}' salvages every complete record")


def _check_counts(bag: Path, seen: dict[str, int]) -> None:
    """Every topic holds the messages metadata.yaml says it does (BagError naming the first)."""
    for t in bag_summary(bag).topics:
        if seen.get(t.name, 0) != t.count:
            raise BagError(f'{bag}: metadata.yaml says {t.name} has {t.count} messages, the '
                           f'storage file holds {seen.get(t.name, 0)}: the bag is inconsistent '
                           f"('ros2 bag reindex {bag}' rebuilds metadata.yaml from the storage)")


def _iterate(bag: Path, topics: Iterable[str] | None, deserialize: bool) -> Iterator:
    """(connection, timestamp, data or message) of a bag, whole-bag checks included.

    Errors of the storage reader become BagError naming the bag; read whole (``topics`` None),
    the per-topic counts must equal metadata.yaml's.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    _require_metadata(bag)
    wanted = None if topics is None else set(topics)
    seen: dict[str, int] = {}
    try:
        with AnyReader([bag]) as reader:
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if conns:
                for conn, ts, data in reader.messages(connections=conns):
                    seen[conn.topic] = seen.get(conn.topic, 0) + 1
                    yield conn, ts, (reader.deserialize(data, conn.msgtype) if deserialize
                                     else bytes(data))
    except (AnyReaderError, ReaderError, struct.error, EOFError, IndexError) as exc:
        raise _damaged(bag, exc) from None
    if wanted is None:
        _check_counts(bag, seen)


def read_raw(bag: str | os.PathLike, topics: Iterable[str] | None = None) -> Iterator[RawRecord]:
    """The recorded bytes of a bag in time order, optionally only of ``topics``."""
    for conn, ts, data in _iterate(Path(bag), topics, deserialize=False):
        yield RawRecord(conn.topic, conn.msgtype, ts, data)


def read_messages(bag: str | os.PathLike,
                  topics: Iterable[str] | None = None) -> Iterator[Record]:
    """The messages of a bag in time order, deserialised with the definitions in the bag.

    A cut or damaged storage file, or (reading every topic) counts that differ from
    metadata.yaml's, is a BagError naming the bag and the topic.
    """
    for conn, ts, msg in _iterate(Path(bag), topics, deserialize=True):
        yield Record(conn.topic, conn.msgtype, ts, msg)


def topic_counts(bag: str | os.PathLike) -> dict[str, int]:
    """Messages per topic, counted by reading the storage (every recorded topic, even at 0)."""
    from rosbags.rosbag2 import Reader

    bag = Path(bag)
    _require_metadata(bag)
    counts: dict[str, int] = {}
    try:
        with Reader(bag) as reader:
            for conn in reader.connections:
                counts.setdefault(conn.topic, 0)
            for conn, _ts, _data in reader.messages():
                counts[conn.topic] += 1
    except (ReaderError, struct.error, EOFError, IndexError) as exc:
        raise _damaged(bag, exc) from None
    return counts


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag, as metadata.yaml records it."""

    name: str
    msgtype: str
    count: int
    serialization_format: str = 'cdr'
    offered_qos: tuple[Qos, ...] = ()
    type_hash: str = ''


@dataclass(frozen=True)
class BagSummary:
    """What ``ros2 bag info`` prints about a bag (from metadata.yaml, as rosbag2 does)."""

    path: Path
    version: int
    storage_id: str
    files: tuple[str, ...]
    size_bytes: int
    ros_distro: str
    start_ns: int
    duration_ns: int
    message_count: int
    topics: tuple[TopicSummary, ...] = field(default_factory=tuple)
    recorder_stats: dict = field(default_factory=dict)

    @property
    def end_ns(self) -> int:
        """Time of the last message, ns."""
        return self.start_ns + self.duration_ns


def directory_size(path: str | os.PathLike) -> int:
    """Total size of the regular files in a folder (rosbag2's 'Bag size'), bytes."""
    return sum(p.stat().st_size for p in Path(path).iterdir() if p.is_file())


def bag_summary(bag: str | os.PathLike) -> BagSummary:
    """The summary of a bag folder from its metadata.yaml."""
    bag = Path(bag)
    _require_metadata(bag)
    try:
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        topics = tuple(
            TopicSummary(
                name=t['topic_metadata']['name'], msgtype=t['topic_metadata']['type'],
                count=int(t['message_count']),
                serialization_format=t['topic_metadata'].get('serialization_format', 'cdr'),
                offered_qos=tuple(parse_qos(t['topic_metadata'].get('offered_qos_profiles',
                                                                    []))),
                type_hash=t['topic_metadata'].get('type_description_hash', ''))
            for t in info.get('topics_with_message_count') or [])
        count = int(info['message_count'])
        start = int(info['starting_time']['nanoseconds_since_epoch'])
        return BagSummary(
            path=bag, version=int(info['version']), storage_id=info['storage_identifier'],
            files=tuple(Path(p).name for p in info.get('relative_file_paths') or []),
            size_bytes=directory_size(bag), ros_distro=info.get('ros_distro') or '',
            start_ns=0 if start >= _NO_TIME else start,
            duration_ns=int(info['duration']['nanoseconds']), message_count=count,
            topics=topics, recorder_stats=json.loads(
                (info.get('custom_data') or {}).get(RECORDER_STATS_KEY) or '{}'))
    except (KeyError, TypeError, ValueError, AttributeError, yaml.YAMLError,
            ReaderError) as exc:
        raise BagError(f'{bag}/metadata.yaml is not valid rosbag2 metadata: {exc}') from None


# --------------------------------------------------------------------------------------------
# metadata.yaml and repair
# --------------------------------------------------------------------------------------------

def write_metadata(bag: Path, *, storage_id: str, files: Sequence[str],
                   topics: Sequence[TopicSummary], start_ns: int, duration_ns: int,
                   ros_distro: str = 'rosbags', custom_data: dict | None = None) -> Path:
    """Write ``bag/metadata.yaml`` (version 9, the layout rosbags' writer uses), atomically."""
    count = sum(t.count for t in topics)
    start = {'nanoseconds_since_epoch': int(start_ns)}
    duration = {'nanoseconds': int(duration_ns)}
    info = {
        'version': METADATA_VERSION,
        'storage_identifier': storage_id,
        'relative_file_paths': list(files),
        'duration': duration,
        'starting_time': start,
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t.name, 'type': t.msgtype,
                'serialization_format': t.serialization_format,
                'offered_qos_profiles': dump_qos_v9(list(t.offered_qos)),
                'type_description_hash': t.type_hash},
             'message_count': t.count}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': f, 'starting_time': start, 'duration': duration,
                   'message_count': count} for f in files],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ros_distro,
    }
    path = bag / 'metadata.yaml'
    tmp = bag / 'metadata.yaml.tmp'
    tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info},
                                  default_flow_style=False, sort_keys=False))
    tmp.replace(path)
    return path


class McapSchema(NamedTuple):
    """A schema record of an MCAP file."""

    id: int
    name: str
    encoding: str
    data: str


class McapChannel(NamedTuple):
    """A channel record of an MCAP file."""

    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str]


class McapMessage(NamedTuple):
    """A message record of an MCAP file."""

    channel_id: int
    log_time: int
    data: bytes


class _Truncated(Exception):
    pass


_MAGIC = b'\x89MCAP0\r\n'
_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_MSG_HEAD = struct.Struct('<HIQQ')
_CHUNK_HEAD = struct.Struct('<QQQI')
_U16X2 = struct.Struct('<HH')


def _unpack(st: struct.Struct, buf, pos: int, end: int):
    if pos + st.size > end:
        raise _Truncated
    return st.unpack_from(buf, pos)


def _string(buf, pos: int, end: int) -> tuple[str, int]:
    (n,) = _unpack(_U32, buf, pos, end)
    pos += 4
    if pos + n > end:
        raise _Truncated
    return bytes(buf[pos:pos + n]).decode('utf-8', 'replace'), pos + n


def _decompress(data: bytes, compression: str) -> bytes:
    if compression == 'zstd':
        try:
            from compression import zstd  # Python >= 3.14
        except ImportError:
            from backports import zstd
        return zstd.decompress(data)
    if compression == 'lz4':
        from lz4.frame import decompress
        return decompress(data)
    raise BagError(f'MCAP chunk compression {compression!r} is not supported')


def _parse_record(buf, op: int, body: int, end: int):
    """The schema, channel or message record at ``buf[body:end]`` (None for other records)."""
    if op == 0x03:
        (sid,) = _unpack(_U16, buf, body, end)
        name, p = _string(buf, body + 2, end)
        encoding, p = _string(buf, p, end)
        (n,) = _unpack(_U32, buf, p, end)
        if p + 4 + n > end:
            raise _Truncated
        return McapSchema(sid, name, encoding,
                          bytes(buf[p + 4:p + 4 + n]).decode('utf-8', 'replace'))
    if op == 0x04:
        cid, sid = _unpack(_U16X2, buf, body, end)
        topic, p = _string(buf, body + 4, end)
        encoding, p = _string(buf, p, end)
        (n,) = _unpack(_U32, buf, p, end)
        p += 4
        mend = p + n
        if mend > end:
            raise _Truncated
        meta = {}
        while p < mend:
            key, p = _string(buf, p, mend)
            meta[key], p = _string(buf, p, mend)
        return McapChannel(cid, sid, topic, encoding, meta)
    if op == 0x05:
        cid, _seq, log_time, _pub = _unpack(_MSG_HEAD, buf, body, end)
        return McapMessage(cid, log_time, bytes(buf[body + _MSG_HEAD.size:end]))
    return None


class McapScan:
    """A tolerant pass over an MCAP file: every complete record, up to where it was cut.

    Iterate to get McapSchema / McapChannel / McapMessage in file order (records inside chunks
    included, and the complete records at the start of an uncompressed chunk that was cut);
    afterwards ``complete`` says whether the data section ended properly (DataEnd or Footer
    seen) and ``salvaged_bytes`` up to where the file was understood.
    """

    def __init__(self, buf):
        if bytes(buf[:8]) != _MAGIC:
            raise BagError('not an MCAP file (bad magic)')
        self._buf = buf
        self.size = len(buf)
        self.complete = False
        self.salvaged_bytes = 8

    def __iter__(self):
        buf, size, pos = self._buf, self.size, 8
        while pos + 9 <= size:
            op = buf[pos]
            (length,) = _U64.unpack_from(buf, pos + 1)
            body, end = pos + 9, pos + 9 + length
            if op in (0x0F, 0x02):  # DataEnd, Footer: the rest is the summary
                self.complete = True
                self.salvaged_bytes = min(end, size)
                return
            if end > size:  # cut inside this record
                if op == 0x06:
                    yield from self._chunk(body, size, cut=True)
                return
            try:
                if op == 0x06:
                    yield from self._chunk(body, end, cut=False)
                elif (rec := _parse_record(buf, op, body, end)) is not None:
                    yield rec
            except _Truncated:
                return  # a malformed record: stop here
            pos = end
            self.salvaged_bytes = pos

    def _chunk(self, body: int, end: int, *, cut: bool):
        buf = self._buf
        try:
            _t0, _t1, usize, _crc = _unpack(_CHUNK_HEAD, buf, body, end)
            compression, p = _string(buf, body + _CHUNK_HEAD.size, end)
            (rlen,) = _unpack(_U64, buf, p, end)
        except _Truncated:
            return
        p += 8
        if compression:
            if cut or p + rlen > end:
                return  # a cut compressed chunk cannot be decoded
            inner, ipos, iend = _decompress(bytes(buf[p:p + rlen]), compression), 0, usize
        else:
            inner, ipos, iend = buf, p, min(p + rlen, end)
        while ipos + 9 <= iend:
            op = inner[ipos]
            (length,) = _U64.unpack_from(inner, ipos + 1)
            rend = ipos + 9 + length
            if rend > iend:
                return
            try:
                rec = _parse_record(inner, op, ipos + 9, rend)
            except _Truncated:
                return
            if rec is not None:
                yield rec
            ipos = rend
            if not compression:
                self.salvaged_bytes = ipos


@dataclass(frozen=True)
class ReindexReport:
    """What :func:`reindex` did."""

    path: Path
    storage_id: str
    rewritten: bool
    message_count: int
    topics: dict[str, int]
    dropped_bytes: int = 0
    backup: Path | None = None

    def describe(self) -> str:
        """One human-readable paragraph."""
        lines = [f'{self.path}: metadata.yaml rebuilt from the {self.storage_id} storage: '
                 f'{self.message_count} messages on {len(self.topics)} topics']
        if self.rewritten:
            lines.append(f'the storage file was cut short (recording killed): every complete '
                         f'record was salvaged and rewritten; {self.dropped_bytes} trailing '
                         f'bytes could not be decoded')
        if self.backup is not None:
            lines.append(f'original kept as {self.backup}')
        for topic, n in sorted(self.topics.items()):
            lines.append(f'  {topic}: {n}')
        return '\n'.join(lines)


def storage_files(bag: Path) -> tuple[str, list[Path]]:
    """The storage id of a bag folder and its storage file (BagError if not exactly one)."""
    if not bag.is_dir():
        raise FileNotFoundError(f'{bag} is not a bag folder')
    mcaps = sorted(bag.glob('*.mcap'))
    dbs = sorted(bag.glob('*.db3'))
    if mcaps and dbs:
        raise BagError(f'{bag} holds both .mcap and .db3 files: cannot tell the storage')
    if not mcaps and not dbs:
        raise BagError(f'{bag} holds no .mcap or .db3 storage file')
    files = mcaps or dbs
    if len(files) > 1:
        raise BagError(f'{bag} holds {len(files)} storage files: split bags are not supported')
    return ('mcap' if mcaps else 'sqlite3'), files


def reindex(bag: str | os.PathLike, *, keep_original: bool = True) -> ReindexReport:
    """Rebuild ``bag/metadata.yaml`` from its storage file, repairing a cut MCAP file.

    An intact storage file is only read. An MCAP file without its summary and footer (the
    recorder was killed) is scanned record by record; everything complete is rewritten into a
    valid MCAP file of the same name (the original is kept as ``<name>.orig`` unless
    ``keep_original`` is False). An sqlite3 file is opened normally first, so a hot journal left
    by a killed writer is rolled back (uncommitted rows are gone, committed ones stay).
    """
    bag = Path(bag)
    if not bag.is_dir():
        raise FileNotFoundError(f'{bag} is not a bag folder')
    storage_id, files = storage_files(bag)
    if storage_id == 'sqlite3':
        return _reindex_sqlite(bag, files[0])
    path = files[0]
    try:
        reader = McapReader(path)
        reader.open()
    except (ReaderError, OSError, struct.error, IndexError, ValueError):
        return _repair_mcap(bag, path, keep_original)
    try:
        stats = reader.statistics
        topics = []
        for conn in reader.connections:
            fmt = 'ros2idl' if conn.msgdef.format.name == 'IDL' else 'ros2msg'
            topics.append(TopicSummary(
                conn.topic, conn.msgtype, conn.msgcount, conn.ext.serialization_format,
                tuple(conn.ext.offered_qos_profiles),
                definition_hash(conn.msgtype, fmt, conn.msgdef.data)))
        count = stats.message_count if stats else 0
        start = stats.start_time if count else _NO_TIME
        duration = stats.end_time - stats.start_time if count else 0
    finally:
        reader.close()
    write_metadata(bag, storage_id='mcap', files=[path.name], topics=topics, start_ns=start,
                   duration_ns=duration)
    return ReindexReport(bag, 'mcap', False, sum(t.count for t in topics),
                         {t.name: t.count for t in topics})


def _repair_mcap(bag: Path, path: Path, keep_original: bool) -> ReindexReport:
    if path.stat().st_size < len(_MAGIC):
        raise BagError(f'{path} is empty: nothing reached the disk (a recording killed before '
                       'its first flush)')
    stem = path.name[:-len('.mcap')]
    work = bag / f'.reindex-{stem}'
    if work.exists():
        shutil.rmtree(work)
    work.mkdir()
    try:
        counts, dropped = _rewrite_mcap(path, work / stem)
        backup = None
        if keep_original:
            backup = path.with_name(path.name + '.orig')
            n = 1
            while backup.exists():
                backup = path.with_name(f'{path.name}.orig{n}')
                n += 1
            os.replace(path, backup)
        os.replace(work / stem / f'{stem}.mcap', path)
        os.replace(work / stem / 'metadata.yaml', bag / 'metadata.yaml')
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return ReindexReport(bag, 'mcap', True, sum(counts.values()), counts, dropped, backup)


def _rewrite_mcap(path: Path, target: Path) -> tuple[dict[str, int], int]:
    """Copy every complete record of the MCAP file ``path`` into a new bag folder ``target``."""
    counts: dict[str, int] = {}
    with open(path, 'rb') as fh:
        buf = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            scan = McapScan(buf)
            writer = Writer(target, version=METADATA_VERSION, storage_plugin=StoragePlugin.MCAP)
            writer.open()
            try:
                schemas: dict[int, McapSchema] = {}
                conns: dict[int, Connection] = {}
                for rec in scan:
                    if isinstance(rec, McapSchema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, McapChannel):
                        schema = schemas.get(rec.schema_id)
                        if schema is None or rec.id in conns:
                            continue
                        digest = definition_hash(schema.name, schema.encoding, schema.data)
                        conns[rec.id] = writer.add_connection(
                            rec.topic, schema.name, msgdef=schema.data,
                            rihs01=digest or 'RIHS01_unknown',
                            serialization_format=rec.encoding,
                            offered_qos_profiles=parse_qos(
                                rec.metadata.get('offered_qos_profiles', '')))
                        counts.setdefault(rec.topic, 0)
                    elif rec.channel_id in conns:
                        conn = conns[rec.channel_id]
                        writer.write(conn, rec.log_time, rec.data)
                        counts[conn.topic] += 1
            finally:
                writer.close()
            return counts, scan.size - scan.salvaged_bytes
        finally:
            buf.close()


def _reindex_sqlite(bag: Path, path: Path) -> ReindexReport:
    con = sqlite3.connect(str(path))  # a normal open rolls a hot journal back
    try:
        topics_rows = con.execute(
            'SELECT id, name, type, serialization_format, offered_qos_profiles, '
            'type_description_hash FROM topics ORDER BY id').fetchall()
        stats = {tid: (n, t0, t1) for tid, n, t0, t1 in con.execute(
            'SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages '
            'GROUP BY topic_id')}
    except sqlite3.DatabaseError as exc:
        raise BagError(f'{path} is not a readable rosbag2 sqlite3 file: {exc}') from None
    finally:
        con.close()
    journal = path.with_name(path.name + '-journal')
    if journal.is_file():
        with open(journal, 'rb') as fh:
            stale = fh.read(8) in (b'', bytes(8))
        if stale:  # rolled back (or never used): no longer a hot journal
            journal.unlink()
    topics = [TopicSummary(name, msgtype, stats.get(tid, (0,))[0], fmt or 'cdr',
                           tuple(parse_qos(qos or '')), digest or '')
              for tid, name, msgtype, fmt, qos, digest in topics_rows]
    times = [s[1:] for s in stats.values() if s[0]]
    start = min(t[0] for t in times) if times else _NO_TIME
    duration = max(t[1] for t in times) - start if times else 0
    write_metadata(bag, storage_id='sqlite3', files=[path.name], topics=topics, start_ns=start,
                   duration_ns=duration)
    return ReindexReport(bag, 'sqlite3', False, sum(t.count for t in topics),
                         {t.name: t.count for t in topics})
