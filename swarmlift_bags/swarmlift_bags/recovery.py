"""Recover a bag that was never finished, or is damaged: a finished copy of what it still holds.

A recorder killed mid-run (SIGKILL, a lost machine) leaves an MCAP file with no summary and a
truncated last chunk; a disk error or a stray writer leaves bytes that are not what was
written. The file is walked record by record. Every message the copy gets comes from a chunk
whose bytes pass the chunk's CRC and parse to its end: a chunk that fails either is skipped as
a whole, never decoded, and the walk finds the next chunk that passes them, so every intact
chunk before and after the damage is kept. What was skipped (bytes, sim time span, messages
where the file's indexes say) is returned, and said by ``scripts/recover``, whose exit code
says whether the copy is complete. The copy is written under the scenario the bag's early
``swarmlift`` record names (``swarmlift_bags.bag``), and measures its own coverage.

The recorder writes every message inside a chunk; a message record outside one has no CRC to
check it by and is not taken.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import mmap
import os
import pathlib
import struct
import sys
import zlib
from dataclasses import dataclass, field

from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from swarmlift.exitcodes import ExitCode
from swarmlift.files import disk_fault, fault_message
from swarmlift_bags.bag import (
    EARLY_METADATA,
    MAGIC,
    SCENARIO_KEY,
    BagWriter,
    NotABag,
    bag_path,
    parse_qos,
)
from swarmlift_bags.coverage import periodic_topics

CHUNK, MESSAGE_INDEX, DATA_END, FOOTER = 0x06, 0x07, 0x0F, 0x02
_OPCODES = frozenset(range(0x01, 0x10))
_RECORD = struct.Struct('<BQ')            # opcode, length
_CHUNK_HEAD = struct.Struct('<QQQI')      # start, end, uncompressed size, uncompressed CRC


class EmptyFile(NotABag):
    """A file with no bytes: a recorder killed before its first write; nothing to recover."""

    def __init__(self, path) -> None:
        super().__init__(path, 'it is empty: its recorder wrote nothing')


@dataclass(frozen=True)
class Skipped:
    """A part of the file the copy does not hold, and why."""

    start: int                  # byte offset
    end: int                    # byte offset (exclusive)
    why: str
    span: tuple[float, float] | None = None   # sim s of its messages, as its header says
    messages: int | None = None               # as the file's message indexes say

    def text(self) -> str:
        """Return the skipped part in words."""
        span = '' if self.span is None else f', t = {self.span[0]:.2f}-{self.span[1]:.2f} s'
        count = '' if self.messages is None else f', {self.messages} messages'
        return f'bytes {self.start}-{self.end} ({self.why}{span}{count})'


@dataclass
class Recovery:
    """What a recovery copied and what it skipped."""

    counts: dict[str, int] = field(default_factory=dict)   # messages per topic, copied
    skipped: list[Skipped] = field(default_factory=list)
    cut: Skipped | None = None   # the file ends inside a record (its writer was stopped)

    @property
    def total(self) -> int:
        """Return how many messages the copy holds."""
        return sum(self.counts.values())

    @property
    def complete(self) -> bool:
        """Return whether every record of the file was read, the tail cut short apart."""
        return not self.skipped


class _Walk:
    """The file's records, walked from its start; the parts that do not read are skipped."""

    def __init__(self, data) -> None:
        self.data = data
        self.size = len(data)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.early: dict = {}
        self.late: dict = {}   # the custom_data of a finished file's rosbag2 record
        self.footer = False
        self.found = Recovery()

    # --- reading one record -------------------------------------------------------------
    def record_at(self, pos: int) -> tuple[int, int] | None:
        """Return (opcode, end) of a record that fits in the file at ``pos``, or None."""
        if pos + _RECORD.size > self.size:
            return None
        op, length = _RECORD.unpack_from(self.data, pos)
        end = pos + _RECORD.size + length
        if op not in _OPCODES or end > self.size:
            return None
        return op, end

    def chunk_records(self, pos: int, end: int) -> bytes | None:
        """Return a chunk's records if it passes its CRC and its layout, else None."""
        body = pos + _RECORD.size
        try:
            _, _, size, crc = _CHUNK_HEAD.unpack_from(self.data, body)
            at = body + _CHUNK_HEAD.size
            (n,) = struct.unpack_from('<I', self.data, at)
            compression = bytes(self.data[at + 4:at + 4 + n]).decode()
            at += 4 + n
            (length,) = struct.unpack_from('<Q', self.data, at)
            at += 8
        except (struct.error, UnicodeDecodeError):
            return None
        if at + length != end or compression not in ('', 'zstd', 'lz4'):
            return None
        raw = bytes(self.data[at:end])
        try:
            if compression == 'zstd':
                import zstandard
                raw = zstandard.ZstdDecompressor().decompress(raw, max_output_size=size)
            elif compression == 'lz4':
                import lz4.frame
                raw = lz4.frame.decompress(raw)
        except Exception:  # noqa: BLE001 - any decoder error: the chunk is damaged
            return None
        if len(raw) != size or (crc and zlib.crc32(raw) != crc):
            return None
        return raw

    @staticmethod
    def parse(raw: bytes) -> list | None:
        """Return every record of a run of records, or None if any does not fill its length."""
        out, pos = [], 0
        while pos < len(raw):
            if pos + _RECORD.size > len(raw):
                return None
            _, length = _RECORD.unpack_from(raw, pos)
            end = pos + _RECORD.size + length
            if end > len(raw):
                return None
            try:   # one record at a time: the reader raises at the end of its input
                out.append(next(iter(StreamReader(io.BytesIO(raw[pos:end]),
                                                  skip_magic=True).records)))
            except Exception:  # noqa: BLE001 - the mcap reader's errors: not a record
                return None
            pos = end
        return out

    def chunk_span(self, pos: int) -> tuple[float, float] | None:
        """Return the sim s span a chunk's header states, when it is a plausible one."""
        try:
            start, end, _, _ = _CHUNK_HEAD.unpack_from(self.data, pos + _RECORD.size)
        except struct.error:
            return None
        return (start * 1e-9, end * 1e-9) if start <= end < 1 << 62 else None

    def indexed_messages(self, pos: int, stop: int) -> int | None:
        """Return the messages the message index records from ``pos`` to ``stop`` count."""
        count, seen = 0, False
        while pos < stop:
            rec = self.record_at(pos)
            if rec is None or rec[0] != MESSAGE_INDEX or rec[1] > stop:
                break
            try:
                (n,) = struct.unpack_from('<I', self.data, pos + _RECORD.size + 2)
            except struct.error:
                break
            count += n // 16
            seen = True
            pos = rec[1]
        return count if seen else None

    def index_reads(self, pos: int, end: int) -> bool:
        """Return whether a message index record's layout fills it exactly."""
        try:
            (n,) = struct.unpack_from('<I', self.data, pos + _RECORD.size + 2)
        except struct.error:
            return False
        return n % 16 == 0 and pos + _RECORD.size + 6 + n == end

    def next_chunk(self, pos: int) -> int:
        """Return the offset of the next chunk that passes its checks, or the file's size."""
        while True:
            pos = self.data.find(bytes([CHUNK]), pos)
            if pos < 0:
                return self.size
            rec = self.record_at(pos)
            if rec is not None and self.chunk_records(pos, rec[1]) is not None:
                return pos
            pos += 1

    # --- the walk -----------------------------------------------------------------------
    def definitions_from_summary(self) -> None:
        """Take the schemas, channels and rosbag2 metadata a finished file's summary holds.

        Only a summary that passes the footer's CRC: the chunks that defined a channel may be
        the damaged ones, and the early record of the scenario may be.
        """
        foot = self.size - len(MAGIC) - (_RECORD.size + 20)
        if foot < len(MAGIC) or bytes(self.data[self.size - len(MAGIC):]) != MAGIC:
            return
        op, length = _RECORD.unpack_from(self.data, foot)
        if op != FOOTER or length != 20:
            return
        self.footer = True   # finished: nothing in it was cut short
        start, _, crc = struct.unpack_from('<QQI', self.data, foot + _RECORD.size)
        if not len(MAGIC) <= start < foot or crc and zlib.crc32(
                self.data[start:foot + _RECORD.size + 16]) != crc:
            return
        for rec in self.parse(bytes(self.data[start:foot])) or []:
            if isinstance(rec, Schema):
                self.schemas.setdefault(rec.id, rec)
            elif isinstance(rec, Channel):
                self.channels.setdefault(rec.id, rec)
            elif getattr(rec, 'name', None) == 'rosbag2' and hasattr(rec, 'offset'):
                self._custom_from(rec.offset, rec.length)

    def _custom_from(self, offset: int, length: int) -> None:
        """Take the custom_data of the rosbag2 metadata record at ``offset``, if it reads."""
        import yaml
        top = self.parse(bytes(self.data[offset:offset + length]))
        try:
            meta = yaml.safe_load(top[0].metadata['serialized_metadata'])
            custom = meta['rosbag2_bagfile_information'].get('custom_data') or {}
        except (TypeError, IndexError, KeyError, AttributeError, yaml.YAMLError):
            return
        self.late = {str(k): str(v) for k, v in custom.items()}

    def records(self):
        """Yield the records of every chunk and top-level record that reads, in file order."""
        pos = len(MAGIC)
        while pos < self.size:
            rec = self.record_at(pos)
            if rec is None:
                if self._cut_here(pos):
                    return
                pos = self._skip(pos, 'a record that does not parse')
                continue
            op, end = rec
            if op == DATA_END:
                return   # the summary section follows: indexes of what was read
            if op == CHUNK:
                raw = self.chunk_records(pos, end)
                inner = None if raw is None else self.parse(raw)
                if inner is None:
                    why = 'a chunk that fails its CRC' if raw is None else \
                        'a chunk whose records do not parse'
                    pos = self._skip(pos, why)
                    continue
                yield from inner
            elif op == MESSAGE_INDEX:
                if not self.index_reads(pos, end):
                    pos = self._skip(pos, 'a message index that does not parse')
                    continue
            else:
                top = self.parse(bytes(self.data[pos:end]))
                if top is None:
                    pos = self._skip(pos, 'a record that does not parse')
                    continue
                yield from (r for r in top if not isinstance(r, Message))
            pos = end

    def _cut_here(self, pos: int) -> bool:
        """Note the file's end inside a record at ``pos``; True if nothing readable follows.

        A file that ends in its footer was finished: a record that overruns it is damaged.
        """
        if self.footer or self.next_chunk(pos + 1) < self.size:
            return False
        span = self.chunk_span(pos) if self.data[pos] == CHUNK else None
        self.found.cut = Skipped(pos, self.size, 'the file ends inside this record: its '
                                 'writer was stopped', span)
        return True

    def _skip(self, pos: int, why: str) -> int:
        """Skip a damaged part from ``pos`` to the next chunk that reads; return where it is."""
        nxt = self.next_chunk(pos + 1)
        span = self.chunk_span(pos) if self.data[pos] == CHUNK else None
        rec = self.record_at(pos)
        counted = None if rec is None else self.indexed_messages(rec[1], nxt)
        self.found.skipped.append(Skipped(pos, nxt, why, span, counted))
        return nxt


