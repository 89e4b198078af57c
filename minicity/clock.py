"""The clock every shell is handed: the time now, and calls at a time, after a delay or every
period. In `hil` it is the wall clock, with one thread that makes the calls; in `sim` it is a
virtual clock that one event queue advances, so a whole run is stepped in one thread, as fast
as the work allows and the same every time.

A shell never reads the time or sleeps by itself: with the clock handed in, the same code runs
in both modes (cpm_lib's `Timer` with simulated time is the model). Calls of one clock never
overlap: each runs to its end before the next.

A `Node` is one process's share of a virtual clock: its calls can be paused and resumed
(SIGSTOP/SIGCONT: what fell due meanwhile runs on resume, once per periodic call) or killed
(`kill -9`: they never run again).
"""

from __future__ import annotations

import heapq
import itertools
import logging
import queue
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable
from typing import Any

log = logging.getLogger("minicity.clock")
NS = 1_000_000_000


class Node:
    """What a process fault acts on: every call and delivery of one process."""

    __slots__ = ("name", "paused", "dead", "_parked", "_clock")

    def __init__(self, name: str, clock: VirtualClock) -> None:
        self.name = name
        self.paused = False
        self.dead = False
        self._parked: list[Timer] = []
        self._clock = clock

    def pause(self) -> None:
        self.paused = True

    def resume(self) -> None:
        """What fell due while paused runs now, in the order it fell due."""
        self.paused = False
        parked, self._parked = self._parked, []
        for timer in parked:
            if not timer.cancelled:
                self._clock._push(timer, self._clock.now_ns())

    def kill(self) -> None:
        self.dead = True
        self._parked.clear()


class Timer:
    """A call the clock will make; `cancel` stops it (a periodic one stops repeating)."""

    __slots__ = ("when_ns", "fn", "args", "period_ns", "cancelled", "node")

    def __init__(self, when_ns: int, fn: Callable[..., Any], args: tuple[Any, ...],
                 period_ns: int = 0, node: Node | None = None) -> None:
        self.when_ns = when_ns
        self.fn = fn
        self.args = args
        self.period_ns = period_ns
        self.cancelled = False
        self.node = node

    def cancel(self) -> None:
        self.cancelled = True

    def next_after(self, now_ns: int) -> int:
        """A periodic call's next time: on its schedule, skipping the ticks already missed."""
        missed = max(0, (now_ns - self.when_ns) // self.period_ns)
        return self.when_ns + (missed + 1) * self.period_ns


class Clock(ABC):
    """Unix time in ns (real or virtual), and calls at given times."""

    node: Node | None = None  # the process its calls belong to (a virtual clock's)
    closed = False

    @abstractmethod
    def now_ns(self) -> int: ...

    @abstractmethod
    def _schedule(self, timer: Timer) -> Timer: ...

    def call_at(self, when_ns: int, fn: Callable[..., Any], *args: Any) -> Timer:
        return self._schedule(Timer(when_ns, fn, args, 0, self.node))

    def call_after(self, delay_s: float, fn: Callable[..., Any], *args: Any) -> Timer:
        return self.call_at(self.now_ns() + round(delay_s * NS), fn, *args)

    def every(self, period_ns: int, fn: Callable[..., Any], *args: Any,
              first_ns: int | None = None) -> Timer:
        """`fn(*args)` at `first_ns` (default: one period from now), then once a period; a call
        that comes late does not bring the next ones forward, and ticks missed are skipped."""
        if period_ns <= 0:
            raise ValueError(f"period must be > 0 ns, got {period_ns}")
        first = self.now_ns() + period_ns if first_ns is None else first_ns
        return self._schedule(Timer(first, fn, args, period_ns, self.node))

    def lane(self, name: str) -> Lane:
        """Calls made one at a time in the order submitted, apart from this clock's own: in
        `hil` a thread of its own (the mainframe's thread per CAV), in `sim` the node's calls."""
        return _SoonLane(self)

    def close(self) -> None:
        """Make no more calls (a virtual clock: its owner stops running it)."""
        self.closed = True


class Lane:
    """Where a shell's calls run one after another (see `Clock.lane`)."""

    def submit(self, fn: Callable[..., Any], *args: Any) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Make no more calls; safe to call twice."""


class _SoonLane(Lane):
    """On a virtual clock: a call now, after those already due."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._open = True

    def submit(self, fn: Callable[..., Any], *args: Any) -> None:
        if self._open:
            self._clock.call_at(self._clock.now_ns(), fn, *args)

    def close(self) -> None:
        self._open = False


class _ThreadLane(Lane):
    """On the wall clock: one thread, a queue in front of it."""

    def __init__(self, name: str) -> None:
        self._queue: queue.SimpleQueue[tuple[Callable[..., Any], tuple[Any, ...]] | None] = \
            queue.SimpleQueue()
        self._open = True
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, fn: Callable[..., Any], *args: Any) -> None:
        if self._open:
            self._queue.put((fn, args))

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            _call(Timer(0, item[0], item[1]))

    def close(self) -> None:
        if self._open:
            self._open = False
            self._queue.put(None)
            if self._thread is not threading.current_thread():
                self._thread.join(timeout=2.0)


