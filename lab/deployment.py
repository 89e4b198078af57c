"""A deployment plan: which hosts a lab has, and which of a run's processes runs on each.

In the lab every car's agent runs on the car's own computer, the mainframe on a workstation,
the mocap bridge beside the camera system. A plan (YAML) names the hosts — address, the
endpoint of the site's own Zenoh router, where its credentials are — and what each runs:

    scenario: roundabout
    hosts:
      - {name: main, address: 10.77.0.1, runs: [runner, mainframe]}
      - {name: mocap, address: 10.77.0.2, runs: [mocap, recorder]}
      - {name: cars, address: 10.77.0.3, runs: [agent, emulator, station]}

An entry of `runs` is a process kind (runner, recorder, mocap, mainframe, agent, emulator,
station, aerial) or `kind:id` for one process (`agent:7`); a process goes to the first host
naming it by id, else the first naming its kind. Every site runs a router; the first host's
is the lab's core and listens on the lab's network, the others connect to it from their
`interface`, and each process is a client of its own host's router on 127.0.0.1. So a router
checks its own host's processes by their credentials, and the routers trust each other: the
core knows the site routers by theirs, a site router its uplink by the interface.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from mainframe.scenario import Scenario, load_scenario
from minicity.config import load_file
from minicity.errors import InputError

KINDS = ("runner", "recorder", "mocap", "mainframe", "agent", "emulator", "station", "aerial")
ROUTER_PORT = 7447


class HostSpec(msgspec.Struct, forbid_unknown_fields=True):
    name: str
    address: str  # IPv4 address of the host on the lab's network
    runs: list[str]
    router: str | None = None  # its site router's endpoint (default tcp/<address>:7447)
    credentials: str | None = None  # directory of its `minicity secure` files on that host
    interface: str = "eth0"  # its network interface to the lab's network
    clock_skew_ms: float = 0.0  # rehearsal only: its processes' clocks read this much ahead


class DeployPlan(msgspec.Struct, forbid_unknown_fields=True):
    scenario: str
    hosts: list[HostSpec]
    prefix: str = "minicity"


@dataclass(frozen=True, slots=True)
class Site:
    """One host as the runner sees it: where its processes meet its router (`endpoint`), where
    the router listens and which router it connects to (`upstream`, none for the core) from
    which interface, how a command is started there (an argv prefix: `ip netns exec NS` for a
    namespace, nothing for this machine), and its processes' environment."""

    name: str
    endpoint: str
    runs: tuple[str, ...]
    listen: tuple[str, ...] = ()
    upstream: str | None = None
    interface: str = "eth0"
    launch: tuple[str, ...] = ()
    env: dict[str, str] = field(default_factory=dict)

    def names(self, kind: str, id_: str) -> int:
        """2 if this site runs `kind:id` by name, 1 if by kind, 0 if not at all."""
        return 2 if f"{kind}:{id_}" in self.runs else 1 if kind in self.runs else 0


def site_of(sites: list[Site], kind: str, id_: str) -> Site | None:
    """The site a process runs on: the first naming it by id, else the first naming its kind."""
    for rank in (2, 1):
        for s in sites:
            if s.names(kind, id_) == rank:
                return s
    return None


def load_plan(path: str | Path) -> tuple[DeployPlan, Scenario]:
    """Read a plan and check its hosts (`check_placed` checks it places a run's processes)."""
    source = str(path)
    plan = load_file(path, DeployPlan)
    scenario = load_scenario(plan.scenario)
    if not plan.hosts:
        raise InputError(source, "hosts", "names no host")
    seen: set[str] = set()
    for i, h in enumerate(plan.hosts):
        where = f"hosts[{i}]"
        if not h.name or not h.name.replace("-", "").isalnum() or len(h.name) > 8:
            raise InputError(source, f"{where}.name", f"{h.name!r}: 1–8 letters, digits or -")
        if h.name in seen:
            raise InputError(source, f"{where}.name", f"{h.name!r} named twice")
        seen.add(h.name)
        try:
            ipaddress.IPv4Address(h.address)
        except ValueError:
            raise InputError(source, f"{where}.address", f"{h.address!r}: not an IPv4 "
                             "address") from None
        if h.router is not None and not h.router.startswith("tcp/"):
            raise InputError(source, f"{where}.router", f"{h.router!r}: not tcp/ADDRESS:PORT")
        for entry in h.runs:
            if entry.split(":", 1)[0] not in KINDS:
                raise InputError(source, f"{where}.runs", f"{entry!r}: not a process kind "
                                 f"({', '.join(KINDS)}) or kind:id")
        if abs(h.clock_skew_ms) > 10_000:
            raise InputError(source, f"{where}.clock_skew_ms", "beyond ±10 s")
    return plan, scenario


def check_placed(plan: DeployPlan, source: str, processes: list[tuple[str, str]]) -> None:
    """Every (kind, id) of a run has a host."""
    sites = plan_sites(plan)
    for kind, id_ in processes:
        if site_of(sites, kind, id_) is None:
            raise InputError(source, "hosts", f"no host runs {kind} {id_}")


def router_endpoint(h: HostSpec) -> str:
    return h.router or f"tcp/{h.address}:{ROUTER_PORT}"


def local_endpoint(h: HostSpec) -> str:
    """Where a host's own processes meet its router: loopback, on the router's port."""
    return f"tcp/127.0.0.1:{router_endpoint(h).rsplit(':', 1)[1]}"


def over_tls(endpoint: str) -> str:
    """The same address over TLS (`tcp/10.0.0.2:7447` → `tls/10.0.0.2:7447`)."""
    proto, _, rest = endpoint.partition("/")
    return f"tls/{rest}" if proto == "tcp" else endpoint


def address_of(endpoint: str) -> str:
    """An endpoint's host (`tls/10.0.0.2:7447` → `10.0.0.2`)."""
    return endpoint.partition("/")[2].rsplit(":", 1)[0].strip("[]")


def plan_sites(plan: DeployPlan, launch: dict[str, tuple[str, ...]] | None = None,
               tls: bool = False) -> list[Site]:
    """The plan's hosts as sites; `launch` gives each host's argv prefix (default none);
    `tls`: every router and every process meet over `tls/` endpoints (a secured lab)."""
    core = plan.hosts[0]
    out = []
    for h in plan.hosts:
        env = {"MINICITY_HOST": h.name}
        if h.clock_skew_ms:
            env["MINICITY_CLOCK_SKEW_MS"] = f"{h.clock_skew_ms:g}"
        is_core = h is core
        listen = (router_endpoint(h), local_endpoint(h)) if is_core else (local_endpoint(h),)
        upstream = None if is_core else router_endpoint(core)
        if tls:
            listen = tuple(map(over_tls, listen))
            upstream = upstream and over_tls(upstream)
        out.append(Site(
            h.name, over_tls(local_endpoint(h)) if tls else local_endpoint(h), tuple(h.runs),
            listen=listen, upstream=upstream, interface=h.interface,
            launch=(launch or {}).get(h.name, ()), env=env))
    return out
