"""`minicity soak` for three minutes, as CI runs it: the roundabout's nine cars lapping while
the link's rules change every 10–30 s and one process of each kind is killed or hung and comes
back — no collision, every fault noticed and recovered from, nothing lost while the recorder
was up, the run scored from both parts of its log, and soak.json and soak.png written. (The
half-hour soak's figures: docs/reliability.md.)
"""

from __future__ import annotations

import json

import pytest

from helpers import minicity
from lab.soak.plan import ROUND

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets


@pytest.mark.timeout(600)
def test_a_three_minute_soak_loses_nothing_and_recovers_from_every_fault(tmp_path):
    out = tmp_path / "soak"
    r = minicity("soak", "roundabout", "--minutes", "3", "--out", str(out), timeout=540)
    soak = json.loads((out / "soak.json").read_text())
    assert r.returncode == 0, (soak["failed"], r.stderr[-2000:])
    assert soak["ok"] and soak["stopped"] is None and soak["collisions"] == 0
    kinds = {f["what"].split()[1].rstrip("0123456789") for f in soak["faults"]
             if f["kind"] == "process"}
    assert kinds == {p.removesuffix("{car}") for p, _, _ in ROUND}
    assert any(f["kind"] == "link" for f in soak["faults"])
    assert soak["faults_noticed"] == soak["faults_recovered"] == len(soak["faults"])
    m = soak["messages"]
    assert m["lost_while_recorder_up"] == 0 and m["log_parts"] == 2  # the recorder restarted
    assert m["recorded"] > 100_000 and m["missed_while_recorder_down"] > 0
    assert {"mainframe", "mocap", "recorder", "router", "agent1", "emulator9"} <= set(
        soak["rss"])
    assert soak["rss"]["agent1"]["restarts"] == 1
    res = json.loads((out / "results.json").read_text())  # the run scored from both parts
    (rec,) = [f for f in soak["faults"] if f["what"].startswith("restart recorder")]
    entries = [p["entry_s"] for v in res["vehicles"] for p in v["passes"]]
    assert min(entries) < rec["at_s"] < rec["until_s"] < max(entries)
    assert soak["zone_passes"] >= 40 and soak["plans"]["count"] >= 40
    assert len(soak["timeline"]) == 6
    assert (out / "soak.png").stat().st_size > 20_000
