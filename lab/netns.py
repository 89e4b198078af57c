"""A lab of hosts on this machine: one network namespace per host, all on one private bridge.

Each host namespace has only `lo` and `eth0` (its address from the plan, one /24), the far
end of each veth pair sits on a bridge inside a namespace of its own, so the hosts reach each
other and nothing else: no namespace has a route off the machine, and the machine's own
namespace is left untouched. Root only (`ip netns`). Names carry this process's pid, so two
labs can run at once, and a lab whose owner died is removed the next time one is made.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import re
import shutil
import subprocess
from collections.abc import Sequence

from minicity.errors import InputError, MinicityError

log = logging.getLogger("lab.netns")
_OURS = re.compile(r"^mc(?P<pid>\d+)-")


class NetnsError(MinicityError):
    """An `ip` command failed while making or removing the lab."""


def ip(*args: str) -> str:
    """Run `ip ARGS…`; NetnsError with its message if it fails."""
    exe = shutil.which("ip") or "/usr/sbin/ip"
    r = subprocess.run([exe, *args], capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise NetnsError(f"ip {' '.join(args)}: {r.stderr.strip()}")
    return r.stdout


def namespaces() -> list[str]:
    return [line.split()[0] for line in ip("netns", "list").splitlines() if line.strip()]


def check_usable(addresses: Sequence[str], source: str) -> None:
    """Refuse early, with one line, what cannot work: not root, no `ip`, addresses that are
    not on one /24."""
    if os.geteuid() != 0:
        raise InputError(source, "--local-netns", "needs root (ip netns)")
    if not (shutil.which("ip") or os.path.exists("/usr/sbin/ip")):
        raise InputError(source, "--local-netns", "no `ip` command (iproute2)")
    nets = {ipaddress.IPv4Interface(f"{a}/24").network for a in addresses}
    if len(nets) != 1:
        raise InputError(source, "hosts", "--local-netns puts every host on one /24: "
                         f"the addresses span {', '.join(sorted(map(str, nets)))}")


class NetnsLab:
    """Context manager: the namespaces exist inside, and are gone after (also on error)."""

    def __init__(self, hosts: dict[str, str]) -> None:
        self.tag = f"mc{os.getpid()}"
        self.hosts = hosts  # host name → address
        self.lan = f"{self.tag}-lan"
        self.made: list[str] = []

    def ns(self, host: str) -> str:
        return f"{self.tag}-{host}"

    def launch(self, host: str) -> tuple[str, ...]:
        """The argv prefix that runs a command on `host`."""
        return (shutil.which("ip") or "/usr/sbin/ip", "netns", "exec", self.ns(host))

    def __enter__(self) -> NetnsLab:
        remove_orphans()
        try:
            self._add(self.lan)
            ip("-n", self.lan, "link", "add", "br0", "type", "bridge")
            ip("-n", self.lan, "link", "set", "br0", "up")
            for i, (host, address) in enumerate(self.hosts.items()):
                ns = self.ns(host)
                self._add(ns)
                ip("-n", self.lan, "link", "add", f"p{i}", "type", "veth", "peer", "name",
                   "eth0", "netns", ns)
                ip("-n", self.lan, "link", "set", f"p{i}", "master", "br0", "up")
                ip("-n", ns, "addr", "add", f"{address}/24", "dev", "eth0")
                ip("-n", ns, "link", "set", "eth0", "up")
                ip("-n", ns, "link", "set", "lo", "up")
        except BaseException:
            self.__exit__()
            raise
        log.info("netns lab %s: %s", self.tag,
                 ", ".join(f"{h}={a}" for h, a in self.hosts.items()))
        return self

    def _add(self, ns: str) -> None:
        ip("netns", "add", ns)
        self.made.append(ns)

    def __exit__(self, *exc: object) -> None:
        for ns in reversed(self.made):  # deleting a namespace deletes its veth ends
            try:
                ip("netns", "del", ns)
            except NetnsError as err:
                log.warning("%s", err)
        self.made.clear()


def remove_orphans() -> None:
    """Delete the namespaces of labs whose process is gone (it was killed with -9)."""
    for ns in namespaces():
        m = _OURS.match(ns)
        if m and not os.path.exists(f"/proc/{m.group('pid')}"):
            log.warning("removing %s, left by a lab whose process is gone", ns)
            try:
                ip("netns", "del", ns)
            except NetnsError as err:
                log.warning("%s", err)
