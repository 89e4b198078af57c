"""The link on the in-process transport and the virtual clock: what it shares with Zenoh (keys,
validation, faults, queryables, liveliness) and what a virtual clock adds (process faults,
determinism)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from minicity.clock import NS, VirtualClock, WallClock
from minicity.config import LinkConfig, downsampled
from minicity.inprocess import LEASE_NS, Network
from minicity.link import Link
from schemas import codec
from schemas.admin import BenchSample, FaultRule, FaultRuleSet, LinkQuery
from schemas.keys import BENCH, FAULT_RULES, LINK_REPORT

T0 = 1_800_000_000 * NS
MS = 1_000_000


class Run:
    """A network of links on one virtual clock."""

    def __init__(self, rules: list[FaultRule] | None = None) -> None:
        self.clock = VirtualClock(T0)
        self.net = Network(self.clock)
        self.config = LinkConfig(prefix="t", faults=rules or [])
        self.links: list[Link] = []

    def link(self, kind: str, id: str) -> Link:
        transport = self.net.open(f"{kind}/{id}")
        link = Link(self.config, kind, id, transport=transport, clock=transport.clock)
        self.links.append(link)
        return link

    def advance(self, seconds: float) -> None:
        self.clock.run_until(self.clock.now_ns() + round(seconds * NS))

    def close(self) -> None:
        for link in self.links:
            link.close()


@pytest.fixture
def run() -> Iterator[Run]:
    r = Run()
    yield r
    r.close()


def _heard(link: Link, stream: str | None = "s") -> list[tuple[int, str]]:
    """What `link` hears on the bench stream (every stream: None), with the time it heard it."""
    got: list[tuple[int, str]] = []
    params = {} if stream is None else {"stream": stream}
    link.subscribe(BENCH, lambda m: got.append((link.clock.now_ns(), m.data)), **params)
    return got


def test_the_virtual_clock_calls_in_order_and_every_period():
    clock = VirtualClock(T0)
    calls: list[tuple[int, str]] = []
    clock.call_at(T0 + 5, lambda: calls.append((clock.now_ns(), "b")))
    clock.call_at(T0 + 5, lambda: calls.append((clock.now_ns(), "c")))  # same time: in order
    clock.call_after(1e-9, lambda: calls.append((clock.now_ns(), "a")))
    tick = clock.every(10, lambda: calls.append((clock.now_ns(), "tick")), first_ns=T0 + 10)
    clock.run_until(T0 + 30)
    assert calls == [(T0 + 1, "a"), (T0 + 5, "b"), (T0 + 5, "c"), (T0 + 10, "tick"),
                     (T0 + 20, "tick"), (T0 + 30, "tick")]
    tick.cancel()
    clock.run_until(T0 + 100)
    assert len(calls) == 6 and clock.now_ns() == T0 + 100


def test_a_paused_node_runs_what_fell_due_once_on_resume_and_a_dead_one_never():
    clock = VirtualClock(T0)
    a, b = clock.node_clock("a"), clock.node_clock("b")
    ticks: dict[str, list[int]] = {"a": [], "b": []}
    a.every(10, lambda: ticks["a"].append(clock.now_ns()), first_ns=T0 + 10)
    b.every(10, lambda: ticks["b"].append(clock.now_ns()), first_ns=T0 + 10)
    clock.run_until(T0 + 15)
    a.node.pause()
    b.node.kill()
    clock.run_until(T0 + 55)
    assert ticks["a"] == [T0 + 10] and ticks["b"] == [T0 + 10]
    a.node.resume()
    clock.run_until(T0 + 70)
    assert ticks["a"] == [T0 + 10, T0 + 55, T0 + 65] and ticks["b"] == [T0 + 10]


def test_the_wall_clock_calls_in_its_thread_and_closes():
    clock = WallClock()
    done: list[int] = []
    start = clock.now_ns()  # before the call is made: it is due 10 ms after that, not after this
    clock.call_after(0.01, lambda: done.append(clock.now_ns()))
    periodic = clock.every(5 * MS, lambda: done.append(0))
    deadline = start + 2 * NS
    while len([d for d in done if d]) < 1 and clock.now_ns() < deadline:
        pass
    periodic.cancel()
    ticks = done.count(0)
    late = clock.call_after(0.01, lambda: done.append(-1))
    late.cancel()
    deadline = clock.now_ns() + 50 * MS
    while clock.now_ns() < deadline:
        pass
    clock.close()
    assert done and max(done) - start >= 10 * MS
    assert done.count(0) <= ticks + 1 and -1 not in done  # cancelled calls are not made
    assert clock.pending() == 0


def test_messages_reach_every_matching_subscriber_after_the_put_returns(run: Run):
    a, b, c = run.link("a", "1"), run.link("b", "1"), run.link("c", "1")
    got_b, got_c = _heard(b), _heard(c, None)
    pub = a.publisher(BENCH, stream="s")
    assert pub.matched()
    pub.put(BenchSample(pub.header(), "x"))
    assert got_b == []  # delivered as events, not inside the put
    run.advance(0.0)
    assert got_b == [(T0, "x")] and got_c == [(T0, "x")]
    assert pub.header().stamp_ns == T0  # the virtual clock stamps headers


def test_an_observer_hears_inside_the_put_and_waits_while_its_node_is_paused(run: Run):
    """The recorder's way in: every sample as it is put, at its virtual time; a paused
    observer's samples wait like any delivery; a closed one hears nothing; it counts as a
    match (a publisher that checks for listeners does not go quiet for a recorder)."""
    a, rec = run.link("a", "1"), run.net.open("recorder")
    pub = a.publisher(BENCH, stream="s")
    assert not pub.matched()
    heard: list[tuple[int, str]] = []
    tap = rec.observe("t/**", lambda key, payload: heard.append((rec.clock.now_ns(), key)))
    assert pub.matched()
    pub.put(BenchSample(pub.header(), "x"))
    assert heard == [(T0, "t/bench/s")]  # inside the put
    run.net.pause("recorder")
    pub.put(BenchSample(pub.header(), "y"))
    assert len(heard) == 1
    run.advance(0.01)
    run.net.resume("recorder")
    run.advance(0.0)
    assert len(heard) == 2 and heard[1][0] == T0 + 10 * MS  # on resume
    tap.close()
    pub.put(BenchSample(pub.header(), "z"))
    run.advance(0.0)
    assert len(heard) == 2


def test_a_downsampled_key_is_received_at_its_rate_as_zenoh_keeps_it(run: Run):
    """`config.downsampled` (the mainframe's 60 Hz poses): a sample is kept once a period has
    passed since the last one kept; the node's other keys, and other nodes, get every one."""
    a = run.link("a", "1")
    key = a.keys.key(BENCH, stream="s")
    slow = Link(downsampled(run.config, {key: 40.0}), "b", "1",
                transport=(t := run.net.open("b/1")), clock=t.clock)
    run.links.append(slow)
    got_slow, got_other, got_full = _heard(slow), _heard(slow, "o"), _heard(run.link("c", "1"))
    pub, other = a.publisher(BENCH, stream="s"), a.publisher(BENCH, stream="o")
    for i in range(100):  # 100 Hz for a second
        pub.put(BenchSample(pub.header(), str(i)))
        other.put(BenchSample(other.header(), str(i)))
        run.advance(0.01)
    assert [d for _, d in got_slow] == [str(i) for i in range(0, 100, 3)]  # 25 ms: every 3rd
    assert len(got_other) == len(got_full) == 100


def test_bad_payloads_are_counted_and_dropped(run: Run):
    a, b = run.link("a", "1"), run.link("b", "1")
    got = _heard(b)
    sub = b._subscriptions[-1]
    key = a.keys.key(BENCH, stream="s")
    for payload in (b"", b"\xff", b'{"header": 1}', b"x" * (2 << 20)):
        a.put_raw(key, payload)
    a.put_raw(key, codec.encode(BenchSample(a.publisher(BENCH, stream="s").header(), "ok")))
    run.advance(0.0)
    assert [m for _, m in got] == ["ok"]
    assert (sub.stats.bad_payload, sub.stats.oversize, sub.stats.delivered) == (3, 1, 1)


def test_fault_delays_run_on_the_virtual_clock():
    r = Run([FaultRule(key="t/bench/**", delay_ms=40, loss=0.5, nodes="b/*", seed=3)])
    a, b, c = r.link("a", "1"), r.link("b", "1"), r.link("c", "1")
    got_b, got_c = _heard(b), _heard(c)
    pub = a.publisher(BENCH, stream="s")
    for k in range(200):
        pub.put(BenchSample(pub.header(), str(k)))
        r.advance(0.01)
    r.advance(1.0)
    assert len(got_c) == 200 and all(t == T0 + k * 10 * MS for k, (t, _) in enumerate(got_c))
    assert 60 < len(got_b) < 140  # each receiver its own link quality
    assert all((t - T0) % (10 * MS) == 0 and t - T0 >= 40 * MS for t, _ in got_b)
    assert [int(m) for _, m in got_b] == sorted(int(m) for _, m in got_b)
    r.close()


def test_queries_are_answered_and_bad_ones_get_an_error(run: Run):
    a, b = run.link("a", "1"), run.link("b", "1")
    (report,) = a.request(LINK_REPORT, LinkQuery(), kind="b")
    assert report.node == "b/1" and report.header.stamp_ns == T0
    replies = a.transport.get(a.keys.key(LINK_REPORT, kind="b", id="1"), b"\x00junk", 1.0)
    assert [r.ok for r in replies] == [None] and "bad request" in (replies[0].err or "")
    assert {r.node for r in a.request(LINK_REPORT, LinkQuery())} == {"a/1", "b/1"}
    assert b.clocks() and all(c.offset_ns == 0 for c in b.clocks())


def test_liveliness_comes_and_goes_as_events_and_process_faults_act(run: Run):
    watcher = run.link("w", "1")
    seen: list[tuple[int, str, bool]] = []
    watcher.watch_alive(lambda k, i, alive: seen.append((run.clock.now_ns(), f"{k}/{i}", alive)))
    agent = run.link("agent", "7")
    got = _heard(agent)
    agent.ready()
    run.advance(0.0)
    assert seen == [(T0, "agent/7", True)] and watcher.alive() == {("agent", "7")}
    pub = watcher.publisher(BENCH, stream="s")
    # SIGSTOP: deliveries wait, the token goes after the lease; SIGCONT: both come back
    run.net.pause("agent/7")
    pub.put(BenchSample(pub.header(), "held"))
    run.advance(2.0)
    assert got == [] and seen[-1] == (T0 + LEASE_NS, "agent/7", False)
    run.net.resume("agent/7")
    run.advance(0.0)
    assert got == [(T0 + 2 * NS, "held")] and seen[-1] == (T0 + 2 * NS, "agent/7", True)
    # stopped again within the lease of the first stop: the lease counts from the second
    run.net.pause("agent/7")
    run.advance(0.5)
    run.net.resume("agent/7")
    run.net.pause("agent/7")
    run.advance(0.9)
    assert seen[-1] == (T0 + 2 * NS, "agent/7", True)
    run.net.resume("agent/7")
    run.advance(0.0)
    # kill -9: its token goes at once and nothing reaches it any more
    run.net.kill("agent/7")
    pub.put(BenchSample(pub.header(), "lost"))
    run.advance(0.1)
    assert seen[-1] == (T0 + 3400 * MS, "agent/7", False) and len(got) == 1
    assert watcher.alive() == set()
    # restart: a fresh instance under the same name
    again = run.link("agent", "7")
    again.ready()
    run.advance(0.0)
    assert seen[-1][1:] == ("agent/7", True)


def test_a_late_joiner_takes_the_rules_in_force(run: Run):
    a = run.link("a", "1")
    rules = a.publisher(FAULT_RULES)
    rules.put(FaultRuleSet(rules.header(), 4, T0, [FaultRule(key="t/bench/**", loss=1.0)]))
    run.advance(0.0)
    assert a.faults.version == 4
    late = run.link("b", "1")
    assert late.faults.version == 4


def test_two_runs_with_one_seed_deliver_the_same_sequence():
    def once() -> list[tuple[int, str]]:
        r = Run([FaultRule(key="t/bench/**", jitter_ms=20, duplicate=0.2, reorder=0.2, seed=9)])
        a, b = r.link("a", "1"), r.link("b", "1")
        got = _heard(b)
        pub = a.publisher(BENCH, stream="s")
        r.clock.every(5 * MS, lambda: pub.put(BenchSample(pub.header(), str(pub._seq))))
        r.advance(1.0)
        r.close()
        return got

    first = once()
    assert len(first) > 150 and first == once()
