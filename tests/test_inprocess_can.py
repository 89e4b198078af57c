"""The in-process CAN bus of `sim`: frames as events on the virtual clock, per channel, with
the VESC frames the car's agent and emulator speak."""

from __future__ import annotations

import can

from minicity.clock import NS, VirtualClock
from minicity.inprocess_can import CanChannels, InProcessCanBus
from schemas import canframes as cf
from vehicle_agent.hardware import VirtualCar

T0 = 1_800_000_000 * NS


def _setup() -> tuple[VirtualClock, CanChannels]:
    clock = VirtualClock(T0)
    return clock, CanChannels(clock)


def test_a_frame_reaches_every_other_member_of_its_channel_after_the_send():
    clock, channels = _setup()
    a, b, other = (InProcessCanBus(ch, channels=channels, clock=clock.node_clock(n))
                   for n, ch in (("a", "car1"), ("b", "car1"), ("c", "car2")))
    heard: list[tuple[int, can.Message]] = []
    b.add_listener(lambda m: heard.append((clock.now_ns(), m)))
    frame = cf.vesc_frame("VESC_SET_RPM", 1, ERPM=1200)
    clock.run_until(T0 + 5)
    a.send(frame)
    assert heard == []  # an event, after the send returns
    clock.run_until(T0 + 5)
    ((t, got),) = heard
    assert t == T0 + 5 and got.timestamp == (T0 + 5) / NS and got.is_rx and got is not frame
    assert cf.decode(got).signals == cf.decode(frame).signals
    assert a.recv(0) is None and other.recv(0) is None  # not its own, not another channel's
    for bus in (a, b, other):
        bus.shutdown()


def test_recv_takes_what_came_and_never_blocks_and_process_faults_hold_or_drop():
    clock, channels = _setup()
    tx = InProcessCanBus("car1", channels=channels, clock=clock.node_clock("tx"))
    rx_clock = clock.node_clock("rx")
    rx = InProcessCanBus("car1", channels=channels, clock=rx_clock)
    assert rx.recv(1.0) is None
    tx.send(cf.vesc_frame("VESC_SET_RPM", 1, ERPM=1))
    clock.run_until(T0)
    assert rx.recv(0) is not None and rx.recv(0) is None
    rx_clock.node.pause()
    tx.send(cf.vesc_frame("VESC_SET_RPM", 1, ERPM=2))
    clock.run_until(T0 + NS)
    assert rx.recv(0) is None  # held while stopped
    rx_clock.node.resume()
    clock.run_until(T0 + NS)
    assert cf.decode(rx.recv(0)).signals["ERPM"] == 2
    rx_clock.node.kill()
    tx.send(cf.vesc_frame("VESC_SET_RPM", 1, ERPM=3))
    clock.run_until(T0 + 2 * NS)
    assert rx.recv(0) is None
    tx.shutdown()
    rx.shutdown()


def test_the_emulated_motor_controller_answers_over_it():
    clock, channels = _setup()
    agent = InProcessCanBus("car7", channels=channels, clock=clock.node_clock("agent/7"))
    hw_bus = InProcessCanBus("car7", channels=channels, clock=clock.node_clock("emulator/7"))
    car = VirtualCar()

    def on_frame(msg: can.Message) -> None:  # as an emulator shell on the clock would
        for reply in car.receive(msg, clock.now_ns() / NS):
            hw_bus.send(reply)

    hw_bus.add_listener(on_frame)
    agent.send(cf.vesc_frame("VESC_PING", 1, SenderId=2))
    clock.run_until(T0 + NS)
    replies = [cf.decode(m) for m in iter(lambda: agent.recv(0), None)]
    assert [r.name for r in replies] == ["VESC_PONG"] and car.received == 1
    agent.shutdown()
    hw_bus.shutdown()
