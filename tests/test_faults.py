"""Fault injection: each fault kind measured statistically, in the model and across processes."""

from __future__ import annotations

import json
import math
import statistics

import pytest

from helpers import last_json, wait_output
from minicity.faults import FaultEngine, FaultModel, check_rule, compose
from schemas.admin import FaultRule, FaultRuleSet, GilbertElliott, RuleCounters
from schemas.header import Header

N = 20_000


def model(rule: FaultRule, stream: str = "s") -> FaultModel:
    return FaultModel(rule, RuleCounters(rule.label), stream, epoch_ns=0)


def within_binomial(k: int, n: int, p: float, sigmas: float = 4.0) -> bool:
    return abs(k - n * p) <= sigmas * math.sqrt(n * p * (1 - p))


def test_bernoulli_loss_rate_within_binomial_bound():
    m = model(FaultRule(key="a/**", loss=0.1, seed=1))
    dropped = sum(1 for _ in range(N) if not m.decide(0))
    assert within_binomial(dropped, N, 0.1)
    assert m.counters.dropped_loss == dropped and m.counters.seen == N


def test_delay_and_jitter_distribution():
    m = model(FaultRule(key="a/**", delay_ms=50, jitter_ms=10, seed=2))
    delays = [m.decide(0)[0] * 1e3 for _ in range(N)]
    assert abs(statistics.fmean(delays) - 50) < 4 * 10 / math.sqrt(N)
    assert abs(statistics.pstdev(delays) - 10) < 0.3
    assert min(delays) >= 0


def test_jitter_never_gives_a_negative_delay():
    m = model(FaultRule(key="a/**", delay_ms=1, jitter_ms=20, seed=3))
    assert all(m.decide(0)[0] >= 0 for _ in range(2000))


def test_gilbert_elliott_bursts_have_the_configured_length():
    ge = GilbertElliott(p_good_bad=0.02, p_bad_good=0.25)
    m = model(FaultRule(key="a/**", burst=ge, seed=4))
    lost = [not m.decide(0) for _ in range(100_000)]
    bursts, run = [], 0
    for x in lost:
        if x:
            run += 1
        elif run:
            bursts.append(run)
            run = 0
    mean_burst = statistics.fmean(bursts)
    assert abs(mean_burst - 1 / 0.25) < 0.3  # geometric, mean 1/p_bad_good
    stationary = 0.02 / (0.02 + 0.25)
    assert abs(sum(lost) / len(lost) - stationary) < 0.01
    assert m.counters.dropped_burst == sum(lost)


def test_duplicates_and_reordering():
    m = model(FaultRule(key="a/**", duplicate=0.05, reorder=0.1, reorder_ms=7, seed=5))
    out = [m.decide(0) for _ in range(N)]
    dups = sum(1 for d in out if len(d) == 2)
    held = sum(1 for d in out if d[0] == pytest.approx(0.007))
    assert within_binomial(dups, N, 0.05) and dups == m.counters.duplicated
    assert within_binomial(held, N, 0.1) and held == m.counters.reordered


