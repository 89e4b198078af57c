"""`minicity bench faults --json`: what the fault layer costs per message, and how fast a rule
change reaches running processes.

Overhead: the receive pipeline of one subscription driven in-process, CPU time per message
with (a) no rule installed (the fast path every message takes) and (b) a 1 ms delay rule (the
message goes through the clock's thread), each against the same messages decoded and
delivered directly. Side by side in one run; medians of several rounds. Rule changes: `minicity
faults set` against a router and three subscriber processes, the time until all confirm.
"""

from __future__ import annotations

import argparse
import re
import statistics
import threading
import time

from lab.bench import emit
from lab.localnet import LocalNet
from minicity.arguments import Integer
from minicity.config import LinkConfig
from minicity.link import Link, Subscription
from schemas import codec
from schemas.admin import BenchSample, FaultRule, FaultRuleSet
from schemas.header import Header
from schemas.keys import BENCH


def _cpu_per_message_us(push: object, n: int, done: threading.Event, counter: list[int]) -> float:
    counter[0] = 0
    done.clear()
    t0 = time.process_time()
    for _ in range(n):
        push()  # type: ignore[operator]
    done.wait(30)
    return (time.process_time() - t0) / n * 1e6


def _overheads(n: int, rounds: int) -> dict[str, float]:
    cfg = LinkConfig(connect=[], listen=["tcp/127.0.0.1:0"], prefix="benchfaults")
    with Link(cfg, "bench", "faults", follow_faults=False) as link:
        counter = [0]
        done = threading.Event()

        def on_msg(_msg: BenchSample) -> None:
            counter[0] += 1
            if counter[0] >= n:
                done.set()

        sub: Subscription[BenchSample] = link.subscribe(BENCH, on_msg, stream="x")
        key = link.keys.key(BENCH, stream="x")
        payload = codec.encode(BenchSample(Header("bench/x", 1, time.time_ns()), "x" * 110))
        direct, no_rule, delay = [], [], []
        for _ in range(rounds):
            link.faults.update(FaultRuleSet(Header("b", 0, 0), link.faults.version + 1, 0, []))
            direct.append(_cpu_per_message_us(lambda: sub._deliver(key, payload), n, done,
                                              counter))
            no_rule.append(_cpu_per_message_us(lambda: sub.handle(key, payload), n, done,
                                               counter))
            rule = FaultRule(key=f"{cfg.prefix}/bench/**", delay_ms=1.0)
            link.faults.update(FaultRuleSet(Header("b", 0, 0), link.faults.version + 1, 0, [rule]))
            delay.append(_cpu_per_message_us(lambda: sub.handle(key, payload), n, done, counter))
    base = statistics.median(direct)
    return {
        "direct_us": round(base, 3),
        "no_rule_overhead_us": round(statistics.median(no_rule) - base, 3),
        "delay_rule_overhead_us": round(statistics.median(delay) - base, 3),
    }


def _rule_apply_ms(repeats: int) -> list[float]:
    with LocalNet() as net:
        subs = [net.spawn(f"sub{i}", "probe", "sub", "--duration", "120", expected_exit=False)
                for i in range(3)]
        for s in subs:
            s.wait_output("ready", 30)
        times = []
        for i in range(repeats):
            cli = net.spawn(f"set{i}", "faults", "set", f"{net.prefix}/bench/**", "--delay-ms",
                            str(i + 1))
            net.group.wait(cli, 30)
            m = re.search(r"applied by (\d+)/(\d+) processes in ([\d.]+) ms", cli.stdout())
            if m and m.group(1) == m.group(2):
                times.append(float(m.group(3)))
    return times


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--messages", type=Integer(1), default=20_000, help="per round")
    parser.add_argument("--rounds", type=Integer(1), default=5)
    parser.add_argument("--rule-changes", type=Integer(0), default=5)


def run(args: argparse.Namespace) -> int:
    over = _overheads(args.messages, args.rounds)
    apply_ms = _rule_apply_ms(args.rule_changes)
    emit({
        "bench": "faults",
        "overhead_us": max(over["no_rule_overhead_us"], over["delay_rule_overhead_us"]),
        **over,
        "rule_apply_ms_max": max(apply_ms) if apply_ms else None,
        "rule_apply_ms": apply_ms,
    })
    return 0
