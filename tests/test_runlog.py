"""A run's log in parts: their names, and reading them as one — a part cut short by its
writer's death included, up to its last whole chunk."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.exceptions import McapError

from minicity import runlog
from minicity.mcaplog import McapLog
from schemas.keys import Keys

KEYS = Keys("minicity")


def write(path: Path, times: range, close: bool = True) -> McapLog:
    log = McapLog(path, KEYS, metadata={"part": path.name})
    for t in times:
        log.write("minicity/bench/a", b'{"n": %d}' % t, t)
    if close:
        log.close()
    return log


def cut_short(path: Path, whole: range, lost: range) -> None:
    """A part whose writer died: `whole` in a flushed chunk, `lost` still in memory."""
    log = write(path, whole, close=False)
    log.flush()
    for t in lost:
        log.write("minicity/bench/a", b'{"n": %d}' % t, t)
    kept = path.read_bytes()
    log.close()
    path.write_bytes(kept + b"\x06\x00\x00")  # and a record begun, never ended


def test_parts_are_named_after_the_first_and_found_in_order(tmp_path):
    first = tmp_path / "run.mcap"
    assert runlog.next_part(first) == first and runlog.parts(first) == []
    write(first, range(3))
    for k in (1, 2):
        assert runlog.next_part(first) == tmp_path / f"run.{k}.mcap"
        write(runlog.next_part(first), range(3))
    write(tmp_path / "run.10.mcap", range(3))
    (tmp_path / "run.x.mcap").write_text("not a part")
    (tmp_path / "other.1.mcap").write_text("not a part")
    assert [p.name for p in runlog.parts(first)] == ["run.mcap", "run.1.mcap", "run.2.mcap",
                                                     "run.10.mcap"]  # by number, not by name
    assert runlog.next_part(first) == tmp_path / "run.11.mcap"
    runlog.remove(first)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.1.mcap", "run.x.mcap"]


def test_the_parts_read_as_one_log_in_log_time_order(tmp_path):
    first = tmp_path / "run.mcap"
    write(first, range(0, 100, 2))
    cut_short(runlog.next_part(first), range(1, 60, 2), range(61, 100, 2))
    write(runlog.next_part(first), range(100, 150))
    assert not runlog.finished(tmp_path / "run.1.mcap")
    times = [m.log_time for _, _, m in runlog.messages(first)]
    assert times == sorted(times)
    assert set(times) == set(range(0, 100, 2)) | set(range(1, 60, 2)) | set(range(100, 150))
    assert runlog.metadata(first, "minicity")["part"] == "run.mcap"


def test_a_part_cut_short_keeps_its_metadata_and_a_stranger_is_refused(tmp_path):
    first = tmp_path / "run.mcap"
    cut_short(first, range(10), range(10, 20))
    assert runlog.metadata(first, "minicity")["part"] == "run.mcap"
    assert [m.log_time for _, _, m in runlog.messages(first)] == list(range(10))
    stranger = tmp_path / "notes.mcap"
    stranger.write_text("these are notes, not a log\n")
    with pytest.raises(McapError):
        list(runlog.messages(stranger))