class WallClock(Clock):
    """The wall clock; one thread makes the calls, started by the first one."""

    def __init__(self, name: str = "minicity-clock") -> None:
        self._name = name
        self._heap: list[tuple[int, int, Timer]] = []
        self._order = itertools.count()
        self._cv = threading.Condition()
        self._thread: threading.Thread | None = None

    def now_ns(self) -> int:
        return time.time_ns()

    def _schedule(self, timer: Timer) -> Timer:
        with self._cv:
            if self.closed:
                timer.cancelled = True
                return timer
            order = next(self._order)
            heapq.heappush(self._heap, (timer.when_ns, order, timer))
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
                self._thread.start()
            elif self._heap[0][1] == order:  # a new earliest call: wake the thread to re-arm
                self._cv.notify()
        return timer

    def lane(self, name: str) -> Lane:
        return _ThreadLane(name)

    def pending(self) -> int:
        with self._cv:
            return sum(1 for _, _, t in self._heap if not t.cancelled)

    def close(self) -> None:
        """Stop the thread; calls not yet made are dropped."""
        with self._cv:
            self.closed = True
            self._heap.clear()
            self._cv.notify()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self.closed and (
                        not self._heap or self._heap[0][0] > time.time_ns()):
                    timeout = (self._heap[0][0] - time.time_ns()) / NS if self._heap else None
                    self._cv.wait(timeout)
                if self.closed:
                    return
                _, _, timer = heapq.heappop(self._heap)
            if timer.cancelled:
                continue
            _call(timer)
            if timer.period_ns and not timer.cancelled:
                timer.when_ns = timer.next_after(time.time_ns())
                self._schedule(timer)


class VirtualClock(Clock):
    """Virtual Unix time, advanced by `run_until` from one call to the next. Calls due at the
    same time run in the order they were made: deterministic, run after run."""

    def __init__(self, start_ns: int) -> None:
        self._now = start_ns
        self._heap: list[tuple[int, int, Timer]] = []
        self._soon: deque[Timer] = deque()
        self._order = itertools.count()
        self.calls = 0  # calls made so far: what a simulated second costs is counted in these

    def now_ns(self) -> int:
        return self._now

    def node_clock(self, name: str) -> NodeClock:
        """A clock for one process: its calls pause, resume and die with its `node`."""
        return NodeClock(self, Node(name, self))

    def _schedule(self, timer: Timer) -> Timer:
        self._push(timer, timer.when_ns)
        return timer

    def call_soon(self, node: Node | None, fn: Callable[..., Any], *args: Any) -> None:
        """`fn(*args)` now, after the calls already due now, as one of `node`'s."""
        self._soon.append(Timer(self._now, fn, args, 0, node))

    def _push(self, timer: Timer, when_ns: int) -> None:
        if when_ns <= self._now:  # due now, made now: after every call made before
            timer.when_ns = self._now
            self._soon.append(timer)
        else:
            timer.when_ns = when_ns
            heapq.heappush(self._heap, (when_ns, next(self._order), timer))

    def run_until(self, end_ns: int, stop: Callable[[], bool] | None = None) -> None:
        """Make every call due up to `end_ns` (also those they schedule on the way), then stand
        at `end_ns`; with `stop`, end early, at the first instant after whose calls it is true
        (asked before the clock moves on, not after every call: it was 2 % of a city run).

        The calls due at one time run in the order they were made: those made earlier (in the
        heap) first, then those made at that time (`_soon`, a queue: most calls of a run are
        deliveries made for now, and a queue costs less than the heap)."""
        heap, soon = self._heap, self._soon
        pop, popleft = heapq.heappop, soon.popleft
        calls = 0
        while True:
            if heap and heap[0][0] <= self._now:
                timer = pop(heap)[2]
            elif soon:
                timer = popleft()
            elif heap and heap[0][0] <= end_ns:
                if stop is not None and stop():
                    self.calls += calls
                    return
                when, _, timer = pop(heap)
                self._now = when
            else:
                break
            if timer.cancelled:
                continue
            node = timer.node
            if node is not None:
                if node.dead:
                    continue
                if node.paused:
                    node._parked.append(timer)
                    continue
            _call(timer)
            calls += 1
            if timer.period_ns and not timer.cancelled:
                self._push(timer, timer.next_after(self._now))
        self.calls += calls
        if stop is None or not stop():
            self._now = max(self._now, end_ns)


class NodeClock(Clock):
    """One process's view of a virtual clock (see `Node`)."""

    def __init__(self, clock: VirtualClock, node: Node) -> None:
        self.clock = clock
        self.node = node

    def now_ns(self) -> int:
        return self.clock._now

    def _schedule(self, timer: Timer) -> Timer:
        return self.clock._schedule(timer)


def _call(timer: Timer) -> None:
    try:
        timer.fn(*timer.args)
    except Exception:
        log.exception("call of %r failed", timer.fn)
