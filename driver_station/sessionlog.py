"""A driving session as one MCAP file, and reading it back.

Layout: the usual `minicity` metadata record (prefix, start, host, command line, plus the
session's car, station, driver, scenario, map and input, so a killed station still leaves
them), one channel per key exactly as the experiment recorder writes them — the station's own
`vehicle/<car>/manual` commands as sent, the car's `vehicle/<car>/status`, its own car's
`mocap/<body>` poses and the mocap scene (every other body, 20 Hz), `estop`, the station's
`station/<id>/status` — with each message's JSON
Schema, log time = when the station received (or sent) it; and at the end a metadata record
`session` with the same fields plus `start_ns`, `end_ns` and the command count. The MCAP
writer is not thread-safe: Zenoh's callbacks queue messages and one writer thread owns it.
"""

from __future__ import annotations

import logging
import queue
import struct
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata
from mcap.stream_reader import StreamReader

from driver_station.summary import SessionData
from driver_station.tracks import car_id
from minicity.geometry import quaternion_yaw
from minicity.mcaplog import McapLog
from schemas import codec
from schemas.keys import ESTOP, MANUAL, MOCAP, SCENE, STATUS, Keys
from schemas.vehicle import EStop, ManualCommand, MocapPose, MocapScene, VehicleStatus

log = logging.getLogger("minicity.station.session")
SESSION_METADATA = "session"  # the metadata record written when a session ends
FLUSH_S = 1.0  # [s] a chunk at least this often: readable up to here after a kill -9


class SessionLog(McapLog):
    """The session's MCAP file: `record()` from any thread; a context manager."""

    def __init__(self, path: str | Path, keys: Keys, info: dict[str, str],
                 now_ns: Callable[[], int] = time.time_ns) -> None:
        """`now_ns`: the station's clock (the virtual one in sim)."""
        super().__init__(path, keys, metadata={"kind": "driving-session", **info})
        self.info = dict(info)
        self._now = now_ns
        self.start_ns = now_ns()
        self.dropped = 0
        self._stopped = False
        self._q: queue.SimpleQueue[tuple[str, bytes, int] | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="session-writer", daemon=True)
        self._thread.start()

    def record(self, key: str, payload: bytes, log_ns: int) -> None:
        if not self._stopped:
            self._q.put((key, payload, log_ns))

    def _run(self) -> None:
        next_flush = time.monotonic() + FLUSH_S
        while True:
            try:
                item = self._q.get(timeout=0.2)
            except queue.Empty:
                item = ()  # type: ignore[assignment]
            if item is None:
                return
            if item:
                try:
                    self.write(*item)
                except Exception:
                    self.dropped += 1
                    log.exception("could not record a message on %s", item[0])
            if time.monotonic() >= next_flush:
                self.flush()
                next_flush = time.monotonic() + FLUSH_S

    def finish(self, extra: dict[str, str] | None = None) -> None:
        """Write what is queued, the `session` record, and close; safe to call twice."""
        if self._stopped:
            return
        self._stopped = True
        self._q.put(None)
        self._thread.join()
        self._writer.add_metadata(SESSION_METADATA, {
            **self.info, "start_ns": str(self.start_ns), "end_ns": str(self._now()),
            **(extra or {})})
        self.close()

    def __exit__(self, *exc: object) -> None:
        self.finish()


def read_session(path: str | Path) -> SessionData:
    """Everything a summary needs from a session file. Read as a stream, so a session whose
    station was killed is read up to its last complete chunk (`meta["truncated"]` says so);
    bad messages are skipped (the log keeps what was on the wire). ValueError if nothing of
    an MCAP file is there."""
    meta: dict[str, str] = {}
    topics: dict[int, str] = {}
    messages: list[tuple[int, str, bytes]] = []
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, record_size_limit=1 << 30).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message) and record.channel_id in topics:
                    messages.append((record.log_time, topics[record.channel_id], record.data))
                elif isinstance(record, Metadata):
                    if record.name == "minicity" and not meta:
                        meta = dict(record.metadata)
                    elif record.name == SESSION_METADATA:
                        meta = {**meta, **record.metadata}
        except (McapError, struct.error, ValueError, OSError) as exc:
            if not meta and not messages:
                raise ValueError(f"not a readable MCAP file: {exc}") from None
            meta["truncated"] = "true"  # e.g. a station killed mid-chunk
    messages.sort(key=lambda m: m[0])
    keys = Keys(meta.get("prefix", "minicity"))
    data = SessionData(car=meta.get("car", ""), meta=meta)
    own_body = meta.get("body") or f"car{data.car}"
    for _, topic_key, payload in messages:
        found = keys.match(topic_key)
        if found is None:
            continue
        topic, params = found
        try:
            _take(data, topic, params, payload, own_body)
        except ValueError:
            continue
    data.own.sort()
    for poses in data.others.values():
        poses.sort()
    return data


def _take(data: SessionData, topic: Any, params: dict[str, str], payload: bytes,
          own_body: str) -> None:
    if topic is MOCAP:
        m: MocapPose = codec.decode(payload, MocapPose)
        pose = (m.capture_ns, m.x, m.y, quaternion_yaw(m.qx, m.qy, m.qz, m.qw))
        if m.body == own_body:
            data.own.append(pose)
        elif (cid := car_id(m.body)) is not None:
            data.others.setdefault(cid, []).append(pose)
    elif topic is SCENE:
        scene: MocapScene = codec.decode(payload, MocapScene)
        for b in scene.bodies:
            if b.body != own_body and (cid := car_id(b.body)) is not None:
                data.others.setdefault(cid, []).append((b.capture_ns, b.x, b.y, b.yaw))
    elif topic is STATUS and params.get("car") == data.car:
        st: VehicleStatus = codec.decode(payload, VehicleStatus)
        data.status.append((st.header.stamp_ns, st.v, st.mode))
    elif topic is MANUAL and params.get("car") == data.car:
        c: ManualCommand = codec.decode(payload, ManualCommand)
        data.commands.append((c.header.stamp_ns, c.speed, c.steer, c.deadman, c.request))
    elif topic is ESTOP:
        e: EStop = codec.decode(payload, EStop)
        data.estops.append((e.header.stamp_ns, e.engaged))
