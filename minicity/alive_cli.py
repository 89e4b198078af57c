"""`minicity alive [--watch]`: which processes are on the link (their liveliness tokens)."""

from __future__ import annotations

import argparse
import os
import time

from minicity.config import add_link_args, tool_config
from minicity.link import Link
from minicity.shell import stop_event


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--kind", help="only processes of this kind (e.g. agent)")
    parser.add_argument("--watch", action="store_true", help="keep printing changes")
    add_link_args(parser)


def run(args: argparse.Namespace) -> int:
    with Link(tool_config(args), "cli", f"alive{os.getpid()}", follow_faults=False) as link:
        if not args.watch:
            for kind, id in sorted(link.alive(args.kind)):
                print(f"{kind}/{id}")
            return 0
        stop = stop_event()

        def show(kind: str, id: str, alive: bool) -> None:
            print(f"{time.strftime('%H:%M:%S')} {'+' if alive else '-'} {kind}/{id}", flush=True)

        link.watch_alive(show, args.kind)
        stop.wait()
    return 0
