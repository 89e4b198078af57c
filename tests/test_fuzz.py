"""Fuzzing every place untrusted bytes enter the stack, in-process, with hypothesis: Zenoh
payloads of every topic in the registry, the queryables (a coordinator's plan service and every
link's report), CAN frames (the agent, the virtual car, the loopback transport), MAVLink
datagrams (both ends' parsers, the aerial agent, the emulated autopilot) and replayed or
reordered messages. Nothing may raise that is not the documented rejection, and every
rejection is counted.

The real receive functions run here, not copies, behind a real Zenoh session: a `Link` opened
as an isolated peer (no endpoint, no scouting, a prefix of its own) whose own puts and queries
reach its own subscriptions and queryables through Zenoh. Garbage across real processes is
tested elsewhere (test_link, test_agent, test_drone_mavlink, test_drone_processes,
test_mocap_emulated).
"""

from __future__ import annotations

import base64
import contextlib
import enum
import inspect
import itertools
import logging
import logging.handlers
import math
import socket
import time
import types
import uuid
from collections.abc import Callable, Iterator
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import can
import msgspec
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from drones.agent.core import AerialCore, BodyTrack
from drones.agent.core import AgentParams as AerialParams
from drones.agent.mavlink import MAX_ABS, AgentMavlink
from drones.client import DroneClient
from drones.emulator.autopilot import Autopilot, AutopilotParams
from drones.emulator.dynamics import Drone, DroneParams
from drones.emulator.vehicle import VehicleMavlink
from drones.mavlink_udp import Endpoint, MavlinkUdp
from helpers import examples
from mainframe.mainframe_cli import Mainframe
from mainframe.mapfile import load_map
from mainframe.scenario import load_scenario
from minicity.config import LinkConfig
from minicity.faults import check_rule
from minicity.link import Link, Subscription
from schemas import canframes as cf
from schemas import codec, keys
from schemas.admin import FaultRule, FaultRuleSet, LinkQuery, LinkReport
from schemas.aerial import CommandResult, DroneStatus, GoTo
from schemas.header import Header
from schemas.mainframe import PlanAnswerMsg, PlanQueryMsg, RunControl
from schemas.vehicle import EStop, MocapPose, SpeedRef, StopRef, TrajectoryRef
from vehicle_agent.agent_cli import AgentShell
from vehicle_agent.canbus import pack, unpack
from vehicle_agent.hardware import VirtualCar
from vehicle_agent.onboard import AgentCore, command_frames

NS = 1_000_000_000
T0 = 1_800_000_000 * NS
H = Header("fuzz/0", 0, T0)
FUZZ = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large,
                              HealthCheck.filter_too_much, HealthCheck.function_scoped_fixture],
}
UNIONS = (Union, types.UnionType)
NONE = type(None)


# --- a Link on a real Zenoh session that nothing else can reach -------------------------------
def isolated_config() -> LinkConfig:
    """A peer that connects to nothing, listens nowhere and gossips with nobody (a Link never
    scouts by multicast): no packet leaves the process, yet its own puts reach its own
    subscribers and its own queries its own queryables. Under a prefix of its own, too."""
    return LinkConfig(mode="peer", connect=[], listen=[], gossip=False,
                      prefix=f"fuzz-{uuid.uuid4().hex[:12]}")


@contextlib.contextmanager
def real_link(kind: str = "fuzz", id: str = "0", follow_faults: bool = False
              ) -> Iterator[Link]:
    with Link(isolated_config(), kind, id, follow_faults=follow_faults) as link:
        yield link
        info = link.session.info  # and it met nobody
        assert list(info.peers_zid()) == list(info.routers_zid()) == []


# One session per test function, shared by all of hypothesis' examples (hence the health check
# for function-scoped fixtures is off in FUZZ): each example takes fresh keys or counts deltas.
@pytest.fixture
def link() -> Iterator[Link]:
    with real_link() as lk:
        yield lk


@pytest.fixture
def faults_link() -> Iterator[Link]:
    """A link that follows fault rule sets and answers for its report, as every process's."""
    with real_link(follow_faults=True) as lk:
        yield lk


_fresh = itertools.count()


def fresh_params(entry: keys.Topic[Any] | keys.Service[Any, Any]) -> dict[str, str]:
    """Values of their own for the entry's key parameters: a concrete key no other example
    (and no earlier subscription) uses."""
    n = next(_fresh)
    return {name: f"x{n}" for name in entry.params}


def handled(s: dict[str, int]) -> int:
    """Payloads a subscription is done with (each ends in exactly one of these)."""
    return (s["delivered"] + s["bad_payload"] + s["oversize"] + s["handler_errors"]
            + s["fault_dropped"])


def settle(sub: Subscription[Any], n: int, timeout_s: float = 5.0) -> dict[str, int]:
    """The subscription's counters once it is done with `n` payloads in all: Zenoh hands them
    over in a thread of its own."""
    deadline = time.monotonic() + timeout_s
    while handled(s := stats(sub)) < n:
        if time.monotonic() > deadline:
            raise AssertionError(f"{n} payloads expected, {handled(s)} handled: {s}")
        time.sleep(0.001)
    return s


