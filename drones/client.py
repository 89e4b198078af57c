"""Commanding a drone's aerial agent over Zenoh: send a command, follow its fate.

    with Link(cfg, "mainframe", "0") as link:
        drone = DroneClient(link, "3")
        drone.wait_ready(10.0)                      # the agent hears us, its autopilot is up
        drone.takeoff(1.0).wait(30.0)               # → CommandResult, outcome "completed"
        meet = drone.land_on_car("car2", x, y, t_ns)
        if not meet.accepted(1.0):                  # refused: meet.reason says why
            ...
        result = meet.wait(60.0)                    # completed (error_m, wait_s, flight_s) or
                                                    # failed (reason) or canceled
        drone.status                                # the last DroneStatus (10 Hz)

Commands go out on `drone/<id>/command`; the agent answers on `drone/<id>/result` (`accepted`
or `refused` at once, then `completed`, `failed` or `canceled`). Every command carries an id
unique to this client; results are matched by it.
"""

from __future__ import annotations

import itertools
import threading
import time
from typing import Any

from minicity.link import Link
from schemas.aerial import (
    CommandResult,
    DroneCommand,
    DroneStatus,
    Follow,
    GoTo,
    Hold,
    Land,
    LandOnCar,
    Return,
    TakeOff,
)
from schemas.keys import DRONE_COMMAND, DRONE_RESULT, DRONE_STATUS

FINAL = ("refused", "completed", "failed", "canceled")


class CommandHandle:
    """One command's results as they arrive."""

    def __init__(self, cmd: DroneCommand) -> None:
        self.cmd = cmd
        self.results: list[CommandResult] = []
        self._changed = threading.Condition()

    @property
    def id(self) -> str:
        return self.cmd.id

    def _add(self, result: CommandResult) -> None:
        with self._changed:
            self.results.append(result)
            self._changed.notify_all()

    def _wait(self, outcomes: tuple[str, ...], timeout_s: float) -> CommandResult | None:
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while True:
                for r in self.results:
                    if r.outcome in outcomes:
                        return r
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._changed.wait(left)

    def accepted(self, timeout_s: float = 1.0) -> bool:
        """True once accepted; False if refused; TimeoutError if the agent did not answer."""
        r = self._wait(("accepted", "refused"), timeout_s)
        if r is None:
            raise TimeoutError(f"no answer to {self.cmd.id} in {timeout_s} s")
        return r.outcome == "accepted"

    @property
    def reason(self) -> str:
        return next((r.reason for r in reversed(self.results) if r.reason), "")

    def final(self) -> CommandResult | None:
        """The last word on this command, if it came."""
        return next((r for r in self.results if r.outcome in FINAL), None)

    def wait(self, timeout_s: float) -> CommandResult:
        """The final result; TimeoutError if it did not come in time."""
        r = self._wait(FINAL, timeout_s)
        if r is None:
            raise TimeoutError(f"{self.cmd.id} not finished in {timeout_s} s "
                               f"(so far: {[x.outcome for x in self.results]})")
        return r


class DroneClient:
    """Commands for one drone, through a `Link` the caller owns."""

    def __init__(self, link: Link, drone: str) -> None:
        self.link = link
        self.drone = drone
        self.status: DroneStatus | None = None
        self._pub = link.publisher(DRONE_COMMAND, drone=drone)
        self._handles: dict[str, CommandHandle] = {}
        self._lock = threading.Lock()
        self._counter = itertools.count(1)
        # unique to this client's start (the ms of its clock): one restarted, or another
        # process of the same name, does not take the old one's results for its own
        self._prefix = f"{link.kind}.{link.id}.{link.clock.now_ns() // 1_000_000 % 100_000}"
        link.subscribe(DRONE_RESULT, self._on_result, drone=drone)
        link.subscribe(DRONE_STATUS, self._on_status, drone=drone)

    def _on_result(self, result: CommandResult) -> None:
        with self._lock:
            handle = self._handles.get(result.id)
        if handle is not None:
            handle._add(result)

    def _on_status(self, status: DroneStatus) -> None:
        self.status = status

    def ready(self) -> bool:
        """Whether the agent hears this client and reports a live autopilot link (now)."""
        return self._pub.matched() and self.status is not None and self.status.link_ok

    def wait_ready(self, timeout_s: float = 10.0) -> None:
        """Until the agent hears this client and reports a live autopilot link."""
        deadline = time.monotonic() + timeout_s
        if not self._pub.wait_matched(timeout_s):
            raise TimeoutError(f"no aerial agent listens for drone {self.drone}")
        while self.status is None or not self.status.link_ok:
            if time.monotonic() > deadline:
                raise TimeoutError(f"drone {self.drone}: no autopilot link in {timeout_s} s")
            time.sleep(0.02)

    def new_id(self) -> str:
        return f"{self._prefix}.{next(self._counter)}"

    def send(self, cmd: DroneCommand) -> CommandHandle:
        handle = CommandHandle(cmd)
        with self._lock:
            self._handles[cmd.id] = handle
        self._pub.put(cmd)
        return handle

    def _header(self) -> Any:
        return self._pub.header()

    def takeoff(self, height: float = 1.0) -> CommandHandle:
        return self.send(TakeOff(self._header(), self.new_id(), height))

    def goto(self, x: float, y: float, z: float, yaw: float | None = None,
             tolerance: float = 0.03) -> CommandHandle:
        return self.send(GoTo(self._header(), self.new_id(), x, y, z, yaw, tolerance))

    def follow(self, body: str, dx: float = 0.0, dy: float = 0.0, dz: float = 0.5,
               duration_s: float = 0.0) -> CommandHandle:
        return self.send(Follow(self._header(), self.new_id(), body, dx, dy, dz, duration_s))

    def land(self, x: float | None = None, y: float | None = None) -> CommandHandle:
        return self.send(Land(self._header(), self.new_id(), x, y))

    def land_on_car(self, car: str, x: float, y: float, t_ns: int, **options: float
                    ) -> CommandHandle:
        """options: approach_height, contact_height, tolerance, capture_radius, window_s,
        hold_s (see schemas.aerial.LandOnCar)."""
        return self.send(LandOnCar(self._header(), self.new_id(), car, x, y, t_ns, **options))

    def return_home(self) -> CommandHandle:
        return self.send(Return(self._header(), self.new_id()))

    def hold(self) -> CommandHandle:
        return self.send(Hold(self._header(), self.new_id()))
