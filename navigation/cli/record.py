"""``mailbot record``: a drive done by hand, recorded to an MCAP file, for building data sets.

On the robot, in one terminal::

    mailbot record --port /dev/ttyUSB0 --camera /dev/video0 --out run.mcap
    drive with: mailbot base drive --port /dev/pts/7 ...        (stdout's first line)

and in another, as often as wanted, ``mailbot base drive --port /dev/pts/7 --speed 0.2 --for 3``.
A serial port has one owner, so ``record`` owns the base's port and relays it, byte for byte,
to a pseudo-terminal that the driving program opens instead
(:class:`mbase_driver.passthrough.Passthrough`). What passes is recorded
(:class:`navigation.record.Recording`; times from the recording's start):

* ``/serial``: the bytes each way;
* ``/cmd_vel``: after each motion frame to the board (TRANS_VEL, ROT_VEL, STOP), the speed and
  turn rate in force, in SI (the codec's mm/s and deg/s);
* ``/odom``: the odometry of each motor report as the driver reads it
  (:func:`mbase_driver.state.motor_state`), placed in the map so that the first report is the
  map's home pose (a robot recorded from home, as a mission starts);
* ``/battery`` (at most once a second) and ``/ir``, as the driver reads them;
* ``/camera/image``: every frame the camera's grabber reads; ``/camera/calibration`` at the start;
* ``/log``: what mailbot logs meanwhile (warnings; more with ``-v``).

``--sim`` serves the simulated board in this process (on its pty, as ``mailbot base sim``),
starting at the map's home, relays it the same way, renders the camera from its true pose, and
adds ``/truth`` (the true pose at each motor report).

The relay sends the base STOP when it starts, whenever the driving program goes (closes the pty,
crashes, is killed), and when ``record`` ends, before it closes the port: a hand-driven robot is
never left moving because nobody relays to it any more. ``record`` ends at ``--for`` seconds
(exit 0), SIGTERM (0) or Ctrl-C (130), closes the recording (readable either way) and prints a
summary. Bad input (a missing port or camera, a folder that does not exist, a file there
without ``--force``) is an error before anything is written.
"""

import argparse
import contextlib
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from navigation.cli._common import emit, load_camera, up_to
from navigation.cli.serve import FPS
from navigation.cli.signals import Terminated
from navigation.errors import RecordError, UsageError

if TYPE_CHECKING:
    from mbase_driver.passthrough import Passthrough
    from navigation.daemon.camera import Grabber
    from navigation.geometry import Pose
    from navigation.record import Recording
    from navigation.record.drive import DriveRecorder
    from vision.camera import CameraModel

__all__ = ["add_parsers"]

_DAY_S = 86400.0
_FIRST_FRAME_S = 10.0  # the longest wait for the camera's first frame
_CHECK_S = 0.1  # how often the relay and the camera are looked at while recording


@dataclass(frozen=True)
class _Plan:
    """What ``record`` was told, checked before anything is opened."""

    out: Path
    sim: bool
    port: str | None
    camera: str
    camera_model: "CameraModel"
    fps: float
    seconds: float | None


def _plan(args: argparse.Namespace) -> _Plan:
    """The arguments, checked: nothing is opened or written yet.

    Raises:
        UsageError: options that do not go together, or the simulated board as ``--port``.
        RecordError: ``--out`` in a folder that does not exist, a folder, or a file that
            exists without ``--force``.
        CameraError: a ``--camera`` of none of the forms (``parse_source``).
        CameraModelError: a ``--camera-model`` that cannot be read.
    """
    from mbase_driver.link import URL_HANDLERS
    from navigation.daemon.sources import parse_source
    from vision.camera import THESIS_CAMERA

    if args.sim and args.port:
        raise UsageError("--sim and --port: the simulated base has no port; give one or the other")
    camera = args.camera or ("sim" if args.sim else "/dev/video0")
    if camera == "sim" and not args.sim:
        raise UsageError("--camera sim renders from the simulated base: add --sim")
    port = None if args.sim else args.port or args.config_data.base.port
    if port is not None and port.partition("://")[0] in URL_HANDLERS:
        raise UsageError(
            f"--port {port}: record relays a serial port; give the base's (--port "
            "/dev/ttyUSB0), or --sim for the simulated base"
        )
    out = _check_out(args.out, args.force)
    model = load_camera(args.camera_model) if args.camera_model else THESIS_CAMERA
    if camera != "sim":
        parse_source(camera)  # a camera of no known form: an error before the port opens
    return _Plan(out, args.sim, port, camera, model, args.fps, args.seconds)