def wait_until(cond: Callable[[], bool], timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError("not in time")
        time.sleep(0.001)


def ask(link: Link, key: str, payload: bytes | None, timeout_s: float = 5.0
        ) -> tuple[list[bytes], list[str]]:
    """A query through the session (no payload when None): the ok and the error replies."""
    kwargs = {} if payload is None else {"payload": payload}
    ok, err = [], []
    for reply in link.session.get(key, timeout=timeout_s, **kwargs):
        if reply.ok is not None:
            ok.append(reply.ok.payload.to_bytes())
        else:
            err.append(reply.err.payload.to_bytes().decode())
    return ok, err


def stats(sub: Subscription[Any]) -> dict[str, int]:
    return msgspec.structs.asdict(sub.stats)


# --- JSON values of a message type, valid and invalid ---------------------------------------
class Raw:
    """JSON text to splice in as it is (NaN, 1e999 and huge integers have no Python value)."""

    def __init__(self, text: bytes) -> None:
        self.text = text

    def __repr__(self) -> str:
        return f"Raw({self.text[:40]!r})"


def dump(value: Any) -> bytes:
    raws: list[bytes] = []

    def sub(v: Any) -> Any:
        if isinstance(v, Raw):
            raws.append(v.text)
            return f"\x00raw{len(raws) - 1}\x00"
        if isinstance(v, dict):
            return {k: sub(x) for k, x in v.items()}
        if isinstance(v, list):
            return [sub(x) for x in v]
        return v

    out = msgspec.json.encode(sub(value))
    for i, text in enumerate(raws):
        out = out.replace(msgspec.json.encode(f"\x00raw{i}\x00"), text)
    return out


def decodes(payload: bytes, tp: Any) -> bool:
    try:
        msgspec.json.decode(payload, type=tp)
    except (msgspec.DecodeError, msgspec.ValidationError):
        return False
    return True


def unwrap(tp: Any) -> tuple[Any, dict[str, Any]]:
    """A type without Annotated, and its msgspec constraints."""
    meta: dict[str, Any] = {}
    while get_origin(tp) is Annotated:
        tp, *extras = get_args(tp)
        for m in extras:
            if isinstance(m, msgspec.Meta):
                for name in ("ge", "le", "pattern", "max_length"):
                    if getattr(m, name) is not None:
                        meta[name] = getattr(m, name)
    return tp, meta


def is_struct(tp: Any) -> bool:
    return inspect.isclass(tp) and issubclass(tp, msgspec.Struct)


def is_array_like(tp: Any) -> bool:
    """A struct sent as a JSON array of its fields' values, in order (compact)."""
    return is_struct(tp) and tp.__struct_config__.array_like


_VALID: dict[str, st.SearchStrategy[Any]] = {}


def valid(tp: Any) -> st.SearchStrategy[Any]:
    """JSON values (Python) that decode as `tp`."""
    key = repr(tp)
    if key not in _VALID:
        _VALID[key] = _valid(tp)
    return _VALID[key]


def _valid(tp: Any) -> st.SearchStrategy[Any]:
    base, meta = unwrap(tp)
    origin, args = get_origin(base), get_args(base)
    if origin in UNIONS:
        return st.one_of([valid(a) for a in args])
    if origin is Literal:
        return st.sampled_from(args)
    if origin is list:
        return st.lists(valid(args[0]), max_size=2)
    if origin is tuple:
        return st.tuples(*map(valid, args)).map(list)
    if origin is dict:
        return st.dictionaries(valid(args[0]), valid(args[1]), max_size=2)
    if base is bool:
        return st.booleans()
    if base is int:
        return st.integers(meta.get("ge", -(2**63)), meta.get("le", 2**63 - 1))
    if base is float:
        return st.floats(meta.get("ge", -1e9), meta.get("le", 1e9), allow_nan=False)
    if base is str:
        if "pattern" in meta:
            return st.from_regex(meta["pattern"], fullmatch=True)
        return st.text(max_size=8)
    if base is bytes:
        return st.binary(max_size=6).map(lambda b: base64.b64encode(b).decode())
    if base is NONE:
        return st.none()
    if inspect.isclass(base) and issubclass(base, enum.Enum):
        return st.sampled_from([m.value for m in base])
    if is_array_like(base):  # every field, the optional ones too
        return st.tuples(*(valid(f.type) for f in msgspec.structs.fields(base))).map(list)
    if is_struct(base):
        required, optional = {}, {}
        for f in msgspec.structs.fields(base):
            (required if f.required else optional)[f.encode_name] = valid(f.type)
        s = st.fixed_dictionaries(required, optional=optional)
        cfg = base.__struct_config__
        if cfg.tag is not None:
            tag_field, tag = cfg.tag_field, cfg.tag
            s = s.map(lambda d: {tag_field: tag, **d})
        return s
    raise TypeError(f"no strategy for {tp!r}")


def _fields(cls: Any) -> dict[str, Any]:
    return {f.encode_name: f for f in msgspec.structs.fields(cls)}


def nodes(value: Any, tp: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[tuple[Any, ...], Any]]:
    """(path, declared type) of every value in a valid JSON value of `tp`, the root first."""
    yield path, tp
    base, _ = unwrap(tp)
    if get_origin(base) in UNIONS:
        member = next((a for a in get_args(base) if decodes(dump(value), a)), None)
        if member is None:
            return
        base, _ = unwrap(member)
    origin, args = get_origin(base), get_args(base)
    if origin is list:
        for i, v in enumerate(value):
            yield from nodes(v, args[0], (*path, i))
    elif origin is tuple:
        for i, (v, a) in enumerate(zip(value, args, strict=True)):
            yield from nodes(v, a, (*path, i))
    elif origin is dict:
        for k, v in value.items():
            yield from nodes(v, args[1], (*path, k))
    elif is_array_like(base):
        for i, (v, f) in enumerate(zip(value, msgspec.structs.fields(base), strict=False)):
            yield from nodes(v, f.type, (*path, i))
    elif is_struct(base):
        fields = _fields(base)
        for name, v in value.items():
            if name in fields:
                yield from nodes(v, fields[name].type, (*path, name))


def get(value: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        value = value[p]
    return value


def replace(value: Any, path: tuple[Any, ...], new: Any) -> Any:
    if not path:
        return new
    head, rest = path[0], path[1:]
    if isinstance(value, dict):
        return {**value, head: replace(value[head], rest, new)}
    out = list(value)
    out[head] = replace(out[head], rest, new)
    return out


def kinds(tp: Any) -> set[str]:
    """The JSON kinds a type accepts."""
    base, _ = unwrap(tp)
    origin, args = get_origin(base), get_args(base)
    if origin in UNIONS:
        return set().union(*(kinds(a) for a in args))
    if origin is Literal:
        return {"string" if isinstance(a, str) else "int" for a in args}
    if origin in (list, tuple) or is_array_like(base):
        return {"array"}
    if origin is dict or is_struct(base):
        return {"object"}
    if base is float:
        return {"int", "float"}
    if inspect.isclass(base) and issubclass(base, enum.IntEnum):
        return {"int"}
    return {bool: {"bool"}, int: {"int"}, str: {"string"}, bytes: {"string"},
            NONE: {"null"}}[base]


NONFINITE = [Raw(b"NaN"), Raw(b"Infinity"), Raw(b"-Infinity"), Raw(b"1e999"), Raw(b"-1e999")]
WRONG = {"string": "x", "int": 7, "float": 0.5, "bool": True, "null": None, "array": [1],
         "object": {"zz": 1}}
NOT_IDENTS = ["", "a/b", "a b", "*", "$x", "car7\n", "x" * 65, "é"]


def _number(x: float | int) -> Raw:
    return Raw(repr(x).encode())


def bad_values(tp: Any, value: Any) -> list[tuple[str, Any]]:
    """Values that must not decode where a value of `tp` (now `value`) is expected."""
    out: list[tuple[str, Any]] = [("nonfinite", r) for r in NONFINITE]
    accepted = kinds(tp)
    out += [("wrong type", v) for k, v in WRONG.items() if k not in accepted]
    base, _ = unwrap(tp)
    members = ([a for a in get_args(base) if a is not NONE] if get_origin(base) in UNIONS
               else [tp])
    if len(members) > 1:  # a tagged union of structs
        tag_fields = {m.__struct_config__.tag_field for m in members if is_struct(m)}
        if isinstance(value, dict):
            out += [("bad tag", {**value, f: "no-such-tag"}) for f in tag_fields if f in value]
        return out
    base, meta = unwrap(members[0])
    origin = get_origin(base)
    if base in (int, float):
        step = 1 if base is int else 1.0
        if "ge" in meta:
            out.append(("below range", _number(meta["ge"] - step)))
        if "le" in meta:
            out.append(("above range", _number(meta["le"] + step)))
            if base is int:
                out.append(("above range", Raw(b"1" + b"0" * 400)))
    elif base is str and "pattern" in meta:
        assert meta["pattern"].startswith("^[A-Za-z0-9_.\\-]{1,64}")  # only Ident has one
        out += [("not an identifier", s) for s in NOT_IDENTS]
    elif origin is Literal:
        out.append(("literal", "no-such-choice"))
    elif inspect.isclass(base) and issubclass(base, enum.IntEnum):
        out.append(("enum", 99))
    elif origin is tuple and isinstance(value, list):
        out.append(("tuple length", value[:-1]))
    elif origin is list and "max_length" in meta and value:
        n = meta["max_length"] + 1
        out.append(("too long", (value * n)[:n]))
    elif is_array_like(base) and isinstance(value, list):
        required = sum(f.required for f in msgspec.structs.fields(base))
        if required:
            out.append((f"only {required - 1} fields", value[: required - 1]))
    elif is_struct(base) and isinstance(value, dict):
        for name, f in _fields(base).items():
            if f.required and name in value:
                out.append((f"missing {name}", {k: v for k, v in value.items() if k != name}))
        if base.__struct_config__.forbid_unknown_fields:
            out.append(("unknown field", {**value, "zz_unknown": 1}))
    return out


any_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner,
                                                                max_size=3),
    max_leaves=8,
)


