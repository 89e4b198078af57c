"""A CAV's references and events as the messages that carry them."""

from __future__ import annotations

from mainframe.cav import NS, Event, Ref
from mainframe.coordinator import PlanAnswer
from schemas.header import Header
from schemas.mainframe import PlanAnswerMsg, ZoneEvent
from schemas.vehicle import FollowRef, Reference, SpeedRef, StopRef, TrajectoryRef


def reference_message(ref: Ref, header: Header, now_ns: int) -> Reference:
    """The message for `ref`, valid from now (a stop holds until replaced)."""
    if ref.kind == "trajectory":
        return TrajectoryRef(header, now_ns, ref.valid_until_ns, ref.path, ref.s0, ref.t0_ns,
                             ref.tf_ns, ref.a, ref.b, ref.c, ref.d)
    if ref.kind == "speed":
        return SpeedRef(header, now_ns, ref.valid_until_ns, ref.path, ref.speed, ref.accel)
    if ref.kind == "follow":
        return FollowRef(header, now_ns, ref.valid_until_ns, ref.path, ref.leader, ref.headway_s,
                         ref.standstill_m, ref.speed)
    return StopRef(header, now_ns, ref.path, ref.stop_s)


def answer_message(answer: PlanAnswer, epoch_ns: int, compute_us: float) -> PlanAnswerMsg:
    """A coordinator's answer (times in s from the run's epoch) as a message (Unix ns)."""
    return PlanAnswerMsg(answer.vehicle, answer.path, answer.feasible,
                         epoch_ns + round(answer.t0 * NS), epoch_ns + round(answer.tf * NS),
                         answer.a, answer.b, answer.c, answer.d, answer.binding, answer.reason,
                         compute_us)


def event_message(event: Event, header: Header, path: str, epoch_ns: int) -> ZoneEvent:
    plan = None
    if event.answer is not None:
        plan = answer_message(event.answer, epoch_ns, event.compute_us)
    return ZoneEvent(header, event.kind, event.vehicle, event.zone, path, event.t_ns, event.v,
                     plan)
