"""`minicity plan --requests IN.jsonl --out OUT.jsonl`: minimal exit times for a file of requests.

One JSON request per input line (the contract of issue 3); one answer per line, same order:

    {"id", "feasible": true, "tf", "T", "a", "b", "c", "d", "compute_us"}
    {"id", "feasible": false, "reason"}
    {"id", "error"}                       a malformed line; the rest is still answered

Beyond the contract's fields a request may carry `length` (its own, default 0.1 m), `offset`
and `until` on a rear entry (merges, diverges), a `merge` list of {traj, length, p_i, p_j}
(ALGORITHM.md §3), and a `reserved` list of {p_i, t_from, t_to}: conflict points an
uncontrolled (human-driven) car may occupy in that window. Unknown fields are errors: a
misspelt constraint list must not be ignored. Blank lines are skipped. compute_us is the time
of the planning call alone.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import msgspec

from mainframe.feasibility import Limits
from mainframe.planning import (
    CAR_LENGTH,
    LateralConstraint,
    MergeConstraint,
    Plan,
    PlanRequest,
    RearConstraint,
    ReservationConstraint,
    plan,
)
from mainframe.safety import Safety
from mainframe.trajectory import Trajectory
from minicity.arguments import in_file, out_file
from minicity.errors import InputError

# A finite real: the bounds reject the infinities an overflowing literal such as 1e999 gives.
Real = Annotated[float, msgspec.Meta(ge=-1e12, le=1e12)]


class TrajIn(msgspec.Struct, forbid_unknown_fields=True):
    t0: Real
    tf: Real
    a: Real
    b: Real
    c: Real
    d: Real


class RearIn(msgspec.Struct, forbid_unknown_fields=True):
    traj: TrajIn
    length: Real
    offset: Real = 0.0
    until: Real | None = None


class LateralIn(msgspec.Struct, forbid_unknown_fields=True):
    traj: TrajIn
    p_i: Real
    p_j: Real
    clear_i: Real | None = None
    clear_j: Real | None = None


class MergeIn(msgspec.Struct, forbid_unknown_fields=True):
    traj: TrajIn
    length: Real
    p_i: Real
    p_j: Real


class ReservedIn(msgspec.Struct, forbid_unknown_fields=True):
    p_i: Real
    t_from: Real
    t_to: Real


class LimitsIn(msgspec.Struct, forbid_unknown_fields=True):
    vmin: Real
    vmax: Real
    umin: Real
    umax: Real


class SafetyIn(msgspec.Struct, forbid_unknown_fields=True):
    gamma: Real
    rho: Real


class RequestIn(msgspec.Struct, forbid_unknown_fields=True):
    id: str
    S: Real
    v0: Real
    t0: Real
    limits: LimitsIn
    safety: SafetyIn
    rear: list[RearIn] = []
    lateral: list[LateralIn] = []
    merge: list[MergeIn] = []
    reserved: list[ReservedIn] = []
    length: Real = CAR_LENGTH


_decoder = msgspec.json.Decoder(RequestIn)
_encoder = msgspec.json.Encoder()


def _traj(t: TrajIn) -> Trajectory:
    return Trajectory(t.t0, t.tf, t.a, t.b, t.c, t.d)


@contextmanager
def _at(where: str) -> Iterator[None]:
    """Prefix a ValueError's message with the JSON path it concerns."""
    try:
        yield
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def to_request(raw: RequestIn) -> PlanRequest:
    """The planner's request for a decoded line; ValueError names the field that is wrong."""
    rear, lateral, merge, reserved = [], [], [], []
    for k, r in enumerate(raw.rear):
        with _at(f"$.rear[{k}]"):
            rear.append(RearConstraint(_traj(r.traj), r.length, r.offset, r.until))
    for k, x in enumerate(raw.lateral):
        with _at(f"$.lateral[{k}]"):
            lateral.append(LateralConstraint(_traj(x.traj), x.p_i, x.p_j, x.clear_i, x.clear_j))
    for k, m in enumerate(raw.merge):
        with _at(f"$.merge[{k}]"):
            merge.append(MergeConstraint(_traj(m.traj), m.length, m.p_i, m.p_j))
    for k, w in enumerate(raw.reserved):
        with _at(f"$.reserved[{k}]"):
            reserved.append(ReservationConstraint(w.p_i, w.t_from, w.t_to))
    lim, sf = raw.limits, raw.safety
    with _at("$.limits"):
        limits = Limits(lim.vmin, lim.vmax, lim.umin, lim.umax)
    with _at("$.safety"):
        safety = Safety(sf.gamma, sf.rho)
    with _at("$"):
        return PlanRequest(
            raw.S, raw.v0, raw.t0, limits, safety, rear=tuple(rear), lateral=tuple(lateral),
            merge=tuple(merge), reserved=tuple(reserved), length=raw.length,
        )  # fmt: skip


def _raw_id(line: bytes) -> Any:
    """The line's "id" if it is JSON with a scalar id, for error answers; else None."""
    try:
        obj = msgspec.json.decode(line)
    except msgspec.DecodeError:
        return None
    value = obj.get("id") if isinstance(obj, dict) else None
    return value if isinstance(value, str | int | float) else None


def answer(line: bytes, number: int) -> dict[str, Any]:
    """The answer to one input line (line `number`, 1-based)."""
    try:
        raw = _decoder.decode(line)
        request = to_request(raw)
    except (msgspec.DecodeError, ValueError) as exc:  # msgspec.ValidationError is a DecodeError
        return {"id": _raw_id(line), "error": f"line {number}: {exc}"}
    start = time.perf_counter_ns()
    try:
        result = plan(request)
    except ValueError as exc:
        return {"id": raw.id, "error": f"line {number}: {exc}"}
    except Exception as exc:  # a planner bug must not cost the other lines their answers
        return {"id": raw.id, "error": f"line {number}: internal error: {exc!r}"}
    compute_us = round((time.perf_counter_ns() - start) / 1e3, 1)
    if not isinstance(result, Plan):
        return {"id": raw.id, "feasible": False, "reason": result.reason}
    traj = result.trajectory
    return {
        "id": raw.id,
        "feasible": True,
        "tf": traj.tf,
        "T": result.T,
        "a": traj.a,
        "b": traj.b,
        "c": traj.c,
        "d": traj.d,
        "compute_us": compute_us,
    }


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--requests", required=True, type=in_file, help="JSONL file of requests")
    parser.add_argument("--out", required=True, type=out_file, help="JSONL file for the answers")


def run(args: argparse.Namespace) -> int:
    try:
        lines = Path(args.requests).read_bytes().splitlines()
    except OSError as exc:
        raise InputError(str(args.requests), "", exc.strerror or str(exc)) from None
    answers = [
        _encoder.encode(answer(line, k)) + b"\n"
        for k, line in enumerate(lines, start=1)
        if line.strip()
    ]
    try:
        Path(args.out).write_bytes(b"".join(answers))
    except OSError as exc:
        raise InputError(str(args.out), "", exc.strerror or str(exc)) from None
    return 0
