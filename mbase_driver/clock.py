"""Time for the driver and the simulated board: the real clock, and virtual time in lock-step.

Everything in :mod:`mbase_driver` that waits or reads the time goes through a :class:`Clock`,
so that the same code runs against a robot in real time and against the simulated board in
virtual time, faster than real time and the same on every run::

    clock = VirtualClock()
    with clock, clock.participant():    # this thread's work holds time still (from the start:
        with SimulatedBoard(cfg, clock=clock) as board:   # else time runs on without it)
            with MBase.open(board.port, clock=clock) as base:
                ...                     # render, decide, base.set_velocity(...)
                clock.sleep(0.1)        # time moves on only while every participant waits

:class:`Clock` is real time (``time.monotonic``, ``time.sleep``, condition and event waits,
``select``). :class:`VirtualClock` is a discrete-event clock. Threads that take part register
(:meth:`VirtualClock.participant`); time stands still while any of them works and jumps, when
all of them wait, to the earliest moment one of them waits for. Two more things hold it still:

* bytes in flight: a writer counts what it put on a line (:meth:`Clock.sent`) and the reader
  what it has taken off and handled (:meth:`Clock.received`); while the two differ, something
  is yet to happen at the present moment (a port opened afresh, which flushes its input,
  writes its line off: :meth:`Clock.discard`);
* a wake-up not yet taken: :meth:`Clock.notify` marks the waiters of a condition as busy until
  they wait again, so a thread woken by another is never overtaken by time.

So every reaction to a byte or a notification happens at the virtual moment that caused it,
whatever the threads' real scheduling, and a run repeats exactly. When bytes are lost on the
line (a simulated disconnect closes a pty holding unread bytes), the count can never balance:
after ``stall_s`` of real time with every participant waiting, the clock writes the difference
off and counts a stall (:attr:`VirtualClock.stalls`); only such runs may differ.
"""

import contextlib
import math
import os
import select
import threading
import time
from collections.abc import Callable, Hashable, Iterator
from dataclasses import dataclass, field

__all__ = ["EPS_S", "Clock", "VirtualClock"]

_POLL_S = 0.05  # real seconds a virtual wait blocks before it looks again (a safety net)
_GRID_PER_S = 1_000_000  # virtual time moves in whole microseconds
EPS_S = 1e-6 / 2  # compare times on the clock with this much slack (half a grid step)


class Clock:
    """Real time: :func:`time.monotonic` and real waits. The base of :class:`VirtualClock`."""

    virtual = False

    def now(self) -> float:
        """Seconds on this clock (monotonic; only differences mean anything)."""
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        """Wait ``seconds``."""
        time.sleep(max(0.0, seconds))

    def wait(self, cond: threading.Condition, timeout_s: float) -> None:
        """``cond.wait(timeout_s)``; the caller holds ``cond``'s lock. Wakes may be spurious."""
        cond.wait(max(0.0, timeout_s))

    def notify(self, cond: threading.Condition) -> None:
        """``cond.notify_all()``; the caller holds ``cond``'s lock."""
        cond.notify_all()

    def wait_event(self, event: threading.Event, timeout_s: float) -> bool:
        """``event.wait(timeout_s)``: whether the event is set."""
        return event.wait(max(0.0, timeout_s))

    def wait_readable(self, fds: list[int], timeout_s: float) -> list[int]:
        """The file descriptors of ``fds`` readable within ``timeout_s``.

        Raises:
            OSError, ValueError: as :func:`select.select` for a closed descriptor.
        """
        ready, _, _ = select.select(fds, [], [], max(0.0, timeout_s))
        return ready

    def sent(self, n_bytes: int, line: Hashable) -> None:
        """``n_bytes`` were put on ``line`` (nothing to do in real time)."""

    def received(self, n_bytes: int, line: Hashable) -> None:
        """``n_bytes`` were taken off ``line`` and handled (nothing to do in real time)."""

    def discard(self, line: Hashable) -> None:
        """Whatever was on ``line`` is gone (a port opened afresh flushes its input)."""

    @contextlib.contextmanager
    def participant(self) -> Iterator[None]:
        """The calling thread takes part in virtual time (nothing to do in real time)."""
        yield

    def settle(self) -> None:
        """Let everything due at this moment happen first (nothing to do in real time)."""


class _WakePipe:
    """A pipe that wakes a thread waiting in ``select``: written by the clock's thread, read by
    the waiter, closed by the waiter when it leaves the clock. Writes and the close are under
    one lock, so that a late wake-up never writes to a descriptor number closed and then
    reused for another file."""

    def __init__(self) -> None:
        self.read_fd, self._write_fd = os.pipe()
        os.set_blocking(self.read_fd, False)
        os.set_blocking(self._write_fd, False)
        self._lock = threading.Lock()
        self._closed = False

    def wake(self) -> None:
        with self._lock:
            if not self._closed:
                with contextlib.suppress(OSError):  # full: a wake-up is pending anyway
                    os.write(self._write_fd, b"!")

    def drain(self) -> None:
        with contextlib.suppress(OSError):
            os.read(self.read_fd, 4096)

    def close(self) -> None:
        with self._lock:
            if not self._closed:
                self._closed = True
                os.close(self.read_fd)
                os.close(self._write_fd)


