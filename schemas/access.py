"""Who may publish what: the lab's access-control policy, as Zenoh ACL rules.

Every process authenticates to the router with its own user name (`<kind>-<id>`, e.g.
`station-st7`, `agent-7`), and the router admits from each only the publications of its role:
a driver station its own car's manual commands, its own status and e-stops; an agent its own
car's status; the mainframe references, e-stops and its own topics; and so on. Everything else
a process does on the link (subscribe, query, reply, liveliness) is open to every
authenticated user; what the router forwards is not filtered again. Key expressions are built
here, through the key registry, like every other key.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from schemas import rmw_zenoh
from schemas.keys import (
    BENCH,
    DRONE_COMMAND,
    DRONE_RESULT,
    DRONE_STATUS,
    ESTOP,
    FAULT_RULES,
    MAINFRAME_STATUS,
    MANUAL,
    MOCAP,
    MOCAP_HEALTH,
    REFERENCE,
    RUN_CONTROL,
    SCENE,
    STATION_STATUS,
    STATUS,
    TRUTH,
    V2V,
    VIZ_POSE,
    VIZ_SCENE,
    VIZ_TF,
    ZONE_EVENT,
    Keys,
    Topic,
)

# Everything but publishing: open to every authenticated process.
INFRA_MESSAGES = ["declare_subscriber", "declare_queryable", "query", "reply", "liveliness_token",
                  "declare_liveliness_subscriber", "liveliness_query"]
# `**` never matches a hermetic `@` chunk: ROS 2's graph tokens are named on their own
EVERY_KEY = ["**", f"{rmw_zenoh.ADMIN_SPACE}/**"]


@dataclass(frozen=True, slots=True)
class Principal:
    """One process of the lab: its kind and id on the link (`kind/id`), e.g. agent/7."""

    kind: str
    id: str

    @property
    def user(self) -> str:
        return f"{self.kind}-{self.id}"


def may_publish(p: Principal) -> list[tuple[Topic[Any], dict[str, str]]]:
    """The topics (with their parameters; one left out matches any) a process may put."""
    match p.kind:
        case "mainframe":
            return [(REFERENCE, {}), (ESTOP, {}), (ZONE_EVENT, {}),
                    (MAINFRAME_STATUS, {}), (DRONE_COMMAND, {}), (VIZ_SCENE, {"name": "map"})]
        case "agent":
            return [(STATUS, {"car": p.id}), (V2V, {"car": p.id})]  # its own state only
        case "station":  # station ids are st<car>: it drives that car only
            return [(MANUAL, {"car": p.id.removeprefix("st")}),
                    (STATION_STATUS, {"station": p.id}), (ESTOP, {})]
        case "emulator":  # a car's (id 7 → body car7) or a drone's (id drone3)
            body = p.id if p.id.startswith("drone") else f"car{p.id}"
            return [(TRUTH, {"body": body})]
        case "aerial":
            return [(DRONE_STATUS, {"drone": p.id}), (DRONE_RESULT, {"drone": p.id})]
        case "mocap":
            return [(MOCAP, {}), (SCENE, {"bridge": p.id}), (MOCAP_HEALTH, {"bridge": p.id}),
                    (VIZ_POSE, {}), (VIZ_TF, {}),
                    (VIZ_SCENE, {})]
        case "runner":
            return [(RUN_CONTROL, {}), (FAULT_RULES, {}), (ESTOP, {})]
        case "ros2":  # the ROS 2 bridge: e-stops it accepts (its ROS keys: access_control)
            return [(ESTOP, {})]
        case "tool":  # the operator's command-line tools: faults, probes
            return [(FAULT_RULES, {}), (BENCH, {}), (ESTOP, {})]
        case _:  # router, recorder: they publish nothing
            return []


def access_control(keys: Keys, principals: list[Principal], routers: list[str] | None = None,
                   uplink: str | None = None) -> dict[str, Any]:
    """A router's `access_control` block: default deny; infra for all; puts by role. In a
    deployment the routers pass everything between them: the core admits the site routers
    (`routers`, authenticated by their user names) and a site router its link to the core
    (`uplink`, its interface: the one it connects from; its own processes come on loopback)."""
    peers = set(routers or [])
    everyone = [p.user for p in principals if p.user not in peers]
    rules: list[dict[str, Any]] = [
        {"id": "forward", "permission": "allow", "flows": ["egress"],
         "messages": [*INFRA_MESSAGES, "put", "delete"], "key_exprs": EVERY_KEY},
        {"id": "infra", "permission": "allow", "flows": ["ingress"],
         "messages": INFRA_MESSAGES, "key_exprs": EVERY_KEY},
    ]
    subjects: list[dict[str, Any]] = [{"id": "everyone", "usernames": everyone}]
    policies: list[dict[str, Any]] = [{"rules": ["forward", "infra"], "subjects": ["everyone"]}]
    for p in principals:
        exprs = sorted({keys.expr(t, **params) for t, params in may_publish(p)}
                       | set(rmw_zenoh.bridge_exprs() if p.kind == "ros2" else []))
        if not exprs:
            continue
        rules.append({"id": f"put:{p.user}", "permission": "allow", "flows": ["ingress"],
                      "messages": ["put"], "key_exprs": exprs})
        subjects.append({"id": p.user, "usernames": [p.user]})
        policies.append({"rules": [f"put:{p.user}"], "subjects": [p.user]})
    trusted = [{"id": "routers", "usernames": sorted(peers)}] if peers else []
    trusted += [{"id": "uplink", "interfaces": [uplink]}] if uplink else []
    if trusted:
        rules.append({"id": "between-routers", "permission": "allow",
                      "flows": ["ingress", "egress"],
                      "messages": [*INFRA_MESSAGES, "put", "delete"], "key_exprs": ["**"]})
        subjects += trusted
        policies.append({"rules": ["between-routers"], "subjects": [t["id"] for t in trusted]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}
