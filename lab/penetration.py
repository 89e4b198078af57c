"""Penetration studies: a scenario's fleet with a given share of CAVs, the rest human drivers.

`minicity campaign SCENARIO --penetration 1.0,0.8,…` asks what the paper asks of mixed
traffic: how the zones do as the share of connected automated vehicles changes. For a share
and a seed, round(share × n) of the scenario's n cars are CAVs and the others scripted humans
at driver stations (driver_station/human.py), drawn from the seed: one random order of the cars
per seed, its first k the CAVs, so a larger share keeps the smaller one's CAVs. The fleet is
written out as a scenario file of its own, which every process of the run then loads; its
duration is twice the scenario's, at every share alike (a run ends when every car is through).
"""

from __future__ import annotations

import random
from pathlib import Path

import msgspec
import yaml

from mainframe.scenario import Scenario, load_scenario
from minicity.errors import InputError

DURATION_FACTOR = 2.0  # a fleet's run may last this much longer than the scenario's: human
# cars are slower through the zones and CAVs wait for them; a run still ends when all are done


def cav_ids(scenario: Scenario, share: float, seed: int) -> list[str]:
    """The ids of the cars that are CAVs at `share` for `seed`, in the scenario's order."""
    ids = [v.id for v in scenario.spec.vehicles]
    order = random.Random(f"penetration-{seed}").sample(ids, len(ids))
    chosen = set(order[:round(share * len(ids))])
    return [i for i in ids if i in chosen]


def fleet(scenario: Scenario, share: float, seed: int, out: Path) -> Scenario:
    """`scenario` with the cars of `cav_ids` as CAVs and the rest human-driven, written to
    `out`/scenario.yaml and loaded from there (the variant, if any, already applied)."""
    for i, v in enumerate(scenario.spec.vehicles):
        if v.physical:
            raise InputError(scenario.source, f"vehicles[{i}].physical", "a penetration study "
                             "turns cars into scripted humans: emulated cars only")
    cavs = set(cav_ids(scenario, share, seed))
    vehicles = [msgspec.structs.replace(v, human=v.id not in cavs) for v in scenario.spec.vehicles]
    spec = msgspec.structs.replace(scenario.spec, vehicles=vehicles, variants={},
                                   name=scenario.name,
                                   duration_s=DURATION_FACTOR * scenario.spec.duration_s)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "scenario.yaml"
    header = (f"# {scenario.name} ({scenario.source}) with {len(cavs)} of {len(vehicles)} cars "
              f"as CAVs (share {share:g}, seed {seed}): written by `minicity campaign "
              "--penetration`\n")
    path.write_text(header + yaml.safe_dump(msgspec.to_builtins(spec), sort_keys=False))
    return load_scenario(str(path))
