"""MCAP files in the layout ``ros2 bag record -s mcap`` writes in Jazzy (rosbag2 is not on PyPI).

- header profile ``ros2``; chunked (optionally zstd), with summary and indexes;
- one schema per type, name ``pkg/msg/Type``, encoding ``ros2msg``: the type's .msg text, then
  for each nested type (depth-first, each once) a line of 80 ``=``, ``MSG: pkg/Type`` and its
  .msg text;
- channels with ``message_encoding: cdr`` and metadata ``offered_qos_profiles`` (YAML) and
  ``topic_type_hash`` (RIHS01, from ``share/<pkg>/msg/<Type>.json``);
- a metadata record ``rosbag2`` holding ``serialized_metadata`` (bag metadata YAML, version 9),
  written when the bag is finished;
- a metadata record ``swarmlift`` written first, holding the same ``custom_data`` (the merged
  scenario), so that a bag whose recorder was killed still says what it recorded;
- ``metadata.yaml`` next to the MCAP file when it is finished (what ``ros2 bag record`` leaves
  in a bag folder; rosbags and ``ros2 bag info`` read the folder by it).

Log times: a message whose type starts with a ``std_msgs/Header`` (or is a Clock, or a
MarkerArray of stamped markers) is logged at its own stamp, the sim time it was sent for
(``msgtypes.stamp_offset``, ``msgtypes.leading_stamp_ns``); other messages at the recorder's
clock. Players such as Foxglove play by log time.

This module does not import rclpy: it writes and reads bytes; the recorder node feeds it.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.stream_reader import CRCValidationError
from mcap.writer import CompressionType, Writer
from zstandard import ZstdError

from swarmlift.files import ReservedFile, disk_fault, write_atomic
from swarmlift_bags.coverage import COVERAGE_KEY, Coverage
from swarmlift_ros.msgtypes import schema_text, type_hash

MAGIC = b'\x89MCAP0\r\n'
EARLY_METADATA = 'swarmlift'
SCENARIO_KEY = 'swarmlift.scenario'   # custom_data: the merged scenario, YAML
METADATA_FILE = 'metadata.yaml'


class UnfinishedBag(ValueError):
    """A bag that its recorder never finished (killed): no summary, no index."""

    def __init__(self, path) -> None:
        super().__init__(f'{path}: the bag was never finished (was its recorder killed?); make '
                         f'a finished copy with: scripts/recover {path}')


class DamagedBag(ValueError):
    """A bag that ends as a finished one but whose records do not read.

    Two writers on one file, or a disk error: the message says what the mcap reader said, with
    the file's name.
    """

    def __init__(self, path, exc: Exception) -> None:
        super().__init__(f'{path}: a damaged MCAP file, its records do not read ({exc})')


@contextlib.contextmanager
def reading(path: str | pathlib.Path):
    """Turn what reading a damaged file raises into a DamagedBag naming ``path``.

    A context in which what reading a damaged file raises (the mcap reader's errors, bytes
    that are not the text or the layout a record says) becomes a DamagedBag naming ``path``.
    """
    try:
        yield
    except (McapError, CRCValidationError, UnicodeDecodeError, struct.error, EOFError,
            ZstdError) as exc:
        raise DamagedBag(path, exc) from None


def open_reader(f: IO[bytes], decoder_factories=()):
    """Return the mcap reader every tool here uses, checking each chunk's CRC.

    A damaged chunk is then an error (under ``reading``, a DamagedBag), never garbage messages.
    """
    return make_reader(f, validate_crcs=True, decoder_factories=decoder_factories)


class NotABag(ValueError):
    """A file that does not begin as an MCAP file does: nothing in it to read or recover."""

    def __init__(self, path, why: str = 'it does not begin with the MCAP magic') -> None:
        super().__init__(f'{path}: not an MCAP bag ({why})')


def begins_as_mcap(path: str | pathlib.Path) -> bool:
    """Return whether a file begins with the MCAP magic, or with as much of it as was written.

    A recorder killed before its first write leaves an empty file: a bag with nothing in it.
    """
    with open(path, 'rb') as f:
        return MAGIC.startswith(f.read(len(MAGIC)))


def is_finished(path: str | pathlib.Path) -> bool:
    """Whether an MCAP file was finished: it ends with the footer's magic and has a summary."""
    path = pathlib.Path(path)
    try:
        with open(path, 'rb') as f:
            f.seek(0, 2)
            if f.tell() < 2 * len(MAGIC):
                return False
            f.seek(-len(MAGIC), 2)
            if f.read() != MAGIC:
                return False
            f.seek(0)
            return open_reader(f).get_summary() is not None
    except (OSError, McapError, ValueError, EOFError):
        return False


