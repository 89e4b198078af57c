"""`minicity router --listen tcp/127.0.0.1:7447`: a Zenoh router written in Python.

No `zenohd` binary exists here, so a Python session in router mode is the lab's meeting point:
peers and clients on other machines connect to it. It is also a full minicity node, so it holds
the current fault rule set for processes that join later.
"""

from __future__ import annotations

import argparse
import logging
import os

from minicity.config import DEFAULT_ROUTER, add_link_args, link_config
from minicity.link import Link
from minicity.shell import setup_logging, stop_event

log = logging.getLogger("minicity.router")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--id", default=f"router{os.getpid()}", help="process id on the link")
    add_link_args(parser)


def run(args: argparse.Namespace) -> int:
    setup_logging()
    stop = stop_event()
    if not (args.link_config or os.environ.get("MINICITY_LINK_CONFIG")):
        if args.listen is None:  # no file: listen where the lab's processes look first
            args.listen = [DEFAULT_ROUTER]
        if args.connect is None:
            args.connect = []
    args.mode = "router"
    cfg = link_config(args)
    with Link(cfg, "router", args.id) as link:
        link.ready()
        log.info("router %s listening on %s", link.node, ", ".join(cfg.listen))
        stop.wait()
    return 0