def shaped_garbage(tp: Any) -> st.SearchStrategy[Any]:
    """Objects with the type's field names (and tag) holding any JSON at all."""
    base, _ = unwrap(tp)
    members = get_args(base) if get_origin(base) in UNIONS else (base,)
    options = []
    for m in members:
        if is_struct(m):
            fields = {name: any_json for name in _fields(m)}
            cfg = m.__struct_config__
            if cfg.tag is not None:
                fields[cfg.tag_field] = st.just(cfg.tag)
            options.append(st.fixed_dictionaries({}, optional=fields))
    return st.one_of(options)


# --- 1. every topic: random bytes, wrong types, bad fields, oversize -------------------------
@pytest.mark.hil
@pytest.mark.parametrize("topic", keys.TOPICS, ids=lambda t: t.pattern)
@settings(max_examples=examples(12), **FUZZ)
@given(data=st.data())
def test_every_topic_counts_every_bad_payload_and_delivers_only_valid_messages(link, topic, data):
    got: list[Any] = []
    sub = link.subscribe(topic, got.append, apply_faults=False, **fresh_params(topic))
    try:
        messages = data.draw(st.lists(valid(topic.type), min_size=1, max_size=2), "messages")
        good, bad = [], []
        for m in messages:
            good.append(dump(m))
            assert decodes(good[-1], topic.type), "the generator made an invalid message"
            # every value of the message replaced, in turn, by every value its type forbids
            for path, tp in nodes(m, topic.type):
                for what, new in bad_values(tp, get(m, path)):
                    assert not decodes(dump(new), tp), (path, what, new)  # bad on its own
                    bad.append(dump(replace(m, path, new)))
        noise = data.draw(st.lists(st.binary(max_size=64) | any_json.map(dump)
                                   | shaped_garbage(topic.type).map(dump), max_size=6), "noise")
        verdicts = [decodes(p, topic.type) for p in noise]
        oversize = data.draw(st.booleans(), "oversize")
        big = ([good[0] + b" " * (link.config.max_payload_bytes - len(good[0]) + 1)]
               if oversize else [])

        payloads = [*good, *bad, *noise, *big]
        for payload in payloads:
            link.session.put(sub.expr, payload)
        s = settle(sub, len(payloads))
    finally:
        sub.close()

    n_ok = len(good) + sum(verdicts)
    assert s["received"] == len(payloads)
    assert s["oversize"] == len(big)
    assert s["bad_payload"] == len(bad) + len(noise) - sum(verdicts)
    assert s["delivered"] == len(got) == n_ok and s["handler_errors"] == 0
    for msg in got:  # what was delivered is clean: it survives a round trip unchanged
        assert codec.decode(codec.encode(msg), topic.type) == msg
    assert got[: len(good)] == [codec.decode(p, topic.type) for p in good]


@pytest.mark.hil
@pytest.mark.parametrize("topic", keys.TOPICS, ids=lambda t: t.pattern)
@settings(max_examples=examples(2), **FUZZ)
@given(data=st.data())
def test_the_size_limit_is_exact_and_counted(link, topic, data):
    sub = link.subscribe(topic, lambda _msg: None, apply_faults=False, **fresh_params(topic))
    try:
        limit = link.config.max_payload_bytes
        payload = dump(data.draw(valid(topic.type)))
        at_limit = payload + b" " * (limit - len(payload))  # valid JSON of exactly the limit
        link.session.put(sub.expr, at_limit)
        link.session.put(sub.expr, at_limit + b" ")
        link.session.put(sub.expr, b"[" * (limit + 1))  # never even parsed
        s = settle(sub, 3)
    finally:
        sub.close()
    assert s | {"key": ""} == {"key": "", "received": 3, "delivered": 1, "bad_payload": 0,
                               "oversize": 2, "handler_errors": 0, "fault_dropped": 0}


def _int_fields() -> Iterator[tuple[str, str, Any]]:
    seen: set[Any] = set()

    def walk(tp: Any) -> Iterator[tuple[str, str, Any]]:
        base, _ = unwrap(tp)
        for a in get_args(base) if get_origin(base) else ():
            yield from walk(a)
        if is_struct(base) and base not in seen:
            seen.add(base)
            for f in msgspec.structs.fields(base):
                yield base.__name__, f.name, f.type
                yield from walk(f.type)

    for entry in (*keys.TOPICS, *keys.SERVICES):
        for tp in (entry.type,) if isinstance(entry, keys.Topic) else (entry.request,
                                                                       entry.reply):
            yield from walk(tp)


