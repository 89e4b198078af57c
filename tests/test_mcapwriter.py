"""The sim's log written in a child process: the same file an McapLog writes, nothing lost
when the parent stops early, and a failed write comes back as an OSError."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import psutil
import pytest
from mcap.reader import make_reader

from minicity.mcaplog import McapLog
from minicity.mcapwriter import McapWriter
from schemas.admin import LivelinessChange
from schemas.keys import Keys

KEYS = Keys("minicity")
KEY = "minicity/bench/a"


def _messages(path: Path) -> list[tuple[str, int, int, int, bytes]]:
    with open(path, "rb") as f:
        return [(ch.topic, m.log_time, m.publish_time, m.sequence, m.data)
                for _, ch, m in make_reader(f).iter_messages(log_time_order=False)]


def _fill(log: McapLog | McapWriter, n: int) -> None:
    for t in range(n):
        payload = b'{"header": {"source": "x", "seq": %d, "stamp_ns": %d}, "n": %d}' % (
            t, 10 * t, t)
        log.write(KEY if t % 3 else "minicity/bench/b", payload, t)
        if t == 5:
            log.write_liveliness(LivelinessChange("minicity/alive/agent/1", "agent", "1", True,
                                                  t), t)
    log.write(KEY, b"not json at all", n)  # kept as it came


def test_it_writes_what_an_mcap_log_writes(tmp_path: Path) -> None:
    with McapLog(tmp_path / "a.mcap", KEYS) as direct:
        _fill(direct, 5000)
    with McapWriter(tmp_path / "b.mcap", KEYS, batch=300) as child:
        _fill(child, 5000)  # 17 hand-overs and a part batch at the close
        assert child.messages == direct.messages == 5002
        assert child.channels == direct.channels == 3
    assert _messages(tmp_path / "b.mcap") == _messages(tmp_path / "a.mcap")


def test_a_parent_that_stops_early_leaves_a_whole_file(tmp_path: Path) -> None:
    w = McapWriter(tmp_path / "run.mcap", KEYS, batch=100)
    _fill(w, 1000)
    w.abandon()  # the pipe closes: the child writes what it was sent and closes the file
    got = _messages(tmp_path / "run.mcap")
    assert len(got) == 1000  # ten whole batches; the two messages pending were not sent


def test_a_writer_that_dies_is_an_oserror_not_a_hang(tmp_path: Path) -> None:
    w = McapWriter(tmp_path / "run.mcap", KEYS, batch=10)
    _fill(w, 20)
    assert w._proc.pid is not None
    os.kill(w._proc.pid, signal.SIGKILL)
    w._proc.join()
    with pytest.raises(OSError):
        for t in range(100):  # the next hand-over finds the pipe broken
            w.write(KEY, b"{}", t)
    w.abandon()


def test_a_file_that_cannot_be_written_is_an_oserror(tmp_path: Path) -> None:
    (tmp_path / "run.mcap").mkdir()  # the child cannot open it
    w = McapWriter(tmp_path / "run.mcap", KEYS, batch=10)
    with pytest.raises(OSError, match="run.mcap"):
        _fill(w, 100)
        w.close()
    w.close()  # closing again is safe


def test_a_parent_gone_altogether_still_leaves_a_whole_file(tmp_path: Path) -> None:
    """Both pipes end (a parent killed): the child closes the file and exits cleanly, though
    nobody hears how it went."""
    w = McapWriter(tmp_path / "run.mcap", KEYS, batch=50)
    _fill(w, 500)
    w._told.close()
    w._conn.close()
    w._proc.join(10)
    assert w._proc.exitcode == 0
    assert len(_messages(tmp_path / "run.mcap")) == 500


def test_it_leaves_no_process_behind_in_a_process_with_threads(tmp_path: Path) -> None:
    """A forkserver (or spawn's resource tracker) outlives the writer: with another thread
    about, the hil tier's leak check failed every test after the first sim run."""
    done = threading.Event()
    other = threading.Thread(target=done.wait, daemon=True)
    other.start()
    try:
        with McapWriter(tmp_path / "run.mcap", KEYS, batch=10) as w:
            _fill(w, 50)
    finally:
        done.set()
        other.join()
    assert len(_messages(tmp_path / "run.mcap")) == 52
    assert psutil.Process().children(recursive=True) == []