@dataclass
class _Waiter:
    deadline: float
    wake: Callable[[], None] | None = None
    ready: Callable[[], bool] | None = None
    cond: threading.Condition | None = None
    kicked: bool = False


@dataclass
class _Parts:
    """Who takes part, who waits, and for what (guarded by the clock's lock)."""

    members: dict[int, int] = field(default_factory=dict)  # thread id -> nesting depth
    waiting: dict[int, _Waiter] = field(default_factory=dict)


class VirtualClock(Clock):
    """Virtual time in lock-step with the threads that take part (see the module docstring).

    Args:
        start_s: the time at the start.
        stall_s: real seconds with every participant waiting but bytes unaccounted for after
            which the clock writes them off and moves on.

    A context manager: entering starts the clock's thread (``mailbot-clock``), leaving stops
    it and releases every waiter (waits then return at once).
    """

    virtual = True

    def __init__(self, start_s: float = 0.0, stall_s: float = 0.25) -> None:
        self._t = round(float(start_s) * _GRID_PER_S) / _GRID_PER_S
        self._stall_s = stall_s
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._parts = _Parts()
        self._in_flight: dict[Hashable, int] = {}
        self._closed = False
        self._thread: threading.Thread | None = None
        self._pipes: dict[int, _WakePipe] = {}  # thread id -> its wake-up pipe for select
        self.stalls = 0
        self.steps = 0

    # --- life cycle ----------------------------------------------------------------------

    def start(self) -> "VirtualClock":
        with self._lock:
            if self._thread is None:
                self._closed = False
                self._thread = threading.Thread(target=self._run, name="mailbot-clock", daemon=True)
                self._thread.start()
        return self

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the clock's thread; every wait returns at once from now on (idempotent)."""
        with self._lock:
            self._closed = True
            wakes = [w.wake for w in self._parts.waiting.values() if w.wake is not None]
            self._changed.notify_all()
            thread, self._thread = self._thread, None
        for wake in wakes:
            wake()
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)

    def __enter__(self) -> "VirtualClock":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextlib.contextmanager
    def participant(self) -> Iterator[None]:
        """The calling thread takes part: while it works (between waits), time stands still.
        When it leaves (the outermost ``participant``), its wake-up pipe, if
        :meth:`wait_readable` made one, is closed: threads come and go with every trial."""
        me = threading.get_ident()
        with self._lock:
            self._parts.members[me] = self._parts.members.get(me, 0) + 1
            self._changed.notify_all()
        try:
            yield
        finally:
            with self._lock:
                depth = self._parts.members.pop(me) - 1
                pipe = None
                if depth:
                    self._parts.members[me] = depth
                else:
                    pipe = self._pipes.pop(me, None)
                self._changed.notify_all()
            if pipe is not None:
                pipe.close()

    def settle(self) -> None:
        """Wait (in real time) until every other participant waits for a later moment and no
        bytes are in flight: whatever was due at this moment (a report sent, a command
        received) has happened, so the caller acts on the same state on every run."""
        me = threading.get_ident()
        unbalanced_since: float | None = None
        with self._lock:
            while not self._closed:
                busy = any(
                    m != me and self._busy(self._parts.waiting.get(m)) for m in self._parts.members
                )
                if not busy:
                    if not any(self._in_flight.values()):
                        return
                    # bytes that nobody will take off the line (lost with a closed pty):
                    # written off after stall_s, as the clock's thread does
                    real = time.monotonic()
                    unbalanced_since = unbalanced_since or real
                    if real - unbalanced_since >= self._stall_s:
                        self.stalls += 1
                        self._in_flight.clear()
                        return
                else:
                    unbalanced_since = None
                self._changed.wait(0.002)

    def _busy(self, w: "_Waiter | None") -> bool:
        return w is None or w.kicked or w.deadline <= self._t or bool(w.ready and w.ready())

    # --- reading the time and waiting ------------------------------------------------------

    def now(self) -> float:
        return self._t

    def sent(self, n_bytes: int, line: Hashable) -> None:
        if n_bytes:
            with self._lock:
                self._in_flight[line] = self._in_flight.get(line, 0) + n_bytes
                self._changed.notify_all()

    def received(self, n_bytes: int, line: Hashable) -> None:
        if n_bytes:
            with self._lock:
                self._in_flight[line] = self._in_flight.get(line, 0) - n_bytes
                self._changed.notify_all()

    def discard(self, line: Hashable) -> None:
        with self._lock:
            self._in_flight.pop(line, None)
            self._changed.notify_all()

    @property
    def in_flight(self) -> dict:
        """Bytes on each line not yet taken off and handled."""
        with self._lock:
            return {k: v for k, v in self._in_flight.items() if v}

    @contextlib.contextmanager
    def _waiting(self, waiter: _Waiter) -> Iterator[None]:
        me = threading.get_ident()
        with self._lock:
            self._parts.waiting[me] = waiter
            self._changed.notify_all()
        try:
            yield
        finally:
            with self._lock:
                self._parts.waiting.pop(me, None)
                self._changed.notify_all()

    def _deadline(self, seconds: float) -> float:
        """Now plus ``seconds``, up to the next whole microsecond: every moment of virtual
        time is on that grid, so a deadline asked for as ``D - now`` is D itself, whenever it
        is asked (float sums would differ in the last bit, and with them the run)."""
        return math.ceil((self._t + max(0.0, seconds)) * _GRID_PER_S - 1e-3) / _GRID_PER_S

    def _due(self, deadline: float) -> bool:
        return self._closed or self._t >= deadline

    def sleep(self, seconds: float) -> None:
        with self._lock:
            deadline = self._deadline(seconds)
            me = threading.get_ident()
            self._parts.waiting[me] = _Waiter(deadline, self._wake_sleepers)
            self._changed.notify_all()
            try:
                while not self._due(deadline):
                    self._changed.wait(_POLL_S)
            finally:
                self._parts.waiting.pop(me, None)
                self._changed.notify_all()

    def _wake_sleepers(self) -> None:
        with self._lock:
            self._changed.notify_all()

    def wait(self, cond: threading.Condition, timeout_s: float) -> None:
        deadline = self._deadline(timeout_s)
        if self._due(deadline):
            return

        def wake() -> None:
            with cond:
                cond.notify_all()

        with self._waiting(_Waiter(deadline, wake, cond=cond)):
            cond.wait(_POLL_S)

    def notify(self, cond: threading.Condition) -> None:
        with self._lock:
            for w in self._parts.waiting.values():
                if w.cond is cond:
                    w.kicked = True
            self._changed.notify_all()
        cond.notify_all()

    def wait_event(self, event: threading.Event, timeout_s: float) -> bool:
        deadline = self._deadline(timeout_s)
        with self._waiting(_Waiter(deadline, ready=event.is_set)):
            while not event.is_set() and not self._due(deadline):
                event.wait(0.002)
        return event.is_set()

    def wait_readable(self, fds: list[int], timeout_s: float) -> list[int]:
        """As :meth:`Clock.wait_readable`, in virtual time. A participant keeps one wake-up
        pipe until it leaves the clock; any other thread gets one for this call only."""
        deadline = self._deadline(timeout_s)
        ready, _, _ = select.select(fds, [], [], 0)
        if ready:
            return ready
        me = threading.get_ident()
        with self._lock:
            member = me in self._parts.members
            pipe = self._pipes.get(me) if member else None
            if pipe is None:
                pipe = _WakePipe()
                if member:
                    self._pipes[me] = pipe
        try:
            with self._waiting(_Waiter(deadline, pipe.wake)):
                while True:
                    ready, _, _ = select.select([*fds, pipe.read_fd], [], [], _POLL_S)
                    if pipe.read_fd in ready:
                        pipe.drain()
                        ready.remove(pipe.read_fd)
                    if ready or self._due(deadline):
                        return ready
        finally:
            if not member:
                pipe.close()

    # --- the clock's thread ----------------------------------------------------------------

    def _idle(self) -> tuple[bool, float]:
        """(whether every participant waits and nothing is pending, the earliest deadline);
        called with the lock held."""
        earliest = math.inf
        for member in self._parts.members:
            w = self._parts.waiting.get(member)
            if self._busy(w):
                return False, earliest
            earliest = min(earliest, w.deadline)
        return True, earliest

    def _run(self) -> None:
        unbalanced_since: float | None = None
        while True:
            with self._lock:
                if self._closed:
                    return
                idle, earliest = self._idle()
                if idle and any(self._in_flight.values()):
                    real = time.monotonic()
                    if unbalanced_since is None:
                        unbalanced_since = real
                    if real - unbalanced_since < self._stall_s:
                        self._changed.wait(0.002)
                        continue
                    self.stalls += 1
                    self._in_flight.clear()
                unbalanced_since = None
                if not idle or not self._parts.members or earliest == math.inf:
                    self._changed.wait(0.002 if self._parts.members else _POLL_S)
                    continue
                self._t = earliest
                self.steps += 1
                wakes = [
                    w.wake
                    for w in self._parts.waiting.values()
                    if w.deadline <= self._t and w.wake is not None
                ]
                self._changed.notify_all()
            for wake in wakes:
                wake()
