"""Shared fixtures: a private Zenoh network per test, and a guard against leaked processes."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest
from hypothesis import settings

from helpers import HYPOTHESIS_PROFILE
from lab.localnet import LocalNet

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(HYPOTHESIS_PROFILE)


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