def bag_path(path: str | pathlib.Path) -> pathlib.Path:
    """Return the bag ``path`` names: the file itself, or a folder's bag.

    A folder's bag is the one its metadata.yaml lists, else its run.mcap, as ``ros2 bag``
    takes a bag folder. Raise FileNotFoundError or NotABag naming the problem.
    """
    p = pathlib.Path(path)
    if p.is_dir():
        listed = _bag_files(p / METADATA_FILE) or []
        for cand in [p / name for name in listed] + [p / 'run.mcap']:
            if cand.is_file():
                return cand
        raise FileNotFoundError(f'{p}: a folder with no bag in it (no {METADATA_FILE} naming '
                                'one, no run.mcap); give the .mcap file')
    if p.exists() and not p.is_file():
        raise NotABag(p, 'not a regular file (a FIFO, socket or device)')
    return p


def require_finished(path: str | pathlib.Path) -> None:
    """Raise UnfinishedBag (or FileNotFoundError, NotABag) unless ``path`` is a finished bag."""
    if not is_finished(path):
        if not pathlib.Path(path).is_file():
            raise FileNotFoundError(f'{path}: no such bag')
        if pathlib.Path(path).stat().st_size == 0:
            raise NotABag(path, 'it is empty: its recorder wrote nothing')
        if not begins_as_mcap(path):
            raise NotABag(path)
        raise UnfinishedBag(path)
INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def qos_yaml(profiles: list[dict]) -> str:
    """offered_qos_profiles as rosbag2 (Jazzy) writes it: a YAML list of QoS mappings."""
    out = []
    for p in profiles:
        out.append({
            'history': p.get('history', 'keep_last'), 'depth': int(p.get('depth', 10)),
            'reliability': p.get('reliability', 'reliable'),
            'durability': p.get('durability', 'volatile'),
            'deadline': p.get('deadline', INFINITE), 'lifespan': p.get('lifespan', INFINITE),
            'liveliness': p.get('liveliness', 'automatic'),
            'liveliness_lease_duration': p.get('liveliness_lease_duration', INFINITE),
            'avoid_ros_namespace_conventions': bool(p.get('avoid_ros_namespace_conventions',
                                                          False)),
        })
    return yaml.safe_dump(out, sort_keys=False)


def parse_qos(text: str) -> list[dict]:
    """Return the QoS profiles of a channel's offered_qos_profiles YAML."""
    return yaml.safe_load(text) or []


@dataclass
class TopicInfo:
    """One topic of a bag being written: its channel and its counts."""

    name: str
    type: str
    qos: list[dict]
    channel_id: int
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None


