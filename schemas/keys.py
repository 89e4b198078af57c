"""The registry of key expressions: every key minicity uses, its message type, under a prefix.

No code outside this module builds a key by hand. A `Topic` is a pub/sub stream, a `Service` a
queryable (request → reply), a `Token` a liveliness token. Patterns are relative to the prefix
(default `minicity`, configurable so that two experiments can share one router) and name
their parameters in braces; each parameter fills exactly one key chunk.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from schemas import admin, aerial, foxglove, mainframe, mocap, vehicle
from schemas.station import StationStatus

T = TypeVar("T")
R = TypeVar("R")

_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")
_PARAM = re.compile(r"\{(\w+)\}")


def check_chunk(value: str, what: str) -> str:
    """A value that fills one key chunk: no '/', wildcards, spaces or Zenoh's reserved marks."""
    if not _CHUNK.fullmatch(value):  # not `match`: its `$` also matches before a final '\n'
        raise ValueError(f"{what} {value!r} is not a valid key chunk (letters, digits, _ . -)")
    return value


def node_name(kind: str, id: str) -> str:
    """A process's node name, `kind/id` (fault rules select processes with it); `id` may be
    `*` for every process of the kind."""
    return f"{kind}/{id if id == '*' else check_chunk(id, 'id')}"


@dataclass(frozen=True, slots=True)
class _Pattern:
    pattern: str  # relative to the prefix, e.g. "vehicle/{car}/status"
    params: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", tuple(_PARAM.findall(self.pattern)))

    def fill(self, params: dict[str, str], wildcard: bool) -> str:
        unknown = set(params) - set(self.params)
        if unknown:
            raise ValueError(f"{self.pattern}: unknown parameter(s) {sorted(unknown)}")
        parts = {}
        for name in self.params:
            if name in params:
                parts[name] = check_chunk(str(params[name]), name)
            elif wildcard:
                parts[name] = "*"
            else:
                raise ValueError(f"{self.pattern}: missing parameter {name!r}")
        return self.pattern.format(**parts)


@dataclass(frozen=True, slots=True)
class Topic(_Pattern, Generic[T]):
    """A pub/sub stream of one message type."""

    type: Any = None
    schema_name: str = ""
    # Block the publisher rather than drop when a link is congested. Real-time streams drop:
    # congestion control travels with each message through the router, so a blocking stream
    # would let one slow subscriber (the recorder, say) hold up every car's control loop; they
    # are renewed many times a second anyway. Logs, plans and e-stops block: none may be lost.
    reliable: bool = True
    express: bool = False  # send at once, without batching (low-latency control data)


@dataclass(frozen=True, slots=True)
class Service(_Pattern, Generic[T, R]):
    """A queryable: a request of one type answered by a reply of another."""

    request: Any = None
    reply: Any = None


@dataclass(frozen=True, slots=True)
class Token(_Pattern):
    """A liveliness token: present while its process lives."""


# Not express: a router forwards a burst of bodies' truth to the mocap bridge in a few
# segments instead of one each (60 bodies at 100 Hz: the bridge 45 → 25–28 % of a core).
TRUTH = Topic("truth/{body}", type=vehicle.TruthPose, schema_name="minicity.TruthPose",
              reliable=False)
# Not express: a frame's poses go out in one batch (express, 60 bodies were 60 writes, and a
# full transmit queue stalled `put` for up to 11 ms; batched, 1.3 ms at most).
MOCAP = Topic("mocap/{body}", type=vehicle.MocapPose, schema_name="minicity.MocapPose",
              reliable=False)
# Every body at once, at 20 Hz (not under mocap/: a subscriber to every pose must not get it).
SCENE = Topic("scene/{bridge}", type=vehicle.MocapScene, schema_name="minicity.MocapScene",
              reliable=False)
REFERENCE = Topic("vehicle/{car}/reference", type=vehicle.Reference,
                  schema_name="minicity.Reference", reliable=False, express=True)
# Car to car: a follower's feed-forward (express: the law is only as good as it is fresh).
V2V = Topic("vehicle/{car}/v2v", type=vehicle.V2VState, schema_name="minicity.V2VState",
            reliable=False, express=True)
STATUS = Topic("vehicle/{car}/status", type=vehicle.VehicleStatus,
               schema_name="minicity.VehicleStatus", reliable=False)
MANUAL = Topic("vehicle/{car}/manual", type=vehicle.ManualCommand,
               schema_name="minicity.ManualCommand", reliable=False, express=True)
