"""Recovery of damaged and cut bags (swarmlift_bags.recovery): nothing invented, nothing dropped.

The reference is the mcap library's own reading of the intact file: the messages of each chunk
as its summary indexes it. A recovered copy must hold exactly the messages of every chunk the
damage left intact, byte for byte, and say which part it skipped.
"""

from __future__ import annotations

import collections
import contextlib
import io
import random

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader

from swarmlift.exitcodes import ExitCode
from swarmlift_bags.bag import BagWriter
from swarmlift_bags.recovery import EmptyFile, recover, recover_main

TOPICS = {'/payload/state': 'std_msgs/msg/String', '/clock': 'rosgraph_msgs/msg/Clock',
          '/sim/events': 'std_msgs/msg/String'}
CHUNKS = 24


def _write(path, finish: bool = True) -> None:
    """Write a bag of CHUNKS zstd chunks of random payloads, as the recorder lays them out."""
    rng = random.Random(7)
    bag = BagWriter(path, custom_data={'swarmlift.scenario': 'name: x\n'})
    for topic, type_name in TOPICS.items():
        bag.add_topic(topic, type_name, [])
    tick = 0
    for _ in range(CHUNKS):
        for _ in range(120):
            for topic in TOPICS:
                if topic == '/payload/state' or tick % 10 == 0:
                    bag.write(topic, rng.randbytes(rng.randrange(8, 400)), tick * 10**7,
                              tick * 10**7)
            tick += 1
        bag.flush()
    if finish:
        bag.finish()
    else:
        bag._file.flush()   # as a SIGKILL leaves it: no summary, no footer
        bag._file.close()


def _chunks(path) -> list[tuple[int, int, collections.Counter]]:
    """Return (offset, length, messages) of every chunk, as the mcap library reads them."""
    with open(path, 'rb') as f:
        data = f.read()
        summary = make_reader(io.BytesIO(data)).get_summary()
        channels = {c.id: c.topic for c in summary.channels.values()}
    out = []
    for idx in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        start, length = idx.chunk_start_offset, idx.chunk_length
        got = collections.Counter()
        records = StreamReader(io.BytesIO(data[start:start + length]), skip_magic=True,
                               validate_crcs=True).records
        with contextlib.suppress(EndOfFile):   # the reader's end of its input: the chunk's
            for r in records:
                if isinstance(r, Message):
                    got[(channels[r.channel_id], r.log_time, r.data)] += 1
        out.append((start, length, got))
    assert sum(sum(c.values()) for _, _, c in out) == sum(_messages(path).values())
    return out


def _messages(path) -> collections.Counter:
    with open(path, 'rb') as f:
        return collections.Counter((c.topic, m.log_time, m.data)
                                   for _, c, m in make_reader(f).iter_messages())


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """Return a finished bag and its chunks as the library reads them."""
    path = tmp_path_factory.mktemp('recovery') / 'run.mcap'
    _write(path)
    return path, _chunks(path)


def _damaged(src, dst, at: int, size: int, seed: int = 1):
    data = bytearray(src.read_bytes())
    data[at:at + size] = random.Random(seed).randbytes(size)
    dst.write_bytes(bytes(data))
    return dst


