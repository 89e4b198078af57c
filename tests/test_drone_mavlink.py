"""The drone emulator as a ground station sees it: pymavlink's own `mavutil` client (what
MAVProxy is built on) over UDP on 127.0.0.1, the test process feeding the autopilot its
vision pose from the emulator's truth on Zenoh. Identity, the arming rules with their
reasons, auto-disarm, message intervals, the NED frame of LOCAL_POSITION_NED, the old SET_MODE
message, two ground stations at once, garbage."""

from __future__ import annotations

import math
import os
import socket
import time
from collections.abc import Callable
from typing import Any

import pytest
from pymavlink import mavutil

from drones import frames
from helpers import wait_until
from lab.localnet import LocalNet
from minicity.link import Link
from schemas.keys import TRUTH
from schemas.vehicle import TruthPose

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

ACCEPTED, FAILED, UNSUPPORTED = 0, 4, 3
GUIDED, LAND = 4, 9
ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED


def udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Gcs:
    """A ground station on pymavlink's mavutil."""

    def __init__(self, port: int, sysid: int = 255) -> None:
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}",
                                               source_system=sysid, source_component=190)
        self.texts: list[str] = []

    def beat(self) -> None:
        self.conn.mav.heartbeat_send(6, 8, 0, 0, 4)  # GCS, no autopilot, active

    def recv(self, kind: str | list[str], timeout_s: float = 2.0) -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = self.conn.recv_match(type=kind, blocking=True, timeout=0.2)
            if m is not None:
                return m
            self.beat()
        return None

    def command(self, command: int, *params: float) -> tuple[int | None, str]:
        """(MAV_RESULT, the STATUSTEXT sent with it)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(7, 1, command, 0, *p)
        text = ""
        while True:
            m = self.recv(["COMMAND_ACK", "STATUSTEXT"])
            if m is None:
                return None, text
            if m.get_type() == "STATUSTEXT":
                text = m.text
            elif m.command == command:
                return m.result, text

    def heartbeat(self, condition: Callable[[Any], bool], timeout_s: float = 3.0) -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            hb = self.recv("HEARTBEAT", 1.0)
            if hb is not None and condition(hb):
                return hb
        return None


def test_a_ground_station_flies_the_emulator_by_the_rules(link_env: LocalNet,
                                                          monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("MAVLINK20", "1")
    mavutil.set_dialect("ardupilotmega")
    port = udp_port()
    emu = link_env.spawn("emu7", "drone-emulator", "--drone", "7", "--mavlink",
                         f"udpin:127.0.0.1:{port}", "--x", "1.5", "--y", "-0.5",
                         "--disarm-delay", "1.5", expected_exit=False)
    emu.wait_output("ready", 30)
    gcs, second = Gcs(port), Gcs(port, sysid=254)
    vision = {"on": False, "sent": 0}

    def relay(t: TruthPose) -> None:  # the mocap system, straight into the autopilot
        if vision["on"]:
            n, e, d = frames.world_to_ned(t.x, t.y, t.z)
            gcs.conn.mav.vision_position_estimate_send(
                t.header.stamp_ns // 1000, n, e, d, 0.0, 0.0, frames.yaw_world_to_ned(t.yaw))
            vision["sent"] += 1

    try:
        with Link(link_env.config, "test", "gcs") as link:
            link.subscribe(TRUTH, relay, body="drone7")
            link.ready()
            gcs.beat()
            hb = gcs.recv("HEARTBEAT", 10)
            assert hb is not None and hb.get_srcSystem() == 7 and hb.get_srcComponent() == 1
            assert (hb.type, hb.autopilot, hb.custom_mode) == (2, 3, 0)  # quad, ArduPilot, STAB.
            assert hb.base_mode & 1 and not hb.base_mode & ARMED
            assert gcs.conn.WIRE_PROTOCOL_VERSION == "2.0"
            assert gcs.command(22, 0, 0, 0, 0, 0, 0, 1.0) == (FAILED, "Takeoff: not armed")
            assert gcs.command(176, 1, GUIDED) == (
                FAILED, "Mode change to GUIDED failed: requires position")
            vision["on"] = True
            assert wait_until(lambda: vision["sent"] > 20, 5)
            assert gcs.command(176, 1, GUIDED) == (ACCEPTED, "")
            assert gcs.command(400, 1)[0] == ACCEPTED
            assert gcs.heartbeat(lambda h: h.base_mode & ARMED and h.custom_mode == GUIDED)
            # no takeoff within DISARM_DELAY: it disarms by itself
            assert gcs.heartbeat(lambda h: not h.base_mode & ARMED, 4.0)
            # 50 Hz LOCAL_POSITION_NED on request, in NED: north = world y, east = world x
            assert gcs.command(511, 32, 20_000) == (ACCEPTED, "")
            gcs.recv("LOCAL_POSITION_NED")
            start, count, last = time.monotonic(), 0, None
            while time.monotonic() - start < 1.0:
                m = gcs.conn.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.2)
                if m is not None:
                    count, last = count + 1, m
            assert 35 <= count <= 65, count
            assert (last.x, last.y, last.z) == pytest.approx((-0.5, 1.5, 0.0), abs=1e-3)
            att = gcs.recv("ATTITUDE")
            assert att is not None and att.yaw == pytest.approx(math.pi / 2, abs=1e-3)
            assert gcs.command(192)[0] == UNSUPPORTED  # DO_REPOSITION: not emulated
            # the SET_MODE message (older ground stations) is acknowledged like DO_SET_MODE
            gcs.conn.mav.set_mode_send(7, 1, LAND)
            ack = gcs.recv("COMMAND_ACK")
            assert ack is not None and (ack.command, ack.result) == (11, ACCEPTED)
            # a second ground station is answered too
            second.beat()
            assert second.recv("HEARTBEAT", 3) is not None
            # garbage does not stop it
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                for n in (1, 10, 100, 1000):
                    s.sendto(os.urandom(n), ("127.0.0.1", port))
                    s.sendto(b"\xfd" + os.urandom(n), ("127.0.0.1", port))
            assert gcs.command(176, 1, GUIDED) == (ACCEPTED, "")
            assert emu.returncode() is None
    finally:
        gcs.conn.close()
        second.conn.close()
    emu.popen.terminate()
    link_env.group.wait(emu, 10)
    summary = emu.last_json()
    assert summary["mavlink"]["bad"] == 8
