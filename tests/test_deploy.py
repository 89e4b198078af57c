"""Deployment across hosts: plans checked, commands printed, and the roundabout run over three
network namespaces (one per host, a router per site) with the same acceptance as on one; a
host whose clock is 80 ms off stops the run. Clock offsets measured through Zenoh's HLC."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgspec
import pytest

from helpers import minicity
from lab.deployment import DeployPlan, plan_sites
from lab.localnet import LocalNet
from lab.netns import NetnsLab, namespaces
from lab.security import write_lab
from mainframe.scenario import load_scenario
from minicity.clock_offsets import ClockFilter, ClockSample, offset_ns
from minicity.link import Link
from minicity.supervisor import Child, ProcessGroup, minicity_argv

ROOT = Path(__file__).resolve().parents[1]
LAB3 = ROOT / "deployments" / "lab3.yaml"
ACL_NODE = str(Path(__file__).with_name("acl_node.py"))
needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="ip netns needs root (CI is root)")


def ours() -> set[str]:
    return {ns for ns in namespaces() if ns.startswith("mc")}


@pytest.mark.parametrize(("edit", "field", "reason"), [
    ({"address": "10.77.0"}, "hosts[1].address", "not an IPv4 address"),
    ({"runs": ["mocap", "camera"]}, "hosts[1].runs", "'camera': not a process kind"),
    ({"runs": ["mocap"]}, "hosts", "no host runs recorder rec"),
    ({"name": "main"}, "hosts[1].name", "'main' named twice"),
    ({"router": "udp/10.77.0.2:7447"}, "hosts[1].router", "not tcp/ADDRESS:PORT"),
])
@pytest.mark.hil
def test_a_bad_plan_is_one_line_naming_the_field_and_exit_2(tmp_path, edit, field, reason):
    hosts = [{"name": "main", "address": "10.77.0.1", "runs": ["runner", "mainframe"]},
             {"name": "mocap", "address": "10.77.0.2", "runs": ["mocap", "recorder"]},
             {"name": "cars", "address": "10.77.0.3", "runs": ["agent", "emulator"]}]
    hosts[1].update(edit)
    plan = tmp_path / "plan.yaml"
    plan.write_text(json.dumps({"scenario": "roundabout", "hosts": hosts}))
    r = minicity("deploy", str(plan), "--print")
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line and str(plan) in line and field in line and reason in line, line


@pytest.mark.hil
def test_print_gives_each_host_its_router_and_its_processes_once():
    r = minicity("deploy", str(LAB3), "--print")
    assert r.returncode == 0, r.stderr
    hosts = {}
    for block in r.stdout.split("\n## ")[1:]:
        head, *cmds = block.strip().splitlines()
        hosts[head.split()[0]] = cmds
    assert list(hosts) == ["main", "mocap", "cars"]
    assert hosts["main"][0] == ("minicity router --id main --listen tcp/10.77.0.1:7447 "
                                "--listen tcp/127.0.0.1:7447")
    assert hosts["cars"][0] == ("minicity router --id cars --listen tcp/127.0.0.1:7447 "
                                "--connect tcp/10.77.0.1:7447")
    cars = hosts["cars"][1:]
    assert len(cars) == 18 and all("MINICITY_CONNECT=tcp/127.0.0.1:7447" in c and
                                   "MINICITY_HOST=cars" in c for c in cars)
    assert sorted(c.split(" --car ")[1].split()[0] for c in cars if " agent " in c) == \
        [str(i) for i in range(1, 10)]
    assert [c.split(" minicity ")[1].split()[0] for c in hosts["mocap"][1:]] == ["record",
                                                                                  "mocap"]
    assert [c.split(" minicity ")[1].split()[0] for c in hosts["main"][1:]] == ["mainframe"]


def test_the_clock_filter_takes_each_hosts_fastest_exchange_of_its_window():
    f = ClockFilter(window=2)
    fast, slow = ClockSample("a/1", "cars", 1_000, 200), ClockSample("a/2", "cars", 9_000, 900)
    assert f.add([slow, fast]) == {"cars": fast}
    assert f.add([ClockSample("a/1", "cars", 15_000_000, 30_000_000)]) == {"cars": fast}
    later = ClockSample("a/2", "cars", 2_000, 400)
    assert f.add([later]) == {"cars": later}  # the fast one has left the window


@pytest.mark.hil
def test_offsets_are_measured_through_the_hlc_and_the_skew_knob_moves_them(tmp_path):
    assert offset_ns(1_000, 5_500, 2_000) == 4_000  # the remote stamp is mid round trip
    with LocalNet(tmp_path / "logs") as net:
        child = net.spawn("skewed", "alive", "--watch", expected_exit=False,
                          env={"MINICITY_CLOCK_SKEW_MS": "80", "MINICITY_HOST": "far"})
        with Link(net.client_config, "test", "clock", follow_faults=False) as link:
            deadline = time.monotonic() + 15
            while not any(c.host == "far" for c in link.clocks()):
                assert time.monotonic() < deadline and child.returncode() is None
            far = [c for _ in range(10) for c in link.clocks() if c.host == "far"]
            near = [c for _ in range(5) for c in link.clocks() if c.host != "far"]
    assert all(75e6 < c.offset_ns < 85e6 and c.rtt_ns < 20e6 for c in far), far
    assert all(abs(c.offset_ns) < 5e6 for c in near), near  # the router, on this host


class NamespaceWatch(threading.Thread):
    """How many processes each of a lab's namespaces held, at most, while the run went."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.most: dict[str, int] = {}
        self.done = threading.Event()

    def run(self) -> None:
        while not self.done.wait(0.5):
            for ns in ours():
                pids = subprocess.run(["ip", "netns", "pids", ns], capture_output=True,
                                      text=True).stdout.split()
                self.most[ns.split("-", 1)[1]] = max(self.most.get(ns.split("-", 1)[1], 0),
                                                     len(pids))


