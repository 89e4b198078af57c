"""The loopback CAN bus: shared across processes, isolated per channel, python-can's own tools
work on it, and bus-level trouble is reported, not fatal. Plus the DBC's golden frames."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import uuid

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from helpers import examples
from minicity.supervisor import ProcessGroup
from schemas import canframes as cf
from vehicle_agent.canbus import pack, unpack


@pytest.fixture
def channel(tmp_path, monkeypatch) -> str:
    monkeypatch.setenv("MINICITY_CAN_DIR", str(tmp_path / "can"))
    return f"c{uuid.uuid4().hex[:8]}"


SENDER = """
import can, sys, time
bus = can.Bus(interface="minicity", channel=sys.argv[1])
print("ready", flush=True)
time.sleep(0.3)
for i in range(int(sys.argv[2])):
    bus.send(can.Message(arbitration_id=0x117, data=bytes([0, 0, i % 256, 0x38]),
                         is_extended_id=True))
    time.sleep(0.001)
time.sleep(0.2)
bus.shutdown()
"""


@pytest.mark.hil
def test_frames_cross_processes_and_channels_are_isolated(channel):
    rx = can.Bus(interface="minicity", channel=channel)
    other = can.Bus(interface="minicity", channel=channel + "x")
    try:
        proc = subprocess.Popen([sys.executable, "-c", SENDER, channel, "200"],
                                stdout=subprocess.PIPE, text=True)
        got = []
        deadline = time.monotonic() + 20
        while len(got) < 200 and time.monotonic() < deadline:
            msg = rx.recv(0.5)
            if msg is not None:
                got.append(msg)
        assert proc.wait(20) == 0
        assert len(got) == 200
        assert [m.data[2] for m in got] == [i % 256 for i in range(200)]  # in order
        assert all(m.arbitration_id == 0x117 and m.is_extended_id for m in got)
        assert other.recv(0.1) is None  # another car's bus heard nothing
    finally:
        rx.shutdown()
        other.shutdown()


@pytest.mark.hil
def test_python_can_logger_works_on_the_bus(channel, tmp_path):
    log_file = tmp_path / "frames.log"
    with ProcessGroup(tmp_path / "logs", env={"PYTHONUNBUFFERED": "1"}) as group:
        logger = group.spawn("logger", [sys.executable, "-m", "can.logger", "-i", "minicity",
                                        "-c", channel, "-f", str(log_file)])
        # its bus is up once it says so; its log file once it is about to read: a Ctrl-C
        # before that ends it with a traceback, not a log
        logger.wait_output("Can Logger (Started", 60)
        deadline = time.monotonic() + 20
        while not log_file.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.2)
        sender = subprocess.run([sys.executable, "-c", SENDER, channel, "20"], timeout=30,
                                capture_output=True)
        assert sender.returncode == 0, sender.stderr
        logger.popen.send_signal(signal.SIGINT)
        assert group.wait(logger, 20) == 0, logger.stderr_tail()
    text = log_file.read_text()
    assert text.count("00000117") == 20, text[:500]


@pytest.mark.hil
def test_bus_level_errors_are_reported_not_fatal(channel, caplog):
    rx = can.Bus(interface="minicity", channel=channel)
    tx = can.Bus(interface="minicity", channel=channel)
    try:
        port = rx.fileno() and rx._port  # noqa: SLF001 - the test pokes at the wire
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for junk in (b"", b"MCAN", os.urandom(40), b"MCAN\x01" + b"\x00" * 30):
                s.sendto(junk, ("127.0.0.1", port))
        tx.send(can.Message(arbitration_id=0x10, data=b"\x01"))
        msg = rx.recv(1.0)
        assert msg is not None and msg.arbitration_id == 0x10
        assert rx.rx_errors == 4
        # a member that died without closing: its entry is found, removed and counted
        dead = subprocess.Popen([sys.executable, "-c",
                                 f"import can,time; b = can.Bus(interface='minicity', "
                                 f"channel='{channel}'); print('up', flush=True); time.sleep(60)"],
                                stdout=subprocess.PIPE, text=True)
        assert dead.stdout.readline().strip() == "up"
        dead.kill()
        dead.wait()
        time.sleep(0.1)
        tx.send(can.Message(arbitration_id=0x11, data=b"\x02"))
        assert tx.peers_gone == 1
        assert rx.recv(1.0).arbitration_id == 0x11
    finally:
        rx.shutdown()
        tx.shutdown()


def test_datagram_framing_round_trips():
    for msg in (
        can.Message(arbitration_id=0x1FFFFFFF, is_extended_id=True, data=b"\x01\x02"),
        can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b""),
        can.Message(arbitration_id=0x123, is_fd=True, data=bytes(range(64)), bitrate_switch=True),
    ):
        back = unpack(pack(msg), "x")
        assert back.equals(msg, timestamp_delta=None, check_channel=False, check_direction=False)
    with pytest.raises(ValueError):
        unpack(pack(can.Message(arbitration_id=0x123, data=b"\x00" * 8))[:-1], "x")


def test_vesc_golden_frame_51_amps_to_vesc_23():
    frame = cf.vesc_frame("VESC_SET_CURRENT", 23, Current=51.0)
    assert frame.arbitration_id == 0x117 and frame.is_extended_id
    assert bytes(frame.data) == bytes.fromhex("0000C738")
    assert cf.decode(frame) == cf.Frame("VESC_SET_CURRENT", 23, {"Current": 51.0})


@pytest.mark.parametrize(
    "name, node, signals, eid, data",
    [
        ("VESC_SET_DUTY", 5, {"Duty": 0.5}, 0x005, "0000C350"),
        ("VESC_SET_CURRENT_BRAKE", 1, {"Current": 10.0}, 0x201, "00002710"),
        ("VESC_SET_RPM", 1, {"ERPM": -3000}, 0x301, "FFFFF448"),
        ("VESC_PING", 3, {"SenderId": 9}, 0x1103, "09"),
        ("VESC_STATUS", 1, {"ERPM": 6000, "Current": -2.5, "Duty": 0.25}, 0x901,
         "00001770FFE700FA"),
        ("VESC_STATUS_5", 1, {"Tachometer": 100, "VoltageIn": 7.4, "Reserved": 0}, 0x1B01,
         "00000064004A0000"),
    ],
)
def test_vesc_frames_match_the_documented_layout(name, node, signals, eid, data):
    frame = cf.vesc_frame(name, node, **signals)
    assert frame.arbitration_id == eid and bytes(frame.data).hex().upper() == data
    back = cf.decode(frame)
    assert back.name == name and back.node == node
    assert back.signals == pytest.approx(signals)


def test_servo_frames_round_trip_and_checksum_is_checked():
    frame = cf.servo_frame("SERVO_CMD", Angle=-12.34, Enable=1, Counter=5)
    assert frame.arbitration_id == 0x300 and not frame.is_extended_id
    assert cf.decode(frame).signals["Angle"] == pytest.approx(-12.34)
    bad = bytearray(frame.data)
    bad[0] ^= 0xFF
    with pytest.raises(cf.FrameError, match="checksum"):
        cf.decode(can.Message(arbitration_id=0x300, is_extended_id=False, data=bytes(bad)))


def test_garbage_frames_are_frame_errors():
    for msg in (
        can.Message(arbitration_id=0x555, is_extended_id=False, data=b"\x00"),
        can.Message(arbitration_id=0x117, is_extended_id=True, data=b"\x00"),  # too short
        can.Message(arbitration_id=0x7F0117, is_extended_id=True, data=b"\x00" * 4),
        can.Message(arbitration_id=0x300, is_extended_id=False, is_remote_frame=True),
        can.Message(is_error_frame=True),
    ):
        with pytest.raises(cf.FrameError):
            cf.decode(msg)


@given(st.data())
@settings(max_examples=examples(200), deadline=None)
def test_every_frame_packs_and_unpacks_bit_for_bit_as_cantools_does(data):
    """The layouts derived from the DBC against cantools' own coding, on every message."""
    for m in cf.database().messages:
        fields = cf._layout(m.name)
        assert fields is not None, m.name  # every frame of ours has plain integer fields
        raws = {s.name: data.draw(st.integers(-(1 << (s.length - 1)), (1 << (s.length - 1)) - 1)
                                  if s.is_signed else st.integers(0, (1 << s.length) - 1))
                for s in m.signals}
        scaled = {s.name: s.conversion.raw_to_scaled(raws[s.name], False) for s in m.signals}
        expected = bytes(m.encode(raws, scaling=False, strict=False))
        assert cf._pack(m, fields, scaled, strict=False) == expected, m.name
        decoded = m.decode(expected, decode_choices=False, scaling=True)
        assert cf._unpack(fields, expected) == pytest.approx(
            {k: float(v) for k, v in decoded.items()}, rel=0, abs=1e-12), m.name
