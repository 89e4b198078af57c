"""The MCAP recorder and replay, against real publisher processes and the mcap reader."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from helpers import last_json, wait_output, wait_until
from minicity import runlog
from minicity.link import Link
from schemas.keys import ALIVE, BENCH

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets


def start_recorder(link_env, path, *extra):
    rec = link_env.spawn(
        "recorder", "record", str(path), "--id", "rec", *extra, expected_exit=False
    )
    with Link(link_env.config, "test", "wait-rec", follow_faults=False) as link:
        assert wait_until(lambda: ("recorder", "rec") in link.alive(), 15), rec.stderr_tail()
    return rec


def read_all(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(s, c, m) for s, c, m in reader.iter_messages()]
    return summary, messages


def test_four_publishers_twenty_thousand_messages_all_recorded(link_env, tmp_path):
    path = tmp_path / "run.mcap"
    rec = start_recorder(link_env, path)
    start = f"{time.time() + 2.0:.3f}"  # all four start together, after their start-up
    argv = ["probe", "pub", "--count", "5000", "--rate", "3000", "--start-at", start]
    pubs = [link_env.spawn(f"pub{i}", *argv, "--stream", f"s{i}", "--id", f"pub{i}")
            for i in range(4)]
    for p in pubs:
        assert link_env.group.wait(p, 60) == 0, p.stderr_tail()
    time.sleep(0.3)
    rec.popen.send_signal(signal.SIGINT)
    assert link_env.group.wait(rec, 30) == 0, rec.stderr_tail()
    summary, messages = read_all(path)
    assert summary is not None and summary.statistics is not None  # finished properly
    bench = [(s, c, m) for s, c, m in messages if c.topic.startswith(f"{link_env.prefix}/bench/")]
    per_channel = Counter(c.topic for _, c, _ in bench)
    assert len(bench) == 20_000, per_channel
    assert set(per_channel.values()) == {5000}
    assert all(s.name == "minicity.BenchSample" and s.encoding == "jsonschema" for s, _, _ in bench)
    assert all(c.message_encoding == "json" for _, c, _ in bench)
    for s, _, m in bench[:50]:
        doc = json.loads(m.data)
        assert m.publish_time == doc["header"]["stamp_ns"] and m.sequence == doc["header"]["seq"]
        assert m.log_time >= m.publish_time
        schema = json.loads(s.data)
        assert schema["title"] == "minicity.BenchSample" and schema["type"] == "object"
    stamps = sorted(m.publish_time for _, _, m in bench)
    rate = len(stamps) / ((stamps[-1] - stamps[0]) / 1e9)
    assert rate >= 10_000, f"the test's publishers sent only {rate:.0f} msg/s"
    alive_topics = {c.topic for s, c, _ in messages if s and s.name == "minicity.LivelinessChange"}
    assert any(t.endswith("/alive/probe/pub0") for t in alive_topics)
    assert link_env.prefix + "/" + ALIVE.pattern.format(kind="recorder", id="rec") in alive_topics


def test_kill_9_leaves_a_file_readable_up_to_its_last_chunk(link_env, tmp_path):
    path = tmp_path / "killed.mcap"
    rec = start_recorder(link_env, path)
    pub = link_env.spawn("pub", "probe", "pub", "--count", "2000", "--rate", "2000")
    assert link_env.group.wait(pub, 30) == 0
    time.sleep(1.2)  # more than the recorder's flush interval (0.5 s)
    os.kill(rec.pid, signal.SIGKILL)
    link_env.group.wait(rec, 10)
    channels: dict[int, str] = {}
    bench = []
    with open(path, "rb") as f:  # no footer, no summary: read the records as a stream
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and "/bench/" in channels[record.channel_id]:
                    bench.append(record)
        except EndOfFile:
            pass  # where the killed writer stopped
    assert len(bench) == 2000
    seqs = sorted(json.loads(m.data)["header"]["seq"] for m in bench)
    assert seqs == list(range(2000))


def test_replay_republishes_with_original_timing(link_env, tmp_path):
    path = tmp_path / "replay.mcap"
    rec = start_recorder(link_env, path)
    pub = link_env.spawn("pub", "probe", "pub", "--count", "400", "--rate", "200")
    assert link_env.group.wait(pub, 30) == 0
    time.sleep(0.3)
    rec.popen.send_signal(signal.SIGTERM)
    assert link_env.group.wait(rec, 30) == 0
    other = link_env.prefix + "x"
    sub = link_env.spawn(
        "sub", "probe", "sub", "--prefix", other, "--expect", "400", "--duration", "20", "--samples"
    )
    wait_output(sub, "ready")
    t0 = time.monotonic()
    replay = link_env.spawn("replay", "replay", str(path), "--rate", "2", "--to-prefix", other)
    assert link_env.group.wait(replay, 30) == 0, replay.stderr_tail()
    took = time.monotonic() - t0
    assert link_env.group.wait(sub, 30) == 0
    (stream,) = last_json(sub)["streams"].values()
    assert stream["unique"] == 400 and stream["reordered"] == 0
    assert 0.8 < took < 6.0  # 2 s of traffic at rate 2 → about 1 s, plus start-up
    assert 350 < stream["rate_hz"] < 450  # 200 Hz recorded, replayed twice as fast


def test_garbage_is_recorded_as_is_and_the_recorder_lives(link_env, tmp_path):
    path = tmp_path / "garbage.mcap"
    rec = start_recorder(link_env, path)
    with Link(link_env.config, "test", "garbage") as link:
        key = link.keys.key(BENCH, stream="junk")
        pub = link.session.declare_publisher(key)
        time.sleep(0.3)
        for payload in (b"\xff\x00junk", b'{"header": 5}', b"[]"):
            pub.put(payload)
        unknown = link.session.declare_publisher(f"{link_env.prefix}/not/in/registry")
        unknown.put(b"{}")
        time.sleep(0.3)
    rec.popen.send_signal(signal.SIGINT)
    assert link_env.group.wait(rec, 30) == 0, rec.stderr_tail()
    _, messages = read_all(path)
    junk = [m.data for _, c, m in messages if c.topic.endswith("/bench/junk")]
    assert junk == [b"\xff\x00junk", b'{"header": 5}', b"[]"]
    assert any(c.topic.endswith("/not/in/registry") and s is None for s, c, _ in messages)


def bench_counts(path) -> Counter:
    """Messages per bench stream over every part of the log at `path`."""
    return Counter(c.topic.rsplit("/", 1)[-1] for _, c, _ in runlog.messages(path)
                   if "/bench/" in c.topic)


def publish(link_env, stream: str, count: int, rate: int = 2000, size: int = 200) -> None:
    pub = link_env.spawn(f"pub-{stream}", "probe", "pub", "--count", str(count), "--rate",
                         str(rate), "--size", str(size), "--stream", stream, "--id", stream)
    assert link_env.group.wait(pub, 60) == 0, pub.stderr_tail()


def test_started_again_after_kill_9_it_continues_the_run_in_its_next_part(link_env, tmp_path):
    path = tmp_path / "run.mcap"
    rec = start_recorder(link_env, path)
    publish(link_env, "before", 2000)
    time.sleep(1.2)  # more than the flush interval: everything is in a whole chunk
    os.kill(rec.pid, signal.SIGKILL)
    link_env.group.wait(rec, 10)
    again = start_recorder(link_env, path)
    publish(link_env, "after", 2000)
    time.sleep(0.3)
    again.popen.send_signal(signal.SIGINT)
    assert link_env.group.wait(again, 30) == 0, again.stderr_tail()
    assert runlog.parts(path) == [path, tmp_path / "run.1.mcap"]
    assert not runlog.finished(path) and runlog.finished(tmp_path / "run.1.mcap")
    assert bench_counts(path) == {"before": 2000, "after": 2000}


@pytest.mark.parametrize("split", [("--split-size", "0.02"), ("--split-duration", "0.6")])
def test_a_split_log_is_whole_parts_that_hold_every_message(link_env, tmp_path, split):
    path = tmp_path / "run.mcap"
    rec = start_recorder(link_env, path, *split)
    publish(link_env, "s", 8000, rate=3000)
    time.sleep(0.3)
    rec.popen.send_signal(signal.SIGINT)
    assert link_env.group.wait(rec, 30) == 0, rec.stderr_tail()
    parts = runlog.parts(path)
    assert len(parts) >= 3, parts
    assert all(runlog.finished(p) for p in parts)
    assert bench_counts(path) == {"s": 8000}


def test_a_full_disk_ends_the_recording_in_one_line_and_the_file_stays_readable(link_env,
                                                                                 tmp_path):
    if subprocess.run(["unshare", "-Urm", "true"], capture_output=True).returncode != 0:
        pytest.skip("no user namespaces here: no private tmpfs to fill")
    disk = tmp_path / "disk"
    disk.mkdir()
    py = sys.executable
    script = (f'mount -t tmpfs -o size=64k tmpfs {disk} || exit 9\n'
              f'{py} -m lab.cli record {disk}/run.mcap --id rec --duration 20\n'
              f'echo "rc=$?"\n'
              f'{py} -c "import sys; from minicity import runlog; '
              f'print(\'read\', sum(1 for _ in runlog.messages(sys.argv[1])))" {disk}/run.mcap\n')
    rec = link_env.group.spawn("recorder", ["unshare", "-Urmp", "--kill-child", "sh", "-c",
                                            script], expected_exit=True)
    with Link(link_env.config, "test", "wait-rec", follow_faults=False) as link:
        assert wait_until(lambda: ("recorder", "rec") in link.alive(), 15), rec.stderr_tail()
    publish(link_env, "big", 8000, rate=4000)
    assert link_env.group.wait(rec, 30) == 0, rec.stderr_tail()
    out = rec.stdout_path.read_text()
    assert "rc=1" in out, out
    read = int(out.split("read ")[1].split()[0])
    assert read > 0, out  # what was written before the disk filled
    err = rec.stderr_tail()
    assert "Traceback" not in err, err
    (line,) = [ln for ln in err.splitlines() if "minicity record: error:" in ln]
    assert f"{disk}/run.mcap" in line and "No space left on device" in line, line
