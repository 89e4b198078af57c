"""Choosing where and when a drone meets a car on the car's plan."""

from __future__ import annotations

import math

from mainframe.cav import NS, Ref
from mainframe.delivery import DroneModel, car_position, rendezvous
from mainframe.mapfile import load_map

PATH = load_map("roundabout").paths["P1"]
PLAN = Ref("trajectory", "P1", s0=0.0, t0_ns=10 * NS, tf_ns=23 * NS, a=-0.0004, b=0.008,
           c=0.4, d=0.0)


def test_the_meeting_is_on_the_plan_before_its_end():
    meet = rendezvous(PLAN, PATH, (-1.5, 1.5), 0)
    assert meet is not None and meet.t_ns == 22 * NS  # margin_s = 1 s before tf
    assert (meet.x, meet.y) == car_position(PLAN, PATH, meet.t_ns)
    tau = 12.0
    s = -0.0004 * tau**3 + 0.008 * tau**2 + 0.4 * tau
    on_path = PATH.pose(s + 0.0375)  # the body's centre, ahead of the rear axle
    assert math.hypot(meet.x - on_path.x, meet.y - on_path.y) < 1e-9


def test_no_meeting_if_the_drone_cannot_be_there_first():
    far = (30.0, 30.0)  # 40 m at 0.6 m/s
    assert rendezvous(PLAN, PATH, far, 0) is None
    late = 20 * NS
    assert rendezvous(PLAN, PATH, (-1.5, 1.5), late, DroneModel(takeoff_s=0.0)) is None