def _scenario_yaml(custom: dict) -> str | None:
    return custom.get(SCENARIO_KEY)


def recover(src: str | pathlib.Path, dst: str | pathlib.Path,
            folder_metadata: bool | None = None, overwrite: bool = False) -> Recovery:
    """Copy every message of a bag's intact chunks into a finished, indexed bag at ``dst``.

    ``folder_metadata`` as BagWriter's. Returns what was copied and skipped. Raises
    FileNotFoundError, NotABag (EmptyFile for an empty file), FileExistsError when ``dst``
    exists (unless ``overwrite``), or ValueError when ``dst`` is ``src``.
    """
    src, dst = pathlib.Path(src), pathlib.Path(dst)
    if not src.is_file():
        raise FileNotFoundError(f'{src}: no such bag')
    if dst.exists() and dst.resolve() == src.resolve():
        raise ValueError(f'{dst}: the copy would overwrite the bag it is made from')
    if dst.exists() and not overwrite:
        raise FileExistsError(f'{dst}: exists already; give another OUT, or --force to '
                              'replace it')
    with open(src, 'rb') as f:
        if f.seek(0, 2) == 0:
            raise EmptyFile(src)
        f.seek(0)
        head = f.read(len(MAGIC))
        if not MAGIC.startswith(head) or len(head) < len(MAGIC):
            raise NotABag(src) if not MAGIC.startswith(head) else \
                NotABag(src, 'it ends inside the MCAP magic: nothing was written after it')
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            return _copy(_Walk(data), dst, folder_metadata)


