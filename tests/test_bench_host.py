"""`minicity bench host`: what the machine charges for a wake-up, as JSON, each figure from a
child process of its own; bad arguments are one line and exit 2."""

from __future__ import annotations

import json

import pytest

from helpers import minicity

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets


def test_host_reports_wake_up_costs_and_round_trips():
    r = minicity("bench", "host", "--seconds", "0.2", "--round-trips", "300", "--json")
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    over = out["sleep_overshoot_ms"]
    assert 0 <= over["p50"] <= over["p90"] <= over["p99"]
    assert set(out["wake_cpu_us"]) == {"50", "100", "200", "400"}
    assert all(v > 0 for v in out["wake_cpu_us"].values())  # a wake-up is never free
    assert out["wake_cpu_us_kept_awake"] > 0
    same = out["pingpong_us"]["same_cpu"]
    assert same["round_trip"] > 0 and 0 < same["cpu"]
    if out["cpus"] >= 2:
        assert out["pingpong_us"]["across_cpus"]["round_trip"] > 0
    assert isinstance(out["hypervisor"], bool)


@pytest.mark.parametrize("args", [["--seconds", "0"], ["--round-trips", "0"]])
def test_bad_arguments_are_one_line_and_exit_2(args):
    r = minicity("bench", "host", *args, "--json")
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and args[0] in r.stderr
