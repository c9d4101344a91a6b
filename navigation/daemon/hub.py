"""What the daemon shows and what it is asked, between its threads and the web side.

The daemon's threads write what they know (the supervisor its status and the current trip, the
control loop the mission's state and pose at each tick: an assignment under a lock, never a
wait) and publish events (job changes, transitions, reads); the web side reads snapshots,
subscribes to the events, and presses the buttons (the latched emergency stop, resume). Every
subscriber has its own bounded queue: a slow one loses its oldest events, it never holds up
the publisher.

    hub = Hub()
    hub.on_stop(lambda: base.stop())        # what STOP does now (the daemon sets it)
    events = hub.subscribe()                # a queue.Queue of (kind, data)
    hub.press_stop("the page")              # latched until resume()
"""

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

__all__ = ["Hub"]

log = logging.getLogger(__name__)

_SUBSCRIBER_EVENTS = 256  # events a subscriber may fall behind by before losing the oldest


class Hub:
    """The daemon's shared state and event bus (see the module's text). Thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._state = "starting"
        self._status = "starting"
        self._mission: str | None = None
        self._estimate: tuple[float, float, float] | None = None
        self._trip: dict | None = None
        self._estop = threading.Event()
        self._estop_why = ""
        self._stop_actions: list[Callable[[], None]] = []
        self._live: Callable[[], dict] = dict
        # each subscriber's queue, and what wakes it (or None)
        self._subscribers: list[tuple[queue.Queue, Callable[[], None] | None]] = []
        self._seen: dict = {}

    # --- the daemon's side -----------------------------------------------------------------

    def set_status(self, state: str, status: str) -> None:
        """The daemon's state word (idle, trip, waiting, needs_homing, estop, stopped) and
        its status line."""
        with self._lock:
            self._state, self._status = state, status
        self.publish("robot", self.snapshot())

    def set_trip(self, trip: dict | None) -> None:
        """The trip under way (recipients, folder), or None."""
        with self._lock:
            self._trip = trip
            if trip is None:
                self._mission = None

    def tick(self, mission_state: str, estimate: tuple[float, float, float]) -> None:
        """The control loop's tick: the mission's state and pose estimate (never waits)."""
        with self._lock:
            self._mission, self._estimate = mission_state, estimate

    def set_seen(self, **seen: Any) -> None:
        """What perception last found in a frame (``segments``, ``plate`` corners), for the
        camera picture; kept as given (the control loop's objects, never copied there)."""
        with self._lock:
            self._seen = {**self._seen, **seen}

    def seen(self) -> dict:
        with self._lock:
            return dict(self._seen)

    def set_live(self, live: Callable[[], dict]) -> None:
        """What the snapshot asks for each time: battery, link, camera (the daemon's parts)."""
        self._live = live

    def on_stop(self, action: Callable[[], None]) -> Callable[[], None]:
        """Run ``action`` when STOP is pressed (the base's stop, the trip's emergency stop);
        returns the function that removes it."""
        with self._lock:
            self._stop_actions.append(action)

        def remove() -> None:
            with self._lock:
                if action in self._stop_actions:
                    self._stop_actions.remove(action)

        return remove

    # --- the web side ----------------------------------------------------------------------

    @property
    def estop(self) -> bool:
        """The emergency stop is latched (no trip starts until :meth:`resume`)."""
        return self._estop.is_set()

    @property
    def estop_why(self) -> str:
        return self._estop_why

    def press_stop(self, who: str) -> None:
        """The emergency stop: latched, and every stop action run now, in the caller's thread
        (STOP on the wire without waiting for a tick)."""
        self._estop_why = f"emergency stop pressed by {who} at {time.strftime('%H:%M:%S')}"
        self._estop.set()
        with self._lock:
            actions = list(self._stop_actions)
        for action in actions:
            try:
                action()
            except Exception:  # the others still run
                log.exception("a stop action failed")
        log.warning("%s", self._estop_why)
        self.publish("robot", self.snapshot())

    def resume(self, who: str) -> None:
        """Release the latched emergency stop."""
        self._estop.clear()
        log.warning("emergency stop released by %s", who)
        self.publish("robot", self.snapshot())

    def snapshot(self) -> dict[str, Any]:
        """The robot as the API shows it."""
        with self._lock:
            est = self._estimate
            out = {
                "state": "estop" if self._estop.is_set() else self._state,
                "status": self._status,
                "mission_state": self._mission,
                "estimate": None
                if est is None
                else {
                    "x_m": round(est[0], 3),
                    "y_m": round(est[1], 3),
                    "yaw_deg": round(est[2], 2),
                },
                "trip": self._trip,
                "estop": self._estop.is_set(),
            }
        try:
            out.update(self._live())
        except Exception:  # a part being closed: the rest of the snapshot stands
            log.debug("the live part of the snapshot failed", exc_info=True)
        return out

    def subscribe(self, wake: Callable[[], None] | None = None) -> queue.Queue:
        """A new queue of (kind, data) events; ``wake`` is called (in the publisher's thread)
        after each event is put, to wake whoever waits on it (an event loop's
        ``call_soon_threadsafe``)."""
        events: queue.Queue = queue.Queue(_SUBSCRIBER_EVENTS)
        with self._lock:
            self._subscribers.append((events, wake))
        return events

    def unsubscribe(self, events: queue.Queue) -> None:
        with self._lock:
            self._subscribers = [s for s in self._subscribers if s[0] is not events]

    def publish(self, kind: str, data: Any) -> None:
        """An event to every subscriber, never blocking: a full queue loses its oldest."""
        with self._lock:
            subscribers = list(self._subscribers)
        for events, wake in subscribers:
            while True:
                try:
                    events.put_nowait((kind, data))
                    break
                except queue.Full:
                    with contextlib.suppress(queue.Empty):
                        events.get_nowait()
            if wake is not None:
                try:
                    wake()
                except RuntimeError:  # its event loop closed: the stream is going away
                    log.debug("a subscriber's wake failed", exc_info=True)
