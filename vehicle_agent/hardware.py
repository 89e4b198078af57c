"""A virtual car's hardware: a VESC-compatible motor controller, the steering servo and the
body, speaking CAN frames as the real parts do. Pure (frames in, frames out, time given).

The motor controller accepts frames for its own id or the broadcast id, answers PING with
PONG, and sends STATUS, STATUS_4 and STATUS_5 at configurable rates (real firmware has them
off by default; the lab turns them on). The servo takes SERVO_CMD and reports SERVO_STATUS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import can

from schemas import canframes as cf
from vehicle_agent.body import Body
from vehicle_agent.motor import Motor
from vehicle_agent.servo import Servo

HW_TYPE_VESC = 0  # PONG hardware type: a VESC
TRUTH_HZ = 50.0  # how often an emulated car's ground truth goes out (`minicity emulator`)


@dataclass(frozen=True, slots=True)
class HardwareParams:
    vesc_id: int = 1
    # a VESC's two status groups (HARDWARE.md): STATUS at 50 Hz, the slow figures (STATUS_4:
    # temperatures, input current; STATUS_5: tachometer, voltage) at 5 Hz
    status_hz: float = 50.0
    status4_hz: float = 5.0
    status5_hz: float = 5.0
    servo_status_hz: float = 50.0


@dataclass(slots=True)
class VirtualCar:
    params: HardwareParams = field(default_factory=HardwareParams)
    motor: Motor = field(default_factory=Motor)
    servo: Servo = field(default_factory=Servo)
    body: Body = field(default_factory=Body)
    rejected: int = 0  # frames that were not ours or did not decode
    received: int = 0
    steps: int = 0  # physics steps integrated
    t: float | None = None  # [s] the physics is integrated up to here
    _next: dict[str, float] = field(default_factory=dict)
    _next_any: float = -math.inf  # the earliest of `_next`: nothing is due before it
    _servo_counter: int = 0

    def receive(self, msg: can.Message, now: float) -> list[can.Message]:
        """Apply one frame from the bus; return the frames sent in reply (PONG)."""
        try:
            frame = cf.decode(msg)
        except cf.FrameError:
            self.rejected += 1
            return []
        if frame.node is not None and frame.node not in (self.params.vesc_id, cf.VESC_BROADCAST):
            return []  # for another controller on the bus
        self.received += 1
        sig = frame.signals
        if frame.name == "VESC_SET_DUTY":
            self.motor.command("duty", sig["Duty"], now)
        elif frame.name == "VESC_SET_CURRENT":
            self.motor.command("current", sig["Current"], now)
        elif frame.name == "VESC_SET_CURRENT_BRAKE":
            self.motor.command("brake", sig["Current"], now)
        elif frame.name == "VESC_SET_RPM":
            self.motor.command("rpm", sig["ERPM"], now)
        elif frame.name == "VESC_PING":
            return [cf.vesc_frame("VESC_PONG", self.params.vesc_id,
                                  ControllerId=self.params.vesc_id, HwType=HW_TYPE_VESC)]
        elif frame.name == "SERVO_CMD":
            self.servo.command(math.radians(sig["Angle"]), bool(sig["Enable"]), now)
        return []

    def step(self, dt: float, now: float) -> None:
        self.steps += 1
        self.motor.step(dt, now)
        self.servo.step(dt, now)
        self.body.step(dt, self.motor.state.v, self.servo.wheel_angle)

    def advance(self, to: float, max_dt: float) -> list[can.Message]:
        """Integrate from where the physics stands up to `to`, in equal steps of at most
        `max_dt`; the status frames that came due on the way. Call it before applying a frame
        that arrived at `to`, so a command acts from its arrival, never earlier (the first call
        only sets the clock)."""
        if self.t is None:
            self.t = to
        if to <= self.t:
            return []
        n = max(1, math.ceil((to - self.t) / max_dt - 1e-9))
        h = (to - self.t) / n
        start, out = self.t, []
        for i in range(1, n + 1):
            t = start + i * h
            self.step(h, t)
            out += self.due_frames(t)
        self.t = to
        return out

    def due_frames(self, now: float) -> list[can.Message]:
        """Status frames whose period has come round."""
        if now < self._next_any:
            return []
        out: list[can.Message] = []
        p, m = self.params, self.motor
        for name, hz in (("status", p.status_hz), ("status4", p.status4_hz),
                         ("status5", p.status5_hz), ("servo", p.servo_status_hz)):
            if hz <= 0:
                continue
            due = self._next.get(name, now)
            if now < due:
                continue
            self._next[name] = max(due + 1.0 / hz, now - 0.5 / hz)
            if name == "status":
                out.append(cf.vesc_frame("VESC_STATUS", p.vesc_id, ERPM=round(m.erpm),
                                         Current=round(m.state.current, 1),
                                         Duty=round(m.duty, 3)))
            elif name == "status4":
                out.append(cf.vesc_frame("VESC_STATUS_4", p.vesc_id,
                                         TempFet=round(m.state.temp_fet, 1),
                                         TempMotor=round(m.state.temp_motor, 1),
                                         CurrentIn=round(m.input_current, 1), PidPos=0.0))
            elif name == "status5":
                out.append(cf.vesc_frame("VESC_STATUS_5", p.vesc_id,
                                         Tachometer=int(m.state.tacho) % (1 << 31),
                                         VoltageIn=round(m.voltage, 1), Reserved=0))
            else:
                self._servo_counter = (self._servo_counter + 1) % 16
                out.append(cf.servo_frame(
                    "SERVO_STATUS", Angle=round(math.degrees(self.servo.angle), 2),
                    Failsafe=int(self.servo.failsafe), Enabled=int(self.servo.enabled),
                    Counter=self._servo_counter,
                ))
        self._next_any = min(self._next.values(), default=math.inf)
        return out
