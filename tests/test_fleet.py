"""The fleet benchmark's contract, on a small fleet hosted several cars per process, and the
multi-car hosts' arguments (one line, exit 2)."""

from __future__ import annotations

import json

import pytest

from helpers import minicity

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

KEYS = {"deadline_hit", "mocap_rate_hz_min", "e2e_p99_ms", "recorded", "published", "cpu_pct",
        "rss_mb"}


def test_a_small_fleet_reports_every_contract_key_from_every_car():
    r = minicity("bench", "fleet", "--cars", "3", "--drones", "1", "--agents-per-process", "2",
                 "--seconds", "15", "--json")
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    assert KEYS <= out.keys(), out
    assert out["agents_reporting"] == 3 and out["agents_per_process"] == 2
    # router, recorder, mocap, 2 emulator hosts, 2 agent hosts, drone + aerial, mainframe
    assert out["processes"] == 10, out
    assert 0 < out["recorded"] <= out["published"]
    assert set(out["cpu_pct_by_kind"]) >= {"agent", "emulator", "mainframe", "mocap", "record"}


@pytest.mark.parametrize(("args", "reason"), [
    (["emulator", "--car", "1,2", "--s", "0"], "2 cars need as many --path and --s values"),
    (["emulator", "--car", "1,1"], "distinct ids"),
    (["agent", "--car", "1,2", "--map", "roundabout", "--station", "st1"],
     "several cars in one process take no --body, --station"),
])
def test_bad_multi_car_arguments_are_one_line_and_exit_2(args, reason):
    r = minicity(*args, timeout=60)
    assert r.returncode == 2, r.stderr
    assert reason in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
