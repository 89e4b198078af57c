"""`minicity bench mocap`: its JSON keys on a small run, peer to peer and through the router,
and bad arguments as one line and exit 2. (Its figures are measured, never asserted:
docs/mocap.md.)"""

from __future__ import annotations

import json

import pytest

from helpers import minicity

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets


@pytest.mark.parametrize("via_router", [False, True])
def test_a_small_run_reports_every_key(via_router):
    extra = ["--via-router"] if via_router else []
    r = minicity("bench", "mocap", "--bodies", "3", "--duration", "2", "--warmup", "0.5",
                 *extra, "--json", timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    assert out["link"] == ("router" if via_router else "peer")
    assert out["poses"] >= 3 * 100 * 1.6  # three bodies at 100 Hz over about 2 s
    assert out["bridge"]["published"] >= out["poses"] and not out["bridge"]["rejected"]
    assert out["rate_hz_min"] >= 80  # the camera's grid, whole seconds of capture time
    for key in ("p50_latency_ms", "p99_latency_ms", "max_latency_ms", "p99_on_link_ms",
                "cpu_pct"):
        assert out[key] > 0, key
    assert out["p99_in_bridge_ms"] >= 0  # 0 when every frame went out on time (docs/mocap.md)
    assert out["p50_latency_ms"] <= out["p99_latency_ms"] <= out["max_latency_ms"]


@pytest.mark.parametrize("args", [["--bodies", "0"], ["--rate", "0"], ["--truth-rate", "-1"],
                                  ["--duration", "1"], ["--duration", "nan"],
                                  ["--latency-ms", "-1"]])
def test_bad_arguments_are_one_line_and_exit_2(args):
    r = minicity("bench", "mocap", *args, "--json")
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and args[0] in r.stderr


def test_a_window_with_no_whole_second_still_has_a_rate():
    """About 2 s of captures may hold no whole second (10.005–11.995 s): the rate is then
    each body's frames over the span (it made the report a traceback in a CI run)."""
    from lab.bench.mocap import _rates

    ns, ms = 1_000_000_000, 1_000_000
    frames = [(0, f"car{b}", k, 10 * ns + 5 * ms + k * 10 * ms, 0) for b in range(3)
              for k in range(199)]
    assert _rates(frames, 100.0) == [100, 100, 100]
