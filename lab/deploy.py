"""`minicity deploy PLAN --print | --local-netns --out DIR`: a run spread over a lab's hosts.

`--print` prints, per host of the plan (lab/deployment.py), the exact commands that start
its processes for a run: the site's router first (the first host's is the lab's core), then
each process as a client of its own site's router, with its credentials where the host has
them. `--local-netns` really runs the plan on this machine: every host a network namespace on
a private bridge (lab/netns.py, root only), a Python Zenoh router per site, the runner on
its host starting every process on its own; the namespaces are removed at the end, also on
error or Ctrl-C. DIR gets what `minicity run` writes, plus `deploy.json` (the hosts, their
namespaces and routes).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import signal
import subprocess
from pathlib import Path

import msgspec

from lab.deployment import (
    DeployPlan,
    check_placed,
    load_plan,
    plan_sites,
    router_endpoint,
    site_of,
)
from lab.netns import NetnsLab, check_usable, ip
from lab.runner import Proc, mocap_config, recorder_process, run_processes
from mainframe.scenario import Scenario
from mainframe.world import World
from minicity.arguments import Integer, in_file, out_dir
from minicity.errors import InputError
from minicity.shell import setup_logging
from minicity.supervisor import die_with_parent, minicity_argv


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("plan", type=in_file,
                        help="deployment plan (YAML): hosts and what runs where")
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--print", action="store_true", dest="print_",
                      help="print per host the commands that start its processes")
    what.add_argument("--local-netns", action="store_true",
                      help="run the plan here, every host a network namespace (root)")
    parser.add_argument("--out", type=out_dir,
                        help="--local-netns: directory of the run (as `minicity run`)")
    parser.add_argument("--seed", type=Integer(0),
                        default=1)
    parser.add_argument("--runs", type=Integer(1, 1000),
                        help="number of runs (default: the scenario's)")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--insecure", action="store_true",
                        help="--local-netns: no credentials, no access control, plain TCP (by "
                             "default mutual TLS on every link, each router admits from its "
                             "host's processes what their roles may publish, and the routers "
                             "trust each other)")


def run(args: argparse.Namespace) -> int:
    setup_logging()
    plan, scenario = load_plan(args.plan)
    out = Path(args.out or "out/deploy")
    procs = first_run(scenario, out, args.seed)
    check_placed(plan, args.plan, [("runner", "main"), *((p.kind, p.id) for p in procs)])
    if args.print_:
        print(commands(plan, scenario, procs, out, args.seed))
        return 0
    if not args.out:
        raise InputError("--out", "", "--local-netns needs --out DIR")
    check_usable([h.address for h in plan.hosts], args.plan)
    out.mkdir(parents=True, exist_ok=True)
    hosts = {h.name: h.address for h in plan.hosts}
    with NetnsLab(hosts) as lab:
        sites = plan_sites(plan, {h: lab.launch(h) for h in hosts}, tls=not args.insecure)
        (out / "sites.json").write_bytes(msgspec.json.encode(sites))
        (out / "deploy.json").write_text(json.dumps({
            "plan": str(args.plan), "scenario": scenario.name,
            "hosts": [{"name": h.name, "address": h.address, "router": router_endpoint(h),
                       "namespace": lab.ns(h.name), "runs": h.runs,
                       "routes": ip("-n", lab.ns(h.name), "route", "show").splitlines()}
                      for h in plan.hosts]}, indent=2))
        home = site_of(sites, "runner", "main")
        assert home is not None  # check_placed placed every process
        runner = [*home.launch, *minicity_argv(
            "run", scenario.source, "--out", str(out), "--sites", str(out / "sites.json"),
            "--prefix", plan.prefix, "--seed", str(args.seed),
            *(["--runs", str(args.runs)] if args.runs else []),
            *(["--no-plots"] if args.no_plots else []),
            *(["--insecure"] if args.insecure else []))]
        child = subprocess.Popen(runner, env={**os.environ, **home.env},
                                 preexec_fn=die_with_parent)
        # SIGTERM: passed on; the runner tears its processes down, then the namespaces go
        signal.signal(signal.SIGTERM, lambda *_: child.terminate())
        try:
            return child.wait()
        except KeyboardInterrupt:  # Ctrl-C reached the runner too (one process group)
            try:
                child.wait(15)
            except subprocess.TimeoutExpired:
                child.terminate()
                child.wait()
            return 130


def first_run(scenario: Scenario, out: Path, seed: int) -> list[Proc]:
    """Every process of run 1 with the runner's arguments, the recorder first."""
    logs = out / "logs"
    return [recorder_process(out / "run.mcap"), *run_processes(
        scenario, World(scenario, 0), seed, logs / "mocap-run1.json", logs, 1)]


def commands(plan: DeployPlan, scenario: Scenario, procs: list[Proc], out: Path,
             seed: int) -> str:
    """Per host, the shell commands that start its part of run 1."""
    mocap_cfg = out / "logs" / "mocap-run1.json"
    sites = plan_sites(plan, tls=any(h.credentials for h in plan.hosts))  # `minicity secure`
    by_host: dict[str, list[str]] = {h.name: [] for h in plan.hosts}
    for p in procs:
        site = site_of(sites, p.kind, p.id)
        assert site is not None  # check_placed placed every process
        host = next(h for h in plan.hosts if h.name == site.name)
        env = {"MINICITY_MODE": "client", "MINICITY_CONNECT": site.endpoint,
               "MINICITY_PREFIX": plan.prefix, **site.env}
        if host.credentials:
            env["MINICITY_LINK_CONFIG"] = f"{host.credentials}/{p.kind}-{p.id}.yaml"
        by_host[site.name].append(" ".join([*(f"{k}={shlex.quote(v)}" for k, v in env.items()),
                                            "minicity", *map(shlex.quote, p.args)]))
    lines = [f"# {scenario.name} over {len(plan.hosts)} hosts: {len(procs)} processes, run 1 "
             f"(seed {seed}). Start every router first (the core, {plan.hosts[0].name}, before "
             "the others),",
             f"# then each host's processes; write {mocap_cfg} on the mocap host with:",
             f"#   {json.dumps(mocap_config(scenario, seed))}",
             "# The runner starts the same commands itself on one machine (`minicity run`), "
             "and on namespaces with `minicity deploy PLAN --local-netns`."]
    for h, site in zip(plan.hosts, sites, strict=True):
        where = [a for ep in site.listen for a in ("--listen", ep)]
        where += ["--connect", site.upstream] if site.upstream else []
        creds = [f"MINICITY_LINK_CONFIG={h.credentials}/router-{h.name}.yaml"] \
            if h.credentials else []
        lines += ["", f"## {h.name}  {h.address}  (router {router_endpoint(h)})",
                  " ".join([*creds, "minicity", "router", "--id", h.name, *where]),
                  *by_host[h.name]]
    return "\n".join(lines)
