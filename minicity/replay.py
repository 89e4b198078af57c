"""`minicity replay IN.mcap [--rate X]`: republish a recording with its original timing.

Messages go out in log-time order on their recorded keys (optionally moved to another prefix),
bytes unchanged, paced so that gaps between them are the recorded gaps divided by the rate.
Liveliness channels are history, not data: they are skipped.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from collections.abc import Iterator
from pathlib import Path

from mcap.exceptions import McapError

from minicity import runlog
from minicity.arguments import Real, in_file
from minicity.config import add_link_args, link_config
from minicity.errors import InputError
from minicity.link import Link
from minicity.mcaplog import LIVELINESS_SCHEMA
from minicity.shell import setup_logging, stop_event

log = logging.getLogger("minicity.replay")


def recorded_prefix(path: str | Path) -> str | None:
    """The key prefix the recorder wrote in the log's metadata."""
    return (runlog.metadata(path, "minicity") or {}).get("prefix")


def recorded(path: str | Path) -> Iterator[tuple[str, int, bytes]]:
    """(key, log_time_ns, payload) of every data message in log-time order (every part)."""
    for schema, channel, message in runlog.messages(path):
        if schema is not None and schema.name == LIVELINESS_SCHEMA:
            continue
        yield channel.topic, message.log_time, message.data


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", type=in_file, metavar="IN.mcap")
    parser.add_argument("--rate", type=Real(above=0, hi=1000), default=1.0,
                        help="speed factor (2 = twice as fast)")
    parser.add_argument("--to-prefix", metavar="P", help="republish under prefix P instead")
    parser.add_argument("--id", default=f"replay{os.getpid()}", help="process id on the link")
    add_link_args(parser)


def run(args: argparse.Namespace) -> int:
    setup_logging()
    stop = stop_event()
    cfg = link_config(args)
    sent = 0
    try:
        old_prefix = recorded_prefix(args.input) if args.to_prefix else None
    except McapError as exc:
        raise InputError(args.input, "", f"not a readable MCAP file: {exc}") from None
    with Link(cfg, "replay", args.id) as link:
        link.ready()
        start_wall = time.monotonic()
        start_log: int | None = None
        try:
            for key, log_ns, payload in recorded(args.input):
                if stop.is_set():
                    break
                if start_log is None:
                    start_log = log_ns
                due = start_wall + (log_ns - start_log) / 1e9 / args.rate
                wait = due - time.monotonic()
                if wait > 0 and stop.wait(wait):
                    break
                if old_prefix and key.startswith(old_prefix + "/"):
                    key = args.to_prefix + key[len(old_prefix) :]
                link.put_raw(key, payload)
                sent += 1
        except McapError as exc:
            raise InputError(args.input, "", f"not a readable MCAP file: {exc}") from None
    log.info("replayed %d messages from %s", sent, args.input)
    return 0
