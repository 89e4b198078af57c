"""Uncontrolled cars in a zone: occupancy windows and the coordinator planning around them."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_coordinator import ROUNDABOUT, SAFETY
from test_planning import sampled_short_of, sampled_time_at

from helpers import examples
from mainframe.coordinator import Coordinator, PlanQuery
from mainframe.feasibility import Limits
from mainframe.occupancy import Envelope, Occupant, earliest, latest, window
from mainframe.safety import reservation_slack

LIMITS = Limits(vmin=0.15, vmax=0.5, umin=-0.45, umax=0.45)
ENV = Envelope()
DT = 2e-3


def _cover(d: float, v: float, accel: list[float], env: Envelope) -> float:
    """[s] the time a car starting at v takes to cover d with the given accelerations (one per
    0.1 s, then the last one held), speed kept in [0, vmax]."""
    s, t, k = 0.0, 0.0, 0
    while s < d:
        a = accel[min(int(t / 0.1), len(accel) - 1)]
        v = min(max(v + a * DT, 0.0), env.vmax)
        s += v * DT
        t += DT
        k += 1
        if k > 2_000_000:
            return float("inf")
    return t


@settings(max_examples=examples(30), deadline=None)
@given(d=st.floats(0.01, 4.0), v=st.floats(0.0, 0.5),
       accel=st.lists(st.floats(-2.0, ENV.umax), min_size=1, max_size=30))
def test_no_car_within_the_envelope_arrives_before_earliest(d: float, v: float,
                                                            accel: list[float]):
    assert _cover(d, v, accel, ENV) >= earliest(d, v, ENV) - 2 * DT


@settings(max_examples=examples(30), deadline=None)
@given(d=st.floats(0.01, 4.0), v=st.floats(0.0, 0.5))
def test_latest_is_the_slowing_profile(d: float, v: float):
    profile = [ENV.umin] if v > ENV.v_floor else [0.0]
    # slow at umin down to v_floor, then hold: the speed clamp below does the holding
    s, t, speed = 0.0, 0.0, max(v, ENV.v_floor)
    while s < d:
        a = profile[0] if speed > ENV.v_floor else 0.0
        speed = max(speed + a * DT, ENV.v_floor)
        s += speed * DT
        t += DT
    assert latest(d, v, ENV) == pytest.approx(t, abs=5 * DT)


def test_window_closes_once_the_rear_has_passed():
    occ = Occupant("h", "P2", s=4.0, v=0.4, t=10.0)
    assert window(occ, 3.6, ENV, SAFETY) is None  # front 0.4 m past, rear 0.1 m + γ needed
    t_from, t_to = window(Occupant("h", "P2", s=3.6, v=0.4, t=10.0), 3.6, ENV, SAFETY)
    assert t_from == 10.0 and t_to > 10.0  # at the point now, until the rear clears it


def _coordinator(*occupants: Occupant) -> Coordinator:
    c = Coordinator(ROUNDABOUT, LIMITS, SAFETY, ENV)
    for occ in occupants:
        c.occupy(occ)
    return c


def _planned_past(human: Occupant, path: str, node: str):
    """Plan CAV c1 on `path` entering at t = 0 around `human`: (coordinator, its plan, the
    conflict `node` seen from `path`, the human's window there)."""
    coord = _coordinator(human)
    answer = coord.plan(PlanQuery("c1", path, 0.0, 0.4))
    assert answer.feasible, answer.reason
    con = next(c for c in ROUNDABOUT.conflicts_of(path) if c.node == node)
    return coord, coord.held[0].trajectory, con, window(human, con.s_j, ENV, SAFETY)


def test_a_cav_crossing_a_human_keeps_clear_of_its_window():
    human = Occupant("h", "P2", s=4.0, v=0.4, t=0.0)  # 0.7 m before n2 on P2
    coord, held, n2, (t_from, t_to) = _planned_past(human, "P1", "n2")
    t_in = sampled_time_at(held, n2.s_i)
    before = t_in <= t_from
    after = sampled_short_of(held, n2.s_i, t_to, SAFETY) >= -1e-7
    assert before or after
    assert reservation_slack(held, n2.s_i, t_from, t_to, SAFETY) >= 0.0
    assert coord.violations() == []


def test_behind_a_human_in_its_lane_the_cav_exits_after_it():
    human = Occupant("h", "P1", s=1.5, v=0.3, t=0.0)
    coord = _coordinator(human)
    answer = coord.plan(PlanQuery("c1", "P1", 0.5, 0.4))
    assert answer.feasible, answer.reason
    held = coord.held[0].trajectory
    _, t_to = window(human, 5.3, ENV, SAFETY)
    assert sampled_short_of(held, 5.3, t_to, SAFETY) >= -1e-7  # never overtakes
    assert answer.binding.startswith("reserved:h@")


def test_at_a_merge_the_cav_goes_before_or_stays_behind_to_the_exit():
    human = Occupant("h", "P3", s=2.0, v=0.3, t=0.0)  # merges into P2 at n1 (P3 s=3.4)
    _, held, n1, (t_from, _) = _planned_past(human, "P2", "n1")
    if sampled_time_at(held, n1.s_i) > t_from:  # not before it: then behind it to the exit
        exit_to = window(human, 5.8 + n1.s_j - n1.s_i, ENV, SAFETY)[1]
        assert sampled_short_of(held, 5.8, exit_to, SAFETY) >= -1e-7


def test_a_slower_human_breaks_the_plans_that_pass_after_it():
    human = Occupant("h", "P2", s=3.5, v=0.4, t=0.0)  # near n2: the CAV has to go after it
    coord = _coordinator(human)
    assert coord.plan(PlanQuery("c1", "P1", 2.0, 0.4)).binding == "reserved:h@n2:A"
    coord.occupy(Occupant("h", "P2", s=3.9, v=0.4, t=1.0))  # as predicted or faster: fine
    assert coord.violations() == []
    coord.occupy(Occupant("h", "P2", s=4.0, v=0.0, t=4.0))  # it stopped short of n2
    assert coord.violations() == ["c1"]
    coord.vacate("h")
    assert coord.violations() == []


def test_a_cav_that_leaves_its_plan_becomes_an_occupant():
    coord = _coordinator()
    assert coord.plan(PlanQuery("c1", "P1", 0.0, 0.4)).feasible
    coord.occupy(Occupant("c1", "P1", s=1.0, v=0.2, t=2.0, human=False))
    assert coord.held == () and [o.vehicle for o in coord.occupants] == ["c1"]
    coord.exit("c1")
    assert coord.occupants == ()


def test_a_human_already_past_the_merge_is_still_followed_to_the_exit():
    human = Occupant("h", "P3", s=3.6, v=0.2, t=0.0)  # rear γ past the merge (P3 s=3.4)
    coord = _coordinator(human)
    query = PlanQuery("c1", "P2", 0.0, 0.4)
    ((request, labels),) = coord.requests(query)
    assert [r.p_i for r in request.reserved] == [5.8] and labels["reserved:0"] == "reserved:h@exit"
    assert request.reserved[0].t_from < -1e5  # only after it
    answer = coord.plan(query)
    assert answer.feasible, answer.reason
    exit_to = window(human, 5.8 + 3.4 - 5.4, ENV, SAFETY)[1]
    assert sampled_short_of(coord.held[0].trajectory, 5.8, exit_to, SAFETY) >= -1e-7
