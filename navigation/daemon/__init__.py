"""The onboard daemon (``mailbot serve``) and what it is made of.

* :mod:`.queue`: the delivery queue in SQLite (deliveries, their append-only events, the
  robot's status and whether it must be homed);
* :mod:`.service`: :func:`serve`, the supervisor: trips from the queue, handovers committed,
  crash recovery, shutdown with STOP;
* :mod:`.sources`: camera sources (V4L2, video files, folders, URLs, the simulator's
  renderer), by the text of ``--camera``;
* :mod:`.camera`: the grabber thread that keeps the newest frame;
* :mod:`.speech`: the announcements, through espeak-ng;
* :mod:`.notify`: systemd's notification protocol (READY, STATUS, WATCHDOG, STOPPING);
* :mod:`.hub`: what the daemon shows and is asked, between its threads and the web side;
* :mod:`.tokens`: the HTTP API's tokens (the operator's file, staff tokens hashed in the database).

::

    from navigation.daemon import Queue

    with Queue.open("mailbot.db", people=world.people) as queue:
        job = queue.add("María Núñez", sender="Recepción")
        queue.deliveries(state="queued")

Names are imported on first use. Errors: :class:`navigation.errors.QueueError`,
:class:`~navigation.errors.CameraError`, :class:`~navigation.errors.DaemonError`.
"""

from navigation._lazy import attach

_NAMES = {
    **dict.fromkeys(["STATES", "Delivery", "Event", "Queue"], "navigation.daemon.queue"),
    **dict.fromkeys(["ServeOptions", "serve"], "navigation.daemon.service"),
    **dict.fromkeys(
        ["Frame", "Grabber", "open_source", "parse_source"], "navigation.daemon.camera"
    ),
    **dict.fromkeys(["Hub"], "navigation.daemon.hub"),
    **dict.fromkeys(["TokenStore", "operator_token"], "navigation.daemon.tokens"),
    "Announcer": "navigation.daemon.speech",
    "Notifier": "navigation.daemon.notify",
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = attach(__name__, _NAMES)
