"""A drone's delivery mission as the mainframe flies it, one step at a time on its clock.

Take off once the drone's agent hears us and its autopilot link is up; once the car it
delivers to has a zone plan, pick a point and time on that plan (`mainframe.delivery`), and
when the take-off has completed, send the drone to land on the car there. Each `step` looks
at what the drone's agent answered and moves on; it never waits, so the same mission runs on
the wall clock (hil) and on a virtual one (sim).
"""

from __future__ import annotations

import logging
from typing import Literal

from drones.client import CommandHandle, DroneClient
from mainframe.cav import NS, CavCore
from mainframe.delivery import DroneModel, Rendezvous, rendezvous
from mainframe.scenario import DroneSpec

log = logging.getLogger("minicity.mainframe")
READY_S = 30.0  # [s] for the agent and its autopilot link
TAKEOFF_S = 30.0  # [s] for the take-off to complete
DELIVERY_S = 60.0  # [s] for the landing on the car to end
STEP_NS = 50_000_000  # how often a mission looks (20 Hz)

State = Literal["ready", "takeoff", "meet", "climb", "deliver", "done"]


class Mission:
    def __init__(self, drone: DroneSpec, client: DroneClient, car: CavCore | None,
                 now_ns: int) -> None:
        self.drone = drone
        self.client = client
        self.car = car
        self.state: State = "ready"
        self.since_ns = now_ns
        self.takeoff: CommandHandle | None = None
        self.meet: Rendezvous | None = None
        self.delivery: CommandHandle | None = None
        self._airborne = DroneModel(takeoff_s=0.0)

    def _to(self, state: State, now_ns: int) -> None:
        self.state, self.since_ns = state, now_ns

    def _late(self, now_ns: int, limit_s: float, what: str) -> bool:
        if now_ns - self.since_ns <= limit_s * NS:
            return False
        log.error("drone %s: %s in %.0f s", self.drone.id, what, limit_s)
        self._to("done", now_ns)
        return True

    def step(self, now_ns: int) -> None:
        """Move on as far as the answers so far allow."""
        d, c = self.drone, self.client
        if self.state == "ready":
            if c.ready():
                self.takeoff = c.takeoff(d.height)
                self._to("meet" if self.car is not None else "done", now_ns)
            else:
                self._late(now_ns, READY_S, "no agent with a live autopilot link")
        elif self.state == "meet":
            plan = self.car.plan if self.car is not None else None
            if plan is not None:
                self.meet = rendezvous(plan, self.car.path, (d.x, d.y), now_ns, self._airborne)
                if self.meet is not None:
                    self._to("climb", now_ns)
        elif self.state == "climb":
            assert self.takeoff is not None and self.meet is not None
            final = self.takeoff.final()
            if final is None:
                self._late(now_ns, TAKEOFF_S, "take-off not finished")
            elif final.outcome != "completed":
                log.error("drone %s: take-off %s", d.id, self.takeoff.reason)
                self._to("done", now_ns)
            else:
                m = self.meet
                log.info("drone %s meets car %s at (%.2f, %.2f) in %.1f s", d.id,
                         self.car.id if self.car else "", m.x, m.y, (m.t_ns - now_ns) / NS)
                self.delivery = c.land_on_car(f"car{d.deliver_to}", m.x, m.y, m.t_ns)
                self._to("deliver", now_ns)
        elif self.state == "deliver":
            assert self.delivery is not None
            final = self.delivery.final()
            if final is not None:
                log.info("drone %s: delivery %s %s", d.id, final.outcome, final.reason)
                self._to("done", now_ns)
            else:
                self._late(now_ns, DELIVERY_S, "no outcome of the delivery")