def test_every_nanosecond_field_is_bounded_so_no_consumer_overflows():
    """A JSON integer has no limit; `(t - now) / 1e9` raises OverflowError beyond ~1e308.
    Every *_ns integer of every message must stop at int64 (the year 2262)."""
    unbounded = set()
    for cls, name, tp in _int_fields():
        base, meta = unwrap(tp)
        if name.endswith("_ns") and base is int and meta.get("le", math.inf) > 2**63 - 1:
            unbounded.add((cls, name))
    assert unbounded == set()
    # and what an unbounded time does to a consumer: the agent's core drops it, not dies
    core = _car()
    core.on_pose(MocapPose(H, "car7", 1, 10**400, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    assert core.step(T0).kind == "brake" and core.rejected == 1 and core.pose is None


def test_key_chunks_and_identifiers_refuse_a_trailing_newline():
    with pytest.raises(ValueError):
        keys.check_chunk("car7\n", "body")
    assert not decodes(b'{"header": {"source": "s", "seq": 0, "stamp_ns": 0}, "body": "car7\\n",'
                       b' "x": 0, "y": 0, "yaw": 0}', keys.TRUTH.type)


# --- the link's own inputs: fault rule sets and its report queryable ------------------------
rule_keys = st.sampled_from(["m/**", "**", "minicity/mocap/*", "a/b", "a//b", "", "/a", "a/",
                             "a/**/**", "a#b", "a?b", "**x"])


@pytest.mark.hil
@settings(max_examples=examples(40), **FUZZ)
@given(st.lists(st.tuples(rule_keys, rule_keys, st.booleans()), min_size=1, max_size=6),
       st.lists(st.binary(max_size=40), max_size=3))
def test_fault_rule_sets_that_cannot_apply_are_counted_and_not_installed(faults_link, rules,
                                                                          garbage):
    link = faults_link
    expr = link.keys.expr(keys.FAULT_RULES)
    (sub,) = [s for s in link._subscriptions if s.expr == expr]
    before = stats(sub)
    # the link lives through every example: versions go on from the one it holds
    installed = link.faults.version
    base, refused = max(installed, 0), 0
    for version, (key, nodes_expr, inverted) in enumerate(rules, start=base + 1):
        rule = FaultRule(key=key, nodes=nodes_expr, blackouts=[(2.0, 1.0)] if inverted else [])
        try:
            check_rule(rule)
            installed = version
        except ValueError:
            refused += 1
        link.session.put(expr, codec.encode(FaultRuleSet(H, version, T0, [rule])))
    for payload in garbage:
        link.session.put(expr, payload)
    s = settle(sub, handled(before) + len(rules) + len(garbage))
    assert link.faults.version == installed
    assert s["received"] - before["received"] == len(rules) + len(garbage)
    assert s["bad_payload"] - before["bad_payload"] == refused + len(garbage)
    assert s["delivered"] - before["delivered"] == len(rules) - refused
    assert s["handler_errors"] == s["oversize"] == s["fault_dropped"] == 0
    # the link's report says so too
    ok, err = ask(link, link.keys.key(keys.LINK_REPORT, kind="fuzz", id="0"), b"{}")
    (report,) = [codec.decode(r, LinkReport) for r in ok]
    assert not err and report.rules_version == installed
    (reported,) = [s for s in report.subscriptions if s.key == expr]
    assert reported == sub.stats


@pytest.mark.hil
@settings(max_examples=examples(60), **FUZZ)
@given(st.lists(st.none() | st.binary(max_size=40) | any_json.map(dump), max_size=8))
def test_the_link_report_queryable_answers_garbage_with_an_error(faults_link, payloads):
    link = faults_link
    key = link.keys.key(keys.LINK_REPORT, kind="fuzz", id="0")
    for payload in [*payloads, b"{}"]:
        ok, err = ask(link, key, payload)
        assert len(ok) + len(err) == 1  # one answer, whatever came
        if payload is None or decodes(payload, LinkQuery):
            assert codec.decode(ok[0], LinkReport).node == link.node
        else:
            assert err[0].startswith("bad request")


@pytest.mark.hil
def test_a_refused_request_is_answered_at_once_whatever_keeps_the_log_record():
    held = logging.handlers.MemoryHandler(1000, flushLevel=logging.CRITICAL)  # keeps records
    link_log = logging.getLogger("minicity.link")
    link_log.addHandler(held)
    try:
        with Link(isolated_config(), "fuzz", "0") as link:
            start = time.monotonic()
            ok, err = ask(link, link.keys.key(keys.LINK_REPORT, kind="fuzz", id="0"), b"",
                          timeout_s=1.0)
            assert ok == [] and [e.split(":")[0] for e in err] == ["bad request"]
            assert time.monotonic() - start < 0.5
    finally:
        link_log.removeHandler(held)
        held.close()


# --- 2. a coordinator's plan service ---------------------------------------------------------
SCENARIO = load_scenario("corridor")
ZONES = list(SCENARIO.road.zones)
PATHS = sorted({p for z in SCENARIO.road.zones.values() for p in z.paths})


VEHICLES = {v.id: v.path for v in SCENARIO.spec.vehicles}


@pytest.fixture
def mainframe() -> Iterator[tuple[Mainframe, Link]]:
    with real_link("mainframe", "0") as link:
        yield Mainframe(SCENARIO, link, use_truth=False), link


def start_run(mf: Mainframe, link: Link) -> None:
    """A new run, started as the runner starts one (through RUN_CONTROL): a world of its own,
    with no plans in it yet, so that every example begins alike on the one session."""
    run = mf.run + 1
    mf.started.clear()  # the previous example's run is over
    link.session.put(link.keys.key(keys.RUN_CONTROL),
                     codec.encode(RunControl(H, "start", run, 1, T0)))
    wait_until(lambda: mf.run == run)
    assert mf.world is not None and mf.world.epoch_ns == T0


def plan_answer(ok: list[bytes], err: list[str]) -> PlanAnswerMsg:
    assert not err
    (answer,) = [codec.decode(r, PlanAnswerMsg) for r in ok]  # decodable: no NaN
    return answer


plan_queries = st.builds(
    PlanQueryMsg,
    # mostly the run's own vehicles (their requests reach the planner), some strangers
    vehicle=st.sampled_from(sorted(VEHICLES))
    | st.from_regex(r"[A-Za-z0-9_.\-]{1,8}", fullmatch=True),
    path=st.sampled_from([*PATHS, "nope"]),
    t0_ns=st.one_of(st.integers(0, 2**63 - 1), st.integers(T0 - 10 * NS, T0 + 100 * NS)),
    v0=st.floats(0.0, 1e12) | st.floats(0.0, 1.0),
    length=st.floats(0.0, 1e12) | st.floats(0.0, 0.5),
)


@pytest.mark.hil
@settings(max_examples=examples(40), **FUZZ)
@example(requests=[("merge", b'{"vehicle":"2","path":"E","t0_ns":0,"v0":0.0,"length":0.0}')])
@example(requests=[("roundabout", b'{"vehicle":"1","path":"E","t0_ns":9223372036854774952,'
                                  b'"v0":0.0,"length":0.0}')])
@example(requests=[("merge", b'{"vehicle":"1","path":"E","t0_ns":1799999990000000000,'
                             b'"v0":0.5,"length":0.0}')])  # all three found by hypothesis
@given(st.lists(st.tuples(st.sampled_from(ZONES),
                          st.none() | st.binary(max_size=40) | any_json.map(dump)
                          | shaped_garbage(PlanQueryMsg).map(dump) | plan_queries.map(dump)),
                min_size=1, max_size=10))
def test_the_plan_service_answers_every_request_and_lives(mainframe, requests):
    mf, link = mainframe
    start_run(mf, link)
    plans, planned = mf.plans, 0
    zones = {z: HeldPlans() for z in ZONES}  # what each coordinator holds, from its answers
    for zone, payload in requests:
        ok, err = ask(link, link.keys.key(keys.PLAN, zone=zone), payload)
        assert len(ok) + len(err) == 1
        if payload is not None and decodes(payload, PlanQueryMsg):
            asked = codec.decode(payload, PlanQueryMsg)
            answer = plan_answer(ok, err)
            assert (answer.vehicle, answer.path) == (asked.vehicle, asked.path)
            assert answer.feasible or answer.reason
            if VEHICLES.get(asked.vehicle) != asked.path:  # not in the run, or not on it
                assert not answer.feasible and answer.binding == "vehicle"
            elif asked.path not in SCENARIO.road.zones[zone].paths:
                assert not answer.feasible and answer.binding == "path"
            elif not -10 * NS <= asked.t0_ns - T0 <= 24 * 3600 * NS:  # decades off the run
                assert not answer.feasible and answer.binding == "time"
            else:
                planned += 1
                zones[zone].answered(asked, answer)
        else:
            assert err and err[0].startswith("bad request")
    assert mf.plans - plans == planned  # only the run's vehicles, on their paths, reach it
    # still serving: a sound request gets a plan, unless what the zone holds rules it out
    zone = ZONES[-1]
    path = next(iter(SCENARIO.road.zones[zone].paths))
    vehicle = next(v for v, p in VEHICLES.items() if p == path)
    final = PlanQueryMsg(vehicle, path, T0 + 3600 * NS, 0.3)
    answer = plan_answer(*ask(link, link.keys.key(keys.PLAN, zone=zone), codec.encode(final)))
    assert (answer.vehicle, answer.path) == (vehicle, path)
    feasible, refused_by = zones[zone].expect(final)
    assert answer.feasible == feasible
    assert feasible or answer.binding.partition(":")[0] == refused_by


class HeldPlans:
    """The test's model of one coordinator, kept from its answers: the plans it holds (in
    planning order) and the vehicles it refused (they block their path until they exit)."""

    def __init__(self) -> None:
        self.held: dict[str, tuple[PlanQueryMsg, PlanAnswerMsg]] = {}
        self.unplanned: dict[str, PlanQueryMsg] = {}

    def answered(self, q: PlanQueryMsg, a: PlanAnswerMsg) -> None:
        mine = self.held.get(q.vehicle)
        if mine is not None and mine[0] == q:  # asked again: the same answer
            assert a == mine[1]
        elif mine is not None and list(self.held)[-1] != q.vehicle:  # planned against: kept
            assert not a.feasible and a.binding == f"held:{list(self.held)[-1]}"
        elif a.feasible:  # a new plan, or one in place of its own
            self.held.pop(q.vehicle, None)
            self.held[q.vehicle] = (q, a)
            self.unplanned.pop(q.vehicle, None)
        elif mine is None and a.binding != "order":  # refused: it blocks its path
            self.unplanned[q.vehicle] = q

    def expect(self, q: PlanQueryMsg) -> tuple[bool, str]:
        """Whether a sound query later than every other gets a plan; if not, the kind of its
        binding."""
        if q.vehicle in self.held and list(self.held)[-1] != q.vehicle:
            return False, "held"
        if any(u != q.vehicle and p.path == q.path and p.t0_ns <= q.t0_ns
               for u, p in self.unplanned.items()):
            return False, "rear"
        return True, ""


@pytest.mark.hil
def test_a_request_from_a_vehicle_not_in_the_run_does_not_block_the_zone(mainframe):
    mf, link = mainframe
    start_run(mf, link)
    zone, path = ZONES[0], next(iter(SCENARIO.road.zones[ZONES[0]].paths))
    key = link.keys.key(keys.PLAN, zone=zone)
    elsewhere = next(v for v, p in VEHICLES.items() if p != path)
    for stranger in ("intruder", elsewhere):  # not in the run; in it, but not on that path
        refused = plan_answer(*ask(link, key, codec.encode(
            PlanQueryMsg(stranger, path, T0 + NS, 1e12))))
        assert not refused.feasible and refused.binding == "vehicle" and refused.reason
    assert mf.plans == 0  # the planner never saw them
    real = next(v for v, p in VEHICLES.items() if p == path)
    answer = plan_answer(*ask(link, key, codec.encode(PlanQueryMsg(real, path, T0 + 5 * NS, 0.3))))
    assert answer.feasible and mf.plans == 1


# --- 3. CAN ----------------------------------------------------------------------------------
ROAD = load_map("roundabout")
VESC_ID = 1
DBC = cf.database().messages


def _car() -> AgentCore:
    core = AgentCore(ROAD, "7")
    core.on_status(0.0, T0)
    return core


def _on_path(k: int, capture_ns: int, s: float = 1.0) -> MocapPose:
    """Car 7 on path P1 at arc length s, facing along it."""
    p = ROAD.paths["P1"].pose(s)
    return MocapPose(H, "car7", k, capture_ns, p.x, p.y, 0.0, 0.0, 0.0, math.sin(p.heading / 2),
                     math.cos(p.heading / 2))


def _dbc_frame(m: Any, node: int, data: bytes) -> can.Message:
    if m.is_extended_frame:
        return can.Message(arbitration_id=m.frame_id | node, is_extended_id=True, data=data)
    if len(data) == 4:
        data = data[:3] + bytes([sum(data[:3]) & 0xFF])  # a right checksum: reach the ranges
    return can.Message(arbitration_id=m.frame_id, is_extended_id=False, data=data)


def _raw_signals(m: Any) -> st.SearchStrategy[bytes]:
    """A frame's data from raw signal values over their whole bit width, whatever the DBC's
    ranges say (what a faulty or forged controller could send)."""
    def raw(sig: Any) -> st.SearchStrategy[int]:
        lo, hi = ((-(2 ** (sig.length - 1)), 2 ** (sig.length - 1) - 1) if sig.is_signed
                  else (0, 2**sig.length - 1))
        return st.integers(lo, hi)
    return st.fixed_dictionaries({sig.name: raw(sig) for sig in m.signals}).map(
        lambda values: bytes(m.encode(values, scaling=False, strict=False)))


can_frames = st.one_of(
    # anything at all, data lengths 0–8 and beyond (python-can does not check unless asked)
    st.builds(lambda arb, ext, data, rtr, err: can.Message(
        arbitration_id=arb, is_extended_id=ext, data=data, is_remote_frame=rtr,
        is_error_frame=err, check=False),
        st.integers(0, 2**29 - 1) | st.integers(-2, 2**32), st.booleans(),
        st.binary(max_size=8) | st.binary(min_size=9, max_size=64),
        st.booleans(), st.just(False) | st.booleans()),
    # our own frames' ids with random bytes of any length
    st.builds(_dbc_frame, st.sampled_from(DBC), st.sampled_from([0, VESC_ID, 2, 255]),
              st.binary(max_size=9)),
    # our own frames, the right length, any raw signal values (servo checksums right)
    st.sampled_from(DBC).flatmap(lambda m: st.builds(
        _dbc_frame, st.just(m), st.sampled_from([VESC_ID, 255]), _raw_signals(m))),
    # our own STATUS, any raw values (ERPM beyond the DBC's ±200000 used to crash the agent)
    st.builds(_dbc_frame, st.just(cf.database().get_message_by_name("VESC_STATUS")),
              st.just(VESC_ID), _raw_signals(cf.database().get_message_by_name("VESC_STATUS"))),
    # a valid STATUS of ours
    st.builds(lambda erpm: cf.vesc_frame("VESC_STATUS", VESC_ID, ERPM=erpm, Current=0.0,
                                         Duty=0.0), st.integers(-200000, 200000)),
)


def _decode_error(msg: can.Message) -> bool:
    try:
        cf.decode(msg)
    except cf.FrameError:
        return True
    return False


@pytest.mark.hil
@settings(max_examples=examples(150), **FUZZ)
@given(st.lists(can_frames, min_size=1, max_size=12), st.booleans())
def test_the_agent_counts_bad_frames_and_keeps_commanding_valid_frames(link, frames_in,
                                                                        driving):
    core = _car()
    shell = AgentShell(core, link, None, VESC_ID, 50.0)  # type: ignore[arg-type]  # no bus
    if driving:
        core.on_reference(StopRef(H, T0, "P1") if len(frames_in) % 2 else
                          SpeedRef(H, T0, T0 + 10 * NS, "P1", 0.3))
    expected_bad, fresh = 0, False
    for msg in frames_in:
        # only the own STATUS is decoded; the other VESC status frames are for the log
        log_only = (msg.is_extended_id and msg.arbitration_id >> 8 in cf.VESC_STATUS_COMMANDS
                    and msg.arbitration_id != (cf.STATUS << 8 | VESC_ID))
        bad = not log_only and _decode_error(msg)
        expected_bad += bad
        if not bad and not log_only and cf.decode(msg).name == "VESC_STATUS" and (
                cf.decode(msg).node == VESC_ID):
            fresh = True
        shell.on_frame(msg)
    assert shell.bad_frames == expected_bad and shell.can_rx == len(frames_in)
    assert (core.status_rx_ns != T0) == fresh  # (the shell stamps frames with the wall clock)
    assert math.isfinite(core.wheel_speed)
    assert abs(core.wheel_speed) <= core.params.car.speed(200000) + 1e-9
    now = core.status_rx_ns + NS // 100 if fresh else T0 + NS
    core.on_pose(_on_path(1, now))
    for k in range(3):
        cmd = core.step(now + k * NS // 50)
        motor, servo = command_frames(cmd, VESC_ID, k)  # encodable: within the DBC's ranges
        assert cf.decode(motor).name in ("VESC_SET_RPM", "VESC_SET_CURRENT_BRAKE")
        assert cf.decode(servo).name == "SERVO_CMD"
    if not fresh:  # the motor controller is silent: the car brakes
        assert cmd.kind == "brake" and core.mode == "fault"


@settings(max_examples=examples(150), **FUZZ)
@given(st.lists(can_frames, min_size=1, max_size=12))
def test_the_virtual_car_counts_bad_frames_and_its_own_frames_stay_valid(frames_in):
    car = VirtualCar()
    t, rejected, taken = 100.0, 0, 0
    for msg in frames_in:
        bad = _decode_error(msg)
        frame = None if bad else cf.decode(msg)
        rejected += bad
        taken += frame is not None and frame.node in (None, car.params.vesc_id, 255)
        replies = car.receive(msg, t)
        assert all(cf.decode(r).name == "VESC_PONG" for r in replies)
        for _ in range(2):
            t += 0.01
            car.step(0.01, t)
            for out in car.due_frames(t):
                cf.decode(out)  # the emulator never sends what it would itself refuse
    assert (car.rejected, car.received) == (rejected, taken)
    state = car.motor.state
    assert all(math.isfinite(v) for v in (state.v, state.current, car.servo.angle))
    assert abs(car.motor.erpm) <= car.motor.params.erpm_limit + 1e-6


@settings(max_examples=examples(300), **FUZZ)
@given(st.binary(max_size=40) | st.builds(
    lambda head, body: head + body,
    st.builds(lambda flags, dlc, n, arb: b"MCAN\x01" + bytes([flags, dlc, n])
              + arb.to_bytes(4, "little") + b"\x00" * 8,
              st.integers(0, 255), st.integers(0, 255), st.integers(0, 255),
              st.integers(0, 2**32 - 1)),
    st.binary(max_size=70)))
def test_the_loopback_bus_takes_a_frame_or_a_value_error_from_any_datagram(datagram):
    try:
        msg = unpack(datagram, "car7")
    except ValueError:
        return
    assert len(msg.data) <= (64 if msg.is_fd else 8)
    assert 0 <= msg.arbitration_id < (1 << 29 if msg.is_extended_id else 1 << 11)
    assert unpack(pack(msg), "car7").equals(msg, timestamp_delta=None)


# --- 4. MAVLink ------------------------------------------------------------------------------
_INT_RANGES = {"int8_t": (-(2**7), 2**7 - 1), "uint8_t": (0, 2**8 - 1),
               "int16_t": (-(2**15), 2**15 - 1), "uint16_t": (0, 2**16 - 1),
               "int32_t": (-(2**31), 2**31 - 1), "uint32_t": (0, 2**32 - 1),
               "int64_t": (-(2**63), 2**63 - 1), "uint64_t": (0, 2**64 - 1)}
AGENT_KINDS = [mav.MAVLink_heartbeat_message, mav.MAVLink_local_position_ned_message,
               mav.MAVLink_attitude_message, mav.MAVLink_extended_sys_state_message,
               mav.MAVLink_sys_status_message, mav.MAVLink_statustext_message,
               mav.MAVLink_command_ack_message, mav.MAVLink_home_position_message]
VEHICLE_KINDS = [mav.MAVLink_heartbeat_message, mav.MAVLink_command_long_message,
                 mav.MAVLink_set_mode_message, mav.MAVLink_set_position_target_local_ned_message,
                 mav.MAVLink_vision_position_estimate_message,
                 mav.MAVLink_set_gps_global_origin_message, mav.MAVLink_param_request_list_message]


def _field(kind: str, length: int) -> st.SearchStrategy[Any]:
    if kind == "char":
        return st.binary(max_size=length)
    one = (st.floats(width=32) if kind == "float" else st.floats() if kind == "double"
           else st.integers(*_INT_RANGES[kind]))
    return st.lists(one, min_size=length, max_size=length) if length else one


def mavlink_message(classes: list[Any], **fixed: st.SearchStrategy[Any]
                    ) -> st.SearchStrategy[Any]:
    """Messages of these kinds with any field values at all (NaN and infinities included)."""
    def of(cls: Any) -> st.SearchStrategy[Any]:
        fields = [fixed.get(n, _field(t, n_))
                  for n, t, n_ in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths,
                                      strict=True)]
        return st.tuples(*fields).map(lambda values: cls(*values))
    return st.one_of([of(c) for c in classes])


def packed(msg: Any, sysid: int, compid: int) -> bytes:
    return bytes(msg.pack(mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)))


def parsed(data: bytes) -> list[Any]:
    parser = mav.MAVLink(None)
    return [m for m in parser.parse_buffer(data) or [] if not isinstance(m, mav.MAVLink_bad_data)]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


ids = st.integers(0, 255)
corruptions = st.sampled_from(["flip", "truncate", "crc", "junk after", "junk before"])


@pytest.mark.hil
@settings(max_examples=examples(250), **FUZZ)
@given(st.lists(st.tuples(mavlink_message(AGENT_KINDS + VEHICLE_KINDS), ids, ids), min_size=1,
                max_size=3),
       st.none() | st.tuples(corruptions, st.integers(0, 10_000), st.integers(1, 255)),
       st.binary(max_size=60))
def test_the_mavlink_parser_drops_and_counts_every_datagram_that_is_not_whole_packets(
        msgs, corruption, noise):
    with MavlinkUdp(Endpoint("udpin", "127.0.0.1", 0), 255, 190) as udp:
        bufs = [packed(m, s, c) for m, s, c in msgs]
        data = bytearray(b"".join(bufs))
        unknown = 0
        if corruption is not None:
            how, where, x = corruption
            if how == "flip":  # in the first packet: one byte changed
                i = where % len(bufs[0])
                data[i] ^= x
                msgid = int.from_bytes(data[7:10], "little")
                if 7 <= i <= 9 and msgid not in mav.mavlink_map:
                    unknown = 1  # pymavlink cannot check the CRC of a message it does not know
            elif how == "truncate":  # the last packet cut short (never at a packet boundary)
                del data[len(data) - 1 - where % (len(bufs[-1]) - 1):]
            elif how == "crc":
                data[len(bufs[0]) - 1 - where % 2] ^= x
            elif how == "junk after":
                data += b"\x00" + noise
            else:
                data[:0] = b"\x00" + noise
        got = udp._parse(bytes(data), ("127.0.0.1", 9))
        if corruption is None:  # whole packets: all delivered as sent, none counted bad
            assert udp.bad == 0 and len(got) == len(msgs) == udp.rx_messages
            for m, (orig, s, c) in zip(got, msgs, strict=True):
                assert m.get_type() == orig.get_type()
                assert (m.get_srcSystem(), m.get_srcComponent()) == (s, c)
                for name in orig.fieldnames:
                    assert _same(getattr(m, name), getattr(orig, name)) or (
                        isinstance(getattr(orig, name), bytes))  # char arrays come back as str
        elif unknown:
            assert (udp.bad, udp.unknown) == (0, 1) and len(got) == len(msgs) - 1
        else:
            assert udp.bad == 1 and udp.rx_messages == len(got)
            if how in ("flip", "crc", "truncate") and len(msgs) == 1:
                assert got == []
        # random bytes alone: nothing delivered, one bad datagram (or, when they happen to
        # frame a message id pymavlink does not know, whose CRC it cannot check: unknown)
        bad0, unknown0 = udp.bad, udp.unknown
        assert udp._parse(noise, ("127.0.0.1", 9)) == []
        assert udp.bad == bad0 + 1 or udp.unknown > unknown0


@pytest.mark.hil
def test_garbage_datagrams_teach_no_peer():
    with MavlinkUdp(Endpoint("udpin", "127.0.0.1", 0), 7, 1) as udp, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        hb = packed(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), 255, 190)
        garbage = [b"", b"\xfd", hb[:-1], hb[:5] + b"\x00" + hb[6:], b"\xfe" * 300]
        for g in garbage:
            s.sendto(g, udp.local_address)
        _drain(udp, len(garbage))
        assert udp.bad == len(garbage) and udp.peers() == []
        s.sendto(hb, udp.local_address)
        assert len(_drain(udp, 1)) == 1
        assert udp.peers() == [s.getsockname()]


