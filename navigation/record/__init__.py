"""What a run saw and did, recorded: ``run.mcap``, an MCAP file that Foxglove opens as it is and
that mailbot reads back to evaluate and replay a run.

* :mod:`.schemas`: the channels, their JSON schemas (Foxglove's and ``mailbot.*``) and the
  messages, a pure codec;
* :mod:`.writer`: :class:`Recording`, whose methods never block the control loop (a thread
  encodes and writes), and :class:`RecordingLogHandler` for ``/log``;
* :mod:`.observer`: :class:`MissionRecorder`, the mission observer that records a run, and
  :func:`recording_of`, a run's recording wired up (the link's bytes, the log);
* :mod:`.drive`: :class:`DriveRecorder` and :class:`FrameRecorder`, a drive done by hand
  recorded from the link's bytes and the camera (``mailbot record``);
* :mod:`.reader`: :func:`read_recording` (typed items, a file cut short included) and
  :func:`summary` (channels and counts, cheaply).

::

    with Recording.open(folder / "run.mcap", start_unix_ns=time.time_ns()) as rec:
        outcome = Mission(..., observer=MissionRecorder(rec, camera_model)).run()
    run = read_recording(folder / "run.mcap")     # run.frames, run.poses["/estimate"], ...

The error, in navigation's tree (a recording that cannot be written or read)::

    NavigationError
     └── RecordError(NavigationError, OSError)
"""

from navigation._lazy import attach
from navigation.errors import RecordError as RecordError  # re-exported: the room's error

_NAMES = {
    **dict.fromkeys(["Recording", "RecordingLogHandler"], "navigation.record.writer"),
    **dict.fromkeys(["RECORDING", "MissionRecorder", "recording_of"], "navigation.record.observer"),
    **dict.fromkeys(["RecordedRun", "read_recording", "summary"], "navigation.record.reader"),
    "CHANNELS": "navigation.record.schemas",
    **dict.fromkeys(["DriveRecorder", "FrameRecorder"], "navigation.record.drive"),
}
__all__ = sorted([*_NAMES, "RecordError"])
__getattr__, _ = attach(__name__, _NAMES)


def __dir__() -> list[str]:
    return __all__
