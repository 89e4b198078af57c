"""The hand-over from a CAV's run-up to its zone plan: the plan takes over at its entry time,
not when it is planned — a trajectory holds its start before t0, so a plan sent early has
the car at the entry already, and the car lunges for it, arrives early and brakes (the dip
that was at every zone entry)."""

from __future__ import annotations

from mainframe.cav import NS, CavCore
from mainframe.scenario import load_scenario
from mainframe.world import World


def _put(cav: CavCore, s: float, v: float, t: float) -> None:
    """Poses of `cav` with its rear axle at path s at time t, moving at v."""
    for k in range(10, -1, -1):
        p = cav.path.pose(cav.path.wrap(s - v * k * 0.01))
        cav.on_pose(p.x, p.y, p.heading, int((t - k * 0.01) * NS))


def test_the_run_up_stays_until_the_plan_starts_at_the_entry():
    world = World(load_scenario("roundabout"), epoch_ns=0)
    me = world.cavs["4"]
    others = world.others()
    now = me.start_ns + NS // 10
    run_up = me.step(now, others)
    assert me.mode == "release" and run_up is not None and run_up.kind == "trajectory"
    zone = me.zones()[0]
    entry_rear = zone.entry - me.params.front_offset
    t = (me.release_ns - 1.2 * NS) / NS  # 1.2 s before its entry: past the planning point
    _put(me, entry_rear - 0.35, 0.3, t)
    held = me.step(int(t * NS), others)
    assert me.mode == "zone" and me.plan is not None and me.plan.t0_ns == me.release_ns
    assert held is not None and held.t0_ns == run_up.t0_ns  # the run-up, renewed
    t = (me.release_ns + 0.05 * NS) / NS
    _put(me, entry_rear + 0.015, 0.3, t)
    taken = me.step(int(t * NS), others)
    assert taken is not None and taken.t0_ns == me.plan.t0_ns and taken.s0 == me.plan.s0