def _drain(udp: MavlinkUdp, datagrams: int) -> list[Any]:
    """What `datagrams` more datagrams held (loopback: they arrive within milliseconds)."""
    out: list[Any] = []
    target = udp.rx_datagrams + datagrams
    for _ in range(400):
        out += udp.receive()
        if udp.rx_datagrams >= target:
            return out
        time.sleep(0.005)
    raise AssertionError("datagrams did not arrive")


@settings(max_examples=examples(200), **FUZZ)
@given(st.lists(st.tuples(mavlink_message(AGENT_KINDS + VEHICLE_KINDS),
                          st.sampled_from([3, 3, 3, 4, 255]), st.sampled_from([1, 1, 0, 190])),
                min_size=1, max_size=25))
def test_the_aerial_agent_survives_any_telemetry_and_its_status_stays_publishable(msgs):
    core = AerialCore(AerialParams(drone="3"))
    bridge = AgentMavlink(core, 3)
    now, foreign, invalid = T0, 0, 0
    for orig, sysid, compid in msgs:
        (msg,) = parsed(packed(orig, sysid, compid))
        kind = msg.get_type()
        if (sysid, compid) != (3, 1) or kind == "HEARTBEAT" and (
                msg.type == mav.MAV_TYPE_GCS or msg.autopilot == mav.MAV_AUTOPILOT_INVALID):
            foreign += 1
        elif kind == "LOCAL_POSITION_NED":
            values = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
            invalid += not all(math.isfinite(v) and abs(v) <= MAX_ABS for v in values)
        elif kind == "ATTITUDE":
            invalid += not (math.isfinite(msg.yaw) and abs(msg.yaw) <= MAX_ABS)
        now += NS // 50
        bridge.receive(msg, now)
        core.step(now)
        actions, _ = core.take()
        for out in bridge.messages(actions, now):
            packed(out, 255, 191)  # what the agent sends in answer packs
    assert bridge.counters["rx"] == len(msgs)
    assert (bridge.counters["foreign"], bridge.counters["invalid"]) == (foreign, invalid)
    status = core.status(Header("aerial/3", 0, now), now, bridge.counters)
    assert codec.decode(codec.encode(status), DroneStatus) == status  # subscribers can read it


