"""Recover a bag whose recorder never finished it: a finished, indexed copy of what it holds.

A recorder killed mid-run (SIGKILL, a lost machine) leaves an MCAP file with no summary and a
truncated last chunk. Every complete message before the cut is copied, under the scenario the
bag's early ``swarmlift`` record names (``swarmlift_bags.bag``).
"""

from __future__ import annotations

import argparse
import contextlib
import pathlib
import sys

from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from swarmlift.exitcodes import ExitCode
from swarmlift.files import disk_fault, fault_message
from swarmlift_bags.bag import (
    EARLY_METADATA,
    BagWriter,
    NotABag,
    bag_path,
    begins_as_mcap,
    parse_qos,
)


def recover(src: str | pathlib.Path, dst: str | pathlib.Path,
            folder_metadata: bool | None = None) -> dict[str, int]:
    """Copy every complete message of a never-finished bag into a finished one.

    Copy every complete message of a truncated (never finished) MCAP file into a new,
    finished and indexed one (``folder_metadata`` as BagWriter's). Returns message counts per
    topic. Raises FileNotFoundError, NotABag, or ValueError when ``dst`` is ``src``.
    """
    src, dst = pathlib.Path(src), pathlib.Path(dst)
    if not src.is_file():
        raise FileNotFoundError(f'{src}: no such bag')
    if not begins_as_mcap(src):
        raise NotABag(src)
    if dst.exists() and dst.resolve() == src.resolve():
        raise ValueError(f'{dst}: the copy would overwrite the bag it is made from')
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    custom: dict = {}
    out = None
    counts: dict[str, int] = {}
    with open(src, 'rb') as f:
        reader = StreamReader(f, skip_magic=False)
        try:
            for rec in reader.records:
                if isinstance(rec, Metadata) and rec.name == EARLY_METADATA and out is None:
                    custom.update(rec.metadata)
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels[rec.channel_id]
                    if out is None:
                        out = BagWriter(dst, custom_data=custom, folder_metadata=folder_metadata)
                    if ch.topic not in out.topics:
                        out.add_topic(ch.topic, schemas[ch.schema_id].name,
                                      parse_qos(ch.metadata.get('offered_qos_profiles', '')))
                    out.write(ch.topic, rec.data, rec.log_time, rec.publish_time)
                    counts[ch.topic] = counts.get(ch.topic, 0) + 1
        except Exception:  # the truncated tail: everything complete before it is kept
            pass
    if out is None:
        out = BagWriter(dst, custom_data=custom, folder_metadata=folder_metadata)
    out.finish()
    return counts


def recover_main(argv: list[str] | None = None) -> int:
    """scripts/recover: a finished, indexed copy of a bag that was never finished."""
    ap = argparse.ArgumentParser(prog='recover', description=recover_main.__doc__)
    ap.add_argument('bag', type=pathlib.Path, help='the MCAP file its recorder never finished')
    ap.add_argument('out', type=pathlib.Path, nargs='?',
                    help='the copy to write (default: BAG.recovered.mcap beside it)')
    args = ap.parse_args(argv)
    try:
        bag = bag_path(args.bag)
        out = args.out or bag.with_name(bag.stem + '.recovered.mcap')
        counts = recover(bag, out)
    except OSError as exc:
        if not disk_fault(exc):
            print(f'recover: error: {exc}', file=sys.stderr)
            return 2
        with contextlib.suppress(OSError):
            out.unlink(missing_ok=True)
        print(f'recover: error: {fault_message(out, exc)}: no copy made; write it on a disk '
              'with room (recover BAG OUT)', file=sys.stderr)
        return ExitCode.WRITE_FAILED
    except ValueError as exc:
        print(f'recover: error: {exc}', file=sys.stderr)
        return 2
    print(f'recover: {sum(counts.values())} messages on {len(counts)} topics -> {out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(recover_main())
