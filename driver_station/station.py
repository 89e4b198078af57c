"""The station's decisions: who drives (the hand-over with the car's agent), what to send, and
what to warn the driver about. Pure: the process shell feeds it the car's status, e-stops and
the driver's actions with their times, and asks `step(now)` what to publish.

Hand-over, as the agent implements it (vehicle_agent.onboard.AgentCore.on_manual): the agent
takes manual commands only from its configured `--station`; request "manual" switches it to
manual mode, "auto" back. The station repeats its request in every command, so an agent that
restarts, or a command that is lost, converges on what the driver asked for. After handing
back it sends "auto" for `handback_s` (deadman released) and then stops sending. A car that
stays out of manual mode for `refused_after_s` while the station asks for it is reported as
refusing this station.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Literal

from driver_station.controls import Action
from driver_station.shaper import Shaped
from schemas.vehicle import VehicleStatus

MS = 1_000_000  # ns
Intent = Literal["none", "manual", "auto"]


@dataclass(frozen=True, slots=True)
class StationParams:
    handback_s: float = 1.0  # [s] "auto" requests sent after handing back
    refused_after_s: float = 1.0  # [s] asking for manual this long without it → refused
    status_timeout_s: float = 1.0  # [s] the agent publishes at 10 Hz
    pose_timeout_s: float = 0.2  # [s] mocap at 100 Hz; the agent's own limit is 0.1 s


@dataclass(frozen=True, slots=True)
class Command:
    """The fields of the ManualCommand to publish now."""

    speed: float
    steer: float
    deadman: bool
    request: Literal["none", "manual", "auto"]


@dataclass(frozen=True, slots=True)
class Outgoing:
    command: Command | None = None
    estop: bool | None = None  # True: engage the e-stop; False: release it


@dataclass(slots=True)
class StationCore:
    car: str
    station: str
    params: StationParams = field(default_factory=StationParams)
    intent: Intent = "none"
    intent_ns: int = 0  # when the current intent began
    status: VehicleStatus | None = None
    status_rx_ns: int = 0
    estop_engaged: bool = False
    estop_reason: str = ""
    device_ok: bool = True
    pose_ns: int = 0  # capture time of the own car's last pose
    commands: int = 0
    _pending_estop: bool | None = None
    _sent: deque[int] = field(default_factory=lambda: deque(maxlen=256))

    # --- inputs ---------------------------------------------------------------------
    def on_status(self, status: VehicleStatus, now_ns: int) -> None:
        if status.car == self.car:
            self.status, self.status_rx_ns = status, now_ns

    def on_estop(self, engaged: bool, reason: str) -> None:
        self.estop_engaged, self.estop_reason = engaged, reason

    def on_pose(self, capture_ns: int) -> None:
        self.pose_ns = max(self.pose_ns, capture_ns)

    def on_action(self, action: Action, now_ns: int) -> None:
        if action == "manual" and self.intent != "manual":
            self.intent, self.intent_ns = "manual", now_ns
        elif action == "auto" and self.intent == "manual":
            self.intent, self.intent_ns = "auto", now_ns
        elif action == "estop":
            self._pending_estop = True
        elif action == "estop_release":
            self._pending_estop = False

    # --- the step -------------------------------------------------------------------
    def step(self, now_ns: int, shaped: Shaped) -> Outgoing:
        """What to publish this period, given the shaped controls."""
        estop, self._pending_estop = self._pending_estop, None
        cmd: Command | None = None
        if self.intent == "manual":
            cmd = Command(shaped.speed, shaped.steer, shaped.deadman, "manual")
        elif self.intent == "auto":
            if now_ns - self.intent_ns <= self.params.handback_s * 1e9:
                cmd = Command(0.0, shaped.steer, False, "auto")
            else:
                self.intent, self.intent_ns = "none", now_ns
        if cmd is not None:
            self.commands += 1
            self._sent.append(now_ns)
        return Outgoing(cmd, estop)

    # --- what the driver sees -------------------------------------------------------
    def command_rate(self, now_ns: int) -> float:
        """Commands per second over the last second [Hz]."""
        return float(sum(1 for t in self._sent if now_ns - t < 1_000_000_000))

    def pose_age_ms(self, now_ns: int) -> float | None:
        return (now_ns - self.pose_ns) / MS if self.pose_ns else None

    def status_age_ms(self, now_ns: int) -> float | None:
        return (now_ns - self.status_rx_ns) / MS if self.status is not None else None

    def status_fresh(self, now_ns: int) -> bool:
        return self.status is not None and (
            now_ns - self.status_rx_ns <= self.params.status_timeout_s * 1e9)

    def refused(self, now_ns: int) -> bool:
        """The car ignores this station: manual asked for long enough, not granted."""
        p = self.params
        st = self.status
        return (self.intent == "manual" and now_ns - self.intent_ns > p.refused_after_s * 1e9
                and st is not None and self.status_fresh(now_ns)
                and st.header.stamp_ns > self.intent_ns + p.refused_after_s * 5e8
                and st.mode not in ("manual", "estop", "fault"))

    def warnings(self, now_ns: int) -> list[str]:
        """What the driver must know now, most urgent first."""
        out: list[str] = []
        st = self.status
        fresh = self.status_fresh(now_ns)
        if self.estop_engaged or (fresh and st is not None and st.mode == "estop"):
            out.append("E-STOP engaged" + (f" ({self.estop_reason})" if self.estop_reason
                                           else ""))
        if not self.device_ok:
            out.append("input device lost: braking")
        if self.refused(now_ns):
            out.append(f"car {self.car} refuses station {self.station} "
                       f"(agent started with another --station?)")
        if not fresh:
            out.append(f"no status from car {self.car}")
        elif st is not None:
            out.extend(f"car {self.car}: {f}" for f in st.faults)
        age = self.pose_age_ms(now_ns)
        if age is None:
            out.append(f"no mocap pose of car {self.car}")
        elif age > self.params.pose_timeout_s * 1e3:
            out.append(f"car {self.car} pose stale ({age:.0f} ms)")
        return out