@pytest.mark.hil
@needs_root
def test_the_roundabout_over_three_hosts_meets_the_one_host_acceptance(tmp_path):
    before = ours()
    watch = NamespaceWatch()
    watch.start()
    r = minicity("deploy", str(LAB3), "--local-netns", "--out", str(tmp_path), "--runs", "1",
                 "--no-plots")
    watch.done.set()
    assert r.returncode == 0, r.stderr[-3000:]
    assert ours() == before  # torn down
    # every host ran its part: main the runner, router, mainframe; mocap its router, the
    # bridge and recorder; cars its router, 9 agents and 9 emulators
    assert watch.most.get("main", 0) >= 3 and watch.most.get("mocap", 0) >= 3, watch.most
    assert watch.most.get("cars", 0) >= 19, watch.most
    assert watch.most.get("lan", 0) == 0
    dep = json.loads((tmp_path / "deploy.json").read_text())
    for h in dep["hosts"]:  # a private /24 and no route off the machine
        assert not [rt for rt in h["routes"] if rt.startswith("default")], h
    res = json.loads((tmp_path / "results.json").read_text())
    s = res["summary"]
    assert s["collisions"] == 0 and s["stops"] == 0 and s["completed"] == 9
    assert all(v["vmin"] >= 0.12 for v in res["vehicles"])
    assert s["exit_time_rmse_pct"] <= 2.0 and s["vavg"] >= 0.40
    assert set(res["clock_offsets_ms"]) >= {"main", "mocap", "cars"}
    # one clock: what is measured is the estimate's error, within a share of the 50 ms limit
    assert all(ms < 20.0 for ms in res["clock_offsets_ms"].values()), res["clock_offsets_ms"]


@pytest.mark.hil
@needs_root
def test_a_host_whose_clock_is_80_ms_off_stops_the_run(tmp_path):
    plan = tmp_path / "skew.yaml"
    plan.write_text(json.dumps({"scenario": "roundabout", "hosts": [
        {"name": "main", "address": "10.78.0.1",
         "runs": ["runner", "mainframe", "mocap", "recorder"]},
        {"name": "cars", "address": "10.78.0.2", "runs": ["agent", "emulator"],
         "clock_skew_ms": 80}]}))
    before = ours()
    r = minicity("deploy", str(plan), "--local-netns", "--out", str(tmp_path / "out"),
                 "--runs", "1", "--no-plots")
    assert r.returncode == 1, r.stderr[-2000:]
    assert re.search(r"stopped by the safety monitor: host cars: clock \+(7[5-9]|8[0-5])\.\d ms",
                     r.stderr), r.stderr[-2000:]
    assert "over 50 ms for 1 s" in r.stderr
    assert ours() == before


