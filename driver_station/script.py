"""The scripted human in the station's seat: what it may do when. Pure.

It drives only while it sees its own car (a pose at most `SEEN_MAX_AGE_NS` old; blind, it
brakes), only from its start — at once, or `start_s` after the run's epoch when it waits for a
run — and only among the cars it currently sees. Its path is the one given, or the one its
car's first pose matches best.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from driver_station.human import Decision, HumanDriver, HumanParams, Seen
from driver_station.recorded import SpeedProfile
from driver_station.right_of_way import RightOfWay
from driver_station.tracks import BodyState, car_id
from mainframe.roadmap import RoadMap

NS = 1_000_000_000
SEEN_MAX_AGE_NS = 300_000_000  # [ns] cars (and the own one) unseen for longer are not seen


@dataclass(frozen=True, slots=True)
class Seat:
    """What the station sends for the scripted driver this period."""

    speed: float  # [m/s]
    steer: float  # [rad]
    deadman: bool  # false: brake (blind, or not started yet)


@dataclass(slots=True)
class ScriptedSeat:
    road: RoadMap
    params: HumanParams
    seed: int
    own_body: str
    path: str | None = None  # None: matched from the first pose
    start_s: float | None = None  # wait for a run, drive from its epoch + this [s]
    replay: SpeedProfile | None = None  # a person's recorded speed wish, driven again
    give_way_to: frozenset[str] = frozenset()  # the other human-driven cars' ids
    epoch_ns: int | None = None  # the run's epoch, once it started
    driver: HumanDriver | None = None
    decision: Decision | None = None
    _steer: float = field(default=0.0)
    _first_ns: int | None = None

    def __post_init__(self) -> None:
        if self.path is not None:
            self.driver = self._driver(self.path)

    def _driver(self, path: str) -> HumanDriver:
        return HumanDriver(self.road.paths[path], self.params, self.seed,
                           right_of_way=RightOfWay(self.road, path, self.params.gap_accept_s,
                                                   self.give_way_to))

    def _since(self, now_ns: int) -> float | None:
        """[s] since it started driving (None: not yet; without a start, since its first
        step)."""
        if self.start_s is None:
            if self._first_ns is None:
                self._first_ns = now_ns
            return (now_ns - self._first_ns) / NS
        if self.epoch_ns is None:
            return None
        since = (now_ns - self.epoch_ns) / NS - self.start_s
        return since if since >= 0.0 else None

    def started(self, now_ns: int) -> bool:
        if self.start_s is None:
            return True
        return self.epoch_ns is not None and now_ns >= self.epoch_ns + self.start_s * NS

    def step(self, now_ns: int, bodies: list[BodyState]) -> Seat:
        own = next((b for b in bodies if b.body == self.own_body), None)
        if own is None or now_ns - own.t_ns > SEEN_MAX_AGE_NS:
            self.decision = None
            return Seat(0.0, self._steer, False)  # blind: brake, wheel held where it was
        if self.driver is None:
            self.path, _ = self.road.match(own.x, own.y, own.yaw)
            self.driver = self._driver(self.path)
        others = [Seen(cid, b.x, b.y, b.yaw, b.v) for b in bodies
                  if b.body != self.own_body and now_ns - b.t_ns <= SEEN_MAX_AGE_NS
                  and (cid := car_id(b.body)) is not None]
        me = Seen(car_id(own.body) or own.body, own.x, own.y, own.yaw, own.v)
        desired = None
        if self.replay is not None:
            since = self._since(now_ns)
            desired = self.replay.at(since) if since is not None else 0.0
        d = self.driver.step(now_ns / NS, me, others, desired)
        self.decision = d
        self._steer = d.steer
        if not self.started(now_ns):
            self.driver.speed = 0.0  # it pulls away from rest when its time comes
            return Seat(0.0, d.steer, False)
        return Seat(d.speed, d.steer, True)