def _copy(walk: _Walk, dst: pathlib.Path, folder_metadata: bool | None) -> Recovery:
    """Write what the walk reads into a new bag, renamed to ``dst`` once it is finished."""
    tmp = dst.with_name(f'.{dst.name}.{os.getpid()}.tmp')
    walk.definitions_from_summary()
    found = walk.found
    out = None
    orphans: dict[int, int] = {}   # channel id: messages whose channel no record defines
    try:
        for rec in walk.records():
            if isinstance(rec, Metadata):
                if rec.name == EARLY_METADATA and out is None:
                    walk.early.update(rec.metadata)
            elif isinstance(rec, Schema):
                walk.schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                walk.channels[rec.id] = rec
            elif isinstance(rec, Message):
                ch = walk.channels.get(rec.channel_id)
                schema = None if ch is None else walk.schemas.get(ch.schema_id)
                if schema is None:
                    orphans[rec.channel_id] = orphans.get(rec.channel_id, 0) + 1
                    continue
                if out is None:
                    out = _writer(tmp, dst, walk.early or walk.late, folder_metadata)
                if ch.topic not in out.topics:
                    out.add_topic(ch.topic, schema.name,
                                  parse_qos(ch.metadata.get('offered_qos_profiles', '')))
                out.write(ch.topic, rec.data, rec.log_time, rec.publish_time)
                found.counts[ch.topic] = found.counts.get(ch.topic, 0) + 1
        for cid, count in orphans.items():
            found.skipped.append(Skipped(0, 0, f'channel {cid}: its definition was in a '
                                         'damaged part', None, count))
        if out is None:
            out = _writer(tmp, dst, walk.early or walk.late, folder_metadata)
        out.finish()
    except BaseException:
        if out is not None:   # no half copy left behind
            with contextlib.suppress(OSError):
                out.close_unfinished()
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise
    return found


