"""`bench link` measures the three paths a lab's messages take — peer to peer, through the
router, through a router over mutual TLS — side by side, and what TLS adds."""

from __future__ import annotations

import json

import pytest

from helpers import minicity

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets


def test_every_path_delivers_and_the_tls_cost_is_their_difference():
    r = minicity("bench", "link", "--count", "300", "--rate", "1000", "--json", timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    for path in ("peer", "via_router", "via_router_tls"):
        assert out[path]["received"] == 300 and out[path]["lost"] == 0, out[path]
    for k in ("p50_ms", "p99_ms"):
        assert out["tls_added_ms"][k] == pytest.approx(
            out["via_router_tls"][k] - out["via_router"][k], abs=1e-3)
