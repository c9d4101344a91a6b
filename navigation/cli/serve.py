"""``mailbot serve``: the onboard daemon, delivering what ``mailbot queue add`` queues.

On the robot (systemd runs it, ``deploy/mailbot.service``)::

    mailbot serve --port /dev/mbase --camera /dev/video0

and the same daemon against the simulated board and the rendered camera, in real time::

    mailbot serve --sim

It runs until SIGTERM or Ctrl-C: the base gets STOP, the deliveries on the tray are put back in
the queue, and the exit code is 0 for SIGTERM (systemd's stop), 130 for Ctrl-C. What it does is
:mod:`navigation.daemon.service`'s.
"""

import argparse
import json
import logging
from datetime import UTC, datetime
from pathlib import Path

from navigation.cli._common import load_camera, up_to
from navigation.cli.queue import default_db
from navigation.cli.signals import Terminated
from navigation.errors import UsageError

__all__ = ["add_parsers"]

FPS = up_to(240.0, "frames per second")


def _serve(args: argparse.Namespace) -> int:
    from navigation.daemon.notify import Notifier
    from navigation.daemon.service import ServeOptions, serve
    from navigation.world import default_world, load_world
    from vision.camera import THESIS_CAMERA

    if args.sim and args.port:
        raise UsageError("--sim and --port: the simulated base has no port; give one or the other")
    if not args.sim and args.camera == "sim":
        raise UsageError("--camera sim renders from the simulated base: add --sim")
    if args.absent and not args.sim:
        raise UsageError("--absent is for the simulated people: add --sim")
    if args.listen == "off" and (args.tls_cert or args.tls_key):
        raise UsageError(
            "--tls-cert/--tls-key with --listen off: there is no web server to use them"
        )
    if not args.debug:  # a daemon's log says what it does
        logging.getLogger("navigation.daemon").setLevel(logging.INFO)
    if args.log_json:
        for handler in logging.getLogger().handlers:
            handler.setFormatter(JsonLines())
    world = load_world(args.map) if args.map else default_world()
    absent = tuple(_person(world, name) for name in args.absent)
    options = ServeOptions(
        db=args.db or default_db(),
        runs=args.runs,
        world=world,
        port=args.port,
        camera=args.camera or ("sim" if args.sim else "/dev/video0"),
        camera_model=load_camera(args.camera_model) if args.camera_model else THESIS_CAMERA,
        sim=args.sim,
        absent=absent,
        engine=args.engine,
        fps=args.fps,
        progress=_logged if args.log_json else _say,
    )
    notifier = Notifier.from_environment()
    web = None if args.listen == "off" else _web(args, options)
    try:
        serve(options, args.config_data, notifier, web)
    except Terminated:  # systemctl stop: the base is stopped, the tray's jobs put back
        return 0
    finally:
        notifier.stopping()
        notifier.close()
    return 0


class JsonLines(logging.Formatter):
    """One JSON object a line: ``t`` (UTC, ISO 8601), ``level``, ``logger``, ``message`` (and
    ``exception`` with ``--debug``), for a log collector."""

    def format(self, record: logging.LogRecord) -> str:
        out = {
            "t": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname,
            "logger": record.name,
            "message": record.getMessage(),
        }
        if record.exc_info:
            out["exception"] = self.formatException(record.exc_info)
        return json.dumps(out, ensure_ascii=False)


def _web(args: argparse.Namespace, options):
    """What starts the HTTP API once the daemon's parts are open (``--listen``)."""
    from navigation.api.app import check_listen, check_tls, exposure_warning

    host, port = check_listen(args.listen)
    tls = check_tls(args.tls_cert, args.tls_key)
    token_file = args.token_file or options.db.parent / "operator-token"

    def start(parts):
        from navigation.api.app import make_app
        from navigation.api.server import ApiServer
        from navigation.daemon.tokens import operator_token
        from navigation.errors import CameraError

        token = operator_token(token_file)

        def frame():
            try:
                return parts.grabber.newest(parts.grabber.max_age_s).image
            except CameraError:
                return None

        app = make_app(parts.hub, options.db, options.world, token, frame, secure=tls is not None)
        server = ApiServer(app, host, port, tls).start()
        warning = exposure_warning(args.listen, host, tls is not None)
        if warning:
            logging.getLogger("navigation.api").warning("%s", warning)
        shown = f"[{host}]" if ":" in host else host
        scheme = "http" if tls is None else "https"
        (_logged if args.log_json else _say)(
            f"login: {scheme}://{shown}:{server.port}/?token={token}"
        )
        return server

    return start


