"""The mainframe's view of every CAV at once: who follows whom, the zones' coordinators and
baseline controllers. Pure; the mainframe process and the lockstep simulator both hold one.

A CAV's leader is the nearest car ahead in its lane: on the same path, or on another path on a
stretch both share (after a merge, a shared exit) — mapped along the stretch; a human-driven
car, who may stray from their path, is projected onto the CAV's path where it is.

Human-driven cars (`human: true`) are tracked like CAVs but never stepped: from `HORIZON_M`
before a zone entry until they have left it they are occupants of that zone's coordinator
(`track`), and every update re-checks the plans held there; a plan that no longer keeps clear
of them is flagged `broken` for its CAV's own thread to act on. CAVs that yield become
occupants too, so the others keep clear of them in turn.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterable
from dataclasses import replace
from typing import Literal

from mainframe.baselines import Baseline, ZoneCar, baseline_for
from mainframe.cav import CavCore, CavParams, Others
from mainframe.conflicts import relate
from mainframe.coordinator import Coordinator, PlanAnswer, PlanQuery
from mainframe.occupancy import Occupant, latest, window
from mainframe.scenario import Scenario
from minicity.errors import InputError

NS = 1_000_000_000
LANE_HALF_WIDTH = 0.06  # [m] a car this close to a path is in its lane
LOOK_AHEAD = 3.0  # [m] leaders further than this do not matter to IDM at these speeds
REAR_OVERHANG = 0.0125  # [m] rear axle → rear bumper
HORIZON_M = 2.0  # [m] a human car is an occupant of a zone from this far before its entry
FOLLOW_M = 1.5  # [m] a human car this close behind a CAV goes no faster than it can
HUMAN_MARGIN_M = 0.03  # [m] a CAV following a human car keeps this much more than IDM's s0
HOLD_BACK_M = 0.3  # [m] a yielding CAV stops this far (+ γ) short of a conflict point, and
# γ short of where its path comes within CLEARANCE of the other (side by side at a merge)


class World:
    """All CAVs, coordinators and baselines of one run; thread-safe where threads meet."""

    def __init__(self, scenario: Scenario, epoch_ns: int) -> None:
        self.scenario = scenario
        self.epoch_ns = epoch_ns
        road = scenario.road
        self.coordinators = {zid: Coordinator(z, scenario.limits, scenario.safety)
                             for zid, z in road.zones.items()}
        self.baselines: dict[str, Baseline] = {}
        if scenario.spec.controller == "baseline":
            self.baselines = {zid: baseline_for(road, z, scenario.idm)
                              for zid, z in road.zones.items()}
        self._zone_locks = {zid: threading.Lock() for zid in road.zones}
        self._shared: dict[tuple[str, str], list[tuple[float, float, float]]] = {}
        self._lane_cars: dict[str, list[CavCore]] = {}
        self._accel: dict[str, dict[str, float]] = {zid: {} for zid in road.zones}
        self.cavs: dict[str, CavCore] = {}
        self.humans = {v.id for v in scenario.spec.vehicles if v.human}  # the scenario's
        self._inside: set[tuple[str, str]] = set()  # (human, zone) it is in
        self._build(epoch_ns)

    def _build(self, epoch_ns: int) -> None:
        """CAVs at their staging points, released on the scenario's schedule.

        Cars that start in the same lane (their paths' first segment) queue there in release
        order: the first waits `stage_m` before its first zone entry, each later one further
        back by the distance the first covers at its entry speed until the later release;
        they all start together, so each reaches the entry at its own release time.
        """
        sc = self.scenario
        spec = sc.spec
        lanes: dict[str, list] = {}
        for v in spec.vehicles:
            lanes.setdefault(sc.road.paths[v.path].segments[0].id, []).append(v)
        for vehicles in lanes.values():
            vehicles.sort(key=lambda v: v.release_s)
            first = vehicles[0]
            start_s = first.release_s - 2.0 * spec.stage_m / first.entry_speed
            for v in vehicles:
                path = sc.road.paths[v.path]
                entry = min(z.paths[v.path].entry_s for z in sc.road.zones.values()
                            if v.path in z.paths)
                top = spec.limits.vmax if v.vmax is None else v.vmax
                params = CavParams(controller=spec.controller, vmin=spec.limits.vmin,
                                   vmax=top, passes=v.passes, lap_on=v.lap_on)
                if v.follow is not None:
                    params.follow = v.follow.leader
                    params.headway_s, params.standstill_m = (v.follow.headway_s,
                                                             v.follow.standstill_m)
                if v.disturbance is not None:
                    d = v.disturbance
                    params.dip = (epoch_ns + int(d.at_s * NS),
                                  epoch_ns + int((d.at_s + d.for_s) * NS), d.speed, d.decel)
                idm = sc.idm if sc.idm.v0 <= top else replace(sc.idm, v0=top)
                run_up = spec.stage_m + first.entry_speed * (v.release_s - first.release_s)
                stage_s = path.wrap(entry - params.front_offset - run_up)
                speed, start = first.entry_speed, start_s
                if v.start_s is not None:  # its own place: to the next zone ahead by release
                    stage_s, speed = v.start_s, v.entry_speed
                    ahead = [path.wrap(zp.entry_s - params.front_offset - stage_s)
                             for z in sc.road.zones.values() if (zp := z.paths.get(v.path))]
                    start = v.release_s - 2.0 * min(ahead) / speed
                if not path.closed and stage_s < 0.0:
                    raise InputError(sc.source, f"vehicles[{v.id}]", f"needs {-stage_s:.2f} m "
                                     f"more road before its first zone on path {v.path}")
                self.cavs[v.id] = CavCore(
                    v.id, v.path, sc.road, idm, params, epoch_ns=epoch_ns,
                    start_ns=epoch_ns + int(start * NS),
                    release_ns=epoch_ns + int(v.release_s * NS),
                    entry_speed=speed, stage_s=stage_s, s=stage_s,
                    mode="human" if v.human else "staged",
                )

    @property
    def first_start_s(self) -> float:
        """[s] relative to the epoch: when the first car starts (negative: before t = 0)."""
        return min((c.start_ns - self.epoch_ns) / NS for c in self.cavs.values())

    # --- what a CAV asks of the world ---------------------------------------------------
    def others(self, plan: object = None) -> Others:
        return Others(self.leader, plan or self.plan, self.exit, self.baseline_accel,
                      self.occupy, self.hold)

    # --- uncontrolled cars --------------------------------------------------------------
    def occupant(self, cav: CavCore, zone: str) -> Occupant | None:
        """`cav` as an occupant of `zone`, if it is within the horizon and not yet out."""
        zp = self.scenario.road.zones[zone].paths.get(cav.path_id)
        if zp is None:
            return None
        s = cav.front - zp.entry_s
        if cav.path.closed:  # within the horizon before the entry, else past it
            s %= cav.path.length
            if s > cav.path.length - HORIZON_M:
                s -= cav.path.length
        if not -HORIZON_M <= s <= zp.length + cav.params.length + self.scenario.safety.gamma:
            return None
        uncontrolled = cav.mode in ("human", "failed")
        since = 0.0 if uncontrolled else self._yield_priority(cav)
        floor = None
        if cav.mode == "human":  # behind a CAV it may keep no more than the CAV's vmin
            gap, lead = self.leader_car(cav)
            if lead is not None and lead.mode not in ("human", "failed") and gap < FOLLOW_M:
                floor = lead.params.vmin
        return Occupant(cav.id, cav.path_id, s, max(cav.v, 0.0),
                        (cav.pose_ns - self.epoch_ns) / NS, cav.params.length, since,
                        human=uncontrolled, v_floor=floor)

    def _yield_priority(self, cav: CavCore) -> float:
        """[s] when `cav` began to yield — or, if earlier, when a yielder queued behind it in
        its lane did: a car that blocks a yielder with priority has that priority, else the
        two could wait for each other through a third (it holds for the third, the third for
        the one behind it)."""
        since = cav.yield_since_ns
        for other in self.cavs.values():
            if other is not cav and other.mode == "yield" and self._queued_behind(other.id, cav):
                since = min(since, other.yield_since_ns)
        return (since - self.epoch_ns) / NS

    def track(self, human: CavCore) -> None:
        """Update a human car's occupancy of every zone on its path (and count its passes);
        flag broken plans."""
        if not human.pose_ns:
            return
        for zid in self.scenario.road.zones:
            occ = self.occupant(human, zid)
            self._count_pass(human, zid, occ)
            with self._zone_locks[zid]:
                coord = self.coordinators[zid]
                if occ is None:
                    coord.vacate(human.id)
                else:
                    coord.occupy(occ)
                broken = coord.violations()
            for vid in broken:
                self.cavs[vid].broken = True

    def _count_pass(self, human: CavCore, zone: str, occ: Occupant | None) -> None:
        """A human car's zone passes: each time its front leaves a zone it was in."""
        key = (human.id, zone)
        if occ is not None and 0.0 <= occ.s <= self.scenario.road.zones[zone].paths[
                human.path_id].length:
            self._inside.add(key)
        elif key in self._inside:
            self._inside.discard(key)
            human.passes_done += 1

    def progress(self) -> tuple[int, int]:
        """(done, total): CAVs parked (or lapping on, their route done) and the scenario's
        human cars through their passes, of the CAVs still under control and those human
        cars — a run ends at done = total."""
        done = total = 0
        for cav in self.cavs.values():
            if cav.id in self.humans:
                total += 1
                done += cav.passes_done >= cav.params.passes * len(cav.zones())
            elif cav.mode not in ("human", "failed"):
                total += 1
                done += cav.mode == "parked" or (  # a car that laps on, its route done
                    cav.params.lap_on and cav.passes_done >= cav.params.passes * len(cav.zones()))
        return done, total

    def take_over(self, cav: CavCore, mode: Literal["human", "failed"] = "human") -> None:
        """A station took `cav` over (its agent reports manual mode; from now on a human
        drives it), or its agent is gone (`failed`: the motor controller stops it on its own,
        or it rolls on): its plans go, and it is tracked as an occupant like a human car."""
        for zid in self.scenario.road.zones:
            with self._zone_locks[zid]:
                self.coordinators[zid].exit(cav.id)
        cav.mode, cav.plan = mode, None
        if mode == "human":
            cav.zone = None
        else:
            cav.failed_ns = cav.pose_ns
        self.track(cav)

    def hand_back(self, cav: CavCore, now_ns: int) -> None:
        """A failed car's agent is back: the mainframe drives it again, from rest where it
        stands. Inside a zone it yields to the exit; just before one it starts from rest on a
        new plan (fallback); elsewhere it cruises to its next planning point."""
        for zid in self.scenario.road.zones:
            with self._zone_locks[zid]:
                self.coordinators[zid].vacate(cav.id)
        cav.rejoin(now_ns)
        if cav.mode == "yield":
            self.occupy(cav.zone.zone, cav)  # type: ignore[union-attr]

    def occupy(self, zone: str, cav: CavCore) -> None:
        """A yielding CAV's state as an occupant of its zone; flags the plans it breaks."""
        occ = self.occupant(cav, zone)
        if occ is None:
            return
        with self._zone_locks[zone]:
            coord = self.coordinators[zone]
            coord.occupy(occ)
            broken = coord.violations()
        for vid in broken:
            self.cavs[vid].broken = True

    def hold(self, zone: str, cav: CavCore) -> float | None:
        """Path s (front bumper) where a yielding `cav` must stop: short of the nearest
        conflict point ahead that an occupant with priority (humans, then earlier yielders)
        may reach before `cav` can have cleared it."""
        me = self.occupant(cav, zone)
        if me is None:
            return None
        z = self.scenario.road.zones[zone]
        coord = self.coordinators[zone]
        env = coord.envelope  # the same assumptions the plans were made on
        with self._zone_locks[zone]:
            rivals = [o for o in coord.occupants  # ties (one tick) broken by vehicle id
                      if o.vehicle != cav.id and (o.human or (o.since, o.vehicle) < (
                          me.since, me.vehicle)) and not self._queued_behind(o.vehicle, cav)]
        sf = self.scenario.safety
        for con in sorted(z.conflicts_of(cav.path_id), key=lambda c: c.s_i):
            near = con.s_i if con.near_i is None else con.near_i  # a shallow merge: earlier
            stop_at = min(con.s_i - HOLD_BACK_M, near) - sf.gamma
            if me.s > stop_at:  # already that close to the other path: short of the point
                stop_at = con.s_i - HOLD_BACK_M - sf.gamma
            if con.kind == "diverge" or me.s > stop_at:
                continue  # behind it, or too late to stop for it: it goes on
            mine_to = me.t + latest(con.s_i + me.length + sf.gamma - me.s, me.v, env)
            for o in rivals:
                win = window(o, con.s_j, env, sf) if o.path == con.path_j else None
                if win is not None and win[0] <= mine_to and not self._held_back(
                        o.vehicle, cav, zone, con.s_j):
                    return z.paths[cav.path_id].entry_s + stop_at
        return None

    def _held_back(self, vehicle: str, cav: CavCore, zone: str, s_point: float) -> bool:
        """Whether `vehicle` is queued in its lane behind a yielding CAV that gives way to
        `cav` (or behind `cav` itself), still short of the point: it cannot come first.
        Without this a yielder holds for a human stuck behind a CAV that holds for it."""
        me = (self._yield_priority(cav), cav.id)
        seen: set[str] = set()
        car = self.cavs.get(vehicle)
        while car is not None and car.id not in seen:
            seen.add(car.id)
            lead = self.leader_car(car)[1]
            if lead is None:
                return False
            if lead is cav:
                return True
            if lead.mode == "yield" and (self._yield_priority(lead), lead.id) > me:
                occ = self.occupant(lead, zone)
                return occ is not None and occ.s < s_point
            if lead.mode != "human":
                return False
            car = lead
        return False

    def _queued_behind(self, vehicle: str, cav: CavCore) -> bool:
        """Whether `vehicle` follows `cav` in its lane: it can reach no point ahead of `cav`
        first, so `cav` must not hold for it (it would wait for a car that waits for it)."""
        other = self.cavs.get(vehicle)
        return other is not None and self.leader_car(other)[1] is cav

    def leader(self, cav: CavCore) -> tuple[float, float]:
        """(net gap [m], leader speed [m/s]) of the nearest car ahead in `cav`'s lane; behind
        a human-driven car `HUMAN_MARGIN_M` less, for it may brake at any time."""
        gap, lead = self.leader_car(cav)
        if lead is None:
            return gap, 0.0
        if lead.mode == "human":
            gap = max(0.0, gap - HUMAN_MARGIN_M)
        return gap, lead.v

    def leader_car(self, cav: CavCore) -> tuple[float, CavCore | None]:
        """(net gap [m], the car) of the nearest car ahead in `cav`'s lane (inf, None)."""
        best, lead = math.inf, None
        path = cav.path
        front = cav.s + cav.params.front_offset
        x, y, reach2 = cav.x, cav.y, LOOK_AHEAD * LOOK_AHEAD
        # a car ahead in the lane within LOOK_AHEAD is this near as the crow flies (a
        # margin for the poses' distance from their paths): the cheap test first
        far2 = (LOOK_AHEAD + cav.params.front_offset + REAR_OVERHANG + 0.1) ** 2
        for other in self._near(cav.path_id):
            if other is cav or not other.pose_ns:
                continue
            dx, dy = other.x - x, other.y - y
            if dx * dx + dy * dy > far2:
                continue
            if other.path_id == cav.path_id:
                s_other = other.s
            elif other.mode != "human":  # a CAV keeps to its path: where it shares this lane
                s_on = self._in_lane(cav.path_id, other.path_id, other.s)
                if s_on is None:
                    continue
                s_other = s_on
            else:  # a person may drive off their path: where the car is
                if dx * dx + dy * dy > reach2:
                    continue
                pr = path.project(other.x, other.y, other.yaw, hint=cav.s,
                                  window=(0.1, LOOK_AHEAD))
                if pr.distance > LANE_HALF_WIDTH or abs(pr.heading_error) > 0.6:
                    continue
                s_other = pr.s
            gap = path.delta(front, s_other - REAR_OVERHANG) if path.closed else (
                s_other - REAR_OVERHANG - front)
            if 0.0 <= gap + 0.05 and gap < best and gap < LOOK_AHEAD:
                best, lead = max(gap, 0.0), other
        return best, lead

    def _near(self, path: str) -> list[CavCore]:
        """The cars that can be in a lane of `path`: on it, on a path sharing a stretch of
        it, or driven by a person (who may be anywhere)."""
        cars = self._lane_cars.get(path)
        if cars is None:
            paths = {path} | {c.path_id for c in self.cavs.values() if c.path_id != path and
                              self._shared_with(path, c.path_id)}
            cars = self._lane_cars[path] = [c for c in self.cavs.values()
                                            if c.path_id in paths or c.id in self.humans]
        return cars

    def _shared_with(self, mine: str, theirs: str) -> list[tuple[float, float, float]]:
        key = (mine, theirs)
        shared = self._shared.get(key)
        if shared is None:
            paths = self.scenario.road.paths
            rel = relate(paths[mine], paths[theirs])
            shared = self._shared[key] = [(sh.s_a, sh.s_b, sh.length) for sh in rel.shared]
        return shared

    def _in_lane(self, mine: str, theirs: str, s: float) -> float | None:
        """Where a car at `s` on path `theirs` is on path `mine`, if that stretch of lane
        is both paths' (exact, and cheap: a city's 50 cars each look at most others within
        LOOK_AHEAD of them, 50 times a second)."""
        p, q = self.scenario.road.paths[mine], self.scenario.road.paths[theirs]
        for s_a, s_b, length in self._shared_with(mine, theirs):
            d = (s - s_b) % q.length if q.closed else s - s_b
            if -REAR_OVERHANG <= d <= length:
                return p.wrap(s_a + d)
        return None

    def plan(self, zone: str, query: PlanQuery) -> tuple[PlanAnswer, float]:
        """Plan in-process under the zone's lock; (answer, compute time in µs)."""
        with self._zone_locks[zone]:
            t = time.perf_counter()
            try:
                answer = self.coordinators[zone].plan(query)
            except ValueError as exc:  # out of FCFS order, already held: no plan, say why
                answer = PlanAnswer(query.vehicle, query.path, False, query.t0, 0.0, 0.0, 0.0,
                                    0.0, 0.0, "order", str(exc))
            return answer, (time.perf_counter() - t) * 1e6

    def exit(self, zone: str, vehicle: str) -> None:
        with self._zone_locks[zone]:
            self.coordinators[zone].exit(vehicle)

    def baseline_accel(self, zone: str, vehicle: str) -> float | None:
        with self._zone_locks[zone]:
            return self._accel[zone].get(vehicle)

    def step_baselines(self) -> None:
        """One step of every zone's baseline controller over the cars near it."""
        for zid, ctrl in self.baselines.items():
            zone = self.scenario.road.zones[zid]
            cars = list(self._zone_cars(zid, zone.paths))
            accel = ctrl.step(cars) if cars else {}
            with self._zone_locks[zid]:
                self._accel[zid] = accel

    def _zone_cars(self, zid: str, paths: Iterable[str]) -> Iterable[ZoneCar]:
        paths = set(paths)
        for cav in self.cavs.values():
            z = cav.zone
            if cav.path_id not in paths or z is None or z.zone != zid or not cav.pose_ns:
                continue
            s_local = -cav.ahead(z.entry)
            gap, v_lead = self.leader(cav)
            yield ZoneCar(cav.id, cav.path_id, s_local, cav.v, gap, v_lead, cav.params.length,
                          cav.idm.v0)

    def done(self) -> bool:
        done, total = self.progress()
        return done >= total
