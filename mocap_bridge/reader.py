"""The reader process: libmotioncapture's blocking calls, away from the bridge's threads.

`motioncapture.connect()` and `waitForNextFrame()` block without releasing the GIL (see
HARDWARE.md): in the bridge's own process they would stall its Zenoh callbacks and its
clock. So the bridge starts this module as a child (`python -m mocap_bridge.reader`) with one
end of a Unix SEQPACKET socket pair; the child connects, then sends one message per frame:
its receipt time and every body the library reports (the library leaves untracked bodies
out). The child dies with its parent (PR_SET_PDEATHSIG) and exits when the socket closes.

The library prints to stdout; the parent points the child's stdout at its own stderr, so
nothing the library says can be mistaken for the bridge's output.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import signal
import socket
import sys
import time
from typing import Literal

import msgspec

from minicity.arguments import Integer

_PR_SET_PDEATHSIG = 1
MAX_MESSAGE_BYTES = 1 << 20  # a frame of 1000 bodies is ~60 kB


class ReaderStatus(msgspec.Struct, tag="status", array_like=True):
    state: Literal["connecting", "connected", "error"]
    detail: str = ""


class ReaderFrame(msgspec.Struct, tag="frame", array_like=True):
    recv_ns: int  # Unix time the library handed the frame over
    bodies: list[tuple[str, float, float, float, float, float, float, float]]  # name, xyz, xyzw


ReaderMessage = ReaderStatus | ReaderFrame

encode = msgspec.msgpack.Encoder().encode
decoder = msgspec.msgpack.Decoder(ReaderMessage)


def die_with_parent() -> None:
    """Have the kernel SIGKILL this process when the bridge that started it dies."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def read(sock: socket.socket, system_type: str, options: dict[str, str]) -> int:
    """Connect and stream frames into `sock` until it closes; the exit code."""
    import motioncapture  # only here: the bridge process never loads the library

    sock.send(encode(ReaderStatus("connecting", f"{system_type} {options}")))
    try:
        mc = motioncapture.connect(system_type, options)
    except (RuntimeError, ValueError) as exc:
        sock.send(encode(ReaderStatus("error", f"{type(exc).__name__}: {exc}")))
        return 1
    sock.send(encode(ReaderStatus("connected")))
    while True:
        mc.waitForNextFrame()
        recv_ns = time.time_ns()
        bodies = []
        for name, rb in mc.rigidBodies.items():
            p, q = rb.position, rb.rotation
            bodies.append(
                (name, float(p[0]), float(p[1]), float(p[2]), q.x, q.y, q.z, q.w)
            )
        try:
            sock.send(encode(ReaderFrame(recv_ns, bodies)))
        except OSError:  # the bridge closed its end: done
            return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mocap_bridge.reader")
    parser.add_argument("--fd", type=Integer(0), required=True, help="SEQPACKET socket to send on")
    parser.add_argument("--type", required=True, help="motioncapture backend")
    parser.add_argument("--options", default="{}", help="backend options as a JSON object")
    args = parser.parse_args(argv)
    die_with_parent()
    options = {str(k): str(v) for k, v in json.loads(args.options).items()}
    with socket.socket(fileno=args.fd) as sock:
        try:
            return read(sock, args.type, options)
        except OSError:
            return 0  # the bridge went away while we connected


if __name__ == "__main__":
    sys.exit(main())