def _writer(tmp: pathlib.Path, dst: pathlib.Path, custom: dict,
            folder_metadata: bool | None) -> BagWriter:
    return BagWriter(tmp, custom_data=custom, folder_metadata=folder_metadata,
                     periodic=periodic_topics(_scenario_yaml(custom)), overwrite=False,
                     publish_as=dst)


def report_lines(found: Recovery) -> list[str]:
    """Return what a recovery skipped, a line each (none when nothing was)."""
    lines = [f'skipped {s.text()}' for s in found.skipped]
    if found.cut is not None:
        lines.append(f'not recoverable: {found.cut.text()}')
    return lines


def recover_main(argv: list[str] | None = None) -> int:
    """Make a finished, indexed copy of a bag that was never finished, or is damaged.

    Exit 0: every record of the file is in the copy (a tail cut short apart, which its
    writer never finished); 6: parts of the file were damaged and skipped (said); 2: bad input;
    5: the copy could not be written.
    """
    ap = argparse.ArgumentParser(prog='recover', description=recover_main.__doc__.split('\n')[0])
    ap.add_argument('bag', type=pathlib.Path, help='the MCAP file to recover')
    ap.add_argument('out', type=pathlib.Path, nargs='?',
                    help='the copy to write (default: BAG.recovered.mcap beside it)')
    ap.add_argument('--force', action='store_true', help='replace OUT if it exists')
    args = ap.parse_args(argv)
    out = args.out
    try:
        bag = bag_path(args.bag)
        out = args.out or bag.with_name(bag.stem + '.recovered.mcap')
        found = recover(bag, out, overwrite=args.force)
    except OSError as exc:
        if not disk_fault(exc):
            print(f'recover: error: {exc}', file=sys.stderr)
            return ExitCode.BAD_INPUT
        print(f'recover: error: {fault_message(out, exc)}: no copy made; write it on a disk '
              'with room (recover BAG OUT)', file=sys.stderr)
        return ExitCode.WRITE_FAILED
    except ValueError as exc:
        print(f'recover: error: {exc}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    for line in report_lines(found):
        print(f'recover: {line}', file=sys.stderr)
    state = 'complete' if found.complete else \
        f'INCOMPLETE: {len(found.skipped)} damaged parts skipped'
    print(f'recover: {found.total} messages on {len(found.counts)} topics -> {out} ({state})')
    return ExitCode.OK if found.complete else ExitCode.INCOMPLETE


if __name__ == '__main__':
    raise SystemExit(recover_main())
