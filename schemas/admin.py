"""Messages that run the link itself: fault rules and their counters, liveliness, benchmarks."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from schemas.header import Header, NonNeg, TimeNs

Probability = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]


class GilbertElliott(msgspec.Struct, forbid_unknown_fields=True):
    """Two-state burst loss: a good and a bad state with their own loss probabilities."""

    p_good_bad: Probability  # per message, probability of entering the bad state
    p_bad_good: Probability  # per message, probability of leaving it (mean burst = 1/p)
    loss_good: Probability = 0.0
    loss_bad: Probability = 1.0


class FaultRule(msgspec.Struct, forbid_unknown_fields=True, omit_defaults=True):
    """What a link does to messages on keys matching `key` (a Zenoh key expression).

    Delay is `delay_ms` plus Gaussian jitter of standard deviation `jitter_ms`, clipped at
    zero; random choices are seeded so that a run can be repeated.
    """

    key: str
    name: str = ""  # defaults to the key
    direction: Literal["receive", "send"] = "receive"
    nodes: str = "**"  # which processes apply it: a key expression over node names
    delay_ms: NonNeg = 0.0
    jitter_ms: NonNeg = 0.0
    loss: Probability = 0.0  # Bernoulli
    burst: GilbertElliott | None = None
    duplicate: Probability = 0.0  # deliver a second copy
    reorder: Probability = 0.0  # hold a message back by `reorder_ms` so later ones pass it
    reorder_ms: NonNeg = 5.0
    blackouts: list[tuple[NonNeg, NonNeg]] = []  # [start, end) in s after the epoch
    epoch_ns: TimeNs = 0  # blackouts count from here; 0: from the rule set's epoch
    seed: int = 0

    @property
    def label(self) -> str:
        return self.name or self.key


class FaultRuleSet(msgspec.Struct, forbid_unknown_fields=True):
    """The rules every process applies; a newer version replaces an older one everywhere."""

    header: Header
    version: int
    epoch_ns: TimeNs  # rules without their own epoch count blackouts from here
    rules: list[FaultRule] = []


class RuleCounters(msgspec.Struct):
    rule: str
    seen: int = 0
    delayed: int = 0
    dropped_loss: int = 0
    dropped_burst: int = 0
    dropped_blackout: int = 0
    duplicated: int = 0
    reordered: int = 0


class SubscriptionStats(msgspec.Struct):
    key: str
    received: int = 0
    delivered: int = 0
    bad_payload: int = 0  # failed to decode or validate
    oversize: int = 0
    handler_errors: int = 0
    fault_dropped: int = 0


class ClockQuery(msgspec.Struct):
    """Ask a process for its clock: the reply's Zenoh (HLC) timestamp carries the reading."""


class ClockReading(msgspec.Struct):
    """Who answered a clock query, and on which host (the host's clock is what is compared)."""

    node: str
    host: str


class LinkQuery(msgspec.Struct):
    """Ask a process for its link report (empty: everything)."""


class LinkReport(msgspec.Struct):
    """A process's view of its link: the rules it applies and what they did."""

    header: Header
    node: str
    pid: int
    rules_version: int
    rules_installed_ns: TimeNs  # when this process installed that version (0: never)
    rules: FaultRuleSet | None
    counters: list[RuleCounters]
    subscriptions: list[SubscriptionStats]


class LivelinessChange(msgspec.Struct):
    """Recorded when a process's liveliness token appears or disappears."""

    key: str
    kind: str
    id: str
    alive: bool
    stamp_ns: TimeNs


class BenchSample(msgspec.Struct):
    """A payload for link and recorder benchmarks."""

    header: Header
    data: str = ""
