"""Which telemetry an autopilot sends when: message intervals, as SET_MESSAGE_INTERVAL sets them.

Due times lie on a grid of whole intervals (Unix ns), so streams of related rates fall due in
the same control period and leave in one datagram, as ArduPilot's do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mav

NS = 1_000_000_000

# Messages this autopilot can stream, with ArduPilot-like default rates [Hz] (0: only on
# request); SET_MESSAGE_INTERVAL changes them.
STREAMS: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 0.0,
}
MAX_STREAM_HZ = 400.0  # faster requests are served at this rate


@dataclass(slots=True)
class Streams:
    """Message intervals (SET_MESSAGE_INTERVAL) and when each stream is next due."""

    interval_ns: dict[int, int] = field(default_factory=dict)  # 0: off
    next_ns: dict[int, int] = field(default_factory=dict)
    once: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        for msg_id, hz in STREAMS.items():
            self.interval_ns[msg_id] = round(NS / hz) if hz > 0 else 0

    def set_interval(self, msg_id: int, interval_us: float, now_ns: int) -> int:
        """MAV_RESULT of a SET_MESSAGE_INTERVAL: −1 stops, 0 restores the default."""
        if msg_id not in STREAMS or not math.isfinite(interval_us):
            return mav.MAV_RESULT_FAILED
        if interval_us < 0:
            self.interval_ns[msg_id] = 0
        elif interval_us == 0:
            hz = STREAMS[msg_id]
            self.interval_ns[msg_id] = round(NS / hz) if hz > 0 else 0
        else:
            self.interval_ns[msg_id] = max(round(interval_us * 1000), round(NS / MAX_STREAM_HZ))
        interval = self.interval_ns[msg_id]
        # on a grid of whole intervals: streams of related rates fall due together (and go
        # out in one datagram) instead of each on its own phase
        self.next_ns[msg_id] = -(-now_ns // interval) * interval if interval else now_ns
        return mav.MAV_RESULT_ACCEPTED

    def request(self, msg_id: int) -> int:
        """MAV_CMD_REQUEST_MESSAGE: send it once, now."""
        if msg_id not in STREAMS:
            return mav.MAV_RESULT_FAILED
        self.once.append(msg_id)
        return mav.MAV_RESULT_ACCEPTED

    def due(self, now_ns: int) -> list[int]:
        """The streams to send now (each at most once per call; a late one does not burst)."""
        out = self.once
        self.once = []
        for msg_id, interval in self.interval_ns.items():
            if interval <= 0:
                continue
            nxt = self.next_ns.get(msg_id, 0)
            if now_ns >= nxt:
                out.append(msg_id)
                nxt += interval
                if nxt <= now_ns:  # late (or the first time): back onto the grid
                    nxt = (now_ns // interval + 1) * interval
                self.next_ns[msg_id] = nxt
        return out
