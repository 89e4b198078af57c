"""The agent's shell on a virtual clock and the in-process transport, its CAN bus python-can's
`virtual` one: the step rule (a fresh pose steps the car, the clock steps it at the deadline)
and the watchdog's stop, with the same shell `minicity agent` runs."""

from __future__ import annotations

import uuid

import can

from mainframe.mapfile import load_map
from minicity.clock import NS, VirtualClock
from minicity.config import LinkConfig
from minicity.geometry import yaw_quaternion
from minicity.inprocess import Network
from minicity.link import Link
from schemas import canframes as cf
from schemas.keys import MOCAP
from schemas.vehicle import MocapPose
from vehicle_agent.agent_cli import AgentShell
from vehicle_agent.onboard import AgentCore

T0 = 1_800_000_000 * NS
MS = 1_000_000
ROAD = load_map("roundabout")


def test_poses_step_the_car_every_period_and_the_deadline_stops_it_without_them():
    clock = VirtualClock(T0)
    net = Network(clock)
    cfg = LinkConfig(prefix="t")
    channel = f"car7-{uuid.uuid4().hex[:8]}"
    with can.Bus(interface="virtual", channel=channel) as car_bus, \
            can.Bus(interface="virtual", channel=channel) as motor:
        tr = net.open("agent/7")
        agent = Link(cfg, "agent", "7", transport=tr, clock=tr.clock)
        shell = AgentShell(AgentCore(ROAD, "7"), agent, car_bus, 1, 50.0)
        agent.subscribe(MOCAP, shell.on_pose, body="car7")
        tr = net.open("mocap/m")
        mocap = Link(cfg, "mocap", "m", transport=tr, clock=tr.clock)
        pub = mocap.publisher(MOCAP, body="car7")
        pose = ROAD.paths[next(iter(ROAD.paths))].pose(0.5)
        q = yaw_quaternion(pose.heading)
        frames = iter(range(10_000))

        def expose() -> None:
            now = clock.now_ns()
            if now < T0 + NS:  # one second of poses, then none
                pub.put(MocapPose(pub.header(), "car7", next(frames), now, pose.x, pose.y, 0.0,
                                  *q))

        clock.every(10 * MS, expose, first_ns=T0)
        shell.start()
        clock.run_until(T0 + NS - 1)
        steps_with_poses, e2e = shell.steps, list(shell.e2e_ms)
        clock.run_until(T0 + 3 * NS)
        shell.stop()
        clock.run_until(T0 + 4 * NS)
        summary = shell.summary()
        sent = []
        while (msg := motor.recv(0)) is not None:
            sent.append(cf.decode(msg))
        agent.close()
        mocap.close()
    # 100 Hz poses, 50 Hz control: every other pose, at once (virtual time: 0 ms)
    assert 49 <= steps_with_poses <= 51 and e2e and max(e2e) == 0.0
    # then the clock steps it every 1.5 periods (30 ms), and nothing after stop
    assert summary["steps"] - steps_with_poses == 2 * NS // (30 * MS) + 1
    assert summary["deadline_hit"] < 1.0  # the deadline steps are late by the rule
    motor_cmds = [f for f in sent if f.name.startswith("VESC_SET")]
    assert len(motor_cmds) == summary["steps"] and summary["can_tx"] == 2 * summary["steps"]
    assert motor_cmds[-1].name == "VESC_SET_CURRENT_BRAKE"  # no fresh pose: the car stops
