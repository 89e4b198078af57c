"""Access control and authentication: every process has its own user at the router, whose
ACL admits from each only what its role may publish. Real router, real processes."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from lab.localnet import free_port
from minicity.supervisor import ProcessGroup, minicity_argv

pytestmark = pytest.mark.hil  # real processes, Zenoh sessions or sockets

NODE = str(Path(__file__).with_name("acl_node.py"))


@pytest.fixture
def lab(tmp_path):
    """Credentials for a two-car lab, and its router running with them."""
    d = tmp_path
    scenario = d / "two.yaml"
    scenario.write_text("map: roundabout\nvehicles:\n  - {id: '3', path: P1}\n"
                        "  - {id: '7', path: P2, release_s: 3}\n")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    r = subprocess.run(minicity_argv("secure", str(scenario), "--out", str(d / "sec"),
                                     "--endpoint", endpoint), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with ProcessGroup(d / "logs") as group:
        router = group.spawn("router", minicity_argv(
            "router", "--id", "main", "--link-config", str(d / "sec" / "router-main.yaml")))
        port = int(endpoint.rsplit(":", 1)[1])
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            assert router.returncode() is None, router.stderr_tail()
            time.sleep(0.05)
        yield d / "sec", group, router


def node(group: ProcessGroup, sec: Path, name: str, *args: str):
    return group.spawn(name, [sys.executable, NODE, *args[:1], str(sec / args[1]), *args[2:]])


def test_the_router_admits_each_role_only_its_own_publications(lab):
    sec, group, router = lab
    car = node(group, sec, "car7", "sub", "agent-7.yaml")
    car.wait_output("ready", 20)
    tries = [  # (credentials, as kind/id, what) — the first four allowed, the rest denied
        ("station-st7.yaml", "station", "st7", "manual7"),
        ("mainframe-main.yaml", "mainframe", "main", "reference7"),
        ("station-st3.yaml", "station", "st3", "estop"),
        ("agent-3.yaml", "agent", "3", "v2v3"),  # its own state to the cars around it
        ("agent-3.yaml", "agent", "3", "v2v7"),  # another car's: a forged leader
        ("station-st3.yaml", "station", "st3", "manual7"),  # another car's station
        ("agent-3.yaml", "agent", "3", "reference7"),  # only the mainframe sends references
        ("agent-3.yaml", "agent", "3", "estop"),  # e-stop: the mainframe and stations only
        ("mocap-mocap.yaml", "mocap", "mocap", "manual7"),
    ]
    for i, (creds, kind, id_, what) in enumerate(tries):
        pub = node(group, sec, f"pub{i}", "pub", creds, kind, id_, what)
        assert group.wait(pub, 30) == 0, pub.stderr_tail()
        assert "sent 20" in pub.stdout()
    car.popen.send_signal(signal.SIGTERM)
    assert group.wait(car, 10) == 0
    got = json.loads(car.stdout().splitlines()[-1])
    assert got == {"vehicle/{car}/manual<-station/st7": 20,
                   "vehicle/{car}/reference<-mainframe/main": 20,
                   "estop<-station/st3": 20,
                   "vehicle/{car}/v2v<-agent/3": 20}, got
    assert router.returncode() is None


def assert_refused(group: ProcessGroup, sec: Path, cfg: dict) -> None:
    """A station publishing with link config `cfg` is refused at connection."""
    bad = sec.parent / "bad.yaml"
    bad.write_text(yaml.safe_dump(cfg))
    pub = group.spawn("intruder", [sys.executable, NODE, "pub", str(bad), "station", "st7",
                                   "manual7"])
    assert group.wait(pub, 30) == 3
    assert "refused" in pub.stderr_tail()


def test_a_wrong_password_is_refused(lab):
    sec, group, _ = lab
    cfg = yaml.safe_load((sec / "station-st7.yaml").read_text())
    cfg["zenoh"]["transport/auth/usrpwd/password"] = "not-the-password"
    assert_refused(group, sec, cfg)


def test_secrets_are_private_and_every_process_has_a_config(lab):
    sec, _, _ = lab
    names = {p.name for p in sec.iterdir()}
    assert {"credentials.txt", "router-main.yaml", "mainframe-main.yaml", "agent-3.yaml",
            "agent-7.yaml", "emulator-7.yaml", "station-st7.yaml", "mocap-mocap.yaml",
            "recorder-rec.yaml", "runner-main.yaml", "tool-ops.yaml"} <= names
    for p in [*sec.iterdir(), *(sec / "tls").iterdir()]:
        assert p.stat().st_mode & 0o077 == 0 or p.suffix == ".pem", p  # certificates are public
    users = [line.split(":")[0] for line in (sec / "credentials.txt").read_text().splitlines()]
    assert len(users) == len(set(users)) == len(names) - 2  # not credentials.txt, not tls/


def test_every_link_is_mutual_tls_with_the_labs_ca(lab):
    sec, _, _ = lab
    router = yaml.safe_load((sec / "router-main.yaml").read_text())
    tls = {k.rsplit("/", 1)[1]: v for k, v in router["zenoh"].items() if "/tls/" in k}
    assert router["listen"][0].startswith("tls/") and tls["enable_mtls"] is True
    assert {"root_ca_certificate", "listen_certificate", "listen_private_key"} <= tls.keys()
    for p in sec.glob("*.yaml"):
        cfg = yaml.safe_load(p.read_text())
        assert all(e.startswith("tls/") for e in cfg["connect"] + cfg["listen"]), p
        assert cfg["zenoh"]["transport/link/tls/root_ca_certificate"] == tls[
            "root_ca_certificate"], p


@pytest.mark.parametrize("who", ["no certificate", "another lab's certificate"])
def test_a_process_without_the_labs_certificate_is_refused(lab, who):
    from lab.tls import LabCa

    sec, group, _ = lab
    cfg = yaml.safe_load((sec / "station-st7.yaml").read_text())
    tls = "transport/link/tls/"
    if who == "no certificate":
        del cfg["zenoh"][tls + "connect_certificate"], cfg["zenoh"][tls + "connect_private_key"]
    else:  # a CA of its own: right password, wrong trust
        stranger = LabCa(sec.parent / "stranger").issue("main", ["127.0.0.1"])
        cfg["zenoh"][tls + "connect_certificate"] = str(stranger.cert)
        cfg["zenoh"][tls + "connect_private_key"] = str(stranger.key)
    assert_refused(group, sec, cfg)
