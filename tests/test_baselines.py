"""The paper's baselines, stepped on the shipped maps: yield signs and the four-way stop."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from mainframe.baselines import (
    AT_LINE,
    PAST_LINE,
    STOPPED,
    FourWayStop,
    YieldSign,
    ZoneCar,
    baseline_for,
    in_merging_zone,
    queue_joins,
)
from mainframe.mapfile import load_map
from mainframe.zone import Zone

DT = 0.01  # [s] control period
LENGTH = 0.1  # [m]


def _with_gaps(cars: list[ZoneCar], shared_from: dict[str, float]) -> list[ZoneCar]:
    """Each car's gap to the nearest car ahead in its lane.

    Cars on one path share a lane; cars on different paths share it once both are past
    `shared_from[path]`, the zone-local s where that path joins the shared lane (positions
    on it are compared from there).
    """
    def along(c: ZoneCar) -> float:
        return c.s - shared_from.get(c.path, 0.0)

    out = []
    for c in cars:
        ahead = [o for o in cars if o.id != c.id and (
            (o.path == c.path and o.s > c.s)
            or (o.path != c.path and along(o) > along(c)
                and o.s >= shared_from.get(o.path, math.inf)
                and c.s >= shared_from.get(c.path, math.inf) - 0.5))]
        lead = min(ahead, key=along, default=None)
        out.append(replace(c, gap=math.inf, v_lead=0.0) if lead is None else
                   replace(c, gap=along(lead) - lead.length - along(c), v_lead=lead.v))
    return out


def _step(cars: list[ZoneCar], acc: dict[str, float]) -> list[ZoneCar]:
    out = []
    for c in cars:
        v = max(c.v + acc[c.id] * DT, 0.0)
        out.append(replace(c, v=v, s=c.s + v * DT))
    return out


def _run(zone: Zone, ctrl: YieldSign | FourWayStop, cars: list[ZoneCar], seconds: float,
         shared_from: dict[str, float] | None = None) -> list[list[ZoneCar]]:
    """Step until every car has left the zone; the states seen at each step."""
    history = []
    for _ in range(int(seconds / DT)):
        cars = [c for c in cars if c.s - c.length <= zone.paths[c.path].length]
        if not cars:
            break
        cars = _with_gaps(cars, shared_from or {})
        history.append(cars)
        cars = _step(cars, ctrl.step(cars))
    return history


def _car(cid: str, path: str, s: float, v: float) -> ZoneCar:
    return ZoneCar(cid, path, s, v, length=LENGTH)


# ---- yield sign ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def merge_zone() -> Zone:
    return load_map("merge").zones["merge"]


def test_may_go_only_when_clear(merge_zone: Zone) -> None:
    ctrl = YieldSign(merge_zone)
    main, ramp = merge_zone.paths["main"], merge_zone.paths["ramp"]
    waiting = _car("r", "ramp", ramp.stop_line or 0.0, 0.0)
    mz0 = main.merging_zone[0]
    assert ctrl.may_go(waiting, [waiting])
    assert not ctrl.may_go(waiting, [waiting, _car("m", "main", mz0 - 0.3, 0.5)])  # near
    assert ctrl.may_go(waiting, [waiting, _car("m", "main", mz0 - 3.0, 0.5)])  # far enough
    assert not ctrl.may_go(waiting, [waiting, _car("m", "main", mz0 + 0.2, 0.5)])  # inside
    past = main.merging_zone[1] + LENGTH + 0.01
    assert ctrl.may_go(waiting, [waiting, _car("m", "main", past, 0.5)])  # gone by
    # a second ramp car waiting behind is no reason to wait
    assert ctrl.may_go(waiting, [waiting, _car("r2", "ramp", waiting.s - 0.3, 0.0)])


def test_two_yield_lines_whose_paths_cross_let_one_car_go_at_a_time() -> None:
    """The city's junctions: two blocks' turns cross, both behind yield lines. Both cars at
    their lines with the zone clear: the nearer goes, the other waits until it is out (the
    50-car baseline city collided there when both went in one step)."""
    zone = load_map("city").zones["t_ne"]
    ctrl = YieldSign(zone)
    a, b = zone.paths["b11"], zone.paths["b12"]
    ca = _car("a", "b11", (a.stop_line or 0.0) - 0.01, 0.0)
    cb = _car("b", "b12", (b.stop_line or 0.0) - 0.02, 0.0)
    assert ctrl.may_go(ca, [ca, cb]) and not ctrl.may_go(cb, [ca, cb])
    tie = replace(cb, s=(b.stop_line or 0.0) - 0.01)
    assert ctrl.may_go(ca, [ca, tie]) != ctrl.may_go(tie, [ca, tie])  # one, by id
    far = replace(cb, s=(b.stop_line or 0.0) - 1.0)  # still on its way: no turn yet
    assert ctrl.may_go(ca, [ca, far])
    history = _run(zone, ctrl, [replace(ca, v=0.3, s=ca.s - 0.3), replace(cb, v=0.3,
                                                                            s=cb.s - 0.3)], 30.0)
    n3 = next(c for c in zone.conflicts if {c.path_i, c.path_j} == {"b11", "b12"})
    for cars_now in history:
        inside = [c for c in cars_now if in_merging_zone(c, zone.paths[c.path])
                  and c.s > (zone.paths[c.path].stop_line or 0.0) + PAST_LINE]
        assert len(inside) <= 1, (n3.node, inside)
    assert len(history) < 3000  # both got through


def test_a_yield_line_does_not_wait_for_the_cars_queued_behind_it() -> None:
    """The beltway's passing zone: the three routes enter in one lane, the passing one
    yields. A belt car queued behind the yielder is inside its (priority) merging zone, but
    it waits for the yielder: it must not hold it (the 50-car baseline stood for good)."""
    zone = load_map("city").zones["passing"]
    ctrl = YieldSign(zone)
    line = zone.paths["belt_passing"].stop_line or 0.0
    me = _car("41", "belt_passing", line - 0.08, 0.0)
    queued = _car("32", "belt", line - 0.25, 0.0)
    second = _car("33", "belt_inner", line - 0.4, 0.0)
    assert ctrl.may_go(me, [me, queued, second])
    assert not ctrl.may_go(me, [me, replace(queued, s=line + 0.5, v=0.4)])  # ahead, in the way
    # the lane drop: the dropped lane yields to the passing route's car beside it, which
    # is in another lane until they merge (the 50-car baseline collided when it did not)
    drop = load_map("city").zones["lane_drop"]
    ctrl = YieldSign(drop)
    line = drop.paths["belt_inner"].stop_line or 0.0
    me, rival = _car("50", "belt_inner", line, 0.0), _car("41", "belt_passing", -0.1, 0.38)
    assert not ctrl.may_go(me, [me, rival])
    # let go with the rival still far, then held as it came near: it stopped late, 34 mm
    # past its line (the 50-car baseline) — still held, not gone
    assert ctrl.step([me, replace(rival, s=-2.5)])["50"] > 0.0
    assert ctrl.step([replace(me, s=line + 0.01, v=0.24), rival])["50"] < -1.0
    late = replace(me, s=line + 0.034, v=0.03)
    assert ctrl.step([late, rival])["50"] < -1.0
    clear = ctrl.step([replace(late, v=0.0)])  # the rival gone by: let go, and it drives on
    assert clear["50"] > 0.0 and ctrl.step([replace(late, s=line + 0.05, v=0.1)])["50"] > 0.0


def test_a_yield_line_accepts_gaps_in_time_not_distance() -> None:
    """The city's lane drop: 1 m of shallow merge, which a car setting off from its line needs
    3 s to clear. A priority car 0.5 m short of its merging zone is beyond the paper's 0.4 m,
    but reaches the merge point before the yielder is through (the 50-car baseline city
    collided there): held; one 3 m away lets it go, and one just far enough back lets it in."""
    drop = load_map("city").zones["lane_drop"]
    ctrl = YieldSign(drop)
    line = drop.paths["belt_inner"].stop_line or 0.0
    me = _car("y", "belt_inner", line, 0.0)
    assert not ctrl.may_go(me, [me, _car("p", "belt", -0.5, 0.5)])
    assert ctrl.may_go(me, [me, _car("p", "belt", -3.0, 0.5)])
    assert ctrl.may_go(me, [me, _car("p", "belt", 0.76 + LENGTH, 0.5)])  # gone by
    join = {"belt": 0.6, "belt_inner": 1.3}

    def stream(spacing: float) -> tuple[float, float]:
        """Four priority cars `spacing` apart: when the yielder went, the slowest priority
        speed; asserting they never touch or drive side by side past the merge."""
        cars = [_car("y", "belt_inner", line - 0.3, 0.3)] + [
            _car(f"p{k}", "belt", -0.2 - spacing * k, 0.45) for k in range(4)]
        history = _run(drop, YieldSign(drop), cars, 60.0, shared_from=join)
        assert len(history) < int(60.0 / DT)  # everyone left
        for cars_now in history:
            y = next((c for c in cars_now if c.id == "y"), None)
            if y is None or y.s < join["belt_inner"] - 0.5:
                continue
            for p in (c for c in cars_now if c.path == "belt"):
                gap = abs((p.s - join["belt"]) - (y.s - join["belt_inner"]))
                assert gap > LENGTH, (spacing, p.id, p.s, y.s)
        went = next(k * DT for k, cars_now in enumerate(history) for c in cars_now
                    if c.id == "y" and c.s > line + PAST_LINE)
        return went, min(c.v for cars_now in history for c in cars_now if c.path == "belt")

    # 1.6 m apart (gaps the distance rule accepts): it waits for the end of the stream, and
    # no priority car ever brakes for it
    went, slowest = stream(1.6)
    assert went > 3 * 1.6 / 0.45 and slowest >= 0.45 - 1e-9
    # 2.2 m apart: the first car behind the gap lets it in, braking gently
    went, slowest = stream(2.2)
    assert went < 1.0 * 2.2 / 0.45 + 1.0 and 0.3 < slowest < 0.45


def test_yield_car_waits_for_priority_cars_then_goes(merge_zone: Zone) -> None:
    main, ramp = merge_zone.paths["main"], merge_zone.paths["ramp"]
    line = ramp.stop_line or 0.0
    cars = [_car("r", "ramp", 1.6, 0.3)] + [_car(f"m{k}", "main", 1.2 - 1.3 * k, 0.45)
                                            for k in range(3)]
    history = _run(merge_zone, baseline_for(load_map("merge"), merge_zone), cars, 60.0,
                   shared_from={"main": 3.0, "ramp": 3.0})
    near_main = (main.merging_zone[0] - 0.4, main.merging_zone[1] + LENGTH)
    blocked = 0
    for cars_now in history:
        r = next((c for c in cars_now if c.id == "r"), None)
        if r is None or r.s > line + PAST_LINE:
            continue
        if any(c.path == "main" and near_main[0] <= c.s <= near_main[1] for c in cars_now):
            blocked += 1
            assert r.s <= line + 1e-3  # held at its line while a priority car is near
    assert blocked > 100  # it really had to wait (> 1 s)
    r_states = [c for cars_now in history for c in cars_now if c.id == "r"]
    assert min(c.v for c in r_states) <= STOPPED  # it came to a stop at the line ...
    assert r_states[-1].s > ramp.length  # ... and left the zone afterwards
    assert len(history) < int(60.0 / DT)  # everyone left


def test_yield_car_keeps_going_on_a_clear_road(merge_zone: Zone) -> None:
    history = _run(merge_zone, YieldSign(merge_zone), [_car("r", "ramp", 1.0, 0.4)], 30.0)
    assert min(c.v for cars_now in history for c in cars_now) > 0.35


def test_cars_off_the_zone_are_refused(merge_zone: Zone) -> None:
    with pytest.raises(ValueError, match="not in zone merge"):
        YieldSign(merge_zone).step([_car("x", "P1", 0.0, 0.0)])


# ---- four-way stop ------------------------------------------------------------------------------


def test_four_way_stop_serves_fifo_and_every_car_stops() -> None:
    m = load_map("intersection")
    zone = m.zones["intersection"]
    ctrl = baseline_for(m, zone)
    assert isinstance(ctrl, FourWayStop)
    assert queue_joins(m, zone) == {p: 0.0 for p in zone.paths}  # approach starts pre-zone
    cars = [_car("a", "SN", -0.2, 0.3), _car("b", "EW", -0.6, 0.3), _car("c", "SN", -0.8, 0.3),
            _car("d", "NS", -1.0, 0.3), _car("e", "WE", -1.4, 0.3)]
    history = _run(zone, ctrl, cars, 120.0)
    assert len(history) < int(120.0 / DT)  # everyone got through

    joined: dict[str, int] = {}
    for k, cars_now in enumerate(history):
        for c in cars_now:
            if c.s >= 0.0 and c.id not in joined:
                joined[c.id] = k
    assert ctrl.state.order == sorted(joined, key=lambda cid: joined[cid])  # FIFO
    assert len(ctrl.state.order) == 5

    for cid in joined:  # a complete stop at the line before crossing it
        states = [c for cars_now in history for c in cars_now if c.id == cid]
        line = zone.paths[states[0].path].stop_line or 0.0
        before = [c for c in states if c.s <= line + PAST_LINE]
        assert any(c.v <= STOPPED and c.s >= line - AT_LINE for c in before), cid
        assert all(c.s <= line + PAST_LINE for c in before)

    for cars_now in history:  # one car in the box at a time
        inside = [c.id for c in cars_now if in_merging_zone(c, zone.paths[c.path])]
        assert len(inside) <= 1, inside


def test_queued_car_that_overshoots_does_not_block() -> None:
    """A car held at its line but a little beyond it (real cars overshoot) is not crossing,
    and its stop counts: in hil a car whose speed loop lags stopped 3.1 cm past its line, and
    with a stop only counted within 2 cm of it the queue waited on it for the rest of the run
    (seen in CI, the corridor's baseline)."""
    m = load_map("intersection")
    zone = m.zones["intersection"]
    line = zone.paths["SN"].stop_line or 0.0
    for past in (0.015, 0.031, 0.09):
        ctrl = FourWayStop(zone)
        a, b = _car("a", "SN", line - 0.5, 0.0), _car("b", "EW", line + 0.015, 0.3)
        ctrl.step([a, b])  # both join; b is nearer its line, so it is first
        assert ctrl.state.queue == ["b", "a"]
        b = replace(b, s=line + past, v=0.0)
        ctrl.step([a, b])  # b has stopped past its line: released though it sits in the zone
        assert ctrl.state.order == ["b"], past


def test_queue_joins_at_the_segment_leading_to_the_line() -> None:
    """With the approach split 1.35 m before the line, a car joins there, not at the entry."""
    text = """\
segments:
  far:  {start: [0, -4, 90], length: 2.5}
  near: {after: far, length: 1.35}
  box:  {after: near, length: 0.65}
  cross: {start: [-2, 0, 0], length: 4.0}
paths:
  N: {segments: [far, near, box]}
  E: {segments: [cross]}
zones:
  x:
    paths:
      N: {entry_before_conflict: 3.0, exit_after_conflict: 0.5, sign: stop}
      E: {entry_before_conflict: 1.5, exit_after_conflict: 0.5, sign: stop}
"""
    from mainframe.mapfile import decode_map

    m = decode_map(text, "x.yaml")
    zone = m.zones["x"]
    n = zone.paths["N"]
    assert n.entry_s == pytest.approx(1.0) and n.stop_line == pytest.approx(2.85, abs=1e-3)
    joins = queue_joins(m, zone)
    assert joins["N"] == pytest.approx(1.5)  # 'near' starts at s = 2.5, zone entry at 1.0
    assert joins["E"] == 0.0  # one segment from before the zone: join at the entry
