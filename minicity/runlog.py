"""A run's log on disk: one MCAP file or several parts, read as one.

A recorder never overwrites a log: started again on `run.mcap` (after a crash, a `kill -9`,
a restart on purpose) it continues the run in `run.1.mcap`, then `run.2.mcap`, …; split by
size or duration it does the same (as rosbag2 splits a bag into `_0.mcap`, `_1.mcap`, …).
Every part is an MCAP file of its own. `messages(path)` reads them as one log, in log-time
order. A part whose writer never finished it (killed, out of disk) has no summary: it is read
as a stream of records up to the first incomplete one — everything up to its writer's last
completed chunk.
"""

from __future__ import annotations

import heapq
import re
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from mcap.exceptions import InvalidMagic, McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

Entry = tuple[Schema | None, Channel, Message]


def _numbered(path: Path) -> re.Pattern[str]:
    return re.compile(rf"{re.escape(path.stem)}\.(\d+){re.escape(path.suffix)}")


def parts(path: str | Path) -> list[Path]:
    """The log's files in the order they were written: `path`, then its numbered parts."""
    path = Path(path)
    pattern = _numbered(path)
    numbered = sorted(((int(m.group(1)), p) for p in path.parent.glob(f"{path.stem}.*")
                       if (m := pattern.fullmatch(p.name))), key=lambda t: t[0])
    return ([path] if path.exists() else []) + [p for _, p in numbered]


def next_part(path: str | Path) -> Path:
    """Where a recorder started on `path` writes: `path` itself the first time, else the part
    after the last one there."""
    path = Path(path)
    have = parts(path)
    if not have:
        return path
    pattern = _numbered(path)
    last = max((int(m.group(1)) for p in have if (m := pattern.fullmatch(p.name))), default=0)
    return path.with_name(f"{path.stem}.{last + 1}{path.suffix}")


def remove(path: str | Path) -> None:
    """Delete the log and every part of it (a new experiment in the same folder)."""
    for p in parts(path):
        p.unlink()


def finished(path: str | Path) -> bool:
    """Whether the part's writer closed it (footer and summary there)."""
    with open(path, "rb") as f:
        try:
            return make_reader(f).get_summary() is not None
        except (McapError, struct.error):
            return False


def _stream(f: BinaryIO) -> Iterator[Entry | Metadata]:
    """The records of an unfinished part, up to the first incomplete one."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    try:
        for record in StreamReader(f, skip_magic=False, record_size_limit=1 << 30).records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message) and record.channel_id in channels:
                channel = channels[record.channel_id]
                yield schemas.get(channel.schema_id), channel, record
            elif isinstance(record, Metadata):
                yield record
    except InvalidMagic:
        raise  # not an MCAP file at all
    except (McapError, struct.error, EOFError):
        return  # where its writer stopped


def part_messages(path: Path) -> Iterator[Entry]:
    """One part's messages in log-time order."""
    with open(path, "rb") as f:
        if finished(path):
            yield from make_reader(f).iter_messages(log_time_order=True)
            return
        entries = [e for e in _stream(f) if not isinstance(e, Metadata)]
    entries.sort(key=lambda e: e[2].log_time)
    yield from entries


def messages(path: str | Path) -> Iterator[Entry]:
    """Every message of the log, all parts, in log-time order."""
    yield from heapq.merge(*(part_messages(p) for p in parts(path)),
                           key=lambda e: e[2].log_time)


def metadata(path: str | Path, name: str) -> dict[str, str] | None:
    """The first part's metadata record `name` (the recorder writes `minicity` there)."""
    have = parts(path)
    if not have:
        return None
    with open(have[0], "rb") as f:
        if finished(have[0]):
            records = make_reader(f).iter_metadata()
            return next((dict(r.metadata) for r in records if r.name == name), None)
        return next((dict(e.metadata) for e in _stream(f)
                     if isinstance(e, Metadata) and e.name == name), None)
