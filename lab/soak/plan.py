"""A soak's faults, drawn from a seed before the run: link phases and process faults. Pure.

The run is cut into phases of 10–30 s, a link fault (delay, loss, burst loss or a blackout
on the V2I, mocap or station link) in every other one, the phase after it clean, so that
each fault's recovery is seen before the next, and the last 20 s clean. Every few minutes a
phase that would carry a link fault is kept clean and a process fault starts in it: agents
and the mocap bridge are killed and started again, an emulator (a hung motor controller)
and the mainframe are stopped and resumed (the mainframe's world starts with its run: it
cannot be restarted within one), the recorder is killed and started again (it continues
the log in the run's next part). One fault at a time, so each one's effect and recovery
can be told apart.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

from lab.campaign import LINKS
from mainframe.scenario import ProcessFault, Scenario
from schemas.admin import FaultRule, GilbertElliott

FIRST_S = 15.0  # [s] after the epoch: every car on its way before the first fault
PHASE_S = (10.0, 30.0)  # [s] shortest and longest phase
TAIL_S = 20.0  # [s] the soak ends on a clean stretch at least this long
PROCESS_LEAD_S = 2.0  # [s] a process fault starts this long into its clean phase
# (process, action, for_s): one round of process faults; `{car}` takes each car in turn
ROUND: tuple[tuple[str, str, float], ...] = (
    ("agent{car}", "restart", 2.0),
    ("mocap", "restart", 1.0),
    ("emulator{car}", "stop", 1.0),
    ("recorder", "restart", 1.0),
    ("mainframe", "stop", 1.5),
)


@dataclass(frozen=True, slots=True)
class LinkPhase:
    """From `at_s` to `until_s` (s after the epoch) the link runs under `rules` (none: clean)."""

    at_s: float
    until_s: float
    link: str = ""  # v2i, mocap, station; "" when clean
    what: str = ""  # e.g. "delay 200 ms"
    rules: list[FaultRule] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class SoakPlan:
    phases: list[LinkPhase]
    process_faults: list[ProcessFault]


def process_every_s(minutes: float) -> float:
    """A process fault every few minutes: ten in a soak, but never more often than every
    20 s (a short soak still has one of each kind) nor less often than every 3 min."""
    return min(180.0, max(20.0, minutes * 60.0 / 10.0))


def make_plan(scenario: Scenario, minutes: float, seed: int) -> SoakPlan:
    """The faults of a soak of `minutes` (both lists in time order)."""
    rng = random.Random(seed)
    end_s = minutes * 60.0
    links = ["v2i", "mocap"] + (["station"] if any(v.human for v in scenario.spec.vehicles)
                                else [])
    cars = [v.id for v in scenario.spec.vehicles if not (v.human or v.physical)]
    every = process_every_s(minutes)
    phases: list[LinkPhase] = [LinkPhase(0.0, FIRST_S)]
    faults: list[ProcessFault] = []
    t, next_process, k = FIRST_S, FIRST_S + 10.0, 0
    faulty_before = False
    while t < end_s:
        until = min(end_s, t + rng.uniform(*PHASE_S))
        if until > end_s - TAIL_S:  # the end clean: every recovery seen
            phases.append(LinkPhase(t, until))
        elif t >= next_process and until - t >= 10.0:
            process, action, for_s = ROUND[k % len(ROUND)]
            car = cars[(k // len(ROUND)) % len(cars)] if cars else ""
            if "{car}" not in process or car:
                faults.append(ProcessFault(round(t + PROCESS_LEAD_S, 3),
                                           process.format(car=car), action, for_s))
            k += 1
            next_process += every
            phases.append(LinkPhase(t, until))
            faulty_before = False
        elif faulty_before:  # a clean phase after each link fault
            phases.append(LinkPhase(t, until))
            faulty_before = False
        else:
            phases.append(_link_phase(rng, t, until, rng.choice(links), len(phases)))
            faulty_before = True
        t = until
    return SoakPlan(phases, faults)


def _link_phase(rng: random.Random, at_s: float, until_s: float, link: str,
                n: int) -> LinkPhase:
    """One link fault of a random kind and size, on every key of `link`."""
    kind = rng.choice(("delay", "loss", "burst", "blackout"))
    rule: dict[str, object] = {}
    if kind == "delay":
        ms = rng.choice((50.0, 100.0, 200.0, 300.0))
        rule, what = {"delay_ms": ms, "jitter_ms": ms / 10.0}, f"delay {ms:.0f} ms"
    elif kind == "loss":
        p = rng.choice((0.05, 0.1, 0.2, 0.3))
        rule, what = {"loss": p}, f"loss {p:.0%}"
    elif kind == "burst":
        p, mean = rng.choice((0.1, 0.2, 0.3)), rng.choice((3.0, 5.0, 8.0))
        p_bg = 1.0 / mean  # the campaign's Gilbert–Elliott: share of the bad state = p
        rule = {"burst": GilbertElliott(p_good_bad=p * p_bg / (1.0 - p), p_bad_good=p_bg)}
        what = f"burst loss {p:.0%}, mean {mean:.0f}"
    else:
        length = rng.choice((0.5, 1.0, 2.0, 3.0))
        start = round(rng.uniform(1.0, max(1.0, until_s - at_s - length - 1.0)), 3)
        rule = {"blackouts": [(at_s + start, at_s + start + length)]}
        what = f"blackout {length:g} s at +{start:.1f} s"
    rules = [FaultRule(key=key, name=f"soak{n}:{link}:{key}", seed=n * 10 + i,
                       **rule)  # type: ignore[arg-type]
             for i, key in enumerate(LINKS[link])]
    return LinkPhase(at_s, until_s, link, what, rules)