@settings(max_examples=examples(150), **FUZZ)
@given(st.lists(st.tuples(
    mavlink_message(VEHICLE_KINDS, target_system=st.sampled_from([0, 3, 3, 3, 9]),
                    target_component=st.sampled_from([0, 1, 1, 1, 190]),
                    command=st.sampled_from([11, 20, 21, 22, 176, 192, 400, 511, 512, 520])
                    | st.integers(0, 2**16 - 1)),
    ids), min_size=1, max_size=20))
def test_the_emulated_autopilot_survives_any_message_and_keeps_flying_sanely(msgs):
    drone = Drone(DroneParams(gust_accel=0.0))
    vehicle = VehicleMavlink(Autopilot(AutopilotParams(), drone, 3))
    now, not_for_me = T0, 0
    for orig, sysid in msgs:
        (msg,) = parsed(packed(orig, sysid, 190))
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "SET_POSITION_TARGET_LOCAL_NED"):
            not_for_me += msg.target_system not in (0, 3) or msg.target_component not in (0, 1)
        elif kind in ("SET_MODE", "SET_GPS_GLOBAL_ORIGIN"):
            not_for_me += msg.target_system not in (0, 3)
        vehicle.receive(msg, now)
        for _ in range(3):
            now += NS // 100
            vehicle.ap.step(0.01, now)
            for out in vehicle.outgoing(now):
                packed(out, 3, 1)
    assert vehicle.counters.get("not_for_me", 0) == not_for_me
    assert all(math.isfinite(v) for v in (drone.x, drone.y, drone.z, drone.vx, drone.vy,
                                          drone.vz, drone.yaw))
    assert drone.z >= 0.0


