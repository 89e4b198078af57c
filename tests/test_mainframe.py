"""The mainframe process: each zone's coordinator answers as a queryable, for its own zone."""

from __future__ import annotations

import time

import pytest

from helpers import wait_until
from mainframe.feasibility import feasible_set
from mainframe.scenario import load_scenario
from minicity.link import Link
from schemas.keys import PLAN, RUN_CONTROL
from schemas.mainframe import PlanQueryMsg, RunControl

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

NS = 1_000_000_000


def test_each_zone_plans_with_its_own_geometry(link_env):
    mf = link_env.spawn("mainframe", "mainframe", "corridor", "--truth", expected_exit=False)
    sc = load_scenario("corridor")
    with Link(link_env.config, "test", "coordinators") as link:
        assert wait_until(lambda: ("mainframe", "main") in link.alive(), 30), mf.stderr_tail()
        control = link.publisher(RUN_CONTROL)
        control.wait_matched(5)
        epoch = time.time_ns() + 600 * NS  # far ahead: no car starts during the test
        control.put(RunControl(control.header(), "start", 1, 1, epoch))
        time.sleep(0.5)
        v0 = 0.3
        for zone in ("roundabout", "intersection", "merge"):
            t0 = epoch + 100 * NS
            answer = link.request_one(PLAN, PlanQueryMsg("1", "E", t0, v0), zone=zone,
                                      timeout_s=5)
            assert answer.feasible, answer.reason
            length = sc.road.zones[zone].paths["E"].length
            lower = feasible_set(length, v0, sc.limits).intervals[0][0]
            assert (answer.tf_ns - answer.t0_ns) / NS == pytest.approx(lower, abs=1e-6), zone
        refused = link.request_one(PLAN, PlanQueryMsg("7", "IS", epoch, v0), zone="merge",
                                   timeout_s=5)
        assert not refused.feasible and "does not pass through zone merge" in refused.reason
        stranger = link.request_one(PLAN, PlanQueryMsg("99", "E", epoch, v0), zone="merge",
                                    timeout_s=5)  # would hold path E for every later car
        assert not stranger.feasible and "no vehicle 99 on path E" in stranger.reason
        expr = link.keys.expr(PLAN, zone="merge")
        bad = list(link.session.get(expr, payload=b"{nonsense", timeout=5.0))
        assert bad and bad[0].err is not None
        assert mf.returncode() is None
