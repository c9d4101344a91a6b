"""The scheduling priority of the driver's time-critical threads (the writer, which is also the
command watchdog, and the report watchdog).

On a loaded machine an ordinary thread that wakes for a deadline may wait for a core behind
busy processes: with four busy loops on two cores and 5 % of the command bytes corrupted
(bench/stop.py), the watchdog's STOP came up to 0.79 s after the caller's last command with
ordinary threads (3 of 60 tries over 0.6 s; the figure varies with the machine's other load),
and at most 0.54 s with the writer at ``SCHED_RR``. Only the calling thread is changed, never
the process: the reader (which runs the subscribers' callbacks) and the caller's threads stay
ordinary.
"""

import os
import threading

__all__ = ["raise_thread_priority"]


def raise_thread_priority() -> str:
    """Ask the OS to run the calling thread ahead of ordinary work, as far as it allows.

    On Linux, first the real-time policy ``SCHED_RR`` at its lowest priority (allowed with
    CAP_SYS_NICE or an RLIMIT_RTPRIO of at least 1: systemd's ``LimitRTPRIO=1``); failing that,
    a nice value of -10 (CAP_SYS_NICE or RLIMIT_NICE); failing that, nothing: the thread stays
    an ordinary one, silently (a debug line says which). Only the calling thread changes
    (its native id), not the process.

    Returns:
        What was done: ``"SCHED_RR"``, ``"nice -10"`` or ``"none"``.
    """
    tid = threading.get_native_id()
    try:
        rr = os.SCHED_RR
        os.sched_setscheduler(tid, rr, os.sched_param(os.sched_get_priority_min(rr)))
        return "SCHED_RR"
    except (AttributeError, OSError):
        pass
    try:
        os.setpriority(os.PRIO_PROCESS, tid, -10)
        return "nice -10"
    except (AttributeError, OSError):
        return "none"
