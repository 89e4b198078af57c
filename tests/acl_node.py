"""A process for the access-control tests: `sub CONFIG` counts what reaches car 7 (manual
commands, references, e-stops, every car's V2V state) by sender and prints it as JSON on
SIGTERM; `pub CONFIG KIND ID WHAT` sends 20 messages of WHAT (manual7, reference7, estop,
v2v<car>) as that process."""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from collections import Counter

from minicity.config import LinkConfig, load_file
from minicity.errors import LinkError
from minicity.link import Link
from schemas.keys import ESTOP, MANUAL, REFERENCE, V2V
from schemas.vehicle import EStop, ManualCommand, SpeedRef, V2VState


def main() -> int:
    action, config = sys.argv[1], load_file(sys.argv[2], LinkConfig)
    try:
        if action == "sub":
            return subscribe(config)
        return publish(config, sys.argv[3], sys.argv[4], sys.argv[5])
    except LinkError as exc:
        print(f"refused: {exc}", file=sys.stderr)
        return 3


def subscribe(config: LinkConfig) -> int:
    got: Counter[str] = Counter()
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    with Link(config, "agent", "7") as link:
        for topic, params in ((MANUAL, {"car": "7"}), (REFERENCE, {"car": "7"}), (ESTOP, {}),
                              (V2V, {})):
            link.subscribe(topic, lambda m, t=topic.pattern: got.update(
                [f"{t}<-{m.header.source}"]), **params)
        link.ready()
        print("ready", flush=True)
        done.wait()
    print(json.dumps(dict(got)), flush=True)
    return 0


def publish(config: LinkConfig, kind: str, id_: str, what: str) -> int:
    with Link(config, kind, id_) as link:
        if what == "manual7":
            pub = link.publisher(MANUAL, car="7")
            make = lambda: ManualCommand(pub.header(), "7", id_, 0.1, 0.0, True)  # noqa: E731
        elif what == "reference7":
            pub = link.publisher(REFERENCE, car="7")
            make = lambda: SpeedRef(pub.header(), time.time_ns(), time.time_ns() + 10**9,  # noqa: E731
                                    "P1", 0.2)
        elif what.startswith("v2v"):  # a car's V2V state, as the car it names
            car = what[3:]
            pub = link.publisher(V2V, car=car)
            make = lambda: V2VState(pub.header(), car, "P1", 1.0, 0.3, 0.0)  # noqa: E731
        else:
            pub = link.publisher(ESTOP)
            make = lambda: EStop(pub.header(), False, "test")  # noqa: E731
        time.sleep(0.5)  # the subscriber's declaration reaches us through the router
        for _ in range(20):
            pub.put(make())
            time.sleep(0.02)
        time.sleep(0.3)
    print("sent 20", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
