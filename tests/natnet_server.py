"""A loopback OptiTrack (NatNet 3.1) server: a real protocol peer for the real client library.

Run as its own process (libmotioncapture's client blocks the GIL of whatever process it runs
in): `python tests/natnet_server.py --names Car07,Drone1 --rate 100`. It binds its command
socket on 127.0.0.1, answers NAT_CONNECT with server info (NatNet 3.1, its data port,
IsMulticast = 0) and NAT_REQUEST_MODELDEF with one rigid-body description per name, and once
a client has connected sends frames of data by unicast to 127.0.0.1:<data port>. Never
multicast. Body i moves like `mocap_bridge.truthgen.circle_pose(i, t)` at the frame's send
time; with `--untracked-every K` body 0 has its tracking-valid bit cleared in every K-th frame.
Prints one JSON line with its ports when ready, one with its counts when done.

Layout (little-endian), as HARDWARE.md and libmotioncapture's optitrack.cpp read it:
    frame:   u16 id=7, u16 nBytes, i32 frame, i32 nMarkerSets, i32 nOtherMarkers,
             i32 nRigidBodies × [i32 id, 3f pos, 4f quat (x y z w), f error, i16 params],
             i32 nSkeletons, i32 nLabeledMarkers, i32 nForcePlates, i32 nDevices,
             u32 timecode, u32 timecodeSub, f64 timestamp, 3 × u64 high-res stamps,
             i16 params, i32 end-of-data
"""

from __future__ import annotations

import argparse
import json
import socket
import struct
import sys
import time

from minicity.geometry import yaw_quaternion
from mocap_bridge.truthgen import circle_pose

NAT_CONNECT = 0
NAT_SERVERINFO = 1
NAT_REQUEST_MODELDEF = 4
NAT_MODELDEF = 5
NAT_FRAMEOFDATA = 7
NATNET_VERSION = (3, 1, 0, 0)
CLOCK_HZ = 1_000_000_000  # the high-res clock: nanoseconds
LOCALHOST = "127.0.0.1"


def server_info(data_port: int) -> bytes:
    """sServerDescription: name[256], app version[4], NatNet version[4], clock (u64),
    data port (u16), IsMulticast (bool), multicast group[4]."""
    body = (
        b"minicity-natnet-test".ljust(256, b"\0")
        + bytes(NATNET_VERSION)
        + bytes(NATNET_VERSION)
        + struct.pack("<QH?4s", CLOCK_HZ, data_port, False, bytes(4))
    )
    return struct.pack("<HH", NAT_SERVERINFO, len(body)) + body


def model_def(names: list[str]) -> bytes:
    """One rigid-body dataset (type 1) per name: name, id, parent, offset, no markers."""
    sets = b""
    for i, name in enumerate(names):
        sets += struct.pack("<i", 1) + name.encode() + b"\0"
        sets += struct.pack("<ii3fi", i + 1, -1, 0.0, 0.0, 0.0, 0)
    body = struct.pack("<i", len(names)) + sets
    return struct.pack("<HH", NAT_MODELDEF, len(body)) + body


def frame_of_data(number: int, bodies: list[tuple[int, tuple[float, ...], bool]],
                  stamp_ns: int) -> bytes:
    """A NatNet 3.1 frame: (id, (x, y, z, qx, qy, qz, qw), tracked) per rigid body."""
    p = struct.pack("<iii", number, 0, 0)  # frame, marker sets, other markers
    p += struct.pack("<i", len(bodies))
    for body_id, pose, tracked in bodies:
        p += struct.pack("<i7ffh", body_id, *pose, 0.0002, 1 if tracked else 0)
    p += struct.pack("<iiii", 0, 0, 0, 0)  # skeletons, labeled markers, force plates, devices
    p += struct.pack("<IId", 0, 0, stamp_ns * 1e-9)
    p += struct.pack("<QQQ", stamp_ns, stamp_ns, stamp_ns)  # exposure, received, transmit
    p += struct.pack("<hi", 0, 0)
    return struct.pack("<HH", NAT_FRAMEOFDATA, len(p)) + p


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LOCALHOST, 0))
        return int(s.getsockname()[1])