def _check_out(out: Path, force: bool) -> Path:
    """``--out``, checked: its folder exists, it is no folder, and it is new or ``force``.

    Raises:
        RecordError: naming the file and what to do.
    """
    folder = out.parent
    if not folder.is_dir():
        raise RecordError(
            f"--out {out}: the folder {folder} does not exist; create it (mkdir -p {folder}) "
            "or give another --out"
        )
    if out.is_dir():
        raise RecordError(f"--out {out} is a folder; give a file in it, such as {out / 'run.mcap'}")
    if out.exists() and not force:
        raise RecordError(f"--out {out} exists; give --force to replace it, or another --out")
    return out


def _camera(plan: _Plan, board: Any) -> tuple[Callable[[], Any], str]:
    """How the grabber opens the camera, and its name: the renderer from the simulated board's
    true pose, or the source ``--camera`` names (a file or folder played once)."""
    from navigation.daemon.sources import CallableSource, open_source, parse_source

    if plan.camera == "sim":
        from navigation.sim.delivery import SimCamera
        from navigation.sim.scenario import make_scenario
        from navigation.world import default_world

        world = default_world()
        scenario = make_scenario(world, board.cfg.seed, world.people[0].name)
        render = SimCamera(scenario, board)
        return (lambda: CallableSource(render, plan.fps)), "sim"
    spec = parse_source(plan.camera)
    size = plan.camera_model.size

    def open_() -> Any:
        return open_source(spec, size, plan.fps)

    # opened here first: a camera that does not open is this command's error, said once (the
    # grabber would log it from its thread, then first() raise it); the grabber takes this
    # source, and opens it again itself after an outage
    opened = [open_()]
    return (lambda: opened.pop() if opened else open_()), spec.text


def _truth(board: Any) -> Callable[[], "Pose"]:
    """The simulated board's true pose now, in the map."""
    from navigation.geometry import Pose

    def true_pose() -> Pose:
        p = board.true_pose()
        return Pose(p.x_m, p.y_m, p.yaw_rad)

    return true_pose


def _watch(seconds: float | None, relay: "Passthrough", grabber: "Grabber", out: Path) -> None:
    """Wait for the end: ``seconds`` (None: until a signal), or an error of the relay or of
    the camera.

    Raises:
        PortError: the relay broke (the base was sent STOP).
        CameraError: the camera's grabber stopped with an error.
    """
    from mbase_driver.errors import PortError

    end = math.inf if seconds is None else time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        if relay.error is not None:
            raise PortError(f"{relay.error}; the recording up to now is in {out}") from relay.error
        grabber.newest(math.inf)  # raises the error that stopped the grabber, if one did
        time.sleep(min(_CHECK_S, left))


def _run(plan: _Plan, config: Any) -> tuple[dict, KeyboardInterrupt | None]:
    """Open the base (or the simulated one) behind the relay, the camera, then the recording;
    record until the end; close them, the relay first (its STOP is recorded).

    Returns:
        The summary, and the Ctrl-C or SIGTERM that ended the recording (None at ``--for``).
    """
    import logging

    from mbase_driver import Pose2D, SimulatedBoard
    from mbase_driver.passthrough import Passthrough
    from navigation.daemon.camera import Grabber
    from navigation.geometry import Pose
    from navigation.record import Recording, RecordingLogHandler
    from navigation.record.drive import DriveRecorder, FrameRecorder
    from navigation.world import default_world

    home = Pose(*default_world().home)
    with contextlib.ExitStack() as stack:
        board, truth, port = None, None, plan.port
        if plan.sim:
            board = stack.enter_context(SimulatedBoard(config.sim_board, start_pose=Pose2D(*home)))
            truth, port = _truth(board), board.port
        relay = stack.enter_context(Passthrough(port, config.base))
        frames = FrameRecorder(plan.camera_model.size)
        open_, name = _camera(plan, board)
        grabber = stack.enter_context(
            Grabber(frames.opener(open_), plan.camera_model.size, name=name)
        )
        grabber.first(_FIRST_FRAME_S)
        # everything opened: only now is the file written
        zero_s, start_ns = time.monotonic(), time.time_ns()
        metadata = {"command": "mailbot record", "port": port, "camera": name}
        recording = stack.enter_context(
            Recording(plan.out, start_unix_ns=start_ns, metadata=metadata)
        )
        drive = DriveRecorder(recording, config.base, zero_s, home, truth)
        interrupt = None
        try:  # from here a signal ends the recording, which is then summed up
            handler = RecordingLogHandler(recording)
            logging.getLogger().addHandler(handler)
            # closed in this order (the stack's is the reverse): the relay (its STOP
            # recorded), the camera, the log, then the recording
            stack.callback(logging.getLogger().removeHandler, handler)
            stack.callback(grabber.stop)
            stack.callback(relay.stop)
            recording.calibration(plan.camera_model, 0.0)
            frames.record(recording, zero_s)
            relay.tap(drive)
            print(f"drive with: mailbot base drive --port {relay.pty_path} ...", flush=True)
            ends = "Ctrl-C" if plan.seconds is None else f"{plan.seconds:g} s or Ctrl-C"
            print(f"recording to {plan.out}; {ends} ends it", file=sys.stderr, flush=True)
            _watch(plan.seconds, relay, grabber, plan.out)
        except KeyboardInterrupt as err:  # Ctrl-C or SIGTERM
            interrupt = err
        seconds = time.monotonic() - zero_s
    return _summary(plan, relay, recording, drive, seconds), interrupt