ESTOP = Topic("estop", type=vehicle.EStop, schema_name="minicity.EStop", express=True)
VIZ_POSE = Topic(
    "viz/pose/{body}", type=foxglove.PoseInFrame, schema_name="foxglove.PoseInFrame", reliable=False
)
VIZ_TF = Topic(
    "viz/tf/{body}",
    type=foxglove.FrameTransform,
    schema_name="foxglove.FrameTransform",
    reliable=False,
)
VIZ_SCENE = Topic(
    "viz/scene/{name}",
    type=foxglove.SceneUpdate,
    schema_name="foxglove.SceneUpdate",
    reliable=False,
)
FAULT_RULES = Topic("admin/faults", type=admin.FaultRuleSet, schema_name="minicity.FaultRuleSet")
BENCH = Topic("bench/{stream}", type=admin.BenchSample, schema_name="minicity.BenchSample")
# Not under mocap/: a subscriber to every pose (mocap/*) must never receive a health report.
MOCAP_HEALTH = Topic(
    "health/mocap/{bridge}", type=mocap.MocapHealth, schema_name="minicity.MocapHealth"
)
ZONE_EVENT = Topic("mainframe/events", type=mainframe.ZoneEvent, schema_name="minicity.ZoneEvent")
MAINFRAME_STATUS = Topic("mainframe/status", type=mainframe.MainframeStatus,
                         schema_name="minicity.MainframeStatus")
RUN_CONTROL = Topic("admin/run", type=mainframe.RunControl, schema_name="minicity.RunControl")

# Aerial agents (one per drone): high-level commands in, every outcome and the status out.
DRONE_COMMAND = Topic("drone/{drone}/command", type=aerial.DroneCommand,
                      schema_name="minicity.DroneCommand", express=True)
DRONE_RESULT = Topic("drone/{drone}/result", type=aerial.CommandResult,
                     schema_name="minicity.CommandResult")
DRONE_STATUS = Topic("drone/{drone}/status", type=aerial.DroneStatus,
                     schema_name="minicity.DroneStatus")

# Driver stations (one per human-driven car): what each is doing, at 2 Hz.
STATION_STATUS = Topic("station/{station}/status", type=StationStatus,
                       schema_name="minicity.StationStatus")

LINK_REPORT = Service("admin/link/{kind}/{id}", request=admin.LinkQuery, reply=admin.LinkReport)

CLOCK = Service("admin/clock/{kind}/{id}", request=admin.ClockQuery, reply=admin.ClockReading)

ALIVE = Token("alive/{kind}/{id}")

TOPICS: tuple[Topic[Any], ...] = (
    TRUTH,
    MOCAP,
    SCENE,
    REFERENCE,
    V2V,
    STATUS,
    MANUAL,
    ESTOP,
    VIZ_POSE,
    VIZ_TF,
    VIZ_SCENE,
    FAULT_RULES,
    BENCH,
    MOCAP_HEALTH,
    ZONE_EVENT,
    MAINFRAME_STATUS,
    RUN_CONTROL,
    DRONE_COMMAND,
    DRONE_RESULT,
    DRONE_STATUS,
    STATION_STATUS,
)
PLAN = Service("coord/{zone}/plan", request=mainframe.PlanQueryMsg, reply=mainframe.PlanAnswerMsg)

SERVICES: tuple[Service[Any, Any], ...] = (LINK_REPORT, CLOCK, PLAN)
TOKENS: tuple[Token, ...] = (ALIVE,)


class Keys:
    """The registry bound to one prefix: builds keys and tells what a received key is."""

    def __init__(self, prefix: str = "minicity") -> None:
        for chunk in prefix.split("/"):
            check_chunk(chunk, "prefix chunk")
        self.prefix = prefix
        self._matchers: list[tuple[re.Pattern[str], _Pattern]] = []
        for entry in (*TOPICS, *SERVICES, *TOKENS):
            rx = re.escape(entry.pattern)
            for name in entry.params:
                rx = rx.replace(re.escape("{" + name + "}"), f"(?P<{name}>[^/]+)")
            self._matchers.append((re.compile(f"^{re.escape(prefix)}/{rx}$"), entry))
        self._cache: dict[str, tuple[_Pattern, dict[str, str]] | None] = {}

    def key(self, entry: _Pattern, **params: str) -> str:
        """The concrete key for `entry`; every parameter is required."""
        return f"{self.prefix}/{entry.fill(params, wildcard=False)}"

    def expr(self, entry: _Pattern, **params: str) -> str:
        """A key expression for `entry`; parameters left out match anything."""
        return f"{self.prefix}/{entry.fill(params, wildcard=True)}"

    def everything(self) -> str:
        """The key expression for every key under the prefix."""
        return f"{self.prefix}/**"

    def match(self, key: str) -> tuple[_Pattern, dict[str, str]] | None:
        """What `key` is (its topic, service or token) and its parameters, or None."""
        if key in self._cache:
            return self._cache[key]
        found = None
        for rx, entry in self._matchers:
            m = rx.match(key)
            if m:
                found = (entry, m.groupdict())
                break
        if len(self._cache) < 100_000:
            self._cache[key] = found
        return found

    def topic_of(self, key: str) -> Topic[Any] | None:
        found = self.match(key)
        return found[0] if found and isinstance(found[0], Topic) else None

    def relative(self, key: str) -> str:
        """`key` without the prefix (for display)."""
        return key[len(self.prefix) + 1 :] if key.startswith(self.prefix + "/") else key
