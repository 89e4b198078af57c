"""Communication faults as seeded models: delay, jitter, loss, bursts, duplicates, reordering,
blackouts. Pure logic; the link asks it what to do with each message.

Zenoh has no delay or random-loss interceptor and this kernel has no `tc netem`, so faults are
injected in minicity's own link layer, per key-expression rule, on the receiving side of each
subscriber (every receiver sees its own link quality) or on the sending side.
"""

from __future__ import annotations

import random
import threading
import time
import zlib
from collections.abc import Sequence

import msgspec
import zenoh

from schemas.admin import FaultRule, FaultRuleSet, RuleCounters

Delays = tuple[float, ...]  # one entry per copy to deliver, seconds from now; () = dropped
_NOW: Delays = (0.0,)


class FaultModel:
    """One rule applied to one stream (one subscriber or publisher), with its own random state.

    Burst loss follows a Gilbert–Elliott chain stepped once per message.
    """

    def __init__(self, rule: FaultRule, counters: RuleCounters, stream: str, epoch_ns: int):
        self.rule = rule
        self.counters = counters
        self.epoch_ns = rule.epoch_ns or epoch_ns
        seed = zlib.crc32(f"{rule.seed}|{rule.label}|{stream}".encode())
        self._rng = random.Random(seed)
        self._bad = False
        self._blackouts = [(a * 1e9, b * 1e9) for a, b in rule.blackouts]

    def decide(self, now_ns: int) -> Delays:
        r, c, rng = self.rule, self.counters, self._rng
        c.seen += 1
        if self._blackouts:
            t = now_ns - self.epoch_ns
            if any(a <= t < b for a, b in self._blackouts):
                c.dropped_blackout += 1
                return ()
        if r.burst is not None:
            b = r.burst
            lost = rng.random() < (b.loss_bad if self._bad else b.loss_good)
            if self._bad:
                self._bad = rng.random() >= b.p_bad_good
            else:
                self._bad = rng.random() < b.p_good_bad
            if lost:
                c.dropped_burst += 1
                return ()
        if r.loss and rng.random() < r.loss:
            c.dropped_loss += 1
            return ()
        delay = r.delay_ms
        if r.jitter_ms:
            delay = max(0.0, rng.gauss(delay, r.jitter_ms))
        if r.reorder and rng.random() < r.reorder:
            delay += r.reorder_ms
            c.reordered += 1
        if delay > 0:
            c.delayed += 1
        if r.duplicate and rng.random() < r.duplicate:
            c.duplicated += 1
            return (delay / 1e3, delay / 1e3)
        return (delay / 1e3,)


def compose(models: Sequence[FaultModel], now_ns: int) -> Delays:
    """Apply several rules in turn: any drop drops, delays add up, duplicates multiply."""
    out = _NOW
    for m in models:
        d = m.decide(now_ns)
        if not d:
            return ()
        out = tuple(x + y for x in out for y in d)
    return out


def node_matches(pattern: str, node: str) -> bool:
    return zenoh.KeyExpr(pattern).intersects(zenoh.KeyExpr(node))


class FaultEngine:
    """The rule set one process applies, its counters, and per-stream channels into it."""

    def __init__(self, node: str, rules: Sequence[FaultRule] = (), epoch_ns: int = 0) -> None:
        self.node = node
        self.version = -1
        self.installed_ns = 0
        self.ruleset: FaultRuleSet | None = None
        self.counters: dict[str, RuleCounters] = {}
        self._lock = threading.Lock()
        self._generation = 0
        self._rules: list[FaultRule] = []
        self._epoch_ns = epoch_ns
        if rules:
            self._install(list(rules), epoch_ns)
            self.version = 0

    def update(self, ruleset: FaultRuleSet, now_ns: int | None = None) -> bool:
        """Install a newer rule set (older or equal versions are ignored); True if installed.
        `now_ns`: the process's clock (the wall clock if not given)."""
        with self._lock:
            if ruleset.version <= self.version:
                return False
            self.version = ruleset.version
            self.installed_ns = time.time_ns() if now_ns is None else now_ns
            self.ruleset = ruleset
            self._install(ruleset.rules, ruleset.epoch_ns)
            return True

    def _install(self, rules: list[FaultRule], epoch_ns: int) -> None:
        mine = [r for r in rules if node_matches(r.nodes, self.node)]
        self.counters = {r.label: self.counters.get(r.label) or RuleCounters(r.label) for r in mine}
        self._rules = mine
        self._epoch_ns = epoch_ns
        self._generation += 1

    def channel(self, stream: str, direction: str) -> FaultChannel:
        """A channel for one stream; its random choices are seeded by node, stream and key, so
        each receiver sees its own losses and a repeated run sees the same ones."""
        return FaultChannel(self, f"{self.node}|{stream}", direction)

    def snapshot(self) -> tuple[list[FaultRule], int, int]:
        with self._lock:
            return self._rules, self._epoch_ns, self._generation


class FaultChannel:
    """One subscriber's or publisher's view of the engine: which rules hit which key.

    `decide` returns None when no rule applies (the caller delivers directly, the fast path);
    the per-key match is cached until the rule set changes.
    """

    def __init__(self, engine: FaultEngine, stream: str, direction: str) -> None:
        self._engine = engine
        self._stream = stream
        self._direction = direction
        self._generation = -1
        self._by_key: dict[str, list[FaultModel]] = {}
        self._any = False

    def decide(self, key: str, now_ns: int) -> Delays | None:
        if self._generation != self._engine._generation:
            self._refresh()
        if not self._any:
            return None
        models = self._by_key.get(key)
        if models is None:
            models = self._models_for(key)
        if not models:
            return None
        return compose(models, now_ns)

    def _refresh(self) -> None:
        rules, self._epoch_ns, self._generation = self._engine.snapshot()
        self._rules = [r for r in rules if r.direction == self._direction]
        self._any = bool(self._rules)
        self._by_key = {}

    def _models_for(self, key: str) -> list[FaultModel]:
        ke = zenoh.KeyExpr(key)
        counters = self._engine.counters
        models = [
            FaultModel(r, counters[r.label], f"{self._stream}|{key}", self._epoch_ns)
            for r in self._rules
            if zenoh.KeyExpr(r.key).intersects(ke) and r.label in counters
        ]
        if len(self._by_key) < 10_000:
            self._by_key[key] = models
        return models


def check_rule(rule: FaultRule) -> None:
    """Raise ValueError if a rule cannot be applied (bad key expressions, inverted windows)."""
    for what, expr in (("key", rule.key), ("nodes", rule.nodes)):
        try:
            zenoh.KeyExpr(expr)
        except Exception as exc:  # zenoh raises its own ZError
            raise ValueError(f"{what}: {expr!r} is not a key expression ({exc})") from None
    for i, (a, b) in enumerate(rule.blackouts):
        if b <= a:
            raise ValueError(f"blackouts[{i}]: end {b} must be after start {a}")


def rule_under(rule: FaultRule, prefix: str) -> FaultRule:
    """A rule whose key is written relative to the prefix (`mocap/**`) made absolute."""
    if rule.key.startswith(prefix + "/") or rule.key.startswith("**"):
        return rule
    return msgspec.structs.replace(rule, key=f"{prefix}/{rule.key}")
