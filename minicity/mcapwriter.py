"""An McapLog written by a process of its own: a simulated run's recorder off its core.

In sim every part of a run shares one Python thread, and encoding MCAP records (schemas,
chunks, message indexes, zstd) was an eighth of a 50-car city's time. `McapWriter` takes the
same calls as `McapLog`, batches them, and hands each batch over a pipe to a child process
that owns the `McapLog`: the run's thread only appends to a list. Nothing is lost on the way:
the child writes every batch it was sent; if the parent dies it reads the end of the pipe and
closes the file whole; a write that fails there (a full disk) comes back as an OSError on the
parent's next call, as it would from an `McapLog`.
"""

from __future__ import annotations

import multiprocessing
import pickle
import signal
from multiprocessing.connection import Connection
from pathlib import Path

from minicity.mcaplog import McapLog
from schemas.admin import LivelinessChange
from schemas.keys import Keys

BATCH = 2048  # messages per hand-over: one pipe write per ~0.2 s of a 50-car city


def _context() -> multiprocessing.context.BaseContext:
    """Fork, whatever threads this process has (a test's Zenoh sessions): the child only runs
    this module's Python on its own pipes and file, and a forkserver or a spawn would leave a
    helper process (the server, the resource tracker) running for the rest of the parent's
    life."""
    return multiprocessing.get_context("fork")


def _serve(conn: Connection, told: Connection, parents: tuple[Connection, ...], path: str,
           prefix: str, metadata: dict[str, str]) -> None:
    """The child: write each batch as it comes; close the file on the sentinel or at EOF.
    Ctrl-C is the parent's to handle (it then closes the log): the child would lose the file."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for end in parents:  # a forked copy of the parent's end would keep the pipe from ending
        end.close()
    log: McapLog | None = None
    try:
        log = McapLog(path, Keys(prefix), metadata=metadata)
        while True:
            try:
                data = conn.recv_bytes()
            except EOFError:
                break  # the parent is gone: keep what it sent
            if not data:
                break
            for key, payload, log_ns in pickle.loads(data):
                if key is None:
                    log.write_liveliness(payload, log_ns)
                else:
                    log.write(key, payload, log_ns)
        log.close()
        status: tuple[str, object] = ("ok", log.messages)
    except OSError as exc:
        if log is not None:
            log.abandon()
        status = ("error", f"{path}: {exc}")
    try:
        told.send_bytes(pickle.dumps(status))
    except OSError:
        pass  # the parent is gone: the file is closed all the same


class McapWriter:
    """`McapLog`'s writing calls, done in a child process; a context manager."""

    def __init__(self, path: str | Path, keys: Keys,
                 metadata: dict[str, str] | None = None, batch: int = BATCH) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.keys = keys
        self.messages = 0
        self._batch = batch
        self._pending: list[tuple[str | None, object, int]] = []
        self._keys: set[str] = set()
        ctx = _context()  # one-way pipes: the fast tier's tests open no sockets
        child_in, self._conn = ctx.Pipe(duplex=False)
        self._told, child_out = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_serve, name="mcap-writer", daemon=True,
                                 args=(child_in, child_out, (self._conn, self._told),
                                       str(self.path), keys.prefix, metadata or {}))
        self._proc.start()
        child_in.close()
        child_out.close()
        self._closed = False

    def __enter__(self) -> McapWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def channels(self) -> int:
        return len(self._keys)

    @property
    def size(self) -> int:
        """[bytes] the child has written to the file so far."""
        return self.path.stat().st_size if self.path.exists() else 0

    def write(self, key: str, payload: bytes, log_ns: int) -> None:
        self._add(key, key, payload, log_ns)

    def write_liveliness(self, change: LivelinessChange, log_ns: int) -> None:
        self._add(change.key, None, change, log_ns)

    def _add(self, key: str, tag: str | None, payload: object, log_ns: int) -> None:
        if self._closed:
            raise OSError(f"{self.path}: the log is closed")
        self._pending.append((tag, payload, log_ns))
        self._keys.add(key)
        self.messages += 1
        if len(self._pending) >= self._batch:
            self._hand_over()

    def _hand_over(self) -> None:
        if self._told.poll():  # the child only speaks when it is done: it failed
            self._fail()
        self._conn.send_bytes(pickle.dumps(self._pending, pickle.HIGHEST_PROTOCOL))
        self._pending = []

    def _fail(self) -> None:
        self._closed = True
        try:
            status, detail = pickle.loads(self._told.recv_bytes())
        except EOFError:
            status, detail = "died", None
        self._proc.join()
        raise OSError(detail if status == "error" else
                      f"{self.path}: the MCAP writer process stopped ({status})")

    def flush(self) -> None:
        """Hand what is pending to the child now."""
        if self._pending:
            self._hand_over()

    def close(self) -> None:
        """Everything pending to the child, then wait for it to finish the file."""
        if self._closed:
            return
        try:
            self.flush()
            self._conn.send_bytes(b"")
            status, detail = pickle.loads(self._told.recv_bytes())
        except (EOFError, BrokenPipeError) as exc:
            raise OSError(f"{self.path}: the MCAP writer process died") from exc
        finally:
            self._closed = True
            self._proc.join()
            self._conn.close()
            self._told.close()
        if status == "error":
            raise OSError(detail)

    def abandon(self) -> None:
        """Stop here: the child closes the file with what it was sent."""
        if self._closed:
            return
        self._closed = True
        self._conn.close()
        self._proc.join()
        self._told.close()
