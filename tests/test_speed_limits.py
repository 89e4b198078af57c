"""Lower speed limits along a path (ALGORITHM.md §8): the speed-reduction zone end to end.

The map's segment limit is the planner's stretch inside the zone and IDM's desired speed
outside it; coordinated CAVs are at the limit by the sign, the baseline brakes when it passes
the sign. Whole runs on the in-process transport (`--mode sim`)."""

from __future__ import annotations

import pytest

from lab.runner import experiment
from mainframe.baselines import limited
from mainframe.idm import TESTBED
from mainframe.scenario import load_scenario
from mainframe.traffic import free_time
from mainframe.zone import ZonePath

LIMIT_TOL = 0.02  # [m/s] the bound on the measured speed above the limit


def test_free_flow_time_drives_a_limited_stretch_at_its_limit() -> None:
    zp = ZonePath("main", 6.5, 3.3, (0.0, 0.0), speed_limits=((3.0, 3.3, 0.25),))
    assert free_time(zp, 0.5) == pytest.approx(3.0 / 0.5 + 0.3 / 0.25)


def test_a_driver_takes_the_limit_where_the_front_is_on_it() -> None:
    zp = ZonePath("main", 0.0, 3.3, (0.0, 0.0), speed_limits=((3.0, 3.3, 0.25),))
    assert limited(TESTBED, zp, 2.9) is TESTBED
    assert limited(TESTBED, zp, 3.1).v0 == 0.25


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    out = {}
    for variant in (None, "baseline"):
        sc = load_scenario("speed_reduction", variant)
        out[variant or "coordinated"] = experiment(
            sc, [1], tmp_path_factory.mktemp(variant or "coordinated"), "sim", variant,
            plots=False)
    return out


def test_coordinated_cavs_are_at_the_limit_by_the_sign_and_never_above(runs) -> None:
    s = runs["coordinated"]["summary"]
    assert s["collisions"] == 0 and s["stops"] == 0 and s["completed"] == 6, s
    assert s["limit_excess_max"] <= LIMIT_TOL, s["limit_excess_max"]
    (zone,) = runs["coordinated"]["zones"]
    assert zone["zone"] == "school" and zone["kind"] == "speed_reduction"
    assert zone["passes"] == 6 and zone["stops"] == 0
    bindings = {p["binding"] for v in runs["coordinated"]["vehicles"] for p in v["passes"]}
    assert "limit:0" in bindings  # the limit, not vmax or a leader, set the first car's T


def test_the_baseline_brakes_at_the_sign_and_spends_more_energy(runs) -> None:
    coord, base = runs["coordinated"]["summary"], runs["baseline"]["summary"]
    assert base["collisions"] == 0 and base["completed"] == 6, base
    assert base["limit_excess_max"] > LIMIT_TOL  # over the limit while it brakes past the sign
    assert base["energy_all_mean"] > coord["energy_all_mean"]