def test_blackout_windows_follow_the_epoch():
    rule = FaultRule(key="a/**", blackouts=[(1.0, 2.0)])
    m = FaultModel(rule, RuleCounters("x"), "s", epoch_ns=10_000_000_000)
    s = 1_000_000_000
    assert m.decide(10 * s + s // 2) == (0.0,)
    assert m.decide(11 * s + s // 2) == ()
    assert m.decide(12 * s) == (0.0,)
    assert m.counters.dropped_blackout == 1


def test_seeded_models_repeat_and_streams_differ():
    rule = FaultRule(key="a/**", loss=0.3, seed=9)
    a1, a2, b = model(rule, "x"), model(rule, "x"), model(rule, "y")
    pa1 = [bool(a1.decide(0)) for _ in range(500)]
    assert pa1 == [bool(a2.decide(0)) for _ in range(500)]
    assert pa1 != [bool(b.decide(0)) for _ in range(500)]


def test_compose_adds_delays_and_any_drop_drops():
    d = model(FaultRule(key="a/**", delay_ms=10))
    dup = model(FaultRule(key="a/**", delay_ms=5, duplicate=1.0))
    assert compose([d, dup], 0) == pytest.approx((0.015, 0.015))
    assert compose([d, model(FaultRule(key="a/**", loss=1.0))], 0) == ()


def test_engine_versions_nodes_and_directions():
    eng = FaultEngine("agent/7")
    ch_rx = eng.channel("sub", "receive")
    ch_tx = eng.channel("pub", "send")
    assert ch_rx.decide("m/mocap/car7", 0) is None  # no rules: fast path
    rules = [
        FaultRule(key="m/mocap/**", delay_ms=20, nodes="agent/*"),
        FaultRule(key="m/mocap/**", name="other", loss=1.0, nodes="mainframe/*"),
        FaultRule(key="m/vehicle/*/status", name="tx", delay_ms=3, direction="send"),
    ]
    h = Header("cli/x", 0, 0)
    assert eng.update(FaultRuleSet(h, version=2, epoch_ns=0, rules=rules))
    assert not eng.update(FaultRuleSet(h, version=1, epoch_ns=0, rules=[]))  # older: ignored
    assert ch_rx.decide("m/mocap/car7", 0) == pytest.approx((0.02,))
    assert ch_rx.decide("m/truth/car7", 0) is None
    assert ch_tx.decide("m/vehicle/7/status", 0) == pytest.approx((0.003,))
    assert ch_tx.decide("m/mocap/car7", 0) is None
    assert set(eng.counters) == {"m/mocap/**", "tx"}  # "other" is for the mainframe only


def test_bad_rules_are_refused():
    with pytest.raises(ValueError, match="key"):
        check_rule(FaultRule(key="a//b"))
    with pytest.raises(ValueError, match="blackouts"):
        check_rule(FaultRule(key="a/**", blackouts=[(3.0, 1.0)]))


# --- across real processes -------------------------------------------------------------------


def faults(link_env, *args: str) -> str:
    cli = link_env.spawn(f"faults-{args[0]}", "faults", *args)
    assert link_env.group.wait(cli, 30) == 0, cli.stderr_tail()
    return cli.stdout()


def probe(link_env, name: str, count: int, rate: float, *extra: str) -> dict:
    sub = link_env.spawn(
        name, "probe", "sub", "--samples", "--duration", "4", "--expect", str(count), *extra
    )
    wait_output(sub, "ready")
    return {"sub": sub, "count": count, "rate": rate}


def run_pub(link_env, count: int, rate: float, *extra: str) -> None:
    pub = link_env.spawn("pub", "probe", "pub", "--count", str(count), "--rate", str(rate), *extra)
    assert link_env.group.wait(pub, 60) == 0, pub.stderr_tail()


def stream_of(sub) -> dict:
    (stats,) = last_json(sub)["streams"].values()
    return stats


@pytest.mark.hil
def test_runtime_delay_rule_across_processes(link_env):
    p = probe(link_env, "sub", 1000, 500)
    watcher = link_env.spawn(
        "watcher", "probe", "sub", "--duration", "60", "--id", "watcher", expected_exit=False
    )
    wait_output(watcher, "ready")
    rule = f"{link_env.prefix}/bench/**"
    out = faults(link_env, "set", rule, "--delay-ms", "30", "--jitter-ms", "5", "--seed", "1")
    assert "applied by 3/3 processes" in out  # the router and both subscribers
    run_pub(link_env, 1000, 500)
    assert link_env.group.wait(p["sub"], 30) == 0
    s = stream_of(p["sub"])
    lat = s["latencies_ms"]
    assert s["unique"] == 1000
    # 30 ms injected + the link's own ~0.3 ms; jitter σ = 5 ms
    assert 29.5 < statistics.fmean(lat) < 31.5
    assert 4.3 < statistics.pstdev(lat) < 5.7
    reports = {r["node"]: r for r in json.loads(faults(link_env, "show", "--json"))}
    (counters,) = reports["probe/watcher"]["counters"]
    assert counters["rule"] == rule and counters["seen"] == 1000
    assert counters["delayed"] == 1000 and counters["dropped_loss"] == 0


@pytest.mark.hil
def test_runtime_loss_duplicates_and_reordering_across_processes(link_env):
    p = probe(link_env, "sub", 100_000, 2000)
    faults(
        link_env,
        "set",
        f"{link_env.prefix}/bench/**",
        "--loss",
        "0.2",
        "--duplicate",
        "0.1",
        "--reorder",
        "0.1",
        "--reorder-ms",
        "5",
        "--seed",
        "2",
    )
    n = 3000
    run_pub(link_env, n, 2000)
    assert link_env.group.wait(p["sub"], 30) == 0
    s = stream_of(p["sub"])
    lost = n - s["unique"]  # (the sub's own "lost" cannot see a lost last message)
    assert within_binomial(lost, n, 0.2)
    survivors = n - lost
    assert within_binomial(s["duplicates"], survivors, 0.1)
    assert s["reordered"] > survivors * 0.05


@pytest.mark.hil
def test_clear_restores_the_link(link_env):
    faults(link_env, "set", f"{link_env.prefix}/bench/**", "--loss", "1.0")
    faults(link_env, "clear")
    p = probe(link_env, "sub", 300, 1000)
    run_pub(link_env, 300, 1000)
    assert link_env.group.wait(p["sub"], 30) == 0
    assert stream_of(p["sub"])["unique"] == 300


@pytest.mark.hil
def test_each_receiver_sees_its_own_losses(link_env):
    a = probe(link_env, "sub-a", 100_000, 1000, "--id", "a")
    b = probe(link_env, "sub-b", 100_000, 1000, "--id", "b")
    faults(link_env, "set", f"{link_env.prefix}/bench/**", "--loss", "0.3", "--seed", "3")
    run_pub(link_env, 1000, 1000)
    for p in (a, b):
        assert link_env.group.wait(p["sub"], 30) == 0
    sa, sb = set(stream_of(a["sub"])["seqs"]), set(stream_of(b["sub"])["seqs"])
    assert within_binomial(1000 - len(sa), 1000, 0.3)
    assert sa != sb


@pytest.mark.hil
def test_send_side_rule_and_rules_from_a_config_file(link_env, tmp_path):
    cfg = tmp_path / "link.yaml"
    cfg.write_text(
        "faults:\n"
        f"  - key: '{link_env.prefix}/bench/**'\n"
        "    direction: send\n"
        "    loss: 0.5\n"
        "    nodes: 'probe/lossy'\n"
        "    seed: 4\n"
    )
    p = probe(link_env, "sub", 100_000, 1000)
    run_pub(link_env, 1000, 1000, "--link-config", str(cfg), "--id", "lossy")
    assert link_env.group.wait(p["sub"], 30) == 0
    s = stream_of(p["sub"])
    assert within_binomial(1000 - s["unique"], 1000, 0.5)