@dataclass
class BagWriter:
    """Write one MCAP file in rosbag2's layout, chunk by chunk.

    ``flush()`` closes the chunk in progress, so a SIGKILL loses at most what came after the
    last flush.
    """

    path: pathlib.Path
    compression: str = 'zstd'  # 'zstd' or 'none'
    custom_data: dict = field(default_factory=dict)
    # the folder's metadata.yaml: True, this bag's (a run's first recorder); False, never (a
    # restarted recorder's: a bag of its own); None, when the folder has none yet or it is this
    # bag's already
    folder_metadata: bool | None = None

    # False: the file must not exist yet (a recorder's: two writers on one file damage it)
    overwrite: bool = True
    # bytes held beside the bag, freed when the disk is full to write the last chunk and the
    # summary (files.ReservedFile); ``fault`` then says so, and the writer is to finish
    reserve: int = 0
    # which topics the sim sends at a fixed period (coverage.periodic_topics): what the bag
    # holds of them, and its holes, go into its metadata (custom_data swarmlift.coverage)
    periodic: Callable[[str], bool] | None = None
    # where the finished bag goes (its metadata names it): written under ``path``, a hidden
    # name beside it, and renamed once finished, so that no half bag ever has this name
    publish_as: pathlib.Path | None = None

    def __post_init__(self) -> None:
        self.path = pathlib.Path(self.path)
        self.final = pathlib.Path(self.publish_as or self.path)
        self.coverage = Coverage(self.periodic)
        self._file = ReservedFile(self.path, self.reserve, exclusive=not self.overwrite)
        comp = CompressionType.ZSTD if self.compression == 'zstd' else CompressionType.NONE
        self._writer = Writer(self._file, chunk_size=1 << 20, compression=comp)
        self._writer.start(profile='ros2', library='swarmlift recorder')
        if self.custom_data:
            self._writer.add_metadata(EARLY_METADATA,
                                      {str(k): str(v) for k, v in self.custom_data.items()})
            self.flush()
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, TopicInfo] = {}
        self._finished = False

    def add_topic(self, name: str, type_name: str, qos: list[dict]) -> TopicInfo:
        """Add a topic (its schema once per type); return its TopicInfo."""
        if name in self.topics:
            return self.topics[name]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg', data=schema_text(type_name).encode())
        cid = self._writer.register_channel(
            topic=name, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata={'offered_qos_profiles': qos_yaml(qos),
                      'topic_type_hash': type_hash(type_name)})
        info = TopicInfo(name, type_name, qos, cid)
        self.topics[name] = info
        return info

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Write one message of a topic at its log and publish times."""
        info = self.topics[topic]
        self._writer.add_message(channel_id=info.channel_id, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns, sequence=info.count)
        info.count += 1
        self.coverage.add(topic, log_time_ns)
        if info.first_ns is None or log_time_ns < info.first_ns:
            info.first_ns = log_time_ns
        if info.last_ns is None or log_time_ns > info.last_ns:
            info.last_ns = log_time_ns

    def flush(self) -> None:
        """Close the chunk in progress: a SIGKILL loses at most what comes after."""
        self._writer.flush()

    @property
    def fault(self) -> str | None:
        """Why the disk refused this bag (its reserve is spent then), or None."""
        return self._file.fault

    def metadata(self) -> dict:
        """Return the rosbag2 metadata (version 9) of what was written so far."""
        firsts = [t.first_ns for t in self.topics.values() if t.first_ns is not None]
        lasts = [t.last_ns for t in self.topics.values() if t.last_ns is not None]
        start = min(firsts) if firsts else 0
        duration = (max(lasts) - start) if lasts else 0
        total = sum(t.count for t in self.topics.values())
        return {'rosbag2_bagfile_information': {
            'version': 9, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': total,
            'topics_with_message_count': [{
                'topic_metadata': {'name': t.name, 'type': t.type,
                                   'serialization_format': 'cdr',
                                   'offered_qos_profiles': qos_yaml(t.qos),
                                   'type_description_hash': type_hash(t.type)},
                'message_count': t.count} for t in self.topics.values()],
            'compression_format': '', 'compression_mode': '',
            'relative_file_paths': [self.final.name],
            'files': [{'path': self.final.name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': total}],
            'custom_data': self._custom_with_coverage(),
            'ros_distro': 'jazzy'}}

    def _custom_with_coverage(self) -> dict[str, str]:
        custom = {str(k): str(v) for k, v in self.custom_data.items()}
        if self.coverage.periodic is not None:
            custom[COVERAGE_KEY] = self.coverage.to_json()
        return custom

    def close_unfinished(self) -> None:
        """Close the file as it is, without its summary (a writer that gives up on it)."""
        self._finished = True
        self._file.close()

    def finish(self) -> None:
        """Finish the bag: the last chunk, the metadata record, summary and indexes."""
        if self._finished:
            return
        self._finished = True
        meta = yaml.safe_dump(self.metadata(), sort_keys=False)
        try:
            self._writer.add_metadata('rosbag2', {'serialized_metadata': meta})
            self._writer.finish()
        finally:
            self._file.close()
        if self.final != self.path:
            os.replace(self.path, self.final)
        # the bag folder's metadata.yaml, as rosbag2 leaves it (the metadata of every bag is
        # inside its file too, so a disk that refuses it loses nothing)
        side = self.final.with_name(METADATA_FILE)
        if self.folder_metadata or self.folder_metadata is None and (
                not side.exists() or _bag_files(side) == [self.final.name]):
            try:
                write_atomic(side, meta)
            except OSError as exc:
                if not disk_fault(exc):
                    raise


def _bag_files(metadata_yaml: pathlib.Path) -> list[str] | None:
    try:
        info = yaml.safe_load(metadata_yaml.read_text())['rosbag2_bagfile_information']
        return list(info['relative_file_paths'])
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return None


def read_metadata(path: str | pathlib.Path) -> dict:
    """Return the rosbag2 metadata of a finished bag (UnfinishedBag for one never finished)."""
    require_finished(path)
    with open(path, 'rb') as f:
        reader = open_reader(f)
        for rec in reader.iter_metadata():
            if rec.name == 'rosbag2':
                return yaml.safe_load(rec.metadata['serialized_metadata'])
    return {}


def custom_data(path: str | pathlib.Path) -> dict:
    """Return the bag's custom_data: its rosbag2 metadata's, else its early record's.

    The early record stands in for a bag recovered from one never finished, or written by an
    older recorder.
    """
    meta = read_metadata(path)
    custom = meta.get('rosbag2_bagfile_information', {}).get('custom_data') or {}
    if custom:
        return dict(custom)
    with open(path, 'rb') as f:
        for rec in open_reader(f).iter_metadata():
            if rec.name == EARLY_METADATA:
                return dict(rec.metadata)
    return {}