@pytest.mark.hil
def test_the_drone_client_counts_garbage_and_matches_results_to_their_commands(link):
    client = DroneClient(link, "3")
    mine = client.goto(1.0, 2.0, 1.0)
    result_expr = link.keys.expr(keys.DRONE_RESULT, drone="3")
    status_expr = link.keys.expr(keys.DRONE_STATUS, drone="3")
    subs = {s.expr: s for s in link._subscriptions}
    garbage = [b"", b"\x00", b"null", b"[1e999]", b'{"outcome": "completed"}']
    for g in garbage:
        link.session.put(result_expr, g)
        link.session.put(status_expr, g)
    ok = CommandResult(H, "3", mine.id, "goto", "accepted")
    for r in (CommandResult(H, "3", "someone.else.1", "goto", "completed"), ok):
        link.session.put(result_expr, codec.encode(r))
    results = settle(subs[result_expr], len(garbage) + 2)
    status = settle(subs[status_expr], len(garbage))
    assert mine.results == [ok] and client.status is None
    assert results["bad_payload"] == status["bad_payload"] == len(garbage)
    assert (results["delivered"], status["delivered"]) == (2, 0)
    assert isinstance(mine.cmd, GoTo) and mine.accepted(0.0)


# --- 5. replayed and reordered messages ------------------------------------------------------
poses = st.lists(st.tuples(st.integers(0, 50), st.booleans(), st.floats(-5, 5)), min_size=1,
                 max_size=10)