@pytest.mark.parametrize('which', [0, CHUNKS // 2, CHUNKS - 1], ids=['first', 'middle', 'last'])
@pytest.mark.parametrize('where', ['data', 'header'])
def test_a_damaged_chunk_is_skipped_whole_and_every_other_is_kept_byte_for_byte(
        bag, tmp_path, which, where):
    """Random bytes over one chunk's compressed records (its CRC fails) or over its header (its
    length and times: it no longer parses): the copy holds every message of every other
    chunk, byte-equal, and nothing of that one; the skipped part starts at that chunk."""
    path, chunks = bag
    start, length, lost = chunks[which]
    at = start + length // 2 if where == 'data' else start + 1
    broken = _damaged(path, tmp_path / 'b.mcap', at, 64 if where == 'data' else 16)
    found = recover(broken, tmp_path / 'out.mcap')
    want = sum((c for _, _, c in chunks), collections.Counter()) - lost
    assert _messages(tmp_path / 'out.mcap') == want
    assert found.total == sum(want.values()) and not found.complete
    assert found.skipped[0].start == start and found.skipped[0].end >= start + length
    if where == 'data':   # its message indexes, after it, still count what it held
        assert found.skipped[0].messages == sum(lost.values())


def test_the_issues_damage_4_kib_of_random_bytes_mid_file_keeps_the_chunks_after_it(
        bag, tmp_path):
    """4 KiB of random bytes in the middle of a finished bag: the copy once held two garbage
    messages and none of the chunks after the damage; now exactly the intact chunks."""
    path, chunks = bag
    at = path.stat().st_size // 2
    broken = _damaged(path, tmp_path / 'b.mcap', at, 4096)
    found = recover(broken, tmp_path / 'out.mcap')
    hit = [c for s, n, c in chunks if s < at + 4096 and at < s + n]
    want = sum((c for s, n, c in chunks if not (s < at + 4096 and at < s + n)),
               collections.Counter())
    assert hit and _messages(tmp_path / 'out.mcap') == want
    assert not found.complete and sum(s.messages or 0 for s in found.skipped) == \
        sum(sum(c.values()) for c in hit)


@pytest.mark.parametrize('seed', range(4))
def test_a_bag_cut_at_a_random_byte_keeps_every_chunk_before_the_cut(bag, tmp_path, seed):
    """A recorder killed mid-write: every chunk that ends before the cut, byte-equal; the cut
    is the tail its writer never finished, so the copy is complete."""
    path, chunks = bag
    data = path.read_bytes()
    cut = random.Random(seed).randrange(chunks[0][0], len(data))
    (tmp_path / 'cut.mcap').write_bytes(data[:cut])
    found = recover(tmp_path / 'cut.mcap', tmp_path / 'out.mcap')
    want = sum((c for s, n, c in chunks if s + n <= cut), collections.Counter())
    assert _messages(tmp_path / 'out.mcap') == want
    assert found.complete and not found.skipped


def test_an_unfinished_bag_whose_first_chunk_is_damaged_says_what_it_cannot_name(tmp_path):
    """No summary to take the channels from: the messages of channels defined in the lost
    chunk cannot be named, and are counted as skipped, never written under a guess."""
    _write(tmp_path / 'killed.mcap', finish=False)
    _write(tmp_path / 'whole.mcap')
    first = _chunks(tmp_path / 'whole.mcap')[0]
    broken = _damaged(tmp_path / 'killed.mcap', tmp_path / 'b.mcap', first[0] + first[1] // 2, 64)
    found = recover(broken, tmp_path / 'out.mcap')
    assert found.total == 0 and not found.complete
    assert any('definition' in s.why and s.messages for s in found.skipped)


def test_the_command_reports_what_it_skipped_and_exits_6(bag, tmp_path, capsys):
    """scripts/recover: one line per skipped part (bytes, time span, messages), exit 6 when
    the copy is incomplete, 0 when it is complete; an empty file is no bag."""
    path, chunks = bag
    start, length, lost = chunks[3]
    broken = _damaged(path, tmp_path / 'b.mcap', start + length // 2, 64)
    assert recover_main([str(broken), str(tmp_path / 'out.mcap')]) == ExitCode.INCOMPLETE
    err = capsys.readouterr().err
    assert f'skipped bytes {start}-' in err and f'{sum(lost.values())} messages' in err
    assert ' s, ' in err   # the time span
    assert recover_main([str(path), str(tmp_path / 'whole.mcap')]) == ExitCode.OK
    (tmp_path / 'empty.mcap').write_bytes(b'')
    with pytest.raises(EmptyFile):
        recover(tmp_path / 'empty.mcap', tmp_path / 'e.mcap')
    assert not (tmp_path / 'e.mcap').exists()