@pytest.mark.hil
@needs_root
def test_across_site_routers_each_role_may_publish_only_its_own(tmp_path):
    """Agent 7's subscriber on the main host; publishers on the cars host, each a client of
    the cars host's router: what a role may not publish stops at its own host's router, what
    it may crosses to the core and on to the subscriber — every link mutual TLS."""
    plan = msgspec.convert({"scenario": "roundabout", "hosts": [
        {"name": "main", "address": "10.79.0.1",
         "runs": ["runner", "mainframe:main", "mocap", "recorder", "agent"]},
        {"name": "cars", "address": "10.79.0.2", "runs": ["emulator", "station", "mainframe"]},
    ]}, DeployPlan)
    scenario = load_scenario(plan.scenario)
    with NetnsLab({h.name: h.address for h in plan.hosts}) as lab, \
            ProcessGroup(tmp_path / "logs") as group:
        sites = plan_sites(plan, {h.name: lab.launch(h.name) for h in plan.hosts}, tls=True)
        files = write_lab(scenario, tmp_path / "sec", sites[0].endpoint, "acl", sites, tls=True)

        def node(host: str, name: str, *args: str) -> Child:
            return group.spawn(name, [*lab.launch(host), sys.executable, ACL_NODE, *args])

        for s in sites:  # each router in its host's namespace, with its file's ACL and links
            group.spawn(f"router-{s.name}", [*s.launch, *minicity_argv(
                "router", "--id", s.name, "--link-config", str(files[f"router-{s.name}"]))])
        deadline = time.monotonic() + 30
        while True:  # the subscriber is refused until its router listens
            sub = node("main", "sub", "sub", str(files["agent-7"]))
            try:
                sub.wait_output("ready", 20)
                break
            except RuntimeError:
                assert time.monotonic() < deadline, sub.stderr_tail()
                time.sleep(0.2)
        time.sleep(1.0)  # the cars router learns of the subscription through the core
        pubs = [node("cars", f"pub-{user}-{what}", "pub", str(files[user]), kind, id_, what)
                for user, kind, id_, what in (
                    ("station-st7", "station", "st7", "manual7"),
                    ("station-st7", "station", "st7", "reference7"),
                    ("mainframe-main", "mainframe", "main", "reference7"))]
        for p in pubs:
            assert group.wait(p, 30) == 0, p.stderr_tail()
        sub.popen.send_signal(signal.SIGTERM)
        group.wait(sub, 10)
        got = sub.last_json()
    assert got.get("vehicle/{car}/manual<-station/st7") == 20, got
    assert got.get("vehicle/{car}/reference<-mainframe/main") == 20, got
    assert "vehicle/{car}/reference<-station/st7" not in got, got


@pytest.mark.hil
@needs_root
def test_sigterm_mid_run_stops_every_process_and_removes_the_namespaces(tmp_path):
    before = ours()
    deploy = subprocess.Popen([sys.executable, "-m", "lab.cli", "deploy", str(LAB3),
                               "--local-netns", "--out", str(tmp_path), "--runs", "1",
                               "--no-plots"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    cars = None
    while cars is None or len(subprocess.run(["ip", "netns", "pids", cars], text=True,
                                             capture_output=True).stdout.split()) < 10:
        assert time.monotonic() < deadline and deploy.poll() is None
        cars = next((ns for ns in ours() - before if ns.endswith("-cars")), None)
        time.sleep(0.3)
    deploy.send_signal(signal.SIGTERM)
    _, err = deploy.communicate(timeout=60)
    assert deploy.returncode == 130, err[-2000:]
    assert "interrupted; every process stopped" in err
    assert ours() == before