def _summary(
    plan: _Plan,
    relay: "Passthrough",
    recording: "Recording",
    drive: "DriveRecorder",
    seconds: float,
) -> dict:
    written, dropped = recording.written, recording.dropped
    return {
        "out": str(plan.out),
        "seconds": round(seconds, 3),
        "pty": relay.pty_path,
        "frames": written.get("/camera/image", 0),
        "messages": dict(sorted(written.items())),
        "dropped": dict(sorted(dropped.items())),
        "undecodable_frames": sum(drive.undecodable.values()),
        "relay": asdict(relay.stats()),
    }


def _summary_text(summary: dict) -> str:
    messages = ", ".join(f"{t} {n}" for t, n in summary["messages"].items()) or "none"
    dropped = ", ".join(f"{t} {n}" for t, n in summary["dropped"].items()) or "none"
    relay = summary["relay"]
    return (
        f"recorded {summary['seconds']:.1f} s to {summary['out']}: {summary['frames']} frames; "
        f"messages: {messages}; dropped: {dropped}\n"
        f"relay: {relay['clients']} client(s), {relay['stops_sent']} STOP frame(s) of its own, "
        f"{relay['bytes_dropped']} byte(s) of the board not read by a client"
    )


def _record(args: argparse.Namespace) -> int:
    plan = _plan(args)
    try:
        summary, interrupt = _run(plan, args.config_data)
    except Terminated:  # SIGTERM while opening: nothing recorded, stopped as asked
        return 0
    emit(summary, json=args.json, line=lambda: _summary_text(summary))
    if interrupt is not None and not isinstance(interrupt, Terminated):
        raise interrupt  # Ctrl-C: said on stderr, exit 130
    return 0


def add_parsers(groups: argparse._SubParsersAction) -> None:
    rec = groups.add_parser(
        "record",
        help="record a drive done by hand (mailbot base drive) to an MCAP file",
        description="Open the base's port and relay it to a pseudo-terminal, whose path the "
        "first line of stdout gives (drive with: mailbot base drive --port PTY ...); record "
        "what passes (/serial, /cmd_vel, /odom, /ir, /battery) and the camera (/camera/image, "
        "/camera/calibration) to --out until --for seconds, SIGTERM (exit 0) or Ctrl-C (130), "
        "then print a summary. The base gets STOP when the recording starts, whenever the "
        "driving program closes the pty or dies, and at the end. --sim: the simulated base "
        "and the rendered camera, and /truth.",
    )
    rec.add_argument("--port", help="the base's serial port (default: [base] port); not with --sim")
    rec.add_argument(
        "--camera",
        metavar="SRC",
        help="camera: /dev/videoN or an index, a video file or a folder of images (played "
        "once), an rtsp:// or http(s):// URL, or sim (default /dev/video0; sim with --sim)",
    )
    rec.add_argument(
        "--camera-model",
        type=Path,
        metavar="FILE",
        help="camera file: camera.json of `mailbot calibrate`, or OpenCV YAML (default: the "
        "thesis's calibrated camera, 640 x 480)",
    )
    rec.add_argument("--fps", type=FPS, default=15.0, help="camera frames per second (default 15)")
    rec.add_argument(
        "--sim",
        action="store_true",
        help="the simulated base (in this process, on its pty) and the rendered camera; adds "
        "/truth",
    )
    rec.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="FILE",
        help="the recording (MCAP); its folder must exist",
    )
    rec.add_argument("--force", action="store_true", help="replace --out if it exists")
    rec.add_argument(
        "--for",
        "--seconds",
        dest="seconds",
        type=up_to(_DAY_S, "s"),
        help="stop after this many seconds, at most a day (default: until Ctrl-C or SIGTERM)",
    )
    rec.add_argument("--json", action="store_true", help="print the summary as JSON")
    rec.set_defaults(handler=_record)