def _pose(k: int, tracked: bool, x: float, body: str = "car7") -> MocapPose:
    return MocapPose(Header("mocap/0", k, T0 + k * NS // 100), body, k, T0 + k * NS // 100, x,
                     0.0, 0.0, 0.0, 0.0, 0.0, 1.0, tracked)


@settings(max_examples=examples(200), **FUZZ)
@given(poses, st.randoms(use_true_random=False))
def test_a_replayed_or_late_pose_never_replaces_a_newer_one(sent, rng):
    arrivals = [_pose(*p) for p in sent]
    arrivals += rng.sample(arrivals, k=len(arrivals) // 2)  # replays
    rng.shuffle(arrivals)  # and any order
    core, track = _car(), BodyTrack()
    for p in arrivals:
        core.on_pose(p)
        if p.tracked:
            track.update(p)
    tracked = [p for p in arrivals if p.tracked]
    if not tracked:
        assert core.pose is None and track.poses == 0
        return
    newest = max(p.capture_ns for p in tracked)
    assert core.pose is not None and core.pose.capture_ns == newest
    assert track.capture_ns == newest
    assert track.x in {p.x for p in tracked if p.capture_ns == newest}


@settings(max_examples=examples(100), **FUZZ)
@given(st.integers(101, 10**12).map(lambda ms: ms * 1_000_000) | st.integers(2**62, 2**63 - 1),
       st.booleans())
def test_a_pose_stamped_in_the_future_is_dropped_and_the_car_brakes(ahead_ns, driving):
    core = _car()
    if driving:
        core.on_reference(SpeedRef(H, T0, T0 + 10 * NS, "P1", 0.3))
    now = T0 + NS // 10
    core.on_status(0.0, now)
    core.on_pose(_pose(1, True, 0.5))
    core.on_pose(MocapPose(H, "car7", 2, now + ahead_ns, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    cmd = core.step(now)
    assert cmd.kind == "brake" and "pose_future" in core.faults and core.rejected == 1
    assert core.pose is None
    fresh = MocapPose(H, "car7", 3, now + NS // 100, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    core.on_pose(fresh)  # real poses are taken again
    assert core.pose is fresh


@settings(max_examples=examples(100), **FUZZ)
@given(st.integers(1, 10**9), st.sampled_from(["trajectory", "speed"]), st.floats(0.0, 0.8))
def test_a_replayed_stale_reference_never_makes_the_car_drive_on(late_ns, kind, speed):
    core = _car()
    old = (SpeedRef(H, T0, T0 + NS, "P1", 0.5) if kind == "speed" else
           TrajectoryRef(H, T0, T0 + NS, "P1", 0.0, T0, T0 + 3 * NS, 0.0, 0.0, 0.5, 0.0))
    now = T0 + NS + late_ns
    core.on_reference(StopRef(Header("mainframe/0", 5, now - 1), now - 1, "P1"))
    core.on_reference(old)  # the old one, replayed after its validity
    core.on_status(core.params.car.erpm(speed), now)
    core.on_pose(_on_path(1, now))
    cmd = core.step(now)
    assert core.mode == "stopping" and "reference_stale" in core.faults
    # braking, or ramping down from the speed it has: never faster
    assert cmd.kind == "brake" or cmd.value < core.params.car.erpm(speed)


class _Bus:
    def __init__(self) -> None:
        self.sent: list[can.Message] = []

    def send(self, msg: can.Message) -> None:
        self.sent.append(msg)


@pytest.mark.hil
@pytest.mark.parametrize("what", ["estop", "reference"])
def test_a_replayed_older_message_does_not_override_a_newer_one(link, what):
    core = _car()
    bus = _Bus()
    shell = AgentShell(core, link, bus, VESC_ID, 50.0)  # type: ignore[arg-type]
    sub = (link.subscribe(keys.ESTOP, shell.on_estop) if what == "estop"  # as agent_cli does
           else link.subscribe(keys.REFERENCE, shell.on_reference, car="7"))
    sent = 0

    def send(msg: Any) -> None:  # one at a time: the replay comes after what it replays
        nonlocal sent
        link.session.put(sub.expr, codec.encode(msg))
        sent += 1
        settle(sub, sent)

    mf = Header("mainframe/0", 0, T0)
    if what == "estop":
        send(EStop(Header("mainframe/0", 1, T0 + 1), True, "collision"))
        assert core.estop and cf.decode(bus.sent[0]).name == "VESC_SET_CURRENT_BRAKE"
        send(EStop(mf, False))  # stamped before the e-stop: older
        assert core.estop and core.estop_reason == "collision" and core.rejected == 1
        send(EStop(Header("mainframe/0", 2, T0 + 2), False))  # a newer release does release
        assert not core.estop and core.rejected == 1
    else:
        stop = StopRef(Header("mainframe/0", 1, T0 + 1), T0 + 1, "P1")
        send(stop)
        send(SpeedRef(mf, T0, T0 + 10 * NS, "P1", 0.5))  # stamped before the stop: older
        assert core.reference == stop and core.rejected == 1
        go = SpeedRef(Header("mainframe/0", 2, T0 + 2), T0 + 2, T0 + 10 * NS, "P1", 0.5)
        send(go)  # a newer one is taken
        assert core.reference == go and core.rejected == 1
    assert stats(sub)["delivered"] == 3  # the stale one is the core's to refuse, and counted
