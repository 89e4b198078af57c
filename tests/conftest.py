"""Shared fixtures: a private Zenoh network per test, and a guard against leaked processes."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest
import zenoh
from hypothesis import settings

from helpers import HYPOTHESIS_PROFILE
from lab.localnet import LocalNet

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(HYPOTHESIS_PROFILE)

# A shell without job control starts its background jobs with Ctrl-C ignored (`make test &`,
# `nohup`), and every child inherits that: the tests that interrupt a process (can.logger,
# the runner) would wait for an interrupt nobody hears. Tests run with Ctrl-C as a user's is.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def link_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[LocalNet]:
    """A router on its own loopback port and a unique prefix: tests never hear each other."""
    with LocalNet(tmp_path / "logs") as net:
        for k, v in net.env.items():  # links opened by the test itself join it too
            monkeypatch.setenv(k, v)
        yield net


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


@pytest.fixture(autouse=True)
def tiers(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """The fast tier runs in this process alone: a test not marked `hil` that opens a Zenoh
    session, starts a process or opens a socket fails, naming the marker it needs."""
    if request.node.get_closest_marker("hil") is not None:
        return

    def refuse(what: str) -> object:
        def refused(*_args: object, **_kwargs: object) -> None:
            pytest.fail(f"{what} in a fast-tier test: mark it @pytest.mark.hil", pytrace=False)
        return refused

    monkeypatch.setattr(zenoh, "open", refuse("a Zenoh session"))
    monkeypatch.setattr(subprocess, "Popen", refuse("a child process"))
    monkeypatch.setattr(socket.socket, "__init__", refuse("a socket"))
