"""The bridge's core: every observation through plausibility, then into the health monitor.

What the process does with a frame, without the process: `accept()` decides whether a pose may
be published (and normalises its quaternion), `published()` counts it when it is sent,
`report()` builds the health message. The shell (`mocap_bridge.cli`) feeds it from a source
and publishes what it accepts; a lockstep simulation can hold the same core. Pure; no I/O.
"""

from __future__ import annotations

import math

from mocap_bridge.config import BridgeConfig, SourceKind
from mocap_bridge.health import HealthMonitor
from mocap_bridge.observation import Observation, Origin
from mocap_bridge.plausibility import PlausibilityCheck
from schemas.header import Header
from schemas.mocap import MocapHealth


class BridgeCore:
    def __init__(self, cfg: BridgeConfig) -> None:
        self.source: SourceKind = cfg.source
        self.check = PlausibilityCheck(cfg.plausibility, {b.id: b.max_speed for b in cfg.bodies})
        bodies: dict[str, tuple[Origin, float]] = {}
        for b in cfg.bodies:
            if cfg.origin_of(b) == "physical":
                bodies[b.id] = ("real", cfg.system_rate_hz)
            else:
                bodies[b.id] = ("virtual", cfg.rate_hz)
        self.health = HealthMonitor(bodies, cfg.health)
        self.accepted = 0
        self.unknown = 0  # observations of bodies not in the config (a source's bug)

    def accept(self, obs: Observation, now_ns: int) -> bool:
        """Whether `obs` may be published at `now_ns`; if so its quaternion is normalised."""
        if obs.body not in self.health.bodies:
            self.unknown += 1
            return False
        if self.check.check(obs, now_ns) is not None:
            self.health.rejected(obs.body)
            return False
        n = math.sqrt(obs.qx * obs.qx + obs.qy * obs.qy + obs.qz * obs.qz + obs.qw * obs.qw)
        if n != 1.0:
            obs.qx, obs.qy, obs.qz, obs.qw = obs.qx / n, obs.qy / n, obs.qz / n, obs.qw / n
        return True

    def published(self, obs: Observation, now_ns: int) -> None:
        """An accepted `obs` was sent at `now_ns` (it may be held a while after `accept`)."""
        self.health.published(obs, now_ns)
        self.accepted += 1

    def report(
        self,
        header: Header,
        connected: bool,
        truth: dict[str, int],
        system: dict[str, int],
    ) -> tuple[MocapHealth, list[tuple[str, str, str]]]:
        """The health message at the header's time, and the status changes since the last."""
        bodies, changes = self.health.report(header.stamp_ns)
        rejected = {k: v for k, v in self.check.counts.items() if v}
        if self.check.relocks:
            rejected["relocks"] = self.check.relocks
        msg = MocapHealth(
            header=header,
            source=self.source,
            connected=connected,
            bodies=bodies,
            rejected=rejected,
            truth=truth,
            system=system,
        )
        return msg, changes