def _logged(line: str) -> None:
    """A line of the daemon's progress, as a log record (``--log-json``: every line JSON)."""
    logging.getLogger("navigation.daemon.serve").info("%s", line)


def _say(line: str) -> None:
    print(line, flush=True)


def _person(world, name: str) -> str:
    from navigation.cli.simulate import find_person

    return find_person(world, name)


def add_parsers(groups: argparse._SubParsersAction) -> None:
    serve = groups.add_parser(
        "serve",
        help="the onboard daemon: deliver the queued mail, trip after trip",
        description="Run the onboard daemon: take the queued deliveries (mailbot queue add) in "
        "trips of up to [daemon] tray_slots, read the doors in corridor order, announce each "
        "recipient's mail and wait for the confirmation button, come home; write each trip's "
        "run folder under --runs. --sim runs it against the simulated base and camera, in real "
        "time. Stops on SIGTERM (exit 0) or Ctrl-C with STOP on the wire; the deliveries on "
        "the tray are queued again.",
    )
    serve.add_argument("--port", help="the base's serial port (default: [base] port)")
    serve.add_argument(
        "--camera",
        metavar="SRC",
        help="camera: /dev/videoN or an index, a video file, a folder of images, an "
        "rtsp:// or http(s):// URL, or sim (default /dev/video0; sim with --sim)",
    )
    serve.add_argument(
        "--camera-model",
        type=Path,
        metavar="FILE",
        help="camera file: camera.json of `mailbot calibrate`, or OpenCV YAML "
        "(default: the thesis's calibrated camera, 640 x 480)",
    )
    serve.add_argument(
        "--fps", type=FPS, default=15.0, help="camera frames per second (default 15)"
    )
    serve.add_argument("--sim", action="store_true", help="the simulated base and camera")
    serve.add_argument(
        "--absent",
        action="append",
        default=[],
        metavar="NAME",
        help="with --sim: this person does not answer the robot (repeatable)",
    )
    serve.add_argument("--map", type=Path, help="map TOML (default: the thesis corridor)")
    serve.add_argument(
        "--db", type=Path, metavar="FILE", help=f"the queue's database (default {default_db()})"
    )
    serve.add_argument(
        "--runs",
        type=Path,
        default=Path("out/trips"),
        metavar="DIR",
        help="folder for the trips' run folders (default out/trips)",
    )
    serve.add_argument(
        "--engine",
        choices=("tesseract", "template"),
        default="tesseract",
        help="OCR engine (default tesseract)",
    )
    serve.add_argument(
        "--listen",
        default="127.0.0.1:8080",
        metavar="HOST:PORT",
        help="the HTTP API and web page (default 127.0.0.1:8080; port 0: any free one; off: none)",
    )
    serve.add_argument(
        "--tls-cert",
        type=Path,
        metavar="FILE",
        help="serve HTTPS with this certificate (PEM; with --tls-key), instead of a TLS "
        "terminator in front of the daemon",
    )
    serve.add_argument(
        "--tls-key", type=Path, metavar="FILE", help="the private key of --tls-cert (PEM)"
    )
    serve.add_argument(
        "--token-file",
        type=Path,
        metavar="FILE",
        help="the operator's token, written at the first start (default: beside --db)",
    )
    serve.add_argument(
        "--log-json", action="store_true", help="log one JSON object a line (for a collector)"
    )
    serve.set_defaults(handler=_serve)
