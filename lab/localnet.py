"""A private Zenoh network on loopback: a router on a free port and a prefix of its own.

Benchmarks, the demo and the tests run their processes in one, so that nothing they send
leaves the machine or reaches another experiment on the same machine.
"""

from __future__ import annotations

import socket
import time
import uuid
from pathlib import Path
from typing import Literal

import msgspec

from lab.deployment import Site, site_of
from minicity.config import LinkConfig, link_env, load_file
from minicity.errors import LinkError
from minicity.link import Link
from minicity.supervisor import Child, ProcessGroup, minicity_argv


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LocalNet:
    """A router process plus the config and environment that join its network.

    Processes join as clients of the router by default (a star): a full mesh of peers costs
    every process a link to every other — measured on 2 cores, 30 idle peers took 99 % of a
    core between them, 30 idle clients 18 % — while a hop through the router adds ~0.08 ms.
    A context manager: entering starts the router and waits until it is alive; leaving stops
    every process spawned through it. With `join`, no router is started: the processes join
    the one already listening there (a lab's, or a test's). With `sites` (a deployment), one
    router per site, each process started on its site (`start`) as a client of that router.
    """

    def __init__(self, log_dir: str | Path | None = None, prefix: str | None = None,
                 mode: Literal["client", "peer"] = "client", join: str | None = None,
                 endpoint: str | None = None,
                 credentials: dict[str, Path] | None = None,
                 sites: list[Site] | None = None) -> None:
        """`credentials` (user → link config file, from `lab.security.write_lab` for
        `endpoint`): the router runs with its access control, and every process started
        with `env_for` authenticates as itself."""
        self.joined = join is not None
        self.sites = sites or []
        home = site_of(self.sites, "runner", "main") if self.sites else None
        self.endpoint = (home.endpoint if home else None) or join or endpoint \
            or f"tcp/127.0.0.1:{free_port()}"
        self.credentials = credentials or {}
        self.prefix = prefix or f"t{uuid.uuid4().hex[:10]}"
        listen = [] if mode == "client" else ["tcp/127.0.0.1:0"]
        self.config = LinkConfig(mode=mode, connect=[self.endpoint], listen=listen,
                                 prefix=self.prefix)
        self.env = link_env(self.config)
        self.group = ProcessGroup(log_dir, env=self.env)
        self.router: Child | None = None

    @property
    def client_config(self) -> LinkConfig:
        """For short-lived tools: a client of the router sees everyone at once."""
        return self.config_for("tool", "ops")

    def site(self, kind: str, id_: str) -> Site | None:
        """Where `kind/id` runs in a deployment (None: on this machine's router)."""
        return site_of(self.sites, kind, id_) if self.sites else None

    def config_for(self, kind: str, id_: str) -> LinkConfig:
        """A client of its router, authenticated as `kind-id` on a secured network."""
        site = self.site(kind, id_)
        cfg = msgspec.structs.replace(self.config, mode="client", listen=[],
                                      connect=[site.endpoint] if site else self.config.connect)
        path = self.credentials.get(f"{kind}-{id_}")
        return cfg if path is None else msgspec.structs.replace(
            cfg, zenoh=load_file(path, LinkConfig).zenoh)

    def env_for(self, kind: str, id_: str) -> dict[str, str]:
        """The environment that makes a child join as `kind-id` (its own credentials)."""
        path = self.credentials.get(f"{kind}-{id_}")
        site = self.site(kind, id_)
        env = {"MINICITY_MODE": "client", "MINICITY_CONNECT": site.endpoint,
               "MINICITY_LISTEN": "", **site.env} if site else {}
        return env if path is None else {**env, "MINICITY_LINK_CONFIG": str(path)}

    def start(self, group: ProcessGroup, name: str, kind: str, id_: str, *args: str,
              expected_exit: bool = False) -> Child:
        """Start `minicity ARGS…` as process `kind/id`, on its site, in `group`."""
        site = self.site(kind, id_)
        argv = [*(site.launch if site else ()), *minicity_argv(*args)]
        return group.spawn(name, argv, env=self.env_for(kind, id_),
                           expected_exit=expected_exit)

    def __enter__(self) -> LocalNet:
        if self.sites:
            return self._start_sites()
        if self.joined:
            with Link(self.client_config, "cli", "localnet", follow_faults=False):
                return self  # a client fails to open unless the router is there
        router = self.credentials.get("router-main")
        where = ["--id", "main", "--link-config", str(router)] if router else []
        self.router = self.spawn("router", "router", "--listen", self.endpoint, *where,
                                 expected_exit=False, env={"MINICITY_CONNECT": ""})
        return self._await([self.router], {"main" if router else f"router{self.router.pid}"})

    def _start_sites(self) -> LocalNet:
        """A router per site, the first one the lab's core, the others connected to it (with
        credentials: each authenticated as router-<site>, with the lab's access control)."""
        routers = []
        for s in self.sites:
            where = [a for ep in s.listen for a in ("--listen", ep)]
            where += ["--connect", s.upstream] if s.upstream else []
            secure = self.credentials.get(f"router-{s.name}")
            where += ["--link-config", str(secure)] if secure else []
            routers.append(self.group.spawn(
                f"router-{s.name}", [*s.launch, *minicity_argv(
                    "router", "--id", s.name, *where)],
                env={"MINICITY_CONNECT": "", "MINICITY_LINK_CONFIG": "", **s.env}))
        return self._await(routers, {s.name for s in self.sites})

    def _await(self, routers: list[Child], ids: set[str], timeout_s: float = 20.0) -> LocalNet:
        """Until every router's token is seen (a router that exits, or time out: LinkError,
        after stopping what was started)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for r in routers:
                if r.returncode() is not None:
                    self.group.stop()
                    raise LinkError(f"{r.name} exited: {r.stderr_tail()}")
            try:
                with Link(self.client_config, "cli", "localnet", follow_faults=False) as link:
                    if {("router", i) for i in ids} <= link.alive(kind="router", timeout_s=0.5):
                        return self
            except LinkError:
                pass  # not listening yet
            time.sleep(0.05)
        self.group.stop()
        raise LinkError(f"router {', '.join(sorted(ids))} did not come up in {timeout_s:.0f} s")

    def __exit__(self, *exc: object) -> None:
        self.group.__exit__(*exc)

    def spawn(self, name: str, *args: str, expected_exit: bool = True,
              env: dict[str, str] | None = None) -> Child:
        """Start `minicity ARGS…` on this network."""
        return self.group.spawn(name, minicity_argv(*args), env=env,
                                expected_exit=expected_exit)
