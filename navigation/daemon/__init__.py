"""The onboard daemon: the delivery queue it serves (more of it in issue 12).

    from navigation.daemon import Queue

    with Queue.open("mailbot.db", people=world.people) as queue:
        job = queue.add("María Núñez", sender="Recepción")
        queue.deliveries(state="queued")

Names are imported on first use. Errors: :class:`navigation.errors.QueueError`.
"""

from navigation._lazy import attach

_NAMES = dict.fromkeys(["STATES", "Delivery", "Event", "Queue"], "navigation.daemon.queue")
__all__ = sorted(_NAMES)
__getattr__, __dir__ = attach(__name__, _NAMES)