def _follow_truth(bodies: list[str]) -> dict[str, tuple[float, float, float]]:
    """The latest (x, y, yaw) of each body's ground truth, kept up to date from the link."""
    latest: dict[str, tuple[float, float, float]] = {}
    if not bodies:
        return latest
    from minicity.config import link_config
    from minicity.link import Link
    from schemas.keys import TRUTH

    link = Link(link_config(), "natnet", "server", follow_faults=False)
    for body in bodies:
        link.subscribe(TRUTH, lambda t: latest.__setitem__(t.body, (t.x, t.y, t.yaw)), body=body)
    return latest


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--names", default="Car07", help="comma-separated rigid-body names")
    ap.add_argument("--command-port", type=int, default=0, help="0: any free port")
    ap.add_argument("--data-port", type=int, default=0, help="0: any free port")
    ap.add_argument("--rate", type=float, default=100.0, help="frames/s")
    ap.add_argument("--speed", type=float, default=0.5, help="[m/s] on the circles")
    ap.add_argument("--untracked-every", type=int, default=0, help="body 0 untracked every K")
    ap.add_argument("--duration", type=float, default=30.0, help="[s] of streaming, then exit")
    ap.add_argument("--from-truth", metavar="BODY", action="append", default=[],
                    help="body i (in order) is the ground truth of emulated BODY (Zenoh "
                         "truth/BODY, on the link the MINICITY_* variables name): a stand-in "
                         "for a physical car seen by the cameras; repeatable")
    args = ap.parse_args(argv)
    names = args.names.split(",")
    truth = _follow_truth(args.from_truth)
    data_port = args.data_port or free_udp_port()
    cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cmd.bind((LOCALHOST, args.command_port))
    cmd.settimeout(0.002)
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    print(json.dumps({"ready": True, "command_port": cmd.getsockname()[1],
                      "data_port": data_port}), flush=True)
    counts = {"connects": 0, "modeldefs": 0, "frames": 0, "untracked": 0}
    period = 1.0 / args.rate
    streaming_since: float | None = None
    number = 0
    next_due = time.monotonic()
    while streaming_since is None or time.monotonic() - streaming_since < args.duration:
        try:
            request, peer = cmd.recvfrom(65536)
            message_id = struct.unpack_from("<H", request)[0] if len(request) >= 2 else -1
            if message_id == NAT_CONNECT:
                counts["connects"] += 1
                cmd.sendto(server_info(data_port), peer)
                if streaming_since is None:
                    streaming_since = time.monotonic()
            elif message_id == NAT_REQUEST_MODELDEF:
                counts["modeldefs"] += 1
                cmd.sendto(model_def(names), peer)
        except TimeoutError:
            pass
        now = time.monotonic()
        if streaming_since is None or now < next_due:
            continue
        next_due += period
        if next_due < now:
            next_due = now + period
        number += 1
        stamp_ns = time.time_ns()
        bodies = []
        for i in range(len(names)):
            if i < len(args.from_truth):
                seen = truth.get(args.from_truth[i])
                if seen is None:
                    continue  # not seen yet: left out of the frame, as cameras do
                x, y, yaw = seen
            else:
                x, y, yaw, _ = circle_pose(i, stamp_ns * 1e-9, speed=args.speed)
            tracked = not (i == 0 and args.untracked_every and number % args.untracked_every == 0)
            counts["untracked"] += not tracked
            bodies.append((i + 1, (x, y, 0.1 * i, *yaw_quaternion(yaw)), tracked))
        out.sendto(frame_of_data(number, bodies, stamp_ns), (LOCALHOST, data_port))
        counts["frames"] += 1
    print(json.dumps(counts), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
