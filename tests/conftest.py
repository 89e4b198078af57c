"""Shared fixtures: a private Zenoh network per test, and a guard against leaked processes."""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import psutil
import pytest

from helpers import free_port, wait_port, wait_until
from minicity.config import LinkConfig, tool_config
from minicity.link import Link
from minicity.supervisor import Child, ProcessGroup, minicity_argv


@dataclass
class LinkEnv:
    """A router on its own loopback port and a unique prefix: tests never hear each other."""

    config: LinkConfig
    endpoint: str
    prefix: str
    group: ProcessGroup
    logs: Path

    def spawn(self, name: str, *args: str, expected_exit: bool = True) -> Child:
        return self.group.spawn(name, minicity_argv(*args), expected_exit=expected_exit)


@pytest.fixture
def link_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[LinkEnv]:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    prefix = f"t{uuid.uuid4().hex[:10]}"
    env = {
        "MINICITY_MODE": "peer",
        "MINICITY_CONNECT": endpoint,
        "MINICITY_LISTEN": "tcp/127.0.0.1:0",
        "MINICITY_PREFIX": prefix,
    }
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    logs = tmp_path / "logs"
    with ProcessGroup(logs) as group:
        router = group.spawn("router", minicity_argv("router", "--listen", endpoint))
        wait_port(port)
        config = LinkConfig(connect=[endpoint], prefix=prefix)
        with Link(tool_config(), "test", "fixture", follow_faults=False) as link:
            assert wait_until(lambda: ("router", f"router{router.pid}") in link.alive(), 10)
        yield LinkEnv(config, endpoint, prefix, group, logs)


@pytest.fixture(autouse=True)
def no_leaked_processes() -> Iterator[None]:
    """Fail a test that leaves a child process running (and kill what it left)."""
    yield
    me = psutil.Process(os.getpid())
    deadline = time.monotonic() + 3.0
    while (children := me.children(recursive=True)) and time.monotonic() < deadline:
        time.sleep(0.05)
    if children:
        names = [" ".join(c.cmdline()[:4]) for c in children if c.is_running()]
        for c in children:
            try:
                c.kill()
            except psutil.NoSuchProcess:
                pass
        pytest.fail(f"test leaked processes: {names}")
