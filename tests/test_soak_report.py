"""A soak's fault plan (drawn from a seed, one fault at a time) and what soak.json says of a
log: gaps in a sender's stream as lost messages unless the recorder was down, safety stops
and their causes, recovery."""

from __future__ import annotations

from pathlib import Path

from lab.soak import report
from lab.soak.plan import PHASE_S, ROUND, make_plan, process_every_s
from mainframe.scenario import load_scenario
from minicity.mcaplog import McapLog
from schemas import codec
from schemas.header import Header
from schemas.keys import STATUS, Keys
from schemas.vehicle import VehicleStatus

KEYS = Keys("minicity")
NS = 1_000_000_000


def test_a_plan_covers_the_soak_with_one_fault_at_a_time():
    scenario = load_scenario("roundabout")
    plan = make_plan(scenario, 30.0, seed=4)
    assert plan == make_plan(scenario, 30.0, seed=4)  # a seed gives the same soak
    assert plan != make_plan(scenario, 30.0, seed=5)
    phases = plan.phases
    assert phases[0].at_s == 0.0 and phases[-1].until_s == 30 * 60.0
    for a, b in zip(phases, phases[1:], strict=False):
        assert a.until_s == b.at_s
    assert all(PHASE_S[0] <= p.until_s - p.at_s <= PHASE_S[1] for p in phases[1:-1])
    assert {p.link for p in phases if p.rules} == {"v2i", "mocap"}  # no station: no humans
    kinds = {p.what.split()[0] for p in phases if p.rules}
    assert kinds == {"delay", "loss", "burst", "blackout"}
    faults = plan.process_faults
    assert len(faults) == 10 and process_every_s(30.0) == 180.0
    for f in faults:  # in a phase without link rules, over before that phase ends
        (ph,) = [p for p in phases if p.at_s <= f.at_s < p.until_s]
        assert not ph.rules and f.at_s + f.for_s < ph.until_s
    assert [f.process.rstrip("0123456789") for f in faults[:len(ROUND)]] == [
        p.removesuffix("{car}") for p, _, _ in ROUND]
    assert faults[0].process == "agent1" and faults[len(ROUND)].process == "agent2"


def test_a_short_soak_still_has_one_process_fault_of_each_kind():
    plan = make_plan(load_scenario("mixed"), 3.0, seed=1)
    assert len({f.process.rstrip("0123456789") for f in plan.process_faults}) == len(ROUND)
    assert all(f.process != "agent4" for f in plan.process_faults)  # car 4 is a human's


def _status(car: str, seq: int, t: float, faults: list[str], mode: str = "auto") -> bytes:
    return codec.encode(VehicleStatus(Header(f"agent/{car}", seq, int(t * NS)), car, mode,
                                      "P1", 0.0, 0.3, 0.0, 0.0, faults))


def _write(path: Path, rows: list[tuple[str, int, float, list[str]]]) -> None:
    with McapLog(path, KEYS) as log:
        for car, seq, t, faults in rows:
            log.write(KEYS.key(STATUS, car=car), _status(car, seq, t, faults), int(t * NS))


def test_gaps_are_lost_messages_unless_the_recorder_was_down(tmp_path):
    mcap = tmp_path / "run.mcap"
    # car 1: seq 0–9, then 12–19 (2 lost while the recorder was up); the log ends at 1.9 s
    _write(mcap, [("1", k, k / 10, []) for k in range(10)]
           + [("1", k, k / 10, []) for k in range(12, 20)])
    # the recorder restarted: the next part from 3.0 s; seq 20–29 were published meanwhile
    _write(tmp_path / "run.1.mcap", [("1", k, k / 10, []) for k in range(30, 40)]
           + [("2", k, 3.0 + k / 10, []) for k in range(5, 8)]  # a sender seen late
           # two threads of one sender put 12 before 11: nothing is missing
           + [("3", k, 3.0 + i / 10, []) for i, k in enumerate([10, 12, 11, 13])])
    facts = report.read(mcap, "minicity")
    down = report.recorder_down(facts)
    assert down == [(int(1.9 * NS), int(3.0 * NS))]
    m = report.messages(facts, down)
    assert m["recorded"] == 35 and m["lost_while_recorder_up"] == 2
    assert m["missed_while_recorder_down"] == 10 and m["before_first_recorded"] == 15
    assert m["published"] == 62 and m["streams"] == 3
    assert m["worst_gaps"][0]["missing"] == 2 and m["worst_gaps"][0]["source"] == "agent/1"
    # its agent was stopped (SIGSTOP) then: the two never reached the wire
    hung = report.messages(facts, down, {"agent/1": [(int(0.95 * NS), int(1.1 * NS))]})
    assert hung["lost_while_recorder_up"] == 0 and hung["unsent_while_sender_stopped"] == 2
    assert hung["published"] == 62


def test_safety_stops_have_causes_and_recovery_is_timed(tmp_path):
    mcap = tmp_path / "run.mcap"
    rows = []
    for k in range(100):  # 10 Hz for 10 s; car 1 without poses at 2–3 s, car 2 e-stopped 5–8 s
        t = k / 10
        rows.append(("1", k, t, ["pose_stale"] if 2.0 <= t < 3.0 else []))
        rows.append(("2", k, t, ["mainframe_lost"] if 5.0 <= t < 8.0 else []))
    _write(mcap, rows)
    facts = report.read(mcap, "minicity")
    episodes = report.stops(facts)
    assert [(c, cause) for c, *_, cause in episodes] == [("1", "pose_stale"),
                                                         ("2", "mainframe_lost")]
    causes = report.by_cause(episodes)
    assert causes["pose_stale"]["count"] == 1 and abs(causes["mainframe_lost"]["seconds"]
                                                      - 3.0) < 0.01
    assert report.recovered_after(facts, int(4.0 * NS)) == 0.0  # nobody stopped then
    assert abs(report.recovered_after(facts, int(6.0 * NS)) - 2.0) < 0.01
    tl = report.timeline(facts, 0, 10.0)
    assert len(tl) == 1 and tl[0]["cars_stopped"] == 0.4  # 40 of 200 samples, 2 cars


def test_memory_is_judged_from_a_minute_after_the_latest_start():
    samples = {"agent1": [(0.0, 10, 50.0), (70.0, 10, 60.0), (100.0, 11, 40.0),
                          (165.0, 11, 44.0), (200.0, 11, 45.0), (300.0, 11, 46.2)],
               "mocap": [(0.0, 12, 30.0), (30.0, 12, 31.0)]}
    rss = report.memory(samples)
    assert rss["agent1"] == {"start_mb": 40.0, "at_1min_mb": 44.0, "end_mb": 46.2,
                             "restarts": 1, "growth_pct": 5.0, "late_growth_pct": 2.67}
    assert rss["mocap"]["growth_pct"] is None  # never a minute old


def test_a_scenario_whose_cars_cannot_lap_is_one_line_and_nothing_starts(tmp_path, capsys):
    from lab.cli import main

    assert main(["soak", "corridor", "--minutes", "3", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "corridor.yaml: vehicles[0].path" in err[0], err
    assert "not a closed path" in err[0] and not (tmp_path / "s" / "run.mcap").exists()
